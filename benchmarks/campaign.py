"""Campaign benchmark (issue 25): per-run overhead, parallel efficiency, client memory, the start estimate.

    PYTHONPATH=. .venv/bin/python benchmarks/campaign.py [--fmus build/native] [--workers 2]
        [--parts overhead,throughput,memory,estimate,endphase] [--overhead-runs 3000] [--throughput-runs 600]
        [--memory-runs 100000] [--memory-stop-time 0.02] [--end-rows 20000,100000] [--end-from DIR]
        [-o build/bench_campaign]

Every figure comes from real campaigns (:func:`harness.campaign.run_campaign`
on a LocalCluster of ``--workers`` single-thread processes, the FMUs of
``--fmus``), of the example campaign's distributions
(harness/campaigns/example.toml):

* **overhead**: ``--overhead-runs`` runs of 2 s (onset drawn in [0.5, 1.5] s).
  Per-run overhead = what a run costs beyond its stepping loop: wall
  (campaign wall time x workers / runs - mean stepping wall time; client,
  Dask, set-up, metrics and the dataset writes all included) and processor
  (the workers' processor time / runs - mean stepping processor time: the
  figure of an idle machine). The same in one process (run_case one run after
  the other, the instances reused) for comparison.
* **throughput**: one run of 60 s alone in this process gives the single-run
  stepping speed (simulated / stepping wall); then ``--throughput-runs``
  runs of 60 s, all with turbulence (light or moderate) and sensor noise:
  aggregate speed = simulated time / campaign wall; parallel efficiency =
  aggregate / (workers x single-run speed). Also from processor time.
* **memory**: ``--memory-runs`` runs of ``--memory-stop-time`` s; the
  client's resident memory (this process: the client and its statistics)
  sampled every 0.5 s (also written as they come to ``OUTPUT/memory_rss.csv``: seconds, runs
  written, MB): peak, and at 10 %, 50 % and 100 % of the runs; the peaks of the running phase and of
  the end phase (every run written: the statistics and plots), and the maximum resident set.
  ``--memory-rows N``: then the rows copied under new run ids up to N and
  the command run again on that dataset (resume: reads the ids, nothing to
  do, the statistics in chunks): the client's peak memory at N rows, when
  the machine is too busy to run N real runs in the time at hand.
* **endphase**: the end phase alone, whose memory must not grow with the
  number of rows: the command run again on a finished campaign folder of
  ``--end-rows`` rows (a real campaign's rows, ``--end-from``, default the
  memory part's; copied under new run ids past its own count), in a fresh
  process each: resident memory after importing harness.campaign, peak,
  maximum resident set, and the peak's growth per 100 000 rows.
* **estimate**: the example campaign as it is (40 runs of 60 s): the
  estimate the command prints at the start against the measured time from
  that line to the last run written, and the whole command.

Timings are wall clock on a shared machine: other processes slow them
down; the processor-time figures are those of the same machine idle.
"""
import argparse
import json
import math
import os
import re
import shutil
import sys
import threading
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
from design.common.cost_limits import format_duration  # noqa: E402  (after the path insert)

EXAMPLE = os.path.join(REPO, "harness", "campaigns", "example.toml")


def write_campaign(path, raw):
    """Write a campaign table as TOML (the subset campaign files use)."""
    def value(v):
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return json.dumps(v)
    lines = [f"{k} = {value(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {value(vv)}" for kk, vv in v.items()]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path


def example(**changes):
    from harness.campaign_file import load_campaign
    raw = json.loads(json.dumps(load_campaign(EXAMPLE).raw))
    sample = changes.pop("sample", {})
    raw.update(changes)
    raw["sample"].update(sample)
    return raw


class StampedLog:
    """A log stream that keeps each line with the time it was written."""

    def __init__(self, echo=None):
        self.lines, self.echo, self._part = [], echo, ""

    def write(self, text):
        self._part += text
        while "\n" in self._part:
            line, self._part = self._part.split("\n", 1)
            self.lines.append((time.perf_counter(), line))
            if self.echo is not None:
                self.echo.write(line[-200:] + "\n")

    def flush(self):
        pass


