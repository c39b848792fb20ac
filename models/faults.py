"""Actuator faults on the seven input channels, and timed fault scenarios.

Channels, in order (the input order of :mod:`models.rigid_body`)::

    thrust, elevator, right_aileron, left_aileron, right_flap, left_flap, rudder

Each channel carries four fault inputs (:class:`ChannelFaults`):

* ``effectiveness`` in [0, 1]: 1 is healthy; a loss of effectiveness k gives
  effectiveness 1 - k.
* ``stuck`` (bool): lock in place. The actuator state is frozen where it is
  when the fault starts (its derivative is zero while stuck) whatever the
  command does.
* ``bias``: a constant additive offset (rad, or N for thrust).
* ``additive``: an arbitrary additive signal, its value at the current time,
  supplied by the caller (rad, or N).

The output delivered to the airframe is::

    effective = effectiveness * actuator_state + bias + additive

and is not clipped (a fault may push a deflection past the actuator limit or
the thrust below zero). :class:`TimedFault` and :class:`FaultSchedule`
describe a scenario (which channel, which kind, from when to when, how much)
and give the ChannelFaults at any time t; the plant holds them over one
integration step.
"""
import math
from dataclasses import dataclass, field

import numpy as np

CHANNELS = ("thrust", "elevator", "right_aileron", "left_aileron", "right_flap", "left_flap", "rudder")
CHANNEL_UNITS = ("N", "rad", "rad", "rad", "rad", "rad", "rad")
N_CHANNELS = len(CHANNELS)
CHANNEL_INDEX = {name: i for i, name in enumerate(CHANNELS)}
FAULT_KINDS = ("loss_of_effectiveness", "stuck", "bias", "additive")
_ALL_ONES = [1.0] * N_CHANNELS


class FaultError(ValueError):
    """A fault description with a bad value; the message names channel and field."""


@dataclass
class ChannelFaults:
    """Fault inputs of all seven channels at one time.

    Attributes
    ----------
    effectiveness : ndarray (7,), in [0, 1], 1 = healthy
    stuck : ndarray (7,) of bool, True = actuator state frozen
    bias : ndarray (7,), rad (N for thrust)
    additive : ndarray (7,), rad (N for thrust)

    Any field left out is healthy. Lists are converted to arrays and every
    field is checked on construction (and by :meth:`validate`).
    """
    effectiveness: np.ndarray = field(default_factory=lambda: np.ones(N_CHANNELS))
    stuck: np.ndarray = field(default_factory=lambda: np.zeros(N_CHANNELS, dtype=bool))
    bias: np.ndarray = field(default_factory=lambda: np.zeros(N_CHANNELS))
    additive: np.ndarray = field(default_factory=lambda: np.zeros(N_CHANNELS))

    def __post_init__(self):
        self.effectiveness = _channel_array(self.effectiveness, "effectiveness", float)
        self.stuck = _channel_array(self.stuck, "stuck", bool)
        self.bias = _channel_array(self.bias, "bias", float)
        self.additive = _channel_array(self.additive, "additive", float)
        self.validate()

    @classmethod
    def healthy(cls):
        """No fault on any channel."""
        return cls()

    def validate(self):
        """Raise FaultError naming channel and field for a value that cannot be right."""
        e = self.effectiveness
        if not (np.all(e >= 0.0) and np.all(e <= 1.0)):     # also catches NaN
            i = int(np.flatnonzero(~((e >= 0.0) & (e <= 1.0)))[0])
            raise FaultError(f"{CHANNELS[i]}.effectiveness: {e[i]!r} is outside [0, 1]")
        for name in ("bias", "additive"):
            v = getattr(self, name)
            if not np.all(np.isfinite(v)):
                i = int(np.flatnonzero(~np.isfinite(v))[0])
                raise FaultError(f"{CHANNELS[i]}.{name}: {v[i]!r} is not finite")

    @property
    def is_healthy(self):
        """True when no channel has a fault."""
        return bool(np.all(self.effectiveness == 1.0) and not self.stuck.any()
                    and not self.bias.any() and not self.additive.any())

    def apply(self, actuator_output):
        """Output delivered to the airframe, ndarray (7,).

        Parameters
        ----------
        actuator_output : ndarray (7,), thrust state (N) and surface positions (rad)

        Returns
        -------
        ndarray (7,), effectiveness * actuator_output + bias + additive
        """
        return self.effectiveness * actuator_output + self.bias + self.additive

    def held(self):
        """These faults as plain Python numbers, for an integrator that holds them over a step."""
        return HeldFaults(self)


