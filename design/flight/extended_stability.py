"""Extended local stability of the longitudinal motion (Shin, Definition 2, Eqs. 4-5; Section 5.4).

Scheduling variables x1 = (V, alpha); the rest of the longitudinal state is
x2 = (q, theta). The equilibrium set E is the level-flight trim locus at one
altitude (thrust a free input, ``thrust_limit="none"``), by default 16 speeds
over the paper's envelope 15.24-60.96 m/s (50-200 ft/s). A grid covers the
box V x alpha = [15.24, 60.96] m/s x [0.5, 10] deg (Eq. 45), most of it off
the locus. For each grid point x1_bar:

1. **Reference (Eq. 4).** x1_r = argmin over E of ||W (x1_bar - x1_hat)||_2
   with, by default, W = I in SI units (1 s/m on V, 1/rad on alpha): one m/s
   of speed weighs as much as one radian (57 deg) of alpha, so every grid
   point takes a reference of nearby speed and the test perturbs alpha about
   the trim of (nearly) its own speed. :func:`box_weight` gives the other
   natural choice, diag(1 / (V range), 1 / (alpha range)), which makes both
   axes unit-free fractions of the envelope (see the result below for why it
   is not the default). Any 2 x 2 matrix (or 2-vector, taken as a
   diagonal) may be passed. Ties go to the lowest equilibrium index (the
   paper notes the minimiser need not be unique).
2. **Simulation.** From x(0) = [V_bar, alpha_bar, q_r, theta_r] (beta = p =
   r = phi = psi = 0, position zero, altitude the trim altitude) with the
   constant input u_r of the reference, the full 12-state nonlinear model
   :meth:`models.rigid_body.RigidBodyModel.derivatives` is integrated by
   :func:`scipy.integrate.solve_ivp` (LSODA, rtol 1e-8, atol 1e-9) up to
   ``t_final`` (300 s). The lateral states stay exactly zero by symmetry (the
   aerodynamics have no lateral terms at zero sideslip, rates and lateral
   surfaces and Jxy = Jyz = 0); each point reports the largest lateral value
   seen. The altitude is integrated too (the honest nonlinear model, density
   follows h), but the convergence test uses (V, alpha, q, theta) only.
3. **Test (Eq. 5).** With the weighted deviation

       z = [(V - V_r) / V_r,  alpha - alpha_r,  (q - q_r) * 1 s,  theta - theta_r]

   (speed as a fraction of the reference speed, angles in rad, pitch rate in
   rad/s times one second) and the 2-norm, the point is *stable*
   (extended-locally stable about its reference) when ||z(t)|| < epsilon for
   all t in [T, t_final]; defaults epsilon = 0.01 (1 % of speed, 0.57 deg)
   and T = ``settle_time`` = 200 s.

Why epsilon = 0.01 and not smaller: with a constant input the aircraft has
a one-parameter family of equilibria, not one point. Elevator fixes alpha
(Cm = 0), lift then fixes the dynamic pressure and thrust = drag gives
gamma = 0 at *any* altitude, so x_eq(h) = x_r except V_eq(h) = V_r
sqrt(rho(h_r) / rho(h)) (residual below 1e-12; checked in the tests). A trajectory ends
at whatever altitude its transient leaves it; from the top corner of the box
(60.96 m/s, 10 deg) FASER loses 56 m, which moves the final speed by 0.27 %
of V_r. epsilon = 0.01 is well above that offset while still 1 % / 0.6 deg;
a point whose altitude drift is large enough to move the limit by more than
epsilon is reported as ``converged_elsewhere``.

Why T = 200 s, t_final = 300 s: the phugoid is lightly damped at low speed
(real part -0.024 1/s at 15.24 m/s, zeta about 0.035, time constant 42 s).
With references of nearby speed the slowest grid point gets below epsilon
after 95 s; with :func:`box_weight` some points at 20-25 m/s are referred to the
15.24 m/s trim and need up to 196 s (just inside T: a shorter T would call
them ``not_converged``). The dwell [T, t_final] of 100 s is more than 10
phugoid periods at the low-speed end and 14 time constants of the slowest
mode at the top end.

Statuses (:data:`STATUSES`):

``stable``
    ||z|| < epsilon on [T, t_final] (directly, or by the certificate below).
``converged_elsewhere``
    settles (stays within ``settle_fraction * epsilon`` of its end state over
    [T, t_final]), or is certified to settle, at a point farther than epsilon
    from the reference.
``diverged``
    leaves the box V >= 5 m/s, |alpha| <= 30 deg (terminal event), or its
    error envelope grows (max ||z|| over [T, t_final] above its max over
    [0, T]).
``not_converged``
    none of the above by t_final (still moving, or below epsilon only after T).
``failed``
    the simulation could not be completed: alpha left the data range of the
    aerodynamic model (``model.aero.alpha_range``, terminal event), the
    solver failed, or the model raised (e.g. altitude outside the ISA range).

Cost and the early stop. A full 300 s run costs about 0.1 s per point with
LSODA (9 s for 10 x 10; RK45 needs 41 s: the short period, eigenvalues up
to -19 +- 15j 1/s, limits its step over the whole horizon). With
``early_stop`` (default) each run stops, after ``min_time`` = 10 s, once a
linearised-energy certificate shows that the rest is a small decaying
transient (6 s for 10 x 10). With A the longitudinal Jacobian at the
reference in the z coordinates, :func:`quadratic_lyapunov` gives P > 0 and
mu > 0 with d/dt (z^T P z) <= -mu z^T P z (P from the real modal basis, so
mu is twice the slowest real part). The run stops when
z_c^T P z_c <= lambda_min(P) (kappa epsilon)^2, kappa = ``certify_fraction``
= 0.5, where z_c is the deviation from the *moving* equilibrium x_eq(h)
above (so the altitude drift does not keep the trajectory out of the
ellipse). In the linearisation z_c^T P z_c then only decreases, so
afterwards ||z_c|| <= kappa epsilon exp(-mu t / 2). That bounds the
remaining altitude change, |dh| <= 2 sqrt(2) V_r kappa epsilon / mu (3-5 m
for FASER), hence the remaining drift of the equilibrium, d_s <= 0.5
|dln rho/dh| |dh| (about 2e-4). With s(h) = V_eq(h) / V_r - 1 at the stop,
||z|| stays below kappa epsilon + |s| + d_s for the rest of time: when that
is below epsilon the point is stable (if it got below epsilon by T), when
|s| - d_s >= epsilon it converges elsewhere, and in between the run goes on
to t_final. This is a linearised argument (the certified ellipse lies in
the ball ||z|| <= 0.005, where the quadratic terms are negligible), not a
proof; ``early_stop=False`` runs every point to t_final. On the FASER 10 x 10
grid both modes give the same status and the same time to converge at
every point (checked on a 3 x 3 grid in the tests).

Result for FASER at sea level on the 10 x 10 grid: with the default W (SI
identity) all 100 grid points are stable (slowest converges at 95 s). With
:func:`box_weight`, 90 of 100 are stable; 10 at high speed and high alpha
(V >= 30 m/s, alpha >= 7.9 deg) are not. They are not a local instability: the unit-free W makes the 9.5 deg
alpha range as long as the 45.72 m/s speed range, so these points take the
low-speed equilibria 1 or 2 (15.24, 18.29 m/s; alpha 9.7, 6.9 deg) as their
reference, and the elevator and thrust trimmed for 15-18 m/s, held at 30-56
m/s, pitch the aircraft into a zoom climb or a loop: V falls below 5 m/s
(``diverged``) or alpha passes -3 deg over the top (``failed``, end of the
aerodynamic data) within 4-13 s. With W weighting speed more (W = I in SI
units, or the speed weight ten times the alpha weight) every point takes a
reference of nearby speed and all 100 are stable (slowest 95 s). The
slowest stable point with :func:`box_weight` converges at 196 s, just inside T.
"""
import math
import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_lyapunov

