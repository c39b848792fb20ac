"""Subspace algebra on basis matrices, with one documented rank tolerance.

A subspace of R^n is represented by a matrix whose columns span it. Every
function accepts any spanning matrix (columns need not be independent or
normalised) and returns an **orthonormal basis**: an array of shape (n, k)
with k = dimension; the zero subspace is an (n, 0) array.

Rank decisions (the only place floating-point zero has to be decided) are all
made by :func:`_rank_split` with the single relative tolerance
:data:`RANK_RTOL`: a singular value sigma counts as zero when

    sigma <= RANK_RTOL * scale,

where ``scale`` is the size of the operator that produced the matrix:

* images and kernels of a given matrix ``X``: the largest singular value of
  ``X`` (so the answer does not change when ``X`` is scaled);
* sums of subspaces: the stacked orthonormal bases (scale ~ 1);
* intersections: sines of principal angles between orthonormal bases, scale 1
  (two directions closer than ``RANK_RTOL`` rad are the same direction);
* image ``A V`` and inverse image ``A^-1 V``: the 2-norm of ``A`` (a column of
  ``A V`` that is ``1e-17`` because ``A`` maps into ``V`` up to roundoff must
  count as zero, however small ``A V`` is in absolute terms).

Why ``RANK_RTOL = 1e-10`` rather than NumPy's ``max(shape) * eps * sigma_max``
(about 2e-15 for the matrices met here): the geometric algorithms
(PVCAISA/PVUOSA) chain up to n sums, intersections and inverse images, and
each SVD adds a backward error of order ``n * eps``; after n steps the
"zeros" sit around ``n^2 * eps * cond`` ~ 1e-13..1e-12, above NumPy's bound,
so that bound would mistake roundoff for a direction. ``1e-10`` is 100x above
that accumulation for n <= 10 and well-conditioned data, and still far below
physically meaningful couplings of flight models in SI units (relative sizes
>= 1e-7). It is also below the decoupling accuracy promised downstream: a
direction accepted as lying in a subspace is at most 1e-10 rad off it, so the
leakage it can cause into a residual is ~1e-10 relative, under the 1e-8
leakage target of the FDI filters.
"""
import numpy as np

RANK_RTOL = 1e-10
"""The one relative rank tolerance of this module (see the module docstring)."""


def _as_matrix(V, n=None, name="V"):
    V = np.asarray(V, dtype=float)
    if V.ndim == 1:
        V = V.reshape(-1, 1)
    if V.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D basis matrix, got shape {V.shape}")
    if n is not None and V.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows, got {V.shape[0]}")
    if not np.all(np.isfinite(V)):
        raise ValueError(f"{name}: contains NaN or infinite entries")
    return V


def _rank_split(M, scale=None):
    """SVD of ``M`` and the numerical rank under :data:`RANK_RTOL`.

    Parameters
    ----------
    M : array (r, c)
    scale : float or None
        Reference size for the rank decision; None uses the largest singular
        value of ``M``.

    Returns
    -------
    U : array (r, r), s : array (min(r, c),), Vt : array (c, c), rank : int
    """
    U, s, Vt = np.linalg.svd(M, full_matrices=True)
    if scale is None:
        scale = s[0] if s.size else 0.0
    rank = int(np.sum(s > RANK_RTOL * scale)) if scale > 0 else 0
    return U, s, Vt, rank


def image(X, scale=None):
    """Orthonormal basis of Im X.

    Parameters
    ----------
    X : array (n, k) spanning matrix
    scale : float, optional
        Reference size for the rank decision (default: largest singular value
        of ``X``).

    Returns
    -------
    array (n, r), r = rank of X
    """
    X = _as_matrix(X, name="X")
    n = X.shape[0]
    if X.shape[1] == 0:
        return np.zeros((n, 0))
    U, _, _, r = _rank_split(X, scale)
    return U[:, :r].copy()


