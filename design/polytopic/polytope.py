"""Exact polytopic models of descriptor LPV systems (Fujimori, Theorems 1 and 2, Eqs. 6-14).

A descriptor LPV system (Eq. 1)

    E(theta) x' = A(theta) x + B(theta) u,   theta = (theta_1, ..., theta_g),
    theta_j in [lower_j, upper_j]                                  (Eq. 3)

whose matrices are affine in each scalar function f_j(theta_j) when the
other parameters are held fixed (assumption a1-i) equals, with no error, the
polytopic model (Eq. 6)

    sum_i alpha_i(theta) E_i x' = sum_i alpha_i(theta) (A_i x + B_i u),
    [E_i A_i B_i] = [E A B](theta^i),  theta^i the 2^g vertices,

with alpha_i(theta) = prod_j phi_j(theta_j) and phi_j either the lower
weight (f_j(upper) - f_j(theta_j)) / (f_j(upper) - f_j(lower)) or the upper
weight (f_j(theta_j) - f_j(lower)) / (f_j(upper) - f_j(lower)) (Eqs. 8-10);
this needs f_j(lower) != f_j(upper) (assumption a1-ii).

Notes on the paper's statement (each checked by a test):

* (a1-i) as written, and the proof's Eq. (A.1) A = X + sum_j f_j Y_j, is the
  purely affine form. The aircraft matrices of Eq. (38) are not of that form:
  their entries hold products rho(H) V. The product weights (Eq. 8)
  reproduce any *multi-affine* function (affine in each f_j separately) exactly,
  which is what Eq. (38) is, so this module checks multi-affinity.
* Eq. (7) asks alpha_i >= 0, and (A.3) states it "holds in the parameter
  box". That is only true when f_j stays between its end values on
  [lower_j, upper_j] (e.g. f_j monotone); f(theta) = theta^2 on [-1, 2]
  satisfies (a1-i), (a1-ii) and gives negative weights. It is checked here
  as a third condition (named "Eq. (7)").

Vertex order: vertex i (0-based) has theta_j = upper_j where bit (g - 1 - j)
of i is set, i.e. the first parameter is the most significant bit. For g = 2
this is the paper's order (H_lo, V_lo), (H_lo, V_hi), (H_hi, V_lo), (H_hi, V_hi).

Theorem 2 (Eqs. 11-14) is :meth:`DescriptorLPV.transformed`: with
x = T_x(theta) x~ and u = T_u(theta) u~ the system becomes
E T_x x~' = A T_x x~ + B T_u u~ (Eq. 12); a gain F~ of the transformed system
gives F = T_u F~ T_x^-1 (Eq. 14) for the original one.

Bad input raises :class:`PolytopeError`; a failed assumption raises its
subclass :class:`Theorem1AssumptionError`. Messages are one line naming the
assumption, the matrix and the parameter.
"""
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

MULTIAFFINE_RTOL = 1e-9
WEIGHT_TOL = 1e-12
N_AFFINITY_BASES = 3          # random base points per parameter for the (a1-i) check
AFFINITY_FRACTIONS = (0.23, 0.61, 0.87)
N_WEIGHT_SAMPLES = 201        # samples of theta_j for the Eq. (7) check
E_CONDITION_LIMIT = 1e12


class PolytopeError(ValueError):
    """Bad definition of a scheduling parameter or an LPV system."""


class Theorem1AssumptionError(PolytopeError):
    """An assumption of Theorem 1 fails: (a1-i), (a1-ii), Eq. (7) or E nonsingular."""


