"""The lateral-directional quasi-LPV form (Shin, Eq. 44, Eqs. 78-81) checked against the nonlinear equations.

Eq. 44 is already a quasi-LPV model: X_lat = [beta, p, r, phi], U_lat = [daas,
dfas, dr] (antisymmetric aileron and flap, rudder; rad),

    dX_lat/dt = A_lat(V, alpha, beta, theta, phi) X_lat + B_lat(V, alpha, beta) U_lat

with EXOGENOUS scheduling parameters V, alpha (and theta, see the matrix-form
module: Eq. 44 omits it) and the STATE-scheduled beta, phi. The matrices are
those of :func:`models.matrix_form.lateral_matrices`; :func:`lateral_derivative`
optionally adds :func:`models.matrix_form.lateral_offset` (h_lat), the term
the paper drops, which vanishes when the airspeed is trimmed.

Check (:func:`lateral_response_check`): from a level trim, the full 12-state
nonlinear model (altitude integrated) flies an aileron doublet then a rudder
doublet; the quasi-LPV lateral model is integrated with its own beta, p, r,
phi, its exogenous V, alpha, theta taken from the nonlinear trajectory
(``exogenous="nonlinear"``) or frozen at the trim (``"trim"``, the paper's
"V, alpha, theta at a trim condition"). What the form leaves out is then the
pitch-rate coupling (q sin(phi) tan(theta) in phi-dot, the gyroscopic q terms
in p-dot, r-dot, the q-derivative forces in beta-dot) and, without h_lat, the
airspeed-rate term -(sin(beta)/V) Vdot. :func:`vector_field_check` verifies the
exactness claim itself at q = 0: form + h_lat equals the direct model's
lateral rows to rounding at random states.
"""
import math

import numpy as np
from scipy.integrate import solve_ivp

from models import matrix_form as mf
from models.rigid_body import IDX

from design.flight.trim import trim

LAT_INDEX = [IDX["beta"], IDX["p"], IDX["r"], IDX["phi"]]
LAT_STATE_NAMES = ("beta", "p", "r", "phi")
DEFAULT_SPEED = 30.48      # m/s (100 ft/s)
T_FINAL = 20.0
SAMPLE_DT = 0.02


def lateral_derivative(model, x_lat, U_lat, V, alpha, theta, altitude, U_lon=None):
    """dX_lat/dt of the quasi-LPV form (Eq. 44), plus h_lat when U_lon (4,) is given; -> (4,)."""
    beta, phi = x_lat[0], x_lat[3]
    A, B = mf.lateral_matrices(model, V, alpha, beta, theta, phi, altitude)
    out = A @ np.asarray(x_lat, float) + B @ np.asarray(U_lat, float)
    if U_lon is not None:
        out = out + mf.lateral_offset(model, V, alpha, beta, theta, U_lon, altitude)
    return out


def vector_field_check(model, n=500, seed=0, altitude=0.0):
    """Max relative error of form (+ h_lat) against the direct lateral rows at random q = 0 states.

    States: V 15-61 m/s, alpha 0.5-10 deg, theta -20..30 deg, beta +-10 deg,
    p, r +-1 rad/s, phi +-60 deg, random longitudinal and lateral inputs.
    Returns dict with_offset, without_offset (per-row max |error| / max |direct|).
    """
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 12))
    x[:, IDX["V"]] = rng.uniform(15.24, 60.96, n)
    x[:, IDX["alpha"]] = np.radians(rng.uniform(0.5, 10.0, n))
    x[:, IDX["theta"]] = np.radians(rng.uniform(-20.0, 30.0, n))
    x[:, IDX["beta"]] = np.radians(rng.uniform(-10.0, 10.0, n))
    x[:, IDX["p"]] = rng.uniform(-1.0, 1.0, n)
    x[:, IDX["r"]] = rng.uniform(-1.0, 1.0, n)
    x[:, IDX["phi"]] = np.radians(rng.uniform(-60.0, 60.0, n))
    x[:, IDX["h"]] = altitude
    U_lon = np.c_[rng.uniform(0.0, 40.0, n), np.radians(rng.uniform(-10, 10, (n, 3)))]
    U_lat = np.radians(rng.uniform(-10.0, 10.0, (n, 3)))
    u = mf.inputs_from_lon_lat(U_lon, U_lat)
    direct = np.array([model.derivatives(xi, ui)[LAT_INDEX] for xi, ui in zip(x, u)])
    with_h, without = [], []
    for xi, ul, ua in zip(x, U_lon, U_lat):
        args = (model, xi[LAT_INDEX], ua, xi[IDX["V"]], xi[IDX["alpha"]], xi[IDX["theta"]], altitude)
        with_h.append(lateral_derivative(*args, U_lon=ul))
        without.append(lateral_derivative(*args))
    scale = np.maximum(np.abs(direct).max(axis=0), 1e-300)
    return {"with_offset": (np.abs(np.array(with_h) - direct).max(axis=0) / scale).tolist(),
            "without_offset": (np.abs(np.array(without) - direct).max(axis=0) / scale).tolist()}


def lateral_inputs(t, aileron=math.radians(2.0), rudder=math.radians(3.0)):
    """U_lat(t): antisymmetric aileron doublet on [1, 3) s, rudder doublet on [5, 7) s (rad)."""
    da = aileron if 1.0 <= t < 2.0 else (-aileron if 2.0 <= t < 3.0 else 0.0)
    dr = rudder if 5.0 <= t < 6.0 else (-rudder if 6.0 <= t < 7.0 else 0.0)
    return np.array([da, 0.0, dr])


