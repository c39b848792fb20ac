"""FMU slave: the full-model geometric FDI bank of all seven actuator channels (``artifacts/fdi_full_filters.json``).

The bank (:class:`design.fdi.filter_bank.FilterBank`, designed by ``python -m
design fdi`` on the model of ``python -m design fdi-full-model``) runs

    w' = N w - G y + F(rho) [1],    r = M w - H y,
    y = [V, alpha, beta, p, q, r, phi, theta],   rho = f(y, h, u) - A_ref y

(:class:`design.fdi.full_scheduling.FullScheduling`: the rigid-body equations
at the measured state and the nominal actuator outputs u). One residual per
group of channels that Proposition 4 can isolate (``thrust``, ``elevator``,
``right_aileron+left_aileron``, ``right_flap+left_flap``, ``rudder`` for FASER);
a group residual is blind to every other group.

Signals
-------
inputs       ``V alpha beta p q r phi theta h`` (aircraft outputs), the measured actuator
             outputs ``thrust``, ``delta_<surface>`` (six), and the commands
             ``thrust_cmd``, ``<surface>_cmd`` (seven)
parameters   ``threshold.<group>`` (alarm threshold on |residual|, rad or N), ``substeps``
             (RK4 steps of the nominal actuators per communication step: the aircraft's),
             ``use_commands`` (Boolean, default true: u from the nominal actuator and engine
             model driven by the commands, :class:`fmus.pythonfmu.nominal_actuators.NominalActuators`;
             false: u = the measured actuator outputs, blind to a stuck actuator)
outputs      ``residual.<group>``, ``alarm.<group>`` (Boolean, |residual| > threshold)

The variable names follow FMI's *flat* naming convention (a group name
contains ``+``). Timing as the longitudinal bank's FMU
(:mod:`fmus.pythonfmu.slaves.fdi_filter_bank_fmu`): outputs at a point from
the state and the inputs of that point; ``do_step(t, h)`` is the exact
zero-order hold of the filter with rho, y held at t (the linear part A_ref y
is inside the hold; the remainder rho is held). The held values are those
of the middle of the step, to second order: y and h extrapolated from the
previous point (1.5 y_k - 0.5 y_k-1; y_k on the first step), and, with
``use_commands``, the mean of the nominal actuator outputs at t and t + h
(they step first, like the plant; the commands are held, and f is affine in
u). With y and u simply held at t (first order) the fault-free residual
peaks of heading steps with a flight-path square wave (60 s) were 0.074 N
(thrust), 1.1e-3 rad (flap group), 1.2e-2 rad (aileron group) and 6.5e-4
rad (rudder); with the mid-step values 1.2e-3 N, 6.8e-5, 4.1e-4 and
6.4e-5 rad. w(0) = P x(0) and the nominal actuators at the measured
outputs, from the inputs set during initialisation mode (the residuals start
at zero; outputs read in initialisation mode already use that state).
"""
from fmus.pythonfmu.shared_models import aircraft_plant
from fmus.pythonfmu.slave_base import ProjectSlave, VectorOutput

import numpy as np

from design.fdi.filter_bank import FilterBank
from design.fdi.full_scheduling import STATES, FullScheduling
from fmus.pythonfmu.nominal_actuators import NominalActuators
from models.plant import SURFACES

#: Default alarm thresholds (N for thrust, rad otherwise), measured, not designed, for the bank that
#: ``python -m fmus build`` designs (decay rate 1 1/s): see docs/fmus_and_harness.md, "Full-model FDI bank".
DEFAULT_THRESHOLD = {"thrust": 0.5, "elevator": 2e-3, "right_aileron+left_aileron": 2e-3,
                     "right_flap+left_flap": 2e-3, "rudder": 2e-3}
THRESHOLD_FALLBACK = 1.0
STATE_DESCRIPTIONS = {"V": "airspeed", "alpha": "angle of attack", "beta": "sideslip angle", "p": "roll rate",
                      "q": "pitch rate", "r": "yaw rate", "phi": "roll angle", "theta": "pitch angle"}
UNITS = {"V": "m/s", "alpha": "rad", "beta": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s", "phi": "rad",
         "theta": "rad", "h": "m"}


