"""Lateral-directional control: roll and heading hold with yaw damping, scheduled over the envelope.

``python -m design lateral --aircraft faser -o build/design/lateral_controller.json``

Design, at every point of a (V, h) grid (default V 15-34 m/s x h 0-3000 m,
8 x 4 points, level trims with thrust free):

1. the lateral Jacobians (:func:`design.flight.linearize.lateral`): states
   beta, p, r, phi; inputs antisymmetric aileron a = (dla - dra)/2, rudder;
2. the states r_rel = r - (g cos theta0 / V) phi (yaw rate less the
   coordinated-turn rate, linearised) and the integral z of the bank error
   replace r and augment the model;
3. an LQR (Bryson weights: :data:`DEFAULT_WEIGHTS`) gives K (2 x 5) for
   [a, dr] = -K [beta, p, r_rel, phi - phi_cmd, z];
4. the heading loop phi_cmd = k_psi (psi_ref - psi) with k_psi = omega_psi V / g
   (the turn rate g phi / V then closes at omega_psi rad/s).

The law itself is :class:`design.control.lateral_law.LateralLaw` (numpy
only, carried by the lateral controller FMU). Checks after the design:
eigenvalues of the linear closed loop (lateral model, the plant's
first-order surface lags, integrator, heading loop) at every grid point and
on a dense grid between them with the *interpolated* gains, each with
trim and linearisation at that point; the slowest eigenvalue must lie left
of -``min_decay`` (1/s). A failure exits with one line naming the point.
"""
import math

import numpy as np
import scipy.linalg

from design.control.lateral_law import FORMAT, GAIN_COLUMNS, G0, VERSION, LateralLaw

DEFAULT_REGION = {"speed_m_s": (15.0, 34.0), "altitude_m": (0.0, 3000.0)}
DEFAULT_WEIGHTS = {      # Bryson: 1 / (acceptable excursion)^2
    "beta_rad": math.radians(2.0), "p_rad_s": math.radians(30.0), "r_rel_rad_s": math.radians(10.0),
    "bank_error_rad": math.radians(15.0), "bank_error_integral_rad_s": math.radians(10.0),
    "aileron_rad": math.radians(10.0), "rudder_rad": math.radians(8.0),
    "heading_bandwidth_rad_s": 0.25, "bank_limit_rad": math.radians(30.0),
    "integrator_limit_rad_s": math.radians(10.0),
}
MIN_DECAY = 0.05        # 1/s, the slowest closed-loop eigenvalue must be left of -MIN_DECAY


class LateralDesignError(ValueError):
    """The lateral design failed (trim, LQR, a closed-loop check); one line naming the point."""


def lateral_plant(rigid_body, speed, altitude):
    """(A (4, 4), B (4, 2), trim point) of the lateral axis at a level trim (thrust free).

    States beta, p, r, phi (rad, rad/s); inputs antisymmetric aileron, rudder (rad).
    """
    from design.flight.linearize import jacobians, lateral
    from design.flight.trim import trim
    point = trim(rigid_body, speed, altitude, 0.0, thrust_limit="none")
    A, B = jacobians(rigid_body, point.x, point.u)
    A_lat, B_lat = lateral(A, B)
    return A_lat, B_lat[:, [0, 2]], point


def _coordinates(speed, theta0):
    """T with [beta, p, r_rel, phi] = T [beta, p, r, phi]."""
    T = np.eye(4)
    T[2, 3] = -G0 * math.cos(theta0) / speed
    return T


def lqr_gain(A, B, speed, theta0, weights):
    """K (2, 5) on [beta, p, r_rel, bank_error, bank_error_integral] for one lateral plant.

    Parameters
    ----------
    A : (4, 4), B : (4, 2), the lateral plant (beta, p, r, phi; aileron a, rudder)
    speed : m/s; theta0 : rad (trim pitch angle)
    weights : dict like DEFAULT_WEIGHTS
    """
    T = _coordinates(speed, theta0)
    Ti = np.linalg.inv(T)
    Aa = np.zeros((5, 5))
    Aa[:4, :4] = T @ A @ Ti
    Aa[4, 3] = 1.0                       # z' = phi - phi_cmd
    Ba = np.zeros((5, 2))
    Ba[:4] = T @ B
    q = [weights["beta_rad"], weights["p_rad_s"], weights["r_rel_rad_s"], weights["bank_error_rad"],
         weights["bank_error_integral_rad_s"]]
    Q = np.diag([1.0 / v ** 2 for v in q])
    R = np.diag([1.0 / weights["aileron_rad"] ** 2, 1.0 / weights["rudder_rad"] ** 2])
    P = scipy.linalg.solve_continuous_are(Aa, Ba, Q, R)
    return np.linalg.solve(R, Ba.T @ P)