SWITCHES = (1.0, 2.0, 3.0, 5.0, 6.0, 7.0)


def _piecewise(rhs, x0, t_final, dt):
    t_out = np.arange(0.0, t_final + 0.5 * dt, dt)
    bounds = [0.0] + [s for s in SWITCHES if s < t_final] + [t_final]
    X = np.empty((t_out.size, len(x0)))
    x = np.asarray(x0, float)
    for a, b in zip(bounds[:-1], bounds[1:]):
        U = lateral_inputs(0.5 * (a + b))
        sel = (t_out >= a) & ((t_out < b) | (b == t_final))
        te = np.append(t_out[sel], b) if (not sel.any() or t_out[sel][-1] < b) else t_out[sel]
        sol = solve_ivp(lambda t, y: rhs(t, y, U), (a, b), x, method="RK45", rtol=1e-9, atol=1e-11, t_eval=te)
        if sol.status != 0:
            raise ValueError(f"lateral simulation: failed at t = {sol.t[-1]:.3f} s: {sol.message}")
        n = int(sel.sum())
        X[sel] = sol.y.T[:n]
        x = sol.y[:, -1]
    return t_out, X


def lateral_response_check(model, speed=DEFAULT_SPEED, altitude=0.0, exogenous="nonlinear", with_offset=False,
                           t_final=T_FINAL, dt=SAMPLE_DT):
    """Nonlinear 12-state response vs the Eq. 44 quasi-LPV lateral model (module docstring).

    Returns dict: t, nonlinear (M, 12), lateral (M, 4), errors {"max": [4], "rms": [4]} (rad, rad/s),
    max_abs_q (rad/s, the coupling the form neglects), trim (dict), exogenous, with_offset.
    """
    if exogenous not in ("nonlinear", "trim"):
        raise ValueError(f"exogenous: must be 'nonlinear' or 'trim', got {exogenous!r}")
    p = trim(model, float(speed), float(altitude), 0.0, thrust_limit="none")
    U_lon = mf.lon_inputs(p.u)

    def full(_t, x, U):
        return model.derivatives(x, mf.inputs_from_lon_lat(U_lon, U))

    t, X = _piecewise(full, p.x.copy(), t_final, dt)
    traj = {name: X[:, IDX[name]] for name in ("V", "alpha", "theta")}

    def exo(tt):
        if exogenous == "trim":
            return p.speed, p.alpha, p.theta
        return tuple(float(np.interp(tt, t, traj[k])) for k in ("V", "alpha", "theta"))

    def lat(tt, x, U):
        V, a, th = exo(tt)
        return lateral_derivative(model, x, U, V, a, th, altitude, U_lon if with_offset else None)

    _, L = _piecewise(lat, p.x[LAT_INDEX], t_final, dt)
    err = L - X[:, LAT_INDEX]
    return {"t": t, "nonlinear": X, "lateral": L, "exogenous": exogenous, "with_offset": with_offset,
            "errors": {"max": np.abs(err).max(axis=0).tolist(), "rms": np.sqrt(np.mean(err ** 2, axis=0)).tolist()},
            "max_abs_q": float(np.abs(X[:, IDX["q"]]).max()),
            "peak": np.abs(X[:, LAT_INDEX]).max(axis=0).tolist(),
            "trim": {"speed_m_s": p.speed, "alpha_rad": p.alpha, "theta_rad": p.theta}}


def plot_lateral_check(results, outdir, filename="qlpv_lateral_response.png"):
    """Nonlinear vs quasi-LPV lateral responses (list of results of :func:`lateral_response_check`)."""
    import os

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    fig, axes = plt.subplots(5, 1, figsize=(8.0, 11.0), sharex=True)
    t = results[0]["t"]
    X = results[0]["nonlinear"]
    units = ("deg", "deg/s", "deg/s", "deg")
    for s in range(4):
        axes[s].plot(t, np.degrees(X[:, LAT_INDEX[s]]), "k-", lw=2.0, label="nonlinear (12 states)")
        for r in results:
            e = r["errors"]
            lab = f"Eq. 44, exogenous {r['exogenous']}" + (" + h_lat" if r["with_offset"] else "")
            axes[s].plot(t, np.degrees(r["lateral"][:, s]), "--", lw=1.2,
                         label=f"{lab} (max err {math.degrees(e['max'][s]):.3g})")
        axes[s].set_ylabel(f"{LAT_STATE_NAMES[s]}, {units[s]}")
        axes[s].grid(True, alpha=0.3)
        axes[s].legend(fontsize=6)
    U = np.array([lateral_inputs(tt) for tt in t])
    axes[4].plot(t, np.degrees(U[:, 0]), label="antisymmetric aileron")
    axes[4].plot(t, np.degrees(U[:, 2]), label="rudder")
    axes[4].set_ylabel("input, deg")
    axes[4].set_xlabel("t, s")
    axes[4].legend(fontsize=7)
    axes[4].grid(True, alpha=0.3)
    tr = results[0]["trim"]
    axes[0].set_title(f"Lateral-directional quasi-LPV form (Eq. 44) at {tr['speed_m_s']:.2f} m/s trim", fontsize=9)
    fig.tight_layout()
    path = os.path.join(outdir, filename)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
