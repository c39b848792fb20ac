"""Run one scenario through the FMUs: ``run_scenario(path_or_scenario, out_dir)``.

Steps: read and check the scenario; trim the aircraft at the scenario's
flight condition (an impossible trim is a ScenarioError naming ``trim.*``);
find the FMUs (building missing ones with :func:`fmus.build.build_fmus`);
declare the wiring (:mod:`harness.closed_loop`) and check it
(:mod:`harness.wiring`) before instantiating anything; co-simulate
(:mod:`harness.master`) with a progress bar; compute the metrics
(:mod:`harness.metrics`) and write ``timeseries.csv``, ``summary.json``
and the plots (:mod:`harness.report`). A run that fails midway still
writes all three with what it logged, and raises :class:`RunFailed`.
"""
import atexit
import hashlib
import os
import shutil
import sys
import tempfile

from harness.closed_loop import FMU_FILES, closed_loop_wiring, fdi_key, trim_references
from harness.master import Master
from harness.metrics import detection_metrics
from harness.report import write_plots, write_summary, write_timeseries
from harness.scenario import Scenario, ScenarioError, load_scenario
from harness.wiring import check_wiring

DEFAULT_FMU_DIR = os.path.join("build", "fmus")


_EXTRACTED = {}


def extract_once(path):
    """Folder of the extracted FMU, extracted once per process (same bytes -> same folder).

    pythonfmu slaves run in the host's Python: the first copy of a module
    (``models``, a slave script) imported in a process stays in ``sys.modules``
    and keeps finding its data files where it was extracted. The folders are
    therefore kept until the process exits, and reused by later runs.
    """
    from fmpy import extract
    with open(path, "rb") as fh:
        key = hashlib.sha256(fh.read()).hexdigest()
    folder = _EXTRACTED.get(key)
    if folder is None or not os.path.isdir(folder):
        if not _EXTRACTED:
            atexit.register(_remove_extracted)
        folder = extract(path, tempfile.mkdtemp(prefix="harness_fmu_"))
        _EXTRACTED[key] = folder
    return folder


def _remove_extracted():
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)


class RunFailed(RuntimeError):
    """The co-simulation stopped before its end; files were written with what was logged."""


def trim_scenario(scenario):
    """(AircraftPlant, TrimPoint, initial state dict, hold-command dict, measured outputs at trim)."""
    from design.flight.trim import TrimError, trim
    from fmus.components import initial_state_from_trim
    from models.aircraft_data import load_aircraft
    from models.plant import COMMAND_NAMES, STATE_NAMES, AircraftPlant
    from models.rigid_body import RigidBodyModel
    try:
        data = load_aircraft(scenario.aircraft)
    except ValueError as err:
        raise ScenarioError(f"aircraft: {str(err).split(': ', 1)[-1]}") from None
    tr = scenario.trim
    try:
        point = trim(RigidBodyModel(data), tr.speed, tr.altitude, tr.gamma)
    except (TrimError, ValueError) as err:
        text = str(err)
        key = text.split(":")[0]
        key = key if key in ("altitude", "gamma", "speed") else "speed"
        raise ScenarioError(f"trim.{key}: {text}") from None
    plant = AircraftPlant(data)
    x0 = initial_state_from_trim(plant, point)
    initial = {name: float(x0[i]) for i, name in enumerate(STATE_NAMES)}
    hold = dict(zip(COMMAND_NAMES, (float(v) for v in plant.hold_commands(x0))))
    return plant, point, initial, hold, plant.outputs(x0)


def reference_function(scenario, trim_outputs):
    """t -> {"<signal>_ref": value}: trim value plus the scenario's commands (speed_ref uses V)."""
    base = trim_references(trim_outputs)
    commanded = (("speed_ref", "speed"), ("gamma_ref", "gamma"), ("heading_ref", "heading"), ("roll_ref", "roll"))

    def sources(t):
        values = dict(base)
        for name, signal in commanded:
            values[name] = scenario.reference(signal, base[name], t)
        return values
    return sources


