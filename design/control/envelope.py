"""Envelope-wide flight-path-angle / airspeed tracking controller: one fixed structure, gains on a grid.

Why this structure
------------------
Interpolating the state-space matrices of independently designed dynamic
controllers (the H-infinity design of :mod:`design.control.hinf` at several
trims) is not safe: their states have no common meaning, so a blend of two
stabilising controllers need not stabilise, and a balanced realisation can
switch sign between neighbours. Here every grid point has the *same*
structure with states that mean the same thing everywhere: proportional
feedback of the measured longitudinal state deviations plus integral action
on the two tracking errors (an LQI design), see
:mod:`design.control.envelope_schedule` for the control law. Its gains are
static, they vary smoothly with (V, h) (the Riccati solution is analytic in
the plant data), and they are interpolated bilinearly. The only dynamic
states are the two integrators, which have the same meaning at every point,
so scheduling does not rotate any controller state. The claim that the loop
stays stable between grid points is checked, not assumed:
:func:`frozen_eigenvalues` evaluates the interpolated gains with the
aircraft linearised at every point of a dense grid (finer than the design
grid, including the mid-cells), actuator and engine lags included.

Design at each grid point (V_i, h_j), level trim (thrust free, as the
polytopic design region of :mod:`design.polytopic` is "level flight within
full throttle"):

* plant: the longitudinal Jacobian (V, alpha, q, theta; thrust, elevator),
  rigid body only (the elevator's 8 Hz and the engine's 0.2 s lags are in
  the check, not in the design: they are not measured states);
* augmented with xi' = [gamma - gamma_ref, V - speed_ref];
* LQR with Bryson weights ``DEFAULT_WEIGHTS`` (largest acceptable values of
  each state and control).

Everything is SI (m/s, rad, rad/s, N, m, s).
"""
import math

import numpy as np

from design.control.envelope_schedule import ENVELOPE_FORMAT, ENVELOPE_VERSION, INPUTS, OUTPUTS, STATE_ORDER
from models.rigid_body import GRAVITY, IDX as RB_IDX, UIDX

DEFAULT_REGION = {"speed_m_s": (15.0, 34.0), "altitude_m": (0.0, 3000.0)}
DEFAULT_SPEEDS = tuple(float(v) for v in np.linspace(15.0, 34.0, 9))
DEFAULT_ALTITUDES = (0.0, 1000.0, 2000.0, 3000.0)
DEFAULT_WEIGHTS = {
    "state_max": {"V_m_s": 1.0, "alpha_rad": 0.1, "q_rad_s": 0.5, "theta_rad": 0.05,
                  "gamma_integral_rad_s": 0.05, "speed_integral_m_s_s": 3.0},
    "control_max": {"thrust_N": 4.0, "elevator_rad": 0.1},
    "why": "Bryson's rule, Q = diag(1/x_max^2), R = diag(1/u_max^2): the integral weights set the tracking "
           "speed and the overshoot the integrators cause (tighter integral weights, 0.01 rad s and 1 m s, "
           "settle gamma in 1-2 s but overshoot it by 40-60 %; these settle gamma in 3-5 s with 13-25 %, speed in "
           "about 12 s with 15 %); 4 N of thrust (a third of the cruise "
           "thrust) and 0.1 rad of elevator count as large",
}
#: Reference prefilter: two equal first-order lags in series per reference (s); see
#: design.control.envelope_schedule.EnvelopeController (keeps reference steps from throwing the elevator).
PREFILTER_S = {"gamma": 0.5, "speed": 1.0}
MIN_DECAY = 0.01     # 1/s: every frozen closed-loop eigenvalue must have real part below -MIN_DECAY


class EnvelopeDesignError(ValueError):
    """The envelope design failed; one-line message naming the grid point or option."""


def _merged(weights):
    W = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DEFAULT_WEIGHTS.items()}
    for k, v in (weights or {}).items():
        if k not in ("state_max", "control_max"):
            raise EnvelopeDesignError(f"weights.{k}: unknown weight; known: state_max, control_max")
        W[k].update(v)
    return W


