"""FMI initialisation at any trim: the master sets every connected input in initialisation mode (in
dependency order) before fmi2ExitInitializationMode, each FMU leaves initialisation at the state its
parameters and inputs imply, and the operating-point parameters (``trim.*``) come from the scenario.

Truths: a controller at rest about its operating point commands exactly that point (x = 0, u = u0
give y = y0 whatever A, B, C, D); the filter bank started at w = P x(0) has residual M P x - H y = 0
at an equilibrium (the decoupling identity, to rounding); the fault schedule at t = 0."""
import json
import os

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, REPO, SingleFmu, built_fmus

SCENARIOS = os.path.join(REPO, "harness", "scenarios")

#: Trims spread over the region the FMUs accept (the FDI model's envelope V 18-32 m/s, h 0-500 m;
#: level flight within full throttle) and two with a flight-path angle.
TRIMS = [(18.0, 100.0, 0.0), (22.0, 150.0, 0.0), (20.0, 0.0, 0.0), (30.0, 500.0, 0.0), (32.0, 300.0, 0.0),
         (25.0, 100.0, 0.1), (28.0, 400.0, -0.05)]


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


def _path(fmu_dir, key):
    from fmus.components import spec_by_key
    return os.path.join(fmu_dir, spec_by_key(key).model_identifier + ".fmu")


def _trim(speed, altitude, gamma=0.0):
    """(plant outputs at the trim, hold commands) from the models and design packages."""
    from harness.run import trim_scenario
    from harness.scenario import parse_scenario
    sc = parse_scenario({"aircraft": "faser", "stop_time": 1.0, "step_size": 0.01,
                         "trim": {"speed": speed, "altitude": altitude, "gamma": gamma}})
    _, _, _, hold, outputs = trim_scenario(sc)
    return outputs, hold


def _nominal(speed, altitude, gamma, controller="hinf", factor=0.25):
    import tomllib
    with open(os.path.join(SCENARIOS, "nominal.toml"), "rb") as fh:
        raw = tomllib.load(fh)
    raw["trim"] = {"speed": speed, "altitude": altitude, "gamma": gamma}
    raw["stop_time"] *= factor
    for c in raw.get("command", []):
        for k in ("start", "stop", "period"):
            c[k] *= factor
    if controller != "hinf":
        raw["controller"] = controller
        raw.pop("command", None)
    return raw


# ---------------------------------------------------------------------- single FMUs
def test_hinf_fmu_is_at_rest_about_its_trim_parameters(fmu_dir):
    """Off-design trim (18 m/s): with trim.* and the inputs at that trim the controller commands
    trim.thrust_cmd and trim.elevator_cmd exactly, at every step (x stays 0)."""
    art = json.load(open(os.path.join(ARTIFACTS, "hinf_controller.json")))
    outputs, hold = _trim(18.0, 100.0)
    u0 = {"gamma_ref": outputs["gamma"], "speed_ref": outputs["V"]}
    u0.update({n: outputs[n] for n in art["inputs"] if n not in u0})
    f = SingleFmu(_path(fmu_dir, "hinf_controller"), name="hinf_rest")
    try:
        f.set(**{f"trim.{n}": v for n, v in u0.items()}, **{f"trim.{n}": hold[n] for n in art["outputs"]})
        f.fmu.setupExperiment(startTime=0.0)
        f.fmu.enterInitializationMode()
        f.set(**u0)
        assert f.get(art["outputs"]) == [hold[n] for n in art["outputs"]]     # in initialisation mode
        f.fmu.exitInitializationMode()
        for k in range(50):
            assert f.get(art["outputs"]) == [hold[n] for n in art["outputs"]]
            f.fmu.doStep(k * 0.01, 0.01)
        # the design point's offsets would command something else: the parameters do act
        assert abs(hold["thrust_cmd"] - art["output_offsets"][0]) > 1.0
    finally:
        f.close()


def test_hinf_fmu_refuses_a_non_finite_trim_parameter(fmu_dir):
    from fmpy.fmi1 import FMICallException
    f = SingleFmu(_path(fmu_dir, "hinf_controller"), name="hinf_nan")
    f.set(**{"trim.V": float("nan")})
    with pytest.raises(FMICallException):
        f.initialize()
    assert any("trim.V" in m and "finite" in m for s, m in f.messages if s == 3)
    try:
        f.fmu.freeInstance()
    except Exception:
        pass


def test_fdi_fmu_starts_from_the_inputs_set_in_initialisation_mode(fmu_dir):
    """At 18 m/s (design point 25 m/s) the residuals are zero to rounding when the inputs are set in
    initialisation mode, already when read there; set only after it they are not."""
    outputs, hold = _trim(18.0, 100.0)
    names = ["V", "alpha", "q", "theta", "h", "delta_elevator", "thrust"]
    inputs = {n: outputs[n] for n in names}
    inputs.update(elevator_cmd=hold["elevator_cmd"], thrust_cmd=hold["thrust_cmd"])
    f = SingleFmu(_path(fmu_dir, "fdi_filter_bank"), name="fdi_init")
    try:
        f.fmu.setupExperiment(startTime=0.0)
        f.fmu.enterInitializationMode()
        f.set(**inputs)
        r_init = f.get(["residual.elevator", "residual.thrust"])
        f.fmu.exitInitializationMode()
        r0 = f.get(["residual.elevator", "residual.thrust"])
    finally:
        f.close()
    thresholds = (1e-3, 0.5)
    for r in (r_init, r0):
        assert all(abs(v) <= 1e-9 * thr for v, thr in zip(r, thresholds)), r
    assert r_init == r0
    late = SingleFmu(_path(fmu_dir, "fdi_filter_bank"), name="fdi_late")
    try:
        late.initialize()
        late.set(**inputs)
        r_late = late.get(["residual.elevator", "residual.thrust"])
    finally:
        late.close()
    assert abs(r_late[1]) > 1.0          # started at the design point's state: tens of newtons off


