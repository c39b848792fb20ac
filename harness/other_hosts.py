"""The same FMUs in other FMI hosts: fmpy's container FMU, Renault's fmu-manipulation-toolbox
container, and the Rust ``fmi-sim`` simulator; each compared with the harness.

Every host runs the closed loop of :mod:`harness.closed_loop` with the FMUs
unchanged: aircraft (trimmed at its build default, 25 m/s and 100 m), fault
injector (faults set through its slot parameters), H-infinity controller
(references held at trim) and FDI filter bank. The comparison case is a
scenario without reference commands (a host has no scenario reader), with
faults; see :func:`comparison_scenario`.

* :func:`build_fmpy_container` packs the four FMUs into one FMI 2.0
  co-simulation FMU with ``fmpy.container_fmu`` (fmpy's native container
  binary does the connections and steps the components); the fault slots
  are container parameters, the references container inputs, a choice of
  signals container outputs. :func:`run_fmpy_container` simulates it with
  ``fmpy.simulate_fmu``.
* :func:`fmu_manipulation_toolbox_container` does the same with the
  ``fmucontainer`` command of fmu-manipulation-toolbox (not a project
  dependency: give the path of its executable).
* :func:`run_fmi_sim` runs one FMU in ``fmi-sim`` (cargo install fmi-sim).
* libcosim and ecos run the scenario's SSP archive (:mod:`harness.ssp_hosts`).

FMI 3.0 folders: fmpy 0.3.32's container writer builds FMI 2.0 containers of FMI 2.0 components only,
so the fmpy container (and fmi-sim, which runs it) is refused with that reason; fmucontainer builds an
FMI 3.0 container (``-fmi 3``); ecos runs the FMI 3.0 archive; libcosim 0.0.6 refuses it (it reads FMI
1.0 and 2.0 only: "Unsupported FMI version").

Tolerances are stated where each host is compared (docs/hosts.md "In other tools", docs/platforms.md "The hosts").
"""
import os
import shutil
import subprocess
import sys
import tempfile
import uuid

from design.common.atomic_files import write_text
from harness.closed_loop import FAULT_FIELDS, FMU_FILES, fault_slot_parameters
from models.faults import CHANNELS

CONTAINER_OUTPUTS = (("aircraft", "V"), ("aircraft", "gamma"), ("aircraft", "q"), ("aircraft", "alpha"),
                     ("aircraft", "theta"), ("aircraft", "h"), ("aircraft", "delta_elevator"), ("aircraft", "thrust"),
                     ("controller", "elevator_cmd"), ("controller", "thrust_cmd"),
                     ("fdi", "residual.elevator"), ("fdi", "residual.thrust"),
                     ("fdi", "alarm.elevator"), ("fdi", "alarm.thrust"),
                     ("faults", "elevator.active"), ("faults", "thrust.active"))
INSTANCES = (("faults", "faults"), ("aircraft", "aircraft"), ("controller", "hinf"), ("fdi", "fdi"))


FMPY_CONTAINER_FMI3_REFUSAL = ("refused: fmpy 0.3.32's container_fmu writes FMI 2.0 containers of FMI 2.0 "
                               "components only (the FMUs are FMI 3.0)")


def venv_tool(name):
    """Path of the command ``name`` of the running Python's environment (next to ``sys.executable``: the
    venv's console scripts, e.g. fmu-manipulation-toolbox's ``fmucontainer``), else on PATH, else None."""
    here = os.path.join(os.path.dirname(sys.executable), name)
    if os.path.isfile(here) and os.access(here, os.X_OK):
        return here
    return shutil.which(name)


FMI_SIM_INSTALL = "cargo install fmi-sim --version 0.7.0 --locked"
"""The command that installs the ``fmi-sim`` these hosts were run with (needs Debian's libclang-dev for bindgen;
``scripts/install_fmi_sim.sh`` runs both); cargo puts it in ``~/.cargo/bin`` (``--root DIR``: ``DIR/bin``)."""
FMI_SIM_MISSING = (f"fmi-sim not installed: {FMI_SIM_INSTALL} (with Debian's libclang-dev; scripts/install_fmi_sim.sh "
                   "does both), or FMI_SIM=path")