def longitudinal_plant(rigid_body, speed, altitude):
    """Level trim and the rigid-body longitudinal Jacobian at (speed m/s, altitude m).

    Returns
    -------
    point : TrimPoint
    A : ndarray (4, 4), states V, alpha, q, theta
    B : ndarray (4, 2), inputs thrust (N), elevator (rad)
    """
    from design.flight.linearize import jacobians
    from design.flight.trim import TrimError, trim
    try:
        point = trim(rigid_body, speed, altitude, 0.0, thrust_limit="none")
    except TrimError as err:
        raise EnvelopeDesignError(f"trim at {speed:g} m/s, {altitude:g} m: {err}") from None
    A12, B12 = jacobians(rigid_body, point.x, point.u)
    idx = [RB_IDX[s] for s in ("V", "alpha", "q", "theta")]
    A = A12[np.ix_(idx, idx)]
    B = B12[np.ix_(idx, [UIDX["thrust"], UIDX["elevator"]])]
    return point, A, B


def augmented(A, B):
    """Plant with the integrators: states STATE_ORDER, (A_a (6, 6), B_a (6, 2))."""
    Aa = np.zeros((6, 6))
    Aa[:4, :4] = A
    Aa[4, 3], Aa[4, 1] = 1.0, -1.0        # gamma - gamma_ref = (theta - theta_t) - (alpha - alpha_t)
    Aa[5, 0] = 1.0                        # V - speed_ref
    Ba = np.zeros((6, 2))
    Ba[:4] = B
    return Aa, Ba


def lqi_gain(A, B, weights=None):
    """LQI gain K (2, 6) for u = -K [e; xi] (rows thrust, elevator; columns STATE_ORDER)."""
    from scipy.linalg import solve_continuous_are
    W = _merged(weights)
    s, c = W["state_max"], W["control_max"]
    Q = np.diag([1.0 / v ** 2 for v in (s["V_m_s"], s["alpha_rad"], s["q_rad_s"], s["theta_rad"],
                                         s["gamma_integral_rad_s"], s["speed_integral_m_s_s"])])
    R = np.diag([1.0 / c["thrust_N"] ** 2, 1.0 / c["elevator_rad"] ** 2])
    Aa, Ba = augmented(A, B)
    P = solve_continuous_are(Aa, Ba, Q, R)
    return np.linalg.solve(R, Ba.T @ P)


def loop_matrix(A, B, K, actuator_bandwidth, engine_time_constant):
    """Closed-loop A (8, 8) with the actuator lags: states [V, alpha, q, theta, delta_e, T, xi_gamma, xi_V].

    Parameters
    ----------
    A : (4, 4), B : (4, 2) (thrust, elevator), K : (2, 6)
    actuator_bandwidth : rad/s (elevator first-order lag), engine_time_constant : s
    """
    wa, tau = float(actuator_bandwidth), float(engine_time_constant)
    M = np.zeros((8, 8))
    M[:4, :4] = A
    M[:4, 4] = B[:, 1]        # elevator position
    M[:4, 5] = B[:, 0]        # thrust
    M[6, 3], M[6, 1] = 1.0, -1.0
    M[7, 0] = 1.0
    sel = [0, 1, 2, 3, 6, 7]  # the controller's state vector [e; xi] inside the loop state
    # engine: T' = (T_cmd - T) / tau ; elevator: de' = wa (de_cmd - de); commands = -K [e; xi]
    M[5, 5] = -1.0 / tau
    M[4, 4] = -wa
    M[5, sel] += -K[0] / tau
    M[4, sel] += -wa * K[1]
    return M


