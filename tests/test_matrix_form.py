"""Matrix forms of the equations of motion (models.matrix_form, Shin Eqs. 42-44, 51-81)
against the direct 6-DOF model (models.rigid_body).

Relative error measure used throughout (``rel_err``): per component c of the
derivative, max over the sampled states |form - direct| divided by
max(max over the states |direct|, 1e-300).
"""
import dataclasses
import math

import numpy as np
import pytest

from models import matrix_form as mf
from models.atmosphere import G0, density
from models.rigid_body import RigidBodyModel

DEG = math.pi / 180.0
TOL = 1e-10
N_STATES = 2000
# Regressor columns of K (models.aero.REGRESSORS).
ONE, BETA, PHAT, QHAT, RHAT, DE, DRA, DLA, DRF, DLF, DR = range(11)
CX, CY, CZ, CL, CM, CN = range(6)
ROWS_LAT = [2, 3, 5, 6]      # beta, p, r, phi in the 12-state vector
ROWS_LON = [0, 1, 4, 7]      # V, alpha, q, theta


def rel_err(form, direct):
    """Per-component relative error, see the module docstring; shape (ncomponents,)."""
    form, direct = np.atleast_2d(form), np.atleast_2d(direct)
    scale = np.maximum(np.abs(direct).max(axis=0), 1e-300)
    return np.abs(form - direct).max(axis=0) / scale


def random_states(rng, n, theta_deg=45.0, phi_deg=60.0):
    """States (n, 12) and inputs (n, 7) inside the envelope of the brief."""
    x = np.zeros((n, 12))
    x[:, 0] = rng.uniform(15, 61, n)
    x[:, 1] = rng.uniform(-3, 12, n) * DEG
    x[:, 2] = rng.uniform(-10, 10, n) * DEG
    x[:, 3:6] = rng.uniform(-1, 1, (n, 3))
    x[:, 6] = rng.uniform(-phi_deg, phi_deg, n) * DEG
    x[:, 7] = rng.uniform(-theta_deg, theta_deg, n) * DEG
    x[:, 8] = rng.uniform(-math.pi, math.pi, n)
    x[:, 9] = rng.uniform(0, 3000, n)
    u = np.zeros((n, 7))
    u[:, 0] = rng.uniform(0, 40, n)
    u[:, 1:] = rng.uniform(-25, 25, (n, 6)) * DEG
    return x, u


def direct(model, x, u):
    return np.array([model.derivatives(xi, ui) for xi, ui in zip(x, u)])


def apply(A, x, B=None, u=None, h=None):
    out = np.einsum("nij,nj->ni", A, x)
    if B is not None:
        out = out + np.einsum("nij,nj->ni", B, u)
    if h is not None:
        out = out + h
    return out


def full_form(model, x, u, **kw):
    xs = mf.xst_from_state(x)
    A, B, h = mf.full_matrices(model, xs, x[:, 9], **kw)
    return apply(A, xs, B, u, h)


class PolyAero:
    """A dense synthetic K(alpha) = K0 + K1 alpha + K2 alpha^2: every entry nonzero."""

    def __init__(self, rng, scale=0.3):
        self.K = rng.normal(0.0, scale, (3, 6, 11))

    def matrix(self, alpha):
        return self.K[0] + self.K[1] * alpha + self.K[2] * alpha * alpha


@pytest.fixture(scope="module")
def generic(faser_data):
    """Dense aerodynamics and an inertia matrix with Jxy, Jyz != 0."""
    rng = np.random.default_rng(7)
    J = np.array([[0.9, -0.05, -0.2], [-0.05, 1.0, -0.03], [-0.2, -0.03, 1.7]])
    return RigidBodyModel(dataclasses.replace(faser_data, inertia=J), aero=PolyAero(rng))


# ----------------------------------------------------------------------------
# Helpers of the form
# ----------------------------------------------------------------------------
def test_S1_C1_limits_and_stability():
    assert mf.S1(0.0) == 1.0 and mf.C1(0.0) == 0.0
    x = np.array([1e-12, 1e-8, 1e-6, 1e-4, 1e-2])
    for xi in np.concatenate([x, -x]):
        s1 = 1 - xi ** 2 / 6 + xi ** 4 / 120
        c1 = -xi / 2 + xi ** 3 / 24 - xi ** 5 / 720
        assert abs(mf.S1(xi) - s1) <= 1e-15 * abs(s1)
        assert abs(mf.C1(xi) - c1) <= 2e-15 * abs(c1)
    # The naive quotient loses digits to cancellation; the closed form does not.
    xi = 1e-6
    naive = (math.cos(xi) - 1) / xi
    assert abs(naive - (-xi / 2)) / (xi / 2) > 1e-6
    z = np.linspace(-3, 3, 601)
    z = z[z != 0]
    assert np.allclose(mf.S1(z), np.sin(z) / z, rtol=1e-14, atol=0)
    assert np.allclose(mf.C1(z), (np.cos(z) - 1) / z, rtol=1e-12, atol=1e-15)


def test_input_conversions_round_trip():
    rng = np.random.default_rng(3)
    u = rng.normal(size=(50, 7))
    U_lon, U_lat = mf.lon_inputs(u), mf.lat_inputs(u)
    assert np.allclose(mf.inputs_from_lon_lat(U_lon, U_lat), u, atol=1e-15)
    assert np.allclose(U_lon[:, 2], 0.5 * (u[:, 2] + u[:, 3]))
    assert np.allclose(U_lat[:, 0], 0.5 * (u[:, 3] - u[:, 2]))
    assert np.allclose(U_lat[:, 1], 0.5 * (u[:, 5] - u[:, 4]))


