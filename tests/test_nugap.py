"""nu-gap metric and stability margin (design/nugap.py) against truths that do not come from it.

* Closed forms. For P1 = k/(s + a), P2 = k/(s + b) (a, b any real, so either
  may be unstable; a = 0 is an integrator) the chordal distance is
  kappa(w)^2 = k^2 (a - b)^2 / ((w^2 + a^2 + k^2)(w^2 + b^2 + k^2)), largest at
  w = 0, and with the normalised factors M = (s + a)/(s + c), N = k/(s + c),
  c = sqrt(a^2 + k^2), det(G2~ G1)(jw) is proportional to
  (k^2 + a b + w^2) + j w (b - a) over a positive real denominator, which
  winds around 0 only if k^2 + a b < 0. Hence
  delta_nu = k |a - b| / sqrt((a^2 + k^2)(b^2 + k^2)) if k^2 + a b > 0, else 1.
* Published values: MATLAB Robust Control Toolbox documentation, gapmetric
  (1/(s - 0.001) vs 1/(s + 0.001): nugap 0.0020) and ncfmargin
  (4/(s - 0.001) with K = 1: 0.7069, K = 10: 0.0995).
* An independent computation from the plants' own frequency responses: the
  maximum of kappa on a dense grid (refined by golden-section search) and
  the winding number of det(I + P2(jw)* P1(jw)) counted by phase unwrapping,
  with the plant form of the condition,
  wno det(I + P2~ P1) + eta(P2) - eta(P1) = 0 (eta: open right-half-plane
  poles; counter-clockwise winding; no imaginary-axis poles). It follows from
  det(G2~ G1) = det(M2~) det(I + P2~ P1) det(M1), whose windings are eta(P2),
  that of det(I + P2~ P1) and -eta(P1).
* Invariants: symmetry, [0, 1], zero for a system with itself, invariance
  under constant unitary input/output maps and under inversion, the maximum
  over diagonal blocks.
"""
import math

import control
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from design.numerics.nugap import (NuGapError, Realisation, chordal_distance, nugap, nugap_details,
                          stability_margin)


def first_order(k, a):
    return control.tf([k], [1.0, a])


def closed_form(k, a, b):
    if k * k + a * b <= 0:
        return 1.0
    return k * abs(a - b) / math.sqrt((a * a + k * k) * (b * b + k * k))


def freq(P, w):
    """P(jw) from the realisation for an array of frequencies, shape (len(w), p, m)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (P.A, P.B, P.C, P.D))
    w = np.atleast_1d(np.asarray(w, float))
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (len(w),) + D.shape)
    M = 1j * w[:, None, None] * np.eye(n) - A
    return C @ np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(w),) + B.shape)) + D


def kappa(X, Y):
    """Chordal distance for stacks of matrices (own implementation, not the module's)."""
    def inv_sqrt(R):
        w, V = np.linalg.eigh(R)
        return (V / np.sqrt(w)[..., None, :]) @ np.conj(np.swapaxes(V, -1, -2))
    H = lambda Z: np.conj(np.swapaxes(Z, -1, -2))
    p, m = X.shape[-2:]
    core = inv_sqrt(np.eye(p) + Y @ H(Y)) @ (Y - X) @ inv_sqrt(np.eye(m) + H(X) @ X)
    return np.linalg.svd(core, compute_uv=False)[..., 0]


def rhp_poles(P):
    return int(np.count_nonzero(np.linalg.eigvals(np.atleast_2d(P.A)).real > 0)) if P.nstates else 0


def random_system(rng, n, p, m, n_unstable=0, proper=False):
    """A minimal (generic) random system with n_unstable right-half-plane poles."""
    re = -rng.uniform(0.1, 3.0, n)
    re[:n_unstable] *= -1.0
    A = np.diag(re)
    # mix in a complex pair now and then
    if n >= 2 and rng.random() < 0.5:
        w = rng.uniform(0.5, 5.0)
        A[n - 2:, n - 2:] = [[re[n - 2], w], [-w, re[n - 2]]]
    T = rng.normal(size=(n, n)) + 2 * np.eye(n)
    A = T @ A @ np.linalg.inv(T)
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    D = rng.normal(size=(p, m)) * 0.5 if proper else np.zeros((p, m))
    return control.ss(A, B, C, D)


def grid_sup_kappa(P1, P2):
    """Independent sup_w kappa: dense log grid plus golden-section refinement of the best point."""
    ws = np.concatenate([[0.0], np.logspace(-4, 4, 4000)])
    vals = kappa(freq(P1, ws), freq(P2, ws))
    k = int(np.argmax(vals))
    lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, len(ws) - 1)]
    res = minimize_scalar(lambda w: -kappa(freq(P1, w), freq(P2, w))[0], bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-12})
    return max(vals.max(), -res.fun)