class RssSampler(threading.Thread):
    """This process's resident memory (MB) every ``period`` s, with the runs written so far."""

    def __init__(self, out_dir, period=0.5, record=None):
        super().__init__(daemon=True)
        import psutil
        self.proc, self.out_dir, self.period, self.record = psutil.Process(), out_dir, period, record
        self.samples, self.stop = [], threading.Event()

    def runs_written(self):
        folder = os.path.join(self.out_dir, "runs.parquet")
        total = 0
        for name in os.listdir(folder) if os.path.isdir(folder) else []:
            m = re.match(r"part-\d+-(\d+)\.parquet$", name)
            total += int(m.group(1)) if m else 0
        return total

    def run(self):
        t0 = time.perf_counter()
        fh = open(self.record, "w") if self.record else None       # the samples as they come (s, runs, MB)
        try:
            while not self.stop.is_set():
                self.samples.append((self.runs_written(), self.proc.memory_info().rss / 2 ** 20))
                if fh is not None:
                    fh.write(f"{time.perf_counter() - t0:.1f},{self.samples[-1][0]},{self.samples[-1][1]:.1f}\n")
                    fh.flush()
                self.stop.wait(self.period)
        finally:
            if fh is not None:
                fh.close()


def campaign(raw, out_dir, fmu_dir, workers, runs, log=None, columns=()):
    """Run a campaign; (wall s, statistics, rows table of ``columns`` (None without any), log).

    Only the columns a part needs are read back, after the command: the whole table of a 100 000-run campaign
    is about 230 MB of Arrow buffers (2.3 kB a row, most of it the ROC lists), which is the benchmark's, not the
    command's."""
    from harness.campaign import read_runs, run_campaign
    shutil.rmtree(out_dir, ignore_errors=True)
    os.makedirs(out_dir)
    path = write_campaign(os.path.join(out_dir + ".toml"), raw)
    log = log or StampedLog()
    t0 = time.perf_counter()
    stats = run_campaign(path, out_dir, workers=workers, runs=runs, fmu_dir=fmu_dir, progress=False, log=log)
    wall = time.perf_counter() - t0
    return wall, stats, read_runs(out_dir, list(columns)) if columns else None, log


