#!/usr/bin/env bash
# Creates the virtual environment of the Stable-Baselines3 anchor (gitignored, not part of CI:
# PyTorch is ~1 GB): PyTorch, Stable-Baselines3 and safetensors from PyPI, and this repository's
# Gymnasium package built from source. Usage: scripts/sb3-venv.sh [folder, default .venv-sb3]
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:-.venv-sb3}
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check torch stable-baselines3 safetensors
"$venv/bin/pip" install -q --disable-pip-version-check ./crates/python
"$venv/bin/python" -c "import torch, stable_baselines3, nav_gym; print('torch', torch.__version__, 'stable-baselines3', stable_baselines3.__version__)"
