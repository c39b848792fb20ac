"""LTI H-infinity controller for decoupled tracking of flight-path angle and airspeed.

The set-up follows Section 5 of the FDI paper (Szaszi et al., after Ganguli,
Marcos and Balas): ideal-model following of a flight-path-angle command and
an airspeed command with an LTI H-infinity controller designed at one trim
point, with the actuator models in the design plant. Everything is SI
(rad, m/s, N, s).

Design plant (``design_plant``): the longitudinal Jacobian (V, alpha, q,
theta; thrust and elevator) of :mod:`design.flight.linearize` at the trim point, in
series with the actuator models of the simulated aircraft
(:mod:`models.actuators`, values from the aircraft data file):

* elevator  w_a / (s + w_a), w_a = 2 pi 8 Hz = 50.3 rad/s (FASER
  ``actuators.bandwidth_hz``; the paper's 747 elevator is 27/(s+27));
* engine    1 / (tau_e s + 1), tau_e = 0.2 s (FASER
  ``motor.engine_time_constant_s``; the paper's 747 engine is 1/(2s+1)).

They are the small-signal part of the plant's own actuator and engine
models (first-order lags; the position and rate limits and the thrust
saturation are left to the nonlinear checks), so the design plant and the
simulated plant agree below saturation. A small electric-motor UAV responds
an order of magnitude faster than a 747 in both channels; the paper's
values would misplace the crossover.

Measurements y (the controller inputs, in this order): gamma_ref,
speed_ref, gamma, V, q, theta (gamma = theta - alpha), and with
``acceleration=True`` (the FDI paper's five measurements, the 747) also
Vdot_g = V-dot / g; controls u: thrust_cmd (N), elevator_cmd (rad). A
two-degree-of-freedom controller: references and measurements enter
separately. An aircraft's data file may carry its own design choices in a
``controller`` block (weights overriding DEFAULT_WEIGHTS, the reference
condition, held surfaces, the acceleration measurement): see
:func:`aircraft_controller_options`.

Generalized plant (``generalized_plant``)::

    w = [r_gamma, r_V, d_T, d_e, n_gamma, n_V, n_q, n_theta]   (normalised, |.| <= 1)
    gamma_ref = s_gamma r_gamma, speed_ref = s_V r_V    (command scaling W_scl)
    thrust, elevator seen by the airframe += W_d [d_T, d_e]   (input disturbances)
    z_gamma = Wp_gamma (T_id_gamma gamma_ref - gamma)    (ideal-model following)
    z_V     = Wp_V     (T_id_V speed_ref - V)
    z_T     = Wu_T thrust_cmd,  z_e = Wu_e elevator_cmd (control weights)
    y = [gamma_ref, speed_ref, gamma + wn_gamma n_gamma, V + wn_V n_V, q + wn_q n_q, theta + wn_theta n_theta]

with ideal models T_id_gamma = w_g^2 / (s^2 + 2 zeta_g w_g s + w_g^2),
T_id_V = 1 / (tau_V s + 1), performance weights
Wp(s) = k (s / M + w_b) / (s + w_b eps) (high gain below w_b: near-integral
action, 1/M above) and constant control weights. ``DEFAULT_WEIGHTS`` holds the
values and their reasons.

Rank guard: slycot's sb10ad (behind ``control.hinfsyn``) can loop forever
when D12 lacks full column rank or D21 full row rank (the regular H-infinity
problem needs both). :func:`check_regularity` tests both with an SVD before
the solver is called and raises :class:`HinfRankError` (one line) otherwise;
the constant control weights make D12 = [0; 0; diag(Wu_T, Wu_e)] full
column rank and the measurement noise weights make D21 full row rank.

The synthesis takes the optimal gamma from ``control.hinfsyn`` and then
recomputes a suboptimal controller at ``gamma_factor`` times it (slycot
sb10ad, job 4), which keeps the controller poles moderate (the optimal
controller of sb10ad tends to have very fast poles).

The controller is written as an ``lti-controller`` artifact (see
:func:`controller_artifact`; format shared with the FMU side).
"""
import math

import numpy as np

from models.rigid_body import IDX as RB_IDX, UIDX

CONTROLLER_FORMAT = "lti-controller"
CONTROLLER_VERSION = 1
CONTROLLER_KEYS = ("format", "version", "name", "description", "aircraft", "trim", "inputs", "input_units",
                   "outputs", "output_units", "input_offsets", "output_offsets", "A", "B", "C", "D",
                   "states", "weights")