from models.atmosphere import density
from models.rigid_body import IDX

from design.flight.linearize import linearization_record
from design.flight.locus import PAPER_SPEED_RANGE
from design.common.progress import ProgressBar
from design.flight.trim import trim

RESULT_FORMAT = "extended-stability"
RESULT_VERSION = 1
STATUSES = ("stable", "converged_elsewhere", "diverged", "not_converged", "failed")

PAPER_ALPHA_RANGE = (math.radians(0.5), math.radians(10.0))   # Eq. 45, rad
DEFAULT_GRID = (10, 10)          # (n speeds, n alphas)
DEFAULT_N_EQUILIBRIA = 16
DEFAULT_EPSILON = 0.01
DEFAULT_T_FINAL = 300.0          # s
DEFAULT_SETTLE_TIME = 200.0      # s, T of Eq. 5
DEFAULT_MIN_TIME = 10.0          # s, no early stop before this
DEFAULT_CERTIFY_FRACTION = 0.5   # kappa
DEFAULT_SETTLE_FRACTION = 0.1
DEFAULT_METHOD = "LSODA"
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-9
DEFAULT_SAMPLE_DT = 0.05         # s, sampling of the error for Eq. 5
BOX_MIN_SPEED = 5.0              # m/s
BOX_MAX_ALPHA = math.radians(30.0)
Q_TIME_SCALE = 1.0               # s, pitch-rate weight in the error norm

