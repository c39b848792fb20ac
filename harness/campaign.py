"""Run a campaign on Dask: ``run_campaign(campaign_path, out_dir, workers=2, scheduler=None, runs=None)``.

The runs are grouped into batches, one Dask task each (:func:`run_batch`),
on a :class:`~dask.distributed.LocalCluster` of ``workers`` processes with
one thread each by default, or on the scheduler at ``scheduler`` (its
workers must import this project, from the repository on ``PYTHONPATH`` or
the installed package, and see the FMU folder at the same path: see
docs/campaigns-at-scale.md). A worker process loads each FMU once and runs
every scenario of every batch it gets on the same instances, reset between
runs (:class:`harness.run.RunCache`); a run co-simulates its scenario
(:func:`harness.run.prepare_run`, :func:`~harness.run.simulate` and
:func:`~harness.run.run_summary`: no files written) and :func:`run_case`
turns it into one row. A batch comes back as one Arrow table and the
client writes it as one new file of the dataset ``DIR/runs.parquet/``
(``part-<first run id>-<runs>.parquet``, written to a hidden temporary
name and renamed: a file is complete or absent, and no file is ever
rewritten). pyarrow.dataset, pandas and DuckDB read the folder as one
table (:func:`read_runs`). Starting again with the same ``DIR`` reads the
run ids there and submits only the missing ones: an interrupted campaign
resumes without redoing finished runs, and more ``--runs`` adds the new
ones. A folder of an older version, with ``runs.parquet`` one file, is
read too: the file is moved into the dataset folder as its first part. A
run that fails (impossible trim, an FMU error) is a row with ``status =
"failed"`` and its ``error``, never the end of the campaign; a batch
whose worker died ``allowed-failures`` times is run again one run per
task, so that only the run that kills its worker is a failed row. A
scheduler that goes away ends the campaign (:class:`CampaignLost`) with
every row already written kept.

At most a few batches per worker thread are in flight, and the statistics
are computed from the dataset in chunks (:mod:`harness.campaign_stats`):
the client's memory does not grow with the number of runs.

Row columns (one row per run, :func:`schema`): ``run_id``, ``seed``, the
sampled parameters (``fault_channel``, ``fault_kind``, ``magnitude``,
``onset_s``, ``duration_s``, ``speed_m_s``, ``altitude_m``, ``turbulence``,
``noise``, ``wind_north_m_s``, ``wind_east_m_s``, ``wind_down_m_s``),
``status``, ``error``, ``detected``, ``isolated``, ``detection_delay_s``,
``false_alarms`` (count at the run thresholds), ``identified`` (the residual
whose alarm came first at or after the fault's onset, or in the whole run
without a fault; "none" if no alarm),
``simulated_s``, ``wall_time_s`` (the whole run, set-up and metrics included), ``worker``,
``stepping_s`` and ``stepping_cpu_s`` (wall and processor time of the stepping loop alone, s),
``cpu_time_s`` (processor time of the whole run, s);
per monitored residual ``<ch>``:
``threshold.<ch>``, ``max_ratio.<ch>`` (max |r| / threshold over the run),
``nominal_max.<ch>``, ``window_max.<ch>``, ``nominal_s.<ch>`` and the lists
``false_alarms.<ch>``, ``first_alarm_s.<ch>`` over the threshold grid of
``DIR/campaign.json`` (:func:`harness.metrics.residual_statistics`), from
which :mod:`harness.campaign_stats` computes ROC curves without a rerun.
"""
import contextlib
import gc
import itertools
import json
import logging
import math
import os
import sys
import time
import warnings

from design.common.atomic_files import atomic_path, write_text
from design.common.json_files import read_json
from harness.campaign_file import CampaignError, load_campaign, threshold_grid
from harness.run import RunFailed

RUNS_FILE = "runs.parquet"
CAMPAIGN_FILE = "campaign.json"
PARAMETER_COLUMNS = (("fault_channel", "fault_channel"), ("fault_kind", "fault_kind"), ("magnitude", "magnitude"),
                     ("onset_s", "onset"), ("duration_s", "duration"), ("speed_m_s", "speed"),
                     ("altitude_m", "altitude"), ("gamma_rad", "gamma"), ("turbulence", "turbulence"),
                     ("noise", "noise"), ("wind_north_m_s", "wind_north"), ("wind_east_m_s", "wind_east"),
                     ("wind_down_m_s", "wind_down"), ("mass_scale", "mass_scale"), ("aero_scale", "aero_scale"))