def part_overhead(args):
    import numpy as np
    from harness.campaign import campaign_residuals, run_case
    from harness.campaign_file import parse_campaign, threshold_grid
    raw = example(stop_time=2.0, sample={"onset": {"uniform": [0.5, 1.5]}})
    c = parse_campaign(raw)
    res = campaign_residuals(args.fmus)
    grids = {ch: g.tolist() for ch, g in threshold_grid(c, {ch: c.thresholds.get(ch, t)
                                                            for ch, t in res.items()}).items()}
    # one process, the instances reused (after a first run that loads them), frozen for the GC as in run_batch
    import gc
    run_case(raw, 0, args.fmus, grids)
    gc.collect()
    gc.freeze()
    n = min(200, args.overhead_runs)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = [run_case(raw, i, args.fmus, grids) for i in range(n)]
    wall1, cpu1 = time.perf_counter() - t0, time.process_time() - c0
    step1 = np.mean([r["stepping_s"] for r in rows])
    stepc1 = np.mean([r["stepping_cpu_s"] for r in rows])
    print(f"\n[overhead] runs of 2 s, {args.fmus}")
    print(f"  one process, {n} runs: {wall1 / n * 1e3:6.1f} ms wall per run ({step1 * 1e3:5.1f} ms stepping): "
          f"overhead {(wall1 / n - step1) * 1e3:5.1f} ms wall; {cpu1 / n * 1e3:5.1f} ms processor per run "
          f"({stepc1 * 1e3:5.1f} stepping): overhead {(cpu1 / n - stepc1) * 1e3:5.1f} ms processor")
    cpu0 = _children_cpu()
    wall, stats, table, _ = campaign(raw, os.path.join(args.output, "overhead"), args.fmus, args.workers,
                                     args.overhead_runs,
                                     columns=("run_id", "stepping_s", "stepping_cpu_s", "wall_time_s", "cpu_time_s"))
    cpu = _children_cpu() - cpu0
    t = table.to_pydict()
    runs = len(t["run_id"])
    step = float(np.nansum(np.asarray(t["stepping_s"], dtype=float))) / runs
    stepc = float(np.nansum(np.asarray(t["stepping_cpu_s"], dtype=float))) / runs
    print(f"  campaign, {runs} runs on {args.workers} workers ({stats['failed']} failed): {wall:6.1f} s wall, "
          f"{wall * args.workers / runs * 1e3:6.1f} ms wall x workers per run, {step * 1e3:5.1f} ms stepping: "
          f"overhead {(wall * args.workers / runs - step) * 1e3:5.1f} ms wall per run (cluster start-up and "
          f"statistics included)")
    task = float(np.nansum(np.asarray(t["wall_time_s"], dtype=float))) / runs
    task_cpu = float(np.nansum(np.asarray(t["cpu_time_s"], dtype=float))) / runs
    print(f"  campaign, processor time of the workers (their start-up included): {cpu / runs * 1e3:5.1f} ms per run, "
          f"{stepc * 1e3:5.1f} ms stepping: overhead {(cpu / runs - stepc) * 1e3:5.1f} ms processor per run "
          f"(target <= 25 ms)")
    print(f"  in the workers, a run's own wall time {task * 1e3:5.1f} ms, its stepping {step * 1e3:5.1f} ms: "
          f"{(task - step) * 1e3:5.1f} ms set-up, reset and metrics per run")
    print(f"  in the workers, a run's own processor time {task_cpu * 1e3:5.1f} ms, its stepping {stepc * 1e3:5.1f} ms: "
          f"OVERHEAD {(task_cpu - stepc) * 1e3:5.1f} ms processor per run beyond the stepping (target <= 25 ms); "
          f"the workers' other processor time (start-up, Dask) {(cpu / runs - task_cpu) * 1e3:5.1f} ms per run")


def _maxrss_mb():
    """The maximum resident set size of this process so far (MB): VmHWM, the high-water mark of its own memory
    (getrusage's ru_maxrss, which `time -v` prints, starts a child process at its parent's)."""
    try:
        with open("/proc/self/status") as fh:
            return next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:")) / 1024.0
    except (OSError, StopIteration):
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _children_cpu():
    """Processor time (s) of this process's finished and live child processes (the Dask workers)."""
    import psutil
    me = psutil.Process()
    total = os.times().children_user + os.times().children_system
    for child in me.children(recursive=True):
        try:
            ct = child.cpu_times()
            total += ct.user + ct.system
        except psutil.Error:
            pass
    return total