@dataclass(frozen=True)
class SchedulingParameter:
    """One varying parameter theta_j with its range and its function f_j.

    Attributes
    ----------
    name : str, e.g. "H"
    lower, upper : float, range (Eq. 3), lower < upper, in ``unit``
    function : callable float -> float, f_j
    function_name : str, e.g. "rho(H)" (messages, JSON)
    unit : str
    """
    name: str
    lower: float
    upper: float
    function: object = field(compare=False)
    function_name: str = ""
    unit: str = ""

    def __post_init__(self):
        for label, v in (("lower", self.lower), ("upper", self.upper)):
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise PolytopeError(f"{self.name}: {label} bound must be a finite number, got {v!r}")
        if not self.lower < self.upper:
            raise PolytopeError(f"{self.name}: lower bound {self.lower} must be below upper bound {self.upper}")
        if not callable(self.function):
            raise PolytopeError(f"{self.name}: function must be callable")

    def f(self, value):
        return float(self.function(value))

    @property
    def label(self):
        return self.function_name or f"f({self.name})"

    def phi(self, value):
        """(lower weight, upper weight) of Eqs. (9)-(10) at theta_j = value."""
        f_lo, f_hi = self.f(self.lower), self.f(self.upper)
        upper_w = (self.f(value) - f_lo) / (f_hi - f_lo)
        return 1.0 - upper_w, upper_w


def _as_theta(parameters, theta):
    theta = np.asarray(theta, dtype=float).reshape(-1)
    if theta.size != len(parameters):
        raise PolytopeError(f"theta: expected {len(parameters)} values "
                            f"({', '.join(p.name for p in parameters)}), got {theta.size}")
    if not np.all(np.isfinite(theta)):
        raise PolytopeError("theta: holds NaN or infinite values")
    return theta


class DescriptorLPV:
    """E(theta) x' = A(theta) x + B(theta) u (Eq. 1).

    Parameters
    ----------
    matrices : callable theta (g,) -> (E (n, n), A (n, n), B (n, m))
    parameters : sequence of SchedulingParameter, g of them
    state_names, input_names : sequence of str, optional
    """

    def __init__(self, matrices, parameters, state_names=None, input_names=None):
        self._matrices = matrices
        self.parameters = tuple(parameters)
        if not self.parameters:
            raise PolytopeError("parameters: at least one scheduling parameter is needed")
        E, A, B = self(self.center)
        self.n, self.m = B.shape
        self.state_names = tuple(state_names) if state_names else tuple(f"x{i}" for i in range(self.n))
        self.input_names = tuple(input_names) if input_names else tuple(f"u{i}" for i in range(self.m))

    @property
    def g(self):
        return len(self.parameters)

    @property
    def center(self):
        return np.array([0.5 * (p.lower + p.upper) for p in self.parameters])

    def __call__(self, theta):
        """(E, A, B) at theta, float arrays."""
        theta = _as_theta(self.parameters, theta)
        E, A, B = (np.atleast_2d(np.asarray(M, dtype=float)) for M in self._matrices(theta))
        n = A.shape[0]
        if E.shape != (n, n) or A.shape != (n, n) or B.shape[0] != n:
            raise PolytopeError(f"matrices: shapes E {E.shape}, A {A.shape}, B {B.shape} do not fit together")
        return E, A, B

    def state_space(self, theta):
        """(E^-1 A, E^-1 B) at theta."""
        E, A, B = self(theta)
        return np.linalg.solve(E, A), np.linalg.solve(E, B)

    def transformed(self, Tx, Tu):
        """Theorem 2, Eq. (12): the system in x = T_x x~, u = T_u u~.

        Parameters
        ----------
        Tx : callable theta -> (n, n), Tu : callable theta -> (m, m), nonsingular

        Returns
        -------
        DescriptorLPV with E T_x, A T_x, B T_u.
        """
        def matrices(theta):
            E, A, B = self(theta)
            return E @ Tx(theta), A @ Tx(theta), B @ Tu(theta)
        names = tuple(f"{s}~" for s in self.state_names), tuple(f"{u}~" for u in self.input_names)
        return DescriptorLPV(matrices, self.parameters, *names)


def vertices(parameters):
    """The 2^g vertices theta^i (Eq. 4), shape (2^g, g), in the module's vertex order."""
    bounds = [(p.lower, p.upper) for p in parameters]
    return np.array([[bounds[j][b] for j, b in enumerate(bits)]
                     for bits in itertools.product((0, 1), repeat=len(parameters))])