class FdiFullBankFmu(ProjectSlave):
    """Full-model geometric FDI filter bank, seven channels in isolable groups (pythonfmu slave)."""

    description = ("Geometric LPV FDI filter bank on the full rigid-body model (Szaszi et al.): one residual per "
                   "group of actuator channels that Proposition 4 can isolate, blind to the other groups")
    naming_convention = "flat"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        bank = self.load_json_resource("artifacts", "fdi_full_filters.json")
        model = self.load_json_resource("artifacts", "fdi_full_model.json")
        self.bank = FilterBank(bank)
        block = model["scheduling"]
        plant = aircraft_plant(block["aircraft"], block.get("inertia_set"))   # shared data and aerodynamics
        self.scheduling = FullScheduling(block, rigid_body=plant.rigid_body)
        if list(bank.get("outputs", model["outputs"])) != list(STATES):
            raise ValueError(f"outputs: the full-model bank measures {', '.join(STATES)}")
        fault_units = {f["name"]: f.get("units", "1") for f in model["faults"]}
        self.nominal = NominalActuators(plant)
        ref = model.get("reference", {})
        x_ref = ref.get("x", [25.0] + [0.0] * 11)
        u_ref = ref.get("u", [0.0] * 7)
        from models.rigid_body import IDX
        measured = ["thrust"] + [f"delta_{s}" for s in SURFACES]
        commands = ["thrust_cmd"] + [f"{s}_cmd" for s in SURFACES]
        self.input_names = list(STATES) + ["h"] + measured + commands
        start = {s: float(x_ref[IDX[s]]) for s in list(STATES) + ["h"]}
        start.update(zip(measured, (float(v) for v in u_ref)))
        start.update(zip(commands, (float(v) for v in u_ref)))
        self.inputs = [start[n] for n in self.input_names]
        self._n_y = len(STATES)
        self._h_i = self._n_y
        self._meas = slice(self._n_y + 1, self._n_y + 8)
        self._cmd = slice(self._n_y + 8, self._n_y + 15)
        self.substeps = 1
        self.use_commands = True
        self._initializing = False
        self.faults = list(self.bank.faults)
        self.thresholds = [DEFAULT_THRESHOLD.get(f, THRESHOLD_FALLBACK) for f in self.faults]
        n = self.bank.n_w
        self._z = np.zeros(n + self.bank.n_outputs + self.bank.n_inputs)
        self.w = self._z[:n]
        self._coef = np.ones(self.bank.n_parameters + 1)
        self.point = VectorOutput(self._compute_point)
        self._previous = None             # (step size, y, h) of the previous communication point

        self.add_integer("substeps", "parameter", "RK4 steps of the nominal actuator models per communication "
                         "step (the aircraft FMU's substeps)", getter=lambda: self.substeps,
                         setter=self._set_substeps, start=1)
        self.add_boolean("use_commands", "parameter",
                         "true: u from a nominal actuator/engine model driven by the commands (sees stuck "
                         "actuators); false: u = measured actuator outputs",
                         getter=lambda: self.use_commands, setter=self._set_use_commands, start=True)
        for k, f in enumerate(self.faults):
            self.add_real(f"threshold.{f}", "parameter", fault_units.get(f, "1"),
                          f"alarm threshold on |residual.{f}|", getter=self.item_getter(self.thresholds, k),
                          setter=self.item_setter(self.thresholds, k, self.point.invalidate),
                          start=self.thresholds[k])
        for i, name in enumerate(self.input_names):
            if name in UNITS:
                unit, what = UNITS[name], f"measured {STATE_DESCRIPTIONS.get(name, 'altitude')}"
            elif name.endswith("_cmd"):
                unit, what = ("N" if name == "thrust_cmd" else "rad"), f"command {name}"
            else:
                unit, what = ("N" if name == "thrust" else "rad"), f"measured actuator output {name}"
            self.add_real(name, "input", unit, what, getter=self.item_getter(self.inputs, i),
                          setter=self.item_setter(self.inputs, i, self.point.invalidate), start=self.inputs[i])
        params = ["substeps", "use_commands"] + [f"threshold.{f}" for f in self.faults]
        all_inputs = list(self.input_names)
        for k, f in enumerate(self.faults):
            sl = self.bank.residual_slices[k]
            if sl.stop - sl.start != 1:
                raise ValueError(f"filters[{k}]: {sl.stop - sl.start} residuals; the FMU handles one per group")
            self.add_real(f"residual.{f}", "output", fault_units.get(f, "1"),
                          f"residual of the {f} filter (blind to the other groups)",
                          getter=self.point.getter(k), feedthrough=all_inputs, initial_dependencies=all_inputs)
        for k, f in enumerate(self.faults):
            self.add_boolean(f"alarm.{f}", "output", f"|residual.{f}| > threshold.{f}",
                             getter=self.point.getter(self.bank.n_r + k), feedthrough=all_inputs,
                             initial_dependencies=all_inputs + params)

    def _set_substeps(self, v):
        self.substeps = v

    def _set_use_commands(self, v):
        self.use_commands = bool(v)
        self.point.invalidate()

    def _u(self):
        return self.nominal.values() if self.use_commands else list(self.inputs[self._meas])

    def _compute_point(self):
        """[residual..., alarm...] at the current inputs and state; fills _z[n:] = [y; 1] and _coef[1:] = rho."""
        v = self.inputs
        if self._initializing:          # initialisation mode: the state follows the inputs set so far
            self._initial_state()
        y = v[:self._n_y]
        rho = self.scheduling.values(y, v[self._h_i], self._u())
        self._z[self.bank.n_w:] = y + [1.0]
        self._coef[1:] = rho
        r = self.bank.residuals_z(self._z).tolist()
        return r + [abs(rk) > thr for rk, thr in zip(r, self.thresholds)]

    def exit_initialization_mode(self):
        self.check_parameters_finite()
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            self.fail_setup(f"substeps: must be an integer >= 1, got {self.substeps!r}")
        for f, thr in zip(self.faults, self.thresholds):
            if not thr > 0.0:
                self.fail_setup(f"threshold.{f}: must be positive, got {thr!r}")
        bad = self.first_nonfinite_input()
        if bad is not None:
            self.fail_setup(f"input {bad[0]}: {bad[1]!r} is not a finite number at initialisation")
        self._initial_state()
        self._initializing = False
        self.point.invalidate()
        self.check_project_code()

    def enter_initialization_mode(self):
        self._initializing = True
        self.point.invalidate()

    def _initial_state(self):
        """w = P x and the nominal actuators at the measured outputs, from the current inputs."""
        self.w[:] = self.bank.initial_state(np.array(self.inputs[:self._n_y]))
        meas = self.inputs[self._meas]
        self.nominal.reset(meas[0], meas[1:])
        self._previous = None

    def do_step(self, current_time, step_size):
        if not self.inputs_are_finite(current_time):
            return False
        try:
            self.point.values()
        except ValueError as err:
            self.log_error(f"scheduling at t = {current_time:.6g} s: {err}")
            return False
        v = self.inputs
        y, h = v[:self._n_y], v[self._h_i]
        # the held signals of the step: y and h extrapolated to the middle of the step from the previous
        # point, the nominal actuator outputs averaged over it (they are known: commands held)
        if self._previous is not None and self._previous[0] == step_size:
            y_mid = [1.5 * a - 0.5 * b for a, b in zip(y, self._previous[1])]
            h_mid = 1.5 * h - 0.5 * self._previous[2]
        else:
            y_mid, h_mid = list(y), h
        if self.use_commands:
            u0 = self.nominal.values()
            cmd = v[self._cmd]
            self.nominal.step(cmd[0], cmd[1:], v[0], h, step_size, self.substeps)
            u_mid = [0.5 * (a + b) for a, b in zip(u0, self.nominal.values())]
        else:
            u_mid = self._u()
        try:
            self._coef[1:] = self.scheduling.values(y_mid, h_mid, u_mid)
        except ValueError as err:
            self.log_error(f"scheduling at t = {current_time:.6g} s: {err}")
            return False
        self._z[self.bank.n_w:self.bank.n_w + self._n_y] = y_mid
        self.w[:] = self.bank.zoh_step_z(self._coef, self._z, step_size)
        self._previous = (step_size, list(y), h)
        self.point.invalidate()
        return True
