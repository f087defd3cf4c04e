#!/usr/bin/env bash
# Create .venv (if missing) and install ailo with the CPU build of PyTorch.
# GPU users: install the torch build for your CUDA first (see https://pytorch.org), then run this;
# pip keeps the torch that is already there.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
. .venv/bin/activate
python -m pip install -q --upgrade pip
if ! python -c "import torch" 2>/dev/null; then
  # the CPU wheel; a bare `torch` requirement would pull a multi-GB CUDA build
  python -m pip install -q torch==2.13.0 || python -m pip install -q torch --index-url https://download.pytorch.org/whl/cpu
fi
# constraints.txt: the MuJoCo and Gymnasium releases the committed results were made with
python -m pip install -q -c constraints.txt -e ".[test,pipeline]" "$@"