def campaign_residuals(fmu_dir, bank="longitudinal"):
    """{channel: default threshold} of the FDI filter bank FMU in ``fmu_dir`` (``bank``: the scenario's
    ``fdi_bank``, "longitudinal", "full" or "projection")."""
    from fmpy import read_model_description
    from harness.closed_loop import FDI_KEYS, FMU_FILES
    md = read_model_description(os.path.join(fmu_dir, FMU_FILES[FDI_KEYS[bank]]))
    return {v.name.split(".", 1)[1]: float(v.start) for v in md.modelVariables if v.name.startswith("threshold.")}


def schema(residuals):
    """The pyarrow schema of the runs table for these residual channels."""
    import pyarrow as pa
    fields = [("run_id", pa.int64()), ("seed", pa.int64()), ("fault_channel", pa.string()),
              ("fault_kind", pa.string()), ("magnitude", pa.float64()), ("onset_s", pa.float64()),
              ("duration_s", pa.float64()), ("speed_m_s", pa.float64()), ("altitude_m", pa.float64()),
              ("gamma_rad", pa.float64()), ("turbulence", pa.string()), ("noise", pa.float64()),
              ("wind_north_m_s", pa.float64()), ("wind_east_m_s", pa.float64()), ("wind_down_m_s", pa.float64()),
              ("mass_scale", pa.float64()), ("aero_scale", pa.float64()), ("status", pa.string()), ("error", pa.string()), ("detected", pa.bool_()), ("isolated", pa.bool_()),
              ("detection_delay_s", pa.float64()), ("false_alarms", pa.int64()), ("identified", pa.string()),
              ("simulated_s", pa.float64()), ("wall_time_s", pa.float64()), ("worker", pa.string()),
              ("stepping_s", pa.float64()), ("stepping_cpu_s", pa.float64()), ("cpu_time_s", pa.float64())]
    for ch in residuals:
        fields += [(f"threshold.{ch}", pa.float64()), (f"max_ratio.{ch}", pa.float64()),
                   (f"nominal_max.{ch}", pa.float64()), (f"window_max.{ch}", pa.float64()),
                   (f"nominal_s.{ch}", pa.float64()), (f"false_alarms.{ch}", pa.list_(pa.int64())),
                   (f"first_alarm_s.{ch}", pa.list_(pa.float64()))]
    return pa.schema(fields)


class CampaignLost(RunFailed):
    """The scheduler went away (or the client lost it) mid-campaign; the rows written so far are kept."""


def _parsed_campaign(campaign_raw, cache):
    """The Campaign of a campaign table, parsed once per process and table."""
    from harness.campaign_file import parse_campaign
    key = json.dumps(campaign_raw, sort_keys=True, default=str)
    return cache.memo(("campaign", key), lambda: parse_campaign(campaign_raw, campaign_raw.get("name", "campaign")))


#: The logged columns a campaign run records (its metrics and row need no others): the residuals, the FDI
#: FMU's test statistics and alarm flags (:func:`harness.run.simulate`'s ``record``).
RECORDED = ("residual.", "alarm_rms.", "alarm.")


def _recorded(column):
    return column.startswith(RECORDED)


