"""The (V, alpha) grid of the longitudinal quasi-LPV models (Shin, Section 5.4, Eq. 45, Fig. 2).

Envelope and equilibria
-----------------------
The box is Eq. 45: V in [15.24, 60.96] m/s (50-200 ft/s) x alpha in [0.5, 10]
deg. The speed axis has ``n_speeds`` uniform points. The equilibrium set E
(Definition 2) is the level-flight trim at every grid speed, with thrust a
free input (``thrust_limit="none"``, as in the paper: above about 33 m/s the
propeller could not deliver it); the equilibria are numbered 1..n_speeds by
increasing speed (Fig. 2). This is exactly the set
:func:`design.flight.extended_stability.equilibrium_set` builds with ``n =
n_speeds``, so the extended-stability test of the other module uses the
same references.

The alpha axis has ``n_alphas`` points: uniform over the box, then every
INTERIOR node is moved onto the trim alpha of the equilibrium nearest to it
when that trim alpha is less than half a spacing away (each node takes at
most one equilibrium, each equilibrium at most one node, the box ends never
move). The grid points (V_i, alpha_j) whose alpha_j is the trim alpha of the
equilibrium at V_i are equilibria themselves: ``is_reference``. With 20 x 20
this puts 10 of the 20 equilibria on the grid (the locus is steep at low
speed, where every equilibrium gets its own alpha node, and flat above about
40 m/s, where several equilibria share the neighbourhood of one node).

References (Eq. 4)
------------------
Every grid point gets the reference equilibrium
x1_r = argmin_E ||W (x1_bar - x1_hat)||_2 (:func:`design.flight.extended_stability.assign_references`,
ties to the lowest equilibrium number). W defaults to
:func:`design.flight.extended_stability.default_weight`, the identity in SI units
(1 s/m on V, 1/rad on alpha), so that the extended-stability test and this
module assign the same references. With it, and the equilibria at every grid
speed, each grid point's reference is the trim at its OWN speed whenever the
speed spacing exceeds the alpha range in rad (0.166: fewer than 276 speeds),
i.e. x1 - x1_r = (0, alpha - alpha_trim(V)). Any other W (2 x 2 or diagonal
2-vector) can be passed; it is stored in the artifact. A grid point that is
an equilibrium is its own reference.

Matrix form per grid point (Eqs. 11-12)
---------------------------------------
With the reference (x1_r, x2_r, u_r) of a grid point, theta0 = theta_r and
the longitudinal matrix form of :func:`models.matrix_form.longitudinal_matrices`
(exact gravity column by divided differences), the deviation dynamics are

    d/dt x~ = A(x1, theta) x~ + B(x1) u~ + f(x1),   x~ = x - x_r,  u~ = u - u_r,
    f(x1) = A x_r + B u_r + h = d/dt x at (x1, x2_r, u_r)   (Eq. 12),

where x = [V, alpha, q, theta] and the form's last state is theta - theta0 (so
x_r has a zero there). For this model the columns of V and alpha in A are
zero, a34 = 0 and row 4 is [0 0 1 0] at every (x1, theta): the Eq. 46 pattern
holds with the exact form too (tests check it on the grid). Only the theta
column depends on theta (the exact divided difference of the gravity terms);
the grid stores it at theta = theta_r, where it equals Eq. 76 and the
Jacobian column. f_4 = q_r = 0 for level references, so E has a zero fourth
row.
"""
import math
import sys
from dataclasses import dataclass, field

import numpy as np

from models import matrix_form as mf
from models.rigid_body import IDX

from design.flight.extended_stability import PAPER_ALPHA_RANGE, assign_references, default_weight, equilibrium_set
from design.flight.linearize import jacobians, longitudinal
from design.flight.locus import PAPER_SPEED_RANGE
from design.common.progress import ProgressBar

LON_STATE_INDEX = [IDX["V"], IDX["alpha"], IDX["q"], IDX["theta"]]
STATE_NAMES = ("V", "alpha", "q", "theta")
STATE_UNITS = ("m/s", "rad", "rad/s", "rad")
INPUT_NAMES = ("thrust", "elevator", "symmetric_aileron", "symmetric_flap")
INPUT_UNITS = ("N", "rad", "rad", "rad")
MIN_POINTS = 2


class GridError(ValueError):
    """A grid specification that cannot be used; the message names the field."""


