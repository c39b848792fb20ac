"""Command line of the harness: ``python -m harness run SCENARIO.toml -o DIR``.

Commands
--------
run        co-simulate one scenario through the FMUs; writes DIR/timeseries.csv,
           DIR/summary.json and plots; prints the metrics table
check      read a scenario and check its wiring without running it
sweep      run a scenario at every trim of a speed x altitude grid; writes DIR/sweep.csv and heat maps
hosts      run the same FMUs in other FMI hosts (fmpy container, fmu-manipulation-toolbox,
           fmi-sim) and compare them with the harness
fault-table  the full-model FDI bank over seven channels x four fault kinds (and two fault-free
           manoeuvres): detection, isolation, delay, other residuals against their thresholds
campaign   run (or resume) a Monte Carlo campaign on Dask; writes the dataset DIR/runs.parquet/,
           DIR/statistics.json and plots
ssp        write the scenario's closed loop as an SSP archive (SystemStructure.ssd and the FMUs)
test       run scenario files as test cases against their [expect] tables; --junit writes JUnit XML
           (exit 0: all pass, 1: any fails, 2: bad input; see docs/scenario-tests.md)
thresholds design the FDI FMUs' alarm thresholds for a false-alarm target from a design campaign
           (-o FILE, for fmus build --thresholds) and evaluate them on a held-out campaign
           (--evaluate-only FILE: evaluate a committed thresholds file, design nothing)

Exit status: 0 on success; 2 with one line on stderr for a bad scenario,
impossible trim or wiring problem (nothing run); 1 when the run failed
midway (the files hold what was logged, the line says why) or a result
file could not be written (disk full: the line names the file; no file is
left partly written); 130 when SIGINT (Ctrl-C) stopped it and 143 when
SIGTERM did (the files hold what was logged, status ``interrupted``).
docs/error-contract.md lists the bounds of every scenario number.
"""
import argparse
import os
import signal
import sys


def cmd_run(args):
    from harness.run import format_metrics_table, run_scenario
    summary = run_scenario(args.scenario, args.output, fmu_dir=args.fmus, progress=not args.quiet)
    print(format_metrics_table(summary))
    print(f"wrote {', '.join(summary['files'])} in {args.output}")
    return 0


def cmd_check(args):
    from harness.expectations import check_logged
    from harness.run import prepare_run
    prepared = prepare_run(args.scenario, args.fmus, build_missing=False)
    wiring = prepared.wiring
    check_logged(prepared.scenario.expect, [name for name, _ in wiring.logs])
    print(f"{prepared.scenario.name}: wiring ok; {len(wiring.connections)} connections, evaluation order "
          f"{' -> '.join(prepared.plan.order)}, {len(wiring.logs)} logged signals")
    return 0


def cmd_test(args):
    import time
    from harness.scenario_tests import (format_case, format_totals, parse_fmu_dirs, prepare_cases, run_cases,
                                        write_junit)
    start = time.perf_counter()
    cases = prepare_cases(args.paths, parse_fmu_dirs(args.fmus), args.keyword)
    if not cases:
        raise ValueError(f"-k: {args.keyword!r} selects none of the scenario files")

    def report(result):
        print("\n".join(format_case(result, verbose=args.verbose)), flush=True)
    results = run_cases(cases, workers=args.workers, out_dir=args.output, report=report)
    wall = time.perf_counter() - start
    print(format_totals(results, wall))
    if args.junit:
        print(f"wrote {write_junit(results, args.junit, wall)}")
    return 0 if all(r.passed for r in results) else 1


def cmd_sweep(args):
    from harness.sweep import format_sweep_table, run_sweep
    rows = run_sweep(args.scenario, args.speeds, args.altitudes, args.output, fmu_dir=args.fmus,
                     progress=not args.quiet)
    print(format_sweep_table(rows))
    print(f"wrote sweep.csv, sweep.json, sweep_*.png and {len(set(r['run_dir'] for r in rows))} run directories "
          f"in {args.output}")
    return 0


