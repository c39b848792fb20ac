"""Closed-loop fault detection simulation: plant + LTI controller + LPV FDI filter bank (before any FMU).

The paper's experiment (Szaszi et al., Section 6, Figs. 3-7): the
H-infinity controller flies a flight-path-angle square wave and an airspeed
step, actuator loss-of-effectiveness faults are injected, and the filter
bank's residuals are watched; the plant is either the affine LPV model
(:class:`design.fdi.lpv_plant.LPVPlant`) or the nonlinear aircraft
(:class:`models.plant.AircraftPlant`).

Time stepping (fixed step dt, the scheme a co-simulation master uses, so an
FMU harness can reproduce it to rounding)::

    for k = 0, 1, ...:   t_k = k dt
        faults_k = scenario schedule at t_k            (held over the step)
        y_k      = plant.outputs(x_k, faults_k)        (dict of measured signals)
        c_k      = [gamma_ref(t_k), speed_ref(t_k), y_k.gamma, y_k.V, y_k.q, y_k.theta]
                   (+ Vdot_g = V-dot(x_k) / g when the controller measures it, the 747)
        u_k      = controller output C xc_k + D (c_k - in_off) + out_off   (thrust_cmd, elevator_cmd)
        rho_k    = scheduling(y_k.V, y_k.alpha, y_k.theta, y_k.h)
        yf_k, uf_k = filter outputs [V, alpha, q, theta, h] and inputs
                     [delta_elevator, thrust, 1] taken from y_k
        r_k      = M w_k - H yf_k (+ J uf_k)            (logged with y_k at t_k)
        x_{k+1}  = plant.step_rk4(x_k, [u_k, 0 x 5], faults_k, dt)
        xc_{k+1} = Ad xc_k + Bd (c_k - in_off)         (exact ZOH of the LTI controller)
        w_{k+1}  = exact ZOH of w' = N(rho_k) w - G(rho_k) yf_k + F(rho_k) uf_k over dt
                   (rho_k, yf_k, uf_k held; one expm of the augmented matrix)

Initial state: the plant at the controller's trim (with its stabiliser,
when it has one, held there by its command), controller state 0, filter
states w_0 = P x_0 (residuals start at 0).

The experiment of the paper (calibration, validation and faulty runs on both plants, thresholds and
detection) is :func:`design.closed_loop.experiment.run_fdi_experiment`; thresholds and detection
metrics are in :mod:`design.closed_loop.detection`, plots in :mod:`design.closed_loop.plots`, the
``fdi-sim`` command in :mod:`design.closed_loop.fdi_sim_cli`.
"""
import csv
import math
import os
from dataclasses import dataclass

import numpy as np

from design.closed_loop.scenario import Scenario
from models.faults import FaultSchedule, TimedFault

FILTER_INPUT_SIGNALS = {"elevator": "delta_elevator", "stabilizer": "delta_stabilizer", "thrust": "thrust",
                        "fictitious": 1.0}
"""Where each filter input comes from: a plant output name, or a constant (the fictitious input)."""
LOGGED = ("V", "alpha", "q", "theta", "h", "gamma", "delta_elevator", "thrust", "elevator_eff", "thrust_eff")


class ClosedLoopError(ValueError):
    """Bad scenario or inconsistent artifacts; one-line message."""


def fault_schedule(scenario):
    """The models.faults.FaultSchedule of a scenario's faults (FaultSpec or TimedFault, by channel name)."""
    return FaultSchedule([TimedFault(f.channel, f.kind, f.start, f.stop, f.magnitude) for f in scenario.faults])


def faults_lookup(schedule):
    """``schedule.at`` as a function of t (s) that builds each distinct ChannelFaults once.

    Without a time-varying additive signal (a callable magnitude) the faults at t depend only on which of the
    schedule's faults are active, so the ChannelFaults made the first time a set of active faults is seen is
    returned again for every later t with the same set (the same numbers; the closed loop only reads it).
    """
    if any(callable(f.magnitude) for f in schedule.faults):
        return schedule.at
    made = {}

    def at(t):
        key = tuple(f.active(t) for f in schedule.faults)
        faults = made.get(key)
        if faults is None:
            faults = made[key] = schedule.at(t)
        return faults
    return at