@dataclass
class LongitudinalGrid:
    """The grid, its equilibria and references (SI units).

    Attributes
    ----------
    model : RigidBodyModel
    altitude : float, m (density of every matrix)
    speeds : ndarray (nV,), m/s;  alphas : ndarray (nA,), rad
    W : ndarray (2, 2), weight of Eq. 4 (1/(m/s), 1/rad)
    equilibria : list of TrimPoint (nE = nV), numbered 1..nE by speed
    eq_x1 : ndarray (nE, 2), (V, alpha) of the equilibria
    eq_A : ndarray (nE, 4, 4), eq_B : ndarray (nE, 4, 4): longitudinal Jacobians
    x1 : ndarray (N, 2), grid points, speed-major (k = i * nA + j)
    ref_index : ndarray (N,) int, reference equilibrium of each point (0-based)
    is_reference : ndarray (N,) bool, grid point is its own reference
    snapped : dict, alpha node index -> equilibrium index moved onto it
    """
    model: object
    altitude: float
    speeds: np.ndarray
    alphas: np.ndarray
    W: np.ndarray
    equilibria: list
    eq_x1: np.ndarray
    eq_A: np.ndarray
    eq_B: np.ndarray
    x1: np.ndarray
    ref_index: np.ndarray
    is_reference: np.ndarray
    snapped: dict = field(default_factory=dict)

    @property
    def shape(self):
        return (len(self.speeds), len(self.alphas))

    @property
    def n_points(self):
        return self.x1.shape[0]

    def point_index(self, i, j):
        return int(i) * len(self.alphas) + int(j)

    def grid_index(self, k):
        """(i_speed, j_alpha) of flat point k."""
        return divmod(int(k), len(self.alphas))

    def describe_point(self, k):
        i, j = self.grid_index(k)
        V, a = self.x1[k]
        return f"(i={i}, j={j}) V={V:.2f} m/s alpha={math.degrees(a):.2f} deg"


def parse_grid_spec(text):
    """'NVxNALPHA' -> (nV, nA); GridError naming the field otherwise."""
    parts = str(text).lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise GridError(f"grid: expected NVxNALPHA such as 20x20, got {text!r}")
    nV, nA = (int(p) for p in parts)
    if nV < MIN_POINTS or nA < MIN_POINTS:
        raise GridError(f"grid: need at least {MIN_POINTS} points per axis, got {text!r}")
    return nV, nA


def snapped_alpha_axis(n_alphas, alpha_range, trim_alphas):
    """Uniform alpha axis with interior nodes moved onto nearby trim alphas (module docstring).

    Parameters
    ----------
    n_alphas : int; alpha_range : (rad, rad); trim_alphas : array (nE,), rad

    Returns
    -------
    alphas : ndarray (n_alphas,), rad, strictly increasing
    snapped : dict {node index: equilibrium index}
    """
    alphas = np.linspace(alpha_range[0], alpha_range[1], int(n_alphas))
    if n_alphas < 3:
        return alphas, {}
    half = 0.5 * (alphas[1] - alphas[0])
    trim_alphas = np.asarray(trim_alphas, dtype=float)
    interior = np.arange(1, n_alphas - 1)
    dist = np.abs(alphas[interior][:, None] - trim_alphas[None, :])      # (nodes, nE)
    snapped = {}
    for e in np.argsort(np.min(dist, axis=0), kind="stable"):            # closest equilibria first
        r = int(np.argmin(dist[:, e]))
        node = int(interior[r])
        if dist[r, e] < half and node not in snapped and np.argmin(dist[r]) == e:
            snapped[node] = int(e)
    for node, e in snapped.items():
        alphas[node] = trim_alphas[e]
    if np.any(np.diff(alphas) <= 0.0):   # cannot happen with moves below half a spacing; keep the guard
        raise GridError("alphas: snapping produced a non-increasing axis")
    return alphas, snapped


def longitudinal_grid(model, n_speeds=20, n_alphas=20, speed_range=PAPER_SPEED_RANGE,
                      alpha_range=PAPER_ALPHA_RANGE, altitude=0.0, W=None, snap=True, progress=False):
    """Build the grid, the equilibria, their Jacobians and the Eq. 4 references.

    Parameters
    ----------
    model : RigidBodyModel
    n_speeds, n_alphas : int (>= 2)
    speed_range : (m/s, m/s); alpha_range : (rad, rad)
    altitude : float, m
    W : (2, 2) or (2,), weight of Eq. 4; :func:`design.flight.extended_stability.default_weight` when omitted
    snap : bool, move alpha nodes onto trim alphas (module docstring)
    progress : bool, progress bar on stderr

    Returns
    -------
    LongitudinalGrid
    """
    for name, v in (("n_speeds", n_speeds), ("n_alphas", n_alphas)):
        if int(v) != v or v < MIN_POINTS:
            raise GridError(f"{name}: need an integer >= {MIN_POINTS}, got {v!r}")
    for name, rng in (("speed_range", speed_range), ("alpha_range", alpha_range)):
        if not (len(rng) == 2 and all(math.isfinite(float(r)) for r in rng) and rng[0] < rng[1]):
            raise GridError(f"{name}: need (low, high) with low < high, got {rng!r}")
    if speed_range[0] <= 0.0:
        raise GridError(f"speed_range: speeds must be positive, got {speed_range!r}")
    if W is None:
        W = default_weight()
    W = np.asarray(W, dtype=float)
    if W.shape == (2,):
        W = np.diag(W)
    if W.shape != (2, 2) or not np.all(np.isfinite(W)) or abs(np.linalg.det(W)) == 0.0:
        raise GridError(f"W: need a finite nonsingular 2 x 2 weight, got {W.tolist()!r}")
    speeds = np.linspace(speed_range[0], speed_range[1], int(n_speeds))
    equilibria = equilibrium_set(model, altitude, int(n_speeds), speed_range)
    eq_x1 = np.array([[p.speed, p.alpha] for p in equilibria])
    if snap:
        alphas, snapped = snapped_alpha_axis(n_alphas, alpha_range, eq_x1[:, 1])
    else:
        alphas, snapped = np.linspace(alpha_range[0], alpha_range[1], int(n_alphas)), {}
    eq_A = np.empty((len(equilibria), 4, 4))
    eq_B = np.empty((len(equilibria), 4, 4))
    bar = ProgressBar(len(equilibria), "qlpv equilibria", stream=sys.stderr if progress else None)
    with bar:
        for e, p in enumerate(equilibria):
            A, B = jacobians(model, p.x, p.u)
            eq_A[e], eq_B[e] = longitudinal(A, B)
            bar.update()
    x1 = np.array([[V, a] for V in speeds for a in alphas])
    ref_index = assign_references(x1, eq_x1, W)
    is_reference = np.all(x1 == eq_x1[ref_index], axis=1)
    return LongitudinalGrid(model=model, altitude=float(altitude), speeds=speeds, alphas=alphas, W=W,
                            equilibria=equilibria, eq_x1=eq_x1, eq_A=eq_A, eq_B=eq_B, x1=x1,
                            ref_index=np.asarray(ref_index, dtype=int), is_reference=is_reference,
                            snapped=snapped)


