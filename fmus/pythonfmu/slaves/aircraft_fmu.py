"""FMU slave: the nonlinear aircraft (6-DOF rigid body, surface actuators, engine, actuator faults).

Wraps :class:`models.plant.AircraftPlant`. Each ``do_step(t, h)`` calls
``AircraftPlant.step_rk4_values(x, commands, faults, h, substeps)``
(``step_rk4`` on lists): ``substeps`` classical RK4 steps with the commands,
the fault inputs and the full-throttle thrust held over the communication
step (zero-order hold).

Variables (SI units)
--------------------
parameters   ``substeps`` (Integer), ``x0.<state>`` for the 19 plant states
             (the initial state; start values: the trim of the build's
             default flight condition, see ``resources/artifacts/aircraft.json``)
inputs       ``thrust_cmd`` (N), ``<surface>_cmd`` (rad) for the six surfaces;
             per channel (thrust and the six surfaces) the fault inputs
             ``fault.<channel>.effectiveness`` (1), ``.stuck`` (Boolean),
             ``.bias`` and ``.additive`` (N or rad), see :mod:`models.faults`
outputs      every measured signal of ``AircraftPlant.outputs`` (29)

Outputs are functions of the state and of the fault inputs only (the
``*_eff`` outputs and ``nz`` depend directly on the fault inputs, nothing
depends directly on the commands); they are recomputed whenever the state
or a fault input changes.

A NaN or infinite input, an effectiveness outside [0, 1] or a state that
turns non-finite fails the step (fmi2Discard) with a logged fmi2Error
message naming the input.

The resources folder carries ``models/`` (with the aircraft data), the
project code of every FMU (this module among it), the entry script that
imports this class and ``artifacts/aircraft.json``.
"""
from fmus.pythonfmu.shared_models import aircraft_plant
from fmus.pythonfmu.slave_base import ProjectSlave, VectorOutput

import numpy as np

from models.faults import CHANNEL_UNITS, CHANNELS, ChannelFaults, FaultError
from models.plant import COMMAND_NAMES, COMMAND_UNITS, OUTPUT_NAMES, STATE_NAMES, STATE_UNITS, PlantInputError

OUTPUT_UNITS = {name: unit for name, unit in zip(STATE_NAMES, STATE_UNITS)}
OUTPUT_UNITS.update({"gamma": "rad", "throttle": "1", "nz": "1", "thrust": "N", "thrust_eff": "N"})
for _s in CHANNELS[1:]:
    OUTPUT_UNITS[_s + "_eff"] = "rad"

STATE_DESCRIPTIONS = {
    "V": "airspeed", "alpha": "angle of attack", "beta": "sideslip angle",
    "p": "roll rate (body x)", "q": "pitch rate (body y)", "r": "yaw rate (body z)",
    "phi": "roll angle", "theta": "pitch angle", "psi": "heading angle",
    "h": "altitude (up)", "north": "north position", "east": "east position",
    "thrust": "engine thrust state (along body x)",
}
for _s in CHANNELS[1:]:
    STATE_DESCRIPTIONS["delta_" + _s] = f"{_s.replace('_', ' ')} actuator position (trailing edge down / rudder left positive)"

OUTPUT_DESCRIPTIONS = dict(STATE_DESCRIPTIONS)
OUTPUT_DESCRIPTIONS.update({
    "gamma": "flight-path angle asin(hdot / V)",
    "thrust_eff": "thrust delivered to the airframe after faults",
    "throttle": "throttle that gives the engine state's thrust at the current V and altitude",
    "nz": "load factor along body -z, -qbar S CZ / (m g)",
})
for _s in CHANNELS[1:]:
    OUTPUT_DESCRIPTIONS[_s + "_eff"] = f"{_s.replace('_', ' ')} deflection delivered to the airframe after faults"

FAULT_FIELDS = ("effectiveness", "bias", "additive")


