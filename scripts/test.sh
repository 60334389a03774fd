#!/usr/bin/env bash
# Prepare .venv, then lint (ruff, the import contracts) and run the whole test suite (what CI runs).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup_env.sh"
cd "$root"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
# The suite's matrices are tiny: BLAS threads would only contend with the tests for the cores.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
"$root/.venv/bin/ruff" check src tests scripts
# The layers point one way and no package has an import cycle (pyproject.toml).
"$root/.venv/bin/lint-imports" --no-cache
exec "$root/.venv/bin/python" -m pytest "$@"