def test_bad_options_raise(faser):
    xs = np.array([30, 0.05, 0, 0, 0, 0, 0.05, 0])
    with pytest.raises(ValueError, match="trig"):
        mf.full_matrices(faser, xs, 100.0, trig="taylor")
    with pytest.raises(ValueError, match="gravity"):
        mf.longitudinal_matrices(faser, 30, 0.05, 0.05, 0.0, 100.0, gravity="linear")
    with pytest.raises(ValueError, match="coefficients"):
        mf.full_matrices(faser, xs, 100.0, trig="polynomial", coefficients={"c1": 1})


# ----------------------------------------------------------------------------
# Full form (Eqs. 42, 69-74)
# ----------------------------------------------------------------------------
def test_full_form_equals_direct_model(faser):
    rng = np.random.default_rng(20260101)
    x, u = random_states(rng, N_STATES)
    f = direct(faser, x, u)[:, list(mf.XST_FROM_STATE)]
    err = rel_err(full_form(faser, x, u), f)
    assert err.max() <= TOL, err


def test_full_form_single_state_shapes(faser):
    rng = np.random.default_rng(5)
    x, u = random_states(rng, 3)
    A, B, h = mf.full_matrices(faser, mf.xst_from_state(x[0]), x[0, 9])
    assert A.shape == (8, 8) and B.shape == (8, 7) and h.shape == (8,)
    Ab, Bb, hb = mf.full_matrices(faser, mf.xst_from_state(x), x[:, 9])
    assert Ab.shape == (3, 8, 8)
    assert np.array_equal(Ab[0], A) and np.array_equal(Bb[0], B) and np.array_equal(hb[0], h)
    f = A @ mf.xst_from_state(x[0]) + B @ u[0] + h
    assert rel_err(f, mf.xst_derivative(faser, x[0], u[0])).max() <= TOL


def test_full_form_exact_for_generic_aero_and_inertia(generic):
    """All 66 entries of K and a full J are used: exact beyond the FASER zero pattern."""
    rng = np.random.default_rng(11)
    x, u = random_states(rng, 500)
    f = direct(generic, x, u)[:, list(mf.XST_FROM_STATE)]
    err = rel_err(full_form(generic, x, u), f)
    assert err.max() <= TOL, err


def test_full_form_structure(faser):
    """Eq. 69: B and h depend on (V, alpha, beta, altitude) only; A_g holds theta, phi."""
    rng = np.random.default_rng(13)
    x, _ = random_states(rng, 200)
    xs = mf.xst_from_state(x)
    A, B, h = mf.full_matrices(faser, xs, x[:, 9])
    xs2 = xs.copy()
    xs2[:, 3:] = rng.uniform(-1, 1, (200, 5))
    A2, B2, h2 = mf.full_matrices(faser, xs2, x[:, 9])
    assert np.array_equal(B, B2) and np.array_equal(h, h2)
    assert np.all(A[:, :, 0:2] == 0) and np.all(A[:, 3:, 6:] == 0)
    # gravity_vector == A_g [theta, phi] + g0 (the exact partition), and g0 is Eq. 58's constant.
    V, a, b, th, ph = xs[:, 0], xs[:, 1], xs[:, 2], xs[:, 6], xs[:, 7]
    Ag, g0 = mf.gravity_block(V, a, b, th, ph)
    G = mf.gravity_vector(V, a, b, th, ph)
    assert rel_err(np.einsum("nij,nj->ni", Ag, xs[:, 6:]) + g0, G).max() <= 1e-14
    assert np.allclose(g0, G0 * np.c_[np.sin(a) * np.cos(b), np.cos(a) / (V * np.cos(b)),
                                       -np.sin(a) * np.sin(b) / V], rtol=1e-15, atol=0)
    # At theta = phi = 0 the columns are the partial derivatives of G.
    Ag0, _ = mf.gravity_block(V, a, b, 0.0, 0.0)
    dth = G0 * np.c_[-np.cos(a) * np.cos(b), np.sin(a) / (V * np.cos(b)), np.cos(a) * np.sin(b) / V]
    dph = G0 * np.c_[np.sin(b), 0 * a, np.cos(b) / V]
    assert np.allclose(Ag0[:, :, 0], dth, rtol=1e-14, atol=1e-16)
    assert np.allclose(Ag0[:, :, 1], dph, rtol=1e-14, atol=1e-16)
    # No 0/0 near the origin.
    Ag_tiny, _ = mf.gravity_block(V, a, b, 1e-13, -1e-13)
    assert np.all(np.isfinite(Ag_tiny)) and np.allclose(Ag_tiny, Ag0, rtol=1e-11, atol=1e-12)


def _K(model, alpha):
    return model.aero.matrix(alpha)


