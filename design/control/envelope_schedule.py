"""Evaluator of the envelope tracking controller (``envelope-controller`` artifact), numpy and math only.

The controller (designed by :mod:`design.control.envelope`) tracks a
flight-path-angle reference ``gamma_ref`` (rad) and an airspeed reference
``speed_ref`` (m/s) anywhere in its design region (a speed x altitude box).
One fixed structure, proportional-integral state feedback, whose gains and
trim feedforward are interpolated bilinearly over a (V, h) grid::

    e     = [V - speed_ref, alpha - alpha_t, q, theta - theta_t]       (m/s, rad, rad/s, rad)
    xi'   = [gamma - gamma_ref, V - speed_ref]                         (integrator states, rad s, m)
    thrust_cmd   = thrust_t   - K_T(V, h) [e; xi]                       (N)
    elevator_cmd = elevator_t - K_e(V, h) [e; xi]                       (rad)

with gamma = theta - alpha and the trim feedforward taken at the
*reference* speed and the measured altitude (a pure feedforward: scheduling
it on the measured speed would add a positive speed feedback through the
drag curve)::

    alpha_t    = alpha_0(speed_ref, h),  theta_t = alpha_t + gamma_ref
    elevator_t = elevator_0(speed_ref, h)
    thrust_t   = thrust_0(speed_ref, h) + m g sin(gamma_ref)

(alpha_0, elevator_0, thrust_0: the level trims of the grid; the climb term
is the weight component along the path; the integrators take up what these
tables miss). The gains K(V, h) are scheduled on the measured airspeed and
altitude. Both are clipped to the design region; :meth:`EnvelopeSchedule.outside`
says whether a point lies outside it.

Anti-windup (conditional integration): while the engine is at full throttle
(measured ``throttle`` within ``THROTTLE_MARGIN`` of the artifact's
``throttle_max``) or at idle (within it of ``throttle_cut_in``, where the
motor gives no power), an
integrator step that would push the thrust command further into the limit
is not taken.
"""
import math

import numpy as np

ENVELOPE_FORMAT = "envelope-controller"
ENVELOPE_VERSION = 1
STATE_ORDER = ("V_error", "alpha_error", "q", "theta_error", "gamma_error_integral", "speed_error_integral")
INPUTS = (("gamma_ref", "rad", "flight-path angle reference"), ("speed_ref", "m/s", "airspeed reference"),
          ("V", "m/s", "measured airspeed"), ("alpha", "rad", "measured angle of attack"),
          ("q", "rad/s", "measured pitch rate"), ("theta", "rad", "measured pitch angle"),
          ("h", "m", "measured altitude"), ("throttle", "1", "measured throttle (anti-windup)"))
OUTPUTS = (("thrust_cmd", "N", "thrust command"), ("elevator_cmd", "rad", "elevator command"))
THROTTLE_MARGIN = 1e-3


class EnvelopeScheduleError(ValueError):
    """A malformed envelope-controller artifact; the message names the key."""


def _bilinear_weights(grid, value):
    """(index i, fraction f) with value ~ grid[i] (1 - f) + grid[i + 1] f, value clipped to the grid."""
    n = len(grid)
    if value <= grid[0]:
        return 0, 0.0
    if value >= grid[-1]:
        return n - 2, 1.0
    i = int(np.searchsorted(grid, value, side="right")) - 1
    i = min(max(i, 0), n - 2)
    return i, (value - grid[i]) / (grid[i + 1] - grid[i])