def locate_fmus(scenario, fmu_dir, build_missing=True, log=sys.stderr):
    """{instance key: path} of the FMUs the scenario needs (``fdi`` only when it exists or can be built)."""
    from fmus.components import FMU_SPECS
    from fmus.build import build_fmus
    keys = ["aircraft", "faults"] + ([] if scenario.controller == "open_loop" else [scenario.controller])
    keys += ["lateral"] if scenario.lateral_controller else []
    spec_key = {"aircraft": "aircraft", "faults": "fault_injector", "hinf": "hinf_controller",
                "gain_scheduled": "gain_scheduled_controller", "lateral": "lateral_controller",
                "fdi": "fdi_filter_bank", "fdi_full": "fdi_full_bank"}
    known = {s.key for s in FMU_SPECS}
    fdi = fdi_key(scenario)
    if spec_key[fdi] in known or os.path.isfile(os.path.join(fmu_dir, FMU_FILES[fdi])):
        keys.append(fdi)
    missing = [k for k in keys if not os.path.isfile(os.path.join(fmu_dir, FMU_FILES[k]))]
    if missing and build_missing:
        buildable = [spec_key[k] for k in missing if spec_key[k] in known]
        if buildable:
            if log is not None:
                log.write(f"harness: building missing FMUs {', '.join(buildable)} into {fmu_dir}\n")
            build_fmus(fmu_dir, only=buildable, aircraft=scenario.aircraft, log=log)
    paths = {}
    for k in keys:
        path = os.path.join(fmu_dir, FMU_FILES[k])
        if not os.path.isfile(path):
            if k in ("fdi", "fdi_full"):
                continue
            raise ScenarioError(f"controller: {path} is missing (build it with python -m fmus build)"
                                if k in ("hinf", "gain_scheduled") else
                                f"lateral_controller: {path} is missing (build it with python -m fmus build)"
                                if k == "lateral" else f"{k}: {path} is missing")
        paths[k] = path
    return paths


def fdi_thresholds(md, scenario):
    """{parameter: value} for the FDI FMU's ``threshold.<ch>`` parameters and {residual.<ch>: threshold} used."""
    params, used = {}, {}
    names = {v.name: v for v in md.modelVariables}
    for key, value in scenario.thresholds.items():
        name = key if key.startswith("threshold.") else f"threshold.{key.removeprefix('residual.')}"
        if name not in names:
            known = sorted(n.split(".", 1)[1] for n in names if n.startswith("threshold."))
            raise ScenarioError(f"fdi.thresholds.{key}: no such residual; known: {', '.join(known)}")
        params[name] = value
    for n, v in names.items():
        if n.startswith("threshold."):
            used["residual." + n.split(".", 1)[1]] = params.get(n, float(v.start))
    return params, used


