"""Time responses of the quasi-LPV models against the nonlinear longitudinal model (Shin, Figs. 5-6).

Nonlinear model
---------------
The direct 6-DOF equations (:meth:`models.rigid_body.RigidBodyModel.derivatives`)
restricted to x = [V, alpha, q, theta]: beta = p = r = phi = 0 and the lateral
surfaces at zero (they stay there by symmetry), the density held at the
design altitude of the grid (the 4-state longitudinal model of the paper has
no altitude state).

Quasi-LPV models between grid points
------------------------------------
Each grid point k carries the affine model F_k(x, u) = A_k (x - x_ref,k) +
B_k (u - u_ref,k). At a state with scheduling parameters (V, alpha) inside a
cell of the grid, the derivative is the bilinear blend of the cell's four
corner models,

    dx/dt = sum_c w_c(V, alpha) F_c(x, u),   w = bilinear weights in (V, alpha),

i.e. A, B and the offsets A_k x_ref,k + B_k u_ref,k are all interpolated
bilinearly (with one reference for all points, as in the single-reference
model, this is exactly the bilinear interpolation of A and B). At a grid
point the blend is that point's model. Outside the box the parameters are
clamped to it (constant extrapolation) and the response reports
``left_grid``.

The theta column. The grid stores A(x1) with its gravity column at theta =
theta_r (Eq. 76: the tangent). For the function-substitution models the
simulation by default evaluates that column EXACTLY at the current theta
(the divided difference of :mod:`models.matrix_form`; theta then acts as a
third, state-scheduled parameter of that one column only), so each corner
model equals the nonlinear model at its grid point for any q, theta, u and
only the (V, alpha) interpolation error remains. ``theta_column="frozen"``
keeps the stored column (the paper's Eq. 76 approximation, error about g
(theta - theta_r)^2 / 2 in V-dot); for FASER's elevator manoeuvre (theta
swings +-20 deg) that approximation, not the interpolation, dominates the
error. The Jacobian set is linear in theta by definition and always frozen.

Manoeuvres (defaults; SI at the interface)
------------------------------------------
Initial state [V alpha q theta] = [67 ft/s, 6 deg, 0, 6 deg] = [20.4216 m/s,
0.10472 rad, 0, 0.10472 rad]; baseline input: the level trim at 67 ft/s
(thrust free). ``thrust_doublet``: T_trim + 0.5 T_trim on [1, 6) s,
T_trim - 0.5 T_trim on [6, 11) s, then T_trim. ``elevator_up_down``:
elevator 2 deg up (trailing edge up, -2 deg) on [1, 4) s, 2 deg down on
[4, 7) s, then trim. 30 s, sampled every 0.02 s; RK45 with rtol 1e-8,
integrated piecewise between the input switching times.
"""
import bisect
import math

import numpy as np
from scipy.integrate import solve_ivp

from models import matrix_form as mf
from models.matrix_form import GRAVITY

from design.qlpv.grid import STATE_NAMES, direct_derivative
from design.flight.trim import trim

FT = 0.3048
INITIAL_STATE = np.array([67.0 * FT, math.radians(6.0), 0.0, math.radians(6.0)])
T_FINAL = 30.0
SAMPLE_DT = 0.02
RTOL, ATOL = 1e-8, 1e-10
MANOEUVRES = ("thrust_doublet", "elevator_up_down")
THETA_COLUMNS = ("exact", "frozen")