def printed_appendix_a(model, V, a, b, p, q, r, h):
    """Eqs. 52-57 (aerodynamic part of Eq. 57 + Eq. 58 constant), 66-68 as printed.

    Eq. 55 is transcribed with its misprint (C_Y_dra in the dla column), which
    is invisible here because FASER has no aileron side force.
    """
    K = _K(model, a)
    m, S, span, c = model.mass, model.S, model.b, model.cbar
    qS = 0.5 * density(h) * V * V * S
    Ca, Sa, Cb, Sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    X, Y, Z, Lr, Mr, Nr = (K[i] for i in range(6))
    Af = np.array([
        [0, 0, qS * Sb * Y[BETA] / m, qS * span * Sb * Y[PHAT] / (2 * m * V),
         qS * c * Cb / (2 * m * V) * (X[QHAT] * Ca + Z[QHAT] * Sa), qS * span * Sb * Y[RHAT] / (2 * m * V)],
        [0, 0, 0, -Ca * Sb / Cb, 1 + qS * c / (2 * m * V ** 2 * Cb) * (Z[QHAT] * Ca - X[QHAT] * Sa), -Sa * Sb / Cb],
        [0, 0, qS * Cb * Y[BETA] / (m * V), Sa + qS * span * Cb / (2 * m * V ** 2) * Y[PHAT],
         -qS * Sb * c / (2 * m * V ** 2) * (X[QHAT] * Ca + Z[QHAT] * Sa),
         -Ca + qS * span * Cb / (2 * m * V ** 2) * Y[RHAT]]])
    Bf1 = np.array([
        [Ca * Cb / m, qS * Cb / m * (X[DE] * Ca + Z[DE] * Sa)],
        [-Sa / (m * V * Cb), qS / (m * V * Cb) * (Z[DE] * Ca - X[DE] * Sa)],
        [-Ca * Sb / (m * V), -qS * Sb / (m * V) * (X[DE] * Ca + Z[DE] * Sa)]])

    def col(k, y_first_row):
        return [Cb * V * (X[k] * Ca + Z[k] * Sa) + Sb * V * y_first_row,
                (Z[k] * Ca - X[k] * Sa) / Cb,
                Cb * Y[k] - Ca * Sb * X[k] - Sb * Sa * Z[k]]
    Bf2 = qS / (m * V) * np.array([col(DRA, Y[DRA]), col(DLA, Y[DRA])]).T        # Eq. 55 as printed
    Bf3 = qS / (m * V) * np.array([col(DRF, Y[DRF]), col(DLF, Y[DLF]),
                                   [Sb * V * Y[DR], 0.0, Y[DR] * Cb]]).T
    Bf = np.hstack([Bf1, Bf2, Bf3])
    hf = np.array([qS * Cb / m * (X[ONE] * Ca + Z[ONE] * Sa),
                   qS / (m * V * Cb) * (Z[ONE] * Ca - X[ONE] * Sa),
                   -qS * Sb / (m * V) * (X[ONE] * Ca + Z[ONE] * Sa)]) \
        + G0 * np.array([Sa * Cb, Ca / (V * Cb), -Sa * Sb / V])                     # Eq. 58 constant
    J = model.J
    Jxx, Jyy, Jzz, Jxy, Jzx, Jyz = J[0, 0], J[1, 1], J[2, 2], -J[0, 1], -J[0, 2], -J[1, 2]
    k = qS * span ** 2 / (2 * V)
    Am = np.array([
        [0, 0, qS * span * Lr[BETA], k * Lr[PHAT] + Jzx * q - Jxy * r, Jyz * q - Jzz * r,
         k * Lr[RHAT] + Jyy * q - Jyz * r],
        [0, 0, 0, Jzz * r - Jzx * p, qS * c ** 2 / (2 * V) * Mr[QHAT] + Jxy * r - Jyz * p, Jzx * r - Jxx * p],
        [0, 0, qS * span * Nr[BETA], k * Nr[PHAT] + Jxy * p - Jyy * q, Jxx * p - Jxy * q,
         k * Nr[RHAT] + Jyz * p - Jzx * q]])
    Bm = qS * np.diag([span, c, span]) @ np.array([
        [0, 0, Lr[DRA], Lr[DLA], Lr[DRF], Lr[DLF], Lr[DR]],
        [0, Mr[DE], Mr[DRA], Mr[DLA], Mr[DRF], Mr[DLF], Mr[DR]],
        [0, 0, Nr[DRA], Nr[DLA], Nr[DRF], Nr[DLF], Nr[DR]]])
    hm = np.array([0, qS * c * Mr[ONE], 0])
    return Af, Bf, hf, Am, Bm, hm


def test_faser_aero_has_the_zero_pattern_the_paper_assumes(faser):
    """Entries absent from Eqs. 36-41 / 52-68 are zero in the FASER K."""
    nonzero = {CX: {ONE, QHAT, DE, DRA, DLA, DRF, DLF}, CZ: {ONE, QHAT, DE, DRA, DLA, DRF, DLF},
               CM: {ONE, QHAT, DE, DRA, DLA, DRF, DLF}, CY: {BETA, PHAT, RHAT, DR, DRA, DLA, DRF, DLF},
               CL: {BETA, PHAT, RHAT, DR, DRA, DLA, DRF, DLF}, CN: {BETA, PHAT, RHAT, DR, DRA, DLA, DRF, DLF}}
    for a in np.linspace(-3, 12, 31) * DEG:
        K = _K(faser, a)
        for row, cols in nonzero.items():
            for j in set(range(11)) - cols:
                assert K[row, j] == 0.0, (row, j, a)


def test_blocks_equal_printed_appendix_a_for_faser(faser):
    rng = np.random.default_rng(17)
    x, _ = random_states(rng, 100)
    for xi in x:
        V, a, b, p, q, r, phi, th = xi[:8]
        h = xi[9]
        Af, Bf, hf = mf.force_blocks(faser, V, a, b, h)
        Am, Bm, hm = mf.moment_blocks(faser, V, a, p, q, r, h)
        P = printed_appendix_a(faser, V, a, b, p, q, r, h)
        for mine, printed in zip((Af, Bf, hf, Am, Bm, hm), P):
            assert np.allclose(mine, printed, rtol=1e-12, atol=1e-12 * np.abs(printed).max())
        Atp = mf.kinematic_block(th, phi)
        assert np.allclose(Atp, [[0, 0, 0, 0, math.cos(phi), -math.sin(phi)],
                                 [0, 0, 0, 1, math.sin(phi) * math.tan(th), math.cos(phi) * math.tan(th)]],
                           rtol=1e-15, atol=0)


