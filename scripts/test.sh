#!/usr/bin/env bash
# Runs every test on a fresh machine: Python environment, Rust tests (release: they simulate a
# lot), the extension, and pytest against live PyTorch.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-python.sh
export PYO3_PYTHON="$PWD/.venv/bin/python"
cargo test --workspace --release
.venv/bin/python -m pytest -q python/tests
