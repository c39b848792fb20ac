"""Campaigns at scale (issue 25): FMU instances reset and reused, the runs dataset, a real multi-process Dask
cluster that loses a worker and then its scheduler.

Truths: a fresh instance of the same FMU (reset-and-rerun must give its results to the bit); run ids counted
by the three readers (pyarrow.dataset, pandas, DuckDB); the rows of the same runs made in this process; the
files' inodes and modification times (appended, never rewritten).
"""
import glob
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fmu_test_support import REPO, built_fmus, built_native_fmus
from test_campaign import BASE, CAMPAIGN, _same_row, _write_campaign


@pytest.mark.parametrize("backend", ["pythonfmu", "native-fmi2", "native-fmi3"])
def test_a_reset_instance_reruns_like_a_fresh_one(backend):
    """run A, run B (other seed, fault, flight condition), run A again on the same reset instances: the last run
    equals A on fresh instances, every logged signal to the bit; the instances were reused, not remade."""
    from harness.run import RunCache, run_scenario
    from harness.scenario import parse_scenario
    folder = {"pythonfmu": built_fmus, "native-fmi2": lambda: built_native_fmus(2),
              "native-fmi3": lambda: built_native_fmus(3)}[backend]()
    a = parse_scenario(dict(BASE, stop_time=3.0))
    b = parse_scenario(dict(BASE, stop_time=2.0, seed=99, trim={"speed": 23.0, "altitude": 200.0},
                            fault=[{"channel": "thrust", "kind": "bias", "start": 0.5, "magnitude": 2.0}]))

    def run(scenario, cache):
        s = run_scenario(scenario, None, fmu_dir=folder, progress=False, log=None, write_files=False,
                         keep_result=True, cache=cache)
        return s, s.pop("result")
    fresh_summary, fresh = run(a, None)
    cache = RunCache()
    try:
        run(a, cache)
        made = cache.pool.instantiated
        run(b, cache)
        summary, again = run(a, cache)
        assert cache.pool.instantiated == made and cache.pool.reused >= 2 * made, (made, cache.pool.reused)
        assert all("reset" in how for how in again.closing.values()), again.closing
    finally:
        cache.close()
    assert again.columns == fresh.columns
    assert np.array_equal(again.data, fresh.data, equal_nan=True)
    assert np.std(again.column("wind.w")) > 0.0 and summary["faults"] == fresh_summary["faults"]


@pytest.mark.parametrize("backend", ["pythonfmu", "native-fmi2", "native-fmi3"])
def test_a_campaign_row_recording_only_its_signals_equals_the_full_recording(backend, monkeypatch):
    """run_case records only the residuals, test statistics and alarm flags (harness.campaign.RECORDED): its
    Result's columns are those of the full recording to the bit, and its rows equal, every column but the
    timings, the rows computed from the full recording (every logged signal), with turbulence and noise."""
    import harness.campaign as hc
    from harness.campaign_file import parse_campaign, threshold_grid
    from harness.run import prepare_run, simulate
    folder = {"pythonfmu": built_fmus, "native-fmi2": lambda: built_native_fmus(2),
              "native-fmi3": lambda: built_native_fmus(3)}[backend]()
    raw = json.loads(json.dumps(CAMPAIGN))
    raw["sample"]["turbulence"] = {"choices": ["light", "moderate"]}
    c = parse_campaign(raw)
    res = hc.campaign_residuals(folder)
    grids = {ch: g.tolist() for ch, g in threshold_grid(c, {ch: c.thresholds.get(ch, t)
                                                            for ch, t in res.items()}).items()}
    scenario, _ = c.scenario(1)
    prepared = prepare_run(scenario, folder, build_missing=False, log=None)
    full, _ = simulate(prepared)
    kept, _ = simulate(prepared, record=hc._recorded)
    assert kept.columns == [col for col in full.columns if col.startswith(hc.RECORDED)] and len(kept.columns) >= 6
    assert np.array_equal(kept.data, full.data[:, [full.columns.index(col) for col in kept.columns]])
    assert len(full.columns) > 3 * len(kept.columns)
    recorded = [hc.run_case(raw, i, folder, grids) for i in range(3)]
    monkeypatch.setattr(hc, "_recorded", lambda column: True)          # every logged signal, as before
    everything = [hc.run_case(raw, i, folder, grids) for i in range(3)]
    for a, b in zip(recorded, everything):
        assert a["status"] == "completed", a["error"]
        assert _same_row(a, b, skip=("wall_time_s", "worker", "stepping_s", "stepping_cpu_s", "cpu_time_s"))


