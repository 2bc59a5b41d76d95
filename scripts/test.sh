#!/usr/bin/env bash
# Runs every test on a fresh machine: Python environment, Rust tests (release: they simulate a
# lot), the extension, and pytest against live PyTorch.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-python.sh
export PYO3_PYTHON="$PWD/.venv/bin/python"
cargo test --workspace --release
.venv/bin/python -m pytest -q python/tests
# The stub is the one generated from the built module, it agrees with the module, and the
# package's own type hints check.
(cd python && ../.venv/bin/python tools/stubgen.py --check \
  && ../.venv/bin/python -m mypy.stubtest metampc._metampc \
  && ../.venv/bin/python -m mypy --strict metampc && ../.venv/bin/python -m mypy benches examples tools)
# The portable (manylinux2014) wheel: its tag, and the same numbers as the development build.
scripts/wheel.sh
