"""The Boeing 747's FMUs (issue 13, part 6): built by the same slaves as FASER's, with the names, extra
output and scheduling of the 747's data and FDI model files, and flown through the harness.

The FMUs are built once per process (``python -m fmus build --aircraft b747`` pipeline) from the
artifacts under ``build/design`` (``b747_*.json``, designed first when missing).
"""
import json
import math
import os

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, SingleFmu, built_fmus


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus("b747")


def _variables(path):
    from fmpy import read_model_description
    return {v.name: v for v in read_model_description(path).modelVariables}


def test_build_carries_the_747s_channels_and_skips_the_gain_scheduled_regulator(fmu_dir):
    manifest = json.load(open(os.path.join(fmu_dir, "build_manifest.json")))
    assert manifest["aircraft"] == "b747"
    # the aircraft-independent environment and sensors FMUs are built for every aircraft; the projection bank with
    # air data (fdi_lon_bank) is the 747's default FDI bank, the observer bank is built too
    assert sorted(manifest["fmus"]) == ["aircraft", "environment", "fault_injector", "fdi_filter_bank",
                                        "fdi_lon_bank", "hinf_controller", "sensors"]
    assert "rudder" in manifest["skipped"]["gain_scheduled_controller"]
    plane = _variables(os.path.join(fmu_dir, "AircraftFmu.fmu"))
    for name in ("stabilizer_cmd", "upper_rudder_cmd", "lower_rudder_cmd", "fault.stabilizer.effectiveness",
                 "x0.delta_stabilizer"):
        assert plane[name].causality in ("input", "parameter"), name
    for name in ("delta_stabilizer", "stabilizer_eff", "Vdot_g"):
        assert plane[name].causality == "output"
    assert "rudder_cmd" not in plane and "right_flap_cmd" not in plane
    inj = _variables(os.path.join(fmu_dir, "FaultInjectorFmu.fmu"))
    assert "3 stabilizer" in inj["fault1.channel"].description and "lower_rudder.active" in inj
    fdi = _variables(os.path.join(fmu_dir, "FdiFilterBankFmu.fmu"))
    assert {"delta_stabilizer", "stabilizer_cmd", "elevator_cmd", "thrust_cmd"} <= set(fdi)
    ctrl = _variables(os.path.join(fmu_dir, "HinfControllerFmu.fmu"))
    assert ctrl["Vdot_g"].causality == "input"


def test_vdot_output_is_the_airspeed_derivative(fmu_dir):
    """Vdot_g of the FMU against a central difference of V along the plant's own trajectory."""
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    plant = AircraftPlant(load_aircraft("b747"))
    f = SingleFmu(os.path.join(fmu_dir, "AircraftFmu.fmu"))
    x0 = dict(zip(plant.state_names, f.get([f"x0.{name}" for name in plant.state_names])))
    x0["V"] += 5.0             # off trim: the airspeed changes
    x0["delta_elevator"] = 0.06
    f.set(**{f"x0.{n}": v for n, v in x0.items()})
    f.initialize()
    vdot_g = f.get(["Vdot_g"])[0]
    x = np.array([x0[n] for n in plant.state_names])
    cmd = plant.hold_commands(x)
    h = 1e-3                   # second-order one-sided difference (-3 V(0) + 4 V(h) - V(2h)) / 2h
    v1 = plant.step_rk4(x, cmd, None, h)[0]
    v2 = plant.step_rk4(x, cmd, None, 2 * h)[0]
    assert abs(vdot_g) > 1e-3
    assert vdot_g == pytest.approx((-3 * x[0] + 4 * v1 - v2) / (2 * h) / 9.80665, rel=1e-5)


def test_filter_scheduling_follows_the_model_definitions(fmu_dir):
    """rho.* of the FDI FMU at a measured point against the definitions of the model's scheduling block."""
    from models.atmosphere import density
    f = SingleFmu(os.path.join(fmu_dir, "FdiFilterBankFmu.fmu"))
    V, alpha, theta, h = 230.0, 0.05, 0.09, 8000.0
    f.set(V=V, alpha=alpha, theta=theta, h=h)
    f.initialize()
    rho = dict(zip(["qbar_over_V", "sin_gamma", "cos_gamma_over_V", "sin_alpha_xi_over_V"],
                   f.get(["rho.qbar_over_V", "rho.sin_gamma", "rho.cos_gamma_over_V", "rho.sin_alpha_xi_over_V"])))
    model = json.load(open(os.path.join(ARTIFACTS, "b747_fdi_model.json")))
    xi = model["scheduling"]["constants"]["thrust_inclination_rad"]
    qbar = 0.5 * density(h) * V * V
    assert rho["qbar_over_V"] == pytest.approx(qbar / V, rel=1e-12)
    assert rho["sin_gamma"] == pytest.approx(math.sin(theta - alpha), rel=1e-12)
    assert rho["cos_gamma_over_V"] == pytest.approx(math.cos(theta - alpha) / V, rel=1e-12)
    assert rho["sin_alpha_xi_over_V"] == pytest.approx(math.sin(alpha + xi) / V, rel=1e-12)