def vertex_weights(parameters, theta):
    """alpha_i(theta) of Eqs. (8)-(10), shape (2^g,), in the vertex order of :func:`vertices`.

    Raises PolytopeError for theta outside the box (there the weights are not
    a convex combination and nothing of Theorem 1 holds).
    """
    theta = _as_theta(parameters, theta)
    for p, t in zip(parameters, theta):
        tol = 1e-9 * (p.upper - p.lower)
        if not p.lower - tol <= t <= p.upper + tol:
            raise PolytopeError(f"theta: {p.name} = {t:g} {p.unit} is outside the box [{p.lower:g}, {p.upper:g}]")
    phis = [p.phi(t) for p, t in zip(parameters, theta)]
    return np.array([math.prod(phis[j][b] for j, b in enumerate(bits))
                     for bits in itertools.product((0, 1), repeat=len(parameters))])


def weighted_sum(w, X):
    """sum_i w_i X_i for weights w (k,) and matrices X (k, ...), shape X.shape[1:].

    The product ``np.tensordot(w, X, axes=1)`` computes (the same numbers: one ``np.dot`` of w as a row and X
    flattened), without its set-up per call; the gains and matrices are evaluated per grid point and time step.
    """
    w, X = np.asarray(w), np.asarray(X)
    return np.dot(w.reshape(1, w.size), X.reshape(X.shape[0], -1)).reshape(X.shape[1:])


@dataclass
class PolytopicModel:
    """sum_i alpha_i E_i x' = sum_i alpha_i (A_i x + B_i u)  (Eq. 6 / Eq. 19).

    Attributes
    ----------
    parameters : tuple of SchedulingParameter
    vertices : ndarray (2^g, g)
    E, A : ndarray (2^g, n, n); B : ndarray (2^g, n, m)
    kind : str, "descriptor" (Theorem 1) or "state-space" (E_i = I, vertex interpolation)
    """
    parameters: tuple
    vertices: np.ndarray
    E: np.ndarray
    A: np.ndarray
    B: np.ndarray
    kind: str = "descriptor"

    @property
    def n_vertices(self):
        return self.vertices.shape[0]

    def weights(self, theta):
        return vertex_weights(self.parameters, theta)

    def matrices(self, theta):
        """(E, A, B) = sum_i alpha_i(theta) (E_i, A_i, B_i)."""
        w = self.weights(theta)
        return weighted_sum(w, self.E), weighted_sum(w, self.A), weighted_sum(w, self.B)

    def state_space(self, theta):
        """(E^-1 A, E^-1 B) of the interpolated matrices at theta."""
        E, A, B = self.matrices(theta)
        return np.linalg.solve(E, A), np.linalg.solve(E, B)