CHECK_STATES = ("V", "alpha", "q", "theta")
LATERAL_STATES = ("beta", "p", "r", "phi", "psi", "east")
_CHECK = [IDX[s] for s in CHECK_STATES]
_LATERAL = [IDX[s] for s in LATERAL_STATES]
_V, _ALPHA, _Q, _THETA, _H = IDX["V"], IDX["alpha"], IDX["q"], IDX["theta"], IDX["h"]


# --------------------------------------------------------------------------- Eq. 4

def equilibrium_set(model, altitude=0.0, n=DEFAULT_N_EQUILIBRIA, speed_range=PAPER_SPEED_RANGE):
    """The set E: ``n`` level-flight trims (``thrust_limit="none"``) at ``altitude`` over ``speed_range``.

    Returns a list of :class:`design.flight.trim.TrimPoint`; raises TrimError where no trim exists.
    """
    return [trim(model, float(V), float(altitude), 0.0, thrust_limit="none")
            for V in np.linspace(speed_range[0], speed_range[1], int(n))]


def default_weight(speed_range=PAPER_SPEED_RANGE, alpha_range=PAPER_ALPHA_RANGE):
    """The default W of Eq. 4: the identity in SI units (1 s/m on V, 1/rad on alpha).

    The ranges are accepted for a common signature with :func:`box_weight` and not used.
    """
    return np.eye(2)


def box_weight(speed_range=PAPER_SPEED_RANGE, alpha_range=PAPER_ALPHA_RANGE):
    """W = diag(1 / (V range), 1 / (alpha range)), in 1/(m/s) and 1/rad: unit-free axes."""
    return np.diag([1.0 / (speed_range[1] - speed_range[0]), 1.0 / (alpha_range[1] - alpha_range[0])])


def _as_weight(W):
    W = np.asarray(W, dtype=float)
    if W.shape == (2,):
        W = np.diag(W)
    if W.shape != (2, 2) or not np.all(np.isfinite(W)):
        raise ValueError(f"W: must be a finite 2 x 2 matrix or 2-vector, got shape {W.shape}")
    return W


def assign_references(grid_x1, equilibria_x1, W=None):
    """Eq. 4: index of the equilibrium nearest each grid point in the W-weighted 2-norm.

    Parameters
    ----------
    grid_x1 : array (N, 2), (V m/s, alpha rad) of the grid points
    equilibria_x1 : array (M, 2), (V, alpha) of the equilibria
    W : (2, 2) or (2,), optional; :func:`default_weight` when omitted

    Returns
    -------
    ndarray (N,) of int; ties go to the lowest index.
    """
    W = default_weight() if W is None else _as_weight(W)
    grid_x1 = np.atleast_2d(np.asarray(grid_x1, dtype=float))
    eq = np.atleast_2d(np.asarray(equilibria_x1, dtype=float))
    diff = grid_x1[:, None, :] - eq[None, :, :]          # (N, M, 2)
    dist = np.linalg.norm(diff @ W.T, axis=2)            # ||W d|| for each pair
    return np.argmin(dist, axis=1)


# --------------------------------------------------------------------------- Eq. 5

def error_scale(V_ref):
    """Diagonal of D with z = D (x_lon - x_lon_r): (1/V_r, 1, 1 s, 1) for (V, alpha, q, theta)."""
    return np.array([1.0 / V_ref, 1.0, Q_TIME_SCALE, 1.0])


def weighted_error(X, x_ref):
    """z of the module docstring for states X (..., 12) against the reference state x_ref (12,)."""
    X = np.asarray(X, dtype=float)
    d = X[..., _CHECK] - np.asarray(x_ref, dtype=float)[_CHECK]
    return d * error_scale(x_ref[_V])