class GridInterpolator:
    """Bilinear blending of the grid models (module docstring).

    Parameters
    ----------
    q : QuasiLPVModel
    theta_column : {"exact", "frozen"}, optional
        "exact" (default for the function-substitution models shin and
        single-reference): each corner's theta column is the exact gravity
        divided difference of :func:`models.matrix_form.longitudinal_matrices`
        at the current theta, so every corner model equals the nonlinear
        model at its own grid point for every q, theta and input;
        "frozen" (always for the Jacobian set): the stored column at theta_r
        (Eq. 76, the first-order Taylor term), as in the paper.
    """

    def __init__(self, q, theta_column=None):
        if theta_column is None:
            theta_column = "frozen" if q.method == "jacobian" else "exact"
        if theta_column not in THETA_COLUMNS:
            raise ValueError(f"theta_column: must be one of {THETA_COLUMNS}, got {theta_column!r}")
        if theta_column == "exact" and q.method == "jacobian":
            raise ValueError("theta_column: the Jacobian set is linear in theta by definition (Eq. 8); use 'frozen'")
        self.theta_column = theta_column
        self.speeds = q.grid.speeds
        self.alphas = q.grid.alphas
        self._speed_points = [float(v) for v in self.speeds]
        self._alpha_points = [float(a) for a in self.alphas]
        nV, nA = len(self.speeds), len(self.alphas)
        self.A = q.A.reshape(nV, nA, 4, 4)
        self.B = q.B.reshape(nV, nA, 4, 4)
        self.x_ref = q.x_ref.reshape(nV, nA, 4)
        self.u_ref = q.u_ref.reshape(nV, nA, 4)
        self.x1 = q.grid.x1.reshape(nV, nA, 2)
        self.left_grid = False

    def _cell(self, axis, points, value):
        """(i, fraction) of ``value`` in the sorted grid ``axis`` (ndarray; ``points``: the same as a list), clamped.

        ``bisect_right`` on the list finds the index ``np.searchsorted(axis, v, side="right")`` does, without
        numpy's cost per scalar call (the blended derivative calls this twice per right-hand side)."""
        v = min(max(value, axis[0]), axis[-1])
        if v != value:
            self.left_grid = True
        i = min(max(bisect.bisect_right(points, v) - 1, 0), len(axis) - 2)
        return i, (v - axis[i]) / (axis[i + 1] - axis[i])

    def corners(self, V, alpha):
        """[(i, j, weight)] of the four corners of the cell of (V, alpha) (clamped to the grid)."""
        i, s = self._cell(self.speeds, self._speed_points, V)
        j, r = self._cell(self.alphas, self._alpha_points, alpha)
        return ((i, j, (1 - s) * (1 - r)), (i + 1, j, s * (1 - r)), (i, j + 1, (1 - s) * r),
                (i + 1, j + 1, s * r))

    def corner_matrix(self, i, j, theta):
        """A of grid point (i, j), with the theta column at ``theta`` when theta_column == "exact"."""
        A = self.A[i, j]
        if self.theta_column == "frozen":
            return A
        A = A.copy()
        V, alpha = self.x1[i, j]
        theta_r = self.x_ref[i, j, 3]
        a0, D = alpha - theta_r, theta - theta_r
        s1, c1 = float(mf.S1(D)), float(mf.C1(D))
        A[0, 3] = GRAVITY * (math.sin(a0) * c1 - math.cos(a0) * s1)
        A[1, 3] = GRAVITY * (math.cos(a0) * c1 + math.sin(a0) * s1) / V
        return A

    def derivative(self, x, u):
        """dx/dt of the blended model at state x (4,), input u (4,)."""
        out = np.zeros(4)
        for i, j, w in self.corners(x[0], x[1]):
            if w == 0.0:
                continue
            A = self.corner_matrix(i, j, x[3])
            out += w * (A @ (x - self.x_ref[i, j]) + self.B[i, j] @ (u - self.u_ref[i, j]))
        return out


def baseline(model, altitude=0.0, speed=INITIAL_STATE[0]):
    """Trim input [T, de, das, dfs] at ``speed`` (level flight, thrust free)."""
    p = trim(model, float(speed), float(altitude), 0.0, thrust_limit="none")
    return np.array([p.thrust, p.elevator, 0.0, 0.0]), p


