"""Nonlinear 6-DOF rigid-body equations in wind-axis variables (Shin, Eqs. 23-35).

State x (12), SI units::

    V      airspeed, m/s             p, q, r     body rates, rad/s
    alpha  angle of attack, rad      phi, theta, psi  Euler angles, rad
    beta   sideslip angle, rad       h           altitude, m (up)
                                     north, east position, m

Input u (7): thrust T (N, along the body x axis through the centre of
gravity) and the six surface deflections (rad, trailing edge down positive,
rudder trailing edge left positive): elevator, right aileron, left aileron,
right flap, left flap, rudder.

The force equations are Eqs. 33-35 with one correction: the gravity term of
Eq. 35 (and of the third row of Eq. 57) prints ``sin(beta) cos(theta)
cos(alpha)`` where the body-axis equations (23-25) give ``sin(beta)
sin(theta) cos(alpha)``; the test suite checks the form used here against
Eqs. 23-25. Moments: Eq. 29 written as J^-1 (M - omega x J omega), the same
thing. The atmosphere is ISA at the current altitude; there is no wind.
"""
import cmath
import math

import numpy as np

from .aero import N_REG, build_aero_model
from .atmosphere import G0, density

STATE_NAMES = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "h", "north", "east")
STATE_UNITS = ("m/s", "rad", "rad", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad", "m", "m", "m")
INPUT_NAMES = ("thrust", "elevator", "right_aileron", "left_aileron", "right_flap", "left_flap", "rudder")
INPUT_UNITS = ("N", "rad", "rad", "rad", "rad", "rad", "rad")
N_STATES = len(STATE_NAMES)
N_INPUTS = len(INPUT_NAMES)
IDX = {name: i for i, name in enumerate(STATE_NAMES)}
UIDX = {name: i for i, name in enumerate(INPUT_NAMES)}
GRAVITY = G0


class RigidBodyModel:
    """The 6-DOF equations of one aircraft.

    Parameters
    ----------
    data : AircraftData
    aero : AeroModel, optional
        Built from ``data`` when omitted.
    """

    def __init__(self, data, aero=None):
        self.data = data
        self.aero = aero if aero is not None else build_aero_model(data)
        self.mass = data.mass
        self.S, self.b, self.cbar = data.S, data.b, data.cbar
        self.J = np.array(data.inertia, dtype=float)
        self.Jinv = np.linalg.inv(self.J)
        self._J = self.J.tolist()
        self._Jinv = self.Jinv.tolist()

    def forces_and_moments(self, x, u):
        """Aerodynamic coefficients and dynamic pressure.

        Returns
        -------
        C : ndarray (6,)  [CX, CY, CZ, Cl, Cm, Cn]
        qbar : float, Pa
        """
        V, alpha, beta, p, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
        rho = density(x[9])
        k = 0.5 / V
        z = np.array([1.0, beta, p * self.b * k, q * self.cbar * k, r * self.b * k,
                      u[1], u[2], u[3], u[4], u[5], u[6]])
        C = self.aero.matrix(alpha) @ z
        return C, 0.5 * rho * V * V

    def derivatives(self, x, u):
        """State derivative dx/dt, shape (12,).

        Parameters
        ----------
        x : array_like (12,), state (see module docstring)
        u : array_like (7,), thrust (N) and surface deflections (rad)

        Real inputs are evaluated with :mod:`math`; complex inputs (complex-step
        differentiation) with :mod:`cmath`.
        """
        lib = cmath if _is_complex(x, u) else math
        sin, cos, tan = lib.sin, lib.cos, lib.tan
        # Plain Python numbers: scalar arithmetic on them is several times
        # cheaper than on numpy scalars (this runs at every integration stage).
        x = x.tolist() if hasattr(x, "tolist") else list(x)
        u = u.tolist() if hasattr(u, "tolist") else list(u)
        V, alpha, beta, p, q, r, phi, theta, psi = x[:9]
        T = u[0]
        C, qbar = self.forces_and_moments(x, u)
        CX, CY, CZ, Cl, Cm, Cn = C.tolist()
        m = self.mass
        qS = qbar * self.S
        sa, ca = sin(alpha), cos(alpha)
        sb, cb = sin(beta), cos(beta)
        sp, cp = sin(phi), cos(phi)
        st, ct = sin(theta), cos(theta)
        sps, cps = sin(psi), cos(psi)
        g = GRAVITY
        X = qS * CX + T          # body-axis forces, N
        Y = qS * CY
        Z = qS * CZ
        # Eqs. 33-35 (Eq. 35 gravity corrected, see module docstring).
        Vdot = (X * ca * cb + Y * sb + Z * sa * cb) / m \
            + g * (ct * sp * sb - st * ca * cb + ct * cp * sa * cb)
        alphadot = q - (ca * p + sa * r) * sb / cb + (Z * ca - X * sa) / (m * V * cb) \
            + g * (ca * ct * cp + st * sa) / (V * cb)
        betadot = p * sa - r * ca + (Y * cb - X * ca * sb - Z * sa * sb) / (m * V) \
            + g * (ct * sp * cb + sb * st * ca - ct * cp * sa * sb) / V
        # Moments: J omega_dot = M - omega x (J omega)  (Eq. 29).
        L = qS * self.b * Cl
        M = qS * self.cbar * Cm
        N = qS * self.b * Cn
        J = self._J
        h1 = J[0][0] * p + J[0][1] * q + J[0][2] * r
        h2 = J[1][0] * p + J[1][1] * q + J[1][2] * r
        h3 = J[2][0] * p + J[2][1] * q + J[2][2] * r
        m1 = L - (q * h3 - r * h2)
        m2 = M - (r * h1 - p * h3)
        m3 = N - (p * h2 - q * h1)
        Ji = self._Jinv
        pdot = Ji[0][0] * m1 + Ji[0][1] * m2 + Ji[0][2] * m3
        qdot = Ji[1][0] * m1 + Ji[1][1] * m2 + Ji[1][2] * m3
        rdot = Ji[2][0] * m1 + Ji[2][1] * m2 + Ji[2][2] * m3
        # Kinematics (Eqs. 26-28).
        phidot = p + (q * sp + r * cp) * tan(theta)
        thetadot = q * cp - r * sp
        psidot = (q * sp + r * cp) / ct
        # Navigation: body velocity to north-east-down.
        ub, vb, wb = V * ca * cb, V * sb, V * sa * cb
        north_dot = ub * ct * cps + vb * (sp * st * cps - cp * sps) + wb * (cp * st * cps + sp * sps)
        east_dot = ub * ct * sps + vb * (sp * st * sps + cp * cps) + wb * (cp * st * sps - sp * cps)
        hdot = ub * st - vb * sp * ct - wb * cp * ct
        return np.array([Vdot, alphadot, betadot, pdot, qdot, rdot,
                         phidot, thetadot, psidot, hdot, north_dot, east_dot])


def _is_complex(x, u):
    return getattr(x, "dtype", None) is not None and x.dtype.kind == "c" or \
        getattr(u, "dtype", None) is not None and u.dtype.kind == "c"
