"""Exact zero-order-hold stepping of the FDI filter bank (design.fdi.filter_bank) and the FDI FMU built on it.

Truth here does not come from the code under test: scipy.linalg.expm of the augmented matrix
[[A, c], [0, 0]], the exact tail of the exponential series in rational arithmetic, the full
66-entry aerodynamic matrix, design.closed_loop.simulation's matrix-exponential stepper, and the plant's
own RK4 of the actuators.
"""
import math
import os
from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg

from design.fdi.filter_bank import (ZOH_MAX_NORM, ZOH_TOLERANCE, FilterBank, taylor_plan, taylor_truncation_bound,
                                    zoh_flow)
from fmu_test_support import ARTIFACTS, SingleFmu, assert_step_fails_naming, built_fmus


def _expm_flow(A, w, c):
    """exp(A) w + phi_1(A) c from scipy's expm of [[A, c], [0, 0]]."""
    n = len(w)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n] = A, c
    E = scipy.linalg.expm(aug)
    return E[:n, :n] @ w + E[:n, n]


# ---------------------------------------------------------------------- the a-priori bound
@pytest.mark.parametrize("a", [Fraction(1, 1000), Fraction(1, 10), Fraction(1, 2), Fraction(1), Fraction(3, 2)])
def test_truncation_bound_holds_for_the_exact_tail(a):
    """For A = a (1 x 1, the worst case of the 1-norm bound) the tail sum_{k>K} a^(k-1)/k!, summed
    exactly in rationals, never exceeds taylor_truncation_bound(a, K), and the bound is tight
    (within the factor 1 / (1 - a/(K+2)) of its leading term)."""
    for K in range(1, 25):
        tail = sum(a ** (k - 1) / math.factorial(k) for k in range(K + 1, K + 80))
        bound = taylor_truncation_bound(float(a), K)
        assert float(tail) <= bound * (1 + 1e-12)
        assert bound <= float(tail) / (1 - float(a) / (K + 2)) * (1 + 1e-12)


def test_plan_takes_the_fewest_terms_and_splits_large_norms():
    for a in (0.0, 1e-9, 0.01, 0.1027, 0.5, 1.0, 1.7, 12.3):
        s, K = taylor_plan(a)
        assert s == max(1, math.ceil(a / ZOH_MAX_NORM)) and a / s <= ZOH_MAX_NORM
        assert taylor_truncation_bound(a / s, K) <= ZOH_TOLERANCE
        if K > 1:
            assert taylor_truncation_bound(a / s, K - 1) > ZOH_TOLERANCE
    assert taylor_plan(0.1027) == (1, 9)            # the FASER bank at dt = 0.01 s
    with pytest.raises(ValueError, match="^norm: "):
        taylor_plan(float("nan"))
    with pytest.raises(ValueError, match="^tol: "):
        taylor_plan(0.1, tol=0.0)


# ---------------------------------------------------------------------- zoh_flow against scipy
@pytest.mark.parametrize("norm", [1e-3, 0.1, 0.9, 2.5, 7.0])
@pytest.mark.parametrize("kind", ["stable", "unstable", "nonnormal"])
def test_zoh_flow_equals_scipy_expm(norm, kind):
    """Random 6 x 6 systems, stable, unstable and strongly non-normal, with ||A||_1 from 1e-3 to 7
    (the last two split into 3 and 7 sub-steps): equal to expm of the augmented matrix."""
    rng = np.random.default_rng([int(norm * 1000), ["stable", "unstable", "nonnormal"].index(kind)])
    n = 6
    A = rng.normal(size=(n, n))
    if kind == "stable":
        A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    elif kind == "unstable":
        A += (0.5 - np.max(np.linalg.eigvals(A).real)) * np.eye(n)
    else:
        A = np.triu(A, 1) * 10.0 - np.eye(n)
    A *= norm / np.abs(A).sum(axis=0).max()
    w, c = rng.normal(size=n) * 10.0, rng.normal(size=n)
    truth = _expm_flow(A, w, c)
    got = zoh_flow(A, w, c)
    assert np.abs(got - truth).max() <= 1e-13 * max(1.0, np.abs(truth).max()), np.abs(got - truth).max()
    if norm > ZOH_MAX_NORM:
        assert taylor_plan(norm)[0] > 1          # this case exercised the sub-division


