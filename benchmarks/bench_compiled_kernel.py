"""What a compiled kernel buys the emulated world (issue 16 goal 1: "compiled kernels only where pure Python
cannot reach the goal, measured both ways"), side by side in one run.

Not a test, and numba is not a dependency: ``pip install numba`` first, then
``python benchmarks/bench_compiled_kernel.py [--steps 200000]``.

The kernel is the world's equation of motion, thesis eq. 2.11 without dissipation
(:func:`vehicle_emulator.world.dynamics.full_dynamics_derivative`, the reference form), compiled by numba from
its own source (``numba.njit`` of the same function object: nothing is rewritten for the compiler).  Printed:

* the CPU cost of ``import numba`` (a fresh interpreter with numpy against one that also imports numba);
* the first call's JIT compilation (CPU s; ``cache=False``, what a fresh process pays);
* one RK4 step (four derivatives, fixed force) as the world takes it today (``RigidBody._rk4``, written out in
  floats), and as four calls of the interpreted and of the compiled reference function: µs per step;
* one compiled RK4 step per call from Python (what a compiled ``_rk4`` would give the world as it is);
* the 1 kHz physics grid run entirely inside compiled code (the best case: no Python between steps).

The world's share of a mission and the 50x budget are in ``bench_emulator.py``'s output.
"""
from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from vehicle_emulator.world.dynamics import RigidBody, full_dynamics_derivative  # noqa: E402

M, D, J = 1.2, 0.32, 0.02          # kg, m, kg m^2: the order of the thesis's craft (Table 4.x values not needed)
FX, FY, H = 1.0, 0.2, 0.001        # N, N, s


def child_cpu(code: str) -> float:
    """CPU s (user + system) of ``python -c code`` in a fresh interpreter."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)


def rk4_with(deriv, s, fx, fy, h):
    """One RK4 step of ``deriv(state, fx, fy, m, d, J)`` (the classic four stages, force held)."""
    k1 = deriv(s, fx, fy, M, D, J)
    k2 = deriv(tuple(a + 0.5 * h * b for a, b in zip(s, k1)), fx, fy, M, D, J)
    k3 = deriv(tuple(a + 0.5 * h * b for a, b in zip(s, k2)), fx, fy, M, D, J)
    k4 = deriv(tuple(a + h * b for a, b in zip(s, k3)), fx, fy, M, D, J)
    return tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))


def per_step_us(step, n: int) -> float:
    t0 = time.process_time()
    step(n)
    return (time.process_time() - t0) / n * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000)
    a = ap.parse_args()
    try:
        import numba
    except ImportError:
        print("numba is not installed (pip install numba): nothing to compare")
        return 0
    n = a.steps
    base = child_cpu("import numpy")
    with_numba = child_cpu("import numpy, numba")
    print(f"numba {numba.__version__}: import numba {with_numba - base:.3f} CPU s over numpy's "
          f"(a fresh interpreter; issue 16's start-up goal is 0.5 CPU s in all)")

    compiled = numba.njit(cache=False)(full_dynamics_derivative)
    s0 = (0.24, -0.12, 0.01, 0.0, 0.0, 0.0)
    t0 = time.process_time()
    compiled(s0, FX, FY, M, D, J)
    print(f"JIT of eq. 2.11's derivative on its first call: {time.process_time() - t0:.3f} CPU s")

    @numba.njit(cache=False)
    def grid(s, fx, fy, h, n_steps):
        px, py, pi, x, y, th = s
        for _ in range(n_steps):
            k1 = compiled((px, py, pi, x, y, th), fx, fy, M, D, J)
            k2 = compiled((px + 0.5 * h * k1[0], py + 0.5 * h * k1[1], pi + 0.5 * h * k1[2], x + 0.5 * h * k1[3],
                           y + 0.5 * h * k1[4], th + 0.5 * h * k1[5]), fx, fy, M, D, J)
            k3 = compiled((px + 0.5 * h * k2[0], py + 0.5 * h * k2[1], pi + 0.5 * h * k2[2], x + 0.5 * h * k2[3],
                           y + 0.5 * h * k2[4], th + 0.5 * h * k2[5]), fx, fy, M, D, J)
            k4 = compiled((px + h * k3[0], py + h * k3[1], pi + h * k3[2], x + h * k3[3], y + h * k3[4],
                           th + h * k3[5]), fx, fy, M, D, J)
            px += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            py += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            pi += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            x += h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
            y += h / 6.0 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
            th += h / 6.0 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        return px, py, pi, x, y, th

    grid(s0, FX, FY, H, 1)                                 # compiled outside the timing

    body = RigidBody(M, D, J)
    body.px, body.py, body.pi = s0[:3]

    def world_rk4(k):
        for _ in range(k):
            body.px, body.py, body.pi, body.x, body.y, body.th = body._rk4(H, FX, FY)

    def reference(k, deriv=full_dynamics_derivative):
        s = s0
        for _ in range(k):
            s = rk4_with(deriv, s, FX, FY, H)
        return s

    def one_compiled_step(k):
        s = s0
        for _ in range(k):
            s = grid(s, FX, FY, H, 1)

    rows = [("the world's RK4 today (RigidBody._rk4, floats written out)", per_step_us(world_rk4, n)),
            ("RK4 of the interpreted eq. 2.11 function", per_step_us(reference, n)),
            ("RK4 of the compiled eq. 2.11 function, stages in Python", per_step_us(lambda k: reference(k, compiled), n)),
            ("one compiled RK4 step per call from Python (a compiled _rk4)", per_step_us(one_compiled_step, n)),
            ("the whole grid in compiled code (no Python between steps)", per_step_us(lambda k: grid(s0, FX, FY, H, k), n))]
    print(f"\n{'one 1 ms RK4 step, force held':62s} {'µs/step':>8s} {'vs today':>9s}")
    for name, us in rows:
        print(f"{name:62s} {us:8.2f} {rows[0][1] / us:8.1f}x")
    # the reference forms agree (the same equation): the compiled grid against the interpreted one
    a_ = reference(1000)
    b_ = grid(s0, FX, FY, H, 1000)
    print(f"\nafter 1 s: interpreted and compiled states differ by at most "
          f"{max(abs(u - v) for u, v in zip(a_, b_)):.1e} (same equation, floating-point order)")
    print(f"the world steps the grid 1,000 times a simulated second: its RK4 alone costs {rows[0][1]:.2f} ms of CPU "
          f"per simulated second today, {rows[3][1]:.2f} ms compiled and called step by step, {rows[4][1]:.3f} ms "
          f"with the whole grid compiled -- which needs the motor, servo, thrust table, sensors and events that run "
          f"between the steps today compiled too")
    if not all(math.isfinite(v) for v in b_):
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
