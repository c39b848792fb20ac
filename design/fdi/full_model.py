"""The full-model (longitudinal + lateral) FDI model for all seven actuator channels, and its grouping.

``python -m design fdi-full-model --aircraft faser -o build/design/fdi_full_model.json``

Model (affine LPV file of :mod:`design.fdi.affine_lpv`; scheduling in
:mod:`design.fdi.full_scheduling`)::

    x = [V, alpha, beta, p, q, r, phi, theta],  y = x  (C = I: every state is an aircraft FMU output)
    x' = A_ref x + B(rho) [1] + sum_g L_g v_g,   B(rho) = sum_i rho_i e_i  (rho = f(x, h, u) - A_ref x)

A_ref is the Jacobian of the rigid body at the reference trim (default
25 m/s, 100 m). The healthy aircraft is modelled exactly (the scheduling
evaluates the plant's equations at the measured state and the nominal
actuator outputs), so manoeuvres in one axis do not leak into the
residuals of the other.

Fault directions: column c of the full input Jacobian B_full (8 x 7) at the
reference trim is the direction of channel c in this file (a fault signal
v_c = delivered - nominal, rad or N, enters as B_full[:, c] v_c): the
affine-LPV file holds constant directions, and this file serves the
grouping (Proposition 4 below) and the envelope check. The bank the FMU
runs (:mod:`design.fdi.scheduled_projection`, file of
:mod:`design.fdi.full_bank`) does not hold them constant: it recomputes
them at the measured state at every step.

Proposition 4 (:func:`design.fdi.geometric.isolation_analysis`) on the
model with one fault per channel decides which channels a bank can
isolate. With C = I the smallest unobservability subspace containing the
other faults is their span, the least any sensor set can give: what fails
here fails with any measurements of the motion (accelerometers add only
the force components of the same directions). For FASER (the UMN data)
the ailerons produce only rolling and yawing moment, equal and opposite
(B_full[:, left_aileron] = -B_full[:, right_aileron]), and the flaps only
drag, lift and pitching moment, equal for both (B_full[:, left_flap] =
B_full[:, right_flap]): each pair is one direction, so a right aileron
fault cannot be told from a left one, nor a right flap fault from a left
one. :func:`finest_isolable_grouping` searches every partition of the
channels (877 for seven) for the finest one whose groups pass Proposition
4; for FASER it is thrust, elevator, right_aileron+left_aileron,
right_flap+left_flap, rudder. A group whose members share one direction is
one fault of the model with that direction (its first member's column):
its fault signal is v_right_aileron - v_left_aileron (ailerons) or
v_right_flap + v_left_flap (flaps).
"""
import itertools
import math

import numpy as np

from design.fdi.affine_lpv import validate_model_dict
from design.fdi.full_scheduling import CHANNEL_INPUTS, KIND, STATE_UNITS, STATES, FullScheduling
from design.fdi.geometric import isolation_analysis
from design.fdi import subspaces as ss

FORMAT = "affine-lpv-model"
CHANNEL_UNITS = {"thrust": "N"}
DEFAULT_REFERENCE = {"speed": 25.0, "altitude": 100.0}
DEFAULT_ENVELOPE = {"speed_m_s": (15.0, 34.0), "altitude_m": (0.0, 3000.0)}
# manoeuvre allowance for the parameter box (around each trim of the envelope), SI units
MANOEUVRE = {"V": 5.0, "alpha": math.radians(6.0), "beta": math.radians(10.0), "p": 2.0, "q": 1.0, "r": 1.0,
             "phi": math.radians(45.0), "theta": math.radians(20.0), "surface": math.radians(25.0),
             "thrust": 20.0}
GROUP_SEPARATOR = "+"


class FullModelError(ValueError):
    """The full FDI model cannot be built; one line naming the option or the check."""