def test_eq55_misprint_CY_dra_in_left_aileron_column(generic):
    """Eq. 55, B_f2[0, 1] prints S_beta V C_Y_dra; the direct model needs C_Y_dla."""
    V, a, b, h = 30.0, 6 * DEG, 8 * DEG, 500.0
    x = np.array([V, a, b, 0.1, -0.2, 0.3, 0.2, 0.1, 0, h, 0, 0])
    u = np.array([10, 0.05, 0.02, -0.03, 0.01, 0.04, -0.02])
    e = np.zeros(7)
    e[3] = 0.1
    slope = (generic.derivatives(x, u + e)[0] - generic.derivatives(x, u)[0]) / 0.1   # exact: affine in dla
    _, Bf, _ = mf.force_blocks(generic, V, a, b, h)
    printed = printed_appendix_a(generic, V, a, b, 0.1, -0.2, 0.3, h)[1][0, 3]
    assert abs(Bf[0, 3] - slope) <= 1e-9 * abs(slope)
    K = _K(generic, a)
    qS = 0.5 * density(h) * V * V * generic.S
    assert abs(printed - slope) == pytest.approx(abs(qS / generic.mass * math.sin(b) * (K[CY, DLA] - K[CY, DRA])),
                                                 rel=1e-6)
    assert abs(printed - slope) > 1e-3 * abs(slope)


# ----------------------------------------------------------------------------
# Polynomial trigonometry (Eqs. 58-64)
# ----------------------------------------------------------------------------
def test_polynomial_trig_error_within_taylor_bound(faser):
    rng = np.random.default_rng(23)
    x, u = random_states(rng, N_STATES, theta_deg=20, phi_deg=20)
    exact = full_form(faser, x, u)
    poly = full_form(faser, x, u, trig="polynomial")
    err = np.abs(poly - exact)
    assert np.all(err[:, 3:] <= 1e-12 * np.abs(exact[:, 3:]).max(axis=0))   # p q r theta phi untouched
    xs = mf.xst_from_state(x)
    bound = mf.polynomial_gravity_error_bound(xs[:, 0], xs[:, 1], xs[:, 2], xs[:, 6], xs[:, 7])
    slack = 1e-13 * np.abs(exact[:, :3]).max(axis=0)
    assert np.all(err[:, :3] <= bound + slack)
    # Small in absolute terms: below 1e-5 m/s^2 and 3e-6 rad/s for |theta|, |phi| <= 20 deg.
    assert err[:, 0].max() < 1e-5 and err[:, 1:3].max() < 3e-6
    assert err[:, :3].max() > 0      # and it is an approximation


def test_polynomial_trig_error_grows_with_angle():
    V, a, b = 30.0, 5 * DEG, 8 * DEG
    angles = np.arange(5, 65, 5) * DEG
    errs = []
    for s in angles:
        Ag, g0 = mf.gravity_block(V, a, b, s, s, trig="polynomial")
        errs.append(np.abs(Ag @ [s, s] + g0 - mf.gravity_vector(V, a, b, s, s)))
        assert np.all(errs[-1] <= mf.polynomial_gravity_error_bound(V, a, b, s, s) * (1 + 1e-9))
    errs = np.array(errs)
    assert np.all(np.diff(errs, axis=0) > 0)
    i20, i40 = list(np.round(angles / DEG)).index(20), list(np.round(angles / DEG)).index(40)
    assert np.all(errs[i40] > 32 * errs[i20])           # O(angle^6) growth (2^6 = 64)


def test_polynomial_option_matches_eqs_59_64_to_truncation_order():
    """Eqs. 59-64 (corrected) = polynomial structure truncated at degree 4: differ by O(s^5)."""
    a, b = 5 * DEG, 8 * DEG
    diffs = []
    for s in (0.1, 0.05):
        k = np.array([G0, G0 / (30 * math.cos(b)), G0 / 30])[:, None]
        Ag, _ = mf.gravity_block(30.0, a, b, s, s)
        corrected = mf.paper_gravity_coefficients(a, b, s, s, as_printed=False)
        diffs.append(np.abs(corrected - Ag / k).max())
    assert diffs[0] < 1e-6 and diffs[0] / diffs[1] > 24       # ~2^5


def test_eq60_misses_a3_phi4():
    """With theta = alpha = 0, g_v_phi = S1(phi) S_b exactly; Eq. 60 as printed is off by ~phi^4/120."""
    b = 8 * DEG
    for ph in (0.05, 0.1, 0.2):
        exact = math.sin(ph) / ph * math.sin(b)
        printed = mf.paper_gravity_coefficients(0.0, b, 0.0, ph)[0, 1]
        corrected = mf.paper_gravity_coefficients(0.0, b, 0.0, ph, as_printed=False)[0, 1]
        assert abs(corrected - exact) <= ph ** 6 / 5040 * math.sin(b) * 1.01 + 1e-16
        assert abs(printed - exact) == pytest.approx(ph ** 4 / 120 * math.sin(b), rel=0.01)
        # Eq. 64 does have the term: its phi column agrees with the exact one to O(phi^6).
        g_bp = mf.paper_gravity_coefficients(0.0, b, 0.0, ph)[2, 1]
        assert abs(g_bp - math.sin(ph) / ph * math.cos(b)) <= ph ** 6 / 5040 * 1.01


