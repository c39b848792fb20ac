"""Closed-loop FDI: H-infinity controller + geometric LPV filter bank on the LPV and the nonlinear FASER plant."""
import json

import numpy as np
import pytest

from design.closed_loop.detection import detection_report, minimum_fault_floors, thresholds_from_run
from design.closed_loop.manoeuvres import manoeuvre, validation_scenario, without_faults
from design.closed_loop.simulation import ClosedLoopError, expm_small, simulate_closed_loop
from design.fdi.lpv_plant import LPVPlant
from design.fdi.model import build_fdi_model
from models.faults import TimedFault
from models.plant import AircraftPlant

#: Closed-loop simulations of minutes of flight (the longest of the models/design tests): not in --quick.
pytestmark = pytest.mark.slow

# 60 s: gamma square wave 5-35 s, speed step at 8 s, elevator LOE 50 % on [15, 28), thrust LOE 40 % on [40, 55)
SCENARIO = manoeuvre("test", 60.0, 0.01, (5.0, 35.0, 0.05, 20.0), (8.0, 3.0),
                     (TimedFault("elevator", "loss_of_effectiveness", 15.0, 28.0, 0.5),
                      TimedFault("thrust", "loss_of_effectiveness", 40.0, 55.0, 0.4)))


def _numbers(obj):
    """The numeric content of an artifact dict (``created_by`` and other provenance left out)."""
    if isinstance(obj, dict):
        return {k: _numbers(v) for k, v in obj.items() if k not in ("created_by", "approximation")}
    if isinstance(obj, list):
        return [_numbers(v) for v in obj]
    return obj


@pytest.fixture(scope="module")
def setup(faser_data):
    """The plant, the FDI model built here, and the filter bank and H-infinity controller the FMU pipeline
    designed from scratch (the tests' shared artifacts, ``python -m fmus build``'s design steps: the same
    designs at 25 m/s, 100 m, decay rate 1/s; re-designing them here would repeat 30 s of LMI solves). The
    artifact's model must be the one built here, number for number."""
    import os
    from fmu_test_support import design_artifacts
    artifacts = design_artifacts("faser")
    plant = AircraftPlant(faser_data)
    model = build_fdi_model(plant.rigid_body, 25.0, 100.0)
    with open(os.path.join(artifacts, "fdi_model.json")) as fh:
        shipped_model = json.load(fh)
    built = json.loads(json.dumps(model.to_dict()))
    assert _numbers(built) == {k: v for k, v in _numbers(shipped_model).items() if k in built}
    with open(os.path.join(artifacts, "fdi_filters.json")) as fh:
        bank = json.load(fh)
    assert bank["created_by"]["options"]["decay_rate"] == 1.0
    with open(os.path.join(artifacts, "hinf_controller.json")) as fh:
        ctrl = json.load(fh)
    return {"plant": plant, "model": model, "bank": bank, "ctrl": ctrl, "lpv": LPVPlant.from_model(model)}


@pytest.fixture(scope="module")
def runs(setup):
    s = setup
    sim = lambda plant, scen, name: simulate_closed_loop(s["ctrl"], s["bank"], plant, scen,  # noqa: E731
                                                         s["model"].scheduling, name)
    out = {"calib": sim(s["plant"], without_faults(SCENARIO), "nonlinear"),
           "faulty": sim(s["plant"], SCENARIO, "nonlinear"),
           "validation": sim(s["plant"], validation_scenario(SCENARIO), "nonlinear"),
           "lpv": sim(s["lpv"], SCENARIO, "lpv")}
    floors = minimum_fault_floors(out["calib"], s["ctrl"]["trim"])
    out["thresholds"] = thresholds_from_run(out["calib"], 2.0, floors=floors)
    return out


def _window(res, a, b):
    return (res.t >= a) & (res.t < b)


def test_nonlinear_closed_loop_detects_and_isolates_both_faults(runs):
    rep = detection_report(runs["faulty"], runs["thresholds"])
    assert rep["all_detected"] and rep["all_isolated"] and not rep["false_alarms"]
    delays = {f["channel"]: f["delay_s"] for f in rep["faults"]}
    assert delays["elevator"] < 0.5 and delays["thrust"] < 1.0


