#!/usr/bin/env bash
# The main job: meta-learn a residual network on a family of residual dynamics and compare
# few-shot adaptation from the meta-learned and from a fresh initialization.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --example meta_residual -- "$@"