def reference_matrices(rigid_body, point):
    """(A_ref (8, 8), B_full (8, 7)) of the rigid body at a trim point, rows/columns STATES and CHANNEL_INPUTS."""
    from design.flight.linearize import jacobians
    from models.rigid_body import IDX, UIDX
    A, B = jacobians(rigid_body, point.x, point.u)
    rows = [IDX[s] for s in STATES]
    return A[np.ix_(rows, rows)], B[rows][:, [UIDX[c] for c in CHANNEL_INPUTS]]


def _model_dict(A_ref, groups, directions, parameters=None):
    """Model dict (file format) with one fault per group; directions: channel -> (8,) column."""
    n = len(STATES)
    names = [p["name"] for p in parameters] if parameters else []
    T = len(names) + 1
    faults = []
    for g in groups:
        L = np.column_stack([directions[c] for c in g])
        basis = ss.canonical_basis(L)
        if basis.shape[1] < L.shape[1]:          # members share directions: one column per independent one
            keep = []
            for j in range(L.shape[1]):
                trial = L[:, keep + [j]]
                if np.linalg.matrix_rank(trial, tol=ss.RANK_RTOL * np.linalg.norm(L, 2)) > len(keep):
                    keep.append(j)
            L = L[:, keep]
        faults.append({"name": GROUP_SEPARATOR.join(g), "L": [L.tolist()] + [np.zeros_like(L).tolist()] * (T - 1),
                       "channels": list(g)})
    B = [np.zeros((n, 1)).tolist()]
    for i in range(len(names)):
        Bi = np.zeros((n, 1))
        Bi[i, 0] = 1.0
        B.append(Bi.tolist())
    return {"parameters": parameters or [], "states": list(STATES), "inputs": ["fictitious"],
            "outputs": list(STATES), "A": [A_ref.tolist()] + [np.zeros((n, n)).tolist()] * (T - 1),
            "B": B if names else [np.zeros((n, 1)).tolist()], "C": np.eye(n).tolist(), "faults": faults}


def set_partitions(items):
    """Every partition of ``items`` (list of lists, members in input order), finest first not guaranteed."""
    items = list(items)
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for part in set_partitions(rest):
        yield [[first]] + part
        for k in range(len(part)):
            yield part[:k] + [[first] + part[k]] + part[k + 1:]


def isolation_table(A_ref, directions, groups):
    """Proposition 4 per group: list of dict (group, dim_own, dim_S_star, dim_overlap, solvable)."""
    model = validate_model_dict(_model_dict(A_ref, groups, directions))
    rows = []
    for a in isolation_analysis(model):
        rows.append({"group": a.fault, "dim_own": int(a.L_own.shape[1]), "dim_S_star": int(a.S_star.shape[1]),
                     "dim_overlap": int(a.overlap.shape[1]), "solvable": bool(a.solvable)})
    return rows


def finest_isolable_grouping(A_ref, directions, channels=CHANNEL_INPUTS):
    """The partitions of ``channels`` with the most groups whose every group passes Proposition 4.

    Returns
    -------
    list of partitions (each a list of groups, a group a list of channel names, in ``channels`` order),
    all with the same, largest, number of groups
    """
    order = {c: i for i, c in enumerate(channels)}
    best, best_n = [], 0
    for part in sorted(set_partitions(channels), key=len, reverse=True):
        if len(part) < best_n:
            break
        groups = sorted((sorted(g, key=order.get) for g in part), key=lambda g: order[g[0]])
        if all(r["solvable"] for r in isolation_table(A_ref, directions, groups)):
            best.append(groups)
            best_n = len(part)
    return best


