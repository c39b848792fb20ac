"""The equilibrium locus and its Jacobian LPV set (Shin, Section 3.1).

:func:`trim_locus` trims the aircraft at every (speed, altitude) of a grid,
linearises it there and analyses its modes. :func:`locus_artifact` packs the
result into the JSON design artifact (format ``jacobian-lpv-set``, version 1):

    format, version, aircraft, created_by, envelope, grid {speed_m_s, altitude_m},
    points: [{trim..., linearization..., lon_modes, lat_modes}]

Speeds and altitudes are in SI units; the paper's envelope is
50-200 ft/s = 15.24-60.96 m/s at sea level.
"""
import math
import sys

import numpy as np

from design.flight.linearize import linearization_record
from design.flight.modes import lateral_modes, longitudinal_modes
from design.common.progress import ProgressBar
from design.flight.trim import trim

PAPER_SPEED_RANGE = (15.24, 60.96)   # m/s = 50..200 ft/s
ARTIFACT_FORMAT = "jacobian-lpv-set"
ARTIFACT_VERSION = 1


def trim_locus(model, speeds, altitudes=(0.0,), gamma=0.0, thrust_limit="none", progress=True):
    """Trim, linearise and analyse over a speed x altitude grid.

    Parameters
    ----------
    model : RigidBodyModel
    speeds : array (nV,), m/s
    altitudes : array (nH,), m
    gamma : float, rad
    thrust_limit : see :func:`design.flight.trim.trim`; "none" (default) follows the
        paper, where thrust is a free input; each point still reports whether
        the propeller model could deliver it.
    progress : bool, show a progress bar on stderr

    Returns
    -------
    list of dict, one per grid point in (altitude-major, speed-minor) order.
    Raises TrimError from the first point that cannot be trimmed.
    """
    speeds = np.asarray(speeds, dtype=float)
    altitudes = np.asarray(altitudes, dtype=float)
    points = []
    bar = ProgressBar(len(speeds) * len(altitudes), "trim locus", stream=sys.stderr if progress else None)
    with bar:
        for h in altitudes:
            for V in speeds:
                point = trim(model, float(V), float(h), gamma, thrust_limit=thrust_limit)
                rec = point.as_dict()
                lin = linearization_record(model, point)
                rec["linearization"] = lin
                rec["lon_modes"] = longitudinal_modes(np.array(lin["A_lon"]))
                rec["lat_modes"] = lateral_modes(np.array(lin["A_lat"]))
                points.append(rec)
                bar.update()
    return points


def locus_artifact(model, points, speeds, altitudes, gamma, thrust_limit):
    """The JSON-ready artifact of :func:`trim_locus` results."""
    return {
        "format": ARTIFACT_FORMAT, "version": ARTIFACT_VERSION,
        "aircraft": model.data.name, "inertia_set": model.data.inertia_set,
        "created_by": "python -m design locus",
        "options": {"gamma_rad": gamma, "thrust_limit": thrust_limit,
                    "linearization": "complex step, h = 1e-30"},
        "units": {"speed": "m/s", "altitude": "m", "angles": "rad", "rates": "rad/s", "thrust": "N"},
        "grid": {"speed_m_s": [float(v) for v in speeds], "altitude_m": [float(h) for h in altitudes]},
        "points": points,
        "source": model.data.source,
    }


def default_speeds(n=30):
    """``n`` speeds over the paper's envelope, m/s."""
    return np.linspace(*PAPER_SPEED_RANGE, n)


def summarize_locus(points):
    """End values and checks the foundation issue asks for (dict)."""
    alphas = [p["alpha_rad"] for p in points]
    return {
        "n_points": len(points),
        "max_residual_norm": max(p["residual_norm"] for p in points),
        "alpha_deg_first": math.degrees(alphas[0]), "alpha_deg_last": math.degrees(alphas[-1]),
        "max_abs_elevator_deg": max(abs(math.degrees(p["elevator_rad"])) for p in points),
        "points_beyond_full_throttle": sum(not p["thrust_available"] for p in points),
    }
