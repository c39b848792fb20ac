"""Where the false alarms of a held-out campaign come from (issue 24, FASER's full bank).

Re-flies named runs of a campaign on the given FMUs (the campaign's own scenario of each run, the FMUs'
default alarm parameters) and prints, per run, every false alarm (time, residual) against the fault onset
and each residual's peak test statistic over threshold before and after the onset; then reads the campaign
folder's runs table and prints each residual's largest fault-free statistic over threshold (the time the
residual is not excused, other channels' faults included) by turbulence level and trim speed band.

    PYTHONPATH=. .venv/bin/python scripts/fdi_false_alarm_check.py CAMPAIGN.toml --campaign-dir DIR \
        --fmus build/fmus --runs 51,73,145 -o build/false_alarm_check

Writes ``OUT/run_<id>.png`` (each residual's alarm_rms over its threshold, the onset, the true fault) and
``OUT/peaks.png`` (largest fault-free statistic over threshold against trim speed and altitude).
"""
import argparse
import os
import sys

import numpy as np

SPEED_BANDS = ((21.0, 23.0), (23.0, 26.0), (26.0, 29.0))


def refly(campaign, run_id, fmu_dir):
    """One run of the campaign: (params, time, {column: series}, summary)."""
    from harness.run import run_scenario
    scenario, params = campaign.scenario(run_id)
    summary = run_scenario(scenario, None, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None,
                           write_files=False, keep_result=True)
    result = summary.pop("result")
    cols = {c: np.asarray(result.column(c), dtype=float) for c in result.columns}
    return params, np.asarray(result.time, dtype=float), cols, summary


def report_run(run_id, params, t, cols, summary, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    onset = params["onset"] if params["fault_channel"] != "none" else np.inf
    fas = summary["false_alarms"]
    before = sum(1 for f in fas if f["time_s"] < onset)
    size = "" if params.get("magnitude") is None else f" {params['magnitude']:.3g}"
    print(f"run {run_id}: {params['fault_channel']} {params['fault_kind']}{size} from "
          f"{onset:.2f} s; trim {params['speed']:.2f} m/s, {params['altitude']:.0f} m, {params['turbulence']} "
          f"turbulence; {len(fas)} false alarms, {before} before the onset: "
          + ", ".join(f"{f['residual'].split('.', 1)[1]} {f['time_s']:.2f} s" for f in fas))
    names = [c.split(".", 1)[1] for c in cols if c.startswith("alarm_rms.")]
    fig, axes = plt.subplots(len(names) + 1, 1, figsize=(9, 1.6 * (len(names) + 1)), sharex=True)
    pre, post = (t > 0.0) & (t < onset), t >= onset
    for ax, ch in zip(axes, names):
        tau = summary["thresholds"][f"residual.{ch}"]
        ratio = cols[f"alarm_rms.{ch}"] / tau
        a = ratio[pre].max() if pre.any() else float("nan")
        b = ratio[post].max() if post.any() else float("nan")
        print(f"    {ch:28s} peak statistic / threshold: before the onset {a:.2f}, after {b:.2f}")
        ax.plot(t, ratio, lw=0.7)
        ax.axhline(1.0, color="r", lw=0.6)
        for f in fas:
            if f["residual"] == f"residual.{ch}":
                ax.axvline(f["time_s"], color="m", lw=0.5, ls=":")
        ax.set_ylabel(ch.replace("right_", "").replace("+left_aileron", "s").replace("+left_flap", "s"), fontsize=7)
        ax.set_ylim(0, min(3.0, max(1.5, np.nanmax(ratio[t > 1.0]) * 1.05)))
    ax = axes[-1]
    for k in ("fault.elevator", "fault.rudder", "fault.right_aileron", "fault.thrust"):
        if k in cols and np.any(cols[k] != 0):
            ax.plot(t, cols[k], lw=0.7, label=k)
    ax.plot(t, cols["wind.p"], lw=0.5, label="wind.p (rad/s)")
    ax.legend(fontsize=6, loc="upper left")
    for a_ in axes:
        if np.isfinite(onset):
            a_.axvline(onset, color="k", lw=0.8, ls="--")
    ax.set_xlabel("t (s)")
    fig.suptitle(f"run {run_id}: alarm_rms / threshold (red: 1, dashed: fault onset, dotted: false alarms)",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"run_{run_id}.png"), dpi=100)
    plt.close(fig)


def report_peaks(campaign_dir, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from harness.campaign import read_runs
    rows = read_runs(campaign_dir)
    rows = rows.to_pylist() if hasattr(rows, "to_pylist") else rows
    rows = [r for r in rows if r["status"] == "completed"]
    names = sorted(k.split(".", 1)[1] for k in rows[0] if k.startswith("nominal_max."))
    print(f"largest fault-free statistic / threshold ({len(rows)} runs; runs above 1 in brackets):")
    print("| residual | turbulence | " + " | ".join(f"{a:g}-{b:g} m/s" for a, b in SPEED_BANDS) + " |")
    print("|---|---|" + "---|" * len(SPEED_BANDS))
    fig, axes = plt.subplots(2, len(names), figsize=(3 * len(names), 5.5), squeeze=False)
    colour = {"none": "tab:green", "light": "tab:blue", "moderate": "tab:red", "severe": "k"}
    for j, ch in enumerate(names):
        for level in ("none", "light", "moderate"):
            cells = []
            for a, b in SPEED_BANDS:
                v = [r[f"nominal_max.{ch}"] / r[f"threshold.{ch}"] for r in rows if r["turbulence"] == level
                     and a <= r["speed_m_s"] < b and r[f"nominal_max.{ch}"] is not None]
                cells.append(f"{max(v):.2f} ({sum(x > 1.0 for x in v)} of {len(v)})" if v else "-")
            print(f"| {ch} | {level} | " + " | ".join(cells) + " |")
            sel = [r for r in rows if r["turbulence"] == level and r[f"nominal_max.{ch}"] is not None]
            for i, key in enumerate(("speed_m_s", "altitude_m")):
                axes[i][j].scatter([r[key] for r in sel], [r[f"nominal_max.{ch}"] / r[f"threshold.{ch}"] for r in sel],
                                   s=6, color=colour[level], label=level)
        for i, key in enumerate(("trim speed (m/s)", "trim altitude (m)")):
            axes[i][j].axhline(1.0, color="k", lw=0.6)
            axes[i][j].set_xlabel(key, fontsize=7)
        axes[0][j].set_title(ch, fontsize=8)
    axes[0][0].set_ylabel("fault-free peak / threshold", fontsize=7)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "peaks.png"), dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="fdi_false_alarm_check.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign")
    ap.add_argument("--campaign-dir", help="the campaign's output folder (runs table); its peaks by speed band")
    ap.add_argument("--fmus", default=os.path.join("build", "fmus"))
    ap.add_argument("--runs", default="", help="comma-separated run ids to re-fly")
    ap.add_argument("-o", "--output", default=os.path.join("build", "false_alarm_check"))
    args = ap.parse_args(argv)
    from harness.campaign_file import CampaignError, load_campaign
    try:
        campaign = load_campaign(args.campaign)
        ids = [int(x) for x in args.runs.split(",") if x.strip()]
    except (CampaignError, ValueError) as err:
        print(f"fdi_false_alarm_check.py: {err}", file=sys.stderr)
        return 2
    os.makedirs(args.output, exist_ok=True)
    for i in ids:
        report_run(i, *refly(campaign, i, os.path.abspath(args.fmus)), args.output)
    if args.campaign_dir:
        report_peaks(args.campaign_dir, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
