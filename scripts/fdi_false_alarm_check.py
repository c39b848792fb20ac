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

``--twin`` also re-flies each named fault run without its fault (its **fault-free twin**: the same seed, so the
same turbulence and sensor noise sample for sample, the same trim, wind and model error) and the pair again in
calm air, with and then without sensor noise (and, for a run with model error, with the nominal mass and
aerodynamics, and each error alone), and prints each residual's peak statistic / threshold after the
onset for the pair, the largest difference of the raw residuals, the flight condition after the onset and the
elevator's fault signal (the nominal, saturated command minus the delivered deflection); ``OUT/twin_<id>.png``
plots the pair. What it separates: a residual that the fault itself drives (cross-talk: the difference stays
without turbulence and noise) from the fault-free floor of the flight (the twin peaks as high).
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


def _flown(campaign, run_id, params, fmu_dir):
    """(time, {column: series}, summary) of the campaign's run ``run_id`` flown with other ``params``."""
    from harness.run import run_scenario
    sampled = campaign.parameters
    campaign.parameters = lambda i: params
    try:
        scenario, _ = campaign.scenario(run_id)
    finally:
        campaign.parameters = sampled
    summary = run_scenario(scenario, None, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None,
                           write_files=False, keep_result=True)
    result = summary.pop("result")
    return (np.asarray(result.time, dtype=float),
            {c: np.asarray(result.column(c), dtype=float) for c in result.columns}, summary)


