"""What sets a thrust residual's fault-free floor: sensor noise and the plant's model error, from design runs.

    PYTHONPATH=. .venv/bin/python scripts/thrust_residual_floor.py WORK CAMPAIGN.toml [--residual thrust] [--after 20]

Reads the design runs ``python -m harness thresholds CAMPAIGN.toml --work WORK`` kept (``WORK/design_runs.pkl``)
and the campaign's sampled parameters (the same seeds: ``Campaign.parameters``), and prints for the fault-free
runs, after ``--after`` s:

* the least-squares fit of each run's mean residual on (aero_scale - 1) and (mass_scale - 1): a plant whose
  aerodynamic coefficients are scaled by (1 + e) has its drag scaled too, which the nominal filter reads as a
  thrust offset of about -e x the drag at trim (the trim thrust);
* the residual's standard deviation about its mean, per turbulence level, against the noise floor
  m x lambda x sigma_V (mass, the bank's decay rate, the airspeed noise: the airspeed's difference quotient).
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None):
    from harness.campaign_file import load_campaign
    from harness.thresholds import DESIGN_RUNS_FILE, load_design_runs
    from models.aircraft_data import load_aircraft
    from models.sensors import NOMINAL_NOISE_STD
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("work")
    p.add_argument("campaign")
    p.add_argument("--residual", default="thrust")
    p.add_argument("--after", type=float, default=20.0, help="s: ignore the start of each run")
    p.add_argument("--decay-rate", type=float, default=None, help="1/s, the bank's (default: FASER 1, 747 0.5)")
    args = p.parse_args(argv)
    campaign = load_campaign(args.campaign)
    runs = load_design_runs(os.path.join(args.work, DESIGN_RUNS_FILE))
    rows = []
    for r in runs:
        if r["faults"]:
            continue
        q = campaign.parameters(r["run_id"])
        keep = r["time"] >= args.after
        x = np.asarray(r["residuals"][args.residual])[keep]
        rows.append((q["aero_scale"] - 1.0, q["mass_scale"] - 1.0, q["turbulence"], float(x.mean()), float(x.std())))
    if not rows:
        raise SystemExit("no fault-free design run")
    a = np.array([(e, m, mu) for e, m, _, mu, _ in rows])
    coef, *_ = np.linalg.lstsq(np.c_[a[:, 0], a[:, 1], np.ones(len(a))], a[:, 2], rcond=None)
    fit = np.c_[a[:, 0], a[:, 1], np.ones(len(a))] @ coef
    print(f"{len(rows)} fault-free design runs of {campaign.name}, residual.{args.residual} after {args.after:g} s")
    print(f"mean = {coef[0]:.4g} x (aero_scale - 1) + {coef[1]:.4g} x (mass_scale - 1) + {coef[2]:.4g} "
          f"(correlation with aero_scale {np.corrcoef(a[:, 0], a[:, 2])[0, 1]:.3f}; rms misfit "
          f"{np.sqrt(np.mean((fit - a[:, 2]) ** 2)):.4g})")
    e_max = float(np.max(np.abs(a[:, 0])))
    print(f"largest |mean|: {np.max(np.abs(a[:, 2])):.4g} (aero_scale within +-{e_max:.3f}: "
          f"{abs(coef[0]) * e_max:.4g} from the fit)")
    data = load_aircraft(campaign.raw["aircraft"])
    lam = args.decay_rate or (0.5 if campaign.raw["aircraft"] == "b747" else 1.0)
    floor = data.mass * lam * NOMINAL_NOISE_STD["V"]
    print(f"noise floor m lambda sigma_V = {data.mass:.6g} kg x {lam:g} 1/s x {NOMINAL_NOISE_STD['V']:g} m/s = {floor:.4g}")
    for level in ("none", "light", "moderate"):
        s = [sd for _, _, lv, _, sd in rows if lv == level]
        if s:
            print(f"  {level}: {len(s)} runs, std about the mean median {np.median(s):.4g}, largest {max(s):.4g}")


if __name__ == "__main__":
    main()
