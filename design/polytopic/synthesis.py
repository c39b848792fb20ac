"""Gain-scheduled state feedback by LMIs (Fujimori, Eqs. 15-23) and the fixed-gain LQR.

For a polytopic model sum_i alpha_i E_i x~' = sum_i alpha_i (A_i x~ + B_i u~)
(descriptor, Theorem 1, or state-space with E_i = I) find X = X^T > 0 and
M_i (m x n) with (Q = H^T H, q = rank H)

    (21)  [[He(A_i X E_i^T - B_i M_i), *,     *       ],
           [H X E_i^T,                 -I_q,  *       ],   < 0,   i = 1..2^g
           [M_i,                       0,     -R^-1   ]]

    (22)  [[He(A_i X E_j^T - B_i M_j + A_j X E_i^T - B_j M_i), *, *],
           [H X (E_i + E_j)^T,                  -2 I_q,        *],   < 0,   i < j
           [M_i + M_j,                          0,       -2 R^-1]]

Then V = x~^T X^-1 x~ decreases with V' < -x~^T (Q + F~^T R F~) x~ everywhere
in the box (Eq. 15), for the gain (Eq. 16, 20, 23)

    F~(theta) = M(theta) E(theta)^-T X^-1,  M(theta) = sum_i alpha_i M_i,
    E(theta) = sum_i alpha_i E_i,
    F(theta)  = T_u(theta) F~(theta) T_x(theta)^-1   (original variables).

The paper asks only for feasibility. Here the LMIs are strict with a margin
(<= -margin I) and the objective maximises s with X >= s I, i.e. it minimises
the bound x0^T X^-1 x0 <= |x0|^2 / s on the guaranteed cost of Eq. (15). (The
same optimum written as min t with [[t I, I], [I, X]] >= 0 makes CLARABEL
stop with a numerical error on the B747, whose bound is large.)
Q and R act on the variables of the polytope: x~, u~ for GS-dsc (the paper's
design), x, u for GS-ss and for the LQR.

After every solve the result is checked, never the solver status alone: the
LMIs are re-evaluated with numpy at the returned point, and the closed-loop
eigenvalues of the design model are computed at every vertex and on a dense
grid inside the box. Any failure raises :class:`SynthesisError`; an
infeasible problem raises :class:`LMIInfeasibleError`; one line each. When
the solver does not return an optimum, infeasibility is decided on the
homogeneous stability part of the LMIs (:func:`stability_lmis_feasible`),
because solvers often cannot certify the infeasibility of (21)-(22) directly
(their infeasibility is weak as X -> 0; CLARABEL stops at its iteration limit
and SCS may even report "optimal", which the checks then reject).
"""
import itertools
import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from design.polytopic.polytope import vertices, weighted_sum

LMI_MARGIN = 1e-7
DEFAULT_SOLVER = "CLARABEL"


class SynthesisError(ValueError):
    """The synthesis failed or its result does not pass the checks."""


class LMIInfeasibleError(SynthesisError):
    """The LMIs of Eqs. (21)-(22) have no solution."""


def weight_factor(Q):
    """H with Q = H^T H, shape (rank Q, n)."""
    Q = np.asarray(Q, dtype=float)
    w, V = np.linalg.eigh(0.5 * (Q + Q.T))
    if w.min() < -1e-12 * max(1.0, abs(w).max()):
        raise SynthesisError(f"Q: must be positive semidefinite (smallest eigenvalue {w.min():.3g})")
    keep = w > 1e-12 * max(1.0, w.max())
    return (np.sqrt(w[keep])[:, None] * V[:, keep].T)


def _check_weights(Q, R, n, m):
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    if Q.shape != (n, n):
        raise SynthesisError(f"Q: must be {n} x {n}, got {Q.shape}")
    if R.shape != (m, m):
        raise SynthesisError(f"R: must be {m} x {m}, got {R.shape}")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        raise SynthesisError("Q, R: hold NaN or infinite entries")
    if np.linalg.eigvalsh(0.5 * (R + R.T)).min() <= 0:
        raise SynthesisError("R: must be positive definite")
    return Q, R