def test_eq63_follows_the_eq35_misprint():
    """Eq. 63's first term is the divided difference of the misprinted cos(theta) term of Eq. 57."""
    a, b = 6 * DEG, 8 * DEG
    for th in (0.05, 0.2, 0.5):
        printed = mf.paper_gravity_coefficients(a, b, th, 0.0)[2, 0]
        corrected = mf.paper_gravity_coefficients(a, b, th, 0.0, as_printed=False)[2, 0]
        # Divided difference of the corrected G3 (sin(theta)) and of the misprinted one (cos(theta)).
        G3 = lambda t: math.sin(t) * math.cos(a) * math.sin(b) - math.cos(t) * math.sin(a) * math.sin(b)
        G3_misprint = lambda t: math.cos(t) * math.cos(a) * math.sin(b) - math.cos(t) * math.sin(a) * math.sin(b)
        dd = (G3(th) - G3(0)) / th
        dd_misprint = (G3_misprint(th) - G3_misprint(0)) / th
        assert abs(corrected - dd) < th ** 4 / 100
        assert abs(printed - dd_misprint) < th ** 4 / 100
        assert abs(printed - dd) > 0.5 * math.cos(a) * math.sin(b)          # O(1) wrong
        # Eq. 58's constant -S_a S_b matches G3(0) of the corrected form, not of the misprint.
        assert G3(0) == pytest.approx(-math.sin(a) * math.sin(b))
        assert G3_misprint(0) != pytest.approx(-math.sin(a) * math.sin(b))


# ----------------------------------------------------------------------------
# Longitudinal form (Eqs. 43, 75-77)
# ----------------------------------------------------------------------------
def longitudinal_states(rng, n, rudder=False, antisymmetric=False):
    x, u = random_states(rng, n)
    x[:, [2, 3, 5, 6]] = 0.0                          # beta = p = r = phi = 0
    if not antisymmetric:
        u[:, 3] = u[:, 2]                               # symmetric ailerons
        u[:, 5] = u[:, 4]                               # symmetric flaps
    if not rudder:
        u[:, 6] = 0.0
    theta0 = rng.uniform(-45, 45, n) * DEG
    return x, u, theta0


def lon_form(model, x, u, theta0, gravity="exact"):
    A, B, h = mf.longitudinal_matrices(model, x[:, 0], x[:, 1], x[:, 7], theta0, x[:, 9], gravity=gravity)
    X = mf.longitudinal_state(x[:, 0], x[:, 1], x[:, 4], x[:, 7], theta0)
    return apply(A, X, B, mf.lon_inputs(u), h)


def test_longitudinal_exact_form_equals_direct_model(faser):
    rng = np.random.default_rng(29)
    x, u, theta0 = longitudinal_states(rng, N_STATES)
    f = direct(faser, x, u)[:, ROWS_LON]
    err = rel_err(lon_form(faser, x, u, theta0), f)
    assert err.max() <= TOL, err


def test_longitudinal_rows_ignore_lateral_inputs_for_faser(faser):
    """FASER's CX, CZ, Cm do not depend on rudder or antisymmetric surfaces, so with the lateral
    states zero the V, alpha, q, theta rows stay exact for any surface setting."""
    rng = np.random.default_rng(31)
    x, u, theta0 = longitudinal_states(rng, 500, rudder=True, antisymmetric=True)
    err = rel_err(lon_form(faser, x, u, theta0), direct(faser, x, u)[:, ROWS_LON])
    assert err.max() <= TOL, err


def test_longitudinal_equals_printed_eqs_76_77(faser):
    rng = np.random.default_rng(37)
    for _ in range(50):
        V, a, th0, h = rng.uniform(15, 61), rng.uniform(-3, 12) * DEG, rng.uniform(-45, 45) * DEG, 800.0
        K = _K(faser, a)
        m, S, c, Jyy = faser.mass, faser.S, faser.cbar, faser.J[1, 1]
        qS = 0.5 * density(h) * V * V * S
        Ca, Sa, g = math.cos(a), math.sin(a), G0
        X, Z, M = K[CX], K[CZ], K[CM]
        Xa, Za, Ma = X[DRA] + X[DLA], Z[DRA] + Z[DLA], M[DRA] + M[DLA]
        Xf, Zf, Mf = X[DRF] + X[DLF], Z[DRF] + Z[DLF], M[DRF] + M[DLF]
        A76 = np.array([
            [0, 0, qS * c / (2 * m * V) * (X[QHAT] * Ca + Z[QHAT] * Sa),
             g * (-Ca * math.cos(th0) - Sa * math.sin(th0))],
            [0, 0, 1 + qS * c / (2 * m * V ** 2) * (Z[QHAT] * Ca - X[QHAT] * Sa),
             g * (Sa * math.cos(th0) - Ca * math.sin(th0)) / V],
            [0, 0, qS * c ** 2 / (2 * V * Jyy) * M[QHAT], 0],
            [0, 0, 1, 0]])
        B77 = np.array([
            [Ca / m, qS / m * (X[DE] * Ca + Z[DE] * Sa), qS / m * (Xa * Ca + Za * Sa), qS / m * (Xf * Ca + Zf * Sa)],
            [-Sa / (m * V), qS / (m * V) * (Z[DE] * Ca - X[DE] * Sa), qS / (m * V) * (Za * Ca - Xa * Sa),
             qS / (m * V) * (Zf * Ca - Xf * Sa)],
            [0, qS * c / Jyy * M[DE], qS * c / Jyy * Ma, qS * c / Jyy * Mf],
            [0, 0, 0, 0]])
        h77 = np.array([
            qS / m * (X[ONE] * Ca + Z[ONE] * Sa) + g * (-Ca * math.sin(th0) + Sa * math.cos(th0)),
            qS / (m * V) * (Z[ONE] * Ca - X[ONE] * Sa) + g * (Sa * math.sin(th0) + Ca * math.cos(th0)) / V,
            qS * c / Jyy * M[ONE], 0])
        for gravity, th in (("paper", rng.uniform(-45, 45) * DEG), ("exact", th0)):
            A, B, hh = mf.longitudinal_matrices(faser, V, a, th, th0, h, gravity=gravity)
            assert np.allclose(A, A76, rtol=1e-13, atol=1e-13)
            assert np.allclose(B, B77, rtol=1e-13, atol=1e-13)
            assert np.allclose(hh, h77, rtol=1e-13, atol=1e-13)


