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

from design.flight.linearize import jacobians
from design.flight.locus import PAPER_SPEED_RANGE, trim_locus
from design.flight.trim import trim
from models.aircraft_data import load_aircraft
from models.plant import AircraftPlant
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
    # The plant as the aircraft FMU calls it: one step_rk4 (dt 0.01 s, 1 substep) and the outputs per
    # communication step; fixed state, and along a trajectory (elevator step: the state keeps changing).
    plant = AircraftPlant(model.data)
    xp = np.concatenate((point.x, point.u[1:], point.u[:1]))
    up = plant.hold_commands(xp)
    t_step = best_of(lambda: plant.step_rk4(xp, up, None, 0.01, 1), 5000)
    t_out = best_of(lambda: plant.output_values(xp), 5000)
    t_outd = best_of(lambda: plant.outputs(xp), 5000)

    def fmu_pattern(n=500):
        xk, uk = xp, up + np.r_[0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0]
        for _ in range(n):
            xk = plant.step_rk4(xk, uk, None, 0.01, 1)
            plant.output_values(xk)
    t_pair = best_of(fmu_pattern, 1) / 500
    t_trim = best_of(lambda: trim(model, 25.0, 100.0), 20, repeat=3)
    t_jac = best_of(lambda: jacobians(model, point.x, point.u), 200, repeat=3)
    speeds = np.linspace(*PAPER_SPEED_RANGE, 30)
    altitudes = np.linspace(0.0, 3000.0, 20)
    t0 = time.perf_counter()
    points = trim_locus(model, speeds, altitudes, thrust_limit="none", progress=False)
    t_locus = time.perf_counter() - t0
    print(f"derivative evaluation (12 states): {t_deriv * 1e6:8.1f} us   (target <= 50 us)")
    print(f"plant step_rk4 (dt 0.01 s, 1 substep): {t_step * 1e6:6.1f} us")
    print(f"plant output_values / outputs (dict): {t_out * 1e6:6.1f} / {t_outd * 1e6:.1f} us")
    print(f"plant step_rk4 + output_values along a trajectory: {t_pair * 1e6:6.1f} us per communication step")
    print(f"one trim (Brent + residual check): {t_trim * 1e3:8.2f} ms")
    print(f"one complex-step Jacobian (A, B):  {t_jac * 1e3:8.2f} ms")
    print(f"locus 30 speeds x 20 altitudes (0-3000 m) with linearisation and modes: "
          f"{t_locus:6.2f} s for {len(points)} points ({t_locus / len(points) * 1e3:.1f} ms/point)")


if __name__ == "__main__":
    main()
