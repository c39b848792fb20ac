"""The native (C) FMUs: the same closed loop as the pythonfmu FMUs over the whole scenario library, fmpy's
validation, no Python in the binaries, the error reporting of the FMI calls, sources that compile on their
own, a reproducible build.

Truth: the pythonfmu FMUs (the Python model of models/ and design/ through pythonfmu) for the numbers,
fmpy's validator for the descriptions, the system C compiler and ldd for the binaries.
"""
import csv
import shutil
import glob
import json
import math
import os
import subprocess
import sys
import tempfile
import zipfile

import numpy as np
import pytest

from fmus.components import FMU_SPECS
from harness.other_hosts import FMI_SIM_MISSING
from fmu_test_support import ARTIFACTS, REPO, SingleFmu, assert_step_fails_naming, built_fmus, built_native_fmus

SCENARIOS = sorted(glob.glob(os.path.join(REPO, "harness", "scenarios", "*.toml")))
FMU_NAMES = tuple(spec.model_identifier for spec in FMU_SPECS)     # every FMU of the registry
REL_TOL = 1e-9


def _timeseries(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


def _table(result):
    """(names, ndarray (n, 1 + columns)) of a harness.master.Result: the table ``timeseries.csv`` holds (header
    and rows of harness.report.write_timeseries; the CSV's %.17g reads back to these numbers exactly)."""
    return ["time"] + list(result.columns), np.column_stack([result.time, result.data])


def _run(scenario, fmu_dir):
    """(summary, names, table) of a run that writes no file (the comparisons need the time series, not the
    plots and files of ``harness run``, which tests/test_harness.py and tests/test_scenario_tests.py check)."""
    from harness.run import run_scenario
    summary = run_scenario(scenario, None, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None,
                           write_files=False, keep_result=True)
    return (summary, *_table(summary.pop("result")))


def _scenario_aircraft(scenario):
    from harness.scenario import load_scenario
    return load_scenario(scenario).aircraft


def _run_case(scenario, fmu_dir):
    """The scenario through the scenario-test runner (python -m harness test, no files written): its [expect]
    table must hold -> (summary, names, table of the time series)."""
    from harness.scenario_tests import format_case, prepare_case, run_case
    case = prepare_case(scenario, {None: fmu_dir}, build_missing=False, log=None)
    result = run_case(case, keep_result=True)
    assert result.passed, "\n".join(format_case(result))
    return (result.summary, *_table(result.result))


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[os.path.basename(s)[:-5] for s in SCENARIOS])
def test_native_loop_equals_pythonfmu_loop(scenario):
    """Plant states within 1e-9 of their largest magnitude over the run, residuals within 1e-9 of the threshold,
    the same detections, delays and false alarms (FASER and 747 scenarios, each with its aircraft's FMUs); both
    runs go through the scenario-test runner and meet the scenario's [expect] table."""
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    aircraft = _scenario_aircraft(scenario)
    STATE_NAMES = AircraftPlant(load_aircraft(aircraft)).state_names
    s_py, names_py, py = _run_case(scenario, built_fmus(aircraft))
    s_c, names_c, c = _run_case(scenario, built_native_fmus(2, aircraft))
    assert names_c == names_py and c.shape == py.shape
    col = {n: i for i, n in enumerate(names_py)}
    for name in STATE_NAMES:
        a, b = c[:, col[name]], py[:, col[name]]
        scale = np.abs(b).max()
        assert np.abs(a - b).max() <= REL_TOL * scale, (name, np.abs(a - b).max(), scale)
    thresholds = s_py["thresholds"]
    residuals = [n for n in names_py if n.startswith("residual.")]
    assert residuals or "fdi" not in s_py["fmus"]
    for name in residuals:
        err = np.abs(c[:, col[name]] - py[:, col[name]]).max()
        assert err <= REL_TOL * thresholds[name], (name, err, thresholds[name])
    for name in (n for n in names_py if n.startswith("alarm.")):
        assert np.array_equal(c[:, col[name]], py[:, col[name]]), name
    for key in ("faults", "false_alarms", "thresholds"):
        assert s_c[key] == s_py[key], key
    if os.path.basename(scenario) == "turbulence_noise.toml":
        # the full bank with air data on its designed all-weather thresholds (its profile, not this seed's
        # peaks): no false alarm, the elevator loss detected and isolated
        assert s_py["false_alarms"] == [] and s_py["faults"]
        assert all(f["detected"] and f["isolated"] for f in s_py["faults"]), s_py["faults"]


