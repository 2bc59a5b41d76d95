"""Side-by-side: the four neural-core workloads in PyTorch and in metampc, in one process.

Architecture [8, 64, 64, 64, 3], one thread on both sides (torch.set_num_threads(1), metampc's
MAML with threads=1), in float32 (torch's default dtype against a float32 ``Mlp``) and in
float64 (both in float64). Prints one table per dtype: median times and the ratio
torch / metampc.

    python python/benches/compare_torch.py [--repeats 200] [--dtype float32|float64|both]

metampc is timed through its Python bindings, so its numbers include the call overhead and
array conversion that a Python user pays (the criterion benches `cargo bench --bench nn` time the
Rust calls alone).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

import metampc
from metampc.interop import mlp_from_torch

SIZES = [8, 64, 64, 64, 3]


def median_time(fn, repeats: int, warmup: int = 5) -> float:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


TORCH_DTYPES = {"float32": torch.float32, "float64": torch.float64}


def torch_model(dtype: torch.dtype, seed: int = 0) -> torch.nn.Sequential:
    torch.manual_seed(seed)
    layers: list[torch.nn.Module] = []
    for i in range(len(SIZES) - 1):
        layers.append(torch.nn.Linear(SIZES[i], SIZES[i + 1], dtype=dtype))
        if i + 2 < len(SIZES):
            layers.append(torch.nn.ReLU())
    return torch.nn.Sequential(*layers)


def compare(dtype: str, repeats: int) -> tuple[list[tuple[str, float, float]], bool]:
    """The rows (workload, torch seconds, metampc seconds) in `dtype`, and whether torch's fused
    Adam ran."""
    rng = np.random.default_rng(0)
    model = torch_model(TORCH_DTYPES[dtype])
    mlp = mlp_from_torch(model, dtype=dtype)

    def array(*shape: int) -> np.ndarray:
        return rng.normal(size=shape).astype(dtype)

    x1 = array(1, 8)
    x1t = torch.from_numpy(x1)
    xs, ys = array(20, 8), array(20, 3)
    xst, yst = torch.from_numpy(xs), torch.from_numpy(ys)
    sets = [(array(20, 8), array(20, 3), array(20, 8), array(20, 3)) for _ in range(10)]
    sets_t = [tuple(torch.from_numpy(a) for a in s) for s in sets]

    rows = []

    def row(name, torch_fn, ours_fn, repeats):
        t_torch = median_time(torch_fn, repeats)
        t_ours = median_time(ours_fn, repeats)
        rows.append((name, t_torch, t_ours))

    with torch.no_grad():
        row("forward_1", lambda: model(x1t), lambda: mlp.forward(x1), repeats * 10)
    row("jacobian_1", lambda: torch.func.jacrev(model)(x1t[0]), lambda: mlp.input_jacobian(x1[0]), repeats * 5)

    base = [p.detach().clone() for p in model.parameters()]
    base_params = mlp.params

    def torch_finetune(fused: bool) -> None:
        with torch.no_grad():
            for p, b in zip(model.parameters(), base):
                p.copy_(b)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3, fused=fused)
        for _ in range(20):
            opt.zero_grad()
            torch.nn.functional.mse_loss(model(xst), yst).backward()
            opt.step()

    def ours_finetune() -> None:
        mlp.set_params(base_params)
        mlp.fit(metampc.Adam(lr=1e-3), xs, ys, steps=20)

    fused_ok = True
    try:
        torch_finetune(True)
    except (RuntimeError, TypeError):
        fused_ok = False
    row("finetune_update", lambda: torch_finetune(fused_ok), ours_finetune, repeats // 4)
    names = [n for n, _ in model.named_parameters()]
    params = list(model.parameters())
    outer = torch.optim.Adam(params, lr=1e-3)

    def torch_maml() -> None:
        outer.zero_grad()
        losses = []
        for sx, sy, qx, qy in sets_t:
            out = torch.func.functional_call(model, dict(zip(names, params)), (sx,))
            grads = torch.autograd.grad(torch.nn.functional.mse_loss(out, sy), params, create_graph=True)
            fast = [p - 1e-2 * g for p, g in zip(params, grads)]
            out = torch.func.functional_call(model, dict(zip(names, fast)), (qx,))
            losses.append(torch.nn.functional.mse_loss(out, qy))
        torch.stack(losses).mean().backward()
        outer.step()

    maml = metampc.Maml(mlp, inner_lr=1e-2, outer_lr=1e-3, threads=1)
    row("maml_step", torch_maml, lambda: maml.meta_step_with_sets(mlp, sets), repeats // 4)
    return rows, fused_ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--dtype", choices=["float32", "float64", "both"], default="both")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for dtype in ["float32", "float64"] if args.dtype == "both" else [args.dtype]:
        rows, fused_ok = compare(dtype, args.repeats)
        print(f"torch {torch.__version__} (1 thread, {dtype}) vs metampc {metampc.__version__} ({dtype} Mlp); medians")
        print(f"{'workload':<18}{'torch':>14}{'metampc':>14}{'torch/metampc':>16}")
        for name, t_torch, t_ours in rows:
            print(f"{name:<18}{t_torch * 1e6:>11.1f} us{t_ours * 1e6:>11.1f} us{t_torch / t_ours:>15.1f}x")
        if not fused_ok:
            print("(torch's fused Adam is not available here; finetune_update used the default Adam)")
        print()


if __name__ == "__main__":
    main()