MEASUREMENTS = ("gamma_ref", "speed_ref", "gamma", "V", "q", "theta")
MEASUREMENT_UNITS = ("rad", "m/s", "rad", "m/s", "rad/s", "rad")
CONTROLS = ("thrust_cmd", "elevator_cmd")
CONTROL_UNITS = ("N", "rad")
DISTURBANCES = ("thrust_dist", "elevator_dist")
EXOGENOUS = ("r_gamma", "r_V", "d_T", "d_e", "n_gamma", "n_V", "n_q", "n_theta")
RANK_RTOL = 1e-9

DEFAULT_WEIGHTS = {
    "reference_scaling": {"gamma_rad": 0.1, "speed_m_s": 3.0,
                          "why": "largest commands expected: 0.1 rad flight-path angle, 3 m/s speed change"},
    "ideal_model_gamma": {"omega_rad_s": 1.0, "zeta": 0.9,
                          "why": "second order, settling (2 %) about 4.4 s: fast against the phugoid, "
                                 "slow against the short period (about 10 rad/s)"},
    "ideal_model_speed": {"tau_s": 4.0, "why": "first order, settling (2 %) about 16 s, about four times "
                                               "slower than gamma so the two commands separate in time"},
    "performance_gamma": {"gain": 1.0, "high_freq_gain_inverse_M": 2.0, "bandwidth_rad_s": 0.5, "eps": 1e-2,
                          "why": "Wp = gain (s/M + w_b)/(s + w_b eps): error below w_b weighted up to 1/eps "
                                 "(near-integral action, no steady tracking error), relaxed to 1/M above"},
    "performance_speed": {"gain": 1.0, "high_freq_gain_inverse_M": 2.0, "bandwidth_rad_s": 0.2, "eps": 1e-2,
                          "why": "as for gamma, on the slower speed channel; per unit of speed_ref scaling"},
    "performance_scaling": {"gamma_rad": 0.1, "speed_m_s": 3.0,
                            "why": "errors are normalised by the command scaling, so both channels weigh alike"},
    "control_thrust": {"per_N": 1.0 / 20.0, "why": "constant: 20 N (about the thrust range above trim) "
                                                   "counts as a unit effort; makes D12 full column rank"},
    "control_elevator": {"per_rad": 1.0 / math.radians(10.0),
                         "why": "constant: 10 deg of elevator counts as a unit effort; makes D12 full column rank"},
    "input_disturbance": {"thrust_N": 2.0, "elevator_rad": math.radians(1.0),
                          "why": "disturbances added to the actuator outputs (where loss-of-effectiveness "
                                 "faults act): without them the plant is stable and noise-only, and the "
                                 "optimal 2-DOF controller is pure feedforward with no feedback at all"},
    "noise": {"gamma_rad": 3e-3, "speed_m_s": 0.15, "q_rad_s": 6e-3, "theta_rad": 3e-3,
              "why": "sensor noise levels; make D21 full row rank and limit the controller bandwidth "
                     "(a third of these puts a controller pole near -660 rad/s)"},
    "gamma_factor": {"value": 1.1, "why": "suboptimal controller at (at least) 1.1 x the optimal norm of "
                                          "hinfsyn, raised by 10 % steps until sb10ad finds it admissible"},
}


class HinfError(ValueError):
    """The H-infinity design failed; one-line message."""


class HinfRankError(HinfError):
    """D12 lacks full column rank or D21 full row rank (slycot's solver can hang on such problems)."""


class ControllerFileError(ValueError):
    """A malformed controller artifact; the message names the key."""


# ---------------------------------------------------------------------- plant

