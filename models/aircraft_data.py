"""Aircraft data files: loading and validation.

An aircraft is described by ``models/data/<name>.json`` (mass, inertia,
geometry, propulsion, actuators) and the kind of aerodynamic model it uses,
the field ``aero_model`` (AERO_KINDS):

* ``control-affine-tables`` (the default, FASER): wind-tunnel tables over
  alpha in the file that ``aero_tables`` names, reduced by
  :mod:`models.aero`; a propeller and motor; one lag and one set of limits
  for every surface;
* ``derivative-table`` (the Boeing 747): stability derivatives at tabulated
  flight conditions (``derivative_table``, :mod:`models.derivative_aero`);
  turbofan engines (``engines``) with a thrust line; per-surface actuator
  lags and limits (``actuators.per_surface``); the surface that trims pitch
  (``trim_surface``).

:func:`load_aircraft` reads the file (and the table file), checks every
field, and returns an :class:`AircraftData`. A bad file raises
:class:`DataFileError` whose message is one line naming the field.
"""
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
KNOWN_AIRCRAFT = ("faser", "b747")
AERO_KINDS = ("control-affine-tables", "derivative-table")
FASER_SURFACES = ("elevator", "right_aileron", "left_aileron", "right_flap", "left_flap", "rudder")

# Aerodynamic tables the reduction needs: key -> number of axes of `data`
# (the last axis holds the coefficients) and the breakpoint keys, in order.
REQUIRED_TABLES = {
    "C6_bas": ("alpha", "beta"),
    "dC3_ele": ("alpha", "ele", "J"),
    "dC1_ail": ("alpha", "beta", "ail"),
    "dC2_rud": ("alpha", "beta", "rud", "J"),
    "dC3_flap": ("alpha", "flap", "J"),
    "dC6_pow": ("alpha", "beta", "J"),
    "dC3_p": ("alpha", "phat"),
    "dC3_r": ("alpha", "rhat"),
}
# Number of coefficients on the last axis of each table (ail has none: a 3-axis table of dCl).
TABLE_COEFFICIENTS = {"C6_bas": 6, "dC3_ele": 3, "dC1_ail": None, "dC2_rud": 2,
                      "dC3_flap": 3, "dC6_pow": 6, "dC3_p": 3, "dC3_r": 3}
REQUIRED_DAMPING = ("CLq", "Cmq")


class DataFileError(ValueError):
    """A data file is missing a field or holds a value that cannot be right."""


@dataclass
class AircraftData:
    """Validated aircraft data, SI units.

    Attributes
    ----------
    name : str
    mass : float, kg
    inertia : ndarray (3, 3), kg m^2, the inertia matrix J (positive definite)
    inertia_set : str, which set of the data file ``inertia`` came from
    S, b, cbar : float, wing area m^2, span m, mean chord m
    tables : dict, raw aerodynamic tables (angles in degrees)
    aero_reduction : dict, options of the reduction to control-affine form
    prop_radius : float, m
    ct_poly, cp_poly : ndarray, CT(J), CP(J) polynomial coefficients (highest power first)
    motor_power_poly : ndarray, motor shaft power (W) against throttle (highest power first)
    engine_time_constant : float, s
    surfaces : tuple of str, actuator names in input order
    surface_limit : float, rad
    surface_rate_limit : float, rad/s
    actuator_bandwidth : float, rad/s (first-order lag corner frequency)
    throttle_range : tuple (float, float)
    source : str, credit of the numbers
    aero_kind : str, one of AERO_KINDS
    propulsion_kind : str, "propeller" or "turbofan"
    surface_limits, surface_rate_limits, surface_bandwidths : tuple of 6 float or None
        per-surface position limit (rad), rate limit (rad/s) and lag corner
        frequency (rad/s); None: every surface takes surface_limit,
        surface_rate_limit, actuator_bandwidth (which, when the per-surface
        values are given, are the elevator's: code that takes one lag, such
        as the H-infinity design plant, takes the elevator's)
    engine_count : int, engines sharing the thrust command (thrust is their total)
    static_thrust_per_engine : float, N (turbofan); density_lapse_exponent : float (turbofan)
    thrust_inclination : float, rad, thrust line above the body x axis (nose up)
    thrust_arm : float, m, thrust line below the centre of gravity
    trim_surface : str, the surface trim solves for (the others are held)
    derivative_table : dict or None, the ``derivative_table`` block (derivative-table kind)
    """
    name: str
    mass: float
    inertia: np.ndarray
    inertia_set: str
    S: float
    b: float
    cbar: float
    tables: dict
    aero_reduction: dict
    prop_radius: float
    ct_poly: np.ndarray
    cp_poly: np.ndarray
    motor_power_poly: np.ndarray
    engine_time_constant: float
    surfaces: tuple
    surface_limit: float
    surface_rate_limit: float
    actuator_bandwidth: float
    throttle_range: tuple
    source: str
    raw: dict = field(repr=False, default_factory=dict)
    aero_kind: str = "control-affine-tables"
    propulsion_kind: str = "propeller"
    surface_limits: tuple = None
    surface_rate_limits: tuple = None
    surface_bandwidths: tuple = None
    engine_count: int = 1
    static_thrust_per_engine: float = 0.0
    density_lapse_exponent: float = 0.0
    thrust_inclination: float = 0.0
    thrust_arm: float = 0.0
    trim_surface: str = "elevator"
    derivative_table: dict = None


