"""Benchmark of the envelope-wide designs and their closed loop (issue 12).

    PYTHONPATH=. .venv/bin/python benchmarks/envelope.py [--fmus build/fmus] [--repeat 3] [--skip-fdi]

Prints:

* design time of the envelope controller (``design_envelope_controller``:
  9 x 4 level trims, Jacobians and LQI gains; best of ``--repeat``) and of
  its dense frozen-eigenvalue check (33 x 13 points);
* design time of the envelope-wide FDI model and filter bank
  (``python -m design fdi-model`` and ``fdi --decay-rate 1``: 11
  scheduling parameters, 2048 vertices), one run each (``--skip-fdi`` skips
  it);
* the real-time factor of the closed loop through the FMUs (wall clock and
  processor time of the stepping loop, best of ``--repeat``) and the cost
  per step of each FMU: the default scenario with the H-infinity controller
  and the same scenario (same faults, 120 s) with the envelope controller.

Asserts nothing: timings depend on the machine (a shared 2-core machine
drifts by a factor up to 1.5 within minutes: compare figures from one run).
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def best_of(repeat, fn):
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus", default=os.path.join("build", "fmus"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-fdi", action="store_true")
    args = ap.parse_args(argv)
    import numpy as np
    from design.control.envelope import design_envelope_controller, frozen_eigenvalues
    from harness.run import run_scenario
    from harness.scenario import load_scenario
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    rb = RigidBodyModel(load_aircraft("faser"))
    art = {}

    def design():
        art["a"] = design_envelope_controller(rb)
    t_design = best_of(args.repeat, design)
    t_frozen = best_of(1, lambda: frozen_eigenvalues(rb, art["a"], np.linspace(15, 34, 33), np.linspace(0, 3000, 13)))
    print(f"envelope controller design (9 x 4 trims, Jacobians, LQI): {t_design:.3f} s (best of {args.repeat})")
    print(f"frozen-eigenvalue check, 33 x 13 points: {t_frozen:.2f} s")
    if not args.skip_fdi:
        tmp = tempfile.mkdtemp(prefix="bench_envelope_")
        env = dict(os.environ, PYTHONPATH=REPO)
        for label, cmd in (("FDI model over the region (11 parameters)",
                            ["fdi-model", "--aircraft", "faser", "-o", f"{tmp}/m.json"]),
                           ("FDI filter bank (2048 vertices, decay rate 1)",
                            ["fdi", f"{tmp}/m.json", "-o", f"{tmp}/f.json", "--decay-rate", "1.0", "--quiet"])):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "design", *cmd], env=env, check=True, capture_output=True)
            print(f"{label}: {time.perf_counter() - t0:.1f} s (wall, one run, interpreter start included)")
    default = load_scenario(os.path.join(REPO, "harness", "scenarios", "default.toml"))
    variants = (("H-infinity, default scenario", default),
                ("envelope controller, same scenario", replace(default, controller="envelope",
                                                               name="default_envelope")))
    for label, sc in variants:
        best = None
        for _ in range(args.repeat):
            s = run_scenario(sc, tempfile.mkdtemp(prefix="bench_envelope_"), fmu_dir=args.fmus, progress=False,
                             log=None)
            if best is None or s["cpu_time_s"] < best["cpu_time_s"]:
                best = s
        cost = ", ".join(f"{k} {1e6 * v:.0f} us" for k, v in best["step_cost_s"].items())
        print(f"{label}: {best['realtime_factor']:.1f}x real time (wall), {best['cpu_realtime_factor']:.1f}x "
              f"(processor time); per step: {cost}")


if __name__ == "__main__":
    main()