def test_fault_injector_outputs_in_initialisation_mode_follow_its_slots(fmu_dir):
    """A fault from t = 0: its outputs read in initialisation mode already show it."""
    f = SingleFmu(_path(fmu_dir, "fault_injector"), name="faults_init")
    try:
        f.fmu.setupExperiment(startTime=0.0)
        f.fmu.enterInitializationMode()
        f.set(**{"fault1.channel": 2, "fault1.kind": 1, "fault1.start": 0.0, "fault1.stop": 5.0,
                 "fault1.magnitude": 0.25})
        assert f.get(["elevator.effectiveness", "elevator.active", "thrust.active"]) == [0.75, True, False]
        f.fmu.exitInitializationMode()
        assert f.get(["elevator.effectiveness", "elevator.active"]) == [0.75, True]
    finally:
        f.close()


# ---------------------------------------------------------------------- whole runs
@pytest.mark.parametrize("speed, altitude, gamma", TRIMS)
def test_nominal_run_starts_at_rest_at_any_trim(speed, altitude, gamma, fmu_dir, tmp_path):
    """The nominal scenario (shortened to 30 s) at each trim: no false alarm, |residual(0)| <= 1e-9 of
    its threshold, the controller's commands at t = 0 equal the trim's to 1e-12 relative."""
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    sc = parse_scenario(_nominal(speed, altitude, gamma), "nominal_at_trim")
    summary = run_scenario(sc, str(tmp_path), fmu_dir=fmu_dir, progress=False)
    assert summary["status"] == "completed" and summary["false_alarms"] == []
    columns, data = read_timeseries(os.path.join(tmp_path, "timeseries.csv"))
    first = dict(zip(columns, data[0]))
    for residual, threshold in summary["thresholds"].items():
        assert abs(first[residual]) <= 1e-9 * threshold, (residual, first[residual])
    _, hold = _trim(speed, altitude, gamma)
    for cmd in ("thrust_cmd", "elevator_cmd"):
        assert abs(first[cmd] - hold[cmd]) <= 1e-12 * abs(hold[cmd]), (cmd, first[cmd], hold[cmd])
    assert abs(first["thrust_cmd"] - summary["trim"]["thrust_N"]) <= 1e-12 * summary["trim"]["thrust_N"]
    assert abs(first["elevator_cmd"] - summary["trim"]["elevator_rad"]) <= 1e-12 * abs(summary["trim"]["elevator_rad"])
    assert not data[:, [i for i, c in enumerate(columns) if c.startswith("alarm.")]].any()


def test_gain_scheduled_run_starts_at_rest_off_design(fmu_dir, tmp_path):
    """The gain-scheduled regulator at 30 m/s, 500 m: commands at t = 0 are the trim's, no alarm."""
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    sc = parse_scenario(_nominal(30.0, 500.0, 0.0, controller="gain_scheduled", factor=0.1), "gs_at_trim")
    summary = run_scenario(sc, str(tmp_path), fmu_dir=fmu_dir, progress=False)
    assert summary["status"] == "completed" and summary["false_alarms"] == []
    columns, data = read_timeseries(os.path.join(tmp_path, "timeseries.csv"))
    first = dict(zip(columns, data[0]))
    _, hold = _trim(30.0, 500.0)
    for cmd in ("thrust_cmd", "elevator_cmd"):
        assert abs(first[cmd] - hold[cmd]) <= 1e-12 * abs(hold[cmd]), (cmd, first[cmd], hold[cmd])
    for residual, threshold in summary["thresholds"].items():
        assert abs(first[residual]) <= 1e-9 * threshold


def test_operating_point_parameters_come_from_the_scenario_trim(fmu_dir):
    """The wiring sets every trim.* parameter of the controller to the scenario's trim values."""
    from fmpy import read_model_description
    from harness.closed_loop import FMU_FILES, closed_loop_wiring
    from harness.run import trim_scenario
    from harness.scenario import parse_scenario
    from harness.wiring import Port
    sc = parse_scenario(_nominal(22.0, 150.0, 0.0), "wiring_trim")
    _, _, initial, hold, outputs = trim_scenario(sc)
    mds = {inst: read_model_description(os.path.join(fmu_dir, FMU_FILES[key]))
           for inst, key in (("aircraft", "aircraft"), ("faults", "faults"), ("controller", "hinf"), ("fdi", "fdi"))}
    w = closed_loop_wiring(sc, fmu_dir, mds, initial, hold, None, outputs)
    p = {port.variable: v for port, v in w.parameters.items() if port.instance == "controller"}
    assert p == {"trim.gamma_ref": outputs["gamma"], "trim.speed_ref": outputs["V"], "trim.gamma": outputs["gamma"],
                 "trim.V": outputs["V"], "trim.q": outputs["q"], "trim.theta": outputs["theta"],
                 "trim.thrust_cmd": hold["thrust_cmd"], "trim.elevator_cmd": hold["elevator_cmd"]}
    assert w.parameters[Port("aircraft", "x0.V")] == 22.0
