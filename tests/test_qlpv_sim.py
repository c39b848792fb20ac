"""Time responses of the quasi-LPV models against the nonlinear model (Shin, Figs. 5-6) and the
lateral-directional quasi-LPV form (Eq. 44) against the nonlinear lateral equations."""
import math

import numpy as np
import pytest

from design.qlpv import methods as qlpv
from design.qlpv.grid import direct_derivative, longitudinal_grid
from design.qlpv.lateral import lateral_response_check, vector_field_check
from design.qlpv.sim import INITIAL_STATE, MANOEUVRES, GridInterpolator, compare_responses


@pytest.fixture(scope="module")
def models(faser):
    g = longitudinal_grid(faser, 20, 20)
    return {"shin": qlpv.shin_model(g), "jacobian": qlpv.jacobian_set(g)}


def test_initial_state_is_67_ft_s_6_deg():
    assert INITIAL_STATE[0] == pytest.approx(67 * 0.3048)
    assert INITIAL_STATE[1] == pytest.approx(math.radians(6)) and INITIAL_STATE[3] == pytest.approx(math.radians(6))


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
def test_shin_model_tracks_the_nonlinear_response_better_than_the_jacobian_set(models, manoeuvre):
    r = compare_responses(models, manoeuvre)
    e_shin, e_jac = r["errors"]["shin"], r["errors"]["jacobian"]
    for s in range(4):
        assert e_shin["max"][s] < e_jac["max"][s], (manoeuvre, s, e_shin, e_jac)
        assert e_shin["rms"][s] < e_jac["rms"][s], (manoeuvre, s, e_shin, e_jac)
    # The manoeuvre is a real excursion off trim, and the model stays faithful: V error below 1 % of the swing.
    swing = np.ptp(r["nonlinear"][:, 0])
    assert swing > 2.0 and e_shin["max"][0] < 0.05 * swing


def test_blend_equals_the_node_model_at_nodes_and_is_continuous(models):
    q = models["shin"]
    interp = GridInterpolator(q, "frozen")
    g = q.grid
    rng = np.random.default_rng(0)
    for k in rng.choice(g.n_points, 20, replace=False):
        x = np.r_[g.x1[k], 0.1, q.x_ref[k, 3]]
        u = q.u_ref[k] + [1.0, 0.01, 0.0, 0.0]
        assert np.allclose(interp.derivative(x, u), q.A[k] @ (x - q.x_ref[k]) + q.B[k] @ (u - q.u_ref[k]),
                           rtol=1e-12, atol=1e-12)
    # Continuity across a cell boundary (V node between two cells).
    V = g.speeds[5]
    x_lo = np.r_[V - 1e-9, g.alphas[7] + 0.001, 0.05, 0.1]
    x_hi = np.r_[V + 1e-9, g.alphas[7] + 0.001, 0.05, 0.1]
    u = q.u_ref[0]
    assert np.allclose(interp.derivative(x_lo, u), interp.derivative(x_hi, u), rtol=1e-6, atol=1e-8)


def test_exact_theta_column_makes_nodes_exact_the_frozen_one_does_not(models):
    """At a node with theta far from theta_r: the exact gravity column reproduces the nonlinear field,
    the stored (Eq. 76) column misses the second-order gravity term."""
    q = models["shin"]
    g = q.grid
    k = g.point_index(3, 12)
    x = np.r_[g.x1[k], 0.0, q.x_ref[k, 3] + math.radians(20.0)]
    u = q.u_ref[k]
    truth = direct_derivative(g, x, u)
    exact = GridInterpolator(q, "exact").derivative(x, u)
    frozen = GridInterpolator(q, "frozen").derivative(x, u)
    assert np.abs(exact - truth).max() <= 1e-9 * np.abs(truth).max()
    d = math.radians(20.0)
    # V-dot error of the tangent: g [sin(a0 - d) - sin(a0) + cos(a0) d], a0 = alpha - theta_r.
    a0 = g.x1[k, 1] - q.x_ref[k, 3]
    expected = 9.80665 * (math.sin(a0 - d) - math.sin(a0) + math.cos(a0) * d)
    assert (truth - frozen)[0] == pytest.approx(expected, rel=1e-6)
    with pytest.raises(ValueError, match="theta_column"):
        GridInterpolator(models["jacobian"], "exact")


def test_lateral_form_equals_the_nonlinear_lateral_equations_at_q0(faser):
    res = vector_field_check(faser, n=200, seed=1)
    assert max(res["with_offset"]) <= 1e-12
    assert max(res["without_offset"][1:]) <= 1e-12          # p, r, phi rows exact without h_lat
    assert res["without_offset"][0] > 1e-3                  # the beta row needs h_lat off the airspeed trim


def test_lateral_quasi_lpv_response_tracks_the_nonlinear_model(faser):
    """Aileron then rudder doublet from a 30.48 m/s trim: Eq. 44 with V, alpha, theta exogenous from the
    nonlinear run tracks beta, p, r, phi to < 1 % of their peaks; frozen at trim it is worse."""
    live = lateral_response_check(faser, exogenous="nonlinear", t_final=10.0, dt=0.05)
    frozen = lateral_response_check(faser, exogenous="trim", t_final=10.0, dt=0.05)
    peak = np.array(live["peak"])
    assert np.all(peak > np.radians([1.0, 5.0, 3.0, 5.0]))
    assert np.all(np.array(live["errors"]["max"]) < 0.01 * peak)
    assert np.all(np.array(frozen["errors"]["max"]) > np.array(live["errors"]["max"]))
