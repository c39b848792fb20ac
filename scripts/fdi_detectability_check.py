"""Why two fault kinds of FASER's full bank are late or missed (issue 24): aileron losses and stuck throttles.

1. **Aileron loss of effectiveness** (``--design-runs``, the design command's ``WORK/design_runs.pkl``, and the
   thresholds file): the detectability bound's computation (``harness.detectability``: fault signal -k u with
   u the aileron's fault-free deflection, onsets every 10 s from 20 s, detection within 20 s at the designed
   threshold and window) at loss fractions 0.3-1.0, per turbulence level, with the aileron deflection's rms
   over the 20 s after each onset against the threshold. A loss shows only when the aileron moves.
2. **Stuck thrust** (``--campaign-dir``, an evaluation campaign folder): each detected stuck-thrust fault's
   delay against the time from its onset to the next command edge of the campaign's manoeuvres (flight-path
   square wave edges, the speed step, the heading step's edges): a throttle stuck at its value at the onset
   is invisible until the command moves away from it.

    PYTHONPATH=. .venv/bin/python scripts/fdi_detectability_check.py --design-runs build/thresholds/faser_full/design_runs.pkl \
        --thresholds fmus/thresholds/faser_full.json --campaign harness/campaigns/thresholds_faser_full_evaluation.toml \
        --campaign-dir build/thresholds/faser_full/evaluation -o build/detectability_check

Writes ``OUT/stuck_thrust.png``.
"""
import argparse
import json
import os
import sys

import numpy as np

AILERON = "right_aileron+left_aileron"
LOSSES = (0.3, 0.5, 0.8, 1.0)


def aileron_losses(design_runs, thresholds):
    from harness.detectability import HORIZON_S, FIRST_ONSET_S, ONSET_STEP_S, _cases, detected_fraction, loss_signal
    from harness.thresholds import load_design_runs
    runs = load_design_runs(design_runs)
    par = json.load(open(thresholds))["channels"][AILERON]
    tau, T = par["threshold"], par["window"]
    cases = [c for c in _cases(runs, AILERON, HORIZON_S, FIRST_ONSET_S, ONSET_STEP_S, T) if c[3] is not None]
    print(f"aileron group: threshold {tau:.4g} rad, window {T:g} s; {len(cases)} fault-free design runs, onsets every "
          f"{ONSET_STEP_S:g} s from {FIRST_ONSET_S:g} s, detection within {HORIZON_S:g} s")
    print("| turbulence | onsets | aileron deflection rms over 20 s: median, largest (rad) | "
          + " | ".join(f"P(detect), loss {k:g}" for k in LOSSES) + " |")
    print("|---|---|---|" + "---|" * len(LOSSES))
    for level in ("none", "light", "moderate", "all"):
        cs = [c for c in cases if level == "all" or c[0] == level]
        if not cs:
            continue
        rms = []
        for _, t, _n, u, _step, idx, _ms in cs:
            for i in idx:
                stop = int(np.searchsorted(t, t[i] + HORIZON_S))
                rms.append(float(np.sqrt(np.mean(np.square(u[i:stop])))))
        p = [detected_fraction(cs, tau, T, HORIZON_S, loss_signal(k)) for k in LOSSES]
        print(f"| {level} | {len(rms)} | {np.median(rms):.4f}, {max(rms):.4f} | " + " | ".join(f"{x:.2f}" for x in p) + " |")


def command_edges(campaign):
    """Times (s) at which a command of the campaign's manoeuvres changes."""
    edges = set()
    stop_time = campaign.raw["stop_time"]
    for c in campaign.raw.get("command", []):
        start, stop = c.get("start", 0.0), c.get("stop", stop_time)
        if c.get("shape") == "square":
            half = c.get("period", 20.0) / 2.0
            edges.update(np.arange(start, min(stop, stop_time), half).tolist())
        else:
            edges.add(start)
            if stop < stop_time:
                edges.add(stop)
    return sorted(edges)


def stuck_thrust(campaign_path, campaign_dir, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from harness.campaign import read_runs
    from harness.campaign_file import load_campaign
    edges = command_edges(load_campaign(campaign_path))
    rows = read_runs(campaign_dir)
    rows = rows.to_pylist() if hasattr(rows, "to_pylist") else rows
    rows = [r for r in rows if r["status"] == "completed" and r["fault_channel"] == "thrust" and r["fault_kind"] == "stuck"]
    print(f"stuck thrust: command edges at {', '.join(f'{e:g}' for e in edges)} s; {len(rows)} faults")
    print("| run | onset (s) | to the next edge (s) | delay (s) | turbulence |")
    print("|---|---|---|---|---|")
    xs, ys = [], []
    for r in sorted(rows, key=lambda r: r["onset_s"]):
        nxt = min((e for e in edges if e > r["onset_s"]), default=float("nan")) - r["onset_s"]
        d = r["detection_delay_s"]
        print(f"| {r['run_id']} | {r['onset_s']:.2f} | {nxt:.2f} | {'missed' if d is None else f'{d:.2f}'} | "
              f"{r['turbulence']} |")
        if d is not None:
            xs.append(nxt)
            ys.append(d)
    if xs:
        c = np.corrcoef(xs, ys)[0, 1] if len(xs) > 2 else float("nan")
        print(f"delay - time to the next edge: median {np.median(np.subtract(ys, xs)):.2f} s; correlation {c:.2f}")
        fig, ax = plt.subplots(figsize=(4.5, 4))
        ax.scatter(xs, ys, s=12)
        m = max(max(xs), max(ys)) * 1.1
        ax.plot([0, m], [0, m], "k--", lw=0.6, label="delay = time to the next command edge")
        ax.set_xlabel("onset to the next command edge (s)")
        ax.set_ylabel("detection delay (s)")
        ax.set_title("stuck thrust: detected when the command moves", fontsize=8)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "stuck_thrust.png"), dpi=100)
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="fdi_detectability_check.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--design-runs")
    ap.add_argument("--thresholds", default=os.path.join("fmus", "thresholds", "faser_full.json"))
    ap.add_argument("--campaign")
    ap.add_argument("--campaign-dir")
    ap.add_argument("-o", "--output", default=os.path.join("build", "detectability_check"))
    args = ap.parse_args(argv)
    for key in ("design_runs", "campaign_dir"):
        v = getattr(args, key)
        if v is not None and not os.path.exists(v):
            print(f"fdi_detectability_check.py: --{key.replace('_', '-')}: no such file or folder: {v}", file=sys.stderr)
            return 2
    if args.campaign_dir and not args.campaign:
        print("fdi_detectability_check.py: --campaign: needed with --campaign-dir", file=sys.stderr)
        return 2
    os.makedirs(args.output, exist_ok=True)
    if args.design_runs:
        aileron_losses(args.design_runs, args.thresholds)
    if args.campaign_dir:
        stuck_thrust(args.campaign, args.campaign_dir, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