def test_a_scenario_needing_an_fmu_the_native_folder_lacks_is_refused_naming_it(tmp_path):
    """A native folder without the environment FMU (its build's other FMUs and manifest): harness run --fmus
    of it refuses a scenario with wind (exit 2, one line naming the component), building nothing into it."""
    folder = tmp_path / "native"
    folder.mkdir()
    for name in os.listdir(built_native_fmus(2)):
        if name != "EnvironmentFmu.fmu":
            shutil.copy(os.path.join(built_native_fmus(2), name), folder / name)
    scenario = tmp_path / "windy.toml"
    scenario.write_text(open(os.path.join(REPO, "harness", "scenarios", "nominal.toml")).read()
                        + '\n[wind]\nturbulence = "light"\n')
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.run([sys.executable, "-m", "harness", "run", str(scenario),
                           "--fmus", str(folder), "-o", str(tmp_path / "out"), "-q"], capture_output=True, text=True,
                          env=env, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "environment: the scenario needs EnvironmentFmu.fmu" in lines[0], proc.stderr
    assert not os.path.exists(folder / "EnvironmentFmu.fmu")


def test_the_native_backend_covers_every_fmu_and_builds_all_of_them():
    """Every FMU spec has C (fmus.native.build.not_covered is None for each), and the build skips nothing."""
    from fmus.components import FMU_SPECS
    from fmus.native.build import not_covered
    assert [s.key for s in FMU_SPECS if not_covered(s)] == []
    manifest = json.load(open(os.path.join(built_native_fmus(2), "build_manifest.json")))
    assert manifest["backend"] == "native" and not manifest.get("skipped")
    assert {"environment", "sensors"} <= set(manifest["fmus"])


@pytest.mark.parametrize("channel,kind", [("right_aileron", "stuck"), ("thrust", "loss_of_effectiveness")])
def test_native_full_model_bank_loop_equals_pythonfmu_loop(channel, kind):
    """The fault table's closed loop (H-infinity, lateral controller, full-model bank; heading and flight-path
    square waves, 30 s, a fault 10-20 s): plant states within 1e-9 relative, every group residual within
    1e-9 of its threshold, the same detection."""
    from harness.fault_table import fault_scenario
    from harness.scenario import parse_scenario
    from models.plant import STATE_NAMES
    sc = parse_scenario(fault_scenario(channel, kind, start=10.0, stop=20.0, stop_time=30.0))
    s_py, names_py, py = _run(sc, built_fmus())
    s_c, names_c, c = _run(sc, built_native_fmus(2))
    assert names_c == names_py and c.shape == py.shape
    col = {n: i for i, n in enumerate(names_py)}
    for name in STATE_NAMES:
        assert np.abs(c[:, col[name]] - py[:, col[name]]).max() <= REL_TOL * np.abs(py[:, col[name]]).max(), name
    residuals = [n for n in names_py if n.startswith("residual.")]
    assert len(residuals) == 5
    for name in residuals:
        assert np.abs(c[:, col[name]] - py[:, col[name]]).max() <= REL_TOL * s_py["thresholds"][name], name
    assert s_c["faults"] == s_py["faults"] and s_py["faults"][0]["detected"]


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_native_fmus_pass_fmpy_validation(fmi_version):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    folder = built_native_fmus(fmi_version)
    for name in FMU_NAMES:
        path = os.path.join(folder, name + ".fmu")
        assert validate_fmu(path) == [], name
        assert read_model_description(path).fmiVersion == f"{fmi_version}.0"


@pytest.mark.parametrize("fmi_version,aircraft", [(2, "faser"), (3, "faser"), (2, "b747")])
def test_native_variables_are_those_of_the_pythonfmu_fmus(fmi_version, aircraft):
    """Names, value references, types, units, causality, variability and start values of every variable of
    every FMU the native backend builds for the aircraft."""
    from fmpy import read_model_description
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"} if fmi_version == 3 else {}
    folder = built_native_fmus(fmi_version, aircraft)
    names = [e["model_identifier"] for e in json.load(open(os.path.join(folder, "build_manifest.json")))["fmus"].values()]
    assert aircraft != "faser" or sorted(names) == sorted(FMU_NAMES)
    for name in names:
        md_py = read_model_description(os.path.join(built_fmus(aircraft), name + ".fmu"))
        md_c = read_model_description(os.path.join(folder, name + ".fmu"))
        variables = md_c.modelVariables
        if fmi_version == 3:            # plus FMI 3's independent variable, after the others
            assert (variables[-1].name, variables[-1].causality) == ("time", "independent")
            variables = variables[:-1]
        assert len(variables) == len(md_py.modelVariables)
        for a, b in zip(variables, md_py.modelVariables):
            assert (a.name, a.valueReference, a.causality, a.variability) == \
                (b.name, b.valueReference, b.causality, b.variability), name
            assert a.type == types.get(b.type, b.type) and a.unit == b.unit, (name, a.name)
            if b.causality in ("parameter", "input"):
                assert a.start == b.start or float(a.start) == float(b.start), (name, a.name, a.start, b.start)
        assert [(u.variable.name, [d.name for d in (u.dependencies or [])]) for u in md_c.outputs] == \
            [(u.variable.name, [d.name for d in (u.dependencies or [])]) for u in md_py.outputs], name


@pytest.mark.parametrize("fmi_version", (2, 3))
def test_native_fmus_hold_no_python(fmi_version):
    """The binaries link no libpython and the archives carry sources, no Python code or resources."""
    for name in FMU_NAMES:
        path = os.path.join(built_native_fmus(fmi_version), name + ".fmu")
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            libs = [n for n in names if n.startswith("binaries/") and n.endswith(".so")]
            assert len(libs) == 1 and not any(n.endswith(".py") for n in names), names
            assert "sources/model_data.h" in names and f"sources/fmi{fmi_version}_api.c" in names
            if fmi_version == 3:
                assert "sources/buildDescription.xml" in names
            with tempfile.TemporaryDirectory() as tmp:
                lib = z.extract(libs[0], tmp)
                deps = subprocess.run(["ldd", lib], capture_output=True, text=True).stdout
        libraries = [line.split()[0] for line in deps.splitlines() if line.strip()]
        assert all(n.startswith(("linux-vdso", "libc.so", "libm.so", "/lib64/ld-linux", "/lib/ld-linux"))
                   for n in libraries) and "python" not in deps.lower(), deps   # the C library only


def test_sources_in_the_fmu_compile_on_their_own_with_warnings_as_errors():
    """The sources/ of each FMU compile (FMI 2: the SourceFiles of the description; FMI 3: the
    buildDescription.xml's source files) with -Wall -Wextra -Werror -pedantic into a library with the
    FMI functions."""
    import xml.etree.ElementTree as ET
    for version in (2, 3):
        for name in FMU_NAMES:
            with zipfile.ZipFile(os.path.join(built_native_fmus(version), name + ".fmu")) as z, \
                    tempfile.TemporaryDirectory() as tmp:
                z.extractall(tmp)
                if version == 2:
                    md = ET.parse(os.path.join(tmp, "modelDescription.xml")).getroot()
                    files = [f.get("name") for f in md.find("CoSimulation/SourceFiles")]
                else:
                    bd = ET.parse(os.path.join(tmp, "sources", "buildDescription.xml")).getroot()
                    files = [f.get("name") for f in bd.iter("SourceFile")]
                lib = os.path.join(tmp, "lib.so")
                proc = subprocess.run(["cc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-shared",
                                       "-fPIC", "-o", lib, *files, "-lm"], cwd=os.path.join(tmp, "sources"),
                                      capture_output=True, text=True)
                assert proc.returncode == 0, proc.stderr
                symbols = subprocess.run(["nm", "-D", "--defined-only", lib], capture_output=True, text=True).stdout
                assert f"fmi{version}DoStep" in symbols and f"fmi{version}GetVersion" in symbols


def test_native_build_is_reproducible():
    from fmus.build import build_fmus
    from fmus.packaging import sha256_of
    reference = built_native_fmus(2)              # also makes ARTIFACTS
    with tempfile.TemporaryDirectory() as tmp:
        build_fmus(tmp, ARTIFACTS, only=["fault_injector", "hinf_controller"], log=None, backend="native",
                   platforms="host")
        for name in ("FaultInjectorFmu", "HinfControllerFmu"):
            assert sha256_of(os.path.join(tmp, name + ".fmu")) == sha256_of(os.path.join(reference, name + ".fmu"))


def _native(name):
    return SingleFmu(os.path.join(built_native_fmus(2), name + ".fmu"))


@pytest.mark.parametrize("fmu,variable", [("AircraftFmu", "elevator_cmd"), ("AircraftFmu", "fault.thrust.bias"),
                                          ("HinfControllerFmu", "theta"), ("FdiFilterBankFmu", "q")])
def test_nan_input_discards_the_step_naming_it(fmu, variable):
    from fmpy.fmi1 import FMICallException
    f = _native(fmu)
    try:
        f.initialize()
        f.fmu.doStep(0.0, 0.01)
        f.set_named(variable, float("nan"))
        with pytest.raises(FMICallException) as info:
            f.fmu.doStep(0.01, 0.01)
        assert "status 2" in str(info.value)         # fmi2Discard
        errors = [m for s, m in f.messages if s == 3]
        assert errors and f"input {variable}: nan is not a finite number" in errors[-1], errors
    finally:
        f.close()


@pytest.mark.parametrize("fmu,parameter,value,text", [
    ("AircraftFmu", "substeps", 0, "substeps: must be an integer >= 1"),
    ("AircraftFmu", "x0.alpha", float("nan"), "x0.alpha: nan is not a finite number"),
    ("AircraftFmu", "x0.V", -3.0, "x0: state[V]: airspeed must be positive"),
    ("AircraftFmu", "x0.delta_elevator", 1.0, "x0: elevator: x0 position"),
    ("FaultInjectorFmu", "fault2.channel", 9, "fault2.channel: 9 is not 0 (unused)"),
    ("FdiFilterBankFmu", "threshold.thrust", -1.0, "threshold.thrust: must be positive"),
])
def test_bad_parameter_fails_exit_initialization_naming_it(fmu, parameter, value, text):
    from fmpy.fmi1 import FMICallException
    f = _native(fmu)
    try:
        f.fmu.setupExperiment(startTime=0.0)
        f.fmu.enterInitializationMode()
        f.set_named(parameter, value)
        with pytest.raises(FMICallException):
            f.fmu.exitInitializationMode()
        errors = [m for s, m in f.messages if s == 3]
        assert errors and text in errors[-1], errors
    finally:
        f.close()


def test_fault_injector_slot_parameters_bad_kind_named():
    f = _native("FaultInjectorFmu")
    try:
        f.fmu.setupExperiment(startTime=0.0)
        f.fmu.enterInitializationMode()
        f.set(**{"fault1.channel": 2, "fault1.kind": 7})
        from fmpy.fmi1 import FMICallException
        with pytest.raises(FMICallException):
            f.fmu.exitInitializationMode()
        assert "fault1.kind: 7 is not one of" in f.messages[-1][1]
    finally:
        f.close()


def test_invalid_effectiveness_refuses_the_step_naming_the_input():
    f = _native("AircraftFmu")
    try:
        f.initialize()
        f.set_named("fault.elevator.effectiveness", 1.5)
        assert_step_fails_naming(f, 0.0, 0.01, "input fault.elevator.effectiveness: 1.5 is outside [0, 1]")
    finally:
        f.close()


@pytest.mark.parametrize("aircraft,gust_scale", [("faser", 1.0), ("b747", 4.0)])
def test_native_aircraft_in_wind_equals_the_pythonfmu_aircraft(aircraft, gust_scale):
    """Wind inputs: a gust (body u, v, w and p, q, r, varying every step) and a steady wind, then calm air
    again; every state of the native aircraft equals the pythonfmu aircraft's to 1e-12 relative; a steady
    gust changes the air-relative state. The 747: its derivative tables at the air-relative state (Mach
    from the relative airspeed), gusts four times FASER's."""
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    from models.rigid_body import WIND_NAMES
    STATE_NAMES = AircraftPlant(load_aircraft(aircraft)).state_names
    paths = [os.path.join(built_fmus(aircraft), "AircraftFmu.fmu"),
             os.path.join(built_native_fmus(2, aircraft), "AircraftFmu.fmu")]
    fmus = [SingleFmu(p, f"wind{i}") for i, p in enumerate(paths)]
    runs = [[], []]
    try:
        for f in fmus:
            f.initialize()
        for k in range(300):
            t = 0.01 * k
            gust = [gust_scale * g for g in (
                1.5 * math.sin(2.1 * t), 0.7 * math.cos(1.3 * t), -1.1 * math.sin(0.9 * t + 0.4),
                0.02 * math.sin(3.0 * t), -0.03 * math.cos(2.0 * t), 0.01 * math.sin(t))] if k < 200 else [0.0] * 6
            wind = dict(zip(WIND_NAMES, gust + ([3.0, -2.0, 0.5] if k < 250 else [0.0] * 3)))
            for f, run in zip(fmus, runs):
                f.set(**{f"wind.{n}": v for n, v in wind.items()})
                f.fmu.doStep(t, 0.01)
                run.append(f.get(list(STATE_NAMES)))
    finally:
        for f in fmus:
            f.close()
    py, c = np.array(runs[0]), np.array(runs[1])
    scale = np.maximum(np.abs(py).max(axis=0), 1e-300)
    assert np.all(np.abs(c - py) <= 1e-12 * scale), np.abs(c - py).max(axis=0) / scale
    assert np.abs(py[199, :3] - py[0, :3]).max() > 1e-3          # the gust did move the air-relative state


def test_fmi3_aircraft_simulated_by_fmpy_equals_the_python_plant():
    """fmpy's own FMI 3.0 co-simulation of the native aircraft (elevator step from trim, 2 s at 100 Hz)
    against models.plant.AircraftPlant.step_rk4 from the FMU's start state."""
    from fmpy import read_model_description, simulate_fmu
    from models.aircraft_data import load_aircraft
    from models.plant import STATE_NAMES, AircraftPlant
    path = os.path.join(built_native_fmus(3), "AircraftFmu.fmu")
    md = read_model_description(path)
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and v.type == "Float64"}
    res = simulate_fmu(path, stop_time=2.0, output_interval=0.01, fmi_type="CoSimulation",
                       start_values={"elevator_cmd": -0.05}, output=list(STATE_NAMES))
    plant = AircraftPlant(load_aircraft("faser"))
    x = np.array([start[f"x0.{n}"] for n in STATE_NAMES])
    u = plant.hold_commands(x)
    u[1] = -0.05
    for k in range(1, len(res)):
        x = plant.step_rk4(x, u, None, 0.01, 1)
        row = np.array([res[n][k] for n in STATE_NAMES])
        assert np.allclose(row, x, rtol=1e-12, atol=1e-12), (k, np.abs(row - x).max())
    assert abs(res["time"][-1] - 2.0) < 1e-12 and len(res) == 201