def plant_form_condition(P1, P2):
    """Winding-number condition from det(I + P2(jw)* P1(jw)) by phase unwrapping (no imaginary-axis poles)."""
    ws = np.concatenate([[0.0], np.logspace(-5, 6, 30000)])
    m = P1.ninputs
    X, Y = freq(P1, ws), freq(P2, ws)
    d = np.linalg.det(np.eye(m) + np.conj(np.swapaxes(Y, -1, -2)) @ X)
    if np.min(np.abs(d)) < 1e-9:
        return False
    phase = np.unwrap(np.angle(d))
    assert np.max(np.abs(np.diff(phase))) < 0.5, "grid too coarse for unwrapping"
    # real system: phase(-w) = -phase(w), so the winding over (-inf, inf) is 2 (phase(inf) - phase(0)) / 2 pi
    wno = (phase[-1] - phase[0]) / math.pi
    assert abs(wno - round(wno)) < 0.05
    return int(round(wno)) + rhp_poles(P2) - rhp_poles(P1) == 0


@pytest.mark.parametrize("k,a,b", [(1, 1, 2), (1, 0, 0.1), (1, 0.001, -0.001), (1, 1, -2), (1, 2, -0.3),
                                   (1, -1, -3), (50, 0.5, -0.5), (2, 3, -1), (1, -0.5, 0.0), (0.3, 1.0, -0.5)])
def test_first_order_closed_form(k, a, b):
    got = nugap(first_order(k, a), first_order(k, b))
    assert got == pytest.approx(closed_form(k, a, b), abs=1e-9)


def test_winding_condition_decides_where_the_chordal_distance_does_not():
    # sup kappa = 3 / sqrt(10) < 1, but 1 + a b < 0: the gap is 1.
    d = nugap_details(first_order(1, 1.0), first_order(1, -2.0))
    assert d["chordal_sup"] == pytest.approx(3 / math.sqrt(10), abs=1e-9)
    assert not d["condition_holds"] and d["gap"] == 1.0


def test_published_values():
    # MATLAB gapmetric documentation example: nugap = 0.0020.
    assert round(nugap(control.tf(1, [1, -0.001]), control.tf(1, [1, 0.001])), 4) == 0.0020
    # Vinnicombe's example: an integrator and a stable lag are close, 0.1 / sqrt(1.01).
    assert nugap(control.tf(1, [1, 0]), control.tf(1, [1, 0.1])) == pytest.approx(0.1 / math.sqrt(1.01), abs=1e-9)
    # MATLAB ncfmargin documentation: 0.7069 and 0.0995.
    p = control.tf(4, [1, -0.001])
    assert round(stability_margin(p, 1.0), 4) == 0.7069
    assert round(stability_margin(p, 10.0), 4) == 0.0995


def test_stability_margin_closed_form():
    # P = k/(s - a), static K: |H(jw)|^2 = (1 + |P|^2)(1 + K^2)/|1 + K P|^2; sup from its formula on a grid
    k, a = 4.0, 0.5
    for K in (0.5, 1.0, 3.0, 10.0):
        w = np.concatenate([[0.0], np.logspace(-4, 5, 20000)])
        P = k / (1j * w - a)
        H2 = (1 + abs(P) ** 2) * (1 + K * K) / abs(1 + K * P) ** 2
        assert stability_margin(control.tf(k, [1, -a]), K) == pytest.approx(1 / math.sqrt(H2.max()), rel=1e-6)
    # K = 0.1 leaves the pole at 4 K - 0.5 < 0 ... unstable loop: margin 0
    assert stability_margin(control.tf(k, [1, -a]), 0.1) == 0.0


def test_self_and_symmetry_and_range():
    rng = np.random.default_rng(1)
    for trial in range(12):
        p, m = (1, 1) if trial < 4 else (3, 2)
        P1 = random_system(rng, 4, p, m, n_unstable=trial % 3, proper=trial % 2 == 0)
        P2 = random_system(rng, 3, p, m, n_unstable=(trial + 1) % 3, proper=trial % 2 == 1)
        assert nugap(P1, P1) < 1e-9
        g12, g21 = nugap(P1, P2), nugap(P2, P1)
        assert 0.0 <= g12 <= 1.0
        assert g12 == pytest.approx(g21, abs=1e-8)


