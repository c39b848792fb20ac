"""Benchmark of the quasi-LPV designs (design.qlpv.methods): design time for 10x10, 20x20 and 40x40 grids.

Run from the repository root:

    PYTHONPATH=. .venv/bin/python benchmarks/qlpv.py [--grids 10x10 20x20 40x40] [--repeat 3]

Prints figures; asserts nothing. Target of the issue: Shin's method on 20x20
in under 10 s. "Design time" = building the grid (trims at the grid speeds,
their Jacobians, Eq. 4 references) plus the model: for Shin's method the
particular solutions, the Hurwitz centres and the one LP over the grid
(cvxpy compile + CLARABEL). Best of ``--repeat`` runs (the machine may be
shared). The extended-stability simulations and the Lyapunov LMI are not part
of the design and are timed separately for 10x10.
"""
import argparse
import time

import numpy as np

from design.qlpv import methods as qlpv
from design.numerics.lyapunov import common_lyapunov
from design.qlpv.grid import longitudinal_grid, parse_grid_spec
from models.aircraft_data import load_aircraft
from models.rigid_body import RigidBodyModel


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grids", nargs="+", default=["10x10", "20x20", "40x40"])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    model = RigidBodyModel(load_aircraft("faser"))
    print(f"{'grid':>6} {'method':>17} {'best s':>8} {'grid s':>7} {'LP s':>6} {'not Hurwitz':>11} {'A_p unstable':>12}")
    for spec in args.grids:
        nV, nA = parse_grid_spec(spec)
        for method in qlpv.METHODS:
            best, parts = np.inf, None
            for _ in range(args.repeat):
                g, t_grid = timed(lambda: longitudinal_grid(model, nV, nA))
                if method == "shin":
                    q, t_model = timed(lambda: qlpv.shin_model(g))
                elif method == "jacobian":
                    q, t_model = timed(lambda: qlpv.jacobian_set(g))
                else:
                    q, t_model = timed(lambda: qlpv.single_reference(g))
                if t_grid + t_model < best:
                    best, parts = t_grid + t_model, (t_grid, q.info.get("lp_time_s", 0.0), q)
            s = qlpv.summarize(parts[2])
            target = "   (target < 10 s)" if (method == "shin" and spec == "20x20") else ""
            print(f"{spec:>6} {method:>17} {best:8.2f} {parts[0]:7.2f} {parts[1]:6.2f} {s['A_not_hurwitz']:>11} "
                  f"{s.get('A_p_unstable', '-'):>12}{target}")
    g = longitudinal_grid(model, 10, 10)
    (mask, res), t_els = timed(lambda: qlpv.extended_stability_mask(g))
    print(f"extended-stability simulations 10x10 (design.flight.extended_stability): {t_els:.1f} s, "
          f"{int(mask.sum())}/{g.n_points} stable")
    q = qlpv.shin_model(g)
    lyap, t_lyap = timed(lambda: common_lyapunov(q.A))
    print(f"common-Lyapunov LMI (Lemma 1) 10x10, shin: {t_lyap:.2f} s, feasible: {lyap['feasible']}")


if __name__ == "__main__":
    main()
