"""Subspace algebra against independent constructions (SciPy null spaces / orth, known answers)."""
import numpy as np
import pytest
import scipy.linalg

from design.fdi import subspaces as ss


def projector(B):
    """Orthogonal projector onto Im B, from SciPy's orth (independent of the module)."""
    Q = scipy.linalg.orth(B) if B.shape[1] else np.zeros((B.shape[0], 0))
    return Q @ Q.T


def same_span(U, V, tol=1e-9):
    return np.linalg.norm(projector(U) - projector(V), 2) < tol


def random_rank(rng, m, n, r):
    return rng.standard_normal((m, r)) @ rng.standard_normal((r, n))


@pytest.mark.parametrize("seed", range(5))
def test_image_and_kernel_match_scipy(seed):
    rng = np.random.default_rng(seed)
    m, n, r = 6, 8, 3 + seed % 3
    X = random_rank(rng, m, n, r)
    im = ss.image(X)
    ker = ss.kernel(X)
    assert im.shape == (m, r) and ker.shape == (n, n - r)
    assert np.allclose(im.T @ im, np.eye(r)) and np.allclose(ker.T @ ker, np.eye(n - r))
    assert same_span(im, scipy.linalg.orth(X))
    assert same_span(ker, scipy.linalg.null_space(X))
    assert np.linalg.norm(X @ ker) < 1e-12 * np.linalg.norm(X)


def test_rank_decision_is_scale_invariant_and_uses_the_documented_tolerance():
    rng = np.random.default_rng(1)
    X = random_rank(rng, 5, 5, 2)
    for scale in (1e-20, 1.0, 1e20):
        assert ss.image(scale * X).shape[1] == 2
        assert ss.kernel(scale * X).shape[1] == 3
    U, _, Vt = np.linalg.svd(rng.standard_normal((4, 4)))
    below = U @ np.diag([1.0, 0.5, 0.1, 0.1 * ss.RANK_RTOL]) @ Vt      # sigma_min/sigma_max < RANK_RTOL
    above = U @ np.diag([1.0, 0.5, 0.1, 100 * ss.RANK_RTOL]) @ Vt
    assert ss.image(below).shape[1] == 3
    assert ss.image(above).shape[1] == 4


def test_orth_complement_and_annihilator():
    rng = np.random.default_rng(2)
    V = random_rank(rng, 7, 4, 3)
    comp = ss.orth_complement(V)
    assert comp.shape == (7, 4)
    assert np.linalg.norm(comp.T @ V) < 1e-12 * np.linalg.norm(V)
    assert same_span(np.hstack([comp, V]), np.eye(7))
    Vp = ss.annihilator(V)
    assert Vp.shape == (4, 7) and np.linalg.norm(Vp @ V) < 1e-12 * np.linalg.norm(V)
    assert ss.orth_complement(np.zeros((3, 0))).shape == (3, 3)
    assert ss.orth_complement(np.eye(3)).shape == (3, 0)


def test_sum_known_answer_and_dimension():
    e = np.eye(4)
    S = ss.subspace_sum(e[:, [0, 1]], e[:, [1, 2]])
    assert same_span(S, e[:, :3])
    rng = np.random.default_rng(3)
    U, V = rng.standard_normal((9, 3)), rng.standard_normal((9, 4))
    S = ss.subspace_sum(U, 1e-8 * V)            # scaling an argument does not change the sum
    assert S.shape[1] == 7 and same_span(S, np.hstack([U, V]))
    assert ss.subspace_sum(np.zeros((5, 0)), np.zeros((5, 2))).shape == (5, 0)


@pytest.mark.parametrize("seed", range(5))
def test_intersection_known_common_part(seed):
    rng = np.random.default_rng(seed)
    n, c = 9, 1 + seed % 3
    common = rng.standard_normal((n, c))
    U = np.hstack([common, rng.standard_normal((n, 2))]) @ rng.standard_normal((c + 2, c + 2))
    V = np.hstack([common, rng.standard_normal((n, 3))]) @ rng.standard_normal((c + 3, c + 3))
    inter = ss.intersection(U, V)
    assert same_span(inter, common)
    # independent construction: Ker [U, -V] mapped through U (SciPy null space)
    Z = scipy.linalg.null_space(np.hstack([U, -V]))
    assert same_span(inter, U @ Z[:U.shape[1]])


def test_intersection_dimension_formula_on_random_subspaces():
    rng = np.random.default_rng(7)
    for a, b in [(3, 4), (5, 6), (2, 2), (6, 6)]:
        U, V = rng.standard_normal((8, a)), rng.standard_normal((8, b))
        d = ss.intersection(U, V).shape[1]
        assert d == a + b - ss.subspace_sum(U, V).shape[1] == max(0, a + b - 8)
    e = np.eye(3)
    assert ss.intersection(e[:, [0]], e[:, [1]]).shape == (3, 0)
    assert same_span(ss.intersection(e[:, :2], e[:, 1:], e[:, [1]]), e[:, [1]])


