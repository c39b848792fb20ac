"""Benchmark of the foundation: derivative evaluation, one trim, the locus with linearisation.

Run from the repository root (after ./run-tests.sh or ./run-demo.sh created .venv):

    PYTHONPATH=. .venv/bin/python benchmarks/foundation.py

Prints figures; asserts nothing (timings depend on the machine). Target from
the foundation issue: one derivative evaluation <= 50 us, since it runs in
the plant FMU at every integration stage.
"""
import time
import timeit

import numpy as np

from design.linearize import jacobians
from design.locus import PAPER_SPEED_RANGE, trim_locus
from design.trim import trim
from models.aircraft_data import load_aircraft
from models.rigid_body import RigidBodyModel


def best_of(fn, number, repeat=5):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main():
    model = RigidBodyModel(load_aircraft("faser"))
    point = trim(model, 25.0, 100.0)
    x = point.x.copy()
    x[[2, 3, 5, 6]] = [0.02, 0.1, -0.05, 0.1]     # off-trim, lateral motion active
    u = point.u.copy()
    t_deriv = best_of(lambda: model.derivatives(x, u), 20000)
    t_trim = best_of(lambda: trim(model, 25.0, 100.0), 20, repeat=3)
    t_jac = best_of(lambda: jacobians(model, point.x, point.u), 200, repeat=3)
    speeds = np.linspace(*PAPER_SPEED_RANGE, 30)
    altitudes = np.linspace(0.0, 3000.0, 20)
    t0 = time.perf_counter()
    points = trim_locus(model, speeds, altitudes, thrust_limit="none", progress=False)
    t_locus = time.perf_counter() - t0
    print(f"derivative evaluation (12 states): {t_deriv * 1e6:8.1f} us   (target <= 50 us)")
    print(f"one trim (Brent + residual check): {t_trim * 1e3:8.2f} ms")
    print(f"one complex-step Jacobian (A, B):  {t_jac * 1e3:8.2f} ms")
    print(f"locus 30 speeds x 20 altitudes (0-3000 m) with linearisation and modes: "
          f"{t_locus:6.2f} s for {len(points)} points ({t_locus / len(points) * 1e3:.1f} ms/point)")


if __name__ == "__main__":
    main()