def load_aircraft(name_or_path, inertia_set=None):
    """Load and validate an aircraft.

    Parameters
    ----------
    name_or_path : str
        A known aircraft name (``"faser"``) or the path of a data JSON file.
    inertia_set : str, optional
        Key of ``inertia_sets`` to use instead of the file's ``inertia_set``.

    Returns
    -------
    AircraftData

    Raises
    ------
    DataFileError
        Unknown aircraft, unreadable file, missing field or bad value; the
        message names the field.
    """
    if os.path.sep in str(name_or_path) or str(name_or_path).endswith(".json"):
        path = str(name_or_path)
    elif name_or_path in KNOWN_AIRCRAFT:
        path = os.path.join(DATA_DIR, f"{name_or_path}.json")
    else:
        raise DataFileError(
            f"aircraft: unknown aircraft {name_or_path!r}; known: {', '.join(KNOWN_AIRCRAFT)}")
    raw = _read_json(path, "aircraft file")
    if isinstance(raw, dict) and raw.get("aero_model", AERO_KINDS[0]) == "derivative-table":
        return parse_derivative_aircraft(raw, inertia_set=inertia_set)
    tables_name = _get(raw, "aero_tables", str)
    tables_path = os.path.join(os.path.dirname(os.path.abspath(path)), tables_name)
    tables = _read_json(tables_path, "aero_tables")
    return parse_aircraft(raw, tables, inertia_set=inertia_set)


def parse_aircraft(raw, tables, inertia_set=None):
    """Validate already-parsed JSON dictionaries; see :func:`load_aircraft`."""
    name, mass, S, b, cbar, chosen, inertia = _common_fields(raw, inertia_set)
    kind = raw.get("aero_model", AERO_KINDS[0])
    if kind != "control-affine-tables":
        raise DataFileError(f"aero_model: {kind!r} needs no aero_tables; known kinds: {', '.join(AERO_KINDS)}")

    _check_tables(tables)
    reduction = _get(raw, "aero_reduction", dict)
    j_ref = _positive(reduction, "reference_advance_ratio", "aero_reduction.")
    for key in ("beta_slope_range_deg",):
        rng = _get(reduction, key, list, "aero_reduction.")
        if len(rng) != 2 or not all(isinstance(v, (int, float)) for v in rng) or rng[0] >= rng[1]:
            raise DataFileError(f"aero_reduction.{key}: must be [low, high] with low < high")
    del j_ref

    prop = _get(raw, "propeller", dict)
    prop_radius = _positive(prop, "radius_m", "propeller.")
    ct_poly = _poly(prop, "thrust_coefficient_poly", "propeller.")
    cp_poly = _poly(prop, "power_coefficient_poly", "propeller.")
    motor = _get(raw, "motor", dict)
    motor_poly = _poly(motor, "power_vs_throttle_poly_W", "motor.")
    tau_e = _positive(motor, "engine_time_constant_s", "motor.")

    act = _get(raw, "actuators", dict)
    surfaces = _get(act, "surfaces", list, "actuators.")
    expected = ["elevator", "right_aileron", "left_aileron", "right_flap", "left_flap", "rudder"]
    if surfaces != expected:
        raise DataFileError(f"actuators.surfaces: must be {expected}")
    limit = math.radians(_positive(act, "position_limit_deg", "actuators."))
    rate = math.radians(_positive(act, "rate_limit_deg_s", "actuators."))
    bandwidth = 2.0 * math.pi * _positive(act, "bandwidth_hz", "actuators.")
    thr = _get(raw, "throttle_range", list)
    if len(thr) != 2 or not thr[0] < thr[1]:
        raise DataFileError("throttle_range: must be [low, high] with low < high")
    return AircraftData(
        name=name, mass=mass, inertia=inertia, inertia_set=chosen, S=S, b=b, cbar=cbar,
        tables=tables, aero_reduction=reduction, prop_radius=prop_radius,
        ct_poly=ct_poly, cp_poly=cp_poly, motor_power_poly=motor_poly,
        engine_time_constant=tau_e, surfaces=tuple(surfaces), surface_limit=limit,
        surface_rate_limit=rate, actuator_bandwidth=bandwidth,
        throttle_range=(float(thr[0]), float(thr[1])),
        source=_get(raw, "source", str), raw=raw)


