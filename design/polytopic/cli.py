"""``python -m design polytopic``: Fujimori's descriptor polytopic model and GS-dsc gains -> JSON (+ maps, plots).

Usage::

    python -m design polytopic --aircraft faser -o build/design/faser_polytopic.json
    python -m design polytopic --aircraft b747 --h-min 6096 --h-max 12192 --v-min 210 --v-max 250 -o b747.json
    python -m design polytopic --aircraft faser --grid 0 -o f.json     # no maps, gains only

For each axis (longitudinal, lateral) it builds the LPV system, the
transformed descriptor polytope (Theorem 1 on Eq. 38), the state-space
polytope and the LTI model at (H_max, V_min), synthesises GS-dsc, GS-ss and
Fix-LQR, and (unless ``--grid 0``) computes the maps of Figs. 1-6 and the
responses of Figs. 7-9 on a grid x grid mesh, writing PNG plots under
``--plots-dir``. A region outside the data's validity, an infeasible LMI or a
failed assumption exits with status 2 and one line on stderr.

JSON artifact (``format: "fujimori-polytopic-gs"``, ``version: 1``)
-------------------------------------------------------------------
Object with:

* ``format``, ``version``, ``aircraft``, ``created_by``, ``units`` (SI:
  H in m, V in m/s, angles in rad, rates in rad/s, u (axial speed) in m/s);
* ``region``: ``{"H_m": [H_min, H_max], "V_m_s": [V_min, V_max]}``;
* ``parameters``: list of two objects ``{"name", "lower", "upper",
  "unit", "function", "f_lower", "f_upper"}``: theta_1 = H with
  f_1 = rho(H) (ISA density, kg/m^3), theta_2 = V with f_2 = V;
* ``weights``: how to evaluate the vertex weights without the project's
  code: ``phi_lower_j = (f_upper_j - f_j(theta_j)) / (f_upper_j - f_lower_j)``,
  ``phi_upper_j = 1 - phi_lower_j``, alpha_i = product over j of phi_lower_j
  or phi_upper_j, where vertex i (0-based) takes the upper bound of
  parameter j when bit (g - 1 - j) of i is set (``vertex_order`` spells the
  four vertices out); ``isa`` gives the constants and formula of rho(H)
  (US Standard Atmosphere 1976, troposphere and lower stratosphere) and
  ``rho_table`` rho at 101 altitudes across the region for checking;
* ``derivatives``: the non-dimensional derivative set and SI mass properties
  (stability axes) the model was built from, with their source;
* ``axes``: ``{"longitudinal": {...}, "lateral": {...}}``, each with

  - ``states``, ``state_units``, ``inputs`` (original variables x, u);
  - ``transformation``: ``Tx_V_exponents``, ``Tu_V_exponents``: T_x =
    diag(V^k) and T_u = diag(V^k) with these k (Eqs. 36-37);
    x = T_x x~, u = T_u u~;
  - ``vertices``: the four (H, V); ``vertex_models``: per vertex
    ``{"theta": [H, V], "E": n x n, "A": n x n, "B": n x m}``: the
    transformed descriptor matrices E~_i, A~_i, B~_i of Eq. (39), so that
    E~(theta) = sum alpha_i E~_i etc. reproduce Eq. (38) exactly;
  - ``gs_dsc``: ``X`` (n x n), ``M`` (list of the four m x n matrices M~_i),
    ``Q``, ``R`` (the LMI weights on x~, u~; ``weights_act_on`` says how
    they were chosen, ``--dsc-weights``), ``cost_bound``, ``solver``,
    ``status``, ``checks`` (LMI and closed-loop checks; solve times are printed, not stored: the FMUs
    embed this file and must not depend on the machine's speed);
    the gain of u = -F x is (Eq. 23)
    ``F(theta) = T_u(theta) M~(theta) E~(theta)^-T X^-1 T_x(theta)^-1`` with
    ``M~(theta) = sum_i alpha_i(theta) M~_i``, ``E~(theta) = sum_i alpha_i(theta) E~_i``;
  - ``check_values``: F(theta) at the centre and the four corners, to verify
    an independent implementation;
  - ``gs_ss``: ``X``, ``M`` of the state-space polytope design (E_i = I,
    no transformation, F = M(theta) X^-1) and its ``vertex_models`` (E^-1 A,
    E^-1 B at the vertices); ``fix_lqr``: ``F`` and the LTI point;
  - ``lpv_vs_nonlinear_jacobian`` (FASER only): the nu-gap between the LPV
    system and the trimmed Jacobian of the nonlinear model at the centre and
    the corners: the LPV system's own model error, which no polytope removes;
  - ``maps`` (when computed): the summary of design.polytopic.maps
    (max nu-gap per design model, minimum stability margins, robust-stability
    fractions) and ``plots``, the PNG paths.
"""
import json
import os
import time

import numpy as np

