"""Benchmark of Fujimori's descriptor polytopic design (issue 3).

Run from the repository root:

    PYTHONPATH=. .venv/bin/python benchmarks/polytopic.py [--grid 50] [--max-g 5]

Prints figures; asserts nothing (timings depend on the machine and its load).

1. Synthesis time against the number of scheduling parameters g = 2..5
   (2^g vertices, 2^g + 2^g (2^g - 1)/2 LMIs of size 9): the FASER
   longitudinal model of Eq. (38) scheduled on H and V, then also on the mass
   m (f = 1/m, +-10 %), the pitch inertia Iyy (f = 1/Iyy, +-10 %) and Cm_alpha
   (f = Cm_alpha, +-20 %). Every entry of the transformed matrices is then a
   product of rho, V, 1/m, 1/Iyy and Cm_alpha, each to the power 0 or 1, so
   Theorem 1 applies (its assumption check runs and is included in the
   "polytope" time). "solve" is the cvxpy/CLARABEL call; "checks" are the
   re-evaluated LMIs and the closed-loop eigenvalue grid.
2. Map time on the grid x grid mesh: the full maps of design/polytopic_maps.py
   (three nu-gaps and six stability margins per point) for FASER and B747,
   longitudinal and lateral, and the descriptor-polytope nu-gap alone.
"""
import argparse
import dataclasses
import time

import numpy as np

from design.polytopic.aircraft_lpv import longitudinal_matrices, transformation
from design.polytopic.synthesis import synthesize_gain_scheduled
from design.numerics.nugap import nugap
from design.polytopic.polytope import DescriptorLPV, SchedulingParameter, descriptor_polytope
from design.polytopic.design import build_design
from design.polytopic.maps import compute_maps, full_state_realisation, map_grid
from design.flight.stability_derivatives import DEFAULT_REGIONS, faser_derivatives, faser_model
from models.atmosphere import density


def extended_lpv(derivs, region, g):
    """FASER longitudinal, transformed (Eq. 38), scheduled on the first g of (H, V, m, Iyy, Cm_alpha)."""
    m0, I0, c0 = derivs.mass.mass, derivs.mass.Iyy, derivs.lon.Cmalpha
    params = [SchedulingParameter("H", region.h_min, region.h_max, density, "rho(H)", "m"),
              SchedulingParameter("V", region.v_min, region.v_max, lambda v: v, "V", "m/s"),
              SchedulingParameter("m", 0.9 * m0, 1.1 * m0, lambda x: 1.0 / x, "1/m", "kg"),
              SchedulingParameter("Iyy", 0.9 * I0, 1.1 * I0, lambda x: 1.0 / x, "1/Iyy", "kg m^2"),
              SchedulingParameter("Cma", 1.2 * c0, 0.8 * c0, lambda x: x, "Cm_alpha", "1/rad")][:g]
    Tx, Tu = transformation("longitudinal")

    def matrices(theta):
        values = dict(zip(("H", "V", "m", "Iyy", "Cma"), theta))
        mass = dataclasses.replace(derivs.mass, mass=values.get("m", m0), Iyy=values.get("Iyy", I0))
        lon = dataclasses.replace(derivs.lon, Cmalpha=values.get("Cma", c0))
        d = dataclasses.replace(derivs, mass=mass, lon=lon)
        HV = np.array([values["H"], values["V"]])
        E, A, B = longitudinal_matrices(d, density(values["H"]), values["V"])
        return E @ Tx(HV), A @ Tx(HV), B @ Tu(HV)
    return DescriptorLPV(matrices, params)


def synthesis_table(max_g):
    region = DEFAULT_REGIONS["faser"]
    derivs = faser_derivatives(faser_model(), *region.center)
    print("synthesis time against the number of scheduling parameters (FASER longitudinal, GS-dsc, CLARABEL)")
    print(f"{'g':>2} {'vertices':>8} {'LMIs':>6} {'polytope s':>10} {'solve s':>8} {'total s':>8} "
          f"{'cost bound':>11} {'max Re(cl)':>11}")
    for g in range(2, max_g + 1):
        t0 = time.perf_counter()
        poly = descriptor_polytope(extended_lpv(derivs, region, g))
        t1 = time.perf_counter()
        ctrl = synthesize_gain_scheduled(poly, 0.1, 1.0, name=f"g={g}", n_check=5 if g > 2 else 21)
        t2 = time.perf_counter()
        N = poly.n_vertices
        print(f"{g:>2} {N:>8} {N + N * (N - 1) // 2:>6} {t1 - t0:>10.2f} {ctrl.solve_time:>8.2f} {t2 - t0:>8.2f} "
              f"{ctrl.cost_bound:>11.4g} {ctrl.checks['design_closed_loop_max_real_part']:>11.4f}")


def map_table(n):
    print(f"\nmap time on the {n} x {n} grid (all maps: 3 nu-gaps + 6 margins per point)")
    model = faser_model()
    for aircraft in ("faser", "b747"):
        for axis in ("longitudinal", "lateral"):
            design = build_design(aircraft, axis, model=model if aircraft == "faser" else None)
            t0 = time.perf_counter()
            maps = compute_maps(design, n=n, progress=False)
            dt = time.perf_counter() - t0
            worst = max(maps["nugap"]["DSC"].ravel())
            print(f"  {aircraft:5s} {axis:12s} {dt:7.1f} s ({1e3 * dt / n ** 2:5.2f} ms/point), "
                  f"max nu-gap of the descriptor polytope {worst:.2e}")
    design = build_design("faser", "longitudinal", model=model, synthesize=False)
    H, V = map_grid(design.region, n)
    t0 = time.perf_counter()
    for h in H:
        for v in V:
            th = np.array([h, v])
            nugap(full_state_realisation(*design.design_model("DSC", th), "DSC"), full_state_realisation(*design.plant(th), "LPV"))
    dt = time.perf_counter() - t0
    print(f"  descriptor-polytope nu-gap alone (FASER longitudinal): {dt:.1f} s ({1e3 * dt / n ** 2:.2f} ms/point)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=50)
    parser.add_argument("--max-g", type=int, default=5)
    args = parser.parse_args()
    synthesis_table(args.max_g)
    map_table(args.grid)


if __name__ == "__main__":
    main()