def classify_trajectory(t, z, epsilon=DEFAULT_EPSILON, settle_time=DEFAULT_SETTLE_TIME,
                        t_final=DEFAULT_T_FINAL, certificate=None, termination=None, message=None,
                        settle_fraction=DEFAULT_SETTLE_FRACTION):
    """Status of one sampled trajectory (the decision rules of the module docstring).

    Parameters
    ----------
    t : array (N,), s, increasing, from 0
    z : array (N, 4), weighted deviations from the reference (:func:`weighted_error`)
    epsilon, settle_time (T of Eq. 5), t_final : float
    certificate : dict, optional
        From the early stop: ``upper`` bounds ||z|| for all times after the
        record, ``limit_lower`` bounds the error of the limit from below.
    termination : None, "box", "data_range", "solver" or "error"
        Why the record ended early, if it did not end by a certificate or at t_final.
    message : str, optional, carried into the result

    Returns
    -------
    dict: status, final_error, max_error, time_to_converge_s (None unless
    stable or converging after T), message
    """
    t = np.asarray(t, dtype=float)
    z = np.atleast_2d(np.asarray(z, dtype=float))
    err = np.linalg.norm(z, axis=1)
    out = {"final_error": float(err[-1]), "max_error": float(err.max()), "time_to_converge_s": None,
           "message": message}
    if termination in ("data_range", "solver", "error"):
        return dict(out, status="failed")
    if termination == "box":
        return dict(out, status="diverged")
    if termination is not None:
        raise ValueError(f"termination: unknown {termination!r}")
    above = np.nonzero(err >= epsilon)[0]
    if above.size == 0:
        t_conv = float(t[0])
    elif above[-1] + 1 < t.size:
        t_conv = float(t[above[-1] + 1])
    else:
        t_conv = None                      # still outside at the end of the record
    if certificate is not None:
        if certificate["upper"] < epsilon and t_conv is not None:
            status = "stable" if t_conv <= settle_time else "not_converged"
            return dict(out, status=status, time_to_converge_s=t_conv)
        if certificate["limit_lower"] >= epsilon:
            return dict(out, status="converged_elsewhere")
        # inconclusive certificate: fall through to the trajectory rules
    if t[-1] < t_final - 1e-9 * max(1.0, t_final):
        return dict(out, status="failed", message=message or f"record ends at {t[-1]:g} s < t_final")
    if t_conv is not None and err[-1] < epsilon:
        status = "stable" if t_conv <= settle_time else "not_converged"
        return dict(out, status=status, time_to_converge_s=t_conv)
    late = t >= settle_time
    if not np.any(late):
        late[-1] = True
    spread = np.linalg.norm(z[late] - z[-1], axis=1).max()
    if err[-1] >= epsilon and spread < settle_fraction * epsilon:
        return dict(out, status="converged_elsewhere")
    early = ~late
    if np.any(early) and err[late].max() > err[early].max():
        return dict(out, status="diverged")
    return dict(out, status="not_converged")


# --------------------------------------------------------------------------- simulation

