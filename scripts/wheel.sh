#!/usr/bin/env bash
# Builds the portable wheel and checks it. One abi3 wheel (CPython >= 3.10) linked by zig
# against glibc 2.17, so it carries the manylinux2014 tag and installs on any x86-64 Linux of
# the last decade; the kernels pick their SIMD path at run time. The check: `auditwheel show`
# must report manylinux_2_17_x86_64, and the installed wheel must compute, bit for bit, what
# the development build of scripts/setup-python.sh computes.
# Output: target/wheels/metampc-*-manylinux2014_x86_64*.whl
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || scripts/setup-python.sh
export VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH"
# A target directory of its own: zig's linker would otherwise invalidate the native build.
rm -f target/wheels/metampc-*manylinux2014*.whl
(cd python && CARGO_TARGET_DIR="$PWD/../target/portable" \
  maturin build --release --quiet --zig --compatibility manylinux2014 --out ../target/wheels)
wheel=$(ls target/wheels/metampc-*manylinux2014*.whl)
echo "built $wheel"
report=$(python -m auditwheel show "$wheel")
if ! grep -q '"manylinux_2_17_x86_64"' <<<"$report"; then
  echo "$report" >&2
  echo "wheel.sh: $wheel is not manylinux_2_17_x86_64 (manylinux2014)" >&2
  exit 1
fi
echo "auditwheel: manylinux_2_17_x86_64"
check="$PWD/target/wheel-check"
rm -rf "$check"
python -m pip install --quiet --disable-pip-version-check --no-deps --target "$check" "$wheel"
# The same computations in both builds, printed as hex floats.
probe='
import json, sys
import numpy as np
import metampc
where = sys.argv[1]
assert metampc.__file__.startswith(where), (metampc.__file__, where)
rng = np.random.default_rng(7)
net = metampc.Mlp([8, 64, 64, 64, 3], seed=3)
x, y = rng.standard_normal((32, 8)), rng.standard_normal((32, 3))
out = {"forward": net.forward(x).ravel().tolist()}
net.fit(metampc.Adam(lr=1e-3), x, y, steps=20)
out["fine_tuned"] = net.params.tolist()
arch = metampc.paper_config()["cartpole_meta"]["layer_sizes"]
run = metampc.run_cartpole(metampc.Mlp(arch, seed=1), {"trials": 2, "duration": 2.0})
out["cartpole"] = [t["mean_position_error"] for c in run["controllers"] for t in c["trials"]]
print(json.dumps({k: [float(v).hex() for v in vs] for k, vs in out.items()}))
'
site=$(python -c 'import metampc, os; print(os.path.dirname(os.path.dirname(metampc.__file__)))')
# Run from /tmp, so neither picks up a package from the working directory.
wheel_says=$(cd /tmp && PYTHONPATH="$check" python -c "$probe" "$check")
dev_says=$(cd /tmp && python -c "$probe" "$site")
if [ "$wheel_says" != "$dev_says" ]; then
  echo "wheel.sh: the wheel and the development build differ" >&2
  exit 1
fi
echo "the wheel computes what the development build does (forward, fine-tune, cart-pole)"
