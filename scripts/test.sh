#!/usr/bin/env bash
# Prepare .venv, then lint and run the whole test suite (what CI runs).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup_env.sh"
cd "$root"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
"$root/.venv/bin/ruff" check src tests scripts
exec "$root/.venv/bin/python" -m pytest "$@"
