"""What the projection bank's decay rate lambda does to the designed thresholds, the per-kind detection delays and
the detectability bound, computed on the design runs of ``python -m harness thresholds`` (no new run).

    PYTHONPATH=. .venv/bin/python scripts/decay_rate_study.py build/thresholds/b747_projection \\
        harness/campaigns/thresholds_b747_projection_design.toml --rates 0.5 1 2

The bank's residual is r_k = a r_k-1 + (1 - a) v_k, a = exp(-lambda dt), where the innovation v_k = H d_k does
not depend on lambda (design.fdi.scheduled_projection: the rows of H are the least-norm ones blind to the other
channel, no wind weight) and the residual feeds nothing back into the loop. So v_k = (r_k - a r_k-1) / (1 - a) is
recovered exactly from each logged residual, and the residual of a bank with another rate lambda' is that v
filtered with a' = exp(-lambda' dt): the same flights, turbulence and noise. The first line per rate checks the
recursion (lambda' = lambda must give the logged residuals back). For each rate the design is redone as the
command does it (:func:`harness.thresholds.choose`, the campaign's rule and design rate) and the detectability
bound computed at the chosen (threshold, window) (:func:`harness.detectability.detectability_bound`).

``--slope-windows T ...``: the same design for a test matched to a step instead of the windowed RMS, the
least-squares slope of the integrated innovation over T s (:func:`slope_series`), on the thrust residual.

Reads WORK/design_runs.pkl (written by the command under build/) and the campaign file; prints a markdown table.
"""
import argparse
import math
import os
import sys

import numpy as np


def innovation(r, step, rate):
    """The bank's innovation v_k = (r_k - a r_k-1) / (1 - a) (the residual's unit) from a logged residual of decay
    rate ``rate`` (1/s); v_0 = r_0."""
    r = np.asarray(r, dtype=float)
    a = math.exp(-rate * step)
    v = np.empty_like(r)
    v[0] = r[0]
    v[1:] = (r[1:] - a * r[:-1]) / (1.0 - a)
    return v


def slope_series(r, step, rate, window):
    """The step-matched alternative to the RMS test: the least-squares slope (per second) of the integrated
    innovation S_k = dt sum_j<=k v_j over the last round(window / dt) samples (0 before the first full window).
    A bias b from t0 on adds b (t - t0) to S, so the slope reads b once the window lies after t0; the noise of
    the airspeed's difference quotient enters S once, not per step. ndarray (n,), the residual's unit."""
    S = np.cumsum(innovation(r, step, rate)) * step
    n = int(round(window / step))
    j = np.arange(n) - (n - 1) / 2.0
    w = j / np.sum(j * j) / step
    out = np.zeros_like(S)
    out[n - 1:] = np.convolve(S, w[::-1], mode="valid")
    return out


def refilter(r, step, rate, new_rate):
    """The residual of a bank of decay rate ``new_rate`` (1/s) from the logged one of rate ``rate``: ndarray."""
    r = np.asarray(r, dtype=float)
    b = math.exp(-new_rate * step)
    v = innovation(r, step, rate)
    from scipy.signal import lfilter
    out = np.empty_like(r)
    out[0] = r[0]
    out[1:], _ = lfilter([1.0 - b], [1.0, -b], v[1:], zi=[b * r[0]])
    return out


def rerated(runs, rate, new_rate):
    """Copies of the design runs with every residual re-filtered at ``new_rate``."""
    out = []
    for run in runs:
        q = dict(run)
        q["residuals"] = {c: refilter(x, run["step"], rate, new_rate) for c, x in run["residuals"].items()}
        out.append(q)
    return out