def design_plant(rigid_body, point, data=None, acceleration=False):
    """Longitudinal design plant with actuator models, as a ``control.StateSpace``.

    States: V, alpha, q, theta (perturbations from trim), delta_elevator, thrust.
    Inputs: thrust_cmd (N), elevator_cmd (rad), thrust_dist (N), elevator_dist (rad);
    the disturbances are added to the actuator outputs, where actuator faults act.
    Outputs: gamma, V, q, theta (and Vdot_g = V-dot / g with ``acceleration``).

    Parameters
    ----------
    rigid_body : RigidBodyModel
    point : TrimPoint
    data : AircraftData, optional (default rigid_body.data), gives the actuator constants
        (the elevator's lag ``actuator_bandwidth`` and the engine's ``engine_time_constant``)
    acceleration : bool, add the output Vdot_g

    Returns
    -------
    control.StateSpace
    """
    import control as ct
    from design.flight.linearize import jacobians
    data = data or rigid_body.data
    A12, B12 = jacobians(rigid_body, point.x, point.u)
    idx = [RB_IDX[s] for s in ("V", "alpha", "q", "theta")]
    A = A12[np.ix_(idx, idx)]
    b_T = B12[idx, UIDX["thrust"]]
    b_e = B12[idx, UIDX["elevator"]]
    wa = float(data.actuator_bandwidth)
    tau = float(data.engine_time_constant)
    Ap = np.zeros((6, 6))
    Ap[:4, :4] = A
    Ap[:4, 4] = b_e
    Ap[:4, 5] = b_T
    Ap[4, 4] = -wa
    Ap[5, 5] = -1.0 / tau
    Bp = np.zeros((6, 4))
    Bp[5, 0] = 1.0 / tau
    Bp[4, 1] = wa
    Bp[:4, 2] = b_T      # disturbances added to the actuator outputs (where actuator faults act)
    Bp[:4, 3] = b_e
    Cp = np.zeros((4, 6))
    Cp[0, 3], Cp[0, 1] = 1.0, -1.0      # gamma = theta - alpha
    Cp[1, 0] = 1.0
    Cp[2, 2] = 1.0
    Cp[3, 3] = 1.0
    Dp = np.zeros((4, 4))
    outputs = ["gamma", "V", "q", "theta"]
    if acceleration:
        from models.atmosphere import G0
        Cp = np.vstack((Cp, Ap[0] / G0))
        Dp = np.vstack((Dp, Bp[0] / G0))
        outputs.append("Vdot_g")
    return ct.ss(Ap, Bp, Cp, Dp, inputs=list(CONTROLS) + list(DISTURBANCES),
                 outputs=outputs,
                 states=["V", "alpha", "q", "theta", "delta_elevator", "thrust"], name="plant")


def _weight_tf(w, scale):
    """Wp(s) = gain (s/M + w_b) / (s + w_b eps) / scale as a control.TransferFunction."""
    import control as ct
    M, wb, eps = w["high_freq_gain_inverse_M"], w["bandwidth_rad_s"], w["eps"]
    return ct.tf([w["gain"] / M / scale, w["gain"] * wb / scale], [1.0, wb * eps])