def test_fmu_loop_matches_the_python_loop_and_isolates_both_faults(fmu_dir, tmp_path):
    """A short 747 scenario (climb, speed step, elevator then thrust loss of effectiveness) through the
    FMUs against design.closed_loop.simulation.simulate_closed_loop (same step): signals, commands and
    residuals agree; every fault detected and isolated, no false alarm."""
    from design.closed_loop.simulation import load_bank, simulate_closed_loop
    from design.fdi.stabilizer_lpv import StabilizerScheduling
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    raw = {"aircraft": "b747", "stop_time": 50.0, "step_size": 0.01, "trim": {"speed": 241.0, "altitude": 7000.0},
           "command": [{"signal": "gamma", "shape": "square", "start": 2.0, "stop": 12.0, "amplitude": 0.03,
                        "period": 20.0},
                       {"signal": "speed", "shape": "step", "start": 3.0, "stop": 1e9, "amplitude": 3.0}],
           "fault": [{"channel": "elevator", "kind": "loss_of_effectiveness", "start": 15.0, "stop": 25.0,
                      "magnitude": 0.5},
                     {"channel": "thrust", "kind": "loss_of_effectiveness", "start": 32.0, "stop": 42.0,
                      "magnitude": 0.4}],
           "fdi": {"bank": "longitudinal", "thresholds": {"elevator": 0.00174, "thrust": 8217.0}}}   # the observer
    sc = parse_scenario(raw, "b747_match")
    summary = run_scenario(sc, str(tmp_path), fmu_dir=fmu_dir, progress=False)
    assert summary["status"] == "completed" and not summary["false_alarms"]
    for fault in summary["faults"]:
        assert fault["detected"] and fault["isolated"] and fault["detection_delay_s"] < 1.0, fault
    columns, data = read_timeseries(os.path.join(tmp_path, "timeseries.csv"))

    controller = json.load(open(os.path.join(ARTIFACTS, "b747_hinf_controller.json")))
    bank = load_bank(json.load(open(os.path.join(ARTIFACTS, "b747_fdi_filters.json"))))
    model = json.load(open(os.path.join(ARTIFACTS, "b747_fdi_model.json")))
    ref = simulate_closed_loop(controller, bank, AircraftPlant(load_aircraft("b747")), sc,     # the same Scenario
                               StabilizerScheduling.from_block(model["scheduling"]))
    assert np.array_equal(ref.t, data[:, 0])
    scale = {"thrust": 1e5, "thrust_eff": 1e5, "h": 1e3, "V": 1e2}      # relative to the signal's size
    diffs = {}
    for name, series in ref.signals.items():
        diffs[name] = np.max(np.abs(data[:, columns.index(name)] - series)) / scale.get(name, 1.0)
    diffs["thrust_cmd"] = np.max(np.abs(data[:, columns.index("thrust_cmd")] - ref.commands[:, 0])) / 1e5
    diffs["elevator_cmd"] = np.max(np.abs(data[:, columns.index("elevator_cmd")] - ref.commands[:, 1]))
    thresholds = {"elevator": 0.00174, "thrust": 8217.0}
    for i, fault in enumerate(ref.residual_faults):
        err = np.max(np.abs(data[:, columns.index(f"residual.{fault}")] - ref.residuals[:, i]))
        diffs[f"residual.{fault}"] = err / thresholds[fault]
    worst = max(diffs, key=diffs.get)
    assert diffs[worst] <= 1e-6, (worst, diffs[worst])      # measured: 1.2e-8 (residual.thrust)
    # the faults did show: the comparison is not of zeros
    assert np.max(np.abs(ref.residuals[:, ref.residual_faults.index("elevator")])) > 5 * thresholds["elevator"]
    assert np.max(np.abs(ref.residuals[:, ref.residual_faults.index("thrust")])) > 5 * thresholds["thrust"]


def test_harness_refuses_fmus_of_another_aircraft(fmu_dir, tmp_path):
    from harness.run import run_scenario
    from harness.scenario import ScenarioError, load_scenario
    sc = load_scenario(os.path.join(os.path.dirname(__file__), "..", "harness", "scenarios", "nominal.toml"))
    with pytest.raises(ScenarioError, match="built for b747"):
        run_scenario(sc, str(tmp_path), fmu_dir=fmu_dir, progress=False)