def test_batches_shrink_at_the_end_and_cover_every_run_once():
    """Guided batches: full size while many runs are left, then half a thread's share, down to 2 s of work;
    every run id once, in order; --batch-runs keeps them equal."""
    from harness.campaign import batches
    todo = np.arange(5, 603, dtype=np.int64)
    sizes = [len(b) for b in batches(todo, 66, 2, 0.3)]
    assert np.concatenate([np.asarray(b) for b in batches(todo, 66, 2, 0.3)]).tolist() == todo.tolist()
    assert sizes[:6] == [66] * 6 and sum(sizes) == todo.size
    assert all(a >= b for a, b in zip(sizes[:-1], sizes[1:])) and max(sizes[-4:]) <= 6
    assert [len(b) for b in batches(todo, 66, 2, 0.3, fixed=True)] == [66] * 9 + [4]
    assert [len(b) for b in batches(np.arange(3), 10, 4, 5.0)] == [1, 1, 1]          # 5 s runs: floor 1 run


def _dataset_files(out):
    """{file name: (inode, mtime_ns, size)} of the dataset's files."""
    return {os.path.basename(p): (os.stat(p).st_ino, os.stat(p).st_mtime_ns, os.stat(p).st_size)
            for p in glob.glob(os.path.join(out, "runs.parquet", "*.parquet"))}


def _readers_agree(out, n):
    """pyarrow.dataset, pandas and DuckDB read the folder as one table of runs 0..n-1, each once."""
    import duckdb
    import pandas as pd
    import pyarrow.dataset as ds
    folder = os.path.join(out, "runs.parquet")
    table = ds.dataset(folder, format="parquet").to_table()
    ids = sorted(table.column("run_id").to_pylist())
    assert ids == list(range(n))
    frame = pd.read_parquet(folder)
    assert sorted(frame["run_id"].tolist()) == ids and list(frame.columns) == table.column_names
    con = duckdb.connect()
    count, distinct, completed = con.execute(
        f"SELECT count(*), count(DISTINCT run_id), sum(CAST(status = 'completed' AS INT)) "
        f"FROM read_parquet('{folder}/*.parquet')").fetchone()
    assert (count, distinct) == (n, n)
    assert completed == sum(s == "completed" for s in table.column("status").to_pylist())
    return sorted(table.to_pylist(), key=lambda r: r["run_id"])


def test_the_runs_dataset_appends_resumes_and_adopts_an_old_single_file(tmp_path):
    """One file per batch, appended (earlier files untouched); more --runs adds the new runs only; a folder of
    the older version (runs.parquet one file) is read and resumed; the three readers see one table."""
    import pyarrow.parquet as pq
    from harness.campaign import run_campaign
    raw = json.loads(json.dumps(CAMPAIGN))
    raw["stop_time"], raw["sample"]["onset"] = 2.0, {"uniform": [0.5, 1.5]}
    path = _write_campaign(tmp_path / "c.toml", raw)
    out = str(tmp_path / "out")
    folder = built_native_fmus(2)
    run_campaign(path, out, workers=1, runs=5, fmu_dir=folder, progress=False, log=None, batch_runs=2)
    first = _dataset_files(out)
    assert len(first) == 3                      # the client's 2 calibration runs, then batches of 2 and 1
    rows5 = _readers_agree(out, 5)
    # the folder as the older version left it: one runs.parquet file
    single = pq.read_table(os.path.join(out, "runs.parquet"))
    for f in first:
        os.remove(os.path.join(out, "runs.parquet", f))
    os.rmdir(os.path.join(out, "runs.parquet"))
    pq.write_table(single, os.path.join(out, "runs.parquet"))
    stats = run_campaign(path, out, workers=1, runs=8, fmu_dir=folder, progress=False, log=None, batch_runs=2)
    adopted = _dataset_files(out)
    rows8 = _readers_agree(out, 8)
    assert "part-legacy-single-file.parquet" in adopted and len(adopted) == 1 + 2   # 3 new runs: calibration 2 + 1
    for a, b in zip(rows5, rows8[:5]):
        assert _same_row(a, b)                  # the old rows as they were (not rerun)
    assert stats["runs"] == 8
    # nothing to do: no file written, none rewritten; fewer --runs: statistics of the first ones only
    stats = run_campaign(path, out, workers=1, runs=6, fmu_dir=folder, progress=False, log=None)
    assert _dataset_files(out) == adopted and stats["runs"] == 6


