"""Routh-Hurwitz conditions of the quasi-LPV matrix A_f (Shin, Eqs. 46-47, Appendix C).

Characteristic polynomial of a rank-one family
----------------------------------------------
In Shin's construction (Eq. 19) the free part of A_f is the null-space term,
row i of the first n_x1 columns shifted by phi_i n^T. With the 4 x 4
longitudinal A_f and x1 = (V, alpha) this is a RANK-ONE update

    A_f(phi) = A_p + phi ntil^T,   ntil = [n1, n2, 0, 0],  phi = [phi1, phi2, phi3, phi4]

(phi4 = 0 in Eq. 46: the kinematic row theta-dot = q stays exact). By the
matrix determinant lemma det(sI - A_p - phi ntil^T) = det(sI - A_p) -
ntil^T adj(sI - A_p) phi, so every coefficient of the characteristic
polynomial s^4 + a s^3 + b s^2 + c s + d is AFFINE in phi (not merely
multilinear). With the Faddeev-LeVerrier recursion

    M_0 = I,   c_k = -tr(A_p M_{k-1}) / k,   M_k = A_p M_{k-1} + c_k I,
    adj(sI - A_p) = s^3 M_0 + s^2 M_1 + s M_2 + M_3,

the coefficient vectors of Eq. 47 are, for k = 1..4 (a, b, c, d),

    g_k = [c_k, -(ntil^T M_{k-1})_{free rows}],   coefficient_k = g_k^T [1, phi_free].

This is derived for ANY 4 x 4 A_p (no zero pattern assumed) and any set of
free rows; :func:`charpoly_coefficient_vectors` implements it, and the tests
check g^T [1 phi] against numpy's characteristic polynomial of A_f for
random phi.

Appendix C as printed
---------------------
:func:`appendix_c_vectors` evaluates the printed expressions, which assume
the Eq. 46 pattern (a34 = 0, row 4 = [0 0 1 0], phi4 = 0). Compared term by
term with the derivation (tests/test_routh_hurwitz.py) every printed term
is right except one:

* c~_2 (coefficient of phi2 in c~): printed
  ``(a12 a33 - a32 a13) n1 - (a31 a13 - a11 a33) n2``; the derivation gives
  ``(a12 a33 - a32 a13) n1 + (a31 a13 - a11 a33) n2`` (sign of the n2 term).
  Hand check: (M_2)_{22} = a11 a33 - a13 a31 for the Eq. 46 pattern, and the
  phi2 coefficient of c~ is -(n1 (M_2)_{12} + n2 (M_2)_{22}).

(The printed g_a ends in 0 where the derivation gives -0; equal.)

Hurwitz tests and a linear certificate
--------------------------------------
:func:`hurwitz_determinants` gives (a, ab - c, c(ab - c) - a^2 d, d); the
quartic is Hurwitz iff all four are positive.

The paper relaxes ab > c by a > 1, b > 1, a > c, b > c (sufficient: a > 1
and b > c give ab > b > c) and the last condition c(ab - c) > a^2 d only by
minimising d, which does not imply it. :func:`certificate_constants` builds a
linear SUFFICIENT condition around a Hurwitz centre polynomial
(a*, b*, c*, d*): with constants a_lo = (1 - tau) a*, a_hi = (1 + tau) a*,
kappa = (1 + tau) d*/c* and mu > 0, the linear constraints

    a_lo <= a <= a_hi,   c > 0,   d > 0,   d <= kappa c,   a_lo b - c - kappa a_hi^2 >= mu

imply Hurwitz: ab - c >= a_lo b - c >= kappa a_hi^2 + mu > 0 (b > 0 follows),
and c(ab - c) - a^2 d >= c (a_lo b - c) - a_hi^2 kappa c = c (a_lo b - c -
kappa a_hi^2) >= c mu > 0. tau is chosen so that the centre itself keeps
half of its own margin L0 = a* b* - c* - (d*/c*) a*^2 = Delta3*/c*, and
mu = L0/4.
"""
import numpy as np
from scipy.optimize import minimize

COEFFICIENT_NAMES = ("a", "b", "c", "d")
DEFAULT_TAU_MAX = 0.5