def kind_cells(row):
    """The table cells "detected of runs, median delay (s)" of one candidate row of harness.thresholds.choose,
    for bias, loss of effectiveness and stuck ("-" for a kind the design has not on the residual)."""
    cells = []
    for kind in ("bias", "loss_of_effectiveness", "stuck"):
        n = row.get("fault_runs_by_kind", {}).get(kind, 0)
        d = row.get("median_delay_by_kind_s", {}).get(kind)
        cells.append("-" if not n else f"{row['detected_by_kind'][kind]} of {n}, {'-' if d is None else f'{d:.2f}'}")
    return cells


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("work", help="the --work folder of python -m harness thresholds (its design_runs.pkl)")
    p.add_argument("campaign", help="the design campaign file (rule, design rate, target)")
    p.add_argument("--rate", type=float, default=None, help="the bank's decay rate, 1/s (default: the aircraft's)")
    p.add_argument("--rates", type=float, nargs="+", default=[0.5, 1.0, 2.0], help="rates to study, 1/s")
    p.add_argument("--slope-windows", type=float, nargs="*", default=[],
                   help="windows (s) of the least-squares slope test (slope_series) to study on the thrust residual")
    args = p.parse_args(argv)
    from design.fdi.longitudinal_projection import DECAY_RATE
    from harness.campaign_file import CampaignError, load_campaign
    from harness.detectability import detectability_bound
    from harness.thresholds import DESIGN_RUNS_FILE, choose, load_design_runs, meets_delay
    try:
        campaign = load_campaign(args.campaign)
        runs = load_design_runs(os.path.join(args.work, DESIGN_RUNS_FILE))
    except (CampaignError, OSError) as err:
        sys.stderr.write(f"decay_rate_study: {err}\n")
        return 2
    rate = args.rate or DECAY_RATE[campaign.raw["aircraft"]]
    fdi = campaign.raw.get("fdi", {})
    rule = fdi.get("threshold_rule", "max")
    design_rate = float(fdi.get("design_false_alarms_per_hour", campaign.target_false_alarms_per_hour))
    channels = sorted(runs[0]["residuals"])
    back = max(float(np.max(np.abs(refilter(r["residuals"][c], r["step"], rate, rate) - r["residuals"][c])))
               for r in runs for c in channels)
    print(f"design runs {len(runs)}, logged rate {rate:g} 1/s, rule {rule}, design rate {design_rate:g} per hour; "
          f"re-filtered at the logged rate: largest difference {back:.3g}")
    print()
    print("| lambda (1/s) | residual | window (s) | threshold | bias: detected, median (s) | loss: detected, "
          "median (s) | stuck: detected, median (s) | meets 2 s |")
    print("|---|---|---|---|---|---|---|---|")
    bounds = {}
    for lam in args.rates:
        mine = rerated(runs, rate, lam)
        chosen, table = choose(mine, channels, campaign.target_false_alarms_per_hour, rule=rule,
                               design_rate=design_rate)
        for c in channels:
            for row in table[c]:
                cells = kind_cells(row)
                mark = "*" if row["window_s"] == chosen[c]["window"] else ""
                print(f"| {lam:g} | {c} | {row['window_s']:g}{mark} | {row['threshold']:.4g} | "
                      + " | ".join(cells) + f" | {'yes' if meets_delay(row) else 'no'} |")
        bounds[lam] = (chosen, detectability_bound(mine, chosen))
    print()
    print("| lambda (1/s) | residual | window (s) | threshold | bias bound (P 0.8, 20 s) | loss bound (P 0.9) |")
    print("|---|---|---|---|---|---|")
    for lam, (chosen, bound) in bounds.items():
        for c in channels:
            o = bound[c]["overall"]
            print(f"| {lam:g} | {c} | {chosen[c]['window']:g} | {chosen[c]['threshold']:.4g} | {o['bias']:.4g} | "
                  f"{o['loss_of_effectiveness']:.4g} |")
    if args.slope_windows:
        # the slope test's threshold by the same rule at the same per-residual rate (the design rate shared by
        # the bank's residuals): |x| is the test's rms at window 0
        per = design_rate / len(channels)
        print()
        print(f"Least-squares slope test on the thrust innovation (rule {rule}, {per:g} per hour):")
        print()
        print("| slope window (s) | threshold | bias: detected, median (s) | loss: detected, median (s) | stuck: "
              "detected, median (s) | bias bound (P 0.8, 20 s) |")
        print("|---|---|---|---|---|---|")
        for T in args.slope_windows:
            mine = []
            for run in runs:
                q = dict(run)
                q["residuals"] = {"thrust": slope_series(run["residuals"]["thrust"], run["step"], rate, T)}
                mine.append(q)
            chosen, table = choose(mine, ["thrust"], campaign.target_false_alarms_per_hour, windows=(0.0,),
                                   rule=rule, design_rate=per)
            row = table["thrust"][0]
            cells = kind_cells(row)
            b = detectability_bound(mine, chosen)["thrust"]["overall"]["bias"]
            print(f"| {T:g} | {row['threshold']:.4g} | " + " | ".join(cells) + f" | {b:.4g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