def run_case(campaign_raw, run_id, fmu_dir, grids, cache=None):
    """Co-simulate run ``run_id`` of a campaign; returns its row (a dict). Never raises.

    Parameters
    ----------
    campaign_raw : dict, the campaign file's table (the task carries it, not a path)
    run_id : int
    fmu_dir : str, absolute path of the FMU folder (built)
    grids : dict, channel -> list of thresholds (the ROC grid)
    cache : harness.run.RunCache or None, what runs share (default: this process's,
        :func:`harness.run.process_cache`: the FMUs loaded once and reset between runs)
    """
    import numpy as np
    from harness.metrics import residual_statistics
    from harness.run import check_completed, prepare_run, process_cache, run_summary, simulate
    t0, c0 = time.perf_counter(), time.process_time()
    cache = cache or process_cache()
    row = {"run_id": int(run_id), "status": "failed", "error": None, "worker": f"{os.uname().nodename}:{os.getpid()}"}
    try:
        campaign = _parsed_campaign(campaign_raw, cache)
        params = campaign.parameters(run_id)
        row["seed"] = params["seed"]
        for col, key in PARAMETER_COLUMNS:
            row[col] = params[key] if not (isinstance(params[key], float) and math.isinf(params[key])) else None
        scenario, _ = campaign.scenario(run_id)
        prepared = prepare_run(scenario, fmu_dir, build_missing=False, log=None, cache=cache)
        result, stop_signal = simulate(prepared, cache=cache, record=_recorded)
        summary = run_summary(prepared, result)
        check_completed(result, stop_signal)
        residuals = {c.split(".", 1)[1]: result.column(c) for c in result.columns if c.startswith("residual.")}
        # the grid statistics of the FMU's own test statistic (alarm_rms.<ch>: |r| with window 0), so the ROC
        # is the one of the alarm test the FMU runs, at its window, over a scale of its threshold
        tested = {ch: result.column(f"alarm_rms.{ch}") if f"alarm_rms.{ch}" in result.columns else r
                  for ch, r in residuals.items()}
        stats = residual_statistics(result.time, scenario.faults, tested, scenario.grace,
                                    {ch: np.asarray(grids[ch]) for ch in residuals})
        fault = summary["faults"][0] if summary["faults"] else None
        row.update(status="completed", detected=None if fault is None else bool(fault["detected"]),
                   isolated=None if fault is None else bool(fault["isolated"]),
                   detection_delay_s=None if fault is None else fault["detection_delay_s"],
                   false_alarms=len(summary["false_alarms"]), simulated_s=summary["simulated_time_s"],
                   stepping_s=summary["wall_time_s"], stepping_cpu_s=summary["cpu_time_s"])
        first = {}
        for ch, s in stats.items():
            tau = summary["thresholds"][f"residual.{ch}"]
            r = np.abs(residuals[ch])
            row[f"threshold.{ch}"] = tau
            row[f"max_ratio.{ch}"] = float(r.max() / tau) if r.size else None
            row[f"nominal_max.{ch}"] = s["nominal_max"]
            row[f"window_max.{ch}"] = None if math.isnan(s["window_max"]) else s["window_max"]
            row[f"nominal_s.{ch}"] = s["nominal_s"]
            row[f"false_alarms.{ch}"] = s["false_alarms"]
            row[f"first_alarm_s.{ch}"] = s["first_alarm_s"]
            alarm = np.asarray(result.column(f"alarm.{ch}")) > 0.5          # the FMU's decision
            on = np.flatnonzero((result.time >= (fault["start_s"] if fault else result.time[0])) & alarm)
            if on.size:
                first[ch] = float(result.time[on[0]])
        row["identified"] = min(first, key=first.get) if first else "none"
    except Exception as err:       # a failed run is a row, never the end of the campaign
        row["error"] = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"[:500]
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.process_time() - c0
    return row


def run_batch(campaign_raw, run_ids, fmu_dir, grids, residuals):
    """Run the runs ``run_ids`` one after the other in this process; returns their rows as one Arrow table.

    The task of a campaign: every run reuses this process's FMU instances
    (:func:`run_case` with the process's :class:`harness.run.RunCache`).
    After the first run of the process, the objects then alive (modules,
    FMU instances, models) are frozen for the garbage collector: the
    collections of later runs skip them. In a Dask worker, the worker's
    statistical profiler is stopped first (:func:`_stop_worker_profiler`).
    """
    _stop_worker_profiler()
    rows = []
    for run_id in run_ids:
        rows.append(run_case(campaign_raw, run_id, fmu_dir, grids))
        if gc.get_freeze_count() == 0:
            gc.collect()
            gc.freeze()
    return rows_table(rows, residuals)


def _stop_worker_profiler():
    """Stop the statistical profiler of the Dask worker running this task (nothing outside a worker).

    A worker samples the stacks of its threads every 10 ms
    (``distributed.worker.profile``) from its event-loop thread: in a run's
    tight stepping loop that costs the run about a tenth of its processor
    time, in the sampling itself and in handing the interpreter lock back and
    forth. Campaign tasks need no profile (the rows carry their timings), so
    the first batch a worker runs stops it, on any cluster (a local cluster
    also starts its workers without it, :func:`_start_client`)."""
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):
        return
    if getattr(worker, "_campaign_profiler_stopped", False):
        return
    for name in ("profile", "profile-cycle"):
        callback = worker.periodic_callbacks.get(name)
        if callback is not None:
            worker.loop.add_callback(callback.stop)
    worker._campaign_profiler_stopped = True


def rows_table(rows, residuals):
    """The rows (dicts) as an Arrow table of :func:`schema` (missing entries null), in run id order."""
    import pyarrow as pa
    sch = schema(residuals)
    rows = sorted(rows, key=lambda r: r["run_id"])
    return pa.Table.from_pylist([{f.name: r.get(f.name) for f in sch} for r in rows], schema=sch)


def runs_dataset(out_dir):
    """The path of the runs dataset folder ``DIR/runs.parquet`` (see the module docstring)."""
    return os.path.join(out_dir, RUNS_FILE)


def read_runs(out_dir, columns=None, residuals=None):
    """The runs of a campaign folder as one pyarrow Table (all rows; for a large campaign read in chunks with
    :func:`run_batches`)."""
    import pyarrow as pa
    parts = list(run_batches(out_dir, columns, residuals))
    if parts:
        return pa.Table.from_batches(parts)
    return schema(residuals or []).empty_table() if columns is None else \
        schema(residuals or []).empty_table().select(columns)