class HeldFaults:
    """A snapshot of a :class:`ChannelFaults` in plain Python numbers.

    The plant takes one at the start of each integration call and applies it
    at every stage: arithmetic on Python floats costs a fraction of the same
    arithmetic on small numpy arrays. Later changes to the ChannelFaults
    arrays do not reach a snapshot already taken.

    Attributes
    ----------
    effectiveness, bias, additive : list of 7 float (see ChannelFaults)
    stuck_channels : tuple of int, indices (in CHANNELS) of the stuck channels
    is_identity : bool, True when :meth:`apply` gives its input back (effectiveness 1,
        no bias and no additive signal on any channel; stuck channels may be
        present: they act on the actuator state, not here)
    """
    __slots__ = ("effectiveness", "bias", "additive", "stuck_channels", "is_identity")

    def __init__(self, faults):
        self.effectiveness = faults.effectiveness.tolist()
        self.bias = faults.bias.tolist()
        self.additive = faults.additive.tolist()
        stuck = faults.stuck.tolist()
        self.stuck_channels = tuple(i for i, s in enumerate(stuck) if s) if any(stuck) else ()
        self.is_identity = (self.effectiveness == _ALL_ONES and not any(self.bias) and not any(self.additive))

    def apply(self, actuator_output):
        """Output delivered to the airframe, a list of 7 (the formula of :meth:`ChannelFaults.apply`).

        Parameters
        ----------
        actuator_output : list of 7 float, thrust state (N) and surface positions (rad)
        """
        if self.is_identity:
            return list(actuator_output)
        return [e * a + b + d for e, a, b, d in
                zip(self.effectiveness, actuator_output, self.bias, self.additive)]


@dataclass
class TimedFault:
    """One fault on one channel over a time window start <= t < stop.

    Parameters
    ----------
    channel : str, one of CHANNELS
    kind : str, one of FAULT_KINDS
    start : float, s
    stop : float, s, > start (default: never ends)
    magnitude : float or callable or None
        ``loss_of_effectiveness``: the loss k in [0, 1] (effectiveness 1 - k).
        ``stuck``: must be None (the actuator freezes where it is at ``start``).
        ``bias``: the offset, rad (N for thrust).
        ``additive``: a constant, or a callable f(t) of the absolute time t (s)
        returning the offset, rad (N for thrust).
    """
    channel: str
    kind: str
    start: float
    stop: float = math.inf
    magnitude: object = None

    def __post_init__(self):
        if self.channel not in CHANNEL_INDEX:
            raise FaultError(f"channel: {self.channel!r} is not one of {', '.join(CHANNELS)}")
        where = f"{self.channel}.{self.kind}"
        if self.kind not in FAULT_KINDS:
            raise FaultError(f"{self.channel}.kind: {self.kind!r} is not one of {', '.join(FAULT_KINDS)}")
        if not math.isfinite(self.start):
            raise FaultError(f"{where}.start: {self.start!r} s is not finite")
        if not self.stop > self.start:
            raise FaultError(f"{where}.stop: {self.stop!r} s must be after start {self.start!r} s")
        m = self.magnitude
        if self.kind == "stuck":
            if m is not None:
                raise FaultError(f"{where}.magnitude: a stuck actuator freezes where it is; give no magnitude")
        elif self.kind == "additive" and callable(m):
            pass
        elif not _is_real(m) or not math.isfinite(m):
            raise FaultError(f"{where}.magnitude: must be a finite number, got {m!r}")
        elif self.kind == "loss_of_effectiveness" and not 0.0 <= m <= 1.0:
            raise FaultError(f"{where}.magnitude: loss of effectiveness {m!r} is outside [0, 1]")

    @property
    def index(self):
        """Channel index in CHANNELS."""
        return CHANNEL_INDEX[self.channel]

    def active(self, t):
        """True when start <= t < stop."""
        return self.start <= t < self.stop

    def value(self, t):
        """The magnitude at time t (s): the callable evaluated, or the constant."""
        m = self.magnitude
        return float(m(t)) if callable(m) else m


class FaultSchedule:
    """A fault scenario: a list of timed faults.

    Parameters
    ----------
    faults : iterable of TimedFault (empty: healthy throughout)

    Faults active together on one channel combine: effectivenesses multiply,
    biases and additive signals add, stuck is true when any stuck fault is.
    """

    def __init__(self, faults=()):
        self.faults = tuple(faults)
        for i, f in enumerate(self.faults):
            if not isinstance(f, TimedFault):
                raise FaultError(f"faults[{i}]: must be a TimedFault, got {type(f).__name__}")

    def __len__(self):
        return len(self.faults)

    def at(self, t):
        """The ChannelFaults at time t (s)."""
        eff = np.ones(N_CHANNELS)
        stuck = np.zeros(N_CHANNELS, dtype=bool)
        bias = np.zeros(N_CHANNELS)
        add = np.zeros(N_CHANNELS)
        for f in self.faults:
            if not f.active(t):
                continue
            i = f.index
            if f.kind == "loss_of_effectiveness":
                eff[i] *= 1.0 - f.magnitude
            elif f.kind == "stuck":
                stuck[i] = True
            elif f.kind == "bias":
                bias[i] += f.magnitude
            else:
                add[i] += f.value(t)
        return ChannelFaults(effectiveness=eff, stuck=stuck, bias=bias, additive=add)

    def change_times(self):
        """Sorted finite start and stop times (s): where a fixed-step simulation should break its steps."""
        times = set()
        for f in self.faults:
            times.add(f.start)
            if math.isfinite(f.stop):
                times.add(f.stop)
        return sorted(times)


def _is_real(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _channel_array(value, name, dtype):
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise FaultError(f"{name}: must be {N_CHANNELS} numbers, one per channel ({', '.join(CHANNELS)})") from None
    if arr.shape != (N_CHANNELS,):
        raise FaultError(f"{name}: shape {arr.shape} must be ({N_CHANNELS},), one per channel ({', '.join(CHANNELS)})")
    return arr
