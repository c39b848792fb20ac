"""Affine LPV longitudinal model for FDI of an aircraft with a trimming stabiliser (the 747 of the FDI paper).

The model of Szaszi et al., Section 4 and Appendix B, built from this
project's nonlinear model of an aircraft of the ``derivative-table`` kind
(:mod:`models.derivative_aero`)::

    x' = A(rho) x + B(rho) u + L_el(rho) v_el + L_T v_T,   y = C x = x
    x = [V (m/s), alpha (rad), q (rad/s), theta (rad), h (m)]
    u = [elevator (rad), stabilizer (rad), thrust (N, all engines), fictitious (= 1)]

The paper's inputs and nine scheduling parameters, with two changes said
below. With beta = p = r = phi = 0 the nonlinear longitudinal equations are
exactly (wind axes, gamma = theta - alpha, xi the thrust inclination, z_T
the thrust arm, tau the elevator effectiveness, CL_w = CL0 + CLalpha alpha,
Cm_w = Cm0 + Cmalpha alpha, all at the current Mach and altitude)::

    V'     = -S/m qbar CD - g sin(gamma) + cos(alpha + xi)/m T
    alpha' = [1 - rho_air S cbar CLq / (4 m)] q - S/m qbar/V (CL_w + CLde (de + ih/tau))
             - sin(alpha + xi)/(m V) T + g cos(gamma)/V
    q'     = S cbar^2 (Cmq + Cmalphadot)/(2 Iyy) qbar/V q + S cbar/Iyy qbar (Cm_w + Cmde (de + ih/tau))
             + z_T/Iyy T
    theta' = q,    h' = V sin(gamma)

Scheduling parameters (PARAMETERS), each multiplying fixed entries of A or B:

    rho_1 sin(alpha + xi)/V   s/m      B[alpha, T] = -1/m         (the paper's rho_1 is qbar, which
                                                                   multiplies elevator drag; CR-2144 has none)
    rho_2 qbar/V              Pa s/m   A[q, q] = S cbar^2 Cmq'/(2 Iyy)
    rho_3 cos(gamma)/V        s/m      B[alpha, fic] = g          (the paper prints "Gamma/V_T"; with cos(gamma)
                                                                   the gravity term is exact, the paper freezes it)
    rho_4 sin(gamma)          -        B[V, fic] = -g, A[h, V] = 1 (the paper's gamma: sin makes it exact)
    rho_5 CL_w qbar/V         Pa s/m   B[alpha, fic] = -S/m
    rho_6 CLde qbar/V         Pa s/m   B[alpha, de] = -S/m, B[alpha, ih] = -S/(m tau)
    rho_7 CD qbar             Pa       B[V, fic] = -S/m           (the whole drag, the paper's CD_Mach qbar)
    rho_8 Cmde qbar           Pa       B[q, de] = S cbar/Iyy, B[q, ih] = S cbar/(Iyy tau)
    rho_9 Cm_w qbar           Pa       B[q, fic] = S cbar/Iyy

Frozen at the reference (trim) point, as the paper's Appendix B freezes its
a_1 ... a_5: cos(alpha + xi) in the V' thrust term, CLq, Cmq + Cmalphadot
and the air density of the alpha' q term. These are the only approximations; :func:`approximation_report`
measures them against the nonlinear equations.

Faults (Eqs. 29-30): the elevator enters along its B column,
L_el(rho) = rho_6 b_6 + rho_8 b_8 (the paper's form, without the b_1 drag
term); the thrust along its column at the reference point (constant L_T).
"""
import math

import numpy as np

from design.fdi.affine_lpv import affine_eval
from models.atmosphere import G0, density, isa
from models.derivative_aero import ENTRIES

STATES = ("V", "alpha", "q", "theta", "h")
STATE_UNITS = ("m/s", "rad", "rad/s", "rad", "m")
INPUTS = ("elevator", "stabilizer", "thrust", "fictitious")
INPUT_UNITS = ("rad", "rad", "N", "1")
FAULTS = ("elevator", "thrust")
PARAMETERS = ("sin_alpha_xi_over_V", "qbar_over_V", "cos_gamma_over_V", "sin_gamma", "CLbasic_qbar_over_V",
              "CLde_qbar_over_V", "CD_qbar", "Cmde_qbar", "Cmbasic_qbar")