def check_assumptions(lpv, seed=0):
    """Check Theorem 1's assumptions for ``lpv``; raise on the first that fails.

    Checks, in order: (a1-ii) f_j(lower) != f_j(upper); Eq. (7) the weights
    phi_j stay in [0, 1] on the range; E(theta) nonsingular at the vertices and
    the sample points; (a1-i) each of E, A, B is affine in f_j(theta_j) with
    the other parameters fixed (at random points, seeded: deterministic).

    Raises
    ------
    Theorem1AssumptionError
        One line naming the assumption, matrix, parameter and where it fails.
    """
    params = lpv.parameters
    for j, p in enumerate(params):
        f_lo, f_hi = p.f(p.lower), p.f(p.upper)
        if not (math.isfinite(f_lo) and math.isfinite(f_hi)):
            raise Theorem1AssumptionError(f"Theorem 1 (a1-ii): {p.label} is not finite at the ends of "
                                          f"{p.name} in [{p.lower:g}, {p.upper:g}]")
        if abs(f_hi - f_lo) <= 1e-12 * max(abs(f_lo), abs(f_hi), 1e-300):
            raise Theorem1AssumptionError(
                f"Theorem 1 (a1-ii) fails: {p.label} takes the same value {f_lo:g} at both ends of "
                f"{p.name} in [{p.lower:g}, {p.upper:g}]")
        for t in np.linspace(p.lower, p.upper, N_WEIGHT_SAMPLES):
            lo_w, hi_w = p.phi(t)
            if min(lo_w, hi_w) < -WEIGHT_TOL:
                raise Theorem1AssumptionError(
                    f"Theorem 1 Eq. (7) fails: a weight of {p.label} is negative ({min(lo_w, hi_w):.3g}) at "
                    f"{p.name} = {t:g}; {p.label} must stay between its end values on [{p.lower:g}, {p.upper:g}]")
    rng = np.random.default_rng(seed)
    lows = np.array([p.lower for p in params])
    highs = np.array([p.upper for p in params])
    for v in vertices(params):
        _check_nonsingular(lpv, v)
    for j, p in enumerate(params):
        for _ in range(N_AFFINITY_BASES):
            base = lows + rng.random(len(params)) * (highs - lows)
            ends = []
            for bound in (p.lower, p.upper):
                th = base.copy()
                th[j] = bound
                ends.append(lpv(th))
            for frac in AFFINITY_FRACTIONS:
                th = base.copy()
                th[j] = p.lower + frac * (p.upper - p.lower)
                lo_w, hi_w = p.phi(th[j])
                actual = lpv(th)
                _check_nonsingular(lpv, th, actual[0])
                for name, M, M_lo, M_hi in zip("EAB", actual, ends[0], ends[1]):
                    interp = lo_w * M_lo + hi_w * M_hi
                    scale = np.abs(M_lo).max() + np.abs(M_hi).max() + 1e-300
                    err = np.abs(M - interp)
                    if err.max() > MULTIAFFINE_RTOL * scale:
                        r, c = np.unravel_index(int(np.argmax(err)), err.shape)
                        where = ", ".join(f"{q.name} = {t:.6g}" for q, t in zip(params, th))
                        raise Theorem1AssumptionError(
                            f"Theorem 1 (a1-i) fails: {name}(theta) is not affine in {p.label} (parameter "
                            f"{p.name}): at {where} entry ({r + 1}, {c + 1}) differs from the vertex "
                            f"interpolation by {err[r, c]:.3g}")


def _check_nonsingular(lpv, theta, E=None):
    E = lpv(theta)[0] if E is None else E
    cond = np.linalg.cond(E)
    if not cond < E_CONDITION_LIMIT:
        where = ", ".join(f"{q.name} = {t:.6g}" for q, t in zip(lpv.parameters, theta))
        raise Theorem1AssumptionError(f"Theorem 1: E(theta) is singular at {where} (condition number {cond:.3g})")


def descriptor_polytope(lpv, check=True):
    """Theorem 1: the exact polytopic model (Eq. 6) of ``lpv``.

    Parameters
    ----------
    lpv : DescriptorLPV (typically already transformed, Eq. 12)
    check : bool, run :func:`check_assumptions` first (default True)

    Returns
    -------
    PolytopicModel, kind "descriptor"
    """
    if check:
        check_assumptions(lpv)
    V = vertices(lpv.parameters)
    mats = [lpv(v) for v in V]
    return PolytopicModel(lpv.parameters, V, np.array([m[0] for m in mats]), np.array([m[1] for m in mats]),
                          np.array([m[2] for m in mats]), kind="descriptor")


def state_space_polytope(lpv):
    """The state-space polytopic model: E_i = I, A_i = E^-1 A and B_i = E^-1 B at the vertices.

    Interpolated with the same weights alpha_i as :func:`descriptor_polytope`
    (only assumption a1-ii and Eq. 7 are needed). It equals the LPV system at
    the vertices and in general not inside (Fujimori's GS-ss design model).
    """
    for p in lpv.parameters:
        f_lo, f_hi = p.f(p.lower), p.f(p.upper)
        if abs(f_hi - f_lo) <= 1e-12 * max(abs(f_lo), abs(f_hi), 1e-300):
            raise Theorem1AssumptionError(
                f"Theorem 1 (a1-ii) fails: {p.label} takes the same value {f_lo:g} at both ends of {p.name}")
    V = vertices(lpv.parameters)
    for v in V:
        _check_nonsingular(lpv, v)
    ss = [lpv.state_space(v) for v in V]
    n = lpv.n
    return PolytopicModel(lpv.parameters, V, np.array([np.eye(n)] * len(V)), np.array([s[0] for s in ss]),
                          np.array([s[1] for s in ss]), kind="state-space")
