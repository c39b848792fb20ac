"""Jacobian linearisation (Shin, Eqs. 8-9) by complex-step differentiation.

For dx/dt = f(x, u) the Jacobians A = df/dx (12 x 12) and B = df/du (12 x 7)
are computed column by column as Im f(x + i h e_j) / h with h = 1e-30: no
subtraction, so the result is exact to rounding (the test suite checks it
against central finite differences).

The longitudinal and lateral-directional subsets follow Shin, Section 5.3:
longitudinal states V, alpha, q, theta with inputs T, elevator, symmetric
aileron das = (dra + dla)/2 and symmetric flap dfs = (drf + dlf)/2;
lateral-directional states beta, p, r, phi with inputs antisymmetric aileron
daas = (dla - dra)/2, antisymmetric flap dfas = (dlf - drf)/2 and rudder.
"""
import numpy as np

from models.rigid_body import IDX, INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS, UIDX

COMPLEX_STEP = 1e-30
LON_STATES = ("V", "alpha", "q", "theta")
LON_INPUTS = ("thrust", "elevator", "symmetric_aileron", "symmetric_flap")
LAT_STATES = ("beta", "p", "r", "phi")
LAT_INPUTS = ("antisymmetric_aileron", "antisymmetric_flap", "rudder")

# Input combinations: column of the derived input = T @ columns of the 7 physical inputs.
_LON_INPUT_MAP = np.zeros((len(INPUT_NAMES), len(LON_INPUTS)))
_LON_INPUT_MAP[UIDX["thrust"], 0] = 1.0
_LON_INPUT_MAP[UIDX["elevator"], 1] = 1.0
_LON_INPUT_MAP[[UIDX["right_aileron"], UIDX["left_aileron"]], 2] = 1.0
_LON_INPUT_MAP[[UIDX["right_flap"], UIDX["left_flap"]], 3] = 1.0
_LAT_INPUT_MAP = np.zeros((len(INPUT_NAMES), len(LAT_INPUTS)))
_LAT_INPUT_MAP[UIDX["left_aileron"], 0], _LAT_INPUT_MAP[UIDX["right_aileron"], 0] = 1.0, -1.0
_LAT_INPUT_MAP[UIDX["left_flap"], 1], _LAT_INPUT_MAP[UIDX["right_flap"], 1] = 1.0, -1.0
_LAT_INPUT_MAP[UIDX["rudder"], 2] = 1.0


def jacobians(model, x, u):
    """A = df/dx, B = df/du of ``model.derivatives`` at (x, u) by complex step.

    Parameters
    ----------
    model : RigidBodyModel
    x : array (12,), u : array (7,)

    Returns
    -------
    A : ndarray (12, 12), B : ndarray (12, 7)
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    A = np.empty((x.size, x.size))
    B = np.empty((x.size, u.size))
    xc, uc = x.astype(complex), u.astype(complex)
    for j in range(x.size):
        xc[j] += COMPLEX_STEP * 1j
        A[:, j] = model.derivatives(xc, uc).imag / COMPLEX_STEP
        xc[j] = x[j]
    for j in range(u.size):
        uc[j] += COMPLEX_STEP * 1j
        B[:, j] = model.derivatives(xc, uc).imag / COMPLEX_STEP
        uc[j] = u[j]
    return A, B


def longitudinal(A, B):
    """(A_lon (4, 4), B_lon (4, 4)) of the full Jacobians; see module docstring."""
    idx = [IDX[s] for s in LON_STATES]
    return A[np.ix_(idx, idx)], B[idx, :] @ _LON_INPUT_MAP


def lateral(A, B):
    """(A_lat (4, 4), B_lat (4, 3)) of the full Jacobians; see module docstring."""
    idx = [IDX[s] for s in LAT_STATES]
    return A[np.ix_(idx, idx)], B[idx, :] @ _LAT_INPUT_MAP


def linearization_record(model, point):
    """JSON-ready linearisation of a :class:`~design.flight.trim.TrimPoint`."""
    A, B = jacobians(model, point.x, point.u)
    A_lon, B_lon = longitudinal(A, B)
    A_lat, B_lat = lateral(A, B)
    return {
        "states": list(STATE_NAMES), "state_units": list(STATE_UNITS),
        "inputs": list(INPUT_NAMES), "input_units": list(INPUT_UNITS),
        "A": A.tolist(), "B": B.tolist(),
        "lon_states": list(LON_STATES), "lon_inputs": list(LON_INPUTS),
        "A_lon": A_lon.tolist(), "B_lon": B_lon.tolist(),
        "lat_states": list(LAT_STATES), "lat_inputs": list(LAT_INPUTS),
        "A_lat": A_lat.tolist(), "B_lat": B_lat.tolist(),
    }