def _common_fields(raw, inertia_set):
    """(name, mass, S, b, cbar, inertia set name, inertia matrix) of any aircraft file."""
    if not isinstance(raw, dict):
        raise DataFileError("aircraft file: top level must be a JSON object")
    name = _get(raw, "name", str)
    mass = _positive(raw, "mass_kg")
    geometry = _get(raw, "geometry", dict)
    S = _positive(geometry, "wing_area_m2", "geometry.")
    b = _positive(geometry, "span_m", "geometry.")
    cbar = _positive(geometry, "chord_m", "geometry.")
    sets = _get(raw, "inertia_sets", dict)
    chosen = inertia_set or _get(raw, "inertia_set", str)
    if chosen not in sets:
        raise DataFileError(
            f"inertia_set: {chosen!r} is not one of inertia_sets ({', '.join(sets)})")
    inertia = _inertia_matrix(sets[chosen], f"inertia_sets.{chosen}.")
    return name, mass, S, b, cbar, chosen, inertia


def parse_derivative_aircraft(raw, inertia_set=None):
    """Validate an aircraft file of the ``derivative-table`` kind; see :func:`load_aircraft`."""
    from .derivative_aero import ENTRIES, SURFACES
    name, mass, S, b, cbar, chosen, inertia = _common_fields(raw, inertia_set)
    kind = _get(raw, "aero_model", str)
    if kind != "derivative-table":
        raise DataFileError(f"aero_model: must be 'derivative-table' here, got {kind!r}")
    act = _get(raw, "actuators", dict)
    surfaces = _get(act, "surfaces", list, "actuators.")
    if tuple(surfaces) != SURFACES:
        raise DataFileError(f"actuators.surfaces: must be {list(SURFACES)} for the derivative-table model")
    per = _get(act, "per_surface", dict, "actuators.")
    limits, rates, bandwidths = [], [], []
    for s in surfaces:
        entry = _get(per, s, dict, "actuators.per_surface.")
        where = f"actuators.per_surface.{s}."
        limits.append(math.radians(_positive(entry, "position_limit_deg", where)))
        rates.append(math.radians(_positive(entry, "rate_limit_deg_s", where)))
        bandwidths.append(1.0 / _positive(entry, "time_constant_s", where))
    eng = _get(raw, "engines", dict)
    if _get(eng, "kind", str, "engines.") != "turbofan":
        raise DataFileError("engines.kind: must be 'turbofan'")
    count = _get(eng, "count", int, "engines.")
    if count < 1:
        raise DataFileError(f"engines.count: must be at least 1, got {count}")
    tau = _positive(eng, "time_constant_s", "engines.")
    t0 = _positive(eng, "static_thrust_per_engine_N", "engines.")
    lapse = _positive(eng, "density_lapse_exponent", "engines.")
    xi = math.radians(float(_get(eng, "thrust_inclination_deg", float, "engines.")))
    arm = float(_get(eng, "thrust_moment_arm_m", float, "engines."))
    trim_surface = _get(raw, "trim_surface", str)
    if trim_surface not in ("elevator", "stabilizer"):
        raise DataFileError(f"trim_surface: must be elevator or stabilizer, got {trim_surface!r}")
    table = _get(raw, "derivative_table", dict)
    ratio = _positive(table, "stabilizer_effectiveness_ratio", "derivative_table.")
    rng = _get(table, "alpha_range_deg", list, "derivative_table.")
    if len(rng) != 2 or not all(isinstance(v, (int, float)) for v in rng) or not rng[0] < rng[1]:
        raise DataFileError("derivative_table.alpha_range_deg: must be [low, high] with low < high")
    conds = _get(table, "conditions", list, "derivative_table.")
    if not conds:
        raise DataFileError("derivative_table.conditions: must not be empty")
    for i, c in enumerate(conds):
        where = f"derivative_table.conditions[{i}]."
        if not isinstance(c, dict):
            raise DataFileError(f"{where[:-1]}: must be an object")
        _positive(c, "mach", where)
        h = float(_get(c, "altitude_m", float, where))
        if not -1000.0 <= h <= 20000.0:
            raise DataFileError(f"{where}altitude_m: {h!r} is outside -1000..20000 m")
        for k in ENTRIES:
            if k not in c:
                raise DataFileError(f"{where}{k}: missing field (null where the data have none)")
            v = c[k]
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise DataFileError(f"{where}{k}: must be a finite number or null, got {v!r}")
    return AircraftData(
        name=name, mass=mass, inertia=inertia, inertia_set=chosen, S=S, b=b, cbar=cbar,
        tables={}, aero_reduction={}, prop_radius=0.0, ct_poly=np.zeros(1), cp_poly=np.zeros(1),
        motor_power_poly=np.zeros(1), engine_time_constant=tau, surfaces=tuple(surfaces),
        surface_limit=limits[0], surface_rate_limit=rates[0], actuator_bandwidth=bandwidths[0],
        throttle_range=(0.0, 1.0), source=_get(raw, "source", str), raw=raw,
        aero_kind=kind, propulsion_kind="turbofan", surface_limits=tuple(limits),
        surface_rate_limits=tuple(rates), surface_bandwidths=tuple(bandwidths), engine_count=count,
        static_thrust_per_engine=t0, density_lapse_exponent=lapse, thrust_inclination=xi,
        thrust_arm=arm, trim_surface=trim_surface, derivative_table=table)


