"""The ``python -m design fdi MODEL.json -o FILTERS.json`` command: design the
filter bank (:mod:`design.fdi.geometric`), print its checks, write the bank file
and, on request, its plots (:mod:`design.fdi.plots`).
"""
import sys
import time

from design.fdi.affine_lpv import load_model
from design.common.output_paths import output_dir, output_file
from design.fdi.geometric import bank_to_dict, design_filter_bank
from design.fdi.plots import plot_filter_bank


def add_fdi_parser(subparsers):
    """Register ``python -m design fdi MODEL.json -o FILTERS.json`` on an argparse subparsers object."""
    p = subparsers.add_parser("fdi", help="geometric LPV FDI filter bank from an affine LPV model file",
                              description="Design one residual generator per fault, each blind to all other "
                                          "faults (geometric LPV FDI, Szaszi et al.), from an affine LPV model "
                                          "file; writes the filter bank JSON.")
    p.add_argument("model", help="affine LPV model file (JSON)")
    p.add_argument("-o", "--output", type=output_file, required=True, help="filter bank file to write (JSON)")
    p.add_argument("--decay-rate", type=float, default=0.0,
                   help="guaranteed decay rate of every filter, 1/s in the model's time unit (default 0: only "
                        "stable, which can leave very slow filters; the summary prints the slowest time constant)")
    p.add_argument("--no-normalize", action="store_true",
                   help="keep the raw residuals (default: unit steady-state gain to the own fault at the reference rho)")
    p.add_argument("--reference-rho", type=float, nargs="+", default=None,
                   help="parameter values for the normalisation (default: the model's reference_rho, "
                        "else the centre of the box)")
    p.add_argument("--solver", default=None, help="cvxpy SDP solver (default CLARABEL, then SCS)")
    p.add_argument("--plot-dir", type=output_dir, default=None,
                   help="write fdi_filter_bank.png (eigenvalues and DC gains along each parameter) here")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no LMI size and time lines")
    p.set_defaults(func=run_fdi_command)
    return p


def run_fdi_command(args):
    """Body of ``python -m design fdi``: raises ValueError subclasses with one-line messages."""
    import json
    import os
    model = load_model(args.model)
    options = {"decay_rate": args.decay_rate, "normalize": not args.no_normalize,
               "reference_rho": args.reference_rho, "solver": args.solver}
    t0 = time.perf_counter()
    designs = design_filter_bank(model, args.decay_rate, not args.no_normalize, args.reference_rho,
                                 args.solver, progress=not args.quiet, log=None if args.quiet else sys.stdout)
    elapsed = time.perf_counter() - t0
    bank = bank_to_dict(designs, model, options)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, "w") as fh:
        json.dump(bank, fh, indent=1)
    for d in designs:
        gain = d.dc_gain.get("over_box")
        gtxt = (f", DC gain to own fault {gain['min'][0]:.4g}..{gain['max'][0]:.4g} over the box"
                if gain and len(gain["min"]) == 1 else "")
        print(f"filter '{d.fault}': order {d.order}, {d.output_map.shape[0]} residual(s), blind to "
              f"{', '.join(d.insensitive_to) or '(nothing)'}; max Re eig N(rho) {d.checks['max_real_eig_N']:.4g}"
              f" (slowest time constant {-1.0 / d.checks['max_real_eig_N']:.3g}) on {d.checks['n_check_points']}"
              f" points, max vertex LMI eig {d.checks['max_vertex_lmi_eig']:.3g}{gtxt}")
    print(f"wrote {args.output} ({len(designs)} filters, {2 ** model.n_parameters} vertices, {elapsed:.2f} s)")
    if args.plot_dir:
        print(f"wrote {', '.join(plot_filter_bank(designs, model, args.plot_dir))}")