# ---------------------------------------------------------------------- FilterBank.zoh_step
def _bank_dict(rng, n_params, rho_scale, p=3, m=2, orders=(3, 2)):
    """A random filter bank: stable N_0 per filter, rho terms of N scaled by rho_scale."""
    T = n_params + 1
    filters = []
    for k, order in enumerate(orders):
        N0 = rng.normal(size=(order, order))
        N0 -= (np.max(np.linalg.eigvals(N0).real) + 1.0) * np.eye(order)
        N = [N0] + [rho_scale * rng.normal(size=(order, order)) for _ in range(n_params)]
        filters.append({"fault": f"f{k}", "N": [x.tolist() for x in N],
                        "G": rng.normal(size=(T, order, p)).tolist(), "F": rng.normal(size=(T, order, m)).tolist(),
                        "M": rng.normal(size=(1, order)).tolist(), "H": rng.normal(size=(1, p)).tolist()})
    return {"parameters": [{"name": f"p{i}", "min": -1.0, "max": 1.0} for i in range(n_params)], "filters": filters}


def _bank_truth(bank, rho, w, y, u, dt):
    coef = np.concatenate(([1.0], rho))
    N = np.tensordot(coef, bank.N, axes=1)
    b = -np.tensordot(coef, bank.G, axes=1) @ y + np.tensordot(coef, bank.F, axes=1) @ u
    return _expm_flow(N * dt, w, b * dt)


@pytest.mark.parametrize("rho_scale, dt, affine", [(1e-9, 0.01, True), (0.0, 0.05, True), (1e-9, 3.0, False),
                                                  (0.5, 0.01, False), (0.5, 0.8, False)])
def test_bank_zoh_step_equals_scipy_expm(rho_scale, dt, affine):
    """Nearly constant N takes the affine form, rho-dependent N or a long step (split) the series;
    both equal the augmented matrix exponential at N(rho), well inside the series tolerance."""
    rng = np.random.default_rng(7)
    bank = FilterBank(_bank_dict(rng, 4, rho_scale))
    for _ in range(5):
        rho = rng.uniform(-1.0, 1.0, size=4)               # the parameter box of the file
        w, y, u = rng.normal(size=bank.n_w) * 5, rng.normal(size=3), rng.normal(size=2)
        truth = _bank_truth(bank, rho, w, y, u, dt)
        got = bank.zoh_step(rho, w, y, u, dt)
        assert bank.zoh_uses_affine_form(rho, dt) is affine
        incr = np.abs(truth - w).sum()
        assert np.abs(got - truth).max() <= 1e-14 * max(incr, np.abs(w).max()), (np.abs(got - truth).max(), incr)
        if affine and rho_scale > 0:
            # the first-order rho terms of N matter at this size: dropping them is visibly wrong
            coef = np.r_[1.0, rho]
            b = -np.tensordot(coef, bank.G, 1) @ y + np.tensordot(coef, bank.F, 1) @ u
            frozen = _expm_flow(bank.N[0] * dt, w, b * dt)
            assert np.abs(frozen - truth).max() > 1e3 * np.abs(got - truth).max()


def test_faser_bank_step_equals_scipy_and_the_design_stepper():
    """The designed FASER bank over its parameter box: the affine form at dt = 0.01 s, within 1e-14
    (relative to |w|) of scipy, and of design.closed_loop.simulation's matrix-exponential stepper
    within that stepper's own error (about 1e-13 relative)."""
    from design.closed_loop.simulation import _ZOHFilterBank
    from design.fdi.filter_bank import load_filter_bank
    built_fmus()                                  # designs the artifacts if they are missing
    bank = load_filter_bank(os.path.join(ARTIFACTS, "fdi_filters.json"))
    ref = _ZOHFilterBank(bank)
    rng = np.random.default_rng(3)
    for _ in range(20):
        rho = bank.rho_min + (bank.rho_max - bank.rho_min) * rng.random(bank.n_parameters)
        w = rng.normal(size=bank.n_w) * 100.0
        y, u = rng.normal(size=bank.n_outputs) * 10, rng.normal(size=bank.n_inputs)
        truth = _bank_truth(bank, rho, w, y, u, 0.01)
        assert bank.zoh_uses_affine_form(rho, 0.01)
        got = bank.zoh_step(rho, w, y, u, 0.01)
        assert np.abs(got - truth).max() <= 1e-14 * np.abs(w).max()
        assert np.abs(ref.step(w, rho, y, u, 0.01) - got).max() <= 1e-12 * np.abs(w).max()