def test_against_independent_frequency_grid_and_winding_count():
    """The coprime-factor method against the plants' frequency responses (MIMO and unstable)."""
    rng = np.random.default_rng(7)
    outcomes = []
    for trial in range(14):
        p, m = [(1, 1), (2, 2), (3, 1)][trial % 3]
        P1 = random_system(rng, 3, p, m, n_unstable=trial % 2, proper=True)
        # a perturbation of P1 (so that many pairs are close) or an unrelated system
        if trial % 2 == 0:
            A = np.asarray(P1.A) + 0.3 * rng.normal(size=(3, 3))
            P2 = control.ss(A, P1.B, np.asarray(P1.C) * (1 + 0.2 * rng.normal()), P1.D)
        else:
            P2 = random_system(rng, 2, p, m, n_unstable=rng.integers(0, 3), proper=True)
        if np.any(np.abs(np.linalg.eigvals(np.asarray(P2.A)).real) < 1e-3):
            continue
        d = nugap_details(P1, P2)
        holds = plant_form_condition(P1, P2)
        assert d["condition_holds"] == holds
        assert d["chordal_sup"] == pytest.approx(grid_sup_kappa(P1, P2), abs=1e-7)
        outcomes.append(holds)
    assert any(outcomes) and not all(outcomes), "the examples should exercise both outcomes of the condition"


def test_mimo_invariances():
    rng = np.random.default_rng(3)
    P1 = random_system(rng, 4, 2, 2, n_unstable=1, proper=True)
    P2 = random_system(rng, 3, 2, 2, n_unstable=1, proper=True)
    base = nugap(P1, P2)
    U, _ = np.linalg.qr(rng.normal(size=(2, 2)))
    W, _ = np.linalg.qr(rng.normal(size=(2, 2)))
    rot = lambda P: control.ss(P.A, np.asarray(P.B) @ W, U @ np.asarray(P.C), U @ np.asarray(P.D) @ W)
    assert nugap(rot(P1), rot(P2)) == pytest.approx(base, abs=1e-8)

    def inverse(P):
        A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
        Di = np.linalg.inv(D)
        return control.ss(A - B @ Di @ C, B @ Di, -Di @ C, Di)
    assert nugap(inverse(P1), inverse(P2)) == pytest.approx(base, abs=1e-7)
    # diagonal blocks: the maximum of the blocks' gaps (both below 1)
    a = control.ss(first_order(1, 1.0)), control.ss(first_order(1, 2.0))
    b = control.ss(first_order(2, -1.0)), control.ss(first_order(2, -1.5))
    blk = lambda x, y: control.append(x, y)
    assert nugap(blk(a[0], b[0]), blk(a[1], b[1])) == pytest.approx(
        max(closed_form(1, 1.0, 2.0), closed_form(2, -1.0, -1.5)), abs=1e-9)


def test_static_gains_are_chordal_distance_on_the_sphere():
    assert nugap(np.array([[2.0]]), np.array([[0.5]])) == pytest.approx(1.5 / math.sqrt(5 * 1.25), abs=1e-12)
    assert nugap(np.array([[1.0]]), np.array([[-1.0]])) == 1.0       # det(1 + p2 p1) = 0


def test_integrator_pairs():
    assert nugap(control.tf(1, [1, 0]), control.tf(-1, [1, 0])) == pytest.approx(1.0, abs=1e-9)
    assert nugap(control.tf(1, [1, 0]), control.tf(1, [1, 0])) < 1e-12


def test_transfer_function_and_state_space_agree():
    P1, P2 = control.tf([1, 2], [1, 3, -1]), control.tf([2], [1, 1, 4])
    assert nugap(P1, P2) == pytest.approx(nugap(control.ss(P1), control.ss(P2)), abs=1e-10)
    S1, S2 = control.ss(P1), control.ss(P2)
    r = lambda S: Realisation(S.A, S.B, S.C, S.D)
    assert nugap(r(S1), r(S2)) == pytest.approx(nugap(S1, S2), abs=1e-12)