def _start_cluster(tmp_path, env):
    """A `dask scheduler` and two `dask worker` processes (no nanny: a killed worker stays dead), started as
    on a cluster; port 0 and a scheduler file, so parallel test processes never collide."""
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    sched_file = str(tmp_path / "scheduler.json")
    logs = open(tmp_path / "cluster.log", "w")
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", sched_file], env=env, stdout=logs, stderr=logs)
    deadline = time.time() + 60
    while not os.path.exists(sched_file) and time.time() < deadline:
        time.sleep(0.05)
    workers = [subprocess.Popen([dask, "worker", "--scheduler-file", sched_file, "--nthreads", "1", "--no-nanny",
                                 "--no-dashboard", "--host", "127.0.0.1", "--name", f"worker-{i}"],
                                env=env, stdout=logs, stderr=logs) for i in range(2)]
    return sched_file, scheduler, workers


def _wait_for_files(out, n, process, timeout=180):
    deadline = time.time() + timeout
    while len(_dataset_files(out)) < n and process.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    return len(_dataset_files(out))


def test_a_real_cluster_loses_a_worker_then_its_scheduler(tmp_path):
    """Scheduler and workers as separate processes; `--scheduler FILE`; SIGKILL one worker partway: every run
    exactly once, rows equal to the same runs made here. Then more --runs and SIGKILL the scheduler partway: one
    line, exit 1, the rows written kept; resumed on a local cluster, the new runs only are added."""
    from harness.campaign import run_case
    env = dict(os.environ, PYTHONPATH=REPO, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="3s")
    raw = json.loads(json.dumps(CAMPAIGN))
    raw["stop_time"], raw["sample"]["onset"] = 10.0, {"uniform": [2.0, 8.0]}
    path = _write_campaign(tmp_path / "c.toml", raw)
    out = str(tmp_path / "out")
    folder = built_native_fmus(2)
    sched_file, scheduler, workers = _start_cluster(tmp_path, env)
    cli = [sys.executable, "-m", "harness", "campaign", path, "-o", out, "--fmus", folder, "-q", "--batch-runs", "1"]
    try:
        p = subprocess.Popen(cli + ["--scheduler", sched_file, "--runs", "40"], env=env, cwd=REPO,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        at_kill = _wait_for_files(out, 5, p)
        assert p.poll() is None and workers[0].poll() is None and at_kill < 40
        workers[0].send_signal(signal.SIGKILL)
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        rows = _readers_agree(out, 40)
        assert all(r["status"] == "completed" for r in rows), [r["error"] for r in rows]
        meta = json.load(open(os.path.join(out, "campaign.json")))
        for r in rows[::7]:                     # the same runs made in this process
            mine = run_case(meta["campaign"], r["run_id"], folder, meta["threshold_grid"])
            assert _same_row(mine, r, skip=("wall_time_s", "worker", "stepping_s", "stepping_cpu_s", "cpu_time_s"))
        assert len({r["worker"] for r in rows}) >= 2

        # more runs; the scheduler goes away partway
        before = _dataset_files(out)
        p = subprocess.Popen(cli + ["--scheduler", sched_file, "--runs", "80"], env=env, cwd=REPO,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for_files(out, len(before) + 3, p)
        assert p.poll() is None
        scheduler.send_signal(signal.SIGKILL)
        _, err = p.communicate(timeout=120)
        lines = err.strip().splitlines()
        assert p.returncode == 1 and "Traceback" not in err, err
        assert "lost the scheduler" in lines[-1] and "resume" in lines[-1], err
        assert all(line.startswith("campaign ") for line in lines[:-1]), err     # the start lines only
        kept = _dataset_files(out)
        assert all(kept[f] == before[f] for f in before) and len(kept) > len(before)
        # resumed (here on a local cluster): the missing runs only
        p = subprocess.run(cli + ["--workers", "1", "--runs", "80"], env=env, cwd=REPO, capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        final = _dataset_files(out)
        assert all(final[f] == kept[f] for f in kept)
        _readers_agree(out, 80)
    finally:
        for proc in [scheduler] + workers:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