def charpoly_coefficient_vectors(A_p, ntil, rows=(0, 1, 2)):
    """Coefficient vectors g_a..g_d of det(sI - A_p - phi ntil^T) (module docstring).

    Parameters
    ----------
    A_p : array (..., n, n)
    ntil : array (..., n), the null-space row vector padded with zeros
        (for Eq. 46: [n1, n2, 0, 0])
    rows : sequence of int, rows of A_f that carry a free phi_i (Eq. 46: 0, 1, 2)

    Returns
    -------
    g : ndarray (..., n, 1 + len(rows)); row k - 1 holds g for the coefficient
        of s^(n-k), so [a, b, c, d] = g @ [1, phi_rows].
    """
    A_p = np.asarray(A_p, dtype=float)
    ntil = np.asarray(ntil, dtype=float)
    n = A_p.shape[-1]
    rows = list(rows)
    identity = np.eye(n)
    M = np.broadcast_to(identity, A_p.shape).copy()
    g = np.zeros(A_p.shape[:-2] + (n, 1 + len(rows)))
    for k in range(1, n + 1):
        w = np.einsum("...i,...ij->...j", ntil, M)        # ntil^T M_{k-1}
        g[..., k - 1, 1:] = -w[..., rows]
        AM = A_p @ M
        ck = -np.trace(AM, axis1=-2, axis2=-1) / k
        g[..., k - 1, 0] = ck
        M = AM + ck[..., None, None] * identity
    return g


def appendix_c_vectors(A_p, n1, n2, corrected=False):
    """g_a, g_b, g_c, g_d exactly as printed in Appendix C (x = [1, phi1, phi2, phi3]).

    Valid only for the Eq. 46 pattern (a34 = 0, row 4 = [0 0 1 0]).
    ``corrected=True`` fixes the sign of the n2 term of c~_2 (module docstring).

    Parameters
    ----------
    A_p : array (4, 4); n1, n2 : float

    Returns
    -------
    ndarray (4, 4): rows g_a, g_b, g_c, g_d
    """
    A_p = np.asarray(A_p, dtype=float)

    def a(i, j):
        return A_p[i - 1, j - 1]

    g_a = [-(a(1, 1) + a(2, 2) + a(3, 3)), -n1, -n2, 0.0]
    b0 = (a(2, 2) + a(1, 1)) * a(3, 3) - a(3, 2) * a(2, 3) + a(1, 1) * a(2, 2) - a(2, 1) * a(1, 2) \
        - a(3, 1) * a(1, 3)
    b1 = (a(2, 2) + a(3, 3)) * n1 - a(2, 1) * n2
    b2 = (a(3, 3) + a(1, 1)) * n2 - a(1, 2) * n1
    b3 = -a(2, 3) * n2 - a(1, 3) * n1
    c0 = (a(2, 1) * a(1, 2) - a(1, 1) * a(2, 2)) * a(3, 3) + (a(3, 1) * a(2, 2) - a(2, 1) * a(3, 2)) * a(1, 3) \
        + (a(1, 1) * a(2, 3) - a(2, 4)) * a(3, 2) - (a(1, 4) + a(2, 3) * a(1, 2)) * a(3, 1)
    c1 = (a(3, 2) * a(2, 3) - a(3, 3) * a(2, 2)) * n1 + (a(2, 1) * a(3, 3) - a(3, 1) * a(2, 3)) * n2
    sign = 1.0 if corrected else -1.0
    c2 = (a(1, 2) * a(3, 3) - a(3, 2) * a(1, 3)) * n1 + sign * (a(3, 1) * a(1, 3) - a(1, 1) * a(3, 3)) * n2
    c3 = (a(1, 3) * a(2, 2) - a(2, 3) * a(1, 2) - a(1, 4)) * n1 \
        + (a(1, 1) * a(2, 3) - a(2, 1) * a(1, 3) - a(2, 4)) * n2
    d0 = (a(1, 1) * a(3, 2) - a(3, 1) * a(1, 2)) * a(2, 4) + (a(3, 1) * a(2, 2) - a(2, 1) * a(3, 2)) * a(1, 4)
    d1 = a(2, 4) * a(3, 2) * n1 - a(3, 1) * a(2, 4) * n2
    d2 = a(3, 1) * a(1, 4) * n2 - a(3, 2) * a(1, 4) * n1
    d3 = (a(2, 2) * a(1, 4) - a(1, 2) * a(2, 4)) * n1 + (a(1, 1) * a(2, 4) - a(2, 1) * a(1, 4)) * n2
    return np.array([g_a, [b0, b1, b2, b3], [c0, c1, c2, c3], [d0, d1, d2, d3]], dtype=float)


def hurwitz_determinants(coefficients):
    """(Delta1, Delta2, Delta3, d) = (a, ab - c, c(ab - c) - a^2 d, d) of s^4 + a s^3 + b s^2 + c s + d.

    coefficients : array (..., 4) [a, b, c, d] -> ndarray (..., 4). Hurwitz iff all > 0.
    """
    p = np.asarray(coefficients, dtype=float)
    a, b, c, d = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    d2 = a * b - c
    return np.stack([a, d2, c * d2 - a * a * d, d], axis=-1)


def is_hurwitz_polynomial(coefficients):
    """True where all Hurwitz determinants of the quartic are positive; (..., 4) -> bool (...)."""
    return np.all(hurwitz_determinants(coefficients) > 0.0, axis=-1)