def closed_loop_matrix(A, B, K, k_psi, speed, theta0, actuator_bandwidth):
    """Linear closed loop of the implemented law, heading hold on, psi_ref = 0.

    States [beta, p, r, phi, z, psi, a_act, dr_act]: the lateral plant driven by
    first-order surface lags (corner ``actuator_bandwidth`` rad/s), the
    integrator z, the heading psi' = r / cos(theta0).

    Returns
    -------
    ndarray (8, 8)
    """
    c = G0 * math.cos(theta0) / speed
    # [a_cmd, dr_cmd] = -K [beta, p, r - c phi, phi + k_psi psi, z]
    S = np.zeros((5, 8))
    S[0, 0] = S[1, 1] = S[2, 2] = 1.0
    S[2, 3] = -c
    S[3, 3], S[3, 5] = 1.0, k_psi
    S[4, 4] = 1.0
    F = -K @ S                                    # (2, 8): surface commands
    M = np.zeros((8, 8))
    M[:4, :4] = A
    M[:4, 6:8] = B
    M[4, 3], M[4, 5] = 1.0, k_psi                 # z' = phi - phi_cmd
    M[5, 2] = 1.0 / math.cos(theta0)
    w = actuator_bandwidth
    M[6:8] = w * F
    M[6, 6] -= w
    M[7, 7] -= w
    return M


def design_lateral_controller(rigid_body, region=None, n_speeds=8, n_altitudes=4, weights=None,
                              n_check_speeds=20, n_check_altitudes=7, min_decay=MIN_DECAY, progress=None):
    """Design the scheduled lateral law and check it; returns the ``lateral-controller`` dict.

    Parameters
    ----------
    rigid_body : models.rigid_body.RigidBodyModel
    region : dict with ``speed_m_s`` (lo, hi) and ``altitude_m`` (lo, hi), default DEFAULT_REGION
    n_speeds, n_altitudes : int, schedule grid
    weights : dict, overrides of DEFAULT_WEIGHTS
    n_check_speeds, n_check_altitudes : int, dense check grid (interpolated gains)
    min_decay : float, 1/s
    progress : design.common.progress.ProgressBar or None (updated once per trim)

    Raises
    ------
    LateralDesignError, TrimError (one line)
    """
    region = dict(DEFAULT_REGION, **(region or {}))
    w = dict(DEFAULT_WEIGHTS, **(weights or {}))
    speeds = np.linspace(*region["speed_m_s"], n_speeds)
    altitudes = np.linspace(*region["altitude_m"], n_altitudes) if n_altitudes > 1 \
        else np.array([region["altitude_m"][0]])
    bw = float(rigid_body.data.actuator_bandwidth)
    K = np.zeros((altitudes.size, speeds.size, 2, len(GAIN_COLUMNS)))
    k_psi = np.zeros((altitudes.size, speeds.size))
    grid_eigs = np.zeros((altitudes.size, speeds.size))
    trims = []
    for j, h in enumerate(altitudes):
        for i, V in enumerate(speeds):
            A, B, point = lateral_plant(rigid_body, V, h)
            K[j, i] = lqr_gain(A, B, V, point.theta, w)
            k_psi[j, i] = w["heading_bandwidth_rad_s"] * V / G0
            M = closed_loop_matrix(A, B, K[j, i], k_psi[j, i], V, point.theta, bw)
            grid_eigs[j, i] = np.linalg.eigvals(M).real.max()
            trims.append({"speed_m_s": float(V), "altitude_m": float(h), "theta_rad": float(point.theta),
                          "open_loop_eigenvalues": _complex_list(np.linalg.eigvals(A))})
            if progress is not None:
                progress.update()
    artifact = {
        "format": FORMAT, "version": VERSION, "aircraft": rigid_body.data.name,
        "created_by": "python -m design lateral (design.control.lateral)",
        "description": ("scheduled lateral-directional law: heading hold -> bank command, bank hold with "
                        "integral action, yaw damping (beta and r - g sin(phi) cos(theta)/V feedback); LQR per "
                        "grid point on the lateral Jacobians, gains bilinear in (V, h)"),
        "region": {k: list(map(float, v)) for k, v in region.items()},
        "grid": {"speed_m_s": speeds.tolist(), "altitude_m": altitudes.tolist()},
        "gain_columns": list(GAIN_COLUMNS), "gain_rows": ["antisymmetric_aileron", "rudder"],
        "gains": K.tolist(), "heading_gain": k_psi.tolist(),
        "limits": {"bank_rad": w["bank_limit_rad"], "integrator_rad_s": w["integrator_limit_rad_s"]},
        "trim_surfaces_rad": {"right_aileron": 0.0, "left_aileron": 0.0, "rudder": 0.0},
        "weights": w, "actuator_bandwidth_rad_s": bw, "trims": trims,
    }
    law = LateralLaw(artifact)
    check_speeds = np.linspace(*region["speed_m_s"], n_check_speeds)
    check_alts = np.linspace(*region["altitude_m"], n_check_altitudes) if n_altitudes > 1 else altitudes
    worst = (-math.inf, None)
    for h in check_alts:
        for V in check_speeds:
            A, B, point = lateral_plant(rigid_body, V, h)
            Kv, kv, _ = law.gains(V, h)
            s = np.linalg.eigvals(closed_loop_matrix(A, B, Kv, kv, V, point.theta, bw)).real.max()
            if s > worst[0]:
                worst = (s, (float(V), float(h)))
            if progress is not None:
                progress.update()
    for (j, i), s in np.ndenumerate(grid_eigs):
        if s > -min_decay:
            raise LateralDesignError(f"closed loop at V {speeds[i]:g} m/s, h {altitudes[j]:g} m: slowest "
                                     f"eigenvalue {s:.4g} 1/s is not left of -{min_decay:g}")
    if worst[0] > -min_decay:
        raise LateralDesignError(f"closed loop with interpolated gains at V {worst[1][0]:g} m/s, h {worst[1][1]:g} m: "
                                 f"slowest eigenvalue {worst[0]:.4g} 1/s is not left of -{min_decay:g}")
    artifact["checks"] = {
        "model": "lateral Jacobians + first-order surface lags + integrator + heading loop (linear, unsaturated)",
        "min_decay_1_s": min_decay,
        "grid_slowest_eigenvalue_1_s": float(grid_eigs.max()),
        "dense_grid": {"speed_m_s": check_speeds.tolist(), "altitude_m": check_alts.tolist()},
        "dense_slowest_eigenvalue_1_s": float(worst[0]),
        "dense_slowest_at": {"speed_m_s": worst[1][0], "altitude_m": worst[1][1]},
    }
    return artifact