class AircraftFmu(ProjectSlave):
    """FASER aircraft: nonlinear plant with actuators, engine and fault inputs (pythonfmu slave)."""

    description = ("Nonlinear 6-DOF aircraft with first-order rate/position-limited surface actuators, "
                   "engine lag and actuator fault inputs; fixed-step RK4 inside each communication step")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        config = self.load_json_resource("artifacts", "aircraft.json")
        self.plant = aircraft_plant(config["aircraft"])
        x0 = np.asarray(config["initial_state"], dtype=float)
        self.substeps = int(config.get("substeps", 1))
        self.x0 = [float(v) for v in x0]
        self.x = [float(v) for v in x0]      # the state, a list (AircraftPlant.step_rk4_values)
        self.commands = [float(v) for v in self.plant.hold_commands(x0)]
        self.fault_values = {f: [1.0 if f == "effectiveness" else 0.0] * len(CHANNELS) for f in FAULT_FIELDS}
        self.stuck = [False] * len(CHANNELS)
        self._faults = ChannelFaults.healthy().held()
        self._faults_dirty = False
        self.outputs = VectorOutput(self._compute_outputs)     # OUTPUT_NAMES order
        self._failed = False

        self.add_integer("substeps", "parameter", "RK4 steps per communication step (>= 1)",
                         getter=lambda: self.substeps, setter=self._set_substeps, start=self.substeps)
        for i, name in enumerate(STATE_NAMES):
            self.add_real(f"x0.{name}", "parameter", STATE_UNITS[i], "initial " + STATE_DESCRIPTIONS[name],
                          getter=self.item_getter(self.x0, i), setter=self._x0_setter(i), start=self.x0[i])
        for i, name in enumerate(COMMAND_NAMES):
            what = "thrust" if i == 0 else CHANNELS[i].replace("_", " ") + " position"
            self.add_real(name, "input", COMMAND_UNITS[i], f"{what} command",
                          getter=self.item_getter(self.commands, i), setter=self.item_setter(self.commands, i),
                          start=self.commands[i])
        for k, ch in enumerate(CHANNELS):
            unit = CHANNEL_UNITS[k]
            self.add_real(f"fault.{ch}.effectiveness", "input", "1",
                          f"{ch} effectiveness in [0, 1] (1 healthy; loss of effectiveness k gives 1 - k)",
                          getter=self.item_getter(self.fault_values["effectiveness"], k),
                          setter=self._fault_setter("effectiveness", k), start=1.0)
            self.add_boolean(f"fault.{ch}.stuck", "input", f"{ch} actuator stuck where it is (true = frozen)",
                             getter=self.item_getter(self.stuck, k), setter=self._stuck_setter(k), start=False)
            self.add_real(f"fault.{ch}.bias", "input", unit, f"{ch} constant offset added after the actuator",
                          getter=self.item_getter(self.fault_values["bias"], k),
                          setter=self._fault_setter("bias", k), start=0.0)
            self.add_real(f"fault.{ch}.additive", "input", unit, f"{ch} additive fault signal (its current value)",
                          getter=self.item_getter(self.fault_values["additive"], k),
                          setter=self._fault_setter("additive", k), start=0.0)
        params = ["substeps"] + [f"x0.{n}" for n in STATE_NAMES]
        for name in OUTPUT_NAMES:
            feed = self._feedthrough_of(name)
            self.add_real(name, "output", OUTPUT_UNITS[name], OUTPUT_DESCRIPTIONS[name],
                          getter=self._output_getter(name), feedthrough=feed,
                          initial_dependencies=params + feed)

    # ------------------------------------------------------------------ variable plumbing
    def _x0_setter(self, i):
        def set_value(v):
            self.x0[i] = v
            self.x[i] = v
            self.outputs.invalidate()
        return set_value

    def _set_substeps(self, v):
        self.substeps = v

    def _fault_setter(self, field, k):
        values = self.fault_values[field]

        def set_value(v):
            if values[k] != v:
                values[k] = v
                self._faults_dirty = True
                self.outputs.invalidate()
        return set_value

    def _stuck_setter(self, k):
        def set_value(v):
            v = bool(v)
            if self.stuck[k] != v:
                self.stuck[k] = v
                self._faults_dirty = True
        return set_value

    @staticmethod
    def _feedthrough_of(name):
        """Fault inputs an output depends on at the same instant."""
        if name.endswith("_eff"):
            ch = "thrust" if name == "thrust_eff" else name[:-4]
            return [f"fault.{ch}.{f}" for f in FAULT_FIELDS]
        if name == "nz":     # the aerodynamic normal force sees every delivered surface deflection
            return [f"fault.{ch}.{f}" for ch in CHANNELS[1:] for f in FAULT_FIELDS]
        return []

    def _output_getter(self, name):
        return self.outputs.getter(OUTPUT_NAMES.index(name))

    # ------------------------------------------------------------------ model
    def _current_faults(self):
        """The fault inputs as a HeldFaults snapshot (rebuilt only when one changed); FaultError if invalid."""
        if self._faults_dirty:
            self._faults = ChannelFaults(effectiveness=self.fault_values["effectiveness"],
                                         stuck=self.stuck, bias=self.fault_values["bias"],
                                         additive=self.fault_values["additive"]).held()
            self._faults_dirty = False
        return self._faults

    def _compute_outputs(self):
        """Every output, a list in OUTPUT_NAMES order."""
        try:
            return self.plant.output_values(self.x, self._current_faults())
        except (FaultError, PlantInputError) as err:
            # Invalid fault input: the state-only outputs are still right, the rest is NaN.
            self.log_error(f"outputs: {_fault_input_message(err)}")
            out = self.plant.output_values(self.x, None)
            return [float("nan") if self._feedthrough_of(name) else v for name, v in zip(OUTPUT_NAMES, out)]

    def exit_initialization_mode(self):
        self.check_parameters_finite()
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            self.fail_setup(f"substeps: must be an integer >= 1, got {self.substeps!r}")
        self.x = [float(v) for v in self.x0]
        try:
            self.plant.hold_commands(self.x)          # finite, V > 0 (names the entry)
            self.plant.actuators.check_state(self.x[12:18], "x0 position")
        except ValueError as err:
            self.fail_setup(f"x0: {err}")
        self.outputs.invalidate()
        self.check_project_code()

    def step(self, current_time, step_size):
        if self._failed:
            self.log_error("the FMU failed in an earlier step; reset or re-instantiate it")
            return False
        if not self.inputs_are_finite(current_time):
            return False
        try:
            faults = self._current_faults()
        except FaultError as err:
            self.log_error(f"{_fault_input_message(err)} (at t = {current_time:.6g} s)")
            return False
        try:
            self.x = self.plant.step_rk4_values(self.x, self.commands, faults, step_size, self.substeps)
        except PlantInputError as err:
            self._failed = True
            self.log_error(f"step at t = {current_time:.6g} s: {err}")
            return False
        self.outputs.invalidate()
        return True


def _fault_input_message(err):
    """FaultError 'elevator.effectiveness: ...' -> 'input fault.elevator.effectiveness: ...'."""
    text = str(err)
    return f"input fault.{text}" if text.split(":")[0].split(".")[0] in CHANNELS else text