def part_throughput(args):
    import numpy as np
    from harness.campaign import campaign_residuals, run_case
    from harness.campaign_file import parse_campaign, threshold_grid
    raw = example(sample={"turbulence": {"choices": ["light", "moderate"]}, "noise": {"uniform": [0.5, 1.0]}})
    c = parse_campaign(raw)
    res = campaign_residuals(args.fmus)
    grids = {ch: g.tolist() for ch, g in threshold_grid(c, {ch: c.thresholds.get(ch, t)
                                                            for ch, t in res.items()}).items()}
    singles = [run_case(raw, i, args.fmus, grids) for i in range(4)][1:]      # the first loads the FMUs
    single = float(np.median([r["simulated_s"] / r["stepping_s"] for r in singles]))
    single_cpu = float(np.median([r["simulated_s"] / r["stepping_cpu_s"] for r in singles]))
    cpu0 = _children_cpu()
    wall, stats, table, _ = campaign(raw, os.path.join(args.output, "throughput"), args.fmus, args.workers,
                                     args.throughput_runs, columns=("simulated_s", "cpu_time_s", "stepping_cpu_s"))
    cpu = _children_cpu() - cpu0
    simulated = float(np.nansum(np.asarray(table.column("simulated_s").to_pylist(), dtype=float)))
    agg = simulated / wall
    print(f"\n[throughput] runs of 60 s with turbulence and sensor noise, {args.fmus}")
    print(f"  single run stepping alone: {single:6.0f}x real time (wall), {single_cpu:6.0f}x (processor)")
    print(f"  campaign of {table.num_rows} runs on {args.workers} workers ({stats['failed']} failed): {wall:6.1f} s "
          f"wall, aggregate {agg:6.0f}x real time = {agg / single:4.2f} x the single-run speed, parallel efficiency "
          f"{agg / (args.workers * single) * 100:4.0f} % (target >= 50 %)")
    print(f"  processor time of the workers {cpu:6.1f} s: {simulated / cpu:6.0f}x real time per core, "
          f"{simulated / cpu / single_cpu * 100:4.0f} % of the single run's processor speed; runs per second per "
          f"core {table.num_rows / cpu:5.2f} (60 s runs)")
    run_cpu = float(np.nansum(np.asarray(table.column("cpu_time_s").to_pylist(), dtype=float)))
    step_cpu = float(np.nansum(np.asarray(table.column("stepping_cpu_s").to_pylist(), dtype=float)))
    print(f"  in the workers' rows: whole runs at {simulated / run_cpu:6.0f}x real time per core (processor), their "
          f"stepping at {simulated / step_cpu:6.0f}x; the rest of the workers' processor time (start-up, Dask) "
          f"{cpu - run_cpu:5.1f} s")
    print_scale_table(table.num_rows / cpu, table.num_rows / wall / args.workers, raw["stop_time"])


def print_scale_table(per_core, per_core_here, stop_time):
    """The docs' scale table (markdown) from measured runs per second per core.

    With no false alarm in T flight hours, the 95 % upper bound of the rate is
    -ln(0.05) / T ~ 3.0 / T per hour: T = 3.0 / rate."""
    import math
    z = -math.log(0.05)
    print(f"\n  scale table: {per_core:.2f} runs/s per core (processor time: an idle core), {per_core_here:.2f} "
          f"measured here per worker (wall, this machine's load); runs of {stop_time:g} s")
    print("  | false alarms per flight hour (95 % bound) | flight hours | runs | core-hours | wall, 2 cores | "
          "wall, 100 cores | wall, 1000 cores |")
    print("  |---|---|---|---|---|---|---|")
    for rate in (1.0, 1e-3, 1e-5):
        hours = z / rate
        runs = hours * 3600.0 / stop_time
        core_h = runs / per_core / 3600.0
        walls = " | ".join(format_duration(core_h * 3600.0 / n) for n in (2, 100, 1000))
        print(f"  | {rate:g} | {hours:,.0f} | {runs:,.0f} | {core_h:,.3g} | {walls} |")


