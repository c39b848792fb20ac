"""Characteristic-polynomial coefficient vectors (Shin, Eq. 47, Appendix C) and Hurwitz certificates.

Truths used: numpy's characteristic polynomial of the matrix itself (np.poly,
from its eigenvalues), numpy's polynomial roots, and a hand-derived closed
form of the one misprinted Appendix C term.
"""
import numpy as np
import pytest

from design.numerics import routh_hurwitz as rh


def eq46_pattern(rng):
    """Random A_p with the Eq. 46 zero pattern: a34 = 0, row 4 = [0 0 1 0]."""
    A = rng.normal(size=(4, 4))
    A[2, 3] = 0.0
    A[3] = [0.0, 0.0, 1.0, 0.0]
    return A


def charpoly(A):
    return np.real(np.poly(A))[1:]


@pytest.mark.parametrize("rows", [(0, 1, 2), (0, 1, 2, 3), (1,), (0, 3)])
def test_coefficient_vectors_reproduce_the_characteristic_polynomial_of_any_matrix(rows):
    """g^T [1 phi] = coefficients of det(sI - A_p - phi ntil^T) for general A_p, ntil and free rows."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        A = rng.normal(size=(4, 4))
        ntil = rng.normal(size=4)
        g = rh.charpoly_coefficient_vectors(A, ntil, rows)
        phi = rng.normal(size=len(rows)) * 3.0
        full = np.zeros(4)
        full[list(rows)] = phi
        expected = charpoly(A + np.outer(full, ntil))
        got = g @ np.concatenate(([1.0], phi))
        assert np.allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_coefficient_vectors_vectorised_over_a_grid():
    rng = np.random.default_rng(2)
    A = np.array([eq46_pattern(rng) for _ in range(50)])
    n = np.c_[rng.normal(size=(50, 2)), np.zeros((50, 2))]
    g = rh.charpoly_coefficient_vectors(A, n)
    for k in range(50):
        assert np.allclose(g[k], rh.charpoly_coefficient_vectors(A[k], n[k]))


def test_appendix_c_matches_the_derivation_term_by_term_except_c2():
    """Every printed term of Appendix C equals the derivation except c~_2, whose n2 term has the wrong sign."""
    rng = np.random.default_rng(3)
    for _ in range(100):
        A = eq46_pattern(rng)
        n1, n2 = rng.normal(size=2)
        derived = rh.charpoly_coefficient_vectors(A, [n1, n2, 0.0, 0.0])
        printed = rh.appendix_c_vectors(A, n1, n2)
        diff = np.abs(derived - printed)
        mask = np.ones((4, 4), bool)
        mask[2, 2] = False                                   # c~_2
        assert diff[mask].max() <= 1e-12 * max(1.0, np.abs(derived).max())
        a = lambda i, j: A[i - 1, j - 1]                     # noqa: E731
        # Hand derivation: c~_2 = (a12 a33 - a32 a13) n1 + (a31 a13 - a11 a33) n2.
        hand = (a(1, 2) * a(3, 3) - a(3, 2) * a(1, 3)) * n1 + (a(3, 1) * a(1, 3) - a(1, 1) * a(3, 3)) * n2
        assert derived[2, 2] == pytest.approx(hand, rel=1e-12, abs=1e-12)
        assert printed[2, 2] - derived[2, 2] == pytest.approx(-2.0 * (a(3, 1) * a(1, 3) - a(1, 1) * a(3, 3)) * n2,
                                                              rel=1e-10, abs=1e-12)
        assert np.allclose(rh.appendix_c_vectors(A, n1, n2, corrected=True), derived, rtol=1e-12, atol=1e-12)


def test_printed_c2_gives_a_wrong_c_coefficient():
    """With the printed c~_2 the identity c = g_c^T x fails; with the corrected one it holds."""
    rng = np.random.default_rng(4)
    A = eq46_pattern(rng)
    n1, n2 = 0.6, -0.8
    phi = np.array([0.3, -1.2, 0.7])
    x = np.concatenate(([1.0], phi))
    c_true = charpoly(A + np.outer(np.r_[phi, 0.0], [n1, n2, 0.0, 0.0]))[2]
    assert rh.appendix_c_vectors(A, n1, n2, corrected=True)[2] @ x == pytest.approx(c_true, rel=1e-12)
    assert abs(rh.appendix_c_vectors(A, n1, n2)[2] @ x - c_true) > 1e-2 * max(abs(c_true), 1.0)


def test_d0_vanishes_when_the_first_two_columns_are_parallel():
    """A_p of Eq. 20 has first columns f x1~/|x~|^2 and f x2~/|x~|^2 (A's are zero): det A_p = d~_0 = 0."""
    rng = np.random.default_rng(5)
    A = eq46_pattern(rng)
    f = rng.normal(size=4)
    f[3] = 0.0
    xt = rng.normal(size=2)
    A[:, :2] = np.outer(f, xt) / (xt @ xt)
    n = np.array([-xt[1], xt[0]]) / np.linalg.norm(xt)
    assert rh.appendix_c_vectors(A, *n)[3, 0] == pytest.approx(0.0, abs=1e-12)
    assert abs(np.linalg.det(A)) <= 1e-12


def test_hurwitz_determinants_agree_with_roots():
    rng = np.random.default_rng(6)
    for _ in range(500):
        p = rng.uniform(-1.0, 5.0, 4) * rng.choice([0.1, 1.0, 10.0], 4)
        roots = np.roots(np.r_[1.0, p])
        assert rh.is_hurwitz_polynomial(p) == bool(np.all(roots.real < 0.0)) or \
            np.min(np.abs(roots.real)) < 1e-9


def test_paper_relaxation_does_not_imply_hurwitz():
    """Eq. 49's rows (a > 1, b > 1, c > 0, d > 0, a > c, b > c) hold for s^4 + 2s^3 + 2s^2 + 1.5s + 10,
    which has roots in the right half plane: minimising d is no substitute for c(ab - c) > a^2 d."""
    a, b, c, d = 2.0, 2.0, 1.5, 10.0
    assert a > 1 and b > 1 and c > 0 and d > 0 and a > c and b > c
    assert np.roots([1.0, a, b, c, d]).real.max() > 0.0
    assert rh.hurwitz_determinants([a, b, c, d])[2] < 0.0


def test_certificate_implies_hurwitz_for_random_samples():
    """Random Hurwitz centres; random polynomials satisfying the certificate rows are all Hurwitz (by roots)."""
    rng = np.random.default_rng(7)
    n_checked = 0
    for _ in range(60):
        wn = rng.uniform(0.05, 20.0, 2)
        zeta = rng.uniform(0.02, 0.9, 2)
        roots = np.concatenate([-zeta * wn + 1j * wn * np.sqrt(1 - zeta ** 2),
                                -zeta * wn - 1j * wn * np.sqrt(1 - zeta ** 2)])
        centre = rh.polynomial_from_roots(roots)
        k = rh.certificate_constants(centre)
        assert rh.certificate_holds(centre, k)
        assert 0.0 < k["tau"] <= rh.DEFAULT_TAU_MAX
        a_s, b_s, c_s, d_s = centre
        for _ in range(200):
            a = rng.uniform(k["a_lo"], k["a_hi"])
            c = c_s * rng.uniform(0.2, 5.0)
            d = rng.uniform(1e-9, k["kappa"] * c)
            b_min = (c + k["kappa"] * k["a_hi"] ** 2 + k["mu"]) / k["a_lo"]
            b = b_min * rng.uniform(1.0, 3.0)
            p = [a, b, c, d]
            assert rh.certificate_holds(p, k)
            assert np.roots(np.r_[1.0, p]).real.max() < 0.0, (centre, p)
            n_checked += 1
    assert n_checked == 12000


def test_certificate_rejects_a_non_hurwitz_centre():
    with pytest.raises(ValueError, match="centre"):
        rh.certificate_constants([2.0, 2.0, 1.5, 10.0])


def test_hurwitz_centre_finds_a_stable_member_of_the_family():
    """A family whose least-squares fit to the target is unstable still yields a Hurwitz member."""
    target = rh.polynomial_from_roots([-1 + 2j, -1 - 2j, -0.02 + 0.5j, -0.02 - 0.5j])   # [2.04, 5.33, 0.7, 1.25]
    # a, b, c free; d fixed at 5 (four times the target's): the fit matches a, b, c and is unstable.
    g = np.array([[target[0], 1.0, 0.0, 0.0], [target[1], 0.0, 1.0, 0.0], [target[2], 0.0, 0.0, 1.0],
                  [5.0, 0.0, 0.0, 0.0]])
    phi_ls = np.linalg.lstsq(g[:, 1:] / target[:, None], (target - g[:, 0]) / target, rcond=None)[0]
    assert np.roots(np.r_[1.0, g @ np.r_[1.0, phi_ls]]).real.max() > 0.0
    phi, coef = rh.hurwitz_centre(g, target)
    assert phi is not None
    assert np.allclose(coef, g @ np.r_[1.0, phi])
    assert np.roots(np.r_[1.0, coef]).real.max() <= -1e-3