def dataset_files(out_dir):
    """The files of the runs dataset ``DIR/runs.parquet/``, sorted (hidden and temporary files left out)."""
    path = runs_dataset(out_dir)
    if not os.path.isdir(path):
        return []
    return sorted(e.path for e in os.scandir(path) if e.name.endswith(".parquet") and not e.name.startswith((".", "_")))


def rows_reader(rows, meta):
    """A ``read_batches(columns)`` for :func:`harness.campaign_stats.compute_statistics` over a list of row dicts
    (the runs table's schema of the campaign's residuals)."""
    table = rows_table(rows, list(meta["threshold_grid"]))

    def read(columns):
        return table.select(columns).to_batches()
    return read


def run_batches(out_dir, columns=None, residuals=None, batch_size=16384, max_run_id=None):
    """Iterate over the runs of ``DIR/runs.parquet/`` as Arrow record batches (nothing when there is none).

    One file at a time (each file's metadata is let go before the next is
    opened: memory does not grow with the number of files). ``residuals``
    given: every batch has the campaign's :func:`schema` (or its ``columns``;
    a column a file lacks is null); ``max_run_id``: only the runs below it.
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    sch = schema(residuals) if residuals is not None else None
    for path in dataset_files(out_dir):
        pf = pq.ParquetFile(path)
        try:
            present = set(pf.schema_arrow.names)
            wanted = columns if columns is not None else (sch.names if sch is not None else pf.schema_arrow.names)
            read = [c for c in wanted if c in present]
            extra = max_run_id is not None and "run_id" not in read
            # one thread: Arrow's reader threads keep buffers of their own (about 15 MB more resident memory on
            # a 100 000-row dataset, measured) and the files of a campaign are small
            for batch in pf.iter_batches(batch_size=batch_size, columns=read + ["run_id"] * extra,
                                         use_threads=False):
                if max_run_id is not None:
                    batch = batch.filter(pc.less(batch.column("run_id"), max_run_id))
                    if extra:
                        batch = batch.drop_columns(["run_id"])
                if sch is not None and len(read) < len(wanted):
                    arrays = [batch.column(c) if c in present else pa.nulls(batch.num_rows, sch.field(c).type)
                              for c in wanted]
                    batch = pa.RecordBatch.from_arrays(arrays, schema=pa.schema([sch.field(c) for c in wanted]))
                yield batch
        finally:
            pf.close()


def done_run_ids(out_dir):
    """ndarray of the run ids already in the dataset (sorted, unique); CampaignError for an unreadable file."""
    import numpy as np
    import pyarrow as pa
    try:
        ids = [b.column(0).to_numpy() for b in run_batches(out_dir, ["run_id"])]
    except (OSError, pa.ArrowException) as err:
        raise CampaignError(f"{runs_dataset(out_dir)}: not a readable runs dataset: {str(err).splitlines()[0]} "
                            "(move the file it names away to run those runs again)") from None
    return np.unique(np.concatenate(ids)) if ids else np.zeros(0, dtype=np.int64)


def adopt_single_file(out_dir, log=None):
    """A folder of an older version (``runs.parquet`` one file, rewritten at every row): move the file into
    the dataset folder as its first part (its rows are kept as they are)."""
    path = runs_dataset(out_dir)
    if os.path.isdir(path):             # a client killed while writing leaves a hidden temporary file: not a result
        for entry in os.scandir(path):
            if entry.name.startswith(".part-") and entry.name.endswith(".tmp"):
                os.remove(entry.path)
    if not os.path.isfile(path):
        return
    old = os.path.join(out_dir, ".runs.parquet.single-file")
    os.replace(path, old)
    os.makedirs(path)
    os.replace(old, os.path.join(path, "part-legacy-single-file.parquet"))
    if log is not None:
        log.write(f"campaign: {path} was one file (an older version's); moved into the dataset folder {path}/\n")


def write_part(table, out_dir):
    """Write one batch's table as a new file of the dataset (hidden temporary name, then renamed); returns its
    path. An existing file is never replaced."""
    import pyarrow.parquet as pq
    folder = runs_dataset(out_dir)
    first = int(table.column("run_id")[0].as_py())
    name = f"part-{first:010d}-{table.num_rows}"
    path, k = os.path.join(folder, name + ".parquet"), 1
    while os.path.exists(path):
        k += 1
        path = os.path.join(folder, f"{name}.{k}.parquet")
    with atomic_path(path) as tmp:      # a hidden temporary name; disk full: OutputWriteError naming the file
        pq.write_table(table, tmp)
    return path


#: The files a campaign writes in its folder (checked before it starts; runs.parquet is the dataset folder).
CAMPAIGN_OUTPUTS = (CAMPAIGN_FILE, "statistics.json", "detection.png", "delays.png", "confusion.png", "roc.png")


def check_campaign_paths(out_dir):
    """CampaignError naming ``-o`` when the folder or one of its files cannot be written (up front)."""
    from design.common.output_paths import OutputPathError, check_output_path
    try:
        check_output_path(out_dir, "folder")
        for name in CAMPAIGN_OUTPUTS:
            check_output_path(os.path.join(out_dir, name), "file")
        runs = runs_dataset(out_dir)
        check_output_path(runs, "file" if os.path.isfile(runs) else "folder")   # an older version's single file
    except OutputPathError as err:
        raise CampaignError(f"-o: {err}") from None


def _start_client(workers, scheduler, path_set=False):
    """(Client, cluster or None): a LocalCluster of ``workers`` single-thread processes, or ``scheduler``.

    ``path_set``: the caller has put the repository first on ``sys.path`` (and takes it off): this may then run
    in another thread (:func:`_start_local_while_calibrating`)."""
    import dask
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            if os.path.isfile(scheduler):            # a scheduler file (dask scheduler --scheduler-file F)
                return Client(scheduler_file=scheduler, timeout="20s"), None
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError, ValueError) as err:
            raise CampaignError(f"--scheduler: cannot connect to {scheduler}: {err}") from None
    repo = _worker_environment()
    # The worker processes start with this process's sys.path; a process that has run FMUs has their
    # resources folders on it (pythonfmu adds them), holding a partial copy of the project: the
    # repository goes first so that the workers import the whole project from it.
    saved = list(sys.path)
    if not path_set:
        sys.path.insert(0, repo)
    try:
        # the workers' statistical profiler off (see _stop_worker_profiler): the nannies pass this to them;
        # another thread's caller filters the warnings itself (catch_warnings is not thread-safe)
        with contextlib.nullcontext() if path_set else warnings.catch_warnings(), \
                dask.config.set({"distributed.worker.profile.enabled": False}):
            warnings.filterwarnings("ignore", message=_PORT_TAKEN)
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
    finally:
        if not path_set:
            sys.path[:] = saved
    return Client(cluster), cluster


#: The warning of a cluster whose HTTP port 8787 is taken (another cluster): any free port does.
_PORT_TAKEN = r"(?s).*Hosting the HTTP server on port"          # the message starts "Port 8787 is already in use.\n"


def _worker_environment():
    """The environment local workers inherit: the repository on PYTHONPATH, one BLAS thread; returns the
    repository's path."""
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.environ.get("PYTHONPATH", "")
    if repo not in path.split(os.pathsep):
        os.environ["PYTHONPATH"] = repo + (os.pathsep + path if path else "")
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    return repo


