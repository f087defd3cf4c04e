#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the test suite: torch at 1 thread, offscreen MuJoCo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MUJOCO_GL=egl OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
python -m pytest tests "$@"