def test_inverse_image_paper_proposition_1_example():
    """Appendix A: A_0^-1 W with W = span e2 is span [0, 1, 0.5] (printed as [0 1 -0.5], a sign slip)."""
    A0 = np.array([[-2, 0, 0], [0, -1, 0.5], [0, 0.5, -1]])
    A1 = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]])
    W = np.array([[0.0], [1.0], [0.0]])
    inv0 = ss.inverse_image(A0, W)
    assert same_span(inv0, np.array([[0.0], [1.0], [0.5]]))
    assert not ss.equal(inv0, np.array([[0.0], [1.0], [-0.5]]))
    # W_perp of Eq. 33 (printed as the solution of "W_perp A_0 = 0", it solves W_perp W = 0)
    assert same_span(ss.annihilator(W).T, np.array([[1.0, 0], [0, 0], [0, 1]]))
    assert same_span(ss.inverse_image(A1, W), np.eye(3)[:, [0, 2]])
    ker_c = ss.kernel(np.array([[1.0, 0, 0], [0, 1, 0]]))
    assert ss.intersection(inv0, ker_c).shape[1] == 0          # not span[0 1 -0.5] as printed
    assert ss.equal(ss.intersection(ss.inverse_image(A1, W), ker_c), ker_c)


@pytest.mark.parametrize("seed", range(5))
def test_inverse_image_matches_null_space_construction(seed):
    rng = np.random.default_rng(seed)
    n, m, k = 6, 5, 2 + seed % 3
    A = random_rank(rng, m, n, 4)           # singular map, so the kernel contributes
    V = rng.standard_normal((m, k))
    inv = ss.inverse_image(A, V)
    # {x : A x = V y}: null space of [A, -V], first n coordinates
    Z = scipy.linalg.null_space(np.hstack([A, -V]))
    assert same_span(inv, Z[:n])
    assert ss.contains(ss.image(V), ss.apply(A, inv))
    # dimension: dim Ker A + dim(Im A ∩ V)
    assert inv.shape[1] == ss.kernel(A).shape[1] + ss.intersection(ss.image(A), V).shape[1]


def test_inverse_image_treats_roundoff_as_zero():
    """A maps into V up to roundoff: the inverse image is the whole space (rank relative to ||A||)."""
    rng = np.random.default_rng(4)
    V = rng.standard_normal((6, 2))
    A = V @ rng.standard_normal((2, 6)) * 1e3
    assert ss.inverse_image(A, V).shape[1] == 6
    assert ss.apply(A, np.eye(6)).shape[1] == 2
    assert ss.apply(np.zeros((3, 3)), np.eye(3)).shape == (3, 0)


def test_apply_matches_scipy_orth():
    rng = np.random.default_rng(5)
    A, V = rng.standard_normal((5, 7)), rng.standard_normal((7, 3))
    assert same_span(ss.apply(A, V), scipy.linalg.orth(A @ V))


def test_containment_and_equality():
    rng = np.random.default_rng(6)
    U = rng.standard_normal((8, 4))
    rotated = U @ rng.standard_normal((4, 4))
    assert ss.equal(U, rotated)
    assert ss.contains(U, U[:, :2]) and not ss.contains(U[:, :2], U)
    Q = ss.image(U)
    near = Q + 1e-13 * rng.standard_normal(Q.shape)
    far = Q + 1e-6 * rng.standard_normal(Q.shape)
    assert ss.equal(Q, near)
    assert not ss.equal(Q, far)
    assert ss.contains(U, np.zeros((8, 0))) and ss.is_zero(np.zeros((8, 3)))


def test_canonical_basis_recovers_coordinate_axes_and_is_basis_independent():
    e = np.eye(4)
    B = ss.canonical_basis(e[:, [1, 3]] @ np.array([[2.0, 1.0], [-1.0, 3.0]]))
    assert np.allclose(B, e[:, [1, 3]], atol=1e-14)
    rng = np.random.default_rng(8)
    U = rng.standard_normal((6, 3))
    B1 = ss.canonical_basis(U)
    B2 = ss.canonical_basis(U @ rng.standard_normal((3, 3)))
    assert np.allclose(B1, B2, atol=1e-10) and np.allclose(B1.T @ B1, np.eye(3))


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="NaN"):
        ss.image(np.array([[1.0, np.nan]]))
    with pytest.raises(ValueError, match=r"R\^3 and R\^4"):
        ss.subspace_sum(np.eye(3), np.eye(4))
