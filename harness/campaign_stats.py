"""Statistics and plots of a campaign's runs table: :func:`write_statistics` (``DIR/statistics.json``).

Computed from the rows of the ``runs.parquet/`` dataset alone (no rerun), read
in chunks (Arrow record batches of only the columns needed, one file at a
time; twice: the second pass for the delays at the threshold meeting the
target), so that memory stays flat however many runs a campaign has: kept
are counters, per-residual sums over the threshold grid, and the delays of
detected faults (8 bytes each, twice: per fault and per fault and
turbulence level; and per residual at the threshold for the target), for
their exact medians, percentiles and the box plot. Sums of floats (flight
time, non-excused time) are correctly rounded (:class:`_ExactSum`, as
:func:`math.fsum`), so the statistics are the same to the bit whatever the
chunk size, and equal to one computation over the whole table
(tests/test_campaign_stats.py):

* per fault channel and kind: runs, detection probability, isolation rate,
  detection delays (mean, median, 90th percentile, max), at the runs'
  thresholds (their alarm flags);
* false alarms per flight hour at the runs' thresholds (every completed
  run's simulated time counts as flight time), with its exact 95 % interval
  and one-sided 95 % upper bound (Poisson, chi-square quantiles);
* detection probability, isolation rate and delay quantiles per fault
  channel, kind and turbulence level (``per_fault_turbulence``), and the
  false alarms per flight hour of each turbulence level with its interval
  (``false_alarms_by_turbulence``);
* the isolation confusion matrix: true fault channel ("none" for a
  fault-free run) against the residual whose alarm came first ("none": no
  alarm);
* per residual, the ROC over the threshold grid: false alarms per hour of
  the residual's non-excused time (alarm onsets counted at each grid
  threshold by :func:`harness.metrics.residual_statistics`) against the
  detection probability of the faults on its channel (the fault window's
  max |r| above the threshold), and the threshold meeting the target
  false-alarm rate: the smallest grid threshold at and above which every
  grid threshold's rate is <= the target (with its detection probability
  and delays).

Plots in the campaign folder: ``detection.png``, ``delays.png``,
``confusion.png``, ``roc.png``.
"""
import json
import math
import os

import numpy as np

from design.common.atomic_files import write_text
from harness.report import save_figure

STATISTICS_FILE = "statistics.json"
GROUP_SEPARATOR = "+"           # a residual of a group of channels (harness.metrics.GROUP_SEPARATOR)