PARAMETER_UNITS = ("s/m", "Pa s/m", "s/m", "1", "Pa s/m", "Pa s/m", "Pa", "Pa", "Pa")
N_PARAMETERS = len(PARAMETERS)
_E = {name: i for i, name in enumerate(ENTRIES)}
_S = {name: i for i, name in enumerate(STATES)}
_U = {name: i for i, name in enumerate(INPUTS)}
# The FDI paper's envelope (Section 4) and its Table 1 (printed ranges, SI; rho_3 printed "Gamma/V_T").
PAPER_ENVELOPE = {"altitude_m": (3000.0, 12000.0), "alpha_rad": (math.radians(-2.0), math.radians(10.0)),
                  "speed_m_s": (80.0, 300.0), "gamma_rad": (-0.34907, 0.34907)}
PAPER_TABLE1 = (("qbar", "Pa", 4.1039e+03, 4.3577e+04), ("qbar/V", "Pa s/m", 2.7360e+01, 1.5563e+02),
                ("1/V", "s/m", 3.5714e-03, 6.6667e-03), ("gamma", "rad", -3.4907e-01, 3.4907e-01),
                ("CLbasic qbar/V", "Pa s/m", 5.3889e-01, 1.7981e+02),
                ("dCL/ddel qbar/V", "Pa s/m", 1.9611e-01, 4.0034e-01),
                ("CDMach qbar", "Pa", 7.3702e+01, 1.3503e+03), ("dCm/ddel qbar", "Pa", -4.4844e+02, -1.1638e+02),
                ("Cmbasic qbar", "Pa", -7.0123e+03, 4.3577e+03))


class StabilizerLPVError(ValueError):
    """The aircraft or a request does not fit this model; the message names it."""


class StabilizerScheduling:
    """rho(V, alpha, theta, h): the nine scheduling parameters of :data:`PARAMETERS` from measured signals.

    Parameters
    ----------
    aero : the ``derivative-table`` aerodynamic model (:mod:`models.derivative_aero`)
    xi : float, rad, the thrust inclination
    """

    def __init__(self, aero, xi):
        self.aero = aero
        self.xi = float(xi)

    def native_constants(self):
        """What the native backend's C scheduling evaluates (fmus/native/codegen.py) beyond the aircraft's
        derivative table (``aero``, whose constants are its own), as plain data: {``kind``: ``"stabilizer"``,
        ``parameters``: list of str, :data:`PARAMETERS` (the order of rho), ``xi``: float, rad, the thrust
        inclination}."""
        return {"kind": "stabilizer", "parameters": list(PARAMETERS), "xi": self.xi}

    @classmethod
    def from_block(cls, block, aero=None):
        """Rebuild from the ``scheduling`` block of a model file (``aero``: the aircraft's model, if at hand)."""
        from models.aircraft_data import load_aircraft
        from models.rigid_body import RigidBodyModel
        try:
            if aero is None:
                aero = RigidBodyModel(load_aircraft(block["aircraft"], inertia_set=block.get("inertia_set"))).aero
            xi = float(block["constants"]["thrust_inclination_rad"])
        except KeyError as err:
            raise StabilizerLPVError(f"scheduling.{err.args[0]}: missing key") from None
        if list(block.get("parameters_order", PARAMETERS)) != list(PARAMETERS):
            raise StabilizerLPVError("scheduling.parameters_order: does not match design.fdi.stabilizer_lpv")
        return cls(aero, xi)

    def values(self, V, alpha, theta, h):
        """rho as a list of nine floats in the order of PARAMETERS."""
        V, alpha, theta, h = float(V), float(alpha), float(theta), float(h)
        if not (V > 0.0 and math.isfinite(alpha) and math.isfinite(theta) and math.isfinite(h)):
            raise StabilizerLPVError(f"scheduling: needs finite signals and V > 0, got V={V!r}, alpha={alpha!r}, "
                                     f"theta={theta!r}, h={h!r}")
        _, _, rho_air, sound = isa(h)
        e = self.aero.entries(V / sound, h)
        qbar = 0.5 * rho_air * V * V
        CLw = e[_E["CL0"]] + e[_E["CLalpha"]] * alpha
        CD = e[_E["CD0"]] + e[_E["CDk"]] * CLw * CLw
        Cmw = e[_E["Cm0"]] + e[_E["Cmalpha"]] * alpha
        return [math.sin(alpha + self.xi) / V, qbar / V, math.cos(theta - alpha) / V, math.sin(theta - alpha),
                float(CLw * qbar / V), float(e[_E["CLdeltae"]] * qbar / V), float(CD * qbar),
                float(e[_E["Cmdeltae"]] * qbar), float(Cmw * qbar)]

    def __call__(self, V, alpha, theta, h):
        """rho, ndarray (9,)."""
        return np.array(self.values(V, alpha, theta, h))


