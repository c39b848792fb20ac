"""Command line of the design package: ``python -m design <command> ...``.

Commands
--------
trim        trim one flight condition; ``--json`` prints one JSON object
linearize   trim and linearise one flight condition; ``--json`` prints one JSON object
locus       trim locus + Jacobian LPV set over a speed x altitude grid -> JSON artifact
demo        the main job: locus over the paper's envelope, mode table, plots under build/
stability   extended local stability (Shin, Definition 2) over a V x alpha grid -> JSON (+ plot)
fdi         geometric LPV FDI filter bank from an affine LPV model file -> JSON
fdi-model   affine LPV longitudinal model of the aircraft for FDI -> affine LPV model file (JSON)
fdi-lon-bank  longitudinal scheduled projection FDI bank with air data (any aircraft) -> JSON
hinf        LTI H-infinity flight-path-angle / airspeed controller -> lti-controller JSON
envelope-controller  gamma / airspeed tracking over the whole envelope (LQI gains on a V x h grid) -> JSON
fdi-sim     closed-loop FDI experiment (controller + filter bank on the nonlinear and LPV plants)
polytopic   Fujimori descriptor polytopic model + GS-dsc gains -> JSON (+ nu-gap/margin maps, plots)
qlpv        quasi-LPV model of the longitudinal motion over (V, alpha) (Shin) -> JSON (+ plots)
report      static HTML report: every checkable claim of the three papers beside the project's result

All inputs and outputs are SI (m/s, m, rad, N). Bad input exits with status 2
and one line on stderr naming the problem.
"""
import argparse
import importlib
import json
import os
import sys

import numpy as np

BUILD_DIR = "build"


def _model(args):
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    return RigidBodyModel(load_aircraft(args.aircraft, inertia_set=args.inertia_set))


def _finite(name):
    """argparse type: a finite float, its error prefixed with ``name``."""
    from design.common.cli_types import finite_number

    def parse(text):
        try:
            return finite_number(text)
        except argparse.ArgumentTypeError as err:
            raise argparse.ArgumentTypeError(f"{name}: {err}") from None
    return parse


