#!/usr/bin/env bash
# Creates the virtual environment the ONNX export check runs in (gitignored): ONNX Runtime,
# the ONNX checker and NumPy from PyPI. Usage: scripts/onnx-venv.sh [folder, default .venv-onnx]
set -euo pipefail
venv=${1:-.venv-onnx}
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check onnxruntime onnx numpy
"$venv/bin/python" -c "import onnxruntime, onnx; print('onnxruntime', onnxruntime.__version__, 'onnx', onnx.__version__)"
