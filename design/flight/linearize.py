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

def input_maps(input_names):
    """Longitudinal and lateral input combinations of an aircraft's inputs.

    Rule (one for every aircraft): thrust, elevator and stabilizer are
    longitudinal; a pair right_X/left_X gives the longitudinal symmetric_X
    (both +1) and the lateral antisymmetric_X (left +1, right -1); a pair
    upper_X/lower_X gives the lateral X (both +1); rudder is lateral.

    Parameters
    ----------
    input_names : sequence of str (7,), thrust and the six surfaces

    Returns
    -------
    lon_names : tuple of str; lon_map : ndarray (7, n_lon)
    lat_names : tuple of str; lat_map : ndarray (7, n_lat)
        column of a derived input = physical input columns @ map
    """
    idx = {n: i for i, n in enumerate(input_names)}
    lon, lat = [], []
    for name in input_names:
        if name in ("thrust", "elevator", "stabilizer"):
            lon.append((name, {name: 1.0}))
        elif name.startswith("right_") and "left_" + name[6:] in idx:
            base = name[6:]
            lon.append(("symmetric_" + base, {name: 1.0, "left_" + base: 1.0}))
            lat.append(("antisymmetric_" + base, {"left_" + base: 1.0, name: -1.0}))
        elif name.startswith("upper_") and "lower_" + name[6:] in idx:
            lat.append((name[6:], {name: 1.0, "lower_" + name[6:]: 1.0}))
        elif name == "rudder":
            lat.append((name, {name: 1.0}))
    lat.sort(key=lambda e: e[0] == "rudder")    # rudder last, as Shin's Section 5.3 orders them

    def matrix(entries):
        T = np.zeros((len(input_names), len(entries)))
        for j, (_, weights) in enumerate(entries):
            for n, w in weights.items():
                T[idx[n], j] = w
        return tuple(e[0] for e in entries), T
    return matrix(lon) + matrix(lat)


# Input combinations: column of the derived input = T @ columns of the 7 physical inputs.
_LON_NAMES, _LON_INPUT_MAP, _LAT_NAMES, _LAT_INPUT_MAP = input_maps(INPUT_NAMES)
assert _LON_NAMES == LON_INPUTS and _LAT_NAMES == LAT_INPUTS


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


def longitudinal(A, B, input_map=None):
    """(A_lon (4, 4), B_lon (4, n)) of the full Jacobians; see module docstring.

    ``input_map`` (7, n): an aircraft's map from :func:`input_maps` (default FASER's).
    """
    idx = [IDX[s] for s in LON_STATES]
    return A[np.ix_(idx, idx)], B[idx, :] @ (_LON_INPUT_MAP if input_map is None else input_map)


def lateral(A, B, input_map=None):
    """(A_lat (4, 4), B_lat (4, n)) of the full Jacobians; ``input_map`` as in :func:`longitudinal`."""
    idx = [IDX[s] for s in LAT_STATES]
    return A[np.ix_(idx, idx)], B[idx, :] @ (_LAT_INPUT_MAP if input_map is None else input_map)


def linearization_record(model, point):
    """JSON-ready linearisation of a :class:`~design.flight.trim.TrimPoint`."""
    A, B = jacobians(model, point.x, point.u)
    names = tuple(getattr(point, "input_names", INPUT_NAMES))
    if names == INPUT_NAMES:
        lon_names, lon_map, lat_names, lat_map = LON_INPUTS, None, LAT_INPUTS, None
    else:
        lon_names, lon_map, lat_names, lat_map = input_maps(names)
    A_lon, B_lon = longitudinal(A, B, lon_map)
    A_lat, B_lat = lateral(A, B, lat_map)
    return {
        "states": list(STATE_NAMES), "state_units": list(STATE_UNITS),
        "inputs": list(names), "input_units": list(INPUT_UNITS),
        "A": A.tolist(), "B": B.tolist(),
        "lon_states": list(LON_STATES), "lon_inputs": list(lon_names),
        "A_lon": A_lon.tolist(), "B_lon": B_lon.tolist(),
        "lat_states": list(LAT_STATES), "lat_inputs": list(lat_names),
        "A_lat": A_lat.tolist(), "B_lat": B_lat.tolist(),
    }
