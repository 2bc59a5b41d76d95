#!/usr/bin/env bash
# The main job: reproduce the paper. Collects the meta-training data, meta-trains the three
# residual networks (both cached in results/cache), runs the four experiments with the three
# controllers, prints the table beside the paper's numbers with the claims checked, and writes
# results/paper.json. Extra arguments go to the example (e.g. --every-step, --record DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --example paper -- "$@"