def _read_json(path, what):
    try:
        with open(path) as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise DataFileError(f"{what}: file not found: {path}") from None
    except json.JSONDecodeError as err:
        raise DataFileError(f"{what}: {path} is not valid JSON ({err.msg} at line {err.lineno})") from None


def _get(d, key, kind, prefix=""):
    if key not in d:
        raise DataFileError(f"{prefix}{key}: missing field")
    value = d[key]
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise DataFileError(f"{prefix}{key}: must be a {kind.__name__}, got {type(value).__name__}")
    return value


def _positive(d, key, prefix=""):
    value = float(_get(d, key, float, prefix))
    if not (value > 0.0 and math.isfinite(value)):
        raise DataFileError(f"{prefix}{key}: must be positive and finite, got {value!r}")
    return value


def _poly(d, key, prefix):
    coeffs = _get(d, key, list, prefix)
    if len(coeffs) < 1 or not all(isinstance(c, (int, float)) and math.isfinite(c) for c in coeffs):
        raise DataFileError(f"{prefix}{key}: must be a non-empty list of finite numbers")
    return np.asarray(coeffs, dtype=float)


def _inertia_matrix(entry, prefix):
    if not isinstance(entry, dict):
        raise DataFileError(f"{prefix[:-1]}: must be an object")
    Ixx, Iyy, Izz = (_positive(entry, k, prefix) for k in ("Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2"))
    Ixz, Ixy, Iyz = (float(_get(entry, k, float, prefix)) for k in ("Ixz_kgm2", "Ixy_kgm2", "Iyz_kgm2"))
    J = np.array([[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]])
    eig = np.linalg.eigvalsh(J)
    if eig.min() <= 0.0:
        raise DataFileError(
            f"{prefix[:-1]}: inertia matrix is not positive definite (smallest eigenvalue {eig.min():.4g} kg m^2)")
    return J


def _check_tables(tables):
    if not isinstance(tables, dict):
        raise DataFileError("aero_tables: top level must be a JSON object")
    for key, axes in REQUIRED_TABLES.items():
        if key not in tables or not isinstance(tables[key], dict):
            raise DataFileError(f"aero_tables.{key}: missing table")
        table = tables[key]
        if "data" not in table:
            raise DataFileError(f"aero_tables.{key}.data: missing field")
        try:
            data = np.asarray(table["data"], dtype=float)
        except (TypeError, ValueError):
            raise DataFileError(f"aero_tables.{key}.data: not a rectangular numeric array") from None
        shape = [len(_get(table, ax, list, f"aero_tables.{key}.")) for ax in axes]
        ncoef = TABLE_COEFFICIENTS[key]
        if ncoef is not None:
            shape.append(ncoef)
        if list(data.shape) != shape:
            raise DataFileError(
                f"aero_tables.{key}.data: shape {list(data.shape)} does not match its breakpoints {shape}")
        if not np.all(np.isfinite(data)):
            raise DataFileError(f"aero_tables.{key}.data: holds non-finite values")
        for ax in axes:
            bp = np.asarray(table[ax], dtype=float)
            if bp.size > 1 and not np.all(np.diff(bp) > 0):
                raise DataFileError(f"aero_tables.{key}.{ax}: breakpoints must be strictly increasing")
    damp = _get(tables, "dampder", dict, "aero_tables.")
    for key in REQUIRED_DAMPING:
        _get(damp, key, float, "aero_tables.dampder.")
