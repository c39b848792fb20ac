"""Stuck-surface detection delays counted from when the fault becomes visible, a computed bound (issue 24).

    PYTHONPATH=. .venv/bin/python scripts/stuck_visibility.py CAMPAIGN.toml THRESHOLDS.json --fmus DIR [--workers 2]

A stuck actuator whose command does not move cannot be seen by any residual: the surface (or the engines) sits
where the healthy actuator would be. The delay of a stuck fault is therefore the manoeuvre's as much as the
filter's. For every stuck run of the campaign this re-flies the run (the FMUs in ``--fmus``, e.g. the ones
``python -m harness thresholds --evaluate-only`` built into WORK/fmus, whose alarm defaults are the file's) and
reads from the run's own signals:

* the stuck position s: the channel's actual deflection (rad) or total thrust (N) at the onset;
* the healthy actuator's response to the command from the onset on (``<channel>_cmd``): the plant's actuator
  model started at s, a first-order lag of the aircraft data's time constant, for a surface with its rate and
  position limits (models.aircraft_data: ``surface_bandwidths``, ``surface_rate_limits``, ``surface_limits``;
  the engines: ``engine_time_constant``), stepped exactly over each communication step;
* the visibility time t_v: the first time from the onset at which |healthy response - s| reaches the residual's
  bias bound (the thresholds file's ``provenance.detectability_bound``, the smallest bias its test detects
  with P >= 0.8 at the designed threshold): from then on the fault acts on the residual as a bias at least
  the bound;
* the alarm time t_a: the first time from the onset at which the FMU's ``alarm.<residual>`` is set.

It prints per channel and turbulence level the median and 90th percentile of t_a - onset (the evaluation's
delay) and of t_a - t_v (the delay counted from visibility), with the runs never visible before the alarm or
the end. Nothing here is designed: the campaign is evaluated as flown.
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def healthy_response(cmd, t, start, x0, time_constant, rate_limit=None, limit=None):
    """The healthy first-order actuator's output from index ``start`` on, started at x0: ndarray like cmd
    (nan before ``start``). Each step holds the command of its start (zero-order hold); the lag is exact over
    the step, the rate limit and position limit are applied per step."""
    out = np.full(len(cmd), np.nan)
    x = float(x0)
    out[start] = x
    for k in range(start + 1, len(cmd)):
        dt = t[k] - t[k - 1]
        u = float(cmd[k - 1]) if limit is None else float(np.clip(cmd[k - 1], -limit, limit))
        dx = (u - x) * -math.expm1(-dt / time_constant)
        if rate_limit is not None:
            dx = float(np.clip(dx, -rate_limit * dt, rate_limit * dt))
        x += dx
        out[k] = x
    return out


def actuator_model(data, channel):
    """(time constant s, rate limit or None, position limit or None) of the channel's healthy actuator."""
    if channel == "thrust":
        return data.engine_time_constant, None, None
    i = list(data.surfaces).index(channel)
    bw = data.surface_bandwidths[i] if data.surface_bandwidths else data.actuator_bandwidth
    rate = data.surface_rate_limits[i] if data.surface_rate_limits else data.surface_rate_limit
    lim = data.surface_limits[i] if data.surface_limits else data.surface_limit
    return 1.0 / bw, rate, lim


