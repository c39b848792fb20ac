"""The tail rule's choice over a grid of design rates and per-residual shares, from saved design runs only.

    PYTHONPATH=. .venv/bin/python scripts/threshold_shares.py harness/campaigns/thresholds_faser_full_design.toml \
        build/thresholds/faser_full4/design_runs.pkl --rates 0.05,0.075,0.1 \
        --shares "right_aileron+left_aileron=2,rudder=2" --shares "right_aileron+left_aileron=4,rudder=4"

For each (total design rate, shares) it prints what ``python -m harness thresholds`` would choose
(:func:`harness.thresholds.choose`, the same windows, tail fit and delay criterion) and the design detection and
median delay per residual and fault kind. The rms series and the tail inputs do not depend on the rate, so they
are computed once per residual and window; the script checks its choice against ``choose`` itself for the
first option. Design runs only: it reads nothing of any evaluation campaign.
"""
import argparse
import sys

import numpy as np


def prepare(runs, channels, windows):
    """{(c, T): (peaks, steps, hours, faults)}: the tail inputs and, per fault on c, (kind, start time, times,
    the running maximum of the rms over its detection window)."""
    from design.fdi.alarm import rms_series
    from harness.metrics import excused_mask, residual_of
    from harness.thresholds import _Fault, rising_steps
    out = {}
    for c in channels:
        for T in windows:
            peaks, steps, hours, faults = [], [], 0.0, []
            for run in runs:
                t = np.asarray(run["time"])
                fl = [_Fault(*f) for f in run["faults"]]
                rms = rms_series(run["residuals"][c], run["step"], T)
                nominal = ~excused_mask(t, fl, c, run["grace"])
                if nominal.any():
                    peaks.append(float(rms[nominal].max()))
                    steps.append(rising_steps(rms, nominal))
                    hours += float(np.count_nonzero(nominal)) * run["step"] / 3600.0
                for f, kind in zip(fl, run.get("fault_kinds") or [None] * len(fl)):
                    if residual_of(f.channel, [c]) is None:
                        continue
                    w = (t >= f.start) & (t < f.stop + run["grace"])
                    faults.append((kind, f.start, t[w], np.maximum.accumulate(rms[w]) if w.any() else rms[w]))
            out[(c, T)] = (peaks, steps, hours, faults)
    return out


def option(prep, channels, windows, rate, shares):
    """The choice at one (rate, shares): {c: (threshold, window, rows)} with the rows as choose's table has them
    (threshold, detection probability, median delay, per-kind counts and medians)."""
    from harness.thresholds import fast_windows, residual_rates, tail_threshold
    rates = residual_rates(rate, channels, shares)
    chosen = {}
    for c in channels:
        rows = []
        for T in windows:
            peaks, steps, hours, faults = prep[(c, T)]
            tau, _ = tail_threshold(peaks, steps, hours, rates[c])
            delays, by_kind, n_kind = [], {}, {}
            for kind, start, t, cmax in faults:
                n_kind[kind] = n_kind.get(kind, 0) + 1
                by_kind.setdefault(kind, [])
                i = int(np.searchsorted(cmax, tau, side="right"))
                if i < cmax.size:
                    delays.append(float(t[i] - start))
                    by_kind[kind].append(delays[-1])
            row = {"window_s": T, "threshold": tau, "fault_runs": len(faults), "detected": len(delays),
                   "detection_probability": len(delays) / len(faults) if faults else None,
                   "median_delay_s": float(np.median(delays)) if delays else None,
                   "fault_runs_by_kind": dict(sorted(n_kind.items())),
                   "detected_by_kind": {k: len(v) for k, v in sorted(by_kind.items())},
                   "median_delay_by_kind_s": {k: float(np.median(v)) if v else None for k, v in sorted(by_kind.items())}}
            rows.append(row)
        pool = fast_windows(rows) or rows
        best = max(pool, key=lambda r: ((r["detection_probability"] or 0.0), -r["threshold"], -r["window_s"]))
        chosen[c] = (best["threshold"], best["window_s"], best)
    return chosen


def parse_shares(text):
    if not text or text == "equal":
        return None
    out = {}
    for part in text.split(","):
        k, v = part.split("=")
        out[k.strip()] = float(v)
    return out


def main(argv=None):
    from harness.campaign_file import CampaignError, load_campaign
    from harness.thresholds import WINDOWS, check_design_runs, choose, load_design_runs
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("campaign", help="the design campaign file")
    p.add_argument("design_runs", help="its design_runs.pkl (python -m harness thresholds --work DIR)")
    p.add_argument("--rates", default="0.05", help="total design rates per hour, comma-separated")
    p.add_argument("--shares", action="append", default=None,
                   help='"residual=weight,..." (repeatable; "equal" for equal shares)')
    args = p.parse_args(argv)
    try:
        campaign = load_campaign(args.campaign)
        runs = check_design_runs(load_design_runs(args.design_runs), campaign)
    except (CampaignError, OSError) as err:
        sys.stderr.write(f"threshold_shares: {err}\n")
        return 2
    channels = sorted(runs[0]["residuals"])
    prep = prepare(runs, channels, WINDOWS)
    rates = [float(r) for r in args.rates.split(",")]
    options = [(r, parse_shares(s)) for r in rates for s in (args.shares or ["equal"])]
    # the fast path is choose's rule: checked on the first option
    r0, s0 = options[0]
    ref, _ = choose(runs, channels, campaign.target_false_alarms_per_hour, rule="tail", design_rate=r0, shares=s0)
    fast = option(prep, channels, WINDOWS, r0, s0)
    for c in channels:
        assert ref[c]["window"] == fast[c][1] and abs(ref[c]["threshold"] - fast[c][0]) <= 1e-12 * ref[c]["threshold"], c
    print(f"{len(runs)} design runs of {campaign.name} (base seed {campaign.base_seed}); checked against choose: "
          f"rate {r0:g}, shares {s0}")
    print("| rate /h | shares | residual | threshold | window (s) | detected by kind (of) | median delay by kind (s) |")
    print("|---|---|---|---|---|---|---|")
    for rate, shares in options:
        ch = option(prep, channels, WINDOWS, rate, shares)
        label = "equal" if not shares else ", ".join(f"{k} {v:g}" for k, v in shares.items())
        for c in channels:
            tau, T, row = ch[c]
            det = ", ".join(f"{k} {row['detected_by_kind'].get(k, 0)}/{n}" for k, n in row["fault_runs_by_kind"].items())
            med = ", ".join(f"{k} {'-' if v is None else f'{v:.2f}'}" for k, v in row["median_delay_by_kind_s"].items())
            print(f"| {rate:g} | {label} | {c} | {tau:.4g} | {T:g} | {det or '-'} | {med or '-'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