def generalized_plant(G, weights=None):
    """The generalized plant P (inputs [w; u], outputs [z; y]) for ``control.hinfsyn``.

    Parameters
    ----------
    G : control.StateSpace from :func:`design_plant`
    weights : dict like DEFAULT_WEIGHTS (missing entries take the defaults)

    Returns
    -------
    P : control.StateSpace; inputs w (8, EXOGENOUS; 9 with n_Vdot) then u (2); outputs z (4) then
        y (6; 7 with Vdot_g)
    nmeas : int (6 or 7), ncon : int (2)
    """
    import control as ct
    W = _merged_weights(weights)
    sg, sV = W["reference_scaling"]["gamma_rad"], W["reference_scaling"]["speed_m_s"]
    og, zg = W["ideal_model_gamma"]["omega_rad_s"], W["ideal_model_gamma"]["zeta"]
    tV = W["ideal_model_speed"]["tau_s"]
    Tg = ct.ss(ct.tf([og * og], [1.0, 2.0 * zg * og, og * og]), inputs="gamma_ref", outputs="gamma_id", name="Tid_g")
    TV = ct.ss(ct.tf([1.0], [tV, 1.0]), inputs="speed_ref", outputs="V_id", name="Tid_V")
    Wg = ct.ss(_weight_tf(W["performance_gamma"], W["performance_scaling"]["gamma_rad"]),
               inputs="e_gamma", outputs="z_gamma", name="Wp_g")
    WV = ct.ss(_weight_tf(W["performance_speed"], W["performance_scaling"]["speed_m_s"]),
               inputs="e_V", outputs="z_V", name="Wp_V")
    wT, we = W["control_thrust"]["per_N"], W["control_elevator"]["per_rad"]
    n = W["noise"]
    nw = [n["gamma_rad"], n["speed_m_s"], n["q_rad_s"], n["theta_rad"]]
    accel = "Vdot_g" in list(G.output_labels)
    m_in = ["gamma", "V", "q", "theta", "n_gamma", "n_V", "n_q", "n_theta"]
    m_out = ["gamma_m", "V_m", "q_m", "theta_m"]
    exo = list(EXOGENOUS)
    if accel:
        nw.append(n["Vdot_g"])
        m_in = m_in[:4] + ["Vdot_g"] + m_in[4:] + ["n_Vdot"]
        m_out.append("Vdot_g_m")
        exo.append("n_Vdot")
    # static blocks
    scl = ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.diag([sg, sV]),
                inputs=["r_gamma", "r_V"], outputs=["gamma_ref", "speed_ref"], name="scl")
    Wu = ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.diag([wT, we]),
               inputs=list(CONTROLS), outputs=["z_T", "z_e"], name="Wu")
    k = len(m_out)
    meas = ct.ss(np.zeros((0, 0)), np.zeros((0, 2 * k)), np.zeros((k, 0)),
                 np.hstack((np.eye(k), np.diag(nw))), inputs=m_in, outputs=m_out, name="meas")
    dist = W["input_disturbance"]
    Wd = ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.diag([dist["thrust_N"], dist["elevator_rad"]]),
               inputs=["d_T", "d_e"], outputs=list(DISTURBANCES), name="Wd")
    eg = ct.summing_junction(inputs=["gamma_id", "-gamma"], output="e_gamma", name="sum_g")
    eV = ct.summing_junction(inputs=["V_id", "-V"], output="e_V", name="sum_V")
    P = ct.interconnect(
        [G, Tg, TV, Wg, WV, scl, Wd, Wu, meas, eg, eV],
        inplist=exo + list(CONTROLS),
        outlist=["z_gamma", "z_V", "z_T", "z_e", "gamma_ref", "speed_ref"] + m_out,
        check_unused=False)
    P = ct.ss(P.A, P.B, P.C, P.D)
    return P, 2 + k, len(CONTROLS)


def _merged_weights(weights):
    W = {k: dict(v) for k, v in DEFAULT_WEIGHTS.items()}
    for k, v in (weights or {}).items():
        if k not in W:
            raise HinfError(f"weights.{k}: unknown weight; known: {', '.join(W)}")
        W[k].update(v)
    return W


# ---------------------------------------------------------------------- synthesis

def check_regularity(P, nmeas, ncon, rtol=RANK_RTOL):
    """Raise HinfRankError unless D12 has full column rank and D21 full row rank.

    Parameters
    ----------
    P : control.StateSpace (inputs [w; u], outputs [z; y])
    nmeas, ncon : int, the last nmeas outputs are y, the last ncon inputs are u
    rtol : float, rank tolerance relative to the largest singular value of D

    Returns
    -------
    dict with the singular values of D12 and D21
    """
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise HinfError(f"generalized plant {name}: contains NaN or infinite entries")
    nz, nw = D.shape[0] - nmeas, D.shape[1] - ncon
    if nz < ncon:
        raise HinfRankError(f"D12: {nz} performance outputs cannot give full column rank {ncon}; "
                            f"weight every control")
    if nw < nmeas:
        raise HinfRankError(f"D21: {nw} exogenous inputs cannot give full row rank {nmeas}; "
                            f"add a noise weight on every measurement")
    D12 = D[:nz, nw:]
    D21 = D[nz:, :nw]
    scale = max(np.linalg.norm(D, 2), 1e-300)
    s12 = np.linalg.svd(D12, compute_uv=False)
    s21 = np.linalg.svd(D21, compute_uv=False)
    r12 = int(np.sum(s12 > rtol * scale))
    r21 = int(np.sum(s21 > rtol * scale))
    if r12 < ncon:
        raise HinfRankError(f"D12: rank {r12} < {ncon} controls (smallest singular value {s12.min():.3g}); "
                            f"weight every control so D12 has full column rank (slycot sb10ad can hang otherwise)")
    if r21 < nmeas:
        raise HinfRankError(f"D21: rank {r21} < {nmeas} measurements (smallest singular value {s21.min():.3g}); "
                            f"give every measurement a noise input so D21 has full row rank")
    return {"D12_singular_values": s12.tolist(), "D21_singular_values": s21.tolist()}


