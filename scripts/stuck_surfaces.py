"""Why a stuck surface goes unseen: the stuck value minus the command over the fault window, per stuck run.

    python scripts/stuck_surfaces.py CAMPAIGN.toml --fmus WORK/fmus [--runs 1 16] [--plot build/stuck.png]
        [--json build/stuck.json]

A stuck actuator freezes where it is at the onset (models/faults.py); the fault the residual estimates is the
difference between what the actuator does and what it is commanded, so while the command holds still (a
steady flight condition) a surface stuck at its trim value is no fault the filters can see. For every
stuck-fault run of the campaign (or the ``--runs`` given) the run is replayed on the FMUs (the FMUs the
campaign ran: ``WORK/fmus`` of ``python -m harness thresholds --evaluate-only``, built with the thresholds
profile as their alarm defaults) and one line printed: onset and duration (s), the command's range over the
fault window, max |stuck value - command| over the window (rad, N) and over the FMU's residual threshold,
the peak of the FMU's alarm statistic (``alarm_rms``) over [onset, stop + grace) over the threshold, and
whether the FMU detected it. ``--plot``: (stuck value - command) / threshold against the time since onset;
``--json``: the rows (the reproduction report's szaszi.detection rows read it, design/report/heldout.py).
Long work shows progress (one line per run on stderr). Bad input: a one-line error, exit 2.
"""
import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: The command and the actual (stuck) actuator columns of a run, per fault channel.
COLUMNS = {"elevator": ("elevator_cmd", "delta_elevator"), "thrust": ("thrust_cmd", "thrust")}


def stuck_runs(campaign, ids=None):
    """[(run id, channel, onset s, stop s)] of the stuck faults of a campaign (every run, or ``ids``)."""
    out = []
    for i in (range(campaign.runs) if ids is None else ids):
        p = campaign.parameters(i)
        if p.get("fault_kind") == "stuck" and p.get("fault_channel") in COLUMNS:
            out.append((int(i), p["fault_channel"], float(p["onset"]), float(p["onset"] + p["duration"])))
    return out


def stuck_offset(time, command, actual, onset, stop):
    """(stuck value, max |stuck value - command| over [onset, stop), the command's max - min there): the
    actuator's value at the onset is the stuck value (it is frozen there)."""
    sel = (time >= onset) & (time < stop)
    stuck = float(actual[np.flatnonzero(sel)[0]])
    return stuck, float(np.max(np.abs(stuck - command[sel]))), float(np.ptp(command[sel]))


def replay(campaign, run_id, channel, onset, stop, fmu_dir):
    """One stuck run replayed: dict of the numbers printed, and the series for the plot."""
    from harness.run import run_scenario
    scenario, _ = campaign.scenario(run_id)
    summary = run_scenario(scenario, None, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None,
                           write_files=False, keep_result=True)
    result = summary.pop("result")
    t = np.asarray(result.time, dtype=float)
    cmd_col, act_col = COLUMNS[channel]
    cmd, act = (np.asarray(result.column(c), dtype=float) for c in (cmd_col, act_col))
    tau = float(summary["thresholds"][f"residual.{channel}"])
    stuck, offset, moved = stuck_offset(t, cmd, act, onset, stop)
    window = (t >= onset) & (t < stop + scenario.grace)
    stat = np.asarray(result.column(f"alarm_rms.{channel}"), dtype=float)
    fault = summary["faults"][0]
    sel = (t >= onset) & (t < stop)
    return {"run": run_id, "channel": channel, "onset_s": onset, "duration_s": stop - onset, "stuck": stuck,
            "command_range": moved, "max_offset": offset, "threshold": tau, "offset_over_threshold": offset / tau,
            "peak_statistic_over_threshold": float(stat[window].max() / tau), "detected": bool(fault["detected"]),
            "delay_s": fault["detection_delay_s"]}, (t[sel] - onset, (stuck - cmd[sel]) / tau)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--fmus", required=True, help="the FMU folder the campaign ran (WORK/fmus)")
    p.add_argument("--runs", type=int, nargs="+", default=None, help="run ids (default: every stuck run)")
    p.add_argument("--plot", default=None, help="PNG of (stuck value - command) / threshold over the window")
    p.add_argument("--json", default=None, help="write the rows as JSON (a list of objects)")
    args = p.parse_args(argv)
    from harness.campaign_file import CampaignError, load_campaign
    try:
        campaign = load_campaign(args.campaign)
    except CampaignError as err:
        p.exit(2, f"campaign: {err}\n")
    if not os.path.isfile(os.path.join(args.fmus, "build_manifest.json")):
        p.exit(2, f"fmus: no build_manifest.json in {args.fmus} (build the FMUs first)\n")
    if args.runs and any(not 0 <= i < campaign.runs for i in args.runs):
        p.exit(2, f"runs: run ids must be in [0, {campaign.runs})\n")
    runs = stuck_runs(campaign, args.runs)
    rows, series = [], []
    for k, (i, ch, t0, t1) in enumerate(runs, 1):
        sys.stderr.write(f"stuck surfaces: run {i} ({ch}), {k} of {len(runs)}\n")
        row, s = replay(campaign, i, ch, t0, t1, os.path.abspath(args.fmus))
        rows.append(row)
        series.append((row, s))
    print(f"{campaign.name}: stuck faults, the FMUs of {args.fmus}")
    print("| run | channel | onset (s) | duration (s) | command range | max abs(stuck - command) | / threshold | "
          "peak statistic / threshold | detected |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        det = f"yes, {r['delay_s']:.2f} s" if r["detected"] else "no"
        print(f"| {r['run']} | {r['channel']} | {r['onset_s']:.1f} | {r['duration_s']:.1f} | {r['command_range']:.3g} | "
              f"{r['max_offset']:.3g} | {r['offset_over_threshold']:.2f} | {r['peak_statistic_over_threshold']:.2f} | "
              f"{det} |")
    if args.json:
        import json
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump({"campaign": campaign.name, "fmus": os.path.abspath(args.fmus), "rows": rows}, fh, indent=1)
        print(f"wrote {args.json}")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4))
        for r, (t, y) in series:
            ax.plot(t, y, label=f"run {r['run']} {r['channel']} ({'detected' if r['detected'] else 'missed'})")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.axhline(-1.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel("time since onset (s)")
        ax.set_ylabel("(stuck value - command) / threshold")
        ax.set_title(f"{campaign.name}: stuck faults")
        ax.legend(fontsize=8)
        os.makedirs(os.path.dirname(os.path.abspath(args.plot)), exist_ok=True)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