class EnvelopeSchedule:
    """Gains and trim feedforward of an ``envelope-controller`` artifact.

    Parameters
    ----------
    artifact : dict, the parsed JSON

    Attributes
    ----------
    speeds : ndarray (nV,), m/s; altitudes : ndarray (nh,), m (the grid)
    K : ndarray (nV, nh, 2, 6), gains (rows thrust N, elevator rad; columns STATE_ORDER)
    alpha0, elevator0, thrust0 : ndarray (nV, nh), level trim (rad, rad, N)
    mass, g : float, kg, m/s^2
    region : dict with ``speed_m_s`` and ``altitude_m`` [low, high]
    """

    def __init__(self, artifact):
        if not isinstance(artifact, dict) or artifact.get("format") != ENVELOPE_FORMAT:
            raise EnvelopeScheduleError(f"format: expected {ENVELOPE_FORMAT!r}")
        try:
            grid = artifact["grid"]
            self.speeds = np.array(grid["speed_m_s"], dtype=float)
            self.altitudes = np.array(grid["altitude_m"], dtype=float)
            nV, nh = self.speeds.size, self.altitudes.size
            self.K = np.array(artifact["gains"], dtype=float).reshape(nV, nh, 2, len(STATE_ORDER))
            trim = artifact["trim_tables"]
            self.alpha0 = np.array(trim["alpha_rad"], dtype=float).reshape(nV, nh)
            self.elevator0 = np.array(trim["elevator_rad"], dtype=float).reshape(nV, nh)
            self.thrust0 = np.array(trim["thrust_N"], dtype=float).reshape(nV, nh)
            self.mass = float(artifact["constants"]["mass_kg"])
            self.g = float(artifact["constants"]["g_m_s2"])
            self.throttle_full = float(artifact["constants"]["throttle_max"]) - THROTTLE_MARGIN
            self.throttle_idle = float(artifact["constants"]["throttle_cut_in"]) + THROTTLE_MARGIN
            self.region = {k: [float(v) for v in artifact["region"][k]] for k in ("speed_m_s", "altitude_m")}
        except KeyError as err:
            raise EnvelopeScheduleError(f"{err.args[0]}: missing key") from None
        except (TypeError, ValueError) as err:
            raise EnvelopeScheduleError(f"gains/trim_tables: wrong shape or not numeric ({err})") from None
        for name, arr in (("grid.speed_m_s", self.speeds), ("grid.altitude_m", self.altitudes)):
            if arr.size < 2 or not np.all(np.diff(arr) > 0):
                raise EnvelopeScheduleError(f"{name}: needs at least two increasing values")
        for name, arr in (("gains", self.K), ("trim_tables.alpha_rad", self.alpha0),
                          ("trim_tables.thrust_N", self.thrust0), ("trim_tables.elevator_rad", self.elevator0)):
            if not np.all(np.isfinite(arr)):
                raise EnvelopeScheduleError(f"{name}: contains NaN or infinite entries")
        self._sV, self._sh = self.speeds.tolist(), self.altitudes.tolist()

    def _interp(self, table, V, h):
        i, f = _bilinear_weights(self._sV, V)
        j, e = _bilinear_weights(self._sh, h)
        return ((1 - f) * (1 - e) * table[i, j] + f * (1 - e) * table[i + 1, j]
                + (1 - f) * e * table[i, j + 1] + f * e * table[i + 1, j + 1])

    def gain(self, V, h):
        """K (2, 6) at measured speed V (m/s) and altitude h (m), clipped to the grid."""
        return self._interp(self.K, V, h)

    def trim(self, speed_ref, h, gamma_ref):
        """(alpha_t, theta_t, elevator_t, thrust_t) of the feedforward (rad, rad, rad, N)."""
        i, f = _bilinear_weights(self._sV, speed_ref)
        j, e = _bilinear_weights(self._sh, h)
        w = ((1 - f) * (1 - e), f * (1 - e), (1 - f) * e, f * e)
        cells = ((i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1))
        a = sum(wk * self.alpha0[c] for wk, c in zip(w, cells))
        de = sum(wk * self.elevator0[c] for wk, c in zip(w, cells))
        T = sum(wk * self.thrust0[c] for wk, c in zip(w, cells)) + self.mass * self.g * math.sin(gamma_ref)
        return float(a), float(a + gamma_ref), float(de), float(T)

    def outside(self, V, h):
        """True when (V, h) lies outside the design region."""
        (v0, v1), (h0, h1) = self.region["speed_m_s"], self.region["altitude_m"]
        return not (v0 <= V <= v1 and h0 <= h <= h1)

    def commands(self, xi, gamma_ref, speed_ref, V, alpha, q, theta, h):
        """(thrust_cmd N, elevator_cmd rad) and the error vector e (4,) for integrator state xi (2,)."""
        a_t, th_t, de_t, T_t = self.trim(speed_ref, h, gamma_ref)
        K = self.gain(V, h)
        x = np.array([V - speed_ref, alpha - a_t, q, theta - th_t, xi[0], xi[1]])
        u = K @ x
        return T_t - float(u[0]), de_t - float(u[1])

    def integrator_step(self, xi, gamma_ref, speed_ref, V, alpha, theta, h, throttle, dt):
        """Integrator state after dt with the inputs held (exact for a pure integrator), with anti-windup."""
        d = np.array([(theta - alpha) - gamma_ref, V - speed_ref]) * dt
        full, idle = throttle >= self.throttle_full, throttle <= self.throttle_idle
        if full or idle:
            dT = -float(self.gain(V, h)[0, 4:] @ d)     # thrust command change the step would cause
            if (full and dT > 0.0) or (idle and dT < 0.0):
                return np.array(xi, dtype=float)
        return np.asarray(xi, dtype=float) + d