"""Why a comparison with fmi-sim is skipped, and how to get it."""


def find_fmi_sim():
    """Path of ``fmi-sim``: ``$FMI_SIM``, else next to the running Python or on PATH (:func:`venv_tool`), else
    cargo's install folder (``$CARGO_HOME/bin``, default ``~/.cargo/bin``, which is often not on PATH), else
    None."""
    named = os.environ.get("FMI_SIM")
    if named:
        return named
    found = venv_tool("fmi-sim")
    if found:
        return found
    cargo_bin = os.path.join(os.environ.get("CARGO_HOME") or os.path.expanduser("~/.cargo"), "bin", "fmi-sim")
    return cargo_bin if os.path.isfile(cargo_bin) and os.access(cargo_bin, os.X_OK) else None


def fmi_version_of(fmu_dir):
    """2 or 3: the FMI version of the aircraft FMU in ``fmu_dir``."""
    from fmpy import read_model_description
    return int(read_model_description(os.path.join(fmu_dir, FMU_FILES["aircraft"])).fmiVersion[0])


def comparison_scenario(stop_time=40.0):
    """Scenario (dict, for harness.scenario.parse_scenario) the other hosts can run: no commands, two faults
    (those that start before ``stop_time``: a scenario refuses a fault that would never act)."""
    faults = [{"channel": "elevator", "kind": "loss_of_effectiveness", "start": 10.0, "stop": 20.0, "magnitude": 0.5},
              {"channel": "thrust", "kind": "loss_of_effectiveness", "start": 25.0, "stop": 35.0, "magnitude": 0.5}]
    return {"name": "host_comparison", "aircraft": "faser", "stop_time": stop_time, "step_size": 0.01,
            "trim": {"speed": 25.0, "altitude": 100.0},
            "fault": [f for f in faults if f["start"] < stop_time]}


def container_connections(mds):
    """(src instance, src variable, dst instance, dst variable) of the closed loop, by name."""
    conns = []
    for ch in CHANNELS:
        for f in FAULT_FIELDS:
            conns.append(("faults", f"{ch}.{f}", "aircraft", f"fault.{ch}.{f}"))
    ctrl_in = [v.name for v in mds["controller"].modelVariables if v.causality == "input"]
    ctrl_out = [v.name for v in mds["controller"].modelVariables if v.causality == "output"]
    conns += [("aircraft", n, "controller", n) for n in ctrl_in if not n.endswith("_ref")]
    conns += [("controller", n, "aircraft", n) for n in ctrl_out]
    air_out = {v.name for v in mds["aircraft"].modelVariables if v.causality == "output"}
    for v in mds["fdi"].modelVariables:
        if v.causality != "input":
            continue
        if v.name in ctrl_out:
            conns.append(("controller", v.name, "fdi", v.name))
        elif v.name in air_out:
            conns.append(("aircraft", v.name, "fdi", v.name))
    return conns