def test_longitudinal_paper_gravity_agrees_only_at_theta0(faser):
    rng = np.random.default_rng(41)
    x, u, theta0 = longitudinal_states(rng, 500)
    f = direct(faser, x, u)[:, ROWS_LON]
    # theta = theta0: both options coincide and are exact.
    x0 = x.copy()
    x0[:, 7] = theta0
    f0 = direct(faser, x0, u)[:, ROWS_LON]
    exact0, paper0 = lon_form(faser, x0, u, theta0), lon_form(faser, x0, u, theta0, "paper")
    assert rel_err(paper0, exact0).max() <= 1e-14
    assert rel_err(paper0, f0).max() <= TOL
    # Elsewhere Eq. 76 is first order: error = g * (second-order remainder), nonzero.
    paper = lon_form(faser, x, u, theta0, "paper")
    D = x[:, 7] - theta0
    err = paper - f
    assert rel_err(lon_form(faser, x, u, theta0), f).max() <= TOL
    assert np.all(np.abs(err[:, 0]) <= G0 * D ** 2 / 2 * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(err[:, 1]) <= G0 * D ** 2 / (2 * x[:, 0]) * (1 + 1e-9) + 1e-12)
    assert np.all(err[:, 2:] == pytest.approx(0, abs=1e-12))
    a0 = x[:, 1] - theta0
    expected = G0 * (np.sin(x[:, 1] - x[:, 7]) - np.sin(a0) + np.cos(a0) * D)   # V row, exact minus Taylor
    assert np.allclose(-err[:, 0], expected, rtol=1e-8, atol=1e-12)
    # |(V-row error) + i V (alpha-row error)| = g |exp(-i D) - 1 + i D| >= g D^2/2 (1 - |D|/3): never zero.
    combined = np.hypot(err[:, 0], x[:, 0] * err[:, 1])
    assert np.all(combined >= G0 * D ** 2 / 2 * (1 - np.abs(D) / 3) * (1 - 1e-6))
    assert combined[np.abs(D) > 10 * DEG].min() > 0.1


# ----------------------------------------------------------------------------
# Lateral-directional form (Eqs. 44, 78-81)
# ----------------------------------------------------------------------------
def wings_level_trim(model, V, alpha, h, climb=True):
    """(theta, T, de) with Vdot = alphadot = qdot = 0 at beta = p = q = r = phi = 0, das = dfs = 0.

    Closed form for the affine aerodynamics: Cm = 0 gives de, Z = -m g cos(theta)
    gives theta (climb or dive branch), X = m g sin(theta) gives T. None if
    there is no such theta within +-80 deg.
    """
    K = _K(model, alpha)
    de = -K[CM, ONE] / K[CM, DE]
    qS = 0.5 * density(h) * V * V * model.S
    Z = qS * (K[CZ, ONE] + K[CZ, DE] * de)
    c = -Z / (model.mass * G0)
    if abs(c) >= 1 or math.acos(c) > 80 * DEG:
        return None
    theta = math.acos(c) if climb else -math.acos(c)
    T = model.mass * G0 * math.sin(theta) - qS * (K[CX, ONE] + K[CX, DE] * de)
    return theta, T, de


def lateral_samples(model, rng, n, q=0.0):
    """States with random lateral part and q; longitudinal part/inputs filled by the caller."""
    x, u = random_states(rng, n)
    x[:, 4] = q
    return x, u


def lat_form(model, x, u, with_offset=False):
    A, B = mf.lateral_matrices(model, x[:, 0], x[:, 1], x[:, 2], x[:, 7], x[:, 6], x[:, 9])
    f = apply(A, x[:, list(mf.XLAT_FROM_STATE)], B, mf.lat_inputs(u))
    if with_offset:
        f = f + mf.lateral_offset(model, x[:, 0], x[:, 1], x[:, 2], x[:, 7], mf.lon_inputs(u), x[:, 9])
    return f


def test_lateral_form_exact_at_wings_level_trim(faser):
    rng = np.random.default_rng(43)
    xs, us = [], []
    while len(xs) < 1000:
        x, u = lateral_samples(faser, rng, 1)
        x, u = x[0], u[0]
        trim = wings_level_trim(faser, x[0], x[1], x[9], climb=rng.uniform() < 0.5)
        if trim is None:
            continue
        x[7], T, de = trim
        u = mf.inputs_from_lon_lat([T, de, 0.0, 0.0], mf.lat_inputs(u))
        # Check the trim itself on the longitudinal rows (beta = p = r = phi = 0).
        xl = x.copy()
        xl[[2, 3, 5, 6]] = 0
        f = faser.derivatives(xl, mf.inputs_from_lon_lat([T, de, 0, 0], [0, 0, 0]))
        assert np.all(np.abs(f[[0, 1, 4]]) <= 1e-10 * np.array([G0, G0 / x[0], 10.0]))
        xs.append(x)
        us.append(u)
    x, u = np.array(xs), np.array(us)
    f = direct(faser, x, u)[:, ROWS_LAT]
    err = rel_err(lat_form(faser, x, u), f)
    assert err.max() <= TOL, err
    offset = mf.lateral_offset(faser, x[:, 0], x[:, 1], x[:, 2], x[:, 7], mf.lon_inputs(u), x[:, 9])
    assert np.abs(offset).max() <= 1e-12