class StabilizerFDIModel:
    """The affine LPV model of the module docstring for one aircraft and reference point.

    Parameters
    ----------
    rigid_body : RigidBodyModel of a ``derivative-table`` aircraft with a stabiliser
    reference : TrimPoint, the point at which the frozen terms are taken

    Attributes
    ----------
    A, B : ndarray (10, 5, 5), (10, 5, 4): [X0, X1, ..., X9]
    L_el : ndarray (10, 5, 1); L_T : ndarray (10, 5, 1)
    """

    def __init__(self, rigid_body, reference):
        aero = rigid_body.aero
        if getattr(aero, "kind", None) != "derivative-table" or "stabilizer" not in rigid_body.data.surfaces:
            raise StabilizerLPVError(
                f"aircraft: {rigid_body.data.name} has no stabiliser and derivative table (the model is the 747's)")
        d = rigid_body.data
        self.aero = aero
        self.rigid_body = rigid_body
        self.reference = reference
        m, S, c, Iyy = rigid_body.mass, rigid_body.S, rigid_body.cbar, rigid_body.J[1, 1]
        cxi, sxi, z_t = rigid_body._thrust_line
        self.xi = math.atan2(sxi, cxi)
        self.scheduling = StabilizerScheduling(aero, self.xi)
        ratio = d.derivative_table["stabilizer_effectiveness_ratio"]
        V0, a0, h0 = reference.speed, reference.alpha, reference.altitude
        _, _, rho0, sound0 = isa(h0)
        e0 = aero.entries(V0 / sound0, h0)
        self.frozen = {"CLq": float(e0[_E["CLq"]]), "Cmq_total": float(e0[_E["Cmq"]] + e0[_E["Cmalphadot"]]),
                       "air_density": float(rho0), "cos_alpha_xi": math.cos(a0 + self.xi)}
        n, k = len(STATES), len(INPUTS)
        A = np.zeros((N_PARAMETERS + 1, n, n))
        B = np.zeros((N_PARAMETERS + 1, n, k))
        s, u = _S, _U
        A[0, s["alpha"], s["q"]] = 1.0 - rho0 * S * c * self.frozen["CLq"] / (4.0 * m)
        A[0, s["theta"], s["q"]] = 1.0
        B[0, s["V"], u["thrust"]] = self.frozen["cos_alpha_xi"] / m
        B[0, s["q"], u["thrust"]] = z_t / Iyy
        B[1, s["alpha"], u["thrust"]] = -1.0 / m
        A[2, s["q"], s["q"]] = S * c * c * self.frozen["Cmq_total"] / (2.0 * Iyy)
        B[3, s["alpha"], u["fictitious"]] = G0
        B[4, s["V"], u["fictitious"]] = -G0
        A[4, s["h"], s["V"]] = 1.0
        B[5, s["alpha"], u["fictitious"]] = -S / m
        B[6, s["alpha"], u["elevator"]] = -S / m
        B[6, s["alpha"], u["stabilizer"]] = -S * ratio / m
        B[7, s["V"], u["fictitious"]] = -S / m
        B[8, s["q"], u["elevator"]] = S * c / Iyy
        B[8, s["q"], u["stabilizer"]] = S * c * ratio / Iyy
        B[9, s["q"], u["fictitious"]] = S * c / Iyy
        self.A, self.B = A, B
        self.L_el = B[:, :, [u["elevator"]]].copy()
        self.L_el[0] = 0.0
        rho_ref = self.rho([V0, a0, 0.0, reference.theta, h0])
        self.L_T = np.zeros((N_PARAMETERS + 1, n, 1))
        self.L_T[0] = (B[0] + np.tensordot(rho_ref, B[1:], axes=1))[:, [u["thrust"]]]
        self.reference_rho = rho_ref

    def rho(self, x):
        """Scheduling parameters (9,) at x = [V, alpha, q, theta, h] (measured signals only)."""
        V, alpha, _, theta, h = (float(v) for v in x[:5])
        return np.array(self.scheduling.values(V, alpha, theta, h))

    def matrices(self, rho):
        """(A(rho) (5, 5), B(rho) (5, 4)); rho (9,).

        ``affine_eval`` multiplies as ``np.tensordot(rho, A[1:], axes=1)`` does (the same numbers) without its
        set-up per call: the pulse comparisons and the LPV plant call this per right-hand side."""
        return affine_eval(self.A, rho), affine_eval(self.B, rho)

    def derivative(self, x, u, rho=None):
        """x' of the LPV model at state x (5,), inputs u (4,) (the fictitious input is u[3] = 1)."""
        A, B = self.matrices(self.rho(x) if rho is None else rho)
        return A @ np.asarray(x, float) + B @ np.asarray(u, float)

    def nonlinear_derivative(self, x, u):
        """x' of the nonlinear rigid body (beta = p = r = phi = 0, lateral surfaces zero) at the same point."""
        V, alpha, q, theta, h = (float(v) for v in x[:5])
        x12 = np.array([V, alpha, 0.0, 0.0, q, 0.0, 0.0, theta, 0.0, h, 0.0, 0.0])
        u7 = np.zeros(7)
        u7[0], u7[1], u7[2] = u[2], u[0], u[1]
        f = self.rigid_body.derivatives(x12, u7)
        return np.array([f[0], f[1], f[4], f[7], f[9]])

    def parameter_box(self, envelope=PAPER_ENVELOPE, n=(23, 25, 10, 9)):
        """(min (9,), max (9,)) of rho over a grid of the envelope (speed, alpha, altitude, gamma)."""
        vals = [self.rho([V, a, 0.0, a + g, h])
                for V in np.linspace(*envelope["speed_m_s"], n[0])
                for a in np.linspace(*envelope["alpha_rad"], n[1])
                for h in np.linspace(*envelope["altitude_m"], n[2])
                for g in np.linspace(*envelope["gamma_rad"], n[3])]
        vals = np.array(vals)
        return vals.min(axis=0), vals.max(axis=0)

    def to_dict(self, envelope=PAPER_ENVELOPE, created_by="design.fdi.stabilizer_lpv"):
        """The affine LPV model file (format of :mod:`design.fdi.affine_lpv`), box over ``envelope``."""
        lo, hi = self.parameter_box(envelope)
        ref = self.reference
        return {
            "format": "affine-lpv-model", "version": 1, "created_by": created_by,
            "description": f"Longitudinal affine LPV model of {self.rigid_body.data.name} for FDI (Szaszi et al., "
                           "Section 4 and Appendix B): inputs elevator, stabilizer, thrust, fictitious = 1; nine "
                           "scheduling parameters; see design/fdi/stabilizer_lpv.py",
            "aircraft": self.rigid_body.data.name,
            "parameters": [{"name": nme, "unit": un, "min": float(a), "max": float(b)}
                           for nme, un, a, b in zip(PARAMETERS, PARAMETER_UNITS, lo, hi)],
            "envelope": {k: list(v) for k, v in envelope.items()},
            "states": list(STATES), "state_units": list(STATE_UNITS),
            "inputs": list(INPUTS), "input_units": list(INPUT_UNITS),
            "outputs": list(STATES),
            "A": self.A.tolist(), "B": self.B.tolist(), "C": np.eye(len(STATES)).tolist(),
            "faults": [{"name": "elevator", "unit": "rad", "L": self.L_el.tolist()},
                       {"name": "thrust", "unit": "N", "L": self.L_T.tolist()}],
            "reference": {"speed_m_s": ref.speed, "altitude_m": ref.altitude, "alpha_rad": ref.alpha,
                          "theta_rad": ref.theta, "elevator_rad": ref.elevator, "stabilizer_rad": ref.stabilizer,
                          "thrust_N": ref.thrust},
            "reference_rho": self.reference_rho.tolist(),
            "frozen_at_reference": self.frozen,
            "fictitious_input": {"name": "fictitious", "value": 1.0},
            "scheduling": {
                "evaluator": "design.fdi.stabilizer_lpv:StabilizerScheduling.from_block",
                "aircraft": self.rigid_body.data.name, "inertia_set": self.rigid_body.data.inertia_set,
                "signals": ["V", "alpha", "theta", "h"], "signal_units": ["m/s", "rad", "rad", "m"],
                "parameters_order": list(PARAMETERS),
                "constants": {"thrust_inclination_rad": self.xi},
                "definitions": {
                    "gamma": "theta - alpha (rad; wings level, no sideslip)",
                    "qbar": "0.5 * density(h) * V^2 (Pa; ISA of models.atmosphere)",
                    "entries": "models.derivative_aero entries at Mach V / a(h) and altitude h (CL0, CLalpha, "
                               "CD0, CDk, Cm0, Cmalpha, CLdeltae, Cmdeltae)",
                    "CL_w, CD, Cm_w": "CL0 + CLalpha alpha, CD0 + CDk CL_w^2, Cm0 + Cmalpha alpha",
                },
            },
        }