def build_fmpy_container(fmu_dir, out_path, step_size=0.01, fault_parameters=None):
    """An FMI 2.0 container FMU (fmpy.container_fmu) of the closed loop; returns out_path.

    ``fault_parameters`` ({slot parameter: value}, see
    harness.closed_loop.fault_slot_parameters) become the start values of
    the container's fault parameters: fmpy 0.3.32's container binary
    cannot *set* an Integer or Boolean variable (its ``set_variables!``
    macro looks every variable up as Float64 and fails), so a host can
    change only the Real slot parameters (start, stop, magnitude) and the
    fault channel and kind must be chosen when the container is built.
    """
    from fmpy import read_model_description
    from fmpy.container_fmu import Configuration
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Connection
    from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable
    components, mds = {}, {}
    for inst, key in INSTANCES:
        path = os.path.join(fmu_dir, FMU_FILES[key])
        mds[inst] = read_model_description(path)
        components[inst] = Component(name=inst, filename=__import__("pathlib").Path(path),
                                     modelDescription=mds[inst])
    var = {inst: {v.name: v for v in md.modelVariables} for inst, md in mds.items()}
    md = ModelDescription(fmiVersion="2.0", modelName="AircraftFdiContainer",
                          instantiationToken="{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "aircraft-lpv-fdi/container")) + "}",
                          description="Closed loop: aircraft, fault injector, H-infinity controller, FDI filter bank")
    md.coSimulation = CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=step_size)
    md.defaultExperiment = DefaultExperiment(startTime="0", stopTime="40", stepSize=str(step_size))
    seen = {}
    for inst in mds:
        for unit in mds[inst].unitDefinitions:
            seen.setdefault(unit.name, unit)
    md.unitDefinitions = list(seen.values())
    # the container binary numbers its variables from value reference 1: reference 0 is the
    # independent variable "time" (as in fmpy's own container tests), which has no mapping
    md.modelVariables.append(ModelVariable(name="time", type="Real", causality="independent",
                                           variability="continuous", description="simulation time"))
    mappings = {}

    def expose(inst, name, causality):
        inner = var[inst][name]
        v = ModelVariable(name=f"{inst}.{name}" if causality != "parameter" else name, type=inner.type,
                          causality=causality, variability=inner.variability if causality != "parameter" else "fixed",
                          description=inner.description)
        v.start = inner.start if causality in ("parameter", "input") else None
        if causality == "parameter" and name in (fault_parameters or {}):
            value = fault_parameters[name]
            v.start = str(int(value)) if inner.type == "Integer" else repr(float(value))
        v.initial = "exact" if causality == "parameter" else None
        v.unit = getattr(inner, "unit", None)
        md.modelVariables.append(v)
        mappings[v] = [(components[inst], inner)]

    for name, v in var["faults"].items():
        if v.causality == "parameter":
            expose("faults", name, "parameter")
    for name in ("gamma_ref", "speed_ref"):
        expose("controller", name, "input")
    for inst, name in CONTAINER_OUTPUTS:
        expose(inst, name, "output")
    connections = [Connection(startElement=components[a], startConnectors=[var[a][x]],
                              endElement=components[b], endConnectors=[var[b][y]])
                   for a, x, b, y in container_connections(mds)]
    config = Configuration(parallelDoStep=False, modelDescription=md,
                           components=[components[i] for i, _ in INSTANCES], connections=connections,
                           variableMappings=mappings)
    unzip = tempfile.mkdtemp(prefix="fmpy_container_")
    try:
        create_container_fmu(config, __import__("pathlib").Path(unzip), __import__("pathlib").Path(out_path))
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    _repair_fmpy_container(out_path)
    return out_path


def _repair_fmpy_container(path):
    """Fix two defects of fmpy 0.3.32's container writer in place.

    * ``container.json``: connections keep the FMI 2 type name ``Real``
      (variables are mapped to ``Float64``, connections are not), and the
      container binary refuses it ("unknown variant `Real`").
    * ``modelDescription.xml``: the FMI 2 writer emits no ``ModelStructure``,
      so the container fails fmpy's own validation (outputs and initial
      unknowns missing); and it writes ``canHandleMultipleSetPerTimeInstant``
      on co-simulation variables (a Model Exchange attribute), which
      fmi-sim's parser refuses ("unknown field").
    """
    import json
    import xml.etree.ElementTree as ET
    import zipfile
    with zipfile.ZipFile(path) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist()]
    out = []
    for info, data in entries:
        if info.filename == "resources/container.json":
            cfg = json.loads(data)
            for c in cfg["connections"]:
                c["variableType"] = {"Real": "Float64", "Integer": "Int32"}.get(c["variableType"], c["variableType"])
            data = json.dumps(cfg, indent=1).encode()
        elif info.filename == "modelDescription.xml":
            root = ET.fromstring(data)
            for sv in root.find("ModelVariables"):
                sv.attrib.pop("canHandleMultipleSetPerTimeInstant", None)     # ME only; fmi-sim refuses it
            for old in root.findall("ModelStructure"):
                root.remove(old)
            structure = ET.SubElement(root, "ModelStructure")
            outputs = ET.SubElement(structure, "Outputs")
            initial = ET.SubElement(structure, "InitialUnknowns")
            for i, sv in enumerate(root.find("ModelVariables"), start=1):
                if sv.get("causality") == "output":
                    ET.SubElement(outputs, "Unknown", index=str(i))
                    ET.SubElement(initial, "Unknown", index=str(i))
            data = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
        out.append((info, data))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in out:
            z.writestr(info, data)