def stuck_run(campaign_raw, run_id, fmu_dir, bounds):
    """One stuck run: {run_id, channel, turbulence, onset, delay_onset, delay_visible, visible_at} (None where
    there is none); never raises (``error``)."""
    from harness.campaign_file import parse_campaign
    from harness.run import run_scenario
    from models.aircraft_data import load_aircraft
    out = {"run_id": run_id, "error": None}
    try:
        campaign = parse_campaign(campaign_raw, campaign_raw.get("name", "campaign"))
        scenario, params = campaign.scenario(run_id)
        f = scenario.faults[0]
        summary = run_scenario(scenario, None, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None,
                               write_files=False, keep_result=True)
        res = summary["result"]
        t = np.asarray(res.time, dtype=float)
        c = f.channel
        actual = np.asarray(res.column("thrust" if c == "thrust" else f"delta_{c}"), dtype=float)
        cmd = np.asarray(res.column(f"{c}_cmd"), dtype=float)
        alarm = np.asarray(res.column(f"alarm.{c}"), dtype=float)
        i0 = int(np.searchsorted(t, f.start - 1e-9))
        data = load_aircraft(campaign_raw["aircraft"])
        tc, rate, lim = actuator_model(data, c)
        ref = healthy_response(cmd, t, i0, actual[i0], tc, rate, lim)
        gap = np.abs(ref - actual[i0])
        vis = np.flatnonzero(gap[i0:] >= bounds[c]) + i0
        hit = np.flatnonzero(alarm[i0:] > 0.5) + i0
        t_a = float(t[hit[0]]) if hit.size else None
        t_v = float(t[vis[0]]) if vis.size else None
        out.update(channel=c, turbulence=params["turbulence"], onset=float(f.start), visible_at=t_v,
                   delay_onset=None if t_a is None else t_a - f.start,
                   delay_visible=None if (t_a is None or t_v is None) else t_a - t_v)
    except Exception as err:        # reported, never dropped
        out["error"] = f"{type(err).__name__}: {err}"[:300]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("campaign")
    p.add_argument("thresholds", help="the thresholds file whose detectability bound sets visibility")
    p.add_argument("--fmus", required=True, help="FMU folder built with that thresholds file")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    import json
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing
    from harness.campaign_file import CampaignError, load_campaign
    try:
        campaign = load_campaign(args.campaign)
        with open(args.thresholds) as fh:
            doc = json.load(fh)
        bounds = {c: float(e["overall"]["bias"]) for c, e in doc["provenance"]["detectability_bound"].items()}
    except (CampaignError, OSError, ValueError, KeyError, TypeError) as err:
        sys.stderr.write(f"stuck_visibility: {type(err).__name__}: {err}\n")
        return 2
    ids = [i for i in range(campaign.runs) if campaign.parameters(i)["fault_kind"] == "stuck"
           and campaign.parameters(i)["fault_channel"] != "none"]
    fmu_dir = os.path.abspath(args.fmus)
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(pool.map(stuck_run, [campaign.raw] * len(ids), ids, [fmu_dir] * len(ids), [bounds] * len(ids)))
    bad = [r for r in rows if r["error"]]
    if bad:
        sys.stderr.write(f"stuck_visibility: run {bad[0]['run_id']}: {bad[0]['error']} ({len(bad)} failed)\n")
        return 1
    print(f"campaign {campaign.name}: {len(rows)} stuck runs; bias bounds " +
          ", ".join(f"{c} {b:.4g}" for c, b in bounds.items()))
    print()
    print("| channel | turbulence | runs | detected | delay from onset: median, p90 (s) | never visible | "
          "delay from visibility: median, p90 (s) | alarm before visibility |")
    print("|---|---|---|---|---|---|---|---|")
    groups = sorted({(r["channel"], r["turbulence"]) for r in rows}) + sorted({(r["channel"], "all") for r in rows})
    for c, lv in groups:
        mine = [r for r in rows if r["channel"] == c and lv in ("all", r["turbulence"])]
        d0 = [r["delay_onset"] for r in mine if r["delay_onset"] is not None]
        dv = [r["delay_visible"] for r in mine if r["delay_visible"] is not None]

        def q(v):
            return "-" if not v else f"{np.median(v):.2f}, {np.percentile(v, 90):.2f}"
        print(f"| {c} | {lv} | {len(mine)} | {len(d0)} | {q(d0)} | {sum(r['visible_at'] is None for r in mine)} | "
              f"{q(dv)} | {sum(x < 0 for x in dv)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