def test_lateral_form_off_trim_beta_row_error_is_sin_beta_Vdot(faser):
    """Arbitrary longitudinal inputs and theta (q = 0): p, r, phi rows stay exact, the beta row
    is off by exactly -(sin(beta)/V) Vdot_lon; lateral_offset restores exactness."""
    rng = np.random.default_rng(47)
    x, u = lateral_samples(faser, rng, N_STATES)
    f = direct(faser, x, u)[:, ROWS_LAT]
    form = lat_form(faser, x, u)
    assert rel_err(form[:, 1:], f[:, 1:]).max() <= TOL
    # Vdot of the wings-level, beta = 0 state with the symmetric part of the inputs.
    xl = x.copy()
    xl[:, [2, 3, 5, 6]] = 0
    ul = mf.inputs_from_lon_lat(mf.lon_inputs(u), np.zeros((N_STATES, 3)))
    Vdot_lon = direct(faser, xl, ul)[:, 0]
    predicted = -np.sin(x[:, 2]) / x[:, 0] * Vdot_lon
    assert rel_err(form[:, 0] - f[:, 0], -predicted).max() <= 1e-9
    assert np.abs(form[:, 0] - f[:, 0]).max() > 1e-2 * np.abs(f[:, 0]).max()   # really not exact
    assert rel_err(lat_form(faser, x, u, with_offset=True), f).max() <= TOL


def test_lateral_beta_row_needs_only_the_airspeed_balance(faser):
    """Thrust set for Vdot_lon = 0 but elevator and theta random (alpha, pitch not trimmed): exact."""
    rng = np.random.default_rng(53)
    x, u = lateral_samples(faser, rng, 1000)
    U_lon = mf.lon_inputs(u)
    for i in range(len(x)):
        V, a, th, h = x[i, 0], x[i, 1], x[i, 7], x[i, 9]
        K = _K(faser, a)
        qS = 0.5 * density(h) * V * V * faser.S
        de, das, dfs = U_lon[i, 1:]
        CXr = K[CX, ONE] + K[CX, DE] * de + (K[CX, DRA] + K[CX, DLA]) * das + (K[CX, DRF] + K[CX, DLF]) * dfs
        CZr = K[CZ, ONE] + K[CZ, DE] * de + (K[CZ, DRA] + K[CZ, DLA]) * das + (K[CZ, DRF] + K[CZ, DLF]) * dfs
        U_lon[i, 0] = (-faser.mass * G0 * math.sin(a - th) - qS * (CXr * math.cos(a) + CZr * math.sin(a))) / math.cos(a)
    u = mf.inputs_from_lon_lat(U_lon, mf.lat_inputs(u))
    f = direct(faser, x, u)
    assert rel_err(lat_form(faser, x, u), f[:, ROWS_LAT]).max() <= TOL
    # ... while the longitudinal state is not in equilibrium.
    xl = x.copy()
    xl[:, [2, 3, 5, 6]] = 0
    fl = direct(faser, xl, mf.inputs_from_lon_lat(U_lon, np.zeros((len(x), 3))))
    assert np.abs(fl[:, 0]).max() <= 1e-10 * G0
    assert np.abs(fl[:, 1]).max() > 0.1 and np.abs(fl[:, 4]).max() > 1.0


def test_lateral_form_with_pitch_rate_is_not_exact(faser):
    """q != 0: phi row misses q sin(phi) tan(theta); p, r rows miss the gyroscopic terms."""
    rng = np.random.default_rng(59)
    x, u = lateral_samples(faser, rng, 500)
    x[:, 4] = rng.uniform(-1, 1, 500)
    f = direct(faser, x, u)[:, ROWS_LAT]
    form = lat_form(faser, x, u, with_offset=True)
    q, p, r, phi, th = x[:, 4], x[:, 3], x[:, 5], x[:, 6], x[:, 7]
    missing_phi = q * np.sin(phi) * np.tan(th)
    assert np.allclose(f[:, 3] - form[:, 3], missing_phi, rtol=1e-9, atol=1e-12)
    J = faser.J
    Jxx, Jyy, Jzz, Jxz = J[0, 0], J[1, 1], J[2, 2], -J[0, 2]
    gyro = np.c_[q * (Jxz * p + (Jyy - Jzz) * r), q * ((Jxx - Jyy) * p - Jxz * r)]
    Jsub = np.array([[Jxx, -Jxz], [-Jxz, Jzz]])
    assert np.allclose(f[:, 1:3] - form[:, 1:3], gyro @ np.linalg.inv(Jsub).T, rtol=1e-8, atol=1e-10)
    # The beta row misses the q column of the full A_force, -qS S_b cbar/(2 m V^2)
    # (CX_q C_a + CZ_q S_a) q. For FASER CX_q = CL_q sin(alpha), CZ_q = -CL_q cos(alpha)
    # (pure lift) at the spline breakpoints, so this is only the spline residual: small.
    Af, _, _ = mf.force_blocks(faser, x[:, 0], x[:, 1], x[:, 2], x[:, 9])
    missing_beta = Af[:, 2, 4] * q
    assert np.allclose(f[:, 0] - form[:, 0], missing_beta, rtol=1e-6, atol=1e-14)
    assert 0 < np.abs(missing_beta).max() < 1e-5