def cmd_hosts(args):
    from harness.other_hosts import FMI_SIM_INSTALL, compare_hosts, find_fmi_sim, venv_tool
    fmi_sim = args.fmi_sim or find_fmi_sim()
    fmucontainer = args.fmucontainer or venv_tool("fmucontainer")
    report = compare_hosts(args.fmus, args.output, args.stop_time, fmucontainer, fmi_sim)
    print(f"comparison case: {args.stop_time:g} s, elevator and thrust loss of effectiveness; harness wall "
          f"{report['harness']['wall_time_s']:.2f} s")
    for host, r in report["hosts"].items():
        if "error" in r:
            print(f"{host:45s} FAILED: {r['error']}")
            continue
        if "unavailable" in r:
            print(f"{host:45s} not available (skipped; {r['unavailable']})")
            continue
        if "refused" in r:
            print(f"{host:45s} {r['refused']}")
            continue
        worst = max(r["max_abs_diff"], key=r["max_abs_diff"].get)
        print(f"{host:45s} wall {r['wall_time_s']:6.2f} s   max |host - harness| {r['max_abs_diff'][worst]:.3g} "
              f"({worst})")
        if r.get("lag_steps"):
            print(f"{'':45s} one-step lag: the host reads each output after the step, before the new inputs are "
                  "set, so the filter bank's direct feedthrough of its inputs shows one step late (docs/platforms.md)")
    for name, path, how in (("fmi-sim", fmi_sim, FMI_SIM_INSTALL),
                            ("fmucontainer", fmucontainer, "scripts/ensure_venv.sh (fmu-manipulation-toolbox)")):
        if not path:
            print(f"{name}: not found (skipped; install: {how})")
    print(f"wrote {args.output}/hosts.json")
    return 0


MAX_HOSTS_STOP_TIME_S = 600.0
"""Longest comparison run of ``hosts``: every host logs every signal at 100 Hz (60000 points each)."""


def host_stop_time(text):
    """argparse type of ``hosts --stop-time``: a number of seconds in [35, MAX_HOSTS_STOP_TIME_S]."""
    from design.common.cli_types import finite_number
    value = finite_number(text)
    if not 35.0 <= value <= MAX_HOSTS_STOP_TIME_S:
        raise argparse.ArgumentTypeError(f"must be in [35, {MAX_HOSTS_STOP_TIME_S:g}] s (the comparison case's "
                                         f"faults end at 35 s), got {value:g}")
    return value


def cmd_ssp(args):
    from harness.scenario import load_scenario
    from harness.ssp import write_ssp
    path = write_ssp(load_scenario(args.scenario), args.fmus, args.output)
    print(f"wrote {path}")
    return 0


def cmd_fault_table(args):
    from harness.fault_table import KINDS, run_table, write_table
    from models.faults import CHANNELS
    for name, given, known in (("channels", args.channels, CHANNELS), ("kinds", args.kinds, KINDS)):
        bad = [v for v in given or () if v not in known]
        if bad:
            raise ValueError(f"{name}: {bad[0]!r} is not one of {', '.join(known)}")
    rows, thresholds = run_table(args.output, args.fmus, args.channels or CHANNELS, args.kinds or KINDS,
                                 nominal=not args.no_nominal, progress=not args.quiet)
    files = write_table(rows, thresholds, args.output)
    with open(files[0]) as fh:
        print(fh.read(), end="")
    print(f"wrote {', '.join(os.path.basename(f) for f in files)} in {args.output}")
    return 0


def cmd_campaign(args):
    from harness.campaign import run_campaign
    stats = run_campaign(args.campaign, args.output, workers=args.workers, scheduler=args.scheduler,
                         runs=args.runs, fmu_dir=args.fmus, progress=not args.quiet, batch_runs=args.batch_runs)
    print(format_campaign_table(stats))
    print(f"wrote runs.parquet/ (the runs dataset), campaign.json, {', '.join(stats['files'])} in {args.output}")
    return 0


