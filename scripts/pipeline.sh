#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the DVC pipeline on params.yaml (a small built-in default:
# a short Hopper expert, its 50-transition demonstrations, RED, AILO on Hopper (heavy), the report).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MUJOCO_GL=egl OMP_NUM_THREADS=1 DVC_NO_ANALYTICS=1
if [ ! -d .dvc ]; then
  dvc init -q --no-scm 2>/dev/null || dvc init -q
fi
dvc repro "$@"
echo "report: data/report/report.md"