@dataclass
class ClosedLoopResult:
    """Time series of one run, sampled at t_k = k dt (k = 0..n-1).

    Attributes
    ----------
    t : (n,), s
    signals : dict name -> (n,), plant outputs (LOGGED), SI
    commands : (n, 2), thrust_cmd (N), elevator_cmd (rad)
    references : (n, 2), gamma_ref (rad), speed_ref (m/s)
    residuals : (n, n_r); residual_names : list
    true_faults : dict channel -> (n,), delivered - actuator output (rad / N)
    rho : (n, N); box_violation : float, largest excursion of rho outside the box, relative to its width
    scenario : design.closed_loop.scenario.Scenario; plant : str
    """
    t: np.ndarray
    signals: dict
    commands: np.ndarray
    references: np.ndarray
    residuals: np.ndarray
    residual_names: list
    residual_faults: list
    true_faults: dict
    rho: np.ndarray
    box_violation: float
    scenario: Scenario
    plant: str

    def write_csv(self, path):
        """One column per logged signal (SI units in the header)."""
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        cols = [("t_s", self.t)]
        cols += [(k, v) for k, v in self.signals.items()]
        cols += [("thrust_cmd_N", self.commands[:, 0]), ("elevator_cmd_rad", self.commands[:, 1]),
                 ("gamma_ref_rad", self.references[:, 0]), ("speed_ref_m_s", self.references[:, 1])]
        cols += [(n, self.residuals[:, i]) for i, n in enumerate(self.residual_names)]
        cols += [(f"fault_{k}", v) for k, v in self.true_faults.items()]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([c[0] for c in cols])
            for row in zip(*(c[1] for c in cols)):
                w.writerow([f"{v:.12g}" for v in row])
        return path


def expm_small(A, order=12):
    """Matrix exponential of a small matrix by scaling and squaring of a Taylor polynomial.

    exp(A) = (T_order(A / 2^s))^(2^s) with s chosen so ||A / 2^s||_1 <= 1/2,
    truncation error below (1/2)^(order+1) / (order+1)! (about 2e-14 for order 12)
    relative to the norm. Plain NumPy products only: scipy.linalg.expm was
    seen to take 15 ms for an 8 x 8 matrix under BLAS thread contention,
    this takes about 30 us.
    """
    A = np.asarray(A, dtype=float)
    nrm = np.abs(A).sum(axis=0).max() if A.size else 0.0
    s = 0 if nrm <= 0.5 else int(math.ceil(math.log2(nrm / 0.5)))
    X = A / (2.0 ** s)
    n = A.shape[0]
    E = np.eye(n)
    term = np.eye(n)
    for k in range(1, order + 1):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


class _ZOHFilterBank:
    """Exact zero-order-hold stepping of a stacked filter bank (design.fdi.filter_bank.FilterBank)."""

    def __init__(self, bank):
        self.bank = bank
        n = bank.n_w
        self._aug = np.zeros((n + 1, n + 1))
        self._coef = np.ones(bank.n_parameters + 1)
        self._Nflat = bank.N.reshape(bank.N.shape[0], -1)

    def step(self, w, rho, y, u, dt):
        n = self.bank.n_w
        self._coef[1:] = rho
        Nk = (self._coef @ self._Nflat).reshape(n, n)
        b, _ = self.bank.derivatives(rho, np.zeros(n), y, u)
        self._aug[:n, :n] = Nk * dt
        self._aug[:n, n] = b * dt
        E = expm_small(self._aug)
        return E[:n, :n] @ w + E[:n, n]