def report_twin(campaign, run_id, fmu_dir, out_dir):
    """The run against its fault-free twin, in its own weather and in calm air (see the module docstring)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from models.aircraft_data import load_aircraft
    from models.plant import SURFACES
    p = campaign.parameters(run_id)
    if p["fault_channel"] == "none":
        print(f"run {run_id}: fault-free, no twin")
        return
    data = load_aircraft(campaign.raw["aircraft"])
    limit = float(data.surface_limits[SURFACES.index("elevator")] if data.surface_limits else data.surface_limit)
    onset = p["onset"]
    pairs = {}
    variants = [("own weather", {}), ("calm air, noise", {"turbulence": "none"}),
                ("calm air, no noise", {"turbulence": "none", "noise": 0.0})]
    if p.get("mass_scale", 1.0) != 1.0 or p.get("aero_scale", 1.0) != 1.0:     # the plant's model error apart
        calm = {"turbulence": "none", "noise": 0.0}
        variants += [("own weather, nominal mass and aerodynamics", {"mass_scale": 1.0, "aero_scale": 1.0}),
                     ("calm air, no noise, nominal mass and aerodynamics", dict(calm, mass_scale=1.0, aero_scale=1.0)),
                     ("calm air, no noise, the aerodynamics error only", dict(calm, mass_scale=1.0)),
                     ("calm air, no noise, the mass error only", dict(calm, aero_scale=1.0))]
    for label, change in variants:
        q = dict(p, **change)
        pairs[label] = (_flown(campaign, run_id, q, fmu_dir), _flown(campaign, run_id, dict(q, fault_channel="none"), fmu_dir))
    for label, ((t, cf, sf), (_, c0, s0)) in pairs.items():
        after = t >= onset
        signal = np.clip(cf["elevator_cmd"], -limit, limit) - cf["delta_elevator"]
        print(f"run {run_id} ({p['fault_channel']} {p['fault_kind']} from {onset:.2f} s), {label}: false alarms "
              f"{len(sf['false_alarms'])} (twin {len(s0['false_alarms'])}); after the onset V {cf['V'][after].min():.1f}-"
              f"{cf['V'][after].max():.1f} m/s (twin {c0['V'][after].min():.1f}-{c0['V'][after].max():.1f}), alpha "
              f"{np.degrees(cf['alpha'][after]).min():.1f}-{np.degrees(cf['alpha'][after]).max():.1f} deg, "
              f"schedule_clipped {cf['schedule_clipped'][after].max():.0f}, elevator command "
              f"{cf['elevator_cmd'][after].min():.2f}-{cf['elevator_cmd'][after].max():.2f} rad (limit {limit:.3f}), "
              f"elevator fault signal up to {np.abs(signal[after]).max():.3f} rad")
        for key in sorted(k for k in cf if k.startswith("alarm_rms.")):
            ch = key.split(".", 1)[1]
            tau = sf["thresholds"][f"residual.{ch}"]
            i, i0 = np.argmax(cf[key] * after), np.argmax(c0[key] * after)
            diff = np.abs(cf[f"residual.{ch}"] - c0[f"residual.{ch}"])[after].max()
            print(f"    {ch:28s} peak statistic / threshold after the onset: {cf[key][i] / tau:.3f} at {t[i]:.1f} s, "
                  f"twin {c0[key][i0] / tau:.3f} at {t[i0]:.1f} s; largest raw residual difference {diff / tau:.3f} thresholds")
    (t, cf, sf), (_, c0, s0) = pairs["own weather"]
    lateral = [k for k in sorted(cf) if k.startswith("alarm_rms.") and ("aileron" in k or "rudder" in k)]
    fig, axes = plt.subplots(len(lateral) + 3, 1, figsize=(9, 2.0 * (len(lateral) + 3)), sharex=True)
    for ax, key in zip(axes, lateral):
        tau = sf["thresholds"]["residual." + key.split(".", 1)[1]]
        ax.plot(t, cf[key] / tau, lw=0.7, label="with the fault")
        ax.plot(t, c0[key] / tau, lw=0.7, label="fault-free twin")
        ax.axhline(1.0, color="r", lw=0.5)
        ax.set_ylabel(key.split(".", 1)[1].replace("right_", "").replace("+left_aileron", "s")[:10] + " / tau", fontsize=7)
        ax.legend(fontsize=6, loc="upper left")
    ax = axes[len(lateral)]
    ax.plot(t, cf["delta_elevator"], lw=0.7, label="delta_elevator")
    ax.plot(t, np.clip(cf["elevator_cmd"], -limit, limit), lw=0.7, label="command, saturated")
    ax.plot(t, c0["delta_elevator"], lw=0.5, label="twin delta_elevator")
    ax.set_ylabel("rad", fontsize=7)
    ax.legend(fontsize=6, loc="upper left")
    ax = axes[len(lateral) + 1]
    for k, lab in (("alpha", "alpha"), ("theta", "theta"), ("phi", "phi")):
        ax.plot(t, np.degrees(cf[k]), lw=0.7, label=lab)
        ax.plot(t, np.degrees(c0[k]), lw=0.4, ls=":", label="twin " + lab)
    ax.set_ylabel("deg", fontsize=7)
    ax.legend(fontsize=6, loc="upper left", ncol=3)
    ax = axes[-1]
    ax.plot(t, cf["V"], lw=0.7, label="V")
    ax.plot(t, c0["V"], lw=0.5, label="twin V")
    ax.plot(t, 20.0 + 10.0 * cf["wind.p"], lw=0.4, label="20 + 10 wind.p (rad/s)")
    ax.set_ylabel("m/s", fontsize=7)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=6, loc="upper left")
    for a_ in axes:
        a_.axvline(onset, color="k", lw=0.8, ls="--")
    fig.suptitle(f"run {run_id}: {p['fault_channel']} {p['fault_kind']} from {onset:.1f} s against its fault-free "
                 "twin (same seed: same turbulence and noise)", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"twin_{run_id}.png"), dpi=90)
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
    ap.add_argument("--twin", action="store_true", help="also fly each named fault run's fault-free twin")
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
        if args.twin:
            report_twin(campaign, i, os.path.abspath(args.fmus), args.output)
    if args.campaign_dir:
        report_peaks(args.campaign_dir, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