def run_fmpy_container(path, scenario_dict, step_size=0.01):
    """fmpy.simulate_fmu of the container with the scenario's faults -> (columns, ndarray)."""
    import numpy as np
    from fmpy import simulate_fmu
    from harness.scenario import parse_scenario
    sc = parse_scenario(scenario_dict)
    params = {k: v for k, v in fault_slot_parameters(sc.faults).items() if not k.endswith((".channel", ".kind"))}
    res = simulate_fmu(path, stop_time=sc.stop_time, step_size=step_size, output_interval=step_size,
                       start_values=params, fmi_type="CoSimulation",
                       output=[f"{i}.{n}" for i, n in CONTAINER_OUTPUTS])
    names = list(res.dtype.names)
    return names, np.column_stack([res[n].astype(float) for n in names])


def fmu_manipulation_toolbox_container(fmucontainer_exe, fmu_dir, out_dir, fault_parameters=None, step_size=0.01,
                                       fmi_version=2):
    """Build the closed loop with fmu-manipulation-toolbox's ``fmucontainer`` from a CSV description.

    The fault slot parameters are ``START`` values of the injector (the fault
    case is fixed when the container is built), the references container
    inputs; nothing is linked or exposed automatically. Returns
    (CompletedProcess, path of the container FMU).
    """
    from fmpy import read_model_description
    os.makedirs(out_dir, exist_ok=True)
    mds = {}
    for inst, key in INSTANCES:
        src = os.path.join(fmu_dir, FMU_FILES[key])
        shutil.copyfile(src, os.path.join(out_dir, FMU_FILES[key]))
        mds[inst] = read_model_description(src)
    file_of = {inst: FMU_FILES[key] for inst, key in INSTANCES}
    lines = ["rule;from_fmu;from_port;to_fmu;to_port"]
    for inst, _ in INSTANCES:
        lines.append(f"FMU;{file_of[inst]};;;")
    for a, x, b, y in container_connections(mds):
        lines.append(f"LINK;{file_of[a]};{x};{file_of[b]};{y}")
    for name in ("gamma_ref", "speed_ref"):
        lines.append(f"INPUT;;{name};{file_of['controller']};{name}")
    for inst, name in CONTAINER_OUTPUTS:
        lines.append(f"OUTPUT;{file_of[inst]};{name};;{inst}.{name}")
    for name, value in (fault_parameters or {}).items():
        lines.append(f"START;{file_of['faults']};{name};{value};")
    csv_path = os.path.join(out_dir, "AircraftFdiFmuTool.csv")
    write_text(csv_path, "\n".join(lines) + "\n")
    proc = subprocess.run([fmucontainer_exe, "-fmu-directory", out_dir, "-container",
                           f"AircraftFdiFmuTool.csv:{step_size}", "-no-auto-input", "-no-auto-output",
                           "-no-auto-link", *(["-fmi", "3"] if fmi_version == 3 else [])],
                          capture_output=True, text=True)
    return proc, os.path.join(out_dir, "AircraftFdiFmuTool.fmu")


def run_container(path, stop_time, step_size=0.01, start_values=None):
    """fmpy.simulate_fmu of a container FMU, every output -> (names, ndarray)."""
    import numpy as np
    from fmpy import simulate_fmu
    res = simulate_fmu(path, stop_time=stop_time, step_size=step_size, output_interval=step_size,
                       start_values=start_values or {}, fmi_type="CoSimulation")
    names = list(res.dtype.names)
    return names, np.column_stack([res[n].astype(float) for n in names])


