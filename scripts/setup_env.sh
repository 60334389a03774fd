#!/usr/bin/env bash
# Creates .venv beside the project (if absent) and installs into it exactly the versions
# pinned in requirements.lock, then twr itself, editable, with the test tools, constrained
# by the same lock. Idempotent and quick: when the lock and pyproject.toml are the ones
# of the last install, it only checks that the pinned versions are still installed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-python3}"
venv="$root/.venv"
pip=("$venv/bin/python" -m pip --disable-pip-version-check)
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
  "${pip[@]}" install --quiet --upgrade pip
fi
"${pip[@]}" install --quiet -r "$root/requirements.lock"
stamp="$venv/.twr-installed"
digest="$(cat "$root/requirements.lock" "$root/pyproject.toml" | sha256sum | cut -d' ' -f1)"
if [ ! -x "$venv/bin/twr" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$digest" ]; then
  "${pip[@]}" install --quiet -c "$root/requirements.lock" -e "$root[dev]"
  echo "$digest" >"$stamp"
fi
