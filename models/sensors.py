"""Sensor models of the measured outputs: white noise, bias, quantisation, slower sample rate.

One :class:`SensorModel` per measured signal::

    measured(t_k) = Q(true(t_j) + bias + noise_std n_j)     held for t_j <= t_k < t_j + period

with t_j the last sample time at or before t_k (samples at t_0 + j period;
period 0 samples at every point it is asked for), n_j independent standard
normal draws (one per sample, the next normal of the sensor's own
:class:`models.random_stream.RandomStream`) and Q rounding to the nearest
multiple of ``quantum`` (0: no quantisation; ties to even, Python's
``round`` and C's ``rint``).

:data:`NOMINAL_NOISE_STD` is the 1-sigma white noise of a small UAV's
sensors at noise level 1 (an assumption of this project, of the order of
MEMS rate gyros, an attitude filter, vanes, a pitot tube, a barometric
altimeter, surface position potentiometers and a thrust estimate); a
campaign's noise level scales all of them.
"""
import math

from models.random_stream import SENSORS_STREAM, RandomStream

SENSED = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "h", "gamma",
          "delta_elevator", "delta_right_aileron", "delta_left_aileron", "delta_right_flap",
          "delta_left_flap", "delta_rudder", "thrust")
SENSED_UNITS = ("m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "m", "rad") \
    + ("rad",) * 6 + ("N",)
NOMINAL_NOISE_STD = {
    "V": 0.1, "alpha": 1.5e-3, "beta": 1.5e-3, "p": 1e-3, "q": 1e-3, "r": 1e-3,
    "phi": 1e-3, "theta": 1e-3, "psi": 2e-3, "h": 0.3, "gamma": 2e-3,
    "delta_elevator": 5e-4, "delta_right_aileron": 5e-4, "delta_left_aileron": 5e-4,
    "delta_right_flap": 5e-4, "delta_left_flap": 5e-4, "delta_rudder": 5e-4, "thrust": 0.05,
}
FIELDS = ("noise", "bias", "quantum", "period")


class SensorError(ValueError):
    """A bad sensor parameter; the message names it."""


class SensorModel:
    """One sensor: noise std, bias, quantum, sample period (units of the signal; s).

    Parameters
    ----------
    name : str, the signal (for messages)
    noise : float, >= 0, 1-sigma white noise
    bias : float, constant offset
    quantum : float, >= 0, resolution (0: none)
    period : float, >= 0, s, sample period (0: every point)
    stream : :class:`models.random_stream.RandomStream` (anything with ``normal()``), this sensor's
        noise; default the stream (0, SENSORS_STREAM, 0)
    """

    def __init__(self, name, noise=0.0, bias=0.0, quantum=0.0, period=0.0, stream=None):
        for field, v in (("noise", noise), ("bias", bias), ("quantum", quantum), ("period", period)):
            if not math.isfinite(v) or (field != "bias" and v < 0.0):
                raise SensorError(f"{name}.{field}: must be finite" + ("" if field == "bias" else " and >= 0")
                                  + f", got {v!r}")
        self.name = name
        self.noise, self.bias, self.quantum, self.period = float(noise), float(bias), float(quantum), float(period)
        self.stream = stream if stream is not None else RandomStream(0, SENSORS_STREAM, 0)
        self.reset(0.0)

    def reset(self, t0):
        """Start the sample clock at t0 (s); the next :meth:`measure` takes a sample."""
        self.t0 = float(t0)
        self.sample_key = None
        self.sample_time = None
        self.sample_noise = 0.0
        self.held = None

    def measure(self, t, value):
        """Measured value at time t (s) of the true ``value``, float.

        A new sample (and noise draw) is taken at the first call in a new
        sample interval (with period 0: at every new t); a call at the same t
        as the sample (an input set again at that instant) measures the new
        value with the same noise draw; later calls in the interval return
        the held sample.
        """
        key = math.floor((t - self.t0) / self.period + 1e-9) if self.period > 0.0 else t
        if key != self.sample_key:
            self.sample_key = key
            self.sample_time = t
            self.sample_noise = self.noise * self.stream.normal() if self.noise > 0.0 else 0.0
        elif t != self.sample_time:
            return self.held
        m = value + self.bias + self.sample_noise
        if self.quantum > 0.0:
            m = self.quantum * round(m / self.quantum)
        self.held = m
        return m