def lmi_blocks(Ai, Bi, Ei, Mi, Aj, Bj, Ej, Mj, X, H, Rinv, pair):
    """The matrix of LMI (21) (pair False, i = j) or (22) (pair True), from numpy arrays or cvxpy expressions.

    Returns a nested list of blocks for ``np.block`` / ``cp.bmat``.
    """
    if not pair:
        G = Ai @ X @ Ei.T - Bi @ Mi
        HX = H @ X @ Ei.T
        Ms, k = Mi, 1.0
    else:
        G = Ai @ X @ Ej.T - Bi @ Mj + Aj @ X @ Ei.T - Bj @ Mi
        HX = H @ X @ (Ei + Ej).T
        Ms, k = Mi + Mj, 2.0
    q, m = H.shape[0], Rinv.shape[0]
    return [[G + G.T, HX.T, Ms.T],
            [HX, -k * np.eye(q), np.zeros((q, m))],
            [Ms, np.zeros((m, q)), -k * Rinv]]


@dataclass
class GainScheduledFeedback:
    """The result of :func:`synthesize_gain_scheduled`: F(theta) anywhere in the box (Eq. 23).

    Attributes
    ----------
    name : str
    polytope : PolytopicModel, the design model (in the transformed variables if Tx, Tu are given)
    X : ndarray (n, n); M : ndarray (2^g, m, n)
    Tx, Tu : callables theta -> matrix, or None (identity)
    Q, R : weights of the LMIs
    cost_bound : float, lambda_max(X^-1), the guaranteed-cost bound for |x~0| = 1
    solver, status : str; solve_time : float, s
    checks : dict, results of the post-solve checks
    """
    name: str
    polytope: object
    X: np.ndarray
    M: np.ndarray
    Tx: object = None
    Tu: object = None
    Q: np.ndarray = None
    R: np.ndarray = None
    cost_bound: float = float("nan")
    solver: str = ""
    status: str = ""
    solve_time: float = 0.0
    checks: dict = field(default_factory=dict)

    def transformed_gain(self, theta):
        """F~(theta) = M(theta) E(theta)^-T X^-1, shape (m, n)."""
        w = self.polytope.weights(theta)
        M = weighted_sum(w, self.M)
        E = weighted_sum(w, self.polytope.E)
        return np.linalg.solve(self.X, np.linalg.solve(E, M.T)).T     # M E^-T X^-1 (X symmetric)

    def gain(self, theta):
        """F(theta) = T_u F~ T_x^-1 (Eq. 23), the gain of u = -F x in the original variables."""
        Ft = self.transformed_gain(theta)
        if self.Tu is not None:
            Ft = self.Tu(theta) @ Ft
        if self.Tx is not None:
            Ft = np.linalg.solve(self.Tx(theta).T, Ft.T).T
        return Ft


