"""The end statistics of a campaign, streamed from its runs dataset in chunks (issue 25).

Truth: an independent pandas computation over the whole table at once (groupby, crosstab, the ROC lists stacked
into one matrix, sums by :func:`math.fsum`) of the rows of a small real campaign (native FMUs, runs made with
:func:`harness.campaign.run_case`, some of them failing in trim as a real campaign's do), written as a dataset of
uneven files. The streamed statistics must be identical to it, bit for bit, whatever the chunk size.
"""
import json
import math

import numpy as np
import pytest

from fmu_test_support import built_native_fmus
from test_campaign import CAMPAIGN

RUNS = 40
FILE_SIZES = (2, 1, 7, 3, 11, 5, 11)            # the dataset's files (sum RUNS): uneven, like a campaign's batches


@pytest.fixture(scope="module")
def campaign_rows():
    """(rows, meta): RUNS rows of a real campaign (3 s runs, 3 turbulence levels, 1 in 5 with no trim at 3 m/s)
    and the campaign.json fields the statistics read."""
    from harness.campaign import campaign_residuals, run_case
    from harness.campaign_file import parse_campaign, threshold_grid
    folder = built_native_fmus(2)
    raw = json.loads(json.dumps(CAMPAIGN))
    raw["sample"]["speed"] = {"choices": [25.0, 24.0, 23.0, 26.0, 3.0]}
    raw["sample"]["turbulence"] = {"choices": ["none", "light", "moderate"]}
    raw["fdi"]["thresholds"] = {"elevator": 1e-3, "thrust": 1.0}
    raw["fdi"]["target_false_alarms_per_hour"] = 1e4    # 3 s runs: a threshold inside both grids meets it
    c = parse_campaign(raw)
    used = {ch: c.thresholds.get(ch, t) for ch, t in campaign_residuals(folder).items()}
    grids = {ch: g.tolist() for ch, g in threshold_grid(c, used).items()}
    rows = [run_case(raw, i, folder, grids) for i in range(RUNS)]
    meta = {"name": "stats", "thresholds": used, "threshold_grid": grids,
            "target_false_alarms_per_hour": c.target_false_alarms_per_hour}
    return rows, meta


@pytest.fixture(scope="module")
def dataset(campaign_rows, tmp_path_factory):
    """A campaign folder whose runs.parquet/ holds the rows in files of FILE_SIZES rows."""
    from harness.campaign import rows_table, write_part
    import os
    rows, meta = campaign_rows
    out = str(tmp_path_factory.mktemp("campaign"))
    os.makedirs(os.path.join(out, "runs.parquet"))
    first = 0
    for n in FILE_SIZES:
        write_part(rows_table(rows[first:first + n], list(meta["threshold_grid"])), out)
        first += n
    assert first == RUNS
    return out