def _delay_summary(delays):
    d = np.asarray([np.nan if v is None else v for v in delays] if isinstance(delays, list) else delays, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return {"n": 0, "mean_s": None, "median_s": None, "p10_s": None, "p90_s": None, "max_s": None}
    return {"n": int(d.size), "mean_s": float(d.mean()), "median_s": float(np.median(d)),
            "p10_s": float(np.percentile(d, 10)), "p90_s": float(np.percentile(d, 90)), "max_s": float(d.max())}


def poisson_rate_interval(count, hours, confidence=0.95):
    """(low, high) per hour: the exact two-sided interval of a Poisson rate from ``count`` events in ``hours``
    (Garwood: chi-square quantiles; low 0 for count 0); (None, None) without flight time."""
    from scipy.stats import chi2
    if not hours > 0:
        return None, None
    tail = (1.0 - confidence) / 2.0
    low = 0.0 if count == 0 else float(chi2.ppf(tail, 2 * count)) / 2.0
    return low / hours, float(chi2.ppf(1.0 - tail, 2 * count + 2)) / 2.0 / hours


def rate_upper_bound(count, hours, confidence=0.95):
    """One-sided upper confidence bound per hour of a Poisson rate (``count`` events in ``hours``)."""
    from scipy.stats import chi2
    return float(chi2.ppf(confidence, 2 * count + 2)) / 2.0 / hours if hours > 0 else math.inf


def _per_fault(groups):
    """Detection, isolation and delays of each group of fault runs ({key: rows}) -> list of dicts."""
    per = []
    for key, rs in sorted(groups.items()):
        n = len(rs)
        det = sum(bool(r["detected"]) for r in rs)
        iso = sum(bool(r["isolated"]) for r in rs)
        per.append(dict(key, runs=n, detected=det, isolated=iso, detection_probability=det / n,
                        isolation_rate=iso / n, isolated_of_detected=iso / det if det else None,
                        delay=_delay_summary([r["detection_delay_s"] for r in rs if r["detected"]])))
    return per


#: Columns of the runs table the statistics read (besides the per-residual ones).
STAT_COLUMNS = ("run_id", "status", "error", "simulated_s", "fault_channel", "fault_kind", "detected", "isolated",
                "detection_delay_s", "false_alarms", "identified", "onset_s", "turbulence")


def _list_matrix(column, width):
    """ndarray (rows, width) of an Arrow list column with no null entry (the completed runs' lists)."""
    values = column.combine_chunks().flatten() if hasattr(column, "combine_chunks") else column.flatten()
    return np.asarray(values.to_numpy(zero_copy_only=False), dtype=float).reshape(-1, width)


class _ExactSum:
    """The correctly rounded sum of the floats added (Shewchuk's partials, as :func:`math.fsum`): the same
    whatever the chunks the values come in, so the streamed statistics do not depend on the batch size."""

    def __init__(self):
        self.partials = []

    def add(self, values):
        partials = self.partials
        for x in np.asarray(values, dtype=float).tolist():
            i = 0
            for y in partials:
                if abs(x) < abs(y):
                    x, y = y, x
                hi = x + y
                lo = y - (hi - x)
                if lo:
                    partials[i] = lo
                    i += 1
                x = hi
            partials[i:] = [x]

    @property
    def value(self):
        return math.fsum(self.partials)


class _Accumulator:
    """Sums and counts of the statistics, added one chunk of rows (an Arrow record batch) at a time."""

    def __init__(self, meta):
        self.residuals = list(meta["threshold_grid"])
        self.grids = {ch: np.asarray(meta["threshold_grid"][ch], dtype=float) for ch in self.residuals}
        self.runs = self.completed = self.failed = 0
        self.failures = []
        self.seconds = _ExactSum()
        self.false_alarms = self.runs_with_false_alarm = 0
        self.groups = {}                # (channel, kind) -> [runs, detected, isolated, [delay arrays]]
        self.level_groups = {}          # (channel, kind, turbulence) -> the same
        self.levels = {}                # turbulence -> [seconds (_ExactSum), false alarms, runs with a false alarm]
        self.confusion = {}             # (true channel, identified) -> count
        self.roc = {ch: {"counts": np.zeros(g.size), "nominal_s": _ExactSum(), "faulty": 0, "above": np.zeros(g.size)}
                    for ch, g in self.grids.items()}

    def add(self, batch):
        import pyarrow.compute as pc
        n = batch.num_rows
        if n == 0:
            return
        self.runs += n
        ok = pc.equal(batch.column("status"), "completed").to_numpy(zero_copy_only=False)
        ok = np.asarray(ok, dtype=bool)
        self.completed += int(ok.sum())
        self.failed += int(n - ok.sum())
        if len(self.failures) < 50 and not ok.all():
            bad = batch.filter(pa_array(~ok))
            for rid, err in zip(bad.column("run_id").to_pylist(), bad.column("error").to_pylist()):
                if len(self.failures) < 50:
                    self.failures.append({"run_id": rid, "error": err})
        done = batch.filter(pa_array(ok))
        if done.num_rows == 0:
            return
        col = {name: done.column(name).to_numpy(zero_copy_only=False)
               for name in ("simulated_s", "false_alarms", "fault_channel", "fault_kind", "identified")}
        level = np.array(["none" if v is None else v for v in done.column("turbulence").to_pylist()], dtype=object) \
            if "turbulence" in done.column_names else np.full(done.num_rows, "none", dtype=object)
        self.seconds.add(col["simulated_s"])
        fa = np.asarray(col["false_alarms"], dtype=np.int64)
        self.false_alarms += int(fa.sum())
        self.runs_with_false_alarm += int(np.count_nonzero(fa > 0))
        seconds = np.asarray(col["simulated_s"], dtype=float)
        for lv in set(level.tolist()):
            m = level == lv
            acc = self.levels.setdefault(lv, [_ExactSum(), 0, 0])
            acc[0].add(seconds[m])
            acc[1] += int(fa[m].sum())
            acc[2] += int(np.count_nonzero(fa[m] > 0))
        channel = np.asarray(col["fault_channel"], dtype=object)
        kind = np.asarray(col["fault_kind"], dtype=object)
        identified = np.array(["none" if v is None else v for v in col["identified"]], dtype=object)
        detected = np.asarray(done.column("detected").fill_null(False).to_numpy(zero_copy_only=False), dtype=bool)
        isolated = np.asarray(done.column("isolated").fill_null(False).to_numpy(zero_copy_only=False), dtype=bool)
        delay = np.asarray(done.column("detection_delay_s").to_numpy(zero_copy_only=False), dtype=float)
        faulted = channel != "none"
        pairs = {}
        for i in np.flatnonzero(faulted):
            pairs.setdefault((channel[i], kind[i]), []).append(i)
            pairs.setdefault((channel[i], kind[i], level[i]), []).append(i)
        for key, idx in pairs.items():
            idx = np.asarray(idx)
            g = (self.groups if len(key) == 2 else self.level_groups).setdefault(key, [0, 0, 0, []])
            g[0] += idx.size
            g[1] += int(detected[idx].sum())
            g[2] += int(isolated[idx].sum())
            d = delay[idx][detected[idx]]
            g[3].append(d[np.isfinite(d)])
        for t, p in zip(channel, identified):
            self.confusion[(t, p)] = self.confusion.get((t, p), 0) + 1
        for ch, grid in self.grids.items():
            name = f"false_alarms.{ch}"
            if name not in done.column_names:
                continue
            has = np.asarray(done.column(name).is_valid().to_numpy(zero_copy_only=False), dtype=bool)
            if not has.any():
                continue
            sub = done.filter(pa_array(has))
            acc = self.roc[ch]
            acc["counts"] += _list_matrix(sub.column(name), grid.size).sum(axis=0)
            acc["nominal_s"].add(sub.column(f"nominal_s.{ch}").to_numpy(zero_copy_only=False))
            mine = np.isin(channel[has], ch.split(GROUP_SEPARATOR))      # a group residual: any of its channels
            if mine.any():
                wmax = np.asarray(sub.column(f"window_max.{ch}").to_numpy(zero_copy_only=False), dtype=float)[mine]
                acc["faulty"] += int(mine.sum())
                acc["above"] += (wmax[:, None] > grid[None, :]).sum(axis=0)

    def delays(self, key):
        parts = (self.groups if len(key) == 2 else self.level_groups)[key][3]
        return np.concatenate(parts) if parts else np.zeros(0)


def pa_array_of(strings):
    import pyarrow as pa
    return pa.array(strings, type=pa.string())


def pa_array(mask):
    import pyarrow as pa
    return pa.array(mask, type=pa.bool_())


def compute_statistics(read_batches, meta):
    """The statistics dict (see the module docstring) of a campaign's runs and its campaign.json dict.

    ``read_batches(columns)`` iterates over the runs as Arrow record batches
    (of those columns): the runs are read twice, in chunks (the second time
    for the delays at each residual's threshold for the target), so memory
    does not grow with the number of runs (a list of row dicts goes through
    :func:`harness.campaign.rows_reader` first).
    """
    acc = _Accumulator(meta)
    per_ch = [f"{k}.{ch}" for ch in acc.residuals for k in ("false_alarms", "nominal_s", "window_max")]
    for batch in read_batches(list(STAT_COLUMNS) + per_ch):
        acc.add(batch)
    hours = acc.seconds.value / 3600.0
    stats = {"campaign": meta["name"], "runs": acc.runs, "completed": acc.completed, "failed": acc.failed,
             "failures": acc.failures, "flight_hours": hours, "thresholds": meta["thresholds"],
             "target_false_alarms_per_hour": meta["target_false_alarms_per_hour"]}
    per = []
    for (ch, kind) in sorted(acc.groups):
        n, det, iso, _ = acc.groups[(ch, kind)]
        per.append({"channel": ch, "kind": kind, "runs": n, "detected": det, "isolated": iso,
                    "detection_probability": det / n, "isolation_rate": iso / n,
                    "delay": _delay_summary(acc.delays((ch, kind)))})
    stats["per_fault"] = per
    stats["per_fault_turbulence"] = [
        {"channel": ch, "kind": kind, "turbulence": lv, "runs": n, "detected": det, "isolated": iso,
         "detection_probability": det / n, "isolation_rate": iso / n,
         "isolated_of_detected": iso / det if det else None, "delay": _delay_summary(acc.delays((ch, kind, lv)))}
        for (ch, kind, lv), (n, det, iso, _) in sorted(acc.level_groups.items())]
    by_level = {}
    for lv, (sec, count, with_fa) in sorted(acc.levels.items()):
        h = sec.value / 3600.0
        lo, hi = poisson_rate_interval(count, h)
        by_level[lv] = {"flight_hours": h, "count": count, "per_flight_hour": count / h if h > 0 else None,
                        "interval_95_per_flight_hour": [lo, hi],
                        "upper_bound_95_per_flight_hour": rate_upper_bound(count, h) if h > 0 else None,
                        "runs_with_false_alarm": with_fa}
    stats["false_alarms_by_turbulence"] = by_level
    low, high = poisson_rate_interval(acc.false_alarms, hours)
    stats["false_alarms"] = {"count": acc.false_alarms,
                             "per_flight_hour": acc.false_alarms / hours if hours > 0 else None,
                             "interval_95_per_flight_hour": [low, high],
                             "upper_bound_95_per_flight_hour": rate_upper_bound(acc.false_alarms, hours)
                             if hours > 0 else None,
                             "runs_with_false_alarm": acc.runs_with_false_alarm}
    labels_true = sorted({t for t, _ in acc.confusion} - {"none"}) + ["none"]
    labels_pred = acc.residuals + ["none"]
    matrix = [[acc.confusion.get((t, p), 0) for p in labels_pred] for t in labels_true]
    stats["confusion"] = {"true": labels_true, "identified": labels_pred, "counts": matrix}
    roc = {}
    target = meta["target_false_alarms_per_hour"]
    for ch in acc.residuals:
        grid, r = acc.grids[ch], acc.roc[ch]
        nominal_h = r["nominal_s"].value / 3600.0
        rate = r["counts"] / nominal_h if nominal_h > 0 else np.full(grid.size, np.nan)
        pd = r["above"] / r["faulty"] if r["faulty"] else np.full(grid.size, np.nan)
        entry = {"thresholds": grid.tolist(), "false_alarms_per_hour": rate.tolist(),
                 "detection_probability": pd.tolist(), "fault_runs": r["faulty"], "nominal_hours": nominal_h,
                 "run_threshold": meta["thresholds"].get(ch)}
        # the smallest grid threshold from which on every higher one meets the target (an alarm that
        # stays on at a tiny threshold has few onsets: the rate is not monotonic there)
        above = np.flatnonzero(~(rate <= target))
        i = int(above[-1]) + 1 if above.size else 0
        if i < grid.size:
            delays = _delays_at(read_batches, ch, i, grid.size)
            entry["threshold_for_target"] = {"threshold": float(grid[i]), "false_alarms_per_hour": float(rate[i]),
                                             "detection_probability": None if not r["faulty"] else float(pd[i]),
                                             "delay": _delay_summary(delays)}
        else:
            entry["threshold_for_target"] = None     # no grid threshold is high enough: widen roc_range
        roc[ch] = entry
    stats["roc"] = roc
    stats["_delays"] = {key: acc.delays(key) for key in acc.groups}
    return stats


def _delays_at(read_batches, ch, i, width):
    """ndarray of first_alarm_s.<ch>[i] - onset over the completed runs faulted on ``ch`` (finite only)."""
    import pyarrow.compute as pc
    out = []
    for batch in read_batches(["status", "fault_channel", "onset_s", f"first_alarm_s.{ch}"]):
        mask = pc.and_(pc.equal(batch.column("status"), "completed"),
                       pc.is_in(batch.column("fault_channel"), value_set=pa_array_of(ch.split(GROUP_SEPARATOR))))
        mask = pc.and_(mask, batch.column(f"first_alarm_s.{ch}").is_valid())
        sub = batch.filter(mask)
        if sub.num_rows == 0:
            continue
        first = _list_matrix(sub.column(f"first_alarm_s.{ch}"), width)[:, i]
        d = first - np.asarray(sub.column("onset_s").to_numpy(zero_copy_only=False), dtype=float)
        out.append(d[np.isfinite(d)])
    return np.concatenate(out) if out else np.zeros(0)


def write_statistics(out_dir, meta, read_batches):
    """Compute the statistics of a campaign's runs, write ``statistics.json`` and the plots in ``out_dir``;
    returns the dict. ``read_batches(columns)``: as :func:`compute_statistics` (the campaign passes a reader of
    ``out_dir/runs.parquet/``, :func:`harness.campaign.run_batches`; this module imports nothing of it)."""
    stats = compute_statistics(read_batches, meta)
    delays = stats.pop("_delays")
    stats["files"] = [STATISTICS_FILE] + write_plots(stats, delays, out_dir)
    stats = _plain(stats)
    write_text(os.path.join(out_dir, STATISTICS_FILE), json.dumps(stats, indent=1, sort_keys=True, allow_nan=False))
    return stats


def _plain(v):
    """JSON-ready copy: numpy numbers as Python numbers, NaN as None (no data)."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_plots(stats, delays, out_dir):
    """detection.png, delays.png, confusion.png, roc.png; returns the file names.

    ``delays``: {(channel, kind): ndarray of the detection delays of the detected faults, s}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    per = stats["per_fault"]
    labels = [f"{p['channel']}\n{p['kind'].replace('_', ' ')}\n(n={p['runs']})" for p in per]
    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(per) + 2), 4))
    x = np.arange(len(per))
    ax.bar(x - 0.2, [p["detection_probability"] for p in per], 0.4, label="detection probability")
    ax.bar(x + 0.2, [p["isolation_rate"] for p in per], 0.4, label="isolation rate")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_title(f"{stats['campaign']}: detection and isolation at the run thresholds")
    ax.legend(loc="lower right")
    fig.tight_layout()
    save_figure(fig, os.path.join(out_dir, "detection.png"))
    plt.close(fig)
    files.append("detection.png")

    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(per) + 2), 4))
    data = []
    for p in per:
        d = delays.get((p["channel"], p["kind"]), np.zeros(0))
        data.append(d if d.size else [np.nan])
    if data:
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(np.arange(1, len(per) + 1), labels, fontsize=8)
    ax.set_ylabel("detection delay, s")
    ax.set_title("detection delays (detected faults)")
    fig.tight_layout()
    save_figure(fig, os.path.join(out_dir, "delays.png"))
    plt.close(fig)
    files.append("delays.png")

    conf = stats["confusion"]
    m = np.array(conf["counts"], dtype=float)
    fig, ax = plt.subplots(figsize=(1.2 * len(conf["identified"]) + 2, 1.0 * len(conf["true"]) + 1.5))
    ax.imshow(m, cmap="Blues")
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center")
    ax.set_xticks(range(len(conf["identified"])), conf["identified"])
    ax.set_yticks(range(len(conf["true"])), conf["true"])
    ax.set_xlabel("identified (first alarm)")
    ax.set_ylabel("true fault channel")
    ax.set_title("isolation confusion matrix")
    fig.tight_layout()
    save_figure(fig, os.path.join(out_dir, "confusion.png"))
    plt.close(fig)
    files.append("confusion.png")

    roc = stats["roc"]
    fig, axes = plt.subplots(2, len(roc), figsize=(4.5 * len(roc), 7), squeeze=False)
    for k, (ch, e) in enumerate(roc.items()):
        grid = np.array(e["thresholds"])
        rate = np.array(e["false_alarms_per_hour"], dtype=float)
        pd = np.array(e["detection_probability"], dtype=float)
        ax = axes[0, k]
        ax.plot(np.maximum(rate, 1e-3), pd, ".-")
        ax.set_xscale("log")
        ax.set_xlabel("false alarms per hour (0 drawn at 1e-3)")
        ax.set_ylabel("detection probability")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"ROC residual.{ch} ({e['fault_runs']} fault runs)")
        ax = axes[1, k]
        ax.loglog(grid, np.maximum(rate, 1e-3), ".-", label="false alarms / h")
        ax.axhline(stats["target_false_alarms_per_hour"], color="r", lw=0.8, label="target")
        if e["run_threshold"]:
            ax.axvline(e["run_threshold"], color="k", lw=0.8, ls="--", label="run threshold")
        if e["threshold_for_target"]:
            ax.axvline(e["threshold_for_target"]["threshold"], color="g", lw=0.8, label="meets target")
        ax.set_xlabel(f"threshold on |residual.{ch}|")
        ax.set_ylabel("false alarms per hour")
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, os.path.join(out_dir, "roc.png"))
    plt.close(fig)
    files.append("roc.png")
    return files