def synthesize_gain_scheduled(polytope, Q, R, Tx=None, Tu=None, name="GS", solver=DEFAULT_SOLVER,
                              margin=LMI_MARGIN, n_check=None):
    """Solve LMIs (21)-(22) for ``polytope`` and check the result.

    Parameters
    ----------
    polytope : PolytopicModel (E_i, A_i, B_i), n states, m inputs
    Q : (n, n) positive semidefinite; R : (m, m) positive definite (or scalars for m = 1 / times I)
    Tx, Tu : callables theta -> (n, n), (m, m), optional: the variable
        transformation of Theorem 2, used by :meth:`GainScheduledFeedback.gain`
    name : str, used in messages
    solver : cvxpy solver name (CLARABEL or SCS)
    margin : float, LMIs <= -margin I and X >= margin I
    n_check : int, grid points per parameter for the eigenvalue check
        (default 21 for g <= 2, fewer for more parameters, at least 3)

    Returns
    -------
    GainScheduledFeedback

    Raises
    ------
    LMIInfeasibleError, SynthesisError
    """
    N, n, m = polytope.B.shape
    if np.isscalar(Q):
        Q = Q * np.eye(n)
    if np.isscalar(R):
        R = R * np.eye(m)
    Q, R = _check_weights(Q, R, n, m)
    for label, arr in (("E", polytope.E), ("A", polytope.A), ("B", polytope.B)):
        if not np.all(np.isfinite(arr)):
            raise SynthesisError(f"{name}: vertex matrices {label} hold NaN or infinite entries")
    H = weight_factor(Q)
    Rinv = np.linalg.inv(R)
    X = cp.Variable((n, n), symmetric=True)
    Ms = [cp.Variable((m, n)) for _ in range(N)]
    s = cp.Variable()
    E, A, B = polytope.E, polytope.A, polytope.B
    cons = [X >> s * np.eye(n), s >= margin]
    size = n + H.shape[0] + m
    pairs = [(i, i) for i in range(N)] + list(itertools.combinations(range(N), 2))
    for i, j in pairs:
        L = cp.bmat(lmi_blocks(A[i], B[i], E[i], Ms[i], A[j], B[j], E[j], Ms[j], X, H, Rinv, pair=i != j))
        cons.append(0.5 * (L + L.T) << -margin * np.eye(size))
    prob = cp.Problem(cp.Maximize(s), cons)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():       # "solution may be inaccurate": the checks below decide
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=solver)
    except cp.error.SolverError as err:
        raise SynthesisError(f"{name}: solver {solver} failed ({str(err).splitlines()[0]})") from None
    elapsed = time.perf_counter() - start
    status = prob.status
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or X.value is None:
        if not stability_lmis_feasible(polytope, solver):
            raise LMIInfeasibleError(
                f"{name}: LMIs (21)-(22) are infeasible over the {N} vertices: not even their stability part "
                f"He(A_i X E_j^T - B_i M_j + ...) < 0 has a solution (solver {solver} status {status!r})")
        raise SynthesisError(f"{name}: solver {solver} returned status {status!r} although the stability part "
                             f"of LMIs (21)-(22) is feasible")
    Xv = 0.5 * (X.value + X.value.T)
    Mv = np.array([Mi.value for Mi in Ms])
    checks = _check_lmis(name, polytope, Xv, Mv, H, Rinv, pairs)
    result = GainScheduledFeedback(name=name, polytope=polytope, X=Xv, M=Mv, Tx=Tx, Tu=Tu, Q=Q, R=R,
                                   cost_bound=float(1.0 / np.linalg.eigvalsh(Xv).min()), solver=solver,
                                   status=status, solve_time=elapsed, checks=checks)
    checks.update(check_design_closed_loop(result, n_check))
    return result


def stability_lmis_feasible(polytope, solver=DEFAULT_SOLVER):
    """Is the homogeneous stability part of LMIs (21)-(22) feasible?

    X >= I, He(A_i X E_i^T - B_i M_i) <= -I and He(A_i X E_j^T - B_i M_j +
    A_j X E_i^T - B_j M_i) <= -I: by homogeneity this is feasible exactly when
    the strict inequalities are, and then (21)-(22) with any Q, R are feasible
    too (scale X, M_i down: the quadratic Q, R terms vanish faster). Solvers
    certify its infeasibility reliably, unlike that of (21)-(22) themselves,
    which becomes weak as X -> 0.
    """
    N, n, m = polytope.B.shape
    E, A, B = polytope.E, polytope.A, polytope.B
    X = cp.Variable((n, n), symmetric=True)
    Ms = [cp.Variable((m, n)) for _ in range(N)]
    cons = [X >> np.eye(n)]
    for i, j in [(i, i) for i in range(N)] + list(itertools.combinations(range(N), 2)):
        if i == j:
            G = A[i] @ X @ E[i].T - B[i] @ Ms[i]
        else:
            G = A[i] @ X @ E[j].T - B[i] @ Ms[j] + A[j] @ X @ E[i].T - B[j] @ Ms[i]
        cons.append(G + G.T << -np.eye(n))
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=solver)
    except cp.error.SolverError:
        return True            # undecided: do not claim infeasibility
    return prob.status not in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


