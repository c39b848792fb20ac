"""Nominal (healthy) actuator and engine models driven by the commands, for FDI filter FMUs.

The same law and RK4 substeps as :meth:`models.plant.AircraftPlant.step_rk4`
(commands and full-throttle thrust held over a call), in plain floats with
the plant's operations: surface rate = clip(bandwidth (clip(cmd, +-position
limit) - position), +-rate limit), position clipped after each substep;
thrust rate from :meth:`models.actuators.Engine.derivative`. Without a
fault the nominal states equal the plant's to the bit, so the difference
between delivered and nominal is the fault alone, including a stuck
actuator (whose measured position freezes with it).

May import: ``models``.
"""
from models.atmosphere import density
from models.plant import SURFACES


class NominalActuators:
    """Healthy copies of the plant's engine and six surface actuators.

    Parameters
    ----------
    plant : models.plant.AircraftPlant (its actuators, engine and propulsion are used)

    Attributes
    ----------
    thrust : float, N; surfaces : list of 6 floats, rad (``models.plant.SURFACES`` order)
    """

    def __init__(self, plant):
        act = plant.actuators
        self.engine, self.propulsion = plant.engine, plant.propulsion
        self._limits = [(float(act.position_limit[i]), float(act.rate_limit[i]), float(act.bandwidth[i]))
                        for i in range(len(SURFACES))]
        self.thrust = 0.0
        self.surfaces = [0.0] * len(SURFACES)

    def reset(self, thrust, surfaces):
        """Start from the measured thrust (N) and surface positions (rad, 6)."""
        self.thrust = float(thrust)
        self.surfaces = [float(v) for v in surfaces]

    def values(self):
        """[thrust, six surfaces]: the nominal actuator outputs (N, rad)."""
        return [self.thrust] + self.surfaces

    def step(self, thrust_cmd, surface_cmds, V, h, dt, substeps=1):
        """Advance by dt with the commands (N; rad, 6) and the full-throttle thrust at (V, h) held."""
        for i, (lim, rl, bw) in enumerate(self._limits):
            self.surfaces[i] = surface_rk4(surface_cmds[i], self.surfaces[i], lim, rl, bw, dt, substeps)
        T_max = max(0.0, self.propulsion.max_thrust(float(V), density(float(h))))
        self.thrust = engine_rk4(self.engine.derivative, self.thrust, thrust_cmd, T_max, dt, substeps)


def surface_rk4(cmd, position, limit, rate_limit, bandwidth, dt, substeps=1):
    """Position (rad) of a healthy surface actuator after dt (s): ``substeps`` RK4 steps of the law above
    with the command (rad) held; the operations of the plant's, so equal to its result to the bit."""
    hs = dt / substeps
    h2, h6 = 0.5 * hs, hs / 6.0
    lim, rl, bw = limit, rate_limit, bandwidth
    c = lim if cmd > lim else (-lim if cmd < -lim else cmd)
    s = position
    for _ in range(substeps):
        b1 = bw * (c - s)
        b1 = rl if b1 > rl else (-rl if b1 < -rl else b1)
        b2 = bw * (c - (s + h2 * b1))
        b2 = rl if b2 > rl else (-rl if b2 < -rl else b2)
        b3 = bw * (c - (s + h2 * b2))
        b3 = rl if b3 > rl else (-rl if b3 < -rl else b3)
        b4 = bw * (c - (s + hs * b3))
        b4 = rl if b4 > rl else (-rl if b4 < -rl else b4)
        s = s + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        s = lim if s > lim else (-lim if s < -lim else s)
    return s


def engine_rk4(derivative, thrust, thrust_cmd, max_thrust, dt, substeps=1):
    """Thrust (N) of a healthy engine after dt (s): ``substeps`` RK4 steps of ``derivative(T, cmd, T_max)``
    (:meth:`models.actuators.Engine.derivative`) with the command (N) and full-throttle thrust (N) held."""
    hs = dt / substeps
    h2, h6 = 0.5 * hs, hs / 6.0
    T = thrust
    for _ in range(substeps):
        c1 = derivative(T, thrust_cmd, max_thrust)
        c2 = derivative(T + h2 * c1, thrust_cmd, max_thrust)
        c3 = derivative(T + h2 * c2, thrust_cmd, max_thrust)
        c4 = derivative(T + hs * c3, thrust_cmd, max_thrust)
        T = T + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    return T