def run_fmi_sim(fmi_sim_exe, fmu_path, stop_time, step_size, output_csv, env=None, params=None, timeout=None):
    """``fmi-sim --model FMU -o CSV co-simulation -f STOP --step H --output-interval H [--init-values NAME=VALUE
    ...]`` of one FMU (fmi-sim 0.7.0's options as the tests and docs/hosts.md ran them: the model and the output
    file before the interface, the times and the start values after it); returns the CompletedProcess."""
    cmd = [fmi_sim_exe, "--model", fmu_path, "-o", output_csv, "co-simulation", "-f", str(stop_time),
           "--step", str(step_size), "--output-interval", str(step_size)]
    for k, v in (params or {}).items():
        cmd += ["--init-values", f"{k}={v}"]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)


def run_container_isolated(path, stop_time, step_size=0.01, start_values=None):
    """:func:`run_container` in a fresh Python process -> (names, ndarray).

    Two container FMUs that embed pythonfmu FMUs should not share one host
    process: loading a second container after the first was freed crashed
    (SIGILL in fmi2Instantiate) in one test process here, while each alone,
    and both in sequence in a plain script, ran; a fresh process per host
    run avoids the question.
    """
    import json
    import sys
    import numpy as np
    out = tempfile.mkdtemp(prefix="container_run_")
    npz = os.path.join(out, "values.npz")
    code = ("import json, sys, numpy as np; from harness.other_hosts import run_container; "
            "n, v = run_container(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), json.loads(sys.argv[4])); "
            "np.savez(sys.argv[5], names=np.array(n), values=v)")
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=repo + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", code, path, str(stop_time), str(step_size),
                           json.dumps(start_values or {}), npz], capture_output=True, text=True, env=env)
    if proc.returncode != 0 or not os.path.isfile(npz):
        raise RuntimeError(f"{path}: container run failed (exit {proc.returncode}): "
                           f"{(proc.stderr.strip().splitlines() or ['no message'])[-1]}")
    with np.load(npz) as z:
        names, values = [str(n) for n in z["names"]], z["values"]
    shutil.rmtree(out, ignore_errors=True)
    return names, values


def _compare(columns, data, names, values, rows=None):
    """Largest |host - harness| per container output (Booleans as 0/1)."""
    import numpy as np
    out = {}
    for inst, name in CONTAINER_OUTPUTS:
        col = {"elevator.active": "fault.elevator", "thrust.active": "fault.thrust"}.get(name, name)
        a = values[:, names.index(f"{inst}.{name}")]
        b = data[:, columns.index(col)]
        n = min(len(a), len(b))
        out[f"{inst}.{name}"] = float(np.max(np.abs(a[:n] - b[:n])))
    return out


def feedthrough_lag_steps(max_abs_diff, state_tol=1e-9, residual_tol=1e-6):
    """1 when a host's filter-bank residuals differ from the harness's while every other compared output (the
    aircraft's states and outputs, the controller's commands) agrees: the one-step lag of a host that reads
    each output after the step, before the new inputs are set, which the bank's direct feedthrough of its
    measured inputs shows (r_host(t_k) = r(t_k) + H (y_k - y_k-1), checked exactly for fmucontainer and
    libcosim by tests/test_other_hosts.py); 0 otherwise.

    ``max_abs_diff``: {``instance.output``: largest |host - harness|}, as :func:`compare_hosts` reports it."""
    residual = max((v for k, v in max_abs_diff.items() if k.startswith("fdi.residual.")), default=0.0)
    others = max((v for k, v in max_abs_diff.items() if k.startswith(("aircraft.", "controller."))), default=0.0)
    return 1 if residual > residual_tol and others < state_tol else 0


def _read_fmi_sim_csv(path):
    import numpy as np
    with open(path) as fh:
        names = fh.readline().strip().split(",")
        rows = [[1.0 if v == "true" else 0.0 if v == "false" else float(v) for v in line.strip().split(",")]
                for line in fh if line.strip()]
    return names, np.array(rows)


