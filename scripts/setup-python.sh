#!/usr/bin/env bash
# Creates .venv (once) and installs what the Python side needs; builds and installs the extension.
# Idempotent: a second run only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
# torch is the reference the Rust is checked against (the normal PyPI wheel; CPU use only);
# hypothesis drives the fuzz of the public API (tests/test_fuzz.py);
# gymnasium, matplotlib and casadi are what the environments, the figures and the side-by-side
# comparison use; tqdm draws the progress bars; Ray runs the distributed sweeps; ziglang and
# auditwheel build and check the portable wheel (scripts/wheel.sh); mujoco and pybullet are the
# users' simulators the plant backends are tested on (the `sim` extra); nbclient, nbformat and
# ipykernel execute the tutorial notebook in the tests (python/examples/your_robot.ipynb).
.venv/bin/python -m pip install --quiet --disable-pip-version-check \
  "maturin>=1.8,<2" pytest hypothesis numpy tqdm torch safetensors mypy types-tqdm gymnasium matplotlib casadi "ray[tune]" \
  ziglang auditwheel mujoco "gymnasium[mujoco]" pybullet nbclient nbformat ipykernel
export VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH"
(cd python && maturin develop --release --quiet)