def test_lateral_rows_are_the_full_form_rows(faser):
    """At q = 0 (Jxy = Jyz = 0) A_lat, B_lat are sub-blocks of the full A, B (inputs mapped)."""
    rng = np.random.default_rng(61)
    x, _ = lateral_samples(faser, rng, 200)
    xs = mf.xst_from_state(x)
    A, B, _ = mf.full_matrices(faser, xs, x[:, 9])
    Al, Bl = mf.lateral_matrices(faser, x[:, 0], x[:, 1], x[:, 2], x[:, 7], x[:, 6], x[:, 9])
    rows, cols = [2, 3, 5, 7], [2, 3, 5, 7]           # beta p r phi in X_st
    sub = A[:, rows][:, :, cols]
    # phi row of A_lat: phi-dot = p + r cos(phi) tan(theta) (q = 0); same as the full A.
    assert np.allclose(Al, sub, rtol=1e-12, atol=1e-14)
    assert np.allclose(Bl, B[:, rows] @ mf.LAT_TO_INPUT, rtol=1e-12, atol=1e-14)


def test_lateral_equals_printed_eq80_except_rudder_entry(faser):
    rng = np.random.default_rng(67)
    for _ in range(50):
        V, a, b = rng.uniform(15, 61), rng.uniform(-3, 12) * DEG, rng.uniform(-10, 10) * DEG
        th, ph, h = rng.uniform(-45, 45) * DEG, rng.uniform(-60, 60) * DEG, 1200.0
        K = _K(faser, a)
        m, S, span = faser.mass, faser.S, faser.b
        qS = 0.5 * density(h) * V * V * S
        Ca, Sa, Cb, Sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
        J = faser.J
        Jsub_inv = np.linalg.inv(np.array([[J[0, 0], J[0, 2]], [J[2, 0], J[2, 2]]]))
        k = qS * span * span / (2 * V)
        Apr = Jsub_inv @ np.array([[qS * span * K[CL, BETA], k * K[CL, PHAT], k * K[CL, RHAT], 0],
                                   [qS * span * K[CN, BETA], k * K[CN, PHAT], k * K[CN, RHAT], 0]])
        aas = K[:, DLA] - K[:, DRA]
        fas = K[:, DLF] - K[:, DRF]
        Bbeta_printed = np.array([
            qS / (m * V) * (Cb * aas[CY] - Ca * Sb * aas[CX] - Sb * Sa * aas[CZ]),
            qS / (m * V) * (Cb * fas[CY] - Ca * Sb * fas[CX] - Sb * Sa * fas[CZ]),
            Cb * K[CY, DR]])                                  # Eq. 80 as printed
        Bpr = qS * span * Jsub_inv @ np.array([[aas[CL], fas[CL], K[CL, DR]], [aas[CN], fas[CN], K[CN, DR]]])
        Abeta = [qS * Cb * K[CY, BETA] / (m * V), Sa + qS * span * Cb / (2 * m * V * V) * K[CY, PHAT],
                 -Ca + qS * span * Cb / (2 * m * V * V) * K[CY, RHAT]]
        A, B = mf.lateral_matrices(faser, V, a, b, th, ph, h)
        assert np.allclose(A[0, :3], Abeta, rtol=1e-13, atol=1e-14)
        assert np.allclose(A[1:3], Apr, rtol=1e-13, atol=1e-14)
        assert np.allclose(A[3], [0, 1, math.cos(ph) * math.tan(th), 0], rtol=1e-15, atol=0)
        assert np.allclose(B[1:3], Bpr, rtol=1e-13, atol=1e-14) and np.all(B[3] == 0)
        assert np.allclose(B[0, :2], Bbeta_printed[:2], rtol=1e-13, atol=1e-14)
        # The printed rudder entry lacks qbar S/(m V): ours is that factor times the printed one.
        assert B[0, 2] == pytest.approx(qS / (m * V) * Bbeta_printed[2], rel=1e-13)


def test_printed_rudder_entry_breaks_the_beta_row(faser):
    rng = np.random.default_rng(71)
    xs, us = [], []
    while len(xs) < 200:
        x, u = lateral_samples(faser, rng, 1)
        x, u = x[0], u[0]
        trim = wings_level_trim(faser, x[0], x[1], x[9])
        if trim is None:
            continue
        x[7], T, de = trim
        xs.append(x)
        us.append(mf.inputs_from_lon_lat([T, de, 0, 0], mf.lat_inputs(u)))
    x, u = np.array(xs), np.array(us)
    f = direct(faser, x, u)[:, 2]
    A, B = mf.lateral_matrices(faser, x[:, 0], x[:, 1], x[:, 2], x[:, 7], x[:, 6], x[:, 9])
    Ul = mf.lat_inputs(u)
    ours = apply(A, x[:, list(mf.XLAT_FROM_STATE)], B, Ul)[:, 0]
    qS = 0.5 * np.array([density(h) for h in x[:, 9]]) * x[:, 0] ** 2 * faser.S
    printed = ours - B[:, 0, 2] * Ul[:, 2] * (1 - faser.mass * x[:, 0] / qS)
    assert rel_err(ours, f).max() <= TOL
    assert rel_err(printed, f).max() > 1e-2