def _complex_list(z):
    return [[float(v.real), float(v.imag)] for v in np.sort_complex(z)]


# ---------------------------------------------------------------------- command line
def add_lateral_parser(subparsers):
    from design.common.cli_types import finite_number
    from design.common.output_paths import output_file
    p = subparsers.add_parser("lateral", help="scheduled lateral-directional controller (roll/heading hold, yaw "
                                              "damping) -> JSON")
    p.add_argument("--aircraft", default="faser")
    p.add_argument("--speeds", nargs=2, type=finite_number, default=DEFAULT_REGION["speed_m_s"],
                   metavar=("LO", "HI"), help="m/s (default 15 34)")
    p.add_argument("--altitudes", nargs=2, type=finite_number, default=DEFAULT_REGION["altitude_m"],
                   metavar=("LO", "HI"), help="m (default 0 3000)")
    p.add_argument("--n-speeds", dest="n_grid_speeds", type=int, default=8, help="schedule points in V (default 8)")
    p.add_argument("--n-altitudes", type=int, default=4, help="schedule points in h (default 4)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", type=output_file, required=True, help="controller file (JSON)")
    p.set_defaults(func=run_lateral_command)
    return p


def run_lateral_command(args):
    import json
    import os
    import sys
    from design.common.progress import ProgressBar
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    lo, hi = args.speeds
    if not 0.0 < lo < hi:
        raise LateralDesignError(f"speeds: need 0 < LO < HI, got {lo:g} {hi:g}")
    if not args.altitudes[0] <= args.altitudes[1]:
        raise LateralDesignError(f"altitudes: need LO <= HI, got {args.altitudes[0]:g} {args.altitudes[1]:g}")
    if not 2 <= args.n_grid_speeds <= 50:
        raise LateralDesignError(f"n-speeds: must be in 2..50, got {args.n_grid_speeds}")
    if not 1 <= args.n_altitudes <= 20 or (args.n_altitudes == 1) != (args.altitudes[0] == args.altitudes[1]):
        raise LateralDesignError(f"n-altitudes: must be in 1..20, and 1 exactly when LO == HI, got {args.n_altitudes}")
    rb = RigidBodyModel(load_aircraft(args.aircraft))
    n_check = (20, 7 if args.n_altitudes > 1 else 1)
    total = args.n_grid_speeds * args.n_altitudes + n_check[0] * n_check[1]
    bar = ProgressBar(total, "lateral design", stream=None if args.quiet else sys.stderr)
    with bar:
        art = design_lateral_controller(rb, {"speed_m_s": (lo, hi), "altitude_m": tuple(args.altitudes)},
                                        args.n_grid_speeds, args.n_altitudes, n_check_speeds=n_check[0],
                                        n_check_altitudes=n_check[1], progress=bar)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, "w") as fh:
        json.dump(art, fh, indent=1)
    c = art["checks"]
    print(f"lateral controller: {len(art['grid']['speed_m_s'])} x {len(art['grid']['altitude_m'])} grid, slowest "
          f"closed-loop eigenvalue {c['grid_slowest_eigenvalue_1_s']:.3f} 1/s on the grid, "
          f"{c['dense_slowest_eigenvalue_1_s']:.3f} 1/s with interpolated gains -> {args.output}")