def _start_local_while_calibrating(workers, calibrate):
    """(Client, LocalCluster, ``calibrate()``): the local cluster started in a thread while this thread makes the
    calibration runs (the workers spawn and import on the other cores meanwhile, instead of after them)."""
    import threading
    repo = _worker_environment()
    sys.path.insert(0, repo)
    box = {}

    def start():
        try:
            box["client"] = _start_client(workers, None, path_set=True)
        except BaseException as err:        # re-raised in the calling thread
            box["error"] = err
    thread = threading.Thread(target=start, name="campaign-cluster-start", daemon=True)
    filters = warnings.catch_warnings()
    filters.__enter__()
    warnings.filterwarnings("ignore", message=_PORT_TAKEN)
    thread.start()
    try:
        calibration = calibrate()
    except BaseException:
        thread.join()
        for closeable in box.get("client", ()):
            try:
                closeable.close()
            except Exception:
                pass
        raise
    finally:
        thread.join()
        filters.__exit__(None, None, None)
        if repo in sys.path:
            sys.path.remove(repo)
    if "error" in box:
        raise box["error"]
    return (*box["client"], calibration)


#: A batch is sized to take about this long on a worker (s): few tasks and files, yet a lost worker costs
#: little and the progress bar moves.
BATCH_SECONDS = 20.0
#: Batches in flight per worker thread (the others wait on the client, not in the scheduler's memory).
IN_FLIGHT_PER_THREAD = 3
#: How long a campaign waits for the first worker of a scheduler that has none (s).
WORKER_WAIT_S = 120.0


