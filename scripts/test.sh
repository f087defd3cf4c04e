#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the test suite: torch at 1 thread, offscreen MuJoCo, one pytest
# worker per core (pytest-xdist; pass -n 0 to run in one process).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MUJOCO_GL=egl OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
python -m pytest tests -n auto "$@"