def simulate_closed_loop(controller, filter_bank, plant, scenario, scheduling, plant_name=None, progress=None):
    """Run one scenario (see the module docstring for the exact stepping).

    Parameters
    ----------
    controller : design.control.hinf.LTIController (or an lti-controller dict)
    filter_bank : design.fdi.filter_bank.FilterBank (or a filter bank dict), or None (no residuals)
    plant : models.plant.AircraftPlant or design.fdi.lpv_plant.LPVPlant
        Anything with initial_state(dict), outputs(x, faults) -> dict and
        step_rk4(x, commands (7,), faults, dt).
    scenario : design.closed_loop.scenario.Scenario (its stop_time, step_size, gamma and speed commands
        about the controller's trim, and faults; e.g. from :mod:`design.closed_loop.manoeuvres`)
    scheduling : callable (V, alpha, theta, h) -> rho, e.g. design.fdi.model.SchedulingFunction
        (needed only with a filter bank)
    plant_name : str, label for the result (default the plant's class name)
    progress : design.common.progress.ProgressBar-like with update(), optional

    Returns
    -------
    ClosedLoopResult
    """
    from design.control.hinf import LTIController
    if isinstance(controller, dict):
        controller = LTIController(controller)
    if isinstance(filter_bank, dict):
        filter_bank = load_bank(filter_bank)
    trim = controller.artifact["trim"]
    needed = ("gamma_ref", "speed_ref", "gamma", "V", "q", "theta")
    accel = list(controller.inputs) == list(needed) + ["Vdot_g"]
    if list(controller.inputs) != list(needed) and not accel:
        raise ClosedLoopError(f"controller.inputs: expected {list(needed)} (+ Vdot_g), got {controller.inputs}")
    if list(controller.outputs) != ["thrust_cmd", "elevator_cmd"]:
        raise ClosedLoopError(f"controller.outputs: expected ['thrust_cmd', 'elevator_cmd'], got {controller.outputs}")
    init = {"V": trim["speed_m_s"], "h": trim["altitude_m"], "alpha": trim["alpha_rad"],
            "theta": trim["theta_rad"], "elevator": trim["elevator_rad"], "thrust": trim["thrust_N"]}
    if trim.get("stabilizer_rad") is not None:
        init["stabilizer"] = trim["stabilizer_rad"]
    x = plant.initial_state(init)
    xc = controller.initial_state()
    gamma0, V0 = trim["gamma_rad"], trim["speed_m_s"]
    dt = scenario.step_size
    n = int(round(scenario.stop_time / dt)) + 1
    faults_at = faults_lookup(fault_schedule(scenario))
    if filter_bank is not None:
        fb_outputs = _bank_names(filter_bank, "outputs")
        fb_inputs = _bank_names(filter_bank, "inputs")
        for name in fb_inputs:
            if name not in FILTER_INPUT_SIGNALS:
                raise ClosedLoopError(f"filter bank input {name!r}: no signal for it (known: {list(FILTER_INPUT_SIGNALS)})")
        zoh = _ZOHFilterBank(filter_bank)
        n_r = filter_bank.n_r
        res_names = list(filter_bank.residual_names)
        res_faults = [filter_bank.faults[k] for k, sl in enumerate(filter_bank.residual_slices)
                      for _ in range(sl.stop - sl.start)]
        lo, hi = filter_bank.rho_min, filter_bank.rho_max
        width = hi - lo
        n_rho = filter_bank.n_parameters
    else:
        n_r, res_names, res_faults, n_rho = 0, [], [], 0
    t = np.arange(n) * dt
    sig = {k: np.empty(n) for k in LOGGED}
    cmds = np.empty((n, 2))
    refs = np.empty((n, 2))
    R = np.zeros((n, n_r))
    RHO = np.zeros((n, n_rho))
    faults_true = {"elevator": np.empty(n), "thrust": np.empty(n)}
    w = None
    violation = 0.0
    commands = np.array(plant.hold_commands(x), float) if hasattr(plant, "hold_commands") else np.zeros(7)
    commands[3:] = 0.0     # lateral surfaces centred; thrust and elevator are set by the controller each step
    if accel:
        from models.atmosphere import G0
    for k in range(n):
        tk = t[k]
        faults = faults_at(tk)
        y = plant.outputs(x, faults)
        for name in LOGGED:
            sig[name][k] = y[name]
        faults_true["elevator"][k] = y["elevator_eff"] - y["delta_elevator"]
        faults_true["thrust"][k] = y["thrust_eff"] - y["thrust"]
        c = np.array([scenario.reference("gamma", gamma0, tk), scenario.reference("speed", V0, tk),
                      y["gamma"], y["V"], y["q"], y["theta"]])
        if accel:      # V-dot does not depend on the commands (actuators are states)
            c = np.append(c, plant.derivatives(x, commands, faults)[0] / G0)
        u = controller.output(xc, c)
        cmds[k] = u
        refs[k] = c[:2]
        if filter_bank is not None:
            rho = np.asarray(scheduling(y["V"], y["alpha"], y["theta"], y["h"]), float)
            RHO[k] = rho
            violation = max(violation, float(np.max(np.maximum(lo - rho, rho - hi) / width)))
            yf = np.array([y[s] for s in fb_outputs])
            uf = np.array([FILTER_INPUT_SIGNALS[s] if isinstance(FILTER_INPUT_SIGNALS[s], float)
                           else y[FILTER_INPUT_SIGNALS[s]] for s in fb_inputs])
            if w is None:
                w = filter_bank.initial_state(yf) if filter_bank.P is not None else np.zeros(filter_bank.n_w)
            R[k] = filter_bank.M @ w - filter_bank.H @ yf + filter_bank.J @ uf
        if k < n - 1:
            commands[0], commands[1] = u[0], u[1]
            x_next = plant.step_rk4(x, commands, faults, dt)
            xc = controller.step(xc, c, dt)
            if filter_bank is not None:
                w = zoh.step(w, rho, yf, uf, dt)
            x = x_next
        if progress is not None:
            progress.update()
    return ClosedLoopResult(t, sig, cmds, refs, R, res_names, res_faults, faults_true, RHO, max(violation, 0.0),
                            scenario, plant_name or type(plant).__name__)


def _bank_names(bank, key):
    """Output/input names of a FilterBank: from the bank dict it was built from when present."""
    names = getattr(bank, "_names_" + key, None)
    if names is not None:
        return names
    if key == "outputs":
        return ["V", "alpha", "q", "theta", "h"][:bank.n_outputs]
    return ["elevator", "thrust", "fictitious"][:bank.n_inputs]


def load_bank(bank_dict):
    """FilterBank from a filter bank dict, remembering its input and output names."""
    from design.fdi.filter_bank import FilterBank
    fb = FilterBank(bank_dict)
    fb._names_outputs = list(bank_dict.get("outputs") or _bank_names(fb, "outputs"))
    fb._names_inputs = list(bank_dict.get("inputs") or _bank_names(fb, "inputs"))
    if len(fb._names_outputs) != fb.n_outputs or len(fb._names_inputs) != fb.n_inputs:
        raise ClosedLoopError("filter bank outputs/inputs: names do not match the matrix sizes")
    return fb
