"""The control-affine aerodynamic model against the raw tables, computed independently here."""
import math

import numpy as np
import pytest

from models.aero import COEFFICIENTS, REGRESSORS, build_aero_model

DEG = math.pi / 180


@pytest.fixture(scope="module")
def aero(faser_data):
    return build_aero_model(faser_data)


def K(aero, row, col, alpha):
    return aero.matrix(alpha)[COEFFICIENTS.index(row), REGRESSORS.index(col)]


def test_interpolates_basic_table_at_breakpoints(aero, faser_data):
    t = faser_data.tables["C6_bas"]
    data = np.array(t["data"])
    for ia, a_deg in enumerate(t["alpha"]):
        if not -3 <= a_deg <= 30:
            continue
        CD, CL, Cm = data[ia, 6, 0], data[ia, 6, 2], data[ia, 6, 4]
        a = a_deg * DEG
        assert K(aero, "CX", "one", a) == pytest.approx(-CD * math.cos(a) + CL * math.sin(a), abs=1e-12)
        assert K(aero, "CZ", "one", a) == pytest.approx(-CD * math.sin(a) - CL * math.cos(a), abs=1e-12)
        assert K(aero, "Cm", "one", a) == pytest.approx(Cm, abs=1e-12)


def test_elevator_slope_is_least_squares_through_origin(aero, faser_data):
    t = faser_data.tables["dC3_ele"]
    data = np.array(t["data"])
    d = np.array([-10.0, 20.0]) * DEG
    ia = t["alpha"].index(7.0)
    dCm = data[ia, [0, 2], 2, 2]      # J = 0.7, Cm
    assert K(aero, "Cm", "elevator", 7 * DEG) == pytest.approx((d @ dCm) / (d @ d), rel=1e-12)


def test_surface_signs_are_physical(aero):
    a = 3 * DEG
    assert K(aero, "Cm", "elevator", a) < 0          # trailing edge down pitches nose down
    assert K(aero, "CZ", "elevator", a) < 0          # and adds lift (CZ negative)
    assert K(aero, "Cl", "right_aileron", a) < 0     # right TE down rolls left
    assert K(aero, "Cl", "left_aileron", a) == pytest.approx(-K(aero, "Cl", "right_aileron", a))
    assert K(aero, "Cn", "rudder", a) < 0            # TE left yaws nose left
    assert K(aero, "Cn", "beta", a) > 0              # weathercock stability
    assert K(aero, "Cl", "beta", a) < 0              # dihedral effect
    assert K(aero, "Cm", "qhat", a) < 0 and K(aero, "Cl", "phat", a) < 0 and K(aero, "Cn", "rhat", a) < 0


def test_outlier_is_dropped(faser_data):
    """At J = 0.389 the alpha = -3 deg elevator row is the known outlier (dCL about 4.35): it is left out."""
    import copy
    data = copy.copy(faser_data)
    data.aero_reduction = dict(faser_data.aero_reduction, reference_advance_ratio=0.389)
    aero = build_aero_model(data)
    alphas, _ = aero.samples[("CZ", "elevator")]
    assert -3 * DEG not in list(np.round(alphas, 12))
    assert abs(K(aero, "CZ", "elevator", -3 * DEG)) < 1.0
    data.aero_reduction = dict(data.aero_reduction, dC3_ele_outliers=[])
    polluted = build_aero_model(data)
    assert abs(K(polluted, "CZ", "elevator", -3 * DEG)) > 2.0   # what the outlier would have done


def test_fit_is_C1(aero):
    """Continuous value and first derivative across every breakpoint inside the envelope."""
    for bp in aero.spline.breakpoints[1:-1]:
        lo, hi = bp - 1e-9, bp + 1e-9
        assert np.allclose(aero.matrix(lo), aero.matrix(hi), atol=1e-7)
        assert np.allclose(aero.matrix_derivative(lo), aero.matrix_derivative(hi), atol=1e-5)


def test_no_overshoot_between_samples(aero):
    """Shape preservation: between two samples of an entry the fit stays within their range."""
    for (row, col), (a_s, v_s) in aero.samples.items():
        for a0, a1, v0, v1 in zip(a_s[:-1], a_s[1:], v_s[:-1], v_s[1:]):
            mid = np.linspace(a0, a1, 7)[1:-1]
            vals = np.array([K(aero, row, col, a) for a in mid])
            assert np.all(vals >= min(v0, v1) - 1e-12) and np.all(vals <= max(v0, v1) + 1e-12), (row, col)


def test_complex_step_of_coefficients(aero):
    a, h = 4 * DEG, 1e-30
    cs = aero.matrix(a + h * 1j).imag / h
    assert np.allclose(cs, aero.matrix_derivative(a), rtol=1e-12, atol=1e-14)


def test_beta_slope_is_least_squares_through_origin_over_five_degrees(aero, faser_data):
    t = faser_data.tables["C6_bas"]
    data = np.array(t["data"])
    beta = np.array(t["beta"])
    sel = np.abs(beta) <= 5.0
    ia = t["alpha"].index(7.0)
    b = beta[sel] * DEG
    for k, row in ((1, "CY"), (3, "Cl"), (5, "Cn")):
        expected = np.linalg.lstsq(b[:, None], data[ia, sel, k], rcond=None)[0][0]
        assert K(aero, row, "beta", 7 * DEG) == pytest.approx(expected, rel=1e-12)


def test_coefficients_equal_the_matrix_times_the_regressor(aero):
    """AeroModel.coefficients (one product per interval, Horner in alpha) against matrix(alpha) @ z at
    random alphas (inside and beyond the table, on breakpoints) and regressors, real and complex."""
    rng = np.random.default_rng(11)
    bp = np.asarray(aero.spline.breakpoints)
    alphas = np.concatenate([rng.uniform(bp[0] - 0.1, bp[-1] + 0.1, 300), bp])
    for a in alphas:
        z = np.concatenate(([1.0], rng.normal(scale=0.3, size=10)))
        want = aero.matrix(a) @ z
        got = np.array(aero.coefficients(float(a), list(z)))
        assert np.allclose(got, want, rtol=1e-13, atol=1e-14 * np.abs(aero.matrix(a)).sum(axis=1).max())
    a, hstep = 0.05, 1e-30
    z = [1.0, 0.02, 0.01, -0.03, 0.0, -0.05, 0.01, -0.01, 0.0, 0.0, 0.02]
    got = aero.coefficients(complex(a, hstep), z)
    slope = np.array([c.imag for c in got]) / hstep
    fd = (aero.matrix(a + 1e-7) @ z - aero.matrix(a - 1e-7) @ z) / 2e-7
    assert np.allclose(slope, fd, rtol=1e-6, atol=1e-8)