def part_memory(args):
    raw = example(stop_time=args.memory_stop_time, runs=args.memory_runs,
                  sample={"onset": {"uniform": [0.0, args.memory_stop_time / 2]}})
    out = os.path.join(args.output, "memory")
    shutil.rmtree(out, ignore_errors=True)          # before the sampler counts the runs written
    sampler = RssSampler(out, record=out + "_rss.csv")
    sampler.start()
    cpu0, own0 = _children_cpu(), time.process_time()
    wall, stats, _, _ = campaign(raw, out, args.fmus, args.workers, args.memory_runs)
    cpu, own = _children_cpu() - cpu0, time.process_time() - own0
    sampler.stop.set()
    sampler.join()
    s = sampler.samples
    peak = max(m for _, m in s)

    def at(frac):
        return next((m for n, m in s if n >= frac * args.memory_runs), s[-1][1])
    running = [m for n, m in s if n < stats["runs"]]
    end = [m for n, m in s if n >= stats["runs"]]       # every run written: the statistics and plots
    files = len(os.listdir(os.path.join(out, "runs.parquet")))
    print(f"\n[memory] {stats['runs']} runs of {args.memory_stop_time:g} s on {args.workers} workers: {wall:6.1f} s, "
          f"{stats['runs'] / wall:6.1f} runs/s, {files} dataset files")
    print(f"  client resident memory: peak {peak:6.0f} MB (target < 500 MB); at 10 % of the runs {at(0.1):5.0f} MB, "
          f"50 % {at(0.5):5.0f} MB, 100 % {at(1.0):5.0f} MB, after the statistics {s[-1][1]:5.0f} MB")
    print(f"  by phase: running peak {max(running, default=float('nan')):6.0f} MB, end phase (cluster closed, statistics and plots "
          f"from the dataset) peak {max(end, default=float('nan')):6.0f} MB ({len(end)} samples); maximum resident "
          f"set of this process {_maxrss_mb():6.0f} MB")
    print(f"  processor time: workers {cpu:6.0f} s ({cpu / stats['runs'] * 1e3:5.1f} ms per run), client {own:6.0f} s")
    # the client's growth while the runs come in: a straight line through the samples from 10 % of the runs to
    # the last one before the statistics, extrapolated to 100 000 runs (the statistics' peak added on top)
    during = [(n, m) for n, m in s if 0.1 * args.memory_runs <= n < args.memory_runs]
    if len(during) >= 2 and during[-1][0] > during[0][0]:
        import numpy as np
        slope, icpt = np.polyfit([n for n, _ in during], [m for _, m in during], 1)
        grown = slope * (100_000 - args.memory_runs)
        print(f"  growth while the runs came in: {slope * 1e4:+6.1f} MB per 10 000 runs (a line through "
              f"{len(during)} samples from 10 % to 100 %); extrapolated to 100 000 runs: {icpt + slope * 1e5:5.0f} MB "
              f"while running, peak about {peak + max(grown, 0.0):5.0f} MB")
    if args.memory_rows > stats["runs"]:
        replicated_resume(args, raw, out, stats["runs"])