def _add_condition(p):
    p.add_argument("--aircraft", default="faser", help="aircraft name or data JSON path (default faser)")
    p.add_argument("--inertia-set", default=None, help="inertia set of the data file (default: the file's choice)")
    p.add_argument("--speed", type=_finite("speed"), required=True, help="airspeed, m/s")
    p.add_argument("--altitude", type=_finite("altitude"), default=0.0, help="altitude, m (default 0)")
    p.add_argument("--gamma", type=_finite("gamma"), default=0.0, help="flight-path angle, rad (default 0)")
    p.add_argument("--thrust-limit", choices=("propulsion", "none"), default="propulsion",
                   help="propulsion: thrust within what the propeller gives (default); none: free input as in the paper")
    p.add_argument("--elevator", type=_finite("elevator"), default=None,
                   help="rad: hold the elevator here and trim with the aircraft's trim surface "
                        "(aircraft that trim with a stabiliser, e.g. b747; default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _trim_point(args, model):
    from design.flight.trim import trim
    held = None
    if args.elevator is not None:
        if model.data.trim_surface == "elevator":
            raise ValueError(f"elevator: {model.data.name} trims with its elevator; --elevator applies to "
                             "aircraft with another trim surface (b747)")
        held = {"elevator": args.elevator}
    return trim(model, args.speed, args.altitude, args.gamma, thrust_limit=args.thrust_limit, held=held)


def cmd_trim(args):
    point = _trim_point(args, _model(args))
    if args.json:
        print(json.dumps(point.as_dict()))
    else:
        d = point.as_dict()
        stab = f", stabilizer {d['stabilizer_deg']:.3f} deg" if "stabilizer_rad" in d else ""
        print(f"trim at {args.speed:g} m/s, {args.altitude:g} m, gamma {args.gamma:g} rad: "
              f"alpha {d['alpha_deg']:.3f} deg, elevator {d['elevator_deg']:.3f} deg{stab}, thrust {d['thrust_N']:.3f} N "
              f"(throttle {d['throttle']}), residual {d['residual_norm']:.2e}")


def cmd_linearize(args):
    from design.flight.linearize import linearization_record
    model = _model(args)
    point = _trim_point(args, model)
    record = linearization_record(model, point)
    record["trim"] = point.as_dict()
    if args.json:
        print(json.dumps(record))
    else:
        np.set_printoptions(precision=4, suppress=True, linewidth=150)
        print("A_lon (V, alpha, q, theta):\n", np.array(record["A_lon"]))
        print(f"B_lon ({', '.join(record['lon_inputs'])}):\n", np.array(record["B_lon"]))
        print("A_lat (beta, p, r, phi):\n", np.array(record["A_lat"]))


def _run_locus(args):
    from design.flight.locus import locus_artifact, trim_locus
    check_locus_size(args)
    model = _model(args)
    speeds = np.linspace(args.speed_min, args.speed_max, args.n_speeds)
    points = trim_locus(model, speeds, args.altitudes, args.gamma, thrust_limit="none")
    return model, speeds, locus_artifact(model, points, speeds, args.altitudes, args.gamma, "none")


def _write_json(path, obj):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as fh:
        json.dump(obj, fh, indent=1)


def cmd_locus(args):
    from design.flight.locus import summarize_locus
    _, _, artifact = _run_locus(args)
    _write_json(args.output, artifact)
    print(json.dumps(summarize_locus(artifact["points"])))
    print(f"wrote {args.output}")


def cmd_demo(args):
    from design.flight.locus import summarize_locus
    from design.flight.modes import format_mode_table, mode_table_rows
    from design.flight.plots import plot_aero_coefficients, plot_root_loci, plot_trim_locus
    model, speeds, artifact = _run_locus(args)
    out = args.output_dir
    _write_json(os.path.join(out, "design", f"{model.data.name}_locus.json"), artifact)
    points = artifact["points"]
    print(format_mode_table(mode_table_rows(p for p in points if p["altitude_m"] == args.altitudes[0])))
    s = summarize_locus(points)
    print(f"\nlocus: {s['n_points']} points, max trim residual {s['max_residual_norm']:.2e}, "
          f"alpha {s['alpha_deg_first']:.2f} deg at {speeds[0]:.2f} m/s -> {s['alpha_deg_last']:.2f} deg at "
          f"{speeds[-1]:.2f} m/s, max |elevator| {s['max_abs_elevator_deg']:.2f} deg, "
          f"{s['points_beyond_full_throttle']} points need more thrust than full throttle gives")
    plots = os.path.join(out, "plots")
    files = plot_aero_coefficients(model.aero, plots) + plot_trim_locus(points, plots) + plot_root_loci(points, plots)
    print(f"wrote {os.path.join(out, 'design', model.data.name + '_locus.json')} and {len(files)} plots in {plots}")
    from design.flight.extended_stability import demo_extended_stability
    _, stab_files, line = demo_extended_stability(model, out, altitude=args.altitudes[0])
    print(line)


def _grid_spec(text):
    """'10x10' -> (n speeds, n alphas)."""
    parts = text.lower().split("x")
    try:
        nv, na = (int(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"grid: expected NxM (speeds x alphas), got {text!r}") from None
    if nv < 1 or na < 1:
        raise argparse.ArgumentTypeError(f"grid: both sizes must be at least 1, got {text!r}")
    return nv, na


MAX_STABILITY_POINTS = 2500
"""Most grid points of ``stability`` (50 x 50): each is a nonlinear simulation, about 0.2 s with the early stop
over the default 300 s horizon (up to several seconds without it)."""
STABILITY_SECONDS_PER_POINT = 0.2
MAX_STABILITY_HORIZON_S = 10_000.0
MAX_EQUILIBRIA = 500
MAX_LOCUS_POINTS = 10_000
"""Most trim points of ``locus`` and ``demo`` (speeds x altitudes); each trim with its linearisation and modes
costs about 20 ms."""
LOCUS_SECONDS_PER_POINT = 0.02


def check_stability_size(args):
    """The stability command's size guards (before any work)."""
    from design.common.cost_limits import check_size
    nv, na = args.grid
    horizon = args.t_final / 300.0
    check_size("grid", nv * na, MAX_STABILITY_POINTS, "grid points",
               seconds_per_unit=STABILITY_SECONDS_PER_POINT * max(horizon, 1.0))
    check_size("n-equilibria", args.n_equilibria, MAX_EQUILIBRIA, "equilibria")
    if not 0.0 < args.t_final <= MAX_STABILITY_HORIZON_S:
        raise ValueError(f"t-final: must be in (0, {MAX_STABILITY_HORIZON_S:g}] s, got {args.t_final:g} "
                         f"(each grid point is simulated over it)")


def check_locus_size(args):
    from design.common.cost_limits import check_size
    check_size("n-speeds", args.n_speeds * len(args.altitudes), MAX_LOCUS_POINTS, "trim points (speeds x altitudes)",
               seconds_per_unit=LOCUS_SECONDS_PER_POINT)


def cmd_stability(args):
    from design.flight.extended_stability import extended_stability, summarize_stability, write_stability_outputs
    check_stability_size(args)
    result = extended_stability(
        _model(args), altitude=args.altitude, grid=args.grid, n_equilibria=args.n_equilibria,
        epsilon=args.epsilon, t_final=args.t_final, settle_time=args.settle_time,
        early_stop=not args.no_early_stop, method=args.method)
    result["created_by"] = "python -m design stability"
    files = write_stability_outputs(result, args.output, args.plot_dir)
    print(summarize_stability(result))
    print("wrote " + " and ".join(files))


def _add_grid(p):
    from design.flight.locus import PAPER_SPEED_RANGE
    p.add_argument("--aircraft", default="faser")
    p.add_argument("--inertia-set", default=None)
    p.add_argument("--speed-min", type=_finite("speed-min"), default=PAPER_SPEED_RANGE[0], help="m/s")
    p.add_argument("--speed-max", type=_finite("speed-max"), default=PAPER_SPEED_RANGE[1], help="m/s")
    p.add_argument("--n-speeds", type=int, default=30)
    p.add_argument("--altitudes", type=_finite("altitudes"), nargs="+", default=[0.0], help="m")
    p.add_argument("--gamma", type=_finite("gamma"), default=0.0, help="rad")


#: The commands defined in their own modules: name -> (module, function adding its subparser to ``sub``).
COMMAND_MODULES = {
    "fdi": ("design.fdi.cli", "add_fdi_parser"),                               # fdi MODEL.json -o FILTERS.json
    "fdi-model": ("design.fdi.model_cli", "add_fdi_model_parser"),             # fdi-model --aircraft faser -o MODEL.json
    "fdi-full-model": ("design.fdi.full_model", "add_fdi_full_model_parser"),
    "fdi-full-bank": ("design.fdi.full_bank", "add_fdi_full_bank_parser"),     # fdi-full-bank MODEL.json -o BANK.json
    "fdi-lon-bank": ("design.fdi.longitudinal_projection", "add_fdi_lon_bank_parser"),
    "fdi-wind": ("design.fdi.wind_decoupling", "add_fdi_wind_parser"),         # fdi-wind --aircraft faser [-o REPORT]
    "hinf": ("design.closed_loop.hinf_command", "add_hinf_parser"),            # hinf --aircraft faser -o CONTROLLER.json
    "envelope-controller": ("design.closed_loop.envelope_command", "add_envelope_parser"),
    "lateral": ("design.control.lateral", "add_lateral_parser"),               # lateral --aircraft faser -o LATERAL.json
    "fdi-sim": ("design.closed_loop.stabilizer_sim", "add_fdi_sim_command"),   # closed-loop FDI experiment (both aircraft)
    "polytopic": ("design.polytopic.cli", "add_polytopic_parser"),             # polytopic -o FILE.json
    "qlpv": ("design.qlpv.methods", "add_qlpv_parser"),                        # qlpv --method shin --grid 20x20 -o FILE
    "report": ("design.report.cli", "add_report_parser"),                      # report -o build/report
}


def build_parser(argv=None):
    """The parser of every command; ``argv`` (the command line) naming one of :data:`COMMAND_MODULES`: that
    command's only (its module alone is imported: a design step starts in about half the time)."""
    from design.common.cli_types import OneLineErrorParser
    from design.common.output_paths import output_dir, output_file
    parser = OneLineErrorParser(prog="python -m design", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("trim", help="trim one flight condition")
    _add_condition(p)
    p.set_defaults(func=cmd_trim)
    p = sub.add_parser("linearize", help="trim and linearise one flight condition")
    _add_condition(p)
    p.set_defaults(func=cmd_linearize)
    p = sub.add_parser("locus", help="trim locus and Jacobian LPV set -> JSON")
    _add_grid(p)
    p.add_argument("-o", "--output", type=output_file, required=True, help="artifact path (JSON)")
    p.set_defaults(func=cmd_locus)
    p = sub.add_parser("demo", help="main job: locus, mode table, plots under build/")
    _add_grid(p)
    p.add_argument("--output-dir", type=output_dir, default=BUILD_DIR,
                   help=f"folder of design/ and plots/ (default {BUILD_DIR})")
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("stability", help="extended local stability (Shin, Definition 2) -> JSON (+ plot)")
    p.add_argument("--aircraft", default="faser")
    p.add_argument("--inertia-set", default=None)
    p.add_argument("--grid", type=_grid_spec, default=(10, 10), help="speeds x alphas, default 10x10")
    p.add_argument("--altitude", type=_finite("altitude"), default=0.0, help="m (default 0)")
    p.add_argument("--n-equilibria", type=int, default=16, help="trims along the locus (default 16)")
    p.add_argument("--epsilon", type=_finite("epsilon"), default=0.01, help="Eq. 5 bound on the weighted error")
    p.add_argument("--t-final", type=_finite("t-final"), default=300.0, help="horizon, s (default 300)")
    p.add_argument("--settle-time", type=_finite("settle-time"), default=200.0, help="T of Eq. 5, s (default 200)")
    p.add_argument("--method", choices=("LSODA", "RK45", "DOP853", "Radau", "BDF"), default="LSODA")
    p.add_argument("--no-early-stop", action="store_true", help="integrate every point to t_final")
    p.add_argument("-o", "--output", type=output_file, required=True, help="result path (JSON)")
    p.add_argument("--plot-dir", type=output_dir, default=None, help="write extended_stability.png here")
    p.set_defaults(func=cmd_stability)
    only = argv[0] if argv and argv[0] in COMMAND_MODULES else None
    for name, (module, adder) in COMMAND_MODULES.items():
        if only is None or name == only:          # one command asked for: import its module only (startup time)
            getattr(importlib.import_module(module), adder)(sub)
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if getattr(args, "n_speeds", 2) < 2:
        parser.exit(2, "python -m design: n-speeds: must be at least 2\n")
    try:
        args.func(args)
    except ValueError as err:   # TrimError, DataFileError, AtmosphereRangeError, ...
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        sys.stderr.write(f"python -m design {args.command}: {msg}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