def test_fault_free_manoeuvres_raise_no_alarm(runs):
    thr = runs["thresholds"]
    for key in ("calib", "validation"):           # validation: a different manoeuvre than the calibration
        res = runs[key]
        for i, name in enumerate(res.residual_names):
            assert np.max(np.abs(res.residuals[:, i])) < thr[name], (key, name)
    # the validation manoeuvre really differs (the check is not the calibration run again)
    assert np.max(np.abs(runs["validation"].signals["gamma"] - runs["calib"].signals["gamma"])) > 0.01


def test_residuals_are_blind_to_the_other_fault_on_the_lpv_plant(runs):
    """On the affine LPV plant the decoupling is exact up to the O(dt) zero-order hold: the residual of the
    other fault stays at the fault-free discretisation level while a fault is active."""
    res = runs["lpv"]
    iel, ith = res.residual_names.index("r_elevator"), res.residual_names.index("r_thrust")
    el_only, th_only = _window(res, 15.0, 28.0), _window(res, 40.0, 55.0)
    thrust_fault = np.max(np.abs(res.true_faults["thrust"]))
    el_fault = np.max(np.abs(res.true_faults["elevator"]))
    assert thrust_fault > 5.0 and el_fault > 0.05
    assert np.max(np.abs(res.residuals[el_only, ith])) < 3e-3 * thrust_fault
    assert np.max(np.abs(res.residuals[th_only, iel])) < 1e-4 * el_fault
    # and each residual responds to its own fault
    assert np.max(np.abs(res.residuals[el_only, iel])) > 0.5 * el_fault
    assert np.max(np.abs(res.residuals[th_only, ith])) > 0.5 * thrust_fault


def test_steady_residual_gain_equals_the_filter_dc_gain(setup, runs):
    """r / v in steady state equals M N(rho)^-1 P L(rho) at the flown rho (independent: the filter
    matrices and the model's fault directions), on both plants."""
    bank, model = setup["bank"], setup["model"]
    for key in ("lpv", "faulty"):
        res = runs[key]
        for k, f in enumerate(bank["filters"]):
            win = _window(res, 21.0, 24.9) if f["fault"] == "elevator" else _window(res, 50.0, 55.0)
            i = res.residual_names.index(f"r_{f['fault']}")
            measured = np.mean(res.residuals[win, i]) / np.mean(res.true_faults[f["fault"]][win])
            rho = np.mean(res.rho[win], axis=0)
            coef = np.concatenate(([1.0], rho))
            N = np.tensordot(coef, np.array(f["N"]), axes=1)
            L = model.L_at(rho)[:, [0]] if f["fault"] == "elevator" else model.L_at(rho)[:, [1]]
            g = (np.array(f["M"]) @ np.linalg.solve(-N, np.array(f["P"]) @ L)).item()
            assert abs(measured / -g - 1.0) < 0.02, (key, f["fault"], measured, g)


def test_thrust_residual_estimates_the_thrust_fault(runs):
    res = runs["faulty"]
    win = _window(res, 50.0, 55.0)
    i = res.residual_names.index("r_thrust")
    r, v = np.mean(res.residuals[win, i]), np.mean(res.true_faults["thrust"][win])
    assert v < -5.0 and abs(r / v - 1.0) < 0.01


def test_threshold_rule(runs):
    with pytest.raises(ClosedLoopError, match="fault-free"):
        thresholds_from_run(runs["faulty"])
    calib = runs["calib"]
    thr = thresholds_from_run(calib, 2.0)
    for i, name in enumerate(calib.residual_names):
        assert thr[name] == pytest.approx(2.0 * np.max(np.abs(calib.residuals[:, i])))


def test_scenario_validation():
    with pytest.raises(ClosedLoopError, match="multiple of dt"):
        manoeuvre("x", 10.0, 0.01, (1.0, 5.0, 0.05, 2.0), (2.0, 1.0),
                  (TimedFault("elevator", "loss_of_effectiveness", 1.005, 3.0, 0.5),))
    with pytest.raises(ClosedLoopError, match="dt"):
        manoeuvre("x", 10.0, -0.01)


def test_expm_small_matches_scipy():
    from scipy.linalg import expm
    rng = np.random.default_rng(0)
    for scale in (1e-3, 0.1, 1.0, 30.0):
        A = rng.standard_normal((8, 8)) * scale
        assert np.allclose(expm_small(A), expm(A), rtol=1e-12, atol=1e-12 * np.linalg.norm(expm(A)))