def replicated_resume(args, raw, out, runs):
    """The client's side of a campaign of ``--memory-rows`` runs: the real rows copied under new run ids (k x runs
    + id) into a dataset of that many rows, then the command run on it again: it reads the run ids, finds
    nothing to do and computes the statistics from the dataset. Peak resident memory of this process."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    from harness.campaign import run_campaign
    big = os.path.join(args.output, "memory_rows")
    shutil.rmtree(big, ignore_errors=True)
    os.makedirs(os.path.join(big, "runs.parquet"))
    shutil.copy(os.path.join(out, "campaign.json"), big)
    parts = [pq.read_table(os.path.join(out, "runs.parquet", f))
             for f in sorted(os.listdir(os.path.join(out, "runs.parquet")))]
    copies = -(-args.memory_rows // runs)
    for k in range(copies):
        for j, t in enumerate(parts):
            ids = pc.add(t.column("run_id"), pa.scalar(k * runs, pa.int64()))
            t2 = t.set_column(t.schema.get_field_index("run_id"), "run_id", ids)
            pq.write_table(t2, os.path.join(big, "runs.parquet", f"part-{k:04d}-{j:05d}.parquet"))
    del parts
    path = write_campaign(os.path.join(big + ".toml"), raw)
    sampler = RssSampler(big)
    sampler.start()
    t0 = time.perf_counter()
    stats = run_campaign(path, big, workers=args.workers, runs=args.memory_rows, fmu_dir=args.fmus, progress=False,
                         log=StampedLog())
    wall = time.perf_counter() - t0
    sampler.stop.set()
    sampler.join()
    print(f"  {stats['runs']} rows ({runs} real rows copied under new run ids), the command run again on them: "
          f"nothing to do, statistics from the dataset in {wall:5.1f} s; client peak resident memory "
          f"{max(m for _, m in sampler.samples):6.0f} MB (at the start {sampler.samples[0][1]:5.0f} MB)")


def part_endphase(args):
    """The end phase alone (the command run again on a finished campaign's folder: nothing to do, the
    statistics and plots from the dataset) on ``--end-rows`` rows, each in a fresh process: its resident
    memory after the imports, its peak, its maximum resident set. The rows are a real campaign's (``--end-from``,
    default the memory part's folder), taken in order or copied under new run ids up to the count."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    from harness.campaign import dataset_files
    src = args.end_from or os.path.join(args.output, "memory")
    files = dataset_files(src)
    if not files:
        raise SystemExit(f"--end-from: {src} holds no runs dataset (run --parts memory first, or name a campaign folder)")
    with open(os.path.join(src, "campaign.json")) as fh:
        meta = json.load(fh)
    runs = sum(pq.ParquetFile(f).metadata.num_rows for f in files)
    print(f"\n[endphase] the end phase alone, in a fresh process each, on rows of {src} ({runs} rows, "
          f"{len(files)} files)")
    print("  | rows | files | resident after importing harness.campaign, MB | peak in the end phase, MB | growth, MB | maximum resident set, MB | wall, s |")
    print("  |---|---|---|---|---|---|---|")
    results = []
    for n in [int(x) for x in args.end_rows.split(",")]:
        big = os.path.join(args.output, f"endphase_{n}")
        shutil.rmtree(big, ignore_errors=True)
        os.makedirs(os.path.join(big, "runs.parquet"))
        shutil.copy(os.path.join(src, "campaign.json"), big)
        written, k, parts = 0, 0, 0
        while written < n:
            for f in files:
                if written >= n:
                    break
                t = pq.read_table(f)
                t = t.slice(0, n - written)
                ids = pc.add(t.column("run_id"), pa.scalar(k * runs, pa.int64()))
                t = t.set_column(t.schema.get_field_index("run_id"), "run_id", ids)
                pq.write_table(t, os.path.join(big, "runs.parquet", f"part-{k:04d}-{parts:05d}.parquet"))
                written, parts = written + t.num_rows, parts + 1
            k += 1
        path = write_campaign(big + ".toml", meta["campaign"])
        import subprocess
        env = dict(os.environ, PYTHONPATH=REPO)
        out = subprocess.run([sys.executable, os.path.abspath(__file__), "--end-child", big, "--end-toml", path,
                              "--fmus", args.fmus, "--end-count", str(n)], env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"endphase child failed: {out.stderr.strip().splitlines()[-1:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        results.append((n, r))
        print(f"  | {n:,} | {parts} | {r['base_mb']:.0f} | {r['peak_mb']:.0f} | {r['peak_mb'] - r['base_mb']:+.0f} | "
              f"{r['maxrss_mb']:.0f} | {r['wall_s']:.1f} |", flush=True)
    if len(results) >= 2:
        (n0, r0), (n1, r1) = results[0], results[-1]
        slope = (r1["peak_mb"] - r0["peak_mb"]) / (n1 - n0) * 1e5
        print(f"  end-phase peak from {n0:,} to {n1:,} rows: {slope:+.1f} MB per 100 000 rows")


def _end_child(args):
    """(child of part_endphase) run the command again on a finished folder; print one JSON line of its memory."""
    from harness.campaign import run_campaign
    import psutil
    proc = psutil.Process()
    base = proc.memory_info().rss / 2 ** 20
    peak, stop = [base], threading.Event()

    def sample():
        while not stop.is_set():
            peak[0] = max(peak[0], proc.memory_info().rss / 2 ** 20)
            stop.wait(0.02)
    th = threading.Thread(target=sample, daemon=True)
    th.start()
    t0 = time.perf_counter()
    stats = run_campaign(args.end_toml, args.end_child, workers=1, runs=args.end_count, fmu_dir=args.fmus,
                         progress=False, log=None)
    wall = time.perf_counter() - t0
    stop.set()
    th.join()
    assert stats["runs"] == args.end_count, stats["runs"]
    print(json.dumps({"base_mb": base, "peak_mb": peak[0], "maxrss_mb": _maxrss_mb(), "wall_s": wall}))


def part_estimate(args):
    from harness.campaign_file import load_campaign
    raw = json.loads(json.dumps(load_campaign(EXAMPLE).raw))
    log = StampedLog()
    t0 = time.perf_counter()
    wall, stats, table, log = campaign(raw, os.path.join(args.output, "example"), args.fmus, args.workers, None, log)
    line = next((t, text) for t, text in log.lines if "about" in text and "per run measured" in text)
    m = re.search(r"about (\d+):(\d+)(?::(\d+))?", line[1])
    parts = [int(g) for g in m.groups() if g is not None]
    estimate = parts[0] * 60 + parts[1] if len(parts) == 2 else parts[0] * 3600 + parts[1] * 60 + parts[2]
    out = os.path.join(args.output, "example", "runs.parquet")
    last = max(os.stat(os.path.join(out, f)).st_mtime for f in os.listdir(out))
    measured = last - (time.time() - (time.perf_counter() - line[0]))
    print(f"\n[estimate] the example campaign ({stats['runs']} runs of {raw['stop_time']:g} s) on {args.workers} "
          f"workers, {args.fmus}")
    print(f"  printed at the start: {line[1].split(': ', 1)[1]}")
    print(f"  estimate {estimate:5.0f} s, measured from that line to the last run written {measured:5.1f} s: "
          f"error {(estimate - measured) / measured * 100:+4.0f} % (target within 30 %); the whole command "
          f"{wall:5.1f} s (cluster start-up and statistics included)")


PARTS = ("overhead", "throughput", "memory", "endphase", "estimate")


def positive_int(text):
    """argparse type: an integer >= 1 (else the option's one-line error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--fmus", default=os.path.join(REPO, "build", "native"))
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--parts", default="overhead,throughput,memory,estimate")
    p.add_argument("--overhead-runs", type=positive_int, default=3000)
    p.add_argument("--throughput-runs", type=positive_int, default=600)
    p.add_argument("--memory-runs", type=positive_int, default=100_000)
    p.add_argument("--memory-stop-time", type=float, default=0.02)
    p.add_argument("--memory-rows", type=int, default=0,
                   help="also copy the memory part's rows up to this many run ids and time the client on them")
    p.add_argument("--end-rows", default="20000,100000",
                   help="endphase: the row counts to time the end phase on (comma-separated)")
    p.add_argument("--end-from", default=None, help="endphase: the campaign folder whose rows are used "
                   "(default OUTPUT/memory)")
    p.add_argument("--end-child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--end-toml", default=None, help=argparse.SUPPRESS)
    p.add_argument("--end-count", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("-o", "--output", default=os.path.join(REPO, "build", "bench_campaign"))
    args = p.parse_args(argv)
    unknown = [part for part in args.parts.split(",") if part not in PARTS]
    if unknown:
        p.error(f"--parts: unknown part {unknown[0]!r} (one of {', '.join(PARTS)})")
    if not (args.memory_stop_time > 0 and math.isfinite(args.memory_stop_time)):
        p.error(f"--memory-stop-time: must be positive and finite, got {args.memory_stop_time}")
    args.fmus = os.path.abspath(args.fmus)
    if not args.end_child and not os.path.isdir(args.fmus):
        p.error(f"--fmus: no such folder: {args.fmus} (python -m fmus build --backend native --platforms host -o DIR)")
    if args.end_child:
        return _end_child(args)
    os.makedirs(args.output, exist_ok=True)
    print(f"campaign benchmark: {args.workers} workers, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f} at the start")
    for part in args.parts.split(","):
        {"overhead": part_overhead, "throughput": part_throughput, "memory": part_memory,
         "endphase": part_endphase, "estimate": part_estimate}[part](args)
    print(f"\nload average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