def compare_hosts(fmu_dir, out_dir, stop_time=40.0, fmucontainer=None, fmi_sim=None, libpython=None, log=None):
    """Run the comparison case in the harness and in every available host; returns a report dict.

    Parameters
    ----------
    fmu_dir : folder of the built FMUs
    out_dir : where the containers, CSVs and the report go
    fmucontainer : path of fmu-manipulation-toolbox's ``fmucontainer`` (None: skipped)
    fmi_sim : path of the ``fmi-sim`` executable (None: skipped)
    libpython : libpython to preload for fmi-sim (default: this interpreter's)

    Each host's entry: ``max_abs_diff`` (and ``lag_steps`` for the SSP hosts and fmucontainer, ``alarm_onsets``
    for the SSP hosts), or ``error`` (the host failed: its message), ``refused`` (the host cannot take these
    FMUs: why) or ``unavailable`` (an SSP host this machine cannot load, with how to get it).
    """
    import json
    import sys
    import sysconfig
    import time
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    os.makedirs(out_dir, exist_ok=True)
    sc = parse_scenario(comparison_scenario(stop_time))
    params = fault_slot_parameters(sc.faults)
    summary = run_scenario(sc, os.path.join(out_dir, "harness"), fmu_dir=fmu_dir, progress=False)
    columns, data = read_timeseries(os.path.join(out_dir, "harness", "timeseries.csv"))
    report = {"scenario": comparison_scenario(stop_time), "harness": {"wall_time_s": summary["wall_time_s"],
                                                                      "faults": summary["faults"]}, "hosts": {}}
    version = fmi_version_of(fmu_dir)
    report["fmi_version"] = version
    container = None
    if version == 2:
        container = build_fmpy_container(fmu_dir, os.path.join(out_dir, "AircraftFdiContainer.fmu"),
                                         fault_parameters=params)
        t0 = time.perf_counter()
        names, values = run_container_isolated(container, stop_time)
        report["hosts"]["fmpy container_fmu"] = {"wall_time_s": time.perf_counter() - t0,
                                                 "max_abs_diff": _compare(columns, data, names, values)}
    else:
        report["hosts"]["fmpy container_fmu"] = {"refused": FMPY_CONTAINER_FMI3_REFUSAL}
    _ssp_hosts(report, sc, fmu_dir, out_dir)
    if fmucontainer:
        proc, path = fmu_manipulation_toolbox_container(fmucontainer, fmu_dir, os.path.join(out_dir, "fmutool"),
                                                        params, fmi_version=version)
        if proc.returncode == 0 and os.path.isfile(path):
            t0 = time.perf_counter()
            names, values = run_container_isolated(path, stop_time)
            diff = _compare(columns, data, names, values)
            report["hosts"]["fmu-manipulation-toolbox fmucontainer"] = {
                "wall_time_s": time.perf_counter() - t0, "max_abs_diff": diff, "lag_steps": feedthrough_lag_steps(diff)}
        else:
            report["hosts"]["fmu-manipulation-toolbox fmucontainer"] = {"error": (proc.stderr or proc.stdout)[-500:]}
    if fmi_sim and container is None:
        report["hosts"]["fmi-sim (Rust) running the fmpy container"] = fmi_sim_fmi3_entry(
            fmi_sim, os.path.join(fmu_dir, FMU_FILES["aircraft"]), os.path.join(out_dir, "fmi_sim_aircraft.csv"),
            sc.step_size)
    elif fmi_sim:
        lib = libpython or os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
        site = [p for p in sys.path if p.endswith("site-packages")]
        env = dict(os.environ, LD_PRELOAD=lib, PYTHONPATH=os.pathsep.join(site))
        csv_path = os.path.join(out_dir, "fmi_sim.csv")
        t0 = time.perf_counter()
        proc = run_fmi_sim(fmi_sim, container, stop_time, sc.step_size, csv_path, env=env)
        wall = time.perf_counter() - t0
        if os.path.isfile(csv_path):
            names, values = _read_fmi_sim_csv(csv_path)
            report["hosts"]["fmi-sim (Rust) running the fmpy container"] = {
                "wall_time_s": wall, "returncode": proc.returncode, "preload": lib,
                "max_abs_diff": _compare(columns, data, names, values)}
        else:
            report["hosts"]["fmi-sim (Rust) running the fmpy container"] = {
                "error": [l for l in (proc.stderr + proc.stdout).splitlines() if l.startswith("Error")][:1]}
    write_text(os.path.join(out_dir, "hosts.json"), json.dumps(report, indent=1))
    return report