def kernel(X, scale=None):
    """Orthonormal basis of Ker X = {v : X v = 0}.

    Parameters
    ----------
    X : array (m, n)
    scale : float, optional (default: largest singular value of ``X``)

    Returns
    -------
    array (n, n - rank X)
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"X: expected a 2-D matrix, got shape {X.shape}")
    n = X.shape[1]
    if X.shape[0] == 0:
        return np.eye(n)
    _, _, Vt, r = _rank_split(X, scale)
    return Vt[r:].T.copy()


def orth_complement(V, n=None):
    """Orthonormal basis of (Im V)^perp in R^n.

    Parameters
    ----------
    V : array (n, k)

    Returns
    -------
    array (n, n - dim Im V)
    """
    V = _as_matrix(V, n)
    n = V.shape[0]
    if V.shape[1] == 0:
        return np.eye(n)
    U, _, _, r = _rank_split(V)
    return U[:, r:].copy()


def annihilator(V, n=None):
    """A maximal-rank matrix ``V_perp`` with ``V_perp @ V = 0`` (rows orthonormal).

    This is the ``X^perp`` of Proposition 1 of the FDI paper's Appendix A.

    Returns
    -------
    array (n - dim Im V, n)
    """
    return orth_complement(V, n).T


def dim(V):
    """Dimension of Im V."""
    return image(V).shape[1]


def subspace_sum(*subspaces, n=None):
    """Orthonormal basis of V1 + V2 + ... (each argument a spanning matrix).

    Each argument is first replaced by its orthonormal basis, so the sum does
    not depend on how the arguments were scaled.
    """
    if not subspaces:
        if n is None:
            raise ValueError("subspace_sum: give at least one subspace or n")
        return np.zeros((n, 0))
    bases = [image(_as_matrix(V, n)) for V in subspaces]
    n = bases[0].shape[0]
    for b in bases:
        if b.shape[0] != n:
            raise ValueError(f"subspace_sum: subspaces of R^{n} and R^{b.shape[0]}")
    stacked = np.hstack(bases)
    if stacked.shape[1] == 0:
        return np.zeros((n, 0))
    return image(stacked, scale=1.0)


def intersection(*subspaces):
    """Orthonormal basis of V1 ∩ V2 ∩ ...

    For two subspaces with orthonormal bases U and V the intersection is
    ``V @ Ker((I - U U^T) V)``: the singular values of ``(I - U U^T) V`` are
    the sines of the principal angles between the subspaces, computed
    accurately even for tiny angles; a sine <= RANK_RTOL counts as zero.
    """
    if not subspaces:
        raise ValueError("intersection: give at least one subspace")
    result = image(subspaces[0])
    n = result.shape[0]
    for V in subspaces[1:]:
        Vb = image(_as_matrix(V, n))
        if result.shape[1] == 0 or Vb.shape[1] == 0:
            return np.zeros((n, 0))
        residual = Vb - result @ (result.T @ Vb)
        z = kernel(residual, scale=1.0)
        result = image(Vb @ z, scale=1.0) if z.shape[1] else np.zeros((n, 0))
    return result


def apply(A, V):
    """Orthonormal basis of A V = {A v : v in Im V}.

    The rank decision is made relative to ``||A||_2`` (see module docstring).

    Parameters
    ----------
    A : array (m, n)
    V : array (n, k)

    Returns
    -------
    array (m, r)
    """
    A = np.asarray(A, dtype=float)
    Vb = image(_as_matrix(V, A.shape[1]))
    if Vb.shape[1] == 0:
        return np.zeros((A.shape[0], 0))
    normA = np.linalg.norm(A, 2) if A.size else 0.0
    if normA == 0.0:
        return np.zeros((A.shape[0], 0))
    return image(A @ Vb, scale=normA)


def inverse_image(A, V):
    """Orthonormal basis of A^-1 V = {x : A x in Im V} (Proposition 1, Appendix A).

    Computed as ``Ker(V_perp A)`` with ``V_perp`` a maximal-rank annihilator of
    V (Eq. 33 of the FDI paper); the rank decision is relative to ``||A||_2``.

    Parameters
    ----------
    A : array (m, n)
    V : array (m, k), a spanning matrix of a subspace of R^m

    Returns
    -------
    array (n, dim)
    """
    A = np.asarray(A, dtype=float)
    m, n = A.shape
    V_perp = annihilator(_as_matrix(V, m))
    if V_perp.shape[0] == 0:
        return np.eye(n)
    normA = np.linalg.norm(A, 2) if A.size else 0.0
    if normA == 0.0:
        return np.eye(n)
    return kernel(V_perp @ A, scale=normA)


def distance_to(U, v):
    """Sines of the angles between the columns of Im v and the subspace Im U.

    Returns the largest singular value of ``(I - U U^T) V`` with U, V
    orthonormal bases: 0 if Im v ⊆ Im U, 1 if some direction of Im v is
    orthogonal to Im U.
    """
    Vb = image(v)
    Ub = image(_as_matrix(U, Vb.shape[0]))
    if Vb.shape[1] == 0:
        return 0.0
    residual = Vb - Ub @ (Ub.T @ Vb)
    return float(np.linalg.norm(residual, 2))


def contains(U, V):
    """True if Im V ⊆ Im U (every direction of V within RANK_RTOL rad of U)."""
    return distance_to(U, V) <= RANK_RTOL


def equal(U, V):
    """True if Im U = Im V (mutual containment under RANK_RTOL)."""
    return contains(U, V) and contains(V, U)


def is_zero(V):
    """True if Im V = {0}."""
    return dim(V) == 0


def canonical_basis(V):
    """A deterministic orthonormal basis of Im V, as aligned with the coordinate axes as possible.

    Pivoted QR picks the dim-V coordinates in which the subspace is best
    conditioned (kept in increasing order); the basis is first made the identity
    on those coordinates and then orthonormalised by Gram-Schmidt in that order
    with positive diagonal. A subspace spanned by coordinate axes gets exactly
    those unit vectors; any basis of the same subspace gives the same answer
    (up to roundoff), which makes designs reproducible and comparable with
    hand calculations.

    Returns
    -------
    array (n, dim V)
    """
    import scipy.linalg
    B = image(V)
    n, k = B.shape
    if k == 0:
        return B
    _, _, piv = scipy.linalg.qr(B.T, pivoting=True, mode="economic")
    rows = np.sort(piv[:k])
    Bc = B @ np.linalg.inv(B[rows, :])
    Q, R = np.linalg.qr(Bc)      # Gram-Schmidt in the order of the pivot coordinates
    signs = np.sign(np.diag(R))
    signs[signs == 0] = 1.0
    return Q * signs + 0.0     # + 0.0 turns -0.0 into 0.0