def cmd_thresholds(args):
    from harness.thresholds import design_thresholds
    work = args.work
    if args.evaluate_only:
        if args.campaign or args.output or not args.evaluation:
            raise ValueError("--evaluate-only: give the thresholds file and --evaluation EVAL.toml, no design "
                             "campaign and no -o")
        from harness.thresholds import evaluate_file
        evaluate_file(args.evaluate_only, args.evaluation, work, workers=args.workers, artifacts_dir=args.artifacts,
                      progress=args.progress)
        print(f"wrote {os.path.join(work, 'evaluation.md')}, evaluation.png and the campaign in "
              f"{os.path.join(work, 'evaluation')}")
        return 0
    if not args.campaign or not args.output:
        raise ValueError("campaign: give the design campaign and -o FILE (or --evaluate-only FILE)")
    doc = design_thresholds(args.campaign, args.output, args.fmus, workers=args.workers,
                            evaluation_path=args.evaluation, work_dir=work, design_runs_path=args.design_runs)
    prov = doc["provenance"]
    for c, e in doc["channels"].items():
        print(f"residual.{c}: threshold {e['threshold']:.4g}, window {e['window']:g} s")
    print(f"wrote {args.output} ({prov['runs']} design runs, {prov['fault_free_hours']:.2f} fault-free hours, "
          f"95 % upper bound {prov['upper_bound_per_hour']:.2f} false alarms per hour)")
    if args.evaluation:
        print(f"wrote {os.path.join(work, 'evaluation.md')}, evaluation.png and the campaign in "
              f"{os.path.join(work, 'evaluation')}")
    return 0


def format_campaign_table(stats):
    """Plain-text summary of a campaign's statistics."""
    lines = [f"campaign {stats['campaign']}: {stats['completed']} runs completed, {stats['failed']} failed, "
             f"{stats['flight_hours']:.2f} flight hours"]
    lines.append(f"{'channel':10s} {'kind':22s} {'runs':>5s} {'P(detect)':>9s} {'P(isolate)':>10s} "
                 f"{'delay median':>12s} {'delay p90':>9s}")
    for p in stats["per_fault"]:
        d = p["delay"]
        med = "-" if d["median_s"] is None else f"{d['median_s']:.2f} s"
        p90 = "-" if d["p90_s"] is None else f"{d['p90_s']:.2f} s"
        lines.append(f"{p['channel']:10s} {p['kind']:22s} {p['runs']:5d} {p['detection_probability']:9.2f} "
                     f"{p['isolation_rate']:10.2f} {med:>12s} {p90:>9s}")
    fa = stats["false_alarms"]
    rate = "-" if fa["per_flight_hour"] is None else f"{fa['per_flight_hour']:.1f}"
    lines.append(f"false alarms at the run thresholds: {fa['count']} ({rate} per flight hour)")
    for ch, e in stats["roc"].items():
        t = e["threshold_for_target"]
        if t is None:
            lines.append(f"residual.{ch}: no threshold in the grid meets {stats['target_false_alarms_per_hour']:g} "
                         "false alarms per hour (widen fdi.roc_range)")
        else:
            pd = "-" if t["detection_probability"] is None else f"{t['detection_probability']:.2f}"
            lines.append(f"residual.{ch}: threshold {t['threshold']:.4g} meets {t['false_alarms_per_hour']:.2f} "
                         f"false alarms/h (target {stats['target_false_alarms_per_hour']:g}), detection "
                         f"probability {pd}")
    return "\n".join(lines)