def test_fmi3_fault_injector_simulated_by_fmpy_switches_on_the_communication_points():
    from fmpy import simulate_fmu
    path = os.path.join(built_native_fmus(3), "FaultInjectorFmu.fmu")
    res = simulate_fmu(path, stop_time=1.0, output_interval=0.01, fmi_type="CoSimulation",
                       start_values={"fault1.channel": 2, "fault1.kind": 1, "fault1.start": 0.3, "fault1.stop": 0.6,
                                     "fault1.magnitude": 0.25},
                       output=["elevator.effectiveness", "elevator.active", "thrust.effectiveness"])
    t = res["time"]
    expected = np.where((t >= 0.3 - 1e-12) & (t < 0.6 - 1e-12), 0.75, 1.0)
    assert np.array_equal(res["elevator.effectiveness"], expected)
    assert np.array_equal(res["elevator.active"], expected < 1.0)
    assert np.all(res["thrust.effectiveness"] == 1.0)


#: Parameters the sanitizer runs set (the environment's and sensors' defaults would leave their C idle).
SANITIZER_PARAMETERS = {
    "EnvironmentFmu": ["seed=5", "turbulence.level=3", "turbulence.airspeed=25", "turbulence.altitude=400",
                       "turbulence.span=1.9", "steady.north=2"],
    "SensorsFmu": ["seed=9", "q.noise=0.001", "q.bias=0.01", "h.noise=0.3", "h.quantum=0.1", "h.period=0.1",
                   "V.noise=0.1", "V.period=0.05", "thrust.quantum=0.5"],
}


