#!/usr/bin/env bash
# Runs every test on a fresh machine: Python environment, Rust tests (release: they simulate a
# lot), the extension, and pytest against live PyTorch.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each phase prints its wall time, so that a slow run shows where the time went.
timed() {
  local started=$SECONDS
  "$@"
  echo "test.sh: $* took $((SECONDS - started)) s" >&2
}
# The stub is the one generated from the built module, it agrees with the module, and the
# package's own type hints check.
check_stubs() {
  (cd python && ../.venv/bin/python tools/stubgen.py --check \
    && ../.venv/bin/python -m mypy.stubtest metampc._metampc \
    && ../.venv/bin/python -m mypy --strict metampc && ../.venv/bin/python -m mypy benches examples tools)
}
timed scripts/setup-python.sh
export PYO3_PYTHON="$PWD/.venv/bin/python"
timed cargo test --workspace --release
timed .venv/bin/python -m pytest -q python/tests
timed check_stubs
# The portable (manylinux2014) wheel: its tag, and the same numbers as the development build.
timed scripts/wheel.sh