def build_parser():
    from harness.run import DEFAULT_FMU_DIR
    from design.common.cli_types import OneLineErrorParser
    from design.common.output_paths import output_dir, output_file
    parser = OneLineErrorParser(prog="python -m harness", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="co-simulate a scenario through the FMUs")
    p.add_argument("scenario", type=library_file("scenarios"), help="scenario TOML file")
    p.add_argument("-o", "--output", type=output_dir, required=True, help="output folder")
    p.add_argument("--fmus", default=None, help=f"FMU folder (default {DEFAULT_FMU_DIR} for FASER, "
                                                f"{DEFAULT_FMU_DIR}_<aircraft> for another aircraft; "
                                                "missing FMUs are built there)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("check", help="check a scenario and its wiring without running it")
    p.add_argument("scenario", type=library_file("scenarios"))
    p.add_argument("--fmus", default=None, help="FMU folder (default: as for run)")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("test", help="run scenario files as test cases against their [expect] tables")
    p.add_argument("paths", nargs="+", metavar="PATH", type=library_file("scenarios"),
                   help="scenario file or folder of them (*.toml, recursive); a library scenario by name")
    p.add_argument("--fmus", action="append", default=None, metavar="[AIRCRAFT=]DIR",
                   help="FMU folder for every aircraft, or AIRCRAFT=DIR for one (repeatable; default: as for run)")
    p.add_argument("--junit", type=output_file, default=None, metavar="FILE", help="write JUnit XML here")
    p.add_argument("--workers", type=positive_int, default=1, help="cases run in parallel processes (default 1)")
    p.add_argument("-k", dest="keyword", default=None, metavar="PATTERN",
                   help="only cases whose path::name matches (substrings with and, or, not, as pytest -k)")
    p.add_argument("-o", "--output", type=output_dir, default=None,
                   help="keep each case's run files in OUTPUT/<name> (default: none written)")
    p.add_argument("-v", "--verbose", action="store_true", help="print every check, passed ones too")
    p.set_defaults(func=cmd_test)
    p = sub.add_parser("sweep", help="run a scenario at every trim of a speed x altitude grid")
    p.add_argument("scenario", type=library_file("scenarios"),
                   help="scenario TOML file (its trim is replaced at each grid point)")
    p.add_argument("--speeds", type=float, nargs="+", required=True, help="trim airspeeds, m/s")
    p.add_argument("--altitudes", type=float, nargs="+", required=True, help="trim altitudes, m")
    p.add_argument("-o", "--output", type=output_dir, required=True,
                   help="output folder (one run directory per trim inside)")
    p.add_argument("--fmus", default=None, help="FMU folder (default: as for run)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("hosts", help="run the FMUs in other FMI hosts and compare with the harness")
    p.add_argument("-o", "--output", type=output_dir, required=True, help="output folder")
    p.add_argument("--fmus", default=DEFAULT_FMU_DIR)
    p.add_argument("--stop-time", type=host_stop_time, default=40.0,
                   help=f"s, in [35, {MAX_HOSTS_STOP_TIME_S:g}] (faults until 35 s; default 40)")
    p.add_argument("--fmi-sim", default=None, help="fmi-sim executable (default: $FMI_SIM, next to this Python, on PATH, else ~/.cargo/bin)")
    p.add_argument("--fmucontainer", default=None,
                   help="fmu-manipulation-toolbox fmucontainer (default: next to this Python, else on PATH)")
    p.set_defaults(func=cmd_hosts)
    p = sub.add_parser("ssp", help="write the closed loop as an SSP archive")
    p.add_argument("scenario", type=library_file("scenarios"))
    p.add_argument("--fmus", default=DEFAULT_FMU_DIR)
    p.add_argument("-o", "--output", required=True, type=output_file, help="the .ssp file to write")
    p.set_defaults(func=cmd_ssp)
    p = sub.add_parser("fault-table", help="full-model FDI bank: seven channels x four fault kinds")
    p.add_argument("-o", "--output", type=output_dir, required=True, help="output folder")
    p.add_argument("--fmus", default=DEFAULT_FMU_DIR)
    p.add_argument("--channels", nargs="+", default=None, help="subset of the channels (default all seven)")
    p.add_argument("--kinds", nargs="+", default=None, help="subset of the fault kinds (default all four)")
    p.add_argument("--no-nominal", action="store_true", help="skip the two fault-free runs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_fault_table)
    p = sub.add_parser("campaign", help="run or resume a Monte Carlo fault-detection campaign on Dask")
    p.add_argument("campaign", type=library_file("campaigns"), help="campaign TOML file")
    p.add_argument("-o", "--output", type=output_dir, required=True,
                   help="campaign folder (an existing one is resumed)")
    p.add_argument("--workers", type=positive_int, default=2, help="local cluster worker processes (default 2)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, or its scheduler file "
                                                     "(default: a local cluster)")
    p.add_argument("--batch-runs", type=positive_int, default=None,
                   help="runs per Dask task (default: about 20 s of work per task, from a measured run)")
    p.add_argument("--runs", type=positive_int, default=None, help="number of runs (default: the file's runs)")
    p.add_argument("--fmus", default=DEFAULT_FMU_DIR)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_campaign)
    p = sub.add_parser("thresholds", help="design the alarm thresholds for a false-alarm target; evaluate them")
    p.add_argument("campaign", nargs="?", default=None,
                   help="design campaign TOML file (its own seeds; no fdi.thresholds)")
    p.add_argument("-o", "--output", type=output_file, default=None, help="the thresholds file (JSON) to write")
    p.add_argument("--evaluate-only", metavar="FILE", default=None,
                   help="design nothing: evaluate this thresholds file on --evaluation (seeds checked disjoint "
                        "from the design seeds in its provenance)")
    p.add_argument("--evaluation", default=None,
                   help="evaluation campaign TOML file (other seeds): build the native FMUs with the thresholds "
                        "and run it; writes WORK/evaluation.md and evaluation.png")
    p.add_argument("--fmus", default=None, help="FMU folder of the design runs (default: native FMUs built in "
                                                "WORK/design_fmus)")
    p.add_argument("--work", type=output_dir, default=os.path.join("build", "thresholds"),
                   help="work folder (default build/thresholds)")
    p.add_argument("--workers", type=positive_int, default=2, help="worker processes (default 2)")
    p.add_argument("--artifacts", type=output_dir, default=None,
                   help="with --evaluate-only: design artifacts folder of the FMU build (default build/design)")
    p.add_argument("--progress", action="store_true", help="with --evaluate-only: the campaign's progress bar")
    p.add_argument("--design-runs", metavar="PKL", default=None,
                   help="the design runs an earlier call saved for this campaign (WORK/design_runs.pkl, checked "
                        "run by run against the campaign) instead of running them again")
    p.set_defaults(func=cmd_thresholds)
    return parser


def library_file(kind):
    """argparse type of a scenario (``kind`` "scenarios") or campaign ("campaigns") file: the path as given when
    something is there, else the file of that name in the library shipped with the package
    (``harness/<kind>/``, e.g. ``harness/scenarios/default.toml`` from any folder; ``.toml`` may be left out);
    a path found in neither is passed on as given (the loader names it)."""
    def find(text):
        if os.path.exists(text):
            return text
        name = os.path.basename(text)
        for candidate in (name, name + ".toml"):
            path = os.path.join(os.path.dirname(os.path.abspath(__file__)), kind, candidate)
            if os.path.isfile(path):
                return path
        return text
    return find


def positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def main(argv=None):
    from design.common.atomic_files import OutputWriteError
    from harness.run import RunFailed, RunInterrupted
    from harness.signals import Terminated, exit_status, raise_on_sigterm
    parser = build_parser()
    args = parser.parse_args(argv)
    raise_on_sigterm()                  # SIGTERM stops a command as SIGINT does (what it has is written)
    try:
        return args.func(args)
    except RunInterrupted as err:
        sys.stderr.write(f"python -m harness {args.command}: {str(err).splitlines()[0]}\n")
        return exit_status(err.signum)
    except KeyboardInterrupt as err:    # SIGINT, or SIGTERM (Terminated), outside a run's stepping loop
        signum = Terminated.signum if isinstance(err, Terminated) else signal.SIGINT
        sys.stderr.write(f"python -m harness {args.command}: interrupted ({signal.Signals(signum).name})\n")
        return exit_status(signum)
    except OutputWriteError as err:     # disk full, ...: the input was right, the machine failed it
        sys.stderr.write(f"python -m harness {args.command}: {err}\n")
        return 1
    except RunFailed as err:
        sys.stderr.write(f"python -m harness {args.command}: {str(err).splitlines()[0]}\n")
        return 1
    except ValueError as err:       # ScenarioError, WiringError, FmuBuildError, ...
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        sys.stderr.write(f"python -m harness {args.command}: {msg}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