def _parameter_box(scheduling, rigid_body, A_ref, envelope, n_speeds=5, n_altitudes=3, n_random=4000, seed=0):
    """rho ranges over the envelope's trims with the MANOEUVRE allowance (random states), padded 10 %."""
    from design.flight.trim import trim
    rng = np.random.default_rng(seed)
    samples = []
    half = np.array([MANOEUVRE[s] for s in STATES])
    for h in np.linspace(*envelope["altitude_m"], n_altitudes):
        for V in np.linspace(*envelope["speed_m_s"], n_speeds):
            pt = trim(rigid_body, V, h, 0.0, thrust_limit="none")
            from models.rigid_body import IDX
            y0 = np.array([pt.x[IDX[s]] for s in STATES])
            for k in range(n_random // (n_speeds * n_altitudes)):
                y = y0 + half * (2 * rng.random(len(STATES)) - 1) * (k > 0)
                y[0] = max(y[0], 5.0)
                u = np.array(pt.u, float)
                u[0] += MANOEUVRE["thrust"] * (2 * rng.random() - 1) * (k > 0)
                u[1:] += MANOEUVRE["surface"] * (2 * rng.random(6) - 1) * (k > 0)
                samples.append(scheduling.values(y.tolist(), h, u.tolist()))
    S = np.array(samples)
    lo, hi = S.min(axis=0), S.max(axis=0)
    pad = 0.1 * np.maximum(hi - lo, 1e-6)
    return lo - pad, hi + pad


def build_full_fdi_model(rigid_body, speed=DEFAULT_REFERENCE["speed"], altitude=DEFAULT_REFERENCE["altitude"],
                         envelope=None):
    """The full-model FDI model file (dict) with the finest isolable grouping of the seven channels.

    Parameters
    ----------
    rigid_body : RigidBodyModel
    speed, altitude : reference trim (m/s, m; level)
    envelope : dict speed_m_s (lo, hi), altitude_m (lo, hi): the region of the parameter box

    Returns
    -------
    dict, the model file: the affine-LPV keys plus ``scheduling``, ``reference``, ``isolation``
    (Proposition 4 per channel and per group, the groups chosen and why)

    Raises
    ------
    FullModelError, TrimError (one line)
    """
    from design.flight.trim import trim
    envelope = dict(DEFAULT_ENVELOPE, **(envelope or {}))
    point = trim(rigid_body, speed, altitude, 0.0, thrust_limit="none")
    A_ref, B_full = reference_matrices(rigid_body, point)
    directions = {c: B_full[:, j] for j, c in enumerate(CHANNEL_INPUTS)}
    single = isolation_table(A_ref, directions, [[c] for c in CHANNEL_INPUTS])
    best = finest_isolable_grouping(A_ref, directions)
    if not best:
        raise FullModelError("isolation: no grouping of the channels passes Proposition 4")
    if len(best) > 1:
        raise FullModelError(f"isolation: {len(best)} equally fine groupings pass Proposition 4 "
                             f"({'; '.join(' | '.join('+'.join(g) for g in p) for p in best)}); choose one")
    groups = best[0]
    grouped = isolation_table(A_ref, directions, groups)
    block = {"kind": KIND, "aircraft": rigid_body.data.name, "inertia_set": rigid_body.data.inertia_set,
             "A_ref": A_ref.tolist(), "states": list(STATES), "channel_inputs": list(CHANNEL_INPUTS)}
    sched = FullScheduling(block)
    lo, hi = _parameter_box(sched, rigid_body, A_ref, envelope)
    from models.rigid_body import IDX
    y_ref = [float(point.x[IDX[s]]) for s in STATES]
    rho_ref = sched.values(y_ref, altitude, [float(v) for v in point.u])
    params = [{"name": f"rem_{s}", "min": float(a), "max": float(b)} for s, a, b in zip(STATES, lo, hi)]
    d = _model_dict(A_ref, groups, directions, params)
    d.update({
        "format": FORMAT, "version": 1,
        "description": ("FASER full rigid-body FDI model: x = [V alpha beta p q r phi theta], y = x, "
                        "x' = A_ref x + rho (rho = f(x, h, u_nominal) - A_ref x, one parameter per state row on "
                        "the fictitious input), fault directions = input Jacobian columns at the reference trim "
                        "(the bank, fdi-full-bank, recomputes them at the measured state); groups from "
                        "Proposition 4"),
        "state_units": list(STATE_UNITS), "output_units": list(STATE_UNITS), "input_units": ["1"],
        "fictitious_input": {"name": "fictitious", "value": 1.0},
        "reference_rho": [min(max(r, p["min"]), p["max"]) for r, p in zip(rho_ref, params)],
        "reference": {"speed_m_s": speed, "altitude_m": altitude, "alpha_rad": point.alpha,
                      "theta_rad": point.theta, "elevator_rad": point.elevator, "thrust_N": point.thrust,
                      "x": [float(v) for v in point.x], "u": [float(v) for v in point.u]},
        "scheduling": block,
        "parameter_box": {"envelope": {k: list(v) for k, v in envelope.items()},
                          "manoeuvre_allowance": MANOEUVRE, "padding": 0.1,
                          "note": "A is constant, so N of the filters does not depend on rho: the box only "
                                  "bounds the scheduled input term and the check grid"},
        "isolation": {
            "test": "Proposition 4 (design.fdi.geometric.isolation_analysis), C = I",
            "per_channel": single, "groups": ["+".join(g) for g in groups], "per_group": grouped,
            "direction_singular_values": np.linalg.svd(
                B_full / np.linalg.norm(B_full, axis=0), compute_uv=False).tolist(),
            "why": ("left_aileron = -right_aileron and left_flap = right_flap as directions (the data give the "
                    "ailerons only rolling/yawing moment and the flaps only drag/lift/pitching moment, each pair "
                    "equal); every other channel direction is independent"),
        },
    })
    for f in d["faults"]:
        f["units"] = CHANNEL_UNITS.get(f["channels"][0], "rad")
    validate_model_dict(d)
    return d


def format_isolation(model_dict):
    """Plain-text Proposition 4 table of a full model file."""
    iso = model_dict["isolation"]
    lines = ["Proposition 4, one fault per channel (C = I, 8 states):",
             f"  {'channel':16s} {'dim L':>5s} {'dim S*':>6s} {'dim S*∩L':>9s}  isolable"]
    for r in iso["per_channel"]:
        lines.append(f"  {r['group']:16s} {r['dim_own']:5d} {r['dim_S_star']:6d} {r['dim_overlap']:9d}  "
                     f"{'yes' if r['solvable'] else 'no'}")
    lines.append("finest isolable grouping: " + ", ".join(iso["groups"]))
    for r in iso["per_group"]:
        lines.append(f"  {r['group']:28s} dim S* {r['dim_S_star']}, dim S*∩L {r['dim_overlap']}: "
                     f"{'isolable' if r['solvable'] else 'NOT isolable'}")
    return "\n".join(lines)


# ---------------------------------------------------------------------- command line
def add_fdi_full_model_parser(subparsers):
    from design.common.cli_types import finite_number
    from design.common.output_paths import output_file
    p = subparsers.add_parser("fdi-full-model", help="full-model FDI model of all seven channels, grouped by "
                                                     "Proposition 4 -> JSON")
    p.add_argument("--aircraft", default="faser")
    p.add_argument("--speed", type=finite_number, default=DEFAULT_REFERENCE["speed"], help="reference trim, m/s")
    p.add_argument("--altitude", type=finite_number, default=DEFAULT_REFERENCE["altitude"], help="reference trim, m")
    p.add_argument("-o", "--output", type=output_file, required=True, help="model file (JSON)")
    p.set_defaults(func=run_fdi_full_model_command)
    return p


def run_fdi_full_model_command(args):
    import json
    import os
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    if not args.speed > 0:
        raise FullModelError(f"speed: must be positive, got {args.speed:g}")
    d = build_full_fdi_model(RigidBodyModel(load_aircraft(args.aircraft)), args.speed, args.altitude)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, "w") as fh:
        json.dump(d, fh, indent=1)
    print(format_isolation(d))
    print(f"-> {args.output}")