from design.polytopic.aircraft_lpv import AXES, STATE_UNITS, TU_EXPONENTS, TX_EXPONENTS
from design.common.output_paths import output_dir, output_file
from design.polytopic.polytope import vertices
from design.common.cost_limits import check_size
from design.flight.stability_derivatives import DEFAULT_REGIONS, FlightRegion
from models.aircraft_data import KNOWN_AIRCRAFT
from models import atmosphere as isa

FORMAT = "fujimori-polytopic-gs"
VERSION = 1
SOLVERS = ("CLARABEL", "SCS")     # cvxpy solvers for the LMIs (imported only when the command runs)


def add_polytopic_parser(subparsers):
    """Add the ``polytopic`` subcommand (:func:`add_arguments`) to ``subparsers``."""
    add_arguments(subparsers.add_parser("polytopic", help="descriptor polytopic model and GS-dsc gains -> JSON"))


def add_arguments(p):
    """Options of the ``polytopic`` subcommand (argparse parser ``p``)."""
    p.add_argument("--aircraft", default="faser", choices=KNOWN_AIRCRAFT, help="faser or b747 (default faser)")
    p.add_argument("-o", "--output", type=output_file, required=True, help="artifact path (JSON)")
    for name, text in (("h-min", "m"), ("h-max", "m"), ("v-min", "m/s"), ("v-max", "m/s")):
        p.add_argument(f"--{name}", type=float, default=None, help=f"region bound, {text} (default: the aircraft's)")
    p.add_argument("--axes", nargs="+", choices=AXES, default=list(AXES), help="axes to design (default both)")
    p.add_argument("--grid", type=int, default=50, help="map grid points per parameter (default 50; 0: no maps)")
    p.add_argument("--plots-dir", type=output_dir, default=os.path.join("build", "plots", "polytopic"), help="where PNG plots go")
    p.add_argument("--solver", default=SOLVERS[0], choices=SOLVERS, help="cvxpy solver for the LMIs")
    p.add_argument("--dsc-weights", default="transformed", choices=("transformed", "centre"),
                   help="GS-dsc LMI weights: Q = 0.1 I, R = 1 on x~, u~ as in the paper (default), or on x, u "
                        "at the region's centre")
    p.set_defaults(func=run)


def region_from_args(args):
    base = DEFAULT_REGIONS[args.aircraft]
    vals = [base.h_min if args.h_min is None else args.h_min, base.h_max if args.h_max is None else args.h_max,
            base.v_min if args.v_min is None else args.v_min, base.v_max if args.v_max is None else args.v_max]
    return FlightRegion(*vals)


def _isa_block(region):
    H = np.linspace(region.h_min, region.h_max, 101)
    return {
        "standard": "US Standard Atmosphere 1976 (ISA), geometric altitude H in m",
        "formula": ("Hg = r0 H / (r0 + H); if Hg <= 11000: T = T0 + L Hg, p = p0 (T/T0)^(-g0/(L R)); "
                    "else T = T11, p = p11 exp(-g0 (Hg - 11000)/(R T11)) with T11 = T0 + 11000 L, "
                    "p11 = p0 (T11/T0)^(-g0/(L R)); rho = p/(R T)"),
        "constants": {"r0_m": isa.EARTH_RADIUS, "T0_K": isa.T0, "p0_Pa": isa.P0, "L_K_m": isa.LAPSE,
                      "g0_m_s2": isa.G0, "R_J_kgK": isa.R_AIR},
        "rho_table": {"H_m": H.tolist(), "rho_kg_m3": [isa.density(float(h)) for h in H]},
    }


def _mat(a):
    return np.asarray(a, dtype=float).tolist()


def axis_record(design, maps_summary=None, plots=None):
    """The JSON object of one axis (see module docstring)."""
    dsc, ss, ctrl = design.dsc, design.ss, design.controllers
    V = vertices(dsc.parameters)
    gs = ctrl["DSC"]
    region = design.region
    checks = [design.lpv.center] + [np.array(c) for c in region.corners()]
    rec = {
        "states": list(design.state_names), "state_units": list(STATE_UNITS[design.axis]),
        "inputs": list(design.input_names),
        "transformation": {"Tx_V_exponents": list(TX_EXPONENTS[design.axis]),
                           "Tu_V_exponents": list(TU_EXPONENTS[design.axis]),
                           "meaning": "T = diag(V^k); x = T_x x~, u = T_u u~"},
        "vertices": V.tolist(),
        "vertex_models": [{"theta": V[i].tolist(), "E": _mat(dsc.E[i]), "A": _mat(dsc.A[i]), "B": _mat(dsc.B[i])}
                          for i in range(len(V))],
        "gs_dsc": {"X": _mat(gs.X), "M": [_mat(M) for M in gs.M], "Q": _mat(gs.Q), "R": _mat(gs.R),
                   "cost_bound": gs.cost_bound, "solver": gs.solver, "status": gs.status,
                   "checks": gs.checks,
                   "gain_formula": "F(theta) = T_u(theta) M~(theta) E~(theta)^-T X^-1 T_x(theta)^-1"},
        "check_values": [{"theta": list(map(float, th)), "F": _mat(design.gain("DSC", th))} for th in checks],
        "gs_ss": {"X": _mat(ctrl["SS"].X), "M": [_mat(M) for M in ctrl["SS"].M],
                  "vertex_models": [{"theta": V[i].tolist(), "A": _mat(ss.A[i]), "B": _mat(ss.B[i])}
                                    for i in range(len(V))],
                  "cost_bound": ctrl["SS"].cost_bound, "checks": ctrl["SS"].checks,
                  "gain_formula": "F(theta) = M(theta) X^-1"},
        "fix_lqr": {"F": _mat(ctrl["LTI"]), "design_point_H_V": list(design.lti_point)},
    }
    if maps_summary is not None:
        rec["maps"] = maps_summary
        rec["plots"] = plots or []
    return rec