def test_printed_eq42_exponent_is_a_misprint():
    """Fujimori's Eq. (42) prints (I + X X*)^(+1/2) as the last factor; that is not bounded by 1."""
    printed = lambda x, y: abs(y - x) * math.sqrt(1 + x * x) / math.sqrt(1 + y * y)
    assert printed(10.0, 0.0) > 1.0                                   # 100.5: contradicts delta_nu in [0, 1]
    assert chordal_distance([[10.0]], [[0.0]]) == pytest.approx(10 / math.sqrt(101))
    rng = np.random.default_rng(0)
    for _ in range(50):
        X = rng.normal(size=(3, 2)) * 10 + 1j * rng.normal(size=(3, 2))
        Y = rng.normal(size=(3, 2)) * 10
        assert chordal_distance(X, Y) <= 1.0 + 1e-12


def test_robust_stability_theorem_holds_on_examples():
    """Vinnicombe: K stabilises every P1 with nugap(P0, P1) < b(P0, K) (checked by closed-loop eigenvalues)."""
    rng = np.random.default_rng(11)
    S = random_system(rng, 3, 3, 1, n_unstable=1)
    P0 = control.ss(S.A, S.B, np.eye(3), np.zeros((3, 1)))      # state feedback: the state is the output
    K = control.lqr(P0.A, P0.B, np.eye(3), np.eye(1))[0]
    b = stability_margin(Realisation(P0.A, P0.B, np.eye(3), np.zeros((3, 1))), K)
    assert b > 0
    checked = 0
    for scale in np.logspace(-4, 0, 30):
        A1 = np.asarray(P0.A) + scale * rng.normal(size=(3, 3))
        P1 = control.ss(A1, P0.B, np.eye(3), np.zeros((3, 1)))
        if nugap(P0, P1) < b:
            checked += 1
            assert np.max(np.linalg.eigvals(A1 - np.asarray(P0.B) @ K).real) < 0
    assert checked >= 3


@pytest.mark.parametrize("args,match", [
    ((control.tf(1, [1, 1]), control.ss(np.eye(2) * -1, np.ones((2, 1)), np.eye(2), np.zeros((2, 1)))), "P2: has 2 outputs"),
    ((control.tf(1, [1, 1], 0.1), control.tf(1, [1, 1])), "P1: must be a continuous-time"),
    ((control.ss([[np.nan]], [[1.0]], [[1.0]], [[0.0]]), control.tf(1, [1, 1])), "P1: matrix A holds NaN"),
    (("abc", control.tf(1, [1, 1])), "P1: must be a control.StateSpace"),
    # a hidden unstable mode: uncontrollable pole at +1
    ((control.ss([[1.0, 0], [0, -1]], [[0.0], [1.0]], [[1.0, 1.0]], [[0.0]]), control.tf(1, [1, 1])), "P1: "),
])
def test_bad_inputs_one_line(args, match):
    with pytest.raises(NuGapError, match=match) as info:
        nugap(*args)
    assert "\n" not in str(info.value)


def test_margin_bad_gain_shape():
    with pytest.raises(NuGapError, match="K: must have shape"):
        stability_margin(control.tf(1, [1, 1]), np.ones((2, 2)))


def test_aircraft_scale_systems_against_the_frequency_grid():
    """The B747 and FASER plants (SI units, entries from 1e-4 to 2e2): coprime-factor result vs the dense grid."""
    from design.polytopic.design import build_design
    from design.polytopic.maps import full_state_realisation
    for aircraft, axis, theta in (("b747", "longitudinal", (8000.0, 222.0)), ("b747", "lateral", (11000.0, 245.0)),
                                  ("faser", "longitudinal", (2000.0, 19.0))):
        d = build_design(aircraft, axis, synthesize=False)
        th = np.array(theta)
        for kind in ("SS", "LTI"):
            P1 = control.ss(*d.plant(th), np.eye(4), np.zeros((4, d.lpv.m)))
            P2 = control.ss(*d.design_model(kind, th), np.eye(4), np.zeros((4, d.lpv.m)))
            det = nugap_details(P2, P1)
            assert det["condition_holds"] == plant_form_condition(P2, P1)
            assert det["chordal_sup"] == pytest.approx(grid_sup_kappa(P2, P1), rel=1e-6, abs=1e-10)
            assert nugap(full_state_realisation(*d.design_model(kind, th)), full_state_realisation(*d.plant(th))) \
                == pytest.approx(det["gap"], abs=1e-12)
