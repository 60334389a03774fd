#!/usr/bin/env bash
# The main job: prepare .venv, then reproduce the paper and make every media file in media/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup_env.sh"
cd "$root"
exec "$root/.venv/bin/python" "$root/scripts/make_media.py" "$@"