def synthesize(P, nmeas, ncon, gamma_factor=1.1):
    """H-infinity controller for P after the rank guard.

    The optimal gamma comes from ``control.hinfsyn``; when ``gamma_factor`` >
    1 a suboptimal controller at ``gamma_factor * gamma_opt`` is computed with
    slycot's sb10ad (job 4).

    Returns
    -------
    K : control.StateSpace (inputs y, outputs u)
    gamma_opt, gamma : float
    """
    import control as ct
    check_regularity(P, nmeas, ncon)
    try:
        K, _, gam_opt, _ = ct.hinfsyn(P, nmeas, ncon)
    except Exception as err:   # slycot raises ValueError / SlycotArithmeticError with multi-line text
        raise HinfError(f"hinfsyn: {str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
    gam = float(gam_opt)
    if gamma_factor > 1.0:
        from slycot import sb10ad
        n, m, p = P.A.shape[0], P.B.shape[1], P.C.shape[0]
        factor, last = float(gamma_factor), ""
        for _ in range(12):      # the optimum of hinfsyn is an estimate; raise gamma until admissible
            gam = float(factor * gam_opt)
            try:
                out = sb10ad(n, m, p, ncon, nmeas, gam, P.A, P.B, P.C, P.D, job=4)
                break
            except Exception as err:
                last = " ".join(str(err).split()) or type(err).__name__
                factor *= 1.1
        else:
            raise HinfError(f"sb10ad: no admissible suboptimal controller up to gamma {gam:.4g}: {last}")
        K = ct.ss(out[1], out[2], out[3], out[4])
    return K, float(gam_opt), gam


def closed_loop(G, K):
    """Closed loop of the design plant G and controller K (u = K [r; y]).

    Returns
    -------
    control.StateSpace with inputs [gamma_ref, speed_ref] and outputs [gamma, V, q, theta,
    thrust_cmd, elevator_cmd]; states: plant then controller.
    """
    import control as ct
    Ap, Bp, Cp = np.asarray(G.A), np.asarray(G.B)[:, :2], np.asarray(G.C)
    Ak, Bk, Ck, Dk = (np.asarray(M) for M in (K.A, K.B, K.C, K.D))
    Bkr, Bky = Bk[:, :2], Bk[:, 2:]
    Dkr, Dky = Dk[:, :2], Dk[:, 2:]
    n, nk = Ap.shape[0], Ak.shape[0]
    A = np.block([[Ap + Bp @ Dky @ Cp, Bp @ Ck], [Bky @ Cp, Ak]])
    B = np.vstack((Bp @ Dkr, Bkr))
    C = np.vstack((np.hstack((Cp, np.zeros((Cp.shape[0], nk)))), np.hstack((Dky @ Cp, Ck))))
    D = np.vstack((np.zeros((Cp.shape[0], 2)), Dkr))
    return ct.ss(A, B, C, D, inputs=["gamma_ref", "speed_ref"],
                 outputs=list(G.output_labels) + list(CONTROLS))


def input_loop_margins(G, K, omega=None):
    """Stability margins at the plant input (thrust_cmd, elevator_cmd).

    Loop-at-a-time: the loop broken at one control input with the other
    closed, L_i = -(transfer from the injected input to the controller
    output); gain and phase margins of L_i. Multiloop: the smallest singular
    ``mu`` of the input complementary sensitivity T = L (I + L)^-1 for a
    diagonal complex perturbation (upper bound with diagonal scaling, exact
    for two blocks, and independent of the units of the two inputs): both
    inputs may be scaled by (1 + delta_i), |delta_i| < 1/mu_peak, at once.

    Returns
    -------
    dict (gain margins as factors, phase margins in deg, crossover frequencies in rad/s)
    """
    import control as ct
    omega = np.logspace(-3, 3, 600) if omega is None else omega
    Ap, Bp, Cp = np.asarray(G.A), np.asarray(G.B)[:, :2], np.asarray(G.C)
    Ak, Bky, Ck, Dky = np.asarray(K.A), np.asarray(K.B)[:, 2:], np.asarray(K.C), np.asarray(K.D)[:, 2:]
    # L(s) at the plant input: u -> G -> y -> K_y -> -u ; as a 2x2 state space
    AL = np.block([[Ap, np.zeros((Ap.shape[0], Ak.shape[0]))], [Bky @ Cp, Ak]])
    BL = np.vstack((Bp, np.zeros((Ak.shape[0], 2))))
    CL = -np.hstack((Dky @ Cp, Ck))      # minus: the loop has positive feedback u = K y
    Lsys = ct.ss(AL, BL, CL, np.zeros((2, 2)))
    result = {"loop_at_a_time": {}}
    for i, name in enumerate(CONTROLS):
        j = 1 - i
        # close the other loop j (u_j = controller output j = -(CL x)_j), break loop i
        Acl = AL - np.outer(BL[:, j], CL[j, :])
        Li = ct.ss(Acl, BL[:, [i]], CL[[i], :], np.zeros((1, 1)))
        gm, pm, wcg, wcp = ct.margin(Li)
        result["loop_at_a_time"][name] = {
            "gain_margin": None if not np.isfinite(gm) else float(gm),
            "gain_margin_dB": None if not np.isfinite(gm) else float(20 * np.log10(gm)),
            "phase_margin_deg": None if not np.isfinite(pm) else float(pm),
            "phase_crossover_rad_s": None if not np.isfinite(wcg) else float(wcg),
            "gain_crossover_rad_s": None if not np.isfinite(wcp) else float(wcp)}
    resp = Lsys.frequency_response(omega)
    Lw = np.moveaxis(np.asarray(resp.frdata), 2, 0)      # (nw, 2, 2)
    mu = np.empty(len(omega))
    for k in range(len(omega)):
        T = Lw[k] @ np.linalg.inv(np.eye(2) + Lw[k])     # input complementary sensitivity
        mu[k] = _mu_upper_2x2(T)
    peak = float(mu.max())
    rad = 1.0 / peak
    result["multiloop"] = {
        "mu_peak_input_T": peak, "at_rad_s": float(omega[int(np.argmax(mu))]),
        "tolerated_simultaneous_relative_perturbation": rad,
        "simultaneous_gain_margin": [max(0.0, 1.0 - rad), 1.0 + rad],
        "simultaneous_phase_margin_deg": float(np.degrees(np.arcsin(min(rad, 1.0)))),
        "meaning": "independent complex multiplicative perturbations (1 + delta_i) on both plant inputs "
                   "with |delta_i| < 1/mu keep the loop stable (mu upper bound with diagonal scaling, "
                   "exact for two blocks); a loss of effectiveness k is delta = -k"}
    return result


def _mu_upper_2x2(T):
    """min over d > 0 of sigma_max(diag(d, 1) T diag(1/d, 1)): mu of T for two complex scalar blocks."""
    from scipy.optimize import minimize_scalar

    def f(logd):
        d = math.exp(logd)
        Ts = T.copy()
        Ts[0, 1] *= d
        Ts[1, 0] /= d
        return np.linalg.norm(Ts, 2)
    res = minimize_scalar(f, bounds=(-30.0, 30.0), method="bounded", options={"xatol": 1e-6})
    return float(min(res.fun, f(0.0)))


def step_metrics(CL, t_final=60.0, dt=0.01, gamma_step=0.05, speed_step=2.0):
    """Linear closed-loop responses to a gamma_ref step and a speed_ref step.

    Returns
    -------
    dict per step: final values, overshoot, 2 % settling time, peak cross-coupling
    (peak |V| per m/s for the gamma step scaled to speed units is reported raw:
    ``peak_cross`` is the peak of the other tracked output).
    """
    import control as ct
    t = np.arange(0.0, t_final + dt / 2, dt)
    out = {}
    labels = list(CL.output_labels)
    i_T, i_e = labels.index("thrust_cmd"), labels.index("elevator_cmd")
    for k, (name, size) in enumerate((("gamma_step", gamma_step), ("speed_step", speed_step))):
        u = np.zeros((2, t.size))
        u[k] = size
        r = ct.forced_response(CL, t, u)
        y = np.asarray(r.outputs)
        own = y[0] if k == 0 else y[1]
        other = y[1] if k == 0 else y[0]
        err = np.abs(own - size)
        outside = np.nonzero(err > 0.02 * abs(size))[0]
        settle = float(t[outside[-1]]) if outside.size else 0.0
        out[name] = {"size": size, "final": float(own[-1]), "overshoot_fraction": float(max(0.0, (own.max() - size) / size)),
                     "settling_time_2pct_s": settle, "peak_cross": float(np.max(np.abs(other))),
                     "peak_thrust_cmd_N": float(np.max(np.abs(y[i_T]))),
                     "peak_elevator_cmd_rad": float(np.max(np.abs(y[i_e])))}
    return out


# ---------------------------------------------------------------------- artifact

def controller_artifact(K, point, aircraft, weights, description="", name="hinf_gamma_speed", acceleration=False):
    """The ``lti-controller`` artifact (dict with exactly CONTROLLER_KEYS); ``acceleration``: input Vdot_g last."""
    V0, th0, g0 = point.speed, point.theta, point.gamma
    extra = ["Vdot_g"] if acceleration else []
    return {
        "format": CONTROLLER_FORMAT, "version": CONTROLLER_VERSION, "name": name,
        "description": description, "aircraft": aircraft, "trim": point.as_dict(),
        "inputs": list(MEASUREMENTS) + extra, "input_units": list(MEASUREMENT_UNITS) + ["1"] * len(extra),
        "outputs": list(CONTROLS), "output_units": list(CONTROL_UNITS),
        "input_offsets": [g0, V0, g0, V0, 0.0, th0] + [0.0] * len(extra),
        "output_offsets": [point.thrust, point.elevator],
        "A": np.asarray(K.A).tolist(), "B": np.asarray(K.B).tolist(),
        "C": np.asarray(K.C).tolist(), "D": np.asarray(K.D).tolist(),
        "states": int(np.asarray(K.A).shape[0]), "weights": weights,
    }


class LTIController:
    """Evaluator of an ``lti-controller`` artifact.

    x' = A x + B (input - input_offsets), command = C x + D (input - input_offsets) + output_offsets.

    Parameters
    ----------
    artifact : dict

    Attributes
    ----------
    inputs, outputs : list of names; n : int, number of states
    """

    def __init__(self, artifact):
        if not isinstance(artifact, dict):
            raise ControllerFileError("controller: expected a JSON object")
        for key in CONTROLLER_KEYS:
            if key not in artifact:
                raise ControllerFileError(f"{key}: missing key")
        if artifact["format"] != CONTROLLER_FORMAT:
            raise ControllerFileError(f"format: expected {CONTROLLER_FORMAT!r}, got {artifact['format']!r}")
        self.inputs = list(artifact["inputs"])
        self.outputs = list(artifact["outputs"])
        ni, no = len(self.inputs), len(self.outputs)
        n = artifact["states"]
        if not isinstance(n, int) or n < 0:
            raise ControllerFileError(f"states: expected a non-negative integer, got {n!r}")

        def mat(key, shape):
            try:
                M = np.array(artifact[key], dtype=float).reshape(shape)
            except (TypeError, ValueError):
                raise ControllerFileError(f"{key}: expected a {shape[0]} x {shape[1]} numeric matrix") from None
            if not np.all(np.isfinite(M)):
                raise ControllerFileError(f"{key}: contains NaN or infinite entries")
            return M

        self.A, self.B = mat("A", (n, n)), mat("B", (n, ni))
        self.C, self.D = mat("C", (no, n)), mat("D", (no, ni))
        self.input_offsets = mat("input_offsets", (1, ni))[0]
        self.output_offsets = mat("output_offsets", (1, no))[0]
        self.n = n
        self.artifact = artifact
        self._dt = None

    def output(self, x, inputs):
        """Commands (no,) for controller state x (n,) and inputs (ni,) (in ``self.inputs`` order)."""
        e = np.asarray(inputs, float) - self.input_offsets
        return self.C @ x + self.D @ e + self.output_offsets

    def discretize(self, dt):
        """Exact zero-order-hold discretisation (Ad, Bd) for step dt (cached)."""
        if self._dt != dt:
            from scipy.linalg import expm
            n, ni = self.n, len(self.inputs)
            Maug = np.zeros((n + ni, n + ni))
            Maug[:n, :n] = self.A
            Maug[:n, n:] = self.B
            E = expm(Maug * dt)
            self._Ad, self._Bd, self._dt = E[:n, :n], E[:n, n:], dt
        return self._Ad, self._Bd

    def step(self, x, inputs, dt):
        """Controller state after dt with the inputs held (exact ZOH)."""
        Ad, Bd = self.discretize(dt)
        return Ad @ x + Bd @ (np.asarray(inputs, float) - self.input_offsets)

    def initial_state(self):
        """Zero state (the controller starts at the trim point)."""
        return np.zeros(self.n)


def load_controller(path):
    """Read an ``lti-controller`` JSON artifact and return an :class:`LTIController`."""
    from design.common.json_files import read_json
    return LTIController(read_json(path, ControllerFileError))


# ---------------------------------------------------------------------- one call

def aircraft_controller_options(data):
    """The data file's ``controller`` block (empty for FASER): weights, reference, held, acceleration.

    Keys (all optional): ``weights`` (overrides of DEFAULT_WEIGHTS), ``reference`` ({speed_m_s,
    altitude_m}: the default design point), ``held`` (surface -> rad held in the trim), ``acceleration``
    (bool: measure Vdot_g), ``check_duration_s`` (length of the nonlinear step check).
    """
    block = (getattr(data, "raw", None) or {}).get("controller", {})
    if not isinstance(block, dict):
        raise HinfError("controller: the data file's controller block must be an object")
    return block


def design_hinf_controller(rigid_body, speed=25.0, altitude=100.0, weights=None, held=None, acceleration=False,
                           step_duration=60.0, step_sizes=(0.05, 2.0)):
    """Trim, linearise, synthesise and check the controller.

    Parameters
    ----------
    rigid_body : RigidBodyModel
    speed : float, m/s; altitude : float, m (level trim)
    weights : dict, overrides of DEFAULT_WEIGHTS
    held : dict, surfaces held in the trim (aircraft with a trim surface other than the elevator)
    acceleration : bool, add the measurement Vdot_g (the FDI paper's five measurements)
    step_duration : float, s, horizon of the linear step responses; step_sizes : (rad, m/s)

    Returns
    -------
    dict with ``artifact`` (the lti-controller dict), ``K``, ``G``, ``closed_loop``,
    ``gamma_opt``, ``gamma``, ``closed_loop_poles`` (complex array), ``margins``, ``steps``,
    ``controller_poles``, ``ranks``.

    Raises
    ------
    TrimError, HinfError (one line)
    """
    from design.flight.trim import trim
    point = trim(rigid_body, speed, altitude, 0.0, held=held) if held else trim(rigid_body, speed, altitude, 0.0)
    W = _merged_weights(weights)
    G = design_plant(rigid_body, point, acceleration=acceleration)
    P, nmeas, ncon = generalized_plant(G, W)
    ranks = check_regularity(P, nmeas, ncon)
    K, gam_opt, gam = synthesize(P, nmeas, ncon, W["gamma_factor"]["value"])
    CL = closed_loop(G, K)
    poles = np.linalg.eigvals(np.asarray(CL.A))
    if not np.all(poles.real < 0):
        raise HinfError(f"closed loop: unstable pole {poles[np.argmax(poles.real)]:.4g} with the design plant")
    margins = input_loop_margins(G, K)
    steps = step_metrics(CL, t_final=step_duration, gamma_step=step_sizes[0], speed_step=step_sizes[1])
    kpoles = np.linalg.eigvals(np.asarray(K.A))
    desc = (f"LTI H-infinity controller (python-control hinfsyn + slycot sb10ad) for decoupled tracking of "
            f"flight-path angle and airspeed, {rigid_body.data.name} trimmed at {speed:g} m/s, {altitude:g} m, "
            f"level; actuator models elevator {rigid_body.data.actuator_bandwidth:.4g}/(s+"
            f"{rigid_body.data.actuator_bandwidth:.4g}), engine 1/({rigid_body.data.engine_time_constant:g}s+1); "
            f"gamma_opt {gam_opt:.4g}, controller at gamma {gam:.4g}; slowest closed-loop pole "
            f"{poles.real.max():.4g} 1/s")
    W_doc = dict(W)
    W_doc["actuator_models"] = {"elevator_rad_s": float(rigid_body.data.actuator_bandwidth),
                                "engine_time_constant_s": float(rigid_body.data.engine_time_constant),
                                "why": "the plant's own first-order actuator and engine lags (models.actuators)"}
    W_doc["achieved"] = {"gamma_opt": gam_opt, "gamma": gam}
    artifact = controller_artifact(K, point, rigid_body.data.name, W_doc, desc, acceleration=acceleration)
    return {"artifact": artifact, "K": K, "G": G, "P": P, "closed_loop": CL, "gamma_opt": gam_opt, "gamma": gam,
            "closed_loop_poles": poles, "controller_poles": kpoles, "margins": margins, "steps": steps,
            "ranks": ranks, "trim": point}