@pytest.mark.parametrize("aircraft,name", [("faser", "AircraftFmu"), ("faser", "FdiFilterBankFmu"),
                                           ("faser", "FdiFullBankFmu"), ("faser", "EnvelopeControllerFmu"),
                                           ("faser", "LateralControllerFmu"), ("b747", "FdiFilterBankFmu"),
                                           ("faser", "EnvironmentFmu"), ("faser", "SensorsFmu")])
def test_native_c_clean_under_address_and_undefined_behaviour_sanitizers(aircraft, name):
    """The FMU's own sources, compiled with -fsanitize=address,undefined (no recovery) and driven through its
    FMI 2.0 functions by tests/native/sanitizer_driver.c: a 60 s run at 100 Hz (inputs moving about their
    start values, a loss of effectiveness on the aircraft from 20 to 40 s; severe turbulence, sensor noise,
    quantisation and sample and hold by SANITIZER_PARAMETERS), one NaN step (Discard; FMUs with inputs) and
    100 instantiate / initialise / step / free cycles."""
    import xml.etree.ElementTree as ET
    driver = os.path.join(REPO, "tests", "native", "sanitizer_driver.c")
    with zipfile.ZipFile(os.path.join(built_native_fmus(2, aircraft), name + ".fmu")) as z, \
            tempfile.TemporaryDirectory() as tmp:
        z.extractall(tmp)
        src = os.path.join(tmp, "sources")
        md = ET.parse(os.path.join(tmp, "modelDescription.xml")).getroot()
        files = [f.get("name") for f in md.find("CoSimulation/SourceFiles")]
        exe = os.path.join(tmp, "driver")
        proc = subprocess.run(["cc", "-std=c99", "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                               "-Wall", "-Wextra", "-Werror", "-I", ".", "-o", exe, driver, *files, "-lm"],
                              cwd=src, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0", UBSAN_OPTIONS="print_stacktrace=1")
        run = subprocess.run([exe, "6000", "100", *SANITIZER_PARAMETERS.get(name, [])], capture_output=True,
                             text=True, env=env, timeout=300)
    assert run.returncode == 0 and run.stdout.startswith("ok: 6000 steps, 100 cycles"), run.stderr[-2000:]
    assert "runtime error" not in run.stderr and "Sanitizer" not in run.stderr, run.stderr[-2000:]


SSP_CASE = """
name = "ssp_case"
description = "Elevator loss of effectiveness 5-12 s, references at trim (the SSP archive carries no signal sources)."
aircraft = "faser"
stop_time = 15.0
step_size = 0.01
controller = "hinf"
[trim]
speed = 25.0
altitude = 100.0
[[fault]]
channel = "elevator"
kind = "loss_of_effectiveness"
start = 5.0
stop = 12.0
magnitude = 0.5
"""


def test_closed_loop_ssp_archive_read_by_fmpy_runs_as_the_harness_and_what_fmpy_simulate_ssp_lacks(tmp_path):
    """The archive validates against the SSP schema (fmpy's read_ssd), reads back to the harness's own wiring
    (FMUs, connections, sources, every parameter and constant value), and co-simulated from what fmpy read it
    gives the harness run to the bit. fmpy's simulate_ssp cannot run it: it applies no ParameterBindings,
    starts every connector at 0.0 and sets inputs only before each doStep (the filter bank sees V = 0 at
    t = 0 and discards the step)."""
    import tomllib
    from fmpy.fmi1 import FMICallException
    from fmpy.ssp.simulation import simulate_ssp
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    from harness.ssp import held_references, run_ssp, scenario_wiring, wiring_from_ssp, write_ssp
    sc = parse_scenario(tomllib.loads(SSP_CASE))
    fmu_dir = built_native_fmus(2)
    path = write_ssp(sc, fmu_dir, str(tmp_path / "closed_loop.ssp"))
    with zipfile.ZipFile(path) as z:
        assert "SystemStructure.ssd" in z.namelist()
        assert sorted(n for n in z.namelist() if n.startswith("resources/")) == sorted(
            f"resources/{n}.fmu" for n in ("AircraftFmu", "FaultInjectorFmu", "HinfControllerFmu", "FdiFilterBankFmu"))
    wiring, _ = scenario_wiring(sc, fmu_dir)
    back, _ = wiring_from_ssp(path, str(tmp_path / "unzipped"))
    assert set(back.fmus) == set(wiring.fmus)
    assert set(back.connections) == set(wiring.connections) and back.sources == {}
    assert back.parameters == wiring.parameters
    assert back.constants == {**wiring.constants, **held_references(wiring)} and set(held_references(wiring)) == \
        set(wiring.sources)         # the references: constant inputs at their trim values (no system inputs)
    result = run_ssp(path, sc.step_size, sc.stop_time, str(tmp_path / "run"))
    assert result.failure is None
    run_scenario(sc, str(tmp_path / "harness"), fmu_dir=fmu_dir, progress=False, build_missing=False, log=None)
    names, data = _timeseries(str(tmp_path / "harness" / "timeseries.csv"))
    col = {n: i for i, n in enumerate(result.columns)}
    for name in ("V", "alpha", "q", "theta", "h", "thrust", "delta_elevator"):
        assert np.array_equal(result.data[:, col[f"aircraft.{name}"]], data[:, names.index(name)]), name
    for name in ("residual.elevator", "residual.thrust"):
        assert np.array_equal(result.data[:, col[f"fdi.{name}"]], data[:, names.index(name)]), name
    with pytest.raises(FMICallException, match="fmi2DoStep failed with status 2"):
        simulate_ssp(path, stop_time=1.0, step_size=sc.step_size)


# ---------------------------------------------------------------------- other hosts, no Python in the process
HOST_STOP = 12.0      # covers the onset of the comparison case's elevator fault (10 s)
CLEAN_ENV = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp")}   # no LD_PRELOAD, no PYTHONPATH


@pytest.fixture(scope="module")
def native_case(tmp_path_factory):
    from harness.closed_loop import fault_slot_parameters
    from harness.other_hosts import build_fmpy_container, comparison_scenario
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    fmu_dir = built_native_fmus(2)
    out = tmp_path_factory.mktemp("native_hosts")
    sc = parse_scenario(comparison_scenario(HOST_STOP))
    run_scenario(sc, str(out / "harness"), fmu_dir=fmu_dir, progress=False, build_missing=False, log=None)
    columns, data = read_timeseries(os.path.join(out, "harness", "timeseries.csv"))
    container = build_fmpy_container(fmu_dir, str(out / "NativeContainer.fmu"),
                                     fault_parameters=fault_slot_parameters(sc.faults))
    return sc, columns, data, container


def _agree(diff, columns, data):
    """Every container signal within 1e-12 of the largest magnitude of the harness's (rounding: the container
    starts the controller at its start-value operating point, the harness sets it from the scenario's trim)."""
    scale = {"elevator.active": "fault.elevator", "thrust.active": "fault.thrust"}
    for key, d in diff.items():
        name = key.split(".", 1)[1]
        ref = np.abs(data[:, columns.index(scale.get(name, name))]).max()
        assert d <= 1e-12 * max(ref, 1.0), (key, d, ref)


def test_fmpy_container_of_native_fmus_equals_the_harness(native_case):
    from harness.other_hosts import _compare, run_container_isolated
    _, columns, data, container = native_case
    names, values = run_container_isolated(container, HOST_STOP)
    _agree(_compare(columns, data, names, values), columns, data)
    assert values[:, names.index("faults.elevator.active")].any()


def _fmi_sim():
    from harness.other_hosts import find_fmi_sim
    return find_fmi_sim()


@pytest.mark.skipif(not _fmi_sim(), reason=FMI_SIM_MISSING)
def test_fmi_sim_runs_the_native_container_without_python_20_of_20(native_case, tmp_path):
    """The Rust simulator runs fmpy's container (C) of the native FMUs with a bare environment: no libpython,
    no PYTHONPATH; 20 runs, every one exits 0 with the harness's numbers."""
    from harness.other_hosts import _compare, _read_fmi_sim_csv, run_fmi_sim
    _, columns, data, container = native_case
    for k in range(20):
        out = str(tmp_path / f"run{k}.csv")
        proc = run_fmi_sim(_fmi_sim(), container, HOST_STOP, 0.01, out, env=CLEAN_ENV, timeout=120)
        assert proc.returncode == 0, (k, proc.returncode, proc.stderr[-500:])
        names, values = _read_fmi_sim_csv(out)
        _agree(_compare(columns, data, names, values), columns, data)


def _fmusim():
    return os.environ.get("FMUSIM") or shutil.which("fmusim")


@pytest.mark.skipif(not _fmusim(), reason="fmusim (Reference-FMUs) not built: see ../shared/tools/fmusim")
@pytest.mark.parametrize("fmi_version", (2, 3))
def test_fmusim_runs_every_native_fmu_without_python_20_of_20(fmi_version, tmp_path):
    """The FMI reference host checks each description and simulates each FMU alone (10 s at 100 Hz) with a
    bare environment, 20 times each; the aircraft's trajectory equals the Python plant's."""
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    for name in FMU_NAMES:
        path = os.path.join(built_native_fmus(fmi_version), name + ".fmu")
        for k in range(20):
            out = str(tmp_path / f"{name}_{k}.csv")
            proc = subprocess.run([_fmusim(), "--interface-type", "cs", "--stop-time", "10", "--output-interval", "0.01",
                                   "--output-file", out, path], capture_output=True, text=True, env=CLEAN_ENV,
                                  timeout=120)
            assert proc.returncode == 0, (name, k, proc.returncode, proc.stdout[-300:], proc.stderr[-300:])
    with open(str(tmp_path / "AircraftFmu_0.csv")) as fh:
        rows = list(csv.reader(fh))
    head = [h.strip('"') for h in rows[0]]
    V = np.array([float(r[head.index("V")]) for r in rows[1:]])
    plant = AircraftPlant(load_aircraft("faser"))
    from fmus.components import aircraft_config
    x = np.array(aircraft_config("faser")["initial_state"])
    u = plant.hold_commands(x)
    for k in range(1, len(V)):
        x = plant.step_rk4(x, u, None, 0.01, 1)
    assert abs(V[-1] - x[0]) <= 1e-12 * abs(x[0]), (V[-1], x[0])


def _fmucontainer():
    return os.environ.get("FMUCONTAINER") or shutil.which("fmucontainer")


@pytest.mark.skipif(not _fmucontainer(), reason="fmu-manipulation-toolbox not installed")
def test_fmu_manipulation_toolbox_container_of_native_fmus(native_case, tmp_path):
    """Renault's container (C) of the native FMUs: plant, controller and injector as the harness; the filter
    bank's residuals lag one point as with the pythonfmu FMUs (it reads outputs after the step)."""
    from design.fdi.filter_bank import FilterBank
    from harness.closed_loop import fault_slot_parameters
    from harness.other_hosts import _compare, fmu_manipulation_toolbox_container, run_container_isolated
    sc, columns, data, _ = native_case
    proc, path = fmu_manipulation_toolbox_container(_fmucontainer(), built_native_fmus(2), str(tmp_path),
                                                    fault_slot_parameters(sc.faults))
    assert proc.returncode == 0, proc.stderr[-500:]
    names, values = run_container_isolated(path, HOST_STOP)
    diff = _compare(columns, data, names, values)
    _agree({k: v for k, v in diff.items() if not k.startswith("fdi.")}, columns, data)
    bank = FilterBank(json.load(open(os.path.join(ARTIFACTS, "fdi_filters.json"))))
    Y = np.column_stack([data[:, columns.index(n)] for n in ("V", "alpha", "q", "theta", "h")])
    for k, fault in enumerate(bank.faults):
        r_h = data[:, columns.index(f"residual.{fault}")]
        r_c = values[:, names.index(f"fdi.residual.{fault}")]
        lag = bank.H[k] @ (Y[1:] - Y[:-1]).T
        assert np.max(np.abs(r_c[1:] - (r_h[1:] + lag))) < 1e-10


@pytest.mark.parametrize("backend,fmi_version", [("pythonfmu", 2), ("native", 2), ("native", 3)])
def test_every_fmu_has_the_default_experiment_of_its_default_scenario(backend, fmi_version):
    """start, stop and step of the scenario the component's spec names (harness/scenarios, read by the
    harness's own scenario reader here), in the model description of every FMU of both backends."""
    from fmpy import read_model_description
    from fmus.components import FMU_SPECS
    from harness.scenario import load_scenario
    folder = built_fmus() if backend == "pythonfmu" else built_native_fmus(fmi_version)
    checked = 0
    for spec in FMU_SPECS:
        path = os.path.join(folder, spec.model_identifier + ".fmu")
        if not os.path.isfile(path):
            continue
        experiment = read_model_description(path).defaultExperiment
        scenario = load_scenario(os.path.join(REPO, "harness", "scenarios", spec.default_scenario))
        assert experiment is not None, spec.key
        assert (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize)) == \
            (0.0, scenario.stop_time, scenario.step_size), spec.key
        checked += 1
    assert checked == len(FMU_SPECS)


def test_an_unknown_platform_is_refused_naming_it_before_any_work(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "--backend", "native", "--platforms",
                           "x86_64-linux,sparc-solaris", "-o", str(tmp_path / "out"), "--artifacts",
                           str(tmp_path / "art")], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "platforms: 'sparc-solaris' is not host, all or one of x86_64-linux" in proc.stderr
    assert not (tmp_path / "art").exists()