def paper_table1_ranges(model, envelope=PAPER_ENVELOPE, n=(23, 25, 10, 9)):
    """The paper's nine Table 1 quantities over ``envelope``, computed from this project's aircraft model.

    Definitions as printed (qbar, qbar/V, 1/V, gamma, CL_basic qbar/V, dCL/ddel qbar/V, CD qbar (for the
    paper's CD_Mach qbar, a term this model does not separate), dCm/ddel qbar, Cm_basic qbar), SI, per rad.

    Returns
    -------
    list of dict: name, unit, min, max, paper_min, paper_max
    """
    aero = model.aero
    rows = []
    for V in np.linspace(*envelope["speed_m_s"], n[0]):
        for h in np.linspace(*envelope["altitude_m"], n[2]):
            _, _, rho_air, sound = isa(h)
            e = aero.entries(V / sound, h)
            qbar = 0.5 * rho_air * V * V
            for a in np.linspace(*envelope["alpha_rad"], n[1]):
                CLw = e[_E["CL0"]] + e[_E["CLalpha"]] * a
                for g in (envelope["gamma_rad"][0], envelope["gamma_rad"][1]):
                    rows.append([qbar, qbar / V, 1.0 / V, g, CLw * qbar / V, e[_E["CLdeltae"]] * qbar / V,
                                 (e[_E["CD0"]] + e[_E["CDk"]] * CLw * CLw) * qbar, e[_E["Cmdeltae"]] * qbar,
                                 (e[_E["Cm0"]] + e[_E["Cmalpha"]] * a) * qbar])
    rows = np.array(rows)
    return [{"name": p[0], "unit": p[1], "min": float(lo), "max": float(hi), "paper_min": p[2], "paper_max": p[3]}
            for p, lo, hi in zip(PAPER_TABLE1, rows.min(axis=0), rows.max(axis=0))]