def test_residuals_as_one_product_equal_the_evaluator():
    rng = np.random.default_rng(11)
    bank = FilterBank(_bank_dict(rng, 2, 0.3))
    rho, w, y, u = rng.normal(size=2), rng.normal(size=bank.n_w), rng.normal(size=3), rng.normal(size=2)
    _, r = bank.derivatives(rho, w, y, u)
    assert np.allclose(bank.residuals_z(np.concatenate((w, y, u))), r, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------- scheduling
def test_scheduling_equals_the_full_aerodynamic_matrix_to_the_bit(faser_data):
    """rho from the six needed K entries equals the formula on the full 66-entry aero.matrix,
    at random angles, at breakpoints and outside the tables (extrapolated end cubics)."""
    from design.fdi.model import FDIModelError, SchedulingFunction
    from models.aero import build_aero_model
    from models.atmosphere import AtmosphereRangeError, density
    from models.rigid_body import GRAVITY
    aero = build_aero_model(faser_data)
    sched = SchedulingFunction(aero, 13.5, 0.7)
    bps = list(aero.spline.breakpoints)
    alphas = list(np.random.default_rng(5).uniform(-0.6, 0.9, 200)) + bps + [bps[0] - 0.1, bps[-1] + 0.2]
    for alpha in alphas:
        V, theta, h = 22.0 + alpha, 0.3 * alpha + 0.01, 150.0
        cxo, czo, cmo, cxd, czd, cmd = sched.wind_coefficients(alpha)
        qbar = 0.5 * density(h) * V * V
        gamma, k = theta - alpha, 0.7 / 13.5
        expected = [k * qbar * cxo - GRAVITY * math.sin(gamma), qbar * cxd, math.sin(alpha) / V,
                    k * qbar / V * czo + GRAVITY * math.cos(gamma) / V, qbar / V * czd, qbar / V,
                    qbar * cmo, qbar * cmd, V * math.sin(gamma), math.cos(alpha), density(h)]
        assert sched.values(V, alpha, theta, h) == expected
        assert sched(V, alpha, theta, h).tolist() == expected
    with pytest.raises(FDIModelError, match="V > 0"):
        sched(0.0, 0.0, 0.0, 100.0)
    with pytest.raises(FDIModelError, match="finite"):
        sched(20.0, math.nan, 0.0, 100.0)
    with pytest.raises(AtmosphereRangeError, match="altitude"):
        sched(20.0, 0.0, 0.0, 30000.0)


# ---------------------------------------------------------------------- the FMU
def _fdi_fmu():
    from fmus.components import spec_by_key
    return SingleFmu(os.path.join(built_fmus(), spec_by_key("fdi_filter_bank").model_identifier + ".fmu"))


def _plant_run(n_steps):
    """Aircraft plant (no fault) with elevator and thrust command steps that hit the rate limit and
    the thrust ceiling: per step the FDI inputs (measured signals and commands) as dicts."""
    from design.flight.trim import trim
    from fmus.components import initial_state_from_trim
    from models.aircraft_data import load_aircraft
    from models.plant import COMMAND_NAMES, AircraftPlant
    from models.rigid_body import RigidBodyModel
    data = load_aircraft("faser")
    plant = AircraftPlant(data)
    x = initial_state_from_trim(plant, trim(RigidBodyModel(data), 25.0, 100.0))
    hold = plant.hold_commands(x)
    rows = []
    for k in range(n_steps):
        cmd = hold.copy()
        cmd[COMMAND_NAMES.index("elevator_cmd")] += 0.15 if 20 <= k < 60 else (-0.02 if k >= 60 else 0.0)
        cmd[COMMAND_NAMES.index("thrust_cmd")] = 1e4 if 40 <= k < 80 else hold[COMMAND_NAMES.index("thrust_cmd")]
        y = plant.outputs(x)
        rows.append({**{n: y[n] for n in ("V", "alpha", "q", "theta", "h", "delta_elevator", "thrust")},
                     "elevator_cmd": cmd[COMMAND_NAMES.index("elevator_cmd")],
                     "thrust_cmd": cmd[COMMAND_NAMES.index("thrust_cmd")]})
        x = plant.step_rk4(x, cmd, None, 0.01)
    return rows


def _drive(rows, use_commands, thresholds=None):
    f = _fdi_fmu()
    names = ["residual.elevator", "residual.thrust", "alarm.elevator", "alarm.thrust"]
    try:
        f.set(use_commands=use_commands, **(thresholds or {}))
        f.set(**rows[0])
        f.initialize()
        out = []
        rho_names = [v.name for v in f.md.modelVariables if v.name.startswith("rho.")]
        for k, row in enumerate(rows):
            f.set(**row)
            out.append(f.get(names + rho_names))
            f.fmu.doStep(k * 0.01, 0.01)
        return out, rho_names
    finally:
        f.close()


def test_fdi_fmu_nominal_actuators_reproduce_the_plant_and_the_design_stepper():
    """No fault, commands that saturate the elevator rate and the thrust: the FMU's nominal actuator
    model (use_commands = true) gives residuals identical to the bit to those from the measured
    actuator outputs (use_commands = false), so it equals the plant's RK4; both equal an offline
    replay with design.closed_loop.simulation's matrix-exponential stepper, FilterBank.derivatives and
    the scheduling function; rho outputs and alarms are consistent with them."""
    import json
    from design.closed_loop.simulation import _ZOHFilterBank
    from design.fdi.filter_bank import load_filter_bank
    from design.fdi.model import SchedulingFunction
    rows = _plant_run(120)
    thresholds = {"threshold.elevator": 1e-7, "threshold.thrust": 1e-4}
    nominal, rho_names = _drive(rows, True, thresholds)
    measured, _ = _drive(rows, False, thresholds)
    assert nominal == measured
    bank = load_filter_bank(os.path.join(ARTIFACTS, "fdi_filters.json"))
    sched = SchedulingFunction.from_block(json.load(open(os.path.join(ARTIFACTS, "fdi_model.json")))["scheduling"])
    ref = _ZOHFilterBank(bank)
    w = bank.initial_state([rows[0][n] for n in ("V", "alpha", "q", "theta", "h")])
    worst = 0.0
    for row, got in zip(rows, nominal):
        y = np.array([row[n] for n in ("V", "alpha", "q", "theta", "h")])
        u = np.array([row["delta_elevator"], row["thrust"], 1.0])
        rho = sched(row["V"], row["alpha"], row["theta"], row["h"])
        _, r = bank.derivatives(rho, w, y, u)
        worst = max(worst, np.abs(np.array(got[:2]) - r).max())
        assert got[2:4] == [abs(r[0]) > 1e-7, abs(r[1]) > 1e-4]
        assert np.allclose(got[4:], rho, rtol=1e-15, atol=0)
        w = ref.step(w, rho, y, u, 0.01)
    assert worst <= 1e-10, worst
    assert any(g[2] for g in nominal) and not all(g[2] for g in nominal)      # alarms both ways
    assert max(abs(g[1]) for g in nominal) > 1e-6                             # not a comparison of zeros


def test_fdi_fmu_nan_input_discards_the_step_naming_the_input():
    f = _fdi_fmu()
    try:
        f.initialize()
        f.fmu.doStep(0.0, 0.01)
        f.set(q=math.nan)
        assert_step_fails_naming(f, 0.01, 0.01, "input q: nan")
        f.set(q=0.0, thrust_cmd=math.inf)
        assert_step_fails_naming(f, 0.01, 0.01, "input thrust_cmd")
        f.set(thrust_cmd=0.0)
        f.fmu.doStep(0.01, 0.01)
    finally:
        f.close()