def fmi_sim_fmi3_entry(fmi_sim, aircraft_fmu, output_csv, step_size):
    """The ``hosts`` entry of fmi-sim for an FMI 3.0 folder: there is no container for it to run (fmi-sim runs one
    FMU, fmpy writes no FMI 3.0 container), so it runs the aircraft FMU alone for one step; the entry is
    ``refused`` with fmi-sim's own message when it cannot read the FMU (fmi-sim 0.7.0: the ``unit`` attribute of
    Float64 variables, which the FMI 3.0 schema allows and its parser does not declare), else with the reason."""
    proc = run_fmi_sim(fmi_sim, aircraft_fmu, step_size, step_size, output_csv, env=_bare_env(), timeout=120)
    if proc.returncode != 0:
        lines = [ln.strip() for ln in (proc.stderr + proc.stdout).splitlines() if ln.strip()]
        message = next((ln for ln in lines if ln.startswith("Error")), lines[-1] if lines else "no message")
        return {"refused": f"fmi-sim cannot read the FMI 3.0 aircraft FMU (exit {proc.returncode}): {message}"}
    return {"refused": "no container to run: fmi-sim runs one FMU and fmpy writes no FMI 3.0 container (the "
                       "aircraft FMU alone runs)"}


def _bare_env():
    """PATH and HOME only: a host run without this Python's LD_PRELOAD or PYTHONPATH (native FMUs need neither)."""
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/tmp")}


def _ssp_hosts(report, scenario, fmu_dir, out_dir):
    """libcosim and ecos on the comparison case's SSP archive: their entries in ``report["hosts"]``.

    Each host runs in a fresh Python process (both load the FMUs into the process that drives them; a host
    that crashes ends that process, and its entry says so, not ``harness hosts``)."""
    import json
    import time
    from harness.ssp import write_ssp
    path = write_ssp(scenario, fmu_dir, os.path.join(out_dir, "closed_loop.ssp"))
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=repo + os.pathsep + os.environ.get("PYTHONPATH", ""))
    from harness.ssp_hosts import host_unavailable
    for host in ("ecos", "libcosim"):
        missing = host_unavailable(host)
        if missing:
            report["hosts"][f"{host} (SSP archive)"] = {"unavailable": missing}
            continue
        result = os.path.join(out_dir, f"{host}.json")
        code = ("import json, sys; from harness.ssp_hosts import compare_ssp_hosts; "
                "r = compare_ssp_hosts(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4], "
                "hosts=(sys.argv[5],), parameter_set=sys.argv[6]); json.dump(r, open(sys.argv[7], 'w'))")
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", code, path, repr(scenario.step_size), repr(scenario.stop_time),
                               os.path.join(out_dir, f"ssp_run_{host}"), host, scenario.name, result],
                              capture_output=True, text=True, env=env)
        if proc.returncode != 0 or not os.path.isfile(result):
            lines = [ln for ln in proc.stderr.strip().splitlines() if not ln.startswith("[")] or ["no message"]
            entry = {"error": f"the {host} process ended with status {proc.returncode}: {lines[-1]}"}
        else:
            with open(result) as fh:
                entry = json.load(fh)[host]
        if "Unsupported FMI version" in entry.get("error", ""):     # libcosim 0.0.6 reads FMI 1.0 and 2.0 only
            entry = {"refused": f"refused: {host} does not read this FMI version ({entry['error']})"}
        entry.setdefault("wall_time_s", time.perf_counter() - t0)
        report["hosts"][f"{host} (SSP archive)"] = entry
