"""International Standard Atmosphere (ISA, = US Standard Atmosphere 1976) from 0 to 20 km
(accepted down to -1 km so that simulations and finite differences at sea level work).

Altitude inputs are geometric altitudes in metres; they are converted to
geopotential altitude before the layer formulas are applied, as the standard
does. Two layers are covered: the troposphere (0-11 km geopotential, lapse
rate -6.5 K/km) and the lower stratosphere (11-20 km geopotential,
isothermal at 216.65 K).
"""
import math

G0 = 9.80665            # m/s^2, standard gravity
R_AIR = 287.05287       # J/(kg K), specific gas constant of dry air
GAMMA_AIR = 1.4         # ratio of specific heats
EARTH_RADIUS = 6356766.0  # m, radius used by the 1976 standard for geopotential height
T0 = 288.15             # K, sea-level temperature
P0 = 101325.0           # Pa, sea-level pressure
LAPSE = -0.0065         # K/m, troposphere lapse rate
H_TROPOPAUSE = 11000.0  # m, geopotential
T_TROPOPAUSE = T0 + LAPSE * H_TROPOPAUSE
_TROPOSPHERE_EXPONENT = -G0 / (LAPSE * R_AIR)   # p / P0 = (T / T0) ** this below the tropopause
P_TROPOPAUSE = P0 * (T_TROPOPAUSE / T0) ** _TROPOSPHERE_EXPONENT
MAX_ALTITUDE = 20000.0  # m, geometric; the model's upper limit
MIN_ALTITUDE = -1000.0  # m; the tropospheric formula holds below sea level too (the 1976 tables start at -5 km)


class AtmosphereRangeError(ValueError):
    """Raised for an altitude outside 0-20 km."""


def geopotential_altitude(h):
    """Geopotential altitude (m) of geometric altitude ``h`` (m)."""
    return EARTH_RADIUS * h / (EARTH_RADIUS + h)


def isa(h):
    """Standard-atmosphere state at geometric altitude ``h``.

    Parameters
    ----------
    h : float
        Geometric altitude, m, in [0, 20000]. A complex value (for
        complex-step differentiation) is accepted; its real part is checked.

    Returns
    -------
    temperature : float, K
    pressure : float, Pa
    density : float, kg/m^3
    speed_of_sound : float, m/s
    """
    T, p = _temperature_pressure(h)
    rho = p / (R_AIR * T)
    a = (GAMMA_AIR * R_AIR * T) ** 0.5
    return T, p, rho, a


def density(h):
    """Air density (kg/m^3) at geometric altitude ``h`` (m), 0-20 km (real or complex, as :func:`isa`)."""
    T, p = _temperature_pressure(h)
    return p / (R_AIR * T)


def _temperature_pressure(h):
    """(temperature K, pressure Pa) at geometric altitude ``h`` (m); AtmosphereRangeError outside the range."""
    h_real = h.real if isinstance(h, complex) else h
    if not (MIN_ALTITUDE - 1e-9 <= h_real <= MAX_ALTITUDE + 1e-9) or h_real != h_real:
        raise AtmosphereRangeError(
            f"altitude: {h_real!r} m is outside the ISA model range -1000 to 20000 m")
    H = EARTH_RADIUS * h / (EARTH_RADIUS + h)          # geopotential_altitude(h), inline: called per RK stage
    H_real = H.real if isinstance(H, complex) else H
    if H_real <= H_TROPOPAUSE:
        T = T0 + LAPSE * H
        p = P0 * (T / T0) ** _TROPOSPHERE_EXPONENT
    else:
        T = T_TROPOPAUSE + 0.0 * H
        p = P_TROPOPAUSE * _exp(-G0 * (H - H_TROPOPAUSE) / (R_AIR * T_TROPOPAUSE))
    return T, p


def _exp(x):
    if isinstance(x, complex):
        import cmath
        return cmath.exp(x)
    return math.exp(x)