def quadratic_lyapunov(A, max_condition=1e6):
    """A quadratic Lyapunov function z^T P z of z-dot = A z and its guaranteed decay rate.

    P = T^-T T^-1 with T the real modal basis of A (for a complex pair
    sigma +- i omega the columns Re v, Im v of the unit eigenvector): in modal
    coordinates every block is normal, so z^T P z decays at twice the slowest
    real part and P is well conditioned along the slow modes (the Lyapunov
    solution of A^T P + P A = -I is not: there the slow, lightly damped
    phugoid makes the level set thin in the phugoid directions). Falls back
    to that solution when T is ill conditioned (repeated eigenvalues).

    Returns
    -------
    (P, mu): P (n, n) symmetric positive definite and mu > 0 with
    d/dt (z^T P z) <= -mu z^T P z; (None, None) when A is not Hurwitz.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    lam, vec = np.linalg.eig(A)
    if not np.all(lam.real < 0.0):
        return None, None
    cols, used = [], np.zeros(n, bool)
    for k in np.argsort(-lam.imag):
        if used[k]:
            continue
        used[k] = True
        v = vec[:, k] / np.linalg.norm(vec[:, k])
        if abs(lam[k].imag) > 1e-12 * max(1.0, abs(lam[k])):
            cols += [v.real, v.imag]
            mate = int(np.argmin(np.where(used, np.inf, np.abs(lam - np.conj(lam[k])))))
            used[mate] = True
        else:
            cols.append(v.real)
    T = np.column_stack(cols) if len(cols) == n else None
    if T is not None and np.linalg.cond(T) < max_condition:
        Ti = np.linalg.inv(T)
        P = Ti.T @ Ti
    else:
        P = solve_continuous_lyapunov(A.T, -np.eye(n))
    P = 0.5 * (P + P.T)
    Q = -(A.T @ P + P @ A)
    L = np.linalg.cholesky(P)
    Li = np.linalg.inv(L)
    mu = float(np.linalg.eigvalsh(Li @ Q @ Li.T)[0])
    if not mu > 0.0:
        return None, None
    return P, mu


class _Reference:
    """Quantities of one equilibrium the simulations need."""

    def __init__(self, model, point, epsilon, certify_fraction):
        self.point = point
        self.x = point.x.copy()
        self.u = point.u.copy()
        self.V = float(point.x[_V])
        self.rho = density(point.altitude)
        lin = linearization_record(model, point)
        A = np.array(lin["A_lon"])
        self.eigenvalues = np.linalg.eigvals(A)
        self.locally_stable = bool(np.all(self.eigenvalues.real < 0.0))
        self.P = None
        if self.locally_stable:
            D = error_scale(self.V)
            P, mu = quadratic_lyapunov((A * D[:, None]) / D[None, :])
            if P is not None:
                self.P, self.decay_rate = P, mu
                self.level = np.linalg.eigvalsh(P)[0] * (certify_fraction * epsilon) ** 2
                # ||z_c|| <= kappa eps exp(-mu t / 2) after the stop, |h-dot| <= sqrt(2) V_r ||z_c||.
                self.dh_bound = 2.0 * math.sqrt(2.0) * self.V * certify_fraction * epsilon / mu
                h = point.altitude
                dlnrho = abs(math.log(density(h + 1.0)) - math.log(density(h - 1.0))) / 2.0
                self.drift_bound = 0.5 * dlnrho * self.dh_bound
                self.kappa_eps = certify_fraction * epsilon

    def speed_offset(self, h):
        """s(h) = V_eq(h) / V_r - 1, the equilibrium speed at altitude h for the same input."""
        return math.sqrt(self.rho / density(h)) - 1.0

    def energy(self, x):
        """z_c^T P z_c about the moving equilibrium x_eq(h)."""
        s = self.speed_offset(x[_H])
        zc = np.array([(x[_V] - self.V) / self.V - s, x[_ALPHA] - self.x[_ALPHA],
                       (x[_Q] - self.x[_Q]) * Q_TIME_SCALE, x[_THETA] - self.x[_THETA]])
        return float(zc @ self.P @ zc)


def _event(fun):
    fun.terminal = True
    return fun


def simulate_point(model, x1_bar, ref, *, t_final=DEFAULT_T_FINAL, settle_time=DEFAULT_SETTLE_TIME,
                   epsilon=DEFAULT_EPSILON, early_stop=True, min_time=DEFAULT_MIN_TIME,
                   certify_fraction=DEFAULT_CERTIFY_FRACTION, method=DEFAULT_METHOD, rtol=DEFAULT_RTOL,
                   atol=DEFAULT_ATOL, sample_dt=DEFAULT_SAMPLE_DT, keep_trajectory=False):
    """Simulate one grid point from x(0) = [x1_bar, x2_r] with u = u_r and classify it.

    Parameters
    ----------
    model : RigidBodyModel
    x1_bar : (V m/s, alpha rad)
    ref : TrimPoint, the reference equilibrium (or a prepared ``_Reference``)
    keep_trajectory : bool, add ``t`` (N,) and ``x`` (N, 12) sample arrays to the result

    Returns
    -------
    dict: the :func:`classify_trajectory` fields plus t_end_s, certified,
    final_altitude_m, max_abs_lateral, nfev, and ``limit_speed_offset``
    (s(h) at the end)
    """
    _check_options(epsilon, t_final, settle_time, min_time, certify_fraction, sample_dt)
    if not isinstance(ref, _Reference):
        ref = _Reference(model, ref, epsilon, certify_fraction)
    x0 = ref.x.copy()
    x0[_V], x0[_ALPHA] = float(x1_bar[0]), float(x1_bar[1])
    u = ref.u
    a_lo, a_hi = model.aero.alpha_range

    def rhs(_t, x):
        return model.derivatives(x, u)

    box_speed = _event(lambda _t, x: x[_V] - BOX_MIN_SPEED)
    box_alpha = _event(lambda _t, x: BOX_MAX_ALPHA - abs(x[_ALPHA]))
    data_lo = _event(lambda _t, x: x[_ALPHA] - a_lo)
    data_hi = _event(lambda _t, x: a_hi - x[_ALPHA])
    failure_events = [box_speed, box_alpha, data_lo, data_hi]
    certify = None
    if early_stop and ref.P is not None:
        certify = _event(lambda _t, x: ref.energy(x) - ref.level)
        certify.direction = -1.0

    ts, xs, steps = [], [], []
    nfev = 0
    termination, message, certificate = None, None, None
    t0, x = 0.0, x0
    stages = [(min(min_time, t_final), False), (t_final, certify is not None)]
    try:
        for t_end, with_cert in stages:
            if t_end <= t0:
                continue
            if with_cert and ref.energy(x) <= ref.level:
                certificate = _certificate(ref, x)
                if _conclusive(certificate, epsilon):
                    break
                certificate, with_cert = None, False
            events = failure_events + ([certify] if with_cert else [])
            sol = solve_ivp(rhs, (t0, t_end), x, method=method, rtol=rtol, atol=atol,
                            dense_output=True, events=events)
            nfev += sol.nfev
            tt = np.append(np.arange(t0, sol.t[-1], sample_dt), sol.t[-1])
            ts.append(tt)
            xs.append(sol.sol(tt).T)
            steps.append(sol.y.T)
            t0, x = float(sol.t[-1]), sol.y[:, -1].copy()
            if sol.status == -1:
                termination, message = "solver", f"solver: {sol.message}"
                break
            if sol.status == 1:
                fired = [i for i, te in enumerate(sol.t_events) if te.size]
                if fired[0] in (0, 1):
                    termination = "box"
                    message = (f"left the box V >= {BOX_MIN_SPEED:g} m/s, |alpha| <= "
                               f"{math.degrees(BOX_MAX_ALPHA):g} deg at t = {t0:.2f} s "
                               f"(V {x[_V]:.2f} m/s, alpha {math.degrees(x[_ALPHA]):.2f} deg)")
                    break
                if fired[0] in (2, 3):
                    termination = "data_range"
                    message = (f"alpha {math.degrees(x[_ALPHA]):.2f} deg left the aerodynamic data range "
                               f"[{math.degrees(a_lo):g}, {math.degrees(a_hi):g}] deg at t = {t0:.2f} s")
                    break
                certificate = _certificate(ref, x)
                if _conclusive(certificate, epsilon):
                    break
                certificate = None   # inconclusive: go on to t_final without the certificate
                stages.append((t_final, False))
    except (ValueError, ArithmeticError) as err:
        termination = "error"
        message = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
    if ts:
        t = np.concatenate(ts)
        X = np.concatenate(xs)
        keep = np.concatenate(([True], np.diff(t) > 0))   # stage boundaries repeat a time
        t, X = t[keep], X[keep]
        S = np.concatenate(steps)
    else:
        t, X, S = np.array([0.0]), x0[None, :], x0[None, :]
    result = classify_trajectory(t, weighted_error(X, ref.x), epsilon, settle_time, t_final,
                                 certificate=certificate, termination=termination, message=message)
    result.update({
        "t_end_s": float(t[-1]), "certified": certificate is not None,
        "final_altitude_m": float(X[-1, _H]),
        "limit_speed_offset": _safe_offset(ref, X[-1, _H]),
        "max_abs_lateral": float(max(np.abs(S[:, _LATERAL]).max(), np.abs(X[:, _LATERAL]).max())),
        "nfev": int(nfev),
    })
    if certificate is not None:
        result["certificate"] = certificate
    if keep_trajectory:
        result["t"], result["x"] = t, X
    return result


def _check_options(epsilon, t_final, settle_time, min_time, certify_fraction, sample_dt):
    """ValueError naming the first bad option."""
    checks = (("epsilon", epsilon, epsilon > 0.0), ("t_final", t_final, t_final > 0.0),
              ("settle_time", settle_time, 0.0 < settle_time < t_final),
              ("min_time", min_time, min_time >= 0.0),
              ("certify_fraction", certify_fraction, 0.0 < certify_fraction < 1.0),
              ("sample_dt", sample_dt, sample_dt > 0.0))
    for name, value, ok in checks:
        if not (ok and math.isfinite(value)):
            raise ValueError(f"{name}: invalid value {value!r} (epsilon > 0, 0 < settle_time < t_final, "
                             f"min_time >= 0, 0 < certify_fraction < 1, sample_dt > 0)")


def _safe_offset(ref, h):
    try:
        return float(ref.speed_offset(h))
    except ValueError:
        return None


def _certificate(ref, x):
    s = abs(ref.speed_offset(x[_H]))
    return {"upper": ref.kappa_eps + s + ref.drift_bound, "limit_lower": s - ref.drift_bound,
            "altitude_bound_m": ref.dh_bound}


def _conclusive(cert, epsilon):
    return cert["upper"] < epsilon or cert["limit_lower"] >= epsilon


# --------------------------------------------------------------------------- the grid

def extended_stability(model, altitude=0.0, grid=DEFAULT_GRID, speed_range=PAPER_SPEED_RANGE,
                       alpha_range=PAPER_ALPHA_RANGE, n_equilibria=DEFAULT_N_EQUILIBRIA, W=None,
                       speeds=None, alphas=None, epsilon=DEFAULT_EPSILON, t_final=DEFAULT_T_FINAL,
                       settle_time=DEFAULT_SETTLE_TIME, early_stop=True, min_time=DEFAULT_MIN_TIME,
                       certify_fraction=DEFAULT_CERTIFY_FRACTION, method=DEFAULT_METHOD, rtol=DEFAULT_RTOL,
                       atol=DEFAULT_ATOL, sample_dt=DEFAULT_SAMPLE_DT, progress=True):
    """Definition 2 over a V x alpha grid; returns the JSON-ready result dict.

    Parameters
    ----------
    model : RigidBodyModel
    altitude : float, m, of the equilibria and of every initial state
    grid : (n_speeds, n_alphas), ignored for an axis given explicitly by ``speeds`` / ``alphas``
    speed_range : (m/s, m/s), of both the grid and the equilibria
    alpha_range : (rad, rad), of the grid
    n_equilibria : int, size of E
    W : (2, 2) or (2,), weighting of Eq. 4; :func:`default_weight` of the ranges when omitted
    speeds, alphas : arrays, explicit grid axes (m/s, rad)
    epsilon, t_final, settle_time, early_stop, min_time, certify_fraction, method, rtol, atol,
    sample_dt : see :func:`simulate_point` and the module docstring
    progress : bool, progress bar on stderr

    Returns
    -------
    dict (format ``extended-stability``, version 1): options, equilibria,
    grid, points (one per grid point, speed-major: reference index into
    ``equilibria`` (0-based; the plot numbers them from 1), status,
    final_error, time_to_converge_s, ...), summary (counts per status, runtime).
    """
    start = time.perf_counter()
    _check_options(epsilon, t_final, settle_time, min_time, certify_fraction, sample_dt)
    if int(n_equilibria) != n_equilibria or n_equilibria < 1:
        raise ValueError(f"n_equilibria: must be a positive integer, got {n_equilibria!r}")
    if speeds is None and alphas is None and (int(grid[0]) < 1 or int(grid[1]) < 1):
        raise ValueError(f"grid: both sizes must be at least 1, got {grid!r}")
    W = default_weight(speed_range, alpha_range) if W is None else _as_weight(W)
    speeds = np.linspace(speed_range[0], speed_range[1], int(grid[0])) if speeds is None \
        else np.atleast_1d(np.asarray(speeds, dtype=float))
    alphas = np.linspace(alpha_range[0], alpha_range[1], int(grid[1])) if alphas is None \
        else np.atleast_1d(np.asarray(alphas, dtype=float))
    eq_points = equilibrium_set(model, altitude, n_equilibria, speed_range)
    refs = [_Reference(model, p, epsilon, certify_fraction) for p in eq_points]
    eq_x1 = np.array([[p.speed, p.alpha] for p in eq_points])
    grid_x1 = np.array([[V, a] for V in speeds for a in alphas])
    ref_index = assign_references(grid_x1, eq_x1, W)
    points = []
    bar = ProgressBar(len(grid_x1), "extended stability", stream=sys.stderr if progress else None)
    with bar:
        for k, ((V, a), j) in enumerate(zip(grid_x1, ref_index)):
            res = simulate_point(model, (V, a), refs[j], t_final=t_final, settle_time=settle_time,
                                 epsilon=epsilon, early_stop=early_stop, min_time=min_time,
                                 certify_fraction=certify_fraction, method=method, rtol=rtol, atol=atol,
                                 sample_dt=sample_dt)
            points.append({
                "i_speed": k // len(alphas), "i_alpha": k % len(alphas),
                "speed_m_s": float(V), "alpha_rad": float(a), "alpha_deg": math.degrees(a),
                "reference_index": int(j), "reference_speed_m_s": float(eq_x1[j, 0]),
                "reference_alpha_rad": float(eq_x1[j, 1]), **res})
            bar.update()
    counts = {s: sum(p["status"] == s for p in points) for s in STATUSES}
    conv = [p["time_to_converge_s"] for p in points if p["status"] == "stable"]
    return {
        "format": RESULT_FORMAT, "version": RESULT_VERSION,
        "aircraft": model.data.name, "inertia_set": getattr(model.data, "inertia_set", None),
        "created_by": "design.flight.extended_stability",
        "definition": "Shin (NASA/CR-2007-213926), Definition 2, Eqs. 4-5; Section 5.4",
        "options": {
            "altitude_m": float(altitude), "n_equilibria": len(eq_points),
            "speed_range_m_s": [float(v) for v in speed_range], "alpha_range_rad": [float(a) for a in alpha_range],
            "W": W.tolist(), "W_note": "Eq. 4 in the 2-norm; default diag(1/(V range), 1/(alpha range))",
            "epsilon": epsilon,
            "error_norm": "2-norm of [(V - V_r)/V_r, alpha - alpha_r (rad), (q - q_r) * 1 s (rad/s), "
                          "theta - theta_r (rad)]",
            "t_final_s": t_final, "settle_time_s": settle_time, "early_stop": bool(early_stop),
            "min_time_s": min_time, "certify_fraction": certify_fraction, "method": method,
            "rtol": rtol, "atol": atol, "sample_dt_s": sample_dt,
            "box": {"min_speed_m_s": BOX_MIN_SPEED, "max_abs_alpha_rad": BOX_MAX_ALPHA},
            "aero_alpha_range_rad": [float(v) for v in model.aero.alpha_range],
        },
        "units": {"speed": "m/s", "angles": "rad", "time": "s", "altitude": "m", "thrust": "N"},
        "equilibria": [{
            "index": i, "number": i + 1, "speed_m_s": p.speed, "alpha_rad": p.alpha,
            "alpha_deg": math.degrees(p.alpha), "theta_rad": p.theta, "elevator_rad": p.elevator,
            "thrust_N": p.thrust, "residual_norm": p.residual_norm,
            "lon_eigenvalues": [[float(e.real), float(e.imag)] for e in r.eigenvalues],
            "locally_stable": r.locally_stable} for i, (p, r) in enumerate(zip(eq_points, refs))],
        "grid": {"speed_m_s": speeds.tolist(), "alpha_rad": alphas.tolist(),
                 "alpha_deg": [math.degrees(a) for a in alphas], "order": "speed-major"},
        "points": points,
        "summary": {"n_points": len(points), "counts": counts,
                    "all_stable": counts["stable"] == len(points),
                    "max_time_to_converge_s": max(conv) if conv else None,
                    "max_abs_lateral": max(p["max_abs_lateral"] for p in points),
                    "total_nfev": sum(p["nfev"] for p in points),
                    "runtime_s": time.perf_counter() - start},
    }


def summarize_stability(result):
    """One line for the console."""
    s = result["summary"]
    c = s["counts"]
    others = ", ".join(f"{c[k]} {k}" for k in STATUSES[1:] if c[k])
    tmax = s["max_time_to_converge_s"]
    return (f"extended local stability ({result['aircraft']}, h = {result['options']['altitude_m']:g} m): "
            f"{c['stable']}/{s['n_points']} grid points stable" + (f", {others}" if others else "") +
            (f"; slowest converges in {tmax:.1f} s" if tmax is not None else "") +
            f"; {s['runtime_s']:.1f} s")


# --------------------------------------------------------------------------- plot

_STYLE = {"stable": ("tab:green", "o"), "converged_elsewhere": ("tab:purple", "s"),
          "diverged": ("tab:red", "X"), "not_converged": ("tab:orange", "D"), "failed": ("black", "x")}


def plot_extended_stability(result, outdir, filename="extended_stability.png"):
    """Grid points coloured by status, numbered equilibria along the locus, lines to the references.

    Returns the path written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    eqs = result["equilibria"]
    fig, ax = plt.subplots(figsize=(9.6, 5.6))
    for p in result["points"]:
        ax.plot([p["speed_m_s"], p["reference_speed_m_s"]],
                [p["alpha_deg"], math.degrees(p["reference_alpha_rad"])], "-", color="0.75", lw=0.7, zorder=1)
    for status in STATUSES:
        pts = [p for p in result["points"] if p["status"] == status]
        if pts:
            color, marker = _STYLE[status]
            ax.scatter([p["speed_m_s"] for p in pts], [p["alpha_deg"] for p in pts], c=color, marker=marker,
                       s=28, zorder=3, label=f"{status.replace('_', ' ')} ({len(pts)})")
    ax.plot([e["speed_m_s"] for e in eqs], [e["alpha_deg"] for e in eqs], "-", color="tab:blue", lw=1.0,
            zorder=2, label="equilibrium locus")
    for e in eqs:
        ax.plot(e["speed_m_s"], e["alpha_deg"], "o", ms=13, mfc="white", mec="tab:blue", zorder=4)
        ax.text(e["speed_m_s"], e["alpha_deg"], str(e["number"]), ha="center", va="center", fontsize=7,
                color="tab:blue", zorder=5)
    o = result["options"]
    ax.set_xlabel("airspeed V, m/s")
    ax.set_ylabel("angle of attack alpha, deg")
    ax.set_title(f"Extended local stability (Shin, Def. 2), {result['aircraft']}, h = {o['altitude_m']:g} m\n"
                 f"epsilon = {o['epsilon']:g}, T = {o['settle_time_s']:g} s, t_final = {o['t_final_s']:g} s",
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    path = os.path.join(outdir, filename)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- demo hook

def write_stability_outputs(result, json_path=None, plot_dir=None):
    """Write the result JSON and/or the plot; returns the list of files written."""
    import json
    files = []
    if json_path is not None:
        os.makedirs(os.path.dirname(os.path.abspath(json_path)), exist_ok=True)
        with open(json_path, "w") as fh:
            json.dump(result, fh, indent=1)
        files.append(json_path)
    if plot_dir is not None:
        files.append(plot_extended_stability(result, plot_dir))
    return files


def demo_extended_stability(model, output_dir="build", altitude=0.0, grid=DEFAULT_GRID, progress=True, **options):
    """For ``python -m design demo``: run the test, write
    ``<output_dir>/design/<aircraft>_extended_stability.json`` and
    ``<output_dir>/plots/extended_stability.png``.

    Returns (result, files, summary line).
    """
    result = extended_stability(model, altitude=altitude, grid=grid, progress=progress, **options)
    result["created_by"] = "python -m design demo"
    files = write_stability_outputs(
        result, os.path.join(output_dir, "design", f"{model.data.name}_extended_stability.json"),
        os.path.join(output_dir, "plots"))
    return result, files, summarize_stability(result)