def _check_lmis(name, polytope, X, M, H, Rinv, pairs):
    w = np.linalg.eigvalsh(X)
    if w.min() <= 0:
        raise SynthesisError(f"{name}: the solver's X is not positive definite (smallest eigenvalue {w.min():.3g})")
    E, A, B = polytope.E, polytope.A, polytope.B
    worst = -np.inf
    for i, j in pairs:
        L = np.block(lmi_blocks(A[i], B[i], E[i], M[i], A[j], B[j], E[j], M[j], X, H, Rinv, pair=i != j))
        L = 0.5 * (L + L.T)
        top = np.linalg.eigvalsh(L).max()
        scale = np.abs(L).max()
        worst = max(worst, top / scale)
        if not top < 0.0:
            eq = "(21)" if i == j else "(22)"
            where = f"vertex {i + 1}" if i == j else f"vertices {i + 1}, {j + 1}"
            raise SynthesisError(f"{name}: the solver's point violates LMI {eq} at {where} "
                                 f"(largest eigenvalue {top:.3g}, relative {top / scale:.3g})")
    return {"lmi_max_eigenvalue_relative": float(worst), "X_min_eigenvalue": float(w.min())}


def check_grid(parameters, n_check=None):
    """Points for the eigenvalue checks: the vertices and a grid of n_check points per parameter."""
    g = len(parameters)
    if n_check is None:
        n_check = 21 if g <= 2 else max(3, int(round(3000 ** (1.0 / g))))
    axes = [np.linspace(p.lower, p.upper, n_check) for p in parameters]
    grid = np.array(list(itertools.product(*axes)))
    return np.vstack([vertices(parameters), grid])


def spectral_abscissa(A):
    """max Re eig(A)."""
    return float(np.max(np.linalg.eigvals(A).real))


def check_design_closed_loop(result, n_check=None):
    """Closed-loop eigenvalues of the design polytope with F~(theta) at the vertices and a dense grid.

    Raises SynthesisError if any is not in the open left half plane.
    """
    poly = result.polytope
    worst, where = -np.inf, None
    points = check_grid(poly.parameters, n_check)
    for theta in points:
        E, A, B = poly.matrices(theta)
        a = spectral_abscissa(np.linalg.solve(E, A - B @ result.transformed_gain(theta)))
        if a > worst:
            worst, where = a, theta
    if not worst < 0.0:
        at = ", ".join(f"{p.name} = {v:.6g}" for p, v in zip(poly.parameters, where))
        raise SynthesisError(f"{result.name}: closed loop of the design model is not stable at {at} "
                             f"(largest real part {worst:.3g}) although the solver reported {result.status!r}")
    return {"design_closed_loop_max_real_part": float(worst), "design_closed_loop_checked_points": len(points)}


def lqr_gain(A, B, Q, R):
    """Continuous LQR gain F (u = -F x) for x' = A x + B u, cost integral of x^T Q x + u^T R u.

    Raises SynthesisError if the Riccati equation has no stabilising solution
    or the closed loop is not stable.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n, m = B.shape
    if np.isscalar(Q):
        Q = Q * np.eye(n)
    if np.isscalar(R):
        R = R * np.eye(m)
    Q, R = _check_weights(Q, R, n, m)
    try:
        P = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise SynthesisError(f"LQR: no stabilising Riccati solution ({err})") from None
    F = np.linalg.solve(R, B.T @ P)
    a = spectral_abscissa(A - B @ F)
    if not a < 0:
        raise SynthesisError(f"LQR: closed loop not stable (largest real part {a:.3g})")
    return F
