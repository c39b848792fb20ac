"""Campaign benchmark: runs per minute on Dask, the wall time of a 1000-run campaign, Dask's overhead per run.

    PYTHONPATH=. .venv/bin/python benchmarks/campaign.py [--campaign harness/campaigns/example.toml]
        [--runs 8] [--workers 2] [--stop-time 60] [--backend pythonfmu=build/fmus ...]

For each FMU backend given (``NAME=FMU_DIR``; default the pythonfmu FMUs in
build/fmus, the only backend the project has today) and the same ``--runs``
runs of the campaign (its distributions, ``--stop-time`` s each):

* one process: the runs one after the other in this process
  (:func:`harness.campaign.run_case`, the function a Dask task calls);
* Dask, one worker: a LocalCluster of one single-thread worker process,
  the same runs as tasks; (wall - one-process wall) / runs is Dask's
  overhead per run (scheduling, serialising the task and its row, the
  worker's own imports and FMU extraction on its first run); the cluster's
  start-up is timed apart;
* Dask, ``--workers`` workers: runs per minute on the machine's cores, and
  the wall time a 1000-run campaign would take at that rate (start-up
  added).

Timings are wall clock on a shared machine: other processes slow them
down. The processor time of this process and of the worker processes
(``client.run(time.process_time)`` before and after) gives the figures of
the same machine when nothing else runs: runs per minute on N idle cores
= 60 N runs / processor seconds (the scheduler's and nannies' own time is
not in it; it is small beside the runs').
"""
import argparse
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def one_process(campaign, ids, fmu_dir, grids):
    from harness.campaign import run_case
    t0, c0 = time.perf_counter(), time.process_time()
    rows = [run_case(campaign.raw, i, fmu_dir, grids) for i in ids]
    return time.perf_counter() - t0, time.process_time() - c0, rows


def on_dask(campaign, ids, fmu_dir, grids, workers):
    from harness.campaign import _start_client, run_case
    t0 = time.perf_counter()
    client, cluster = _start_client(workers, None)
    startup = time.perf_counter() - t0
    try:
        c0 = client.run(time.process_time)
        t1 = time.perf_counter()
        futures = [client.submit(run_case, campaign.raw, i, fmu_dir, grids, pure=False) for i in ids]
        rows = client.gather(futures)
        wall = time.perf_counter() - t1
        c1 = client.run(time.process_time)
        cpu = sum(c1[w] - c0[w] for w in c1 if w in c0)
    finally:
        client.close()
        cluster.close()
    return startup, wall, cpu, rows


def main(argv=None):
    from harness.campaign import campaign_residuals
    from harness.campaign_file import load_campaign, threshold_grid
    from harness.run import locate_fmus
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--campaign", default=os.path.join(REPO, "harness", "campaigns", "example.toml"))
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--stop-time", type=float, default=60.0)
    p.add_argument("--backend", nargs="+", default=[f"pythonfmu={os.path.join('build', 'fmus')}"],
                   help="NAME=FMU_DIR per FMU backend")
    args = p.parse_args(argv)
    campaign = load_campaign(args.campaign)
    campaign.raw = dict(campaign.raw, stop_time=args.stop_time)
    campaign.stop_time = args.stop_time
    ids = list(range(args.runs))
    print(f"campaign {campaign.name}: {args.runs} runs of {args.stop_time:g} s at {campaign.step_size:g} s steps "
          f"(environment and sensors FMUs in the loop), {os.cpu_count()} cores")
    for spec in args.backend:
        name, _, fmu_dir = spec.partition("=")
        fmu_dir = os.path.abspath(fmu_dir)
        locate_fmus(campaign.scenario(0)[0], fmu_dir, build_missing=True)
        residuals = campaign_residuals(fmu_dir)
        used = {ch: campaign.thresholds.get(ch, tau) for ch, tau in residuals.items()}
        grids = {ch: g.tolist() for ch, g in threshold_grid(campaign, used).items()}
        wall1, cpu1, rows1 = one_process(campaign, ids, fmu_dir, grids)
        failed = sum(r["status"] != "completed" for r in rows1)
        task1 = sum(r["wall_time_s"] for r in rows1)
        start_a, wall_a, cpu_a, rows_a = on_dask(campaign, ids, fmu_dir, grids, 1)
        task_a = sum(r["wall_time_s"] for r in rows_a)
        start_n, wall_n, cpu_n, rows_n = on_dask(campaign, ids, fmu_dir, grids, args.workers)
        task_n = sum(r["wall_time_s"] for r in rows_n)
        rpm = 60.0 * args.runs / wall_n
        cores = min(args.workers, os.cpu_count() or 1)
        rpm_cpu = 60.0 * cores * args.runs / cpu_n
        print(f"\nbackend {name} ({fmu_dir}); {failed} of {args.runs} runs failed (counted like the others)")
        print(f"  one process          {wall1:7.1f} s wall ({cpu1:6.1f} s processor), {wall1 / args.runs:5.2f} s per run, "
              f"{60.0 * args.runs / wall1:5.1f} runs/min, {args.stop_time * args.runs / wall1:5.1f}x real time")
        print(f"  Dask, 1 worker       {wall_a:7.1f} s wall ({cpu_a:6.1f} s processor in the worker; tasks' own time "
              f"{task_a:6.1f} s), start-up {start_a:4.1f} s; overhead per run against one process: "
              f"{(wall_a - wall1) / args.runs:+.3f} s wall, {(cpu_a - cpu1) / args.runs:+.3f} s processor; "
              f"{(wall_a - task_a) / args.runs:.3f} s wall outside the tasks")
        print(f"  Dask, {args.workers} workers      {wall_n:7.1f} s wall ({cpu_n:6.1f} s processor in the workers), start-up "
              f"{start_n:4.1f} s: {rpm:5.1f} runs/min as measured, 1000 runs about {(1000 / rpm + start_n / 60.0):.0f} min; "
              f"on {cores} otherwise idle cores (processor time): {rpm_cpu:5.1f} runs/min, 1000 runs about "
              f"{(1000 / rpm_cpu + start_n / 60.0):.0f} min")
        same = all(a["status"] == b["status"] and a.get("detected") == b.get("detected")
                   and a.get("nominal_max.elevator") == b.get("nominal_max.elevator") for a, b in zip(rows1, rows_n))
        print(f"  rows of the one-process and the {args.workers}-worker runs identical: {same}")


if __name__ == "__main__":
    main()