def spectral_abscissa(coefficients):
    """Largest real part of the roots of s^4 + a s^3 + b s^2 + c s + d; (4,) -> float."""
    return float(np.max(np.roots(np.concatenate(([1.0], np.asarray(coefficients, dtype=float)))).real))


def certificate_margin(centre):
    """L0 = a b - c - (d/c) a^2 = Delta3 / c of a centre polynomial [a, b, c, d] (positive iff Delta3 > 0, c > 0)."""
    a, b, c, d = (float(v) for v in centre)
    return a * b - c - (d / c) * a * a


def certificate_constants(centre, tau_max=DEFAULT_TAU_MAX):
    """Constants of the linear Hurwitz certificate around a Hurwitz centre (module docstring).

    Parameters
    ----------
    centre : (4,) [a*, b*, c*, d*], Hurwitz with c* > 0
    tau_max : float, cap on the relative half-width of the a-box

    Returns
    -------
    dict: a_lo, a_hi, kappa, mu, tau, L0

    Raises
    ------
    ValueError if the centre is not Hurwitz.
    """
    a, b, c, d = (float(v) for v in centre)
    if not (is_hurwitz_polynomial([a, b, c, d]) and c > 0.0):
        raise ValueError(f"centre: polynomial {centre!r} is not Hurwitz")
    L0 = certificate_margin(centre)

    def slack(tau):
        return (1.0 - tau) * a * b - c - (1.0 + tau) ** 3 * (d / c) * a * a - 0.5 * L0

    lo, hi = 0.0, float(tau_max)
    if slack(hi) < 0.0:
        for _ in range(60):                     # slack is decreasing in tau
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if slack(mid) >= 0.0 else (lo, mid)
        tau = lo
    else:
        tau = hi
    return {"a_lo": (1.0 - tau) * a, "a_hi": (1.0 + tau) * a, "kappa": (1.0 + tau) * d / c,
            "mu": 0.25 * L0, "tau": tau, "L0": L0}


def certificate_holds(coefficients, constants, tol=0.0):
    """Whether [a, b, c, d] satisfies the linear certificate rows (to ``tol``); for checks and tests."""
    a, b, c, d = (float(v) for v in coefficients)
    k = constants
    return (a >= k["a_lo"] - tol and a <= k["a_hi"] + tol and c > 0.0 and d > 0.0
            and k["kappa"] * c - d >= -tol
            and k["a_lo"] * b - c - k["kappa"] * k["a_hi"] ** 2 >= k["mu"] - tol)


def hurwitz_centre(g, target, floors=(1.0, 1.0, 0.0, 0.0), margin=1e-3, abscissa=-1e-3):
    """A phi making g @ [1, phi] Hurwitz and close to a target polynomial.

    First the weighted least-squares fit min sum_k ((g_k [1 phi] - t_k) / t_k)^2
    (closed form). If that polynomial is not Hurwitz with spectral abscissa
    <= ``abscissa`` or violates the floors (a >= floors[0] + margin, ...), a
    Nelder-Mead search from it minimises the spectral abscissa plus floor
    penalties.

    Parameters
    ----------
    g : array (4, 1 + m), coefficient vectors at one grid point
    target : array (4,), target coefficients (e.g. the reference Jacobian's)

    Returns
    -------
    phi : ndarray (m,) or None when no acceptable phi was found
    coefficients : ndarray (4,) at phi (or at the best point found)
    """
    g = np.asarray(g, dtype=float)
    target = np.asarray(target, dtype=float)
    w = 1.0 / np.maximum(np.abs(target), 1e-12)
    G0, G1 = g[:, 0], g[:, 1:]
    phi, *_ = np.linalg.lstsq(G1 * w[:, None], (target - G0) * w, rcond=None)
    floors = np.asarray(floors, dtype=float) + margin

    def acceptable(p):
        coef = G0 + G1 @ p
        return bool(np.all(coef >= floors) and is_hurwitz_polynomial(coef)
                    and spectral_abscissa(coef) <= abscissa), coef

    ok, coef = acceptable(phi)
    if ok:
        return phi, coef
    scale = np.maximum(np.abs(phi), 1.0)

    def objective(z):
        p = z * scale
        c = G0 + G1 @ p
        pen = np.sum(np.maximum(floors - c, 0.0) * w)
        return spectral_abscissa(c) + 10.0 * pen + 1e-6 * float(np.sum(((c - target) * w) ** 2))

    best = phi
    z = phi / scale
    for _ in range(2):
        res = minimize(objective, z, method="Nelder-Mead",
                       options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 1500, "maxfev": 3000})
        z = res.x
        best = z * scale
        ok, coef = acceptable(best)
        if ok:
            return best, coef
    return None, G0 + G1 @ best


def polynomial_from_roots(roots):
    """[a, b, c, d] of prod (s - r_i) for 4 roots (real or conjugate pairs)."""
    p = np.real_if_close(np.poly(np.asarray(roots)))
    return np.asarray(p[1:], dtype=float)