def _summary(values):
    d = np.asarray(values, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return {"n": 0, "mean_s": None, "median_s": None, "p10_s": None, "p90_s": None, "max_s": None}
    return {"n": int(d.size), "mean_s": float(np.mean(d)), "median_s": float(np.median(d)),
            "p10_s": float(np.percentile(d, 10)), "p90_s": float(np.percentile(d, 90)), "max_s": float(np.max(d))}


def _reference(out, meta, max_run_id=None):
    """The statistics of the whole table read at once by pandas: (statistics dict, {(channel, kind): delays})."""
    import os
    import pandas as pd
    from harness.campaign_stats import poisson_rate_interval, rate_upper_bound
    df = pd.read_parquet(os.path.join(out, "runs.parquet")).sort_values("run_id", kind="stable")
    if max_run_id is not None:
        df = df[df["run_id"] < max_run_id]
    ok = df[df["status"] == "completed"].copy()
    ok["level"] = ok["turbulence"].fillna("none")
    ok["ident"] = ok["identified"].fillna("none")
    ok["det"] = ok["detected"].fillna(False).astype(bool)
    ok["iso"] = ok["isolated"].fillna(False).astype(bool)
    hours = math.fsum(ok["simulated_s"]) / 3600.0
    ref = {"campaign": meta["name"], "runs": len(df), "completed": len(ok), "failed": len(df) - len(ok),
           "failures": [{"run_id": int(r.run_id), "error": r.error}
                        for r in df[df["status"] != "completed"].head(50).itertuples()],
           "flight_hours": hours, "thresholds": meta["thresholds"],
           "target_false_alarms_per_hour": meta["target_false_alarms_per_hour"]}
    faulted = ok[ok["fault_channel"] != "none"]
    delays, per, per_level = {}, [], []
    for (ch, kind), g in faulted.groupby(["fault_channel", "fault_kind"], sort=True):
        delays[(ch, kind)] = g.loc[g["det"], "detection_delay_s"].to_numpy(dtype=float)
        per.append({"channel": ch, "kind": kind, "runs": len(g), "detected": int(g["det"].sum()),
                    "isolated": int(g["iso"].sum()), "detection_probability": g["det"].sum() / len(g),
                    "isolation_rate": g["iso"].sum() / len(g), "delay": _summary(delays[(ch, kind)])})
    for (ch, kind, lv), g in faulted.groupby(["fault_channel", "fault_kind", "level"], sort=True):
        det, iso = int(g["det"].sum()), int(g["iso"].sum())
        per_level.append({"channel": ch, "kind": kind, "turbulence": lv, "runs": len(g), "detected": det,
                          "isolated": iso, "detection_probability": det / len(g), "isolation_rate": iso / len(g),
                          "isolated_of_detected": iso / det if det else None,
                          "delay": _summary(g.loc[g["det"], "detection_delay_s"])})
    ref["per_fault"], ref["per_fault_turbulence"] = per, per_level

    def rate(g):
        h = math.fsum(g["simulated_s"]) / 3600.0
        count = int(g["false_alarms"].sum())
        return {"count": count, "per_flight_hour": count / h, "interval_95_per_flight_hour": list(poisson_rate_interval(count, h)),
                "upper_bound_95_per_flight_hour": rate_upper_bound(count, h),
                "runs_with_false_alarm": int((g["false_alarms"] > 0).sum())}, h
    ref["false_alarms_by_turbulence"] = {}
    for lv, g in ok.groupby("level", sort=True):
        entry, h = rate(g)
        ref["false_alarms_by_turbulence"][lv] = dict(entry, flight_hours=h)
    ref["false_alarms"] = rate(ok)[0]
    residuals = list(meta["threshold_grid"])
    true = sorted(set(ok["fault_channel"]) - {"none"}) + ["none"]
    table = pd.crosstab(ok["fault_channel"], ok["ident"])
    ref["confusion"] = {"true": true, "identified": residuals + ["none"],
                        "counts": [[int(table.at[t, p]) if t in table.index and p in table.columns else 0
                                    for p in residuals + ["none"]] for t in true]}
    ref["roc"] = {}
    for ch in residuals:
        grid = np.asarray(meta["threshold_grid"][ch], dtype=float)
        has = ok[ok[f"false_alarms.{ch}"].map(lambda v: v is not None)]
        counts = np.stack(has[f"false_alarms.{ch}"].to_list()).sum(axis=0).astype(float)
        nominal_h = math.fsum(has[f"nominal_s.{ch}"]) / 3600.0
        rates = counts / nominal_h
        mine = has[has["fault_channel"].isin(ch.split("+"))]
        wmax = mine[f"window_max.{ch}"].to_numpy(dtype=float)
        pdet = (wmax[:, None] > grid[None, :]).sum(axis=0) / len(mine)
        entry = {"thresholds": grid.tolist(), "false_alarms_per_hour": rates.tolist(),
                 "detection_probability": pdet.tolist(), "fault_runs": len(mine), "nominal_hours": nominal_h,
                 "run_threshold": meta["thresholds"][ch]}
        over = np.flatnonzero(~(rates <= meta["target_false_alarms_per_hour"]))
        i = int(over[-1]) + 1 if over.size else 0
        if i < grid.size:
            first = np.stack(mine[f"first_alarm_s.{ch}"].to_list())[:, i]
            entry["threshold_for_target"] = {"threshold": float(grid[i]), "false_alarms_per_hour": float(rates[i]),
                                             "detection_probability": float(pdet[i]),
                                             "delay": _summary(first - mine["onset_s"].to_numpy(dtype=float))}
        else:
            entry["threshold_for_target"] = None
        ref["roc"][ch] = entry
    return ref, delays


def _json(stats):
    from harness.campaign_stats import _plain
    return json.loads(json.dumps(_plain(stats), allow_nan=False))


def test_the_real_rows_cover_what_the_statistics_count(dataset, campaign_rows):
    """Failed runs, every fault group, detections with delays, false alarms, three turbulence levels and a
    threshold meeting the target with delays: the comparison below is not a comparison of empty tables."""
    rows, meta = campaign_rows
    ref, _ = _reference(dataset, meta)
    assert 0 < ref["failed"] < RUNS
    assert len(ref["per_fault"]) == 4 and sum(p["detected"] for p in ref["per_fault"]) >= 3
    assert sum(p["delay"]["n"] >= 2 for p in ref["per_fault"]) >= 1
    assert ref["false_alarms"]["count"] > 0 and set(ref["false_alarms_by_turbulence"]) == {"none", "light", "moderate"}
    assert all(e["threshold_for_target"] and e["threshold_for_target"]["delay"]["n"] >= 2 for e in ref["roc"].values())


@pytest.mark.parametrize("batch_size", [1, 4, 16384])
def test_streamed_statistics_are_identical_to_the_whole_table_in_pandas(dataset, campaign_rows, batch_size):
    """compute_statistics over the dataset in record batches of ``batch_size`` rows (one file at a time, two
    passes) gives the pandas computation over the whole table, bit for bit, and so do the rows in memory."""
    from harness.campaign import rows_reader, run_batches
    from harness.campaign_stats import compute_statistics
    rows, meta = campaign_rows
    residuals = list(meta["threshold_grid"])
    ref, ref_delays = _reference(dataset, meta)
    stats = compute_statistics(lambda cols: run_batches(dataset, cols, residuals, batch_size=batch_size,
                                                        max_run_id=RUNS), meta)
    delays = stats.pop("_delays")
    assert _json(stats) == _json(ref)
    assert set(delays) == set(ref_delays)
    for key, d in delays.items():
        assert np.array_equal(d, ref_delays[key][np.isfinite(ref_delays[key])])
    memory = compute_statistics(rows_reader(rows, meta), meta)
    memory.pop("_delays")
    assert _json(memory) == _json(ref)


def test_statistics_json_of_the_first_runs_only(dataset, campaign_rows, tmp_path):
    """write_statistics with the campaign's reader (--runs below the rows in the folder: the first ones only)
    writes the pandas statistics of those runs, and the plots."""
    import os
    import shutil
    from harness.campaign import run_batches
    from harness.campaign_stats import write_statistics
    rows, meta = campaign_rows
    out = str(tmp_path / "c")
    shutil.copytree(dataset, out)
    n = 23                                      # inside the fifth file
    stats = write_statistics(out, meta, lambda cols: run_batches(out, cols, list(meta["threshold_grid"]),
                                                                 max_run_id=n))
    ref, _ = _reference(out, meta, max_run_id=n)
    with open(os.path.join(out, "statistics.json")) as fh:
        written = json.load(fh)
    assert stats["runs"] == n and written == stats
    assert {k: v for k, v in written.items() if k != "files"} == _json(ref)
    for f in written["files"]:
        assert os.path.getsize(os.path.join(out, f)) > 0