@dataclass
class DeviationForm:
    """Eqs. 11-12 at every grid point for a given reference assignment (SI units).

    Attributes
    ----------
    ref_index : ndarray (N,) int
    x_ref : ndarray (N, 4), [V_r, alpha_r, q_r, theta_r]
    u_ref : ndarray (N, 4), [T_r, de_r, das_r, dfs_r]
    A : ndarray (N, 4, 4), matrix form A(x1) with the theta column at theta = theta_r
    B : ndarray (N, 4, 4), B(x1)
    f : ndarray (N, 4), f(x1) of Eq. 12
    x_tilde1 : ndarray (N, 2), x1 - x1_r
    """
    ref_index: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray
    A: np.ndarray
    B: np.ndarray
    f: np.ndarray
    x_tilde1: np.ndarray


def deviation_form(grid, ref_index=None):
    """The matrix form of Eqs. 11-12 at every grid point, w.r.t. ``ref_index`` (default: Eq. 4 references)."""
    ref_index = grid.ref_index if ref_index is None else np.asarray(ref_index, dtype=int)
    eqs = [grid.equilibria[e] for e in ref_index]
    x_ref = np.array([p.x[LON_STATE_INDEX] for p in eqs])
    u_ref = mf.lon_inputs(np.array([p.u for p in eqs]))
    theta_r = x_ref[:, 3]
    V, alpha = grid.x1[:, 0], grid.x1[:, 1]
    A, B, h = mf.longitudinal_matrices(grid.model, V, alpha, theta_r, theta_r, grid.altitude)
    x_form = x_ref.copy()
    x_form[:, 3] = 0.0                                       # the form's last state is theta - theta0
    f = np.einsum("nij,nj->ni", A, x_form) + np.einsum("nij,nj->ni", B, u_ref) + h
    return DeviationForm(ref_index=ref_index, x_ref=x_ref, u_ref=u_ref, A=A, B=B, f=f,
                         x_tilde1=grid.x1 - x_ref[:, :2])


def direct_derivative(grid, x_lon, u_lon):
    """d/dt [V, alpha, q, theta] of the direct 6-DOF model (lateral states zero, h = grid altitude).

    x_lon : (4,) [V, alpha, q, theta]; u_lon : (4,) [T, de, das, dfs] -> ndarray (4,)
    """
    x = np.zeros(12)
    x[LON_STATE_INDEX] = x_lon
    x[IDX["h"]] = grid.altitude
    u = mf.inputs_from_lon_lat(np.asarray(u_lon, dtype=float), np.zeros(3))
    return np.asarray(grid.model.derivatives(x, u))[LON_STATE_INDEX]


def f_direct(grid, form, k):
    """f(x1) of Eq. 12 at grid point k from the direct model (independent of the matrix form)."""
    x = form.x_ref[k].copy()
    x[:2] = grid.x1[k]
    return direct_derivative(grid, x, form.u_ref[k])


def f_jacobian(grid, form, k):
    """df/dx1 (4, 2) at grid point k: the V and alpha columns of the direct model's Jacobian at (x1, x2_r, u_r)."""
    x = np.zeros(12)
    x[LON_STATE_INDEX] = form.x_ref[k]
    x[LON_STATE_INDEX[:2]] = grid.x1[k]
    x[IDX["h"]] = grid.altitude
    u = mf.inputs_from_lon_lat(form.u_ref[k], np.zeros(3))
    A, B = jacobians(grid.model, x, u)
    return longitudinal(A, B)[0][:, :2]