def approximation_report(model, n_samples=2000, seed=0, envelope=PAPER_ENVELOPE):
    """Max |f_LPV - f_nonlinear| per state over random states and inputs of the envelope (5,)."""
    rng = np.random.default_rng(seed)
    err = np.zeros(len(STATES))
    scale = np.zeros(len(STATES))
    for _ in range(n_samples):
        V = rng.uniform(*envelope["speed_m_s"])
        a = rng.uniform(*envelope["alpha_rad"])
        h = rng.uniform(*envelope["altitude_m"])
        g = rng.uniform(*envelope["gamma_rad"])
        q = rng.uniform(-0.1, 0.1)
        x = [V, a, q, a + g, h]
        u = [rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1), rng.uniform(0.0, 6e5), 1.0]
        f_nl = model.nonlinear_derivative(x, u)
        err = np.maximum(err, np.abs(model.derivative(x, u) - f_nl))
        scale = np.maximum(scale, np.abs(f_nl))
    return {"n_samples": n_samples, "derivative_max_abs_error": err.tolist(),
            "derivative_max_abs": scale.tolist(), "states": list(STATES)}


def pulse_comparison(model, plant, amplitude=math.radians(6.0), start=1.0, duration=4.0, t_final=100.0, dt=0.01):
    """The paper's Fig. 1: an elevator pulse from trim, nonlinear plant against the LPV model.

    Both take the same elevator actuator (the plant's lag, 27/(s+27) for the 747); thrust and
    stabiliser commands are held at trim. The LPV model is flown with rho computed from its own state
    (RK4, step ``dt``), the nonlinear plant by :meth:`AircraftPlant.step_rk4`.

    Returns
    -------
    dict: t (nt,), nonlinear (nt, 5), lpv (nt, 5), elevator (nt,), max_abs_error (5,), rms_error (5,)
    """
    ref = model.reference
    x0 = plant.initial_state({"V": ref.speed, "h": ref.altitude, "alpha": ref.alpha, "theta": ref.theta,
                              "elevator": ref.elevator, "stabilizer": ref.stabilizer, "thrust": ref.thrust})
    u_hold = plant.hold_commands(x0)
    bw = plant.actuators.bandwidth[0]
    steps = int(round(t_final / dt))
    t = np.arange(steps + 1) * dt
    xs = list(x0)
    z = np.array([ref.speed, ref.alpha, 0.0, ref.theta, ref.altitude, ref.elevator])   # LPV state + elevator actuator
    nl = np.empty((steps + 1, 5))
    lp = np.empty((steps + 1, 5))
    elev = np.empty(steps + 1)
    idx = [0, 1, 4, 7, 9]
    ih, T = ref.stabilizer, ref.thrust

    def f(zz, cmd):
        xdot = model.derivative(zz[:5], [zz[5], ih, T, 1.0])
        return np.append(xdot, bw * (cmd - zz[5]))

    for k in range(steps + 1):
        nl[k] = [xs[i] for i in idx]
        lp[k] = z[:5]
        elev[k] = xs[12]
        if k == steps:
            break
        cmd = u_hold.copy()
        if start <= t[k] + 1e-12 < start + duration:
            cmd[1] = ref.elevator + amplitude
        xs = plant.step_rk4_values(xs, cmd.tolist(), dt=dt, substeps=1)
        c = cmd[1]
        k1 = f(z, c)
        k2 = f(z + 0.5 * dt * k1, c)
        k3 = f(z + 0.5 * dt * k2, c)
        k4 = f(z + dt * k3, c)
        z = z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    diff = lp - nl
    return {"t": t, "nonlinear": nl, "lpv": lp, "elevator": elev,
            "max_abs_error": np.abs(diff).max(axis=0).tolist(),
            "rms_error": np.sqrt((diff ** 2).mean(axis=0)).tolist()}