def manoeuvre(name, u0, amplitude=None):
    """Input schedule: (function t -> u (4,), switching times, description)."""
    if name == "thrust_doublet":
        dT = 0.5 * u0[0] if amplitude is None else float(amplitude)

        def u(t):
            out = u0.copy()
            out[0] += dT if 1.0 <= t < 6.0 else (-dT if 6.0 <= t < 11.0 else 0.0)
            return out
        return u, (1.0, 6.0, 11.0), f"thrust doublet +-{dT:.3g} N (1-6 s up, 6-11 s down)"
    if name == "elevator_up_down":
        de = math.radians(2.0) if amplitude is None else float(amplitude)

        def u(t):
            out = u0.copy()
            out[1] += -de if 1.0 <= t < 4.0 else (de if 4.0 <= t < 7.0 else 0.0)
            return out
        return u, (1.0, 4.0, 7.0), f"elevator {math.degrees(de):.3g} deg up (1-4 s) then down (4-7 s)"
    raise ValueError(f"manoeuvre: must be one of {MANOEUVRES}, got {name!r}")


def simulate(rhs, x0, u_of_t, switches, t_final=T_FINAL, dt=SAMPLE_DT):
    """Integrate dx/dt = rhs(x, u(t)) piecewise between input switches; returns (t (M,), X (M, 4))."""
    t_out = np.arange(0.0, t_final + 0.5 * dt, dt)
    bounds = [0.0] + [s for s in switches if 0.0 < s < t_final] + [t_final]
    X = np.empty((t_out.size, len(x0)))
    x = np.asarray(x0, dtype=float)
    for a, b in zip(bounds[:-1], bounds[1:]):
        u = u_of_t(0.5 * (a + b))
        sel = (t_out >= a) & ((t_out < b) | (b == t_final))
        te = t_out[sel]
        with_end = te.size == 0 or te[-1] < b
        if with_end:
            te = np.append(te, b)
        sol = solve_ivp(lambda _t, y: rhs(y, u), (a, b), x, method="RK45", rtol=RTOL, atol=ATOL, t_eval=te)
        if sol.status != 0:
            raise ValueError(f"simulation: integration failed at t = {sol.t[-1]:.3f} s: {sol.message}")
        X[sel] = sol.y.T[:-1] if with_end else sol.y.T
        x = sol.y[:, -1]
    return t_out, X


def compare_responses(models, name, x0=None, amplitude=None, t_final=T_FINAL, theta_column=None):
    """Simulate the nonlinear model and every quasi-LPV model for one manoeuvre.

    Parameters
    ----------
    models : dict {label: QuasiLPVModel} (all on the same grid)
    name : "thrust_doublet" or "elevator_up_down"
    theta_column : None (each model's default, see :class:`GridInterpolator`), "exact" or "frozen";
        a label ending in ":frozen" / ":exact" overrides it for that model

    Returns
    -------
    dict: t (M,), u (M, 4), nonlinear (M, 4), responses {label: (M, 4)}, errors {label: {"max": [4],
    "rms": [4]}} (SI units, states V, alpha, q, theta), left_grid {label: bool}, description
    """
    grid = next(iter(models.values())).grid
    u0, _ = baseline(grid.model, grid.altitude)
    x0 = INITIAL_STATE.copy() if x0 is None else np.asarray(x0, dtype=float)
    u_of_t, switches, text = manoeuvre(name, u0, amplitude)
    t, X_nl = simulate(lambda x, u: direct_derivative(grid, x, u), x0, u_of_t, switches, t_final)
    out = {"manoeuvre": name, "description": text, "t": t, "u": np.array([u_of_t(s) for s in t]),
           "x0": x0, "u0": u0, "nonlinear": X_nl, "responses": {}, "errors": {}, "left_grid": {}}
    for label, q in models.items():
        mode = label.rsplit(":", 1)[1] if ":" in label and label.rsplit(":", 1)[1] in THETA_COLUMNS \
            else theta_column
        interp = GridInterpolator(q, None if q.method == "jacobian" else mode)
        _, X = simulate(interp.derivative, x0, u_of_t, switches, t_final)
        err = X - X_nl
        out["responses"][label] = X
        out["errors"][label] = {"max": np.abs(err).max(axis=0).tolist(),
                                "rms": np.sqrt(np.mean(err ** 2, axis=0)).tolist()}
        out["left_grid"][label] = interp.left_grid
    return out