def design_envelope_controller(rigid_body, speeds=DEFAULT_SPEEDS, altitudes=DEFAULT_ALTITUDES, weights=None,
                               region=None, progress=None):
    """LQI gains and level trims on the (speed, altitude) grid -> ``envelope-controller`` artifact dict.

    Parameters
    ----------
    rigid_body : RigidBodyModel
    speeds : sequence (nV >= 2), m/s, increasing; altitudes : sequence (nh >= 2), m, increasing
    weights : dict, overrides of DEFAULT_WEIGHTS
    region : dict with ``speed_m_s``, ``altitude_m`` (low, high), default: the grid's span
    progress : ProgressBar or None

    Returns
    -------
    dict, the artifact (JSON-ready)
    """
    speeds = [float(v) for v in speeds]
    altitudes = [float(h) for h in altitudes]
    for name, grid in (("speeds", speeds), ("altitudes", altitudes)):
        if len(grid) < 2 or any(b <= a for a, b in zip(grid, grid[1:])):
            raise EnvelopeDesignError(f"{name}: needs at least two increasing values, got {grid}")
    region = region or {"speed_m_s": (speeds[0], speeds[-1]), "altitude_m": (altitudes[0], altitudes[-1])}
    nV, nh = len(speeds), len(altitudes)
    K = np.zeros((nV, nh, 2, 6))
    alpha0, de0, T0 = (np.zeros((nV, nh)) for _ in range(3))
    from models.propulsion import Propulsion
    data = rigid_body.data
    propulsion = Propulsion(data)
    worst = -math.inf
    for i, V in enumerate(speeds):
        for j, h in enumerate(altitudes):
            point, A, B = longitudinal_plant(rigid_body, V, h)
            K[i, j] = lqi_gain(A, B, weights)
            ev = np.linalg.eigvals(loop_matrix(A, B, K[i, j], data.actuator_bandwidth, data.engine_time_constant))
            if not ev.real.max() < -MIN_DECAY:
                raise EnvelopeDesignError(f"grid point {V:g} m/s, {h:g} m: closed loop with the actuator lags has "
                                          f"eigenvalue {ev[np.argmax(ev.real)]:.4g} (needs Re < -{MIN_DECAY})")
            worst = max(worst, float(ev.real.max()))
            alpha0[i, j], de0[i, j], T0[i, j] = point.alpha, point.elevator, point.thrust
            if progress is not None:
                progress.update()
    W = _merged(weights)
    return {
        "format": ENVELOPE_FORMAT, "version": ENVELOPE_VERSION, "name": "envelope_lqi_gamma_speed",
        "description": (f"Envelope-wide gamma/speed tracking controller of {data.name}: LQI (proportional state "
                        f"feedback + integral action on the gamma and speed errors) designed on a {nV} x {nh} "
                        f"grid of level trims, gains and trim feedforward interpolated bilinearly in (V, h); "
                        f"see design.control.envelope_schedule for the control law"),
        "aircraft": data.name, "created_by": "design.control.envelope",
        "region": {k: [float(v) for v in region[k]] for k in ("speed_m_s", "altitude_m")},
        "grid": {"speed_m_s": speeds, "altitude_m": altitudes},
        "inputs": [n for n, _, _ in INPUTS], "input_units": [u for _, u, _ in INPUTS],
        "outputs": [n for n, _, _ in OUTPUTS], "output_units": [u for _, u, _ in OUTPUTS],
        "state_order": list(STATE_ORDER),
        "gains": K.tolist(),
        "prefilter_s": dict(PREFILTER_S),
        "trim_tables": {"alpha_rad": alpha0.tolist(), "elevator_rad": de0.tolist(), "thrust_N": T0.tolist(),
                        "gamma_rad": 0.0, "thrust_limit": "none (level trims; thrust free)"},
        "constants": {"mass_kg": float(rigid_body.mass), "g_m_s2": GRAVITY,
                      "actuator_bandwidth_rad_s": float(data.actuator_bandwidth),
                      "engine_time_constant_s": float(data.engine_time_constant),
                      "throttle_max": propulsion.throttle_max, "throttle_cut_in": propulsion.throttle_cut_in},
        "weights": W,
        "checks": {"grid_points_max_real_eigenvalue": worst, "min_decay_required": MIN_DECAY},
    }


def frozen_eigenvalues(rigid_body, artifact, speeds, altitudes, progress=None):
    """Frozen-parameter closed-loop eigenvalues with the interpolated gains on a (speed, altitude) grid.

    At each point: level trim, rigid-body Jacobian, the artifact's gain K(V, h)
    interpolated as the FMU does it, the elevator and engine lags of the
    aircraft data; eigenvalues of :func:`loop_matrix`.

    Returns
    -------
    dict with ``speed_m_s`` (nV,), ``altitude_m`` (nh,), ``max_real`` (nV, nh) 1/s,
    ``min_damping`` (nV, nh), ``eigenvalues`` (nV, nh, 8) complex
    """
    from design.control.envelope_schedule import EnvelopeSchedule
    sched = EnvelopeSchedule(artifact)
    data = rigid_body.data
    nV, nh = len(speeds), len(altitudes)
    eig = np.zeros((nV, nh, 8), dtype=complex)
    for i, V in enumerate(speeds):
        for j, h in enumerate(altitudes):
            _, A, B = longitudinal_plant(rigid_body, float(V), float(h))
            M = loop_matrix(A, B, sched.gain(float(V), float(h)), data.actuator_bandwidth, data.engine_time_constant)
            eig[i, j] = np.sort_complex(np.linalg.eigvals(M))
            if progress is not None:
                progress.update()
    zeta = -eig.real / np.maximum(np.abs(eig), 1e-300)
    return {"speed_m_s": np.asarray(speeds, float), "altitude_m": np.asarray(altitudes, float),
            "max_real": eig.real.max(axis=2), "min_damping": zeta.min(axis=2), "eigenvalues": eig}