def plot_pulse_comparison(result, outdir, name="b747_fig1_elevator_pulse.png"):
    """Fig. 1 layout: the five states and the elevator against time, nonlinear (solid) and LPV (dashed)."""
    import os
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(outdir, exist_ok=True)
    t = result["t"]
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    labels = ("V (m/s)", "alpha (deg)", "q (deg/s)", "theta (deg)", "h (m)")
    scale = (1.0, 180 / math.pi, 180 / math.pi, 180 / math.pi, 1.0)
    for i, ax in enumerate(axes.flat[:5]):
        ax.plot(t, result["nonlinear"][:, i] * scale[i], "b-", label="nonlinear")
        ax.plot(t, result["lpv"][:, i] * scale[i], "r--", label="LPV")
        ax.set_ylabel(labels[i])
        ax.grid(True)
    axes.flat[5].plot(t, np.degrees(result["elevator"]), "k-")
    axes.flat[5].set_ylabel("elevator (deg)")
    axes.flat[5].grid(True)
    axes.flat[0].legend()
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Elevator pulse 6 deg for 4 s at 9000 m, 241 m/s: nonlinear 747 vs affine LPV (cf. Szaszi et al., Fig. 1)")
    fig.tight_layout()
    path = os.path.join(outdir, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


class StabilizerLPVPlant:
    """The affine LPV model flown as a plant (the paper's "LPV model" runs, Figs. 4-5).

    State (8,): V, alpha, q, theta, h (the LPV states), then the elevator and stabiliser actuator
    positions (rad) and the total thrust (N). Commands (7,) in the aircraft plant's order (thrust_cmd,
    elevator_cmd, stabilizer_cmd, ...: the lateral ones are ignored); the actuators are the aircraft's
    own first-order lags (position limits applied to the commands, no rate limits: below them the
    aircraft's lags are linear too). Faults (ChannelFaults or HeldFaults, channels as the aircraft
    plant: 0 thrust, 1 elevator, 2 stabilizer) act on the actuator outputs as in models.faults:
    delivered = effectiveness * actuator + bias + additive. rho is computed from the state at each
    stage (the measured signals), as a filter would from sensors.

    Parameters
    ----------
    model : StabilizerFDIModel
    plant : models.plant.AircraftPlant of the same aircraft (actuator and engine constants)
    """

    def __init__(self, model, plant):
        self.model = model
        self.surfaces = plant.surfaces
        bw = plant.actuators.bandwidth
        self._bw = (float(bw[0]), float(bw[1]))
        self._lim = (float(plant.actuators.position_limit[0]), float(plant.actuators.position_limit[1]))
        self._inv_tau = 1.0 / plant.engine.time_constant
        self._plant = plant

    def initial_state(self, trim):
        """State (8,) from a dict with V, h, alpha, theta and optionally elevator, stabilizer, thrust, q."""
        return np.array([float(trim["V"]), float(trim.get("alpha", 0.0)), float(trim.get("q", 0.0)),
                         float(trim.get("theta", 0.0)), float(trim["h"]), float(trim.get("elevator", 0.0)),
                         float(trim.get("stabilizer", 0.0)), float(trim.get("thrust", 0.0))])

    def hold_commands(self, x):
        """Commands (7,) that hold the actuators where ``x`` has them."""
        c = np.zeros(7)
        c[0], c[1], c[2] = x[7], x[5], x[6]
        return c

    def max_thrust(self, x):
        return self._plant.propulsion.max_thrust(float(x[0]), density(float(x[4])))

    def _delivered(self, x, faults):
        from models.faults import ChannelFaults
        act = [float(x[7]), float(x[5]), float(x[6]), 0.0, 0.0, 0.0, 0.0]
        if faults is None:
            return act
        held = faults.held() if isinstance(faults, ChannelFaults) else faults
        return held.apply(act)

    def derivatives(self, x, commands, faults=None, max_thrust=None):
        """dx/dt (8,)."""
        x = np.asarray(x, float)
        d = self._delivered(x, faults)
        xdot = self.model.derivative(x[:5], [d[1], d[2], d[0], 1.0])
        T_max = self.max_thrust(x) if max_thrust is None else max_thrust
        e_cmd = min(max(commands[1], -self._lim[0]), self._lim[0])
        s_cmd = min(max(commands[2], -self._lim[1]), self._lim[1])
        T_cmd = min(max(commands[0], 0.0), T_max)
        return np.concatenate([xdot, [self._bw[0] * (e_cmd - x[5]), self._bw[1] * (s_cmd - x[6]),
                                      (T_cmd - x[7]) * self._inv_tau]])

    def step_rk4(self, x, commands, faults=None, dt=0.01, substeps=1):
        """Classical RK4 over dt (commands, faults and full-throttle thrust held)."""
        x = np.asarray(x, float)
        T_max = self.max_thrust(x)
        h = dt / substeps
        for _ in range(substeps):
            k1 = self.derivatives(x, commands, faults, T_max)
            k2 = self.derivatives(x + 0.5 * h * k1, commands, faults, T_max)
            k3 = self.derivatives(x + 0.5 * h * k2, commands, faults, T_max)
            k4 = self.derivatives(x + h * k3, commands, faults, T_max)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def outputs(self, x, faults=None):
        """Measured signals by the aircraft plant's names (those the closed loop reads)."""
        d = self._delivered(x, faults)
        V, alpha, q, theta, h = (float(v) for v in x[:5])
        return {"V": V, "alpha": alpha, "q": q, "theta": theta, "h": h, "gamma": theta - alpha,
                "delta_elevator": float(x[5]), "delta_stabilizer": float(x[6]), "thrust": float(x[7]),
                "elevator_eff": d[1], "stabilizer_eff": d[2], "thrust_eff": d[0]}