def batch_size(todo, seconds_per_run, threads, requested=None):
    """Runs per task: about BATCH_SECONDS of work (more for a campaign of more than 32 batches per worker thread,
    up to 10 min: fewer files), at least 4 batches per worker thread, at most 10000 runs."""
    if requested is not None:
        return requested
    seconds = min(600.0, max(BATCH_SECONDS, todo * seconds_per_run / (32 * max(threads, 1))))
    by_time = max(1, int(seconds / max(seconds_per_run, 1e-6)))
    by_balance = max(1, -(-todo // (4 * max(threads, 1))))
    return max(1, min(by_time, by_balance, 10_000))


#: The smallest batch of the campaign's end (s of work): see :func:`batches`.
TAIL_SECONDS = 2.0


def batches(todo, size, threads, seconds_per_run, fixed=False):
    """The run-id lists of the tasks, in order: ``size`` runs each, then smaller at the end.

    Guided: once fewer than 2 x threads x ``size`` runs are left to submit,
    a batch takes half a thread's share of them (left / (2 threads)), down
    to TAIL_SECONDS of work, so the last batches are short and every worker
    thread finishes within about one of them of the others (equal batches
    would leave a thread idle for up to a whole batch at the end).
    ``fixed`` (``--batch-runs``): every batch ``size`` runs."""
    floor = max(1, int(TAIL_SECONDS / max(seconds_per_run, 1e-6)))
    i = 0
    while i < todo.size:
        left = todo.size - i
        n = size if fixed else max(1, min(size, max(floor, -(-left // (2 * max(threads, 1))))))
        yield todo[i:i + n].tolist()
        i += n


class CampaignProgress:
    """Progress of a campaign on one line: runs done, runs per second, elapsed time and ETA.

    The ETA before the first batch comes back is the start estimate (less the
    time gone); after it, the remaining runs at the rate measured so far in
    this session (runs done / time since the tasks were submitted)."""

    def __init__(self, total, label, estimate_s, stream, done=0):
        self.total, self.label, self.estimate, self.stream = total, label, estimate_s, stream
        self.count = self.base = done       # runs done before the clock started (not in the rate)
        self.start = time.perf_counter()
        self._drawn = 0.0

    def update(self, n):
        self.count += n
        self.draw()

    def draw(self, force=False):
        now = time.perf_counter()
        if self.stream is None or (not force and now - self._drawn < 0.5 and self.count < self.total):
            return
        self._drawn = now
        elapsed = now - self.start
        rate = (self.count - self.base) / elapsed if elapsed > 0 else 0.0
        if self.count > self.base:
            eta = (self.total - self.count) / rate
        else:
            eta = max(self.estimate - elapsed, 0.0) if self.estimate else float("nan")
        width = 30
        filled = int(round(width * min(self.count / max(self.total, 1), 1.0)))
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {self.count}/{self.total} "
                          f"{rate:7.2f} runs/s {_clock(elapsed)} eta {_clock(eta)} ")
        if self.count >= self.total:
            self.stream.write("\n")
        self.stream.flush()

    def close(self):
        if self.stream is not None and self.count < self.total:
            self.draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


def _clock(seconds):
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60:02d}:{rest % 60:02d}"


def run_campaign(campaign_path, out_dir, workers=2, scheduler=None, runs=None, fmu_dir=None, progress=True,
                 log=sys.stderr, batch_runs=None):
    """Run (or resume) a campaign; returns the statistics (also in ``out_dir/statistics.json``).

    Parameters
    ----------
    campaign_path : str, campaign TOML file (:mod:`harness.campaign_file`)
    out_dir : str, the campaign folder (runs.parquet/, campaign.json, statistics.json, plots)
    workers : int, processes of the local cluster (ignored with ``scheduler``)
    scheduler : str or None, address of a running Dask scheduler (or the path of its scheduler file)
    runs : int or None, number of runs (overrides the file's ``runs``)
    fmu_dir : str, the FMU folder (default build/fmus; missing FMUs are built first)
    batch_runs : int or None, runs per task (default: sized from the measured time of a run)

    Raises
    ------
    CampaignError
        Bad file or options, a folder holding another campaign, no scheduler.
    CampaignLost
        The scheduler went away mid-campaign (the rows written so far are kept: run again to resume).
    """
    import numpy as np
    from harness.campaign_stats import write_statistics
    from harness.run import DEFAULT_FMU_DIR, locate_fmus
    campaign = load_campaign(campaign_path)
    if runs is not None:
        if not 1 <= runs <= 1_000_000:
            raise CampaignError(f"--runs: must be in [1, 1000000], got {runs}")
        campaign.runs = runs
    if not scheduler and not 1 <= workers <= (os.cpu_count() or 1) * 4:
        raise CampaignError(f"--workers: must be in [1, {(os.cpu_count() or 1) * 4}] on this machine, got {workers}")
    if batch_runs is not None and not 1 <= batch_runs <= 100_000:
        raise CampaignError(f"--batch-runs: must be in [1, 100000], got {batch_runs}")
    fmu_dir = os.path.abspath(fmu_dir or DEFAULT_FMU_DIR)
    scenario, _ = campaign.scenario(0)
    locate_fmus(scenario, fmu_dir, build_missing=True, log=log)   # every FMU a run needs (built if missing)
    residuals = campaign_residuals(fmu_dir, scenario.fdi_bank)
    used = {ch: campaign.thresholds.get(ch, tau) for ch, tau in residuals.items()}
    grids = {ch: g.tolist() for ch, g in threshold_grid(campaign, used).items()}

    check_campaign_paths(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    meta = {"format": "fdi-campaign", "version": 2, "name": campaign.name, "file": os.path.abspath(campaign_path),
            "campaign": campaign.raw, "thresholds": used, "threshold_grid": grids,
            "target_false_alarms_per_hour": campaign.target_false_alarms_per_hour, "fmu_dir": fmu_dir,
            "residuals": list(residuals)}
    meta_path = os.path.join(out_dir, CAMPAIGN_FILE)
    if os.path.isfile(meta_path):
        old = read_json(meta_path, CampaignError, "campaign folder file")
        if not isinstance(old, dict):
            raise CampaignError(f"campaign folder file {meta_path}: not a campaign record (a JSON object)")
        if old.get("campaign") != campaign.raw or old.get("threshold_grid") != grids:
            raise CampaignError(f"-o: {out_dir} holds the runs of another campaign (or of a changed file); "
                                "use another folder")
    write_text(meta_path, json.dumps(meta, indent=1, sort_keys=True))
    adopt_single_file(out_dir, log)
    os.makedirs(runs_dataset(out_dir), exist_ok=True)

    done = done_run_ids(out_dir)
    todo = np.setdiff1d(np.arange(campaign.runs, dtype=np.int64), done)
    n_done = int(np.count_nonzero(done < campaign.runs))
    if log is not None:
        log.write(f"campaign {campaign.name}: {todo.size} of {campaign.runs} runs to do ({n_done} done in "
                  f"{out_dir}), {campaign.stop_time:g} s each\n")
        log.flush()
    if todo.size:
        _run_tasks(campaign, todo, out_dir, residuals, fmu_dir, grids, workers, scheduler, batch_runs,
                   log, progress)
    def read(columns):
        return run_batches(out_dir, columns, list(residuals), max_run_id=campaign.runs)
    return write_statistics(out_dir, meta, read)


def _calibrate(campaign, todo, fmu_dir, grids, residuals, out_dir):
    """Run the first runs to do in this process, as a worker does (the second on the first one's reset FMUs):
    (processor seconds of a run once the FMUs are loaded, wall seconds of the first one and of the last one,
    ids run). Their rows are the dataset's first new file (not wasted)."""
    from harness.run import RunCache
    cache = RunCache()
    froze = False
    try:
        ids = [int(i) for i in todo[:2]]
        rows, times, cpus = [], [], []
        for i in ids:
            t0, c0 = time.perf_counter(), time.process_time()
            rows.append(run_case(campaign.raw, i, fmu_dir, grids, cache=cache))
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            if not froze and gc.get_freeze_count() == 0:     # as run_batch does (undone below)
                gc.collect()
                gc.freeze()
                froze = True
    finally:
        if froze:
            gc.unfreeze()
        cache.close()
    write_part(rows_table(rows, residuals), out_dir)
    return cpus[-1], times[0], times[-1], ids


def estimate_seconds(runs, cpu_per_run, first_run_s, last_run_s, threads, cores, load=None):
    """Start estimate of a campaign's wall time (s), from a measured run.

    Each worker thread runs ``cpu_per_run`` processor seconds per run; the
    threads share ``cores`` with the other processes (``load``: their number
    running, from the load average less this one; None: none, as on a cluster's
    own nodes), so they get min(threads, cores x threads / (others +
    threads)) cores between them. The first run of a worker also loads the FMUs
    (``first_run_s`` - ``last_run_s``, once: the workers load in parallel).
    """
    others = 0.0 if load is None else max(load - 1.0, 0.0)
    share = min(threads, cores * threads / max(others + threads, cores))
    return runs * cpu_per_run / max(share, 1e-9) + max(first_run_s - last_run_s, 0.0)


def _run_tasks(campaign, todo, out_dir, residuals, fmu_dir, grids, workers, scheduler, batch_runs, log, progress):
    """Submit the runs ``todo`` in batches, a bounded number in flight; write each batch as it comes back."""
    from dask.distributed import as_completed

    def calibrate():
        return _calibrate(campaign, todo, fmu_dir, grids, residuals, out_dir)
    if scheduler:               # connected first: a scheduler that cannot be reached runs nothing
        client, cluster = _start_client(workers, scheduler)
        calibration = None
    else:
        client, cluster, calibration = _start_local_while_calibrating(workers, calibrate)
    bar = None
    # a lost scheduler is reported in one line (CampaignLost), not in the client's reconnection tracebacks
    quiet = [(logging.getLogger(n), logging.getLogger(n).level) for n in ("distributed.client", "distributed.comm",
                                                                           "distributed.core", "distributed.batched")]
    for logger, _ in quiet:
        logger.setLevel(logging.CRITICAL)
    try:
        threads = sum(client.nthreads().values()) if scheduler else workers
        if threads == 0:            # a batch system's workers may still be queued
            if log is not None:
                log.write(f"campaign {campaign.name}: waiting up to {WORKER_WAIT_S:g} s for a worker of {scheduler}\n")
                log.flush()
            try:
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except (TimeoutError, OSError):
                raise CampaignError(f"--scheduler: {scheduler} has no workers (waited {WORKER_WAIT_S:g} s)") from None
            threads = sum(client.nthreads().values())
        cores = threads if scheduler else min(workers, os.cpu_count() or 1)
        cpu_run, first_run, per_run, calibrated = calibration or calibrate()
        todo = todo[len(calibrated):]
        size = batch_size(todo.size, per_run, threads, batch_runs)
        load = None if scheduler else os.getloadavg()[0]
        estimate = estimate_seconds(todo.size, cpu_run, first_run, per_run, threads, cores, load)
        if log is not None:
            busy = "" if load is None else f", load average {load:.1f}"
            log.write(f"campaign {campaign.name}: {cpu_run * 1e3:.0f} ms of processor per run measured here "
                      f"(first run {first_run:.2f} s); {todo.size} runs left in batches of {size} on {threads} "
                      f"worker thread(s), {cores} core(s){busy}: about {_clock(estimate)} (h:mm:ss / mm:ss)\n")
            log.flush()
        bar = CampaignProgress(todo.size + len(calibrated), f"campaign {campaign.name}", estimate,
                               log if progress else None, done=len(calibrated))
        raw = campaign.raw      # a few kB in each task: no scattered data to lose with the workers holding it
        batches_left = batches(todo, size, threads, per_run, fixed=batch_runs is not None)
        pending = {}            # future key -> run ids
        seq = [0]

        def submit(ids):
            seq[0] += 1
            f = client.submit(run_batch, raw, ids, fmu_dir, grids, list(residuals), pure=False, retries=0,
                              key=f"{campaign.name}-batch-{ids[0]}-{len(ids)}-{seq[0]}")
            pending[f.key] = ids
            return f
        window = as_completed([submit(ids) for ids in itertools.islice(batches_left, IN_FLIGHT_PER_THREAD * threads)])
        counted = time.perf_counter()
        for future in window:
            ids = pending.pop(future.key)
            if future.status == "cancelled" or client.status not in ("running", "connecting"):
                raise CampaignLost(_lost_message(scheduler, out_dir))
            try:
                table = future.result()
            except Exception as err:           # the worker died allowed-failures times (KilledWorker)
                if not _connected(client):
                    raise CampaignLost(_lost_message(scheduler, out_dir)) from None
                if len(ids) > 1:                # again one run per task: only the culprit fails
                    for i in ids:
                        window.add(submit([i]))
                    future.release()
                    continue
                error = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"[:500]
                table = rows_table([{"run_id": i, "status": "failed", "error": error} for i in ids], residuals)
            write_part(table, out_dir)
            future.release()
            bar.update(len(ids))
            if scheduler and time.perf_counter() - counted > 5.0:    # workers come and go on a cluster
                threads, counted = max(1, sum(client.nthreads().values())), time.perf_counter()
            for ids in itertools.islice(batches_left, max(0, IN_FLIGHT_PER_THREAD * threads - len(pending))):
                window.add(submit(ids))
    except CampaignLost:
        raise
    except (OSError, TimeoutError) as err:
        if scheduler and not _connected(client):
            raise CampaignLost(_lost_message(scheduler, out_dir)) from None
        raise
    finally:
        if bar is not None:
            bar.close()
        try:
            client.close(timeout=5)
        except Exception:
            pass
        if cluster is not None:
            cluster.close()
        for logger, level in quiet:
            logger.setLevel(level)


def _connected(client):
    try:
        return client.status == "running" and client.scheduler_comm is not None and \
            not client.scheduler_comm.comm.closed()
    except Exception:
        return False


def _lost_message(scheduler, out_dir):
    where = f"the scheduler {scheduler}" if scheduler else "the local cluster's scheduler"
    return (f"--scheduler: lost {where} mid-campaign; the rows written so far are kept in "
            f"{runs_dataset(out_dir)}: run the same command again to resume")