def run_scenario(scenario, out_dir, fmu_dir=DEFAULT_FMU_DIR, progress=True, build_missing=True, log=sys.stderr):
    """Run a scenario (path or Scenario) and write its files in ``out_dir``.

    Returns
    -------
    dict, the summary (also written to ``out_dir/summary.json``)

    Raises
    ------
    ScenarioError
        Bad scenario, impossible trim, missing FMU (nothing is run).
    WiringError
        A port is not connected or mismatched (nothing is run).
    RunFailed
        The run stopped early (files written with what was logged).
    """
    from fmpy import read_model_description
    from design.common.progress import ProgressBar
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if scenario.controller == "gain_scheduled" and scenario.commands:
        raise ScenarioError("command: the gain-scheduled state feedback regulates to the trim and follows no "
                            "reference; remove the [[command]] tables or use controller = \"hinf\"")
    plant, point, initial, hold, trim_outputs = trim_scenario(scenario)
    paths = locate_fmus(scenario, fmu_dir, build_missing, log)
    mds = {}
    instance_of = {"aircraft": "aircraft", "faults": "faults", "hinf": "controller",
                   "gain_scheduled": "controller", "lateral": "lateral", "fdi": "fdi", "fdi_full": "fdi"}
    for k, path in paths.items():
        mds[instance_of[k]] = read_model_description(path)
    fdi_params, thresholds = fdi_thresholds(mds["fdi"], scenario) if "fdi" in mds else ({}, {})
    if scenario.thresholds and "fdi" not in mds:
        raise ScenarioError("fdi.thresholds: no FDI filter bank FMU to apply them to")
    wiring = closed_loop_wiring(scenario, fmu_dir, mds, initial, hold, fdi_params, trim_outputs)
    plan = check_wiring(wiring, mds)

    os.makedirs(out_dir, exist_ok=True)
    unzip = {inst: extract_once(wiring.fmus[inst]) for inst in wiring.fmus}
    master = Master(wiring, plan, mds, scenario.step_size, scenario.n_steps, 0.0,
                    reference_function(scenario, trim_outputs))
    bar = ProgressBar(scenario.n_steps, f"co-simulating {scenario.name}", stream=log if progress else None)
    with bar:
        result = master.run(unzip, progress=bar)

    alarms = {c.split(".", 1)[1]: result.column(c) for c in result.columns if c.startswith("alarm.")}
    faults, false_alarms = detection_metrics(result.time, scenario.faults, alarms, scenario.grace)
    simulated = float(result.time[-1] - result.time[0]) if len(result.time) > 1 else 0.0
    summary = {
        "scenario": scenario.name, "description": scenario.description, "aircraft": scenario.aircraft,
        "controller": scenario.controller, "lateral_controller": scenario.lateral_controller,
        "fdi_bank": scenario.fdi_bank, "status": "completed" if result.failure is None else "failed",
        "failure": result.failure,
        "trim": point.as_dict() | {"x": None, "u": None, "state_names": None, "input_names": None},
        "faults": faults, "false_alarms": false_alarms, "thresholds": thresholds,
        "grace_s": scenario.grace, "monitored_channels": sorted(alarms),
        "step_size_s": scenario.step_size, "n_steps": scenario.n_steps, "stop_time_s": scenario.stop_time,
        "simulated_time_s": simulated, "wall_time_s": result.wall_time, "setup_time_s": result.setup_time,
        "realtime_factor": simulated / result.wall_time if result.wall_time > 0 else None,
        "cpu_time_s": result.cpu_time,
        "cpu_realtime_factor": simulated / result.cpu_time if result.cpu_time > 0 else None,
        "step_cost_s": result.step_cost, "fmus": {k: os.path.abspath(p) for k, p in paths.items()},
        "ordering": ("outputs propagated in dependency order at each communication point, "
                     "then every FMU steps t_k -> t_k+1 on inputs of t_k (Jacobi steps)"),
        "messages": [f"{i} [{s}] {m}" for i, s, m in result.messages if s != "ok"][:50],
    }
    summary["trim"] = {k: v for k, v in summary["trim"].items() if v is not None}
    files = [write_timeseries(result, os.path.join(out_dir, "timeseries.csv"))]
    files += write_plots(result, scenario, thresholds, out_dir)
    summary["files"] = [os.path.basename(f) for f in files] + ["summary.json"]
    write_summary(summary, os.path.join(out_dir, "summary.json"))
    if result.failure is not None:
        raise RunFailed(f"{result.failure} (kept {len(result.time)} logged points in {out_dir})")
    return summary


def format_metrics_table(summary):
    """Plain-text table of the per-fault metrics and the false alarms."""
    lines = [f"scenario {summary['scenario']}: {summary['status']}, realtime factor "
             f"{summary['realtime_factor']:.1f}x" if summary.get("realtime_factor") else
             f"scenario {summary['scenario']}: {summary['status']}"]
    lines.append(f"{'channel':14s} {'kind':22s} {'start':>7s} {'stop':>7s} {'detected':>8s} "
                 f"{'t_detect':>9s} {'delay':>7s} {'isolated':>8s}")
    for f in summary["faults"]:
        stop = "-" if f["stop_s"] is None else f"{f['stop_s']:.2f}"
        td = "-" if f["detection_time_s"] is None else f"{f['detection_time_s']:.2f}"
        dl = "-" if f["detection_delay_s"] is None else f"{f['detection_delay_s']:.2f}"
        lines.append(f"{f['channel']:14s} {f['kind']:22s} {f['start_s']:7.2f} {stop:>7s} "
                     f"{str(f['detected']):>8s} {td:>9s} {dl:>7s} {str(f['isolated']):>8s}")
    if not summary["faults"]:
        lines.append("(no fault injected)")
    fa = summary["false_alarms"]
    lines.append(f"false alarms: {len(fa)}" + ("" if not fa else ": " + ", ".join(
        f"{a['residual']} at {a['time_s']:.2f} s" for a in fa[:10]) + (" ..." if len(fa) > 10 else "")))
    return "\n".join(lines)
