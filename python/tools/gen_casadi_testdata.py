"""Writes the CasADi-generated C of the paper's nominal cart-pole and quadrotor into
``crates/metampc-dynamics/tests/data/`` (``cartpole_casadi.c``, ``quadrotor_casadi.c``): the test
data of the Rust ``CompiledModel`` tests and of the ``mpc/cartpole_casadi_step`` bench, which
must build without Python. The code is exactly what ``Dynamics.from_casadi`` compiles
(``metampc.casadi.generate_c``), for ``metampc.casadi.cartpole_function`` and
``quadrotor_function`` with the nominal parameters of ``CartPoleParams::nominal()`` and
``QuadrotorParams::nominal()``.

Run from the repository root after ``scripts/setup-python.sh``:
``.venv/bin/python python/tools/gen_casadi_testdata.py``.
"""

from __future__ import annotations

from pathlib import Path

import casadi

from metampc.casadi import cartpole_function, generate_c, quadrotor_function

OUT = Path(__file__).resolve().parents[2] / "crates" / "metampc-dynamics" / "tests" / "data"


def main() -> None:
    # The nominal parameters exactly as Rust computes them (true values times the ratios).
    cart = cartpole_function(cart_mass=1.0 * 0.66, pole_mass=0.1 * 0.66, half_length=0.5 * 0.66)
    quad = quadrotor_function(mass=0.027 * 0.66, inertia=1.4e-5 * 0.8)
    version = getattr(casadi, "__version__", "?")
    for name, f in (("cartpole", cart), ("quadrotor", quad)):
        path = OUT / f"{name}_casadi.c"
        header = (
            f"/* Test data: CasADi {version}'s code for the nominal {name} of metampc "
            "(python/tools/gen_casadi_testdata.py). */\n"
        )
        path.write_text(header + generate_c(f))
        print(f"wrote {path} ({path.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