MAX_MAP_POINTS = 40_000
"""Most points of a nu-gap / margin map (``--grid`` 200): each point costs about 12 ms per axis (50 x 50 maps of
both axes take about a minute), so 200 x 200 is about 16 minutes."""
MAP_SECONDS_PER_POINT = 0.012


def run(args):
    """Build, synthesise, map and write; returns the artifact dict."""
    from design.polytopic.design import build_design
    from design.polytopic.maps import compute_maps, initial_responses, plot_maps, plot_responses, summarize_maps
    if args.grid != 0 and args.grid < 2:
        raise ValueError(f"grid: must be 0 (no maps) or at least 2, got {args.grid}")
    check_size("grid", args.grid ** 2, MAX_MAP_POINTS, "map points (grid x grid)",
               seconds_per_unit=MAP_SECONDS_PER_POINT * len(args.axes))
    region = region_from_args(args)
    model = None
    if args.aircraft == "faser":
        from design.flight.stability_derivatives import faser_model
        model = faser_model()
    start = time.perf_counter()
    axes, derivs, params = {}, None, None
    for axis in args.axes:
        design = build_design(args.aircraft, axis, region, solver=args.solver, model=model,
                              dsc_weights=args.dsc_weights)
        derivs, params = design.derivatives, design.dsc.parameters
        summary, plots = None, None
        if args.grid:
            maps = compute_maps(design, n=args.grid, progress=True)
            summary = summarize_maps(maps)
            plots = plot_maps(maps, args.plots_dir)
            plots.append(plot_responses(initial_responses(design), design, args.plots_dir))
        axes[axis] = axis_record(design, summary, plots)
        if model is not None:
            from design.polytopic.design import jacobian_nugaps
            axes[axis]["lpv_vs_nonlinear_jacobian"] = {
                "note": "nu-gap between the LPV system (derivatives frozen at the centre's trim, as in the paper) "
                        "and the trimmed complex-step Jacobian of the nonlinear FASER model",
                "points": jacobian_nugaps(design, model)}
        axes[axis]["gs_dsc"]["weights_act_on"] = (
            "transformed variables x~, u~ (as in the paper)" if args.dsc_weights == "transformed" else
            "original variables x, u at the region's centre: Q = T_x(c)^T (0.1 I) T_x(c), R = T_u(c)^T T_u(c)")
    artifact = {
        "format": FORMAT, "version": VERSION, "aircraft": args.aircraft,
        "created_by": "python -m design polytopic",
        "units": {"H": "m", "V": "m/s", "angles": "rad", "rates": "rad/s", "u": "m/s", "rho": "kg/m^3"},
        "region": region.as_dict(),
        "parameters": [{"name": p.name, "lower": p.lower, "upper": p.upper, "unit": p.unit,
                        "function": p.label, "f_lower": p.f(p.lower), "f_upper": p.f(p.upper)} for p in params],
        "weights": {
            "phi_lower": "(f_upper - f(theta)) / (f_upper - f_lower)", "phi_upper": "1 - phi_lower",
            "alpha_i": "product over parameters j of phi_upper_j if bit (g-1-j) of i is set, else phi_lower_j",
            "vertex_order": ["(H_min, V_min)", "(H_min, V_max)", "(H_max, V_min)", "(H_max, V_max)"],
            "isa": _isa_block(region)},
        "derivatives": derivs.as_dict(),
        "axes": axes,
    }
    elapsed = time.perf_counter() - start
    path = args.output
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as fh:
        json.dump(artifact, fh, indent=1, default=_json_default)
    for axis, rec in axes.items():
        line = f"{args.aircraft} {axis}: GS-dsc cost bound {rec['gs_dsc']['cost_bound']:.4g}"
        if "maps" in rec:
            m = rec["maps"]
            line += "; max nu-gap LTI {:.3g}, SS {:.3g}, DSC {:.3g}; min margin Fix-LQR {:.3g}, GS-ss {:.3g}, " \
                    "GS-dsc {:.3g}".format(m["LTI"]["max_nugap"], m["SS"]["max_nugap"], m["DSC"]["max_nugap"],
                                           m["LTI"]["min_margin_lpv"], m["SS"]["min_margin_lpv"],
                                           m["DSC"]["min_margin_lpv"])
        print(line)
    print(f"wrote {path}")
    return artifact


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
