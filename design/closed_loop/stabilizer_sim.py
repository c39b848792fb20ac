"""``python -m design fdi-sim --aircraft b747``: the FDI paper's own closed loop (Section 6, Figs. 4-7).

The 747 of :mod:`models.derivative_aero`, the H-infinity controller of
:mod:`design.control.hinf` with the paper's five measurements (gamma,
V-dot/g, theta, q, V) designed at 7000 m, 241 m/s (the data file's
``controller`` block), the affine LPV model of
:mod:`design.fdi.stabilizer_lpv` at the same point and its filter bank,
flown on the nonlinear plant and on the LPV model as a plant
(:class:`design.fdi.stabilizer_lpv.StabilizerLPVPlant`) through
:func:`design.closed_loop.experiment.run_fdi_experiment`.

Where the paper is silent (what a reader expects, said in README):
trim with the elevator held at the paper's trim elevator 0.0348 rad (the
stabiliser trims; with the elevator at zero an elevator loss of
effectiveness is invisible in steady flight), the gamma command a single
+0.05 rad climb from 25 to 100 s (the paper's "square wave starting at 25 s
and ending at 100 s"), the speed step +10 m/s at 30 s, an elevator loss of
effectiveness of 50 % on [150, 200) s and a thrust loss of effectiveness
of 40 % on [250, 300) s, 350 s at dt = 0.02 s.
"""
import json
import os

from design.closed_loop.experiment import run_fdi_experiment
from design.closed_loop.fdi_sim_cli import check_fdi_sim_args, report_fdi_summary, run_fdi_sim_command
from design.closed_loop.manoeuvres import manoeuvre
from design.closed_loop.simulation import ClosedLoopError
from models.faults import TimedFault


def b747_scenario(faults=True):
    """The 747 closed-loop scenario of the module docstring."""
    f = (TimedFault("elevator", "loss_of_effectiveness", 150.0, 200.0, 0.5),
         TimedFault("thrust", "loss_of_effectiveness", 250.0, 300.0, 0.4)) if faults else ()
    return manoeuvre("b747_paper", 350.0, 0.02, (25.0, 100.0, 0.05, 150.0), (30.0, 10.0), f, aircraft="b747")


def build_b747_artifacts(plant, decay_rate=0.5, progress=False):
    """(controller artifact, LPV model, model dict, filter bank dict) for a plant with a stabiliser."""
    from design.control.hinf import aircraft_controller_options, design_hinf_controller
    from design.fdi.affine_lpv import validate_model_dict
    from design.fdi.geometric import bank_to_dict, design_filter_bank
    from design.fdi.stabilizer_lpv import StabilizerFDIModel
    from design.flight.trim import trim
    opts = aircraft_controller_options(plant.data)
    ref = opts.get("reference", {"speed_m_s": 241.0, "altitude_m": 7000.0})
    held = opts.get("held")
    design = design_hinf_controller(plant.rigid_body, ref["speed_m_s"], ref["altitude_m"], opts.get("weights"),
                                    held=held, acceleration=bool(opts.get("acceleration")),
                                    step_duration=float(opts.get("check_duration_s", 60.0)))
    point = trim(plant.rigid_body, ref["speed_m_s"], ref["altitude_m"], held=held or {"elevator": 0.0})
    model = StabilizerFDIModel(plant.rigid_body, point)
    model_dict = model.to_dict(created_by="python -m design fdi-sim")
    am = validate_model_dict(model_dict)
    designs = design_filter_bank(am, decay_rate=decay_rate, normalize=True, reference_rho=model_dict["reference_rho"],
                                 progress=progress)
    bank = bank_to_dict(designs, am, {"decay_rate": decay_rate, "normalize": True,
                                      "reference_rho": model_dict["reference_rho"]})
    return design, model, model_dict, bank


def run_b747_fdi_sim(args, plant, write):
    """The experiment for ``plant`` (an AircraftPlant with a stabiliser); returns (summary, path)."""
    from design.common.json_files import read_json
    from design.fdi.stabilizer_lpv import StabilizerLPVPlant
    written = []
    design, model, model_dict, bank = build_b747_artifacts(plant, decay_rate=args.decay_rate,
                                                           progress=not args.quiet)
    ctrl = design["artifact"]
    if args.controller:
        ctrl = read_json(args.controller, ClosedLoopError, "controller")
    if args.filters:
        bank = read_json(args.filters, ClosedLoopError, "filters")
    written += [write("b747_hinf_controller.json", ctrl), write("b747_fdi_model.json", model_dict),
                write("b747_fdi_filters.json", bank)]
    lpv = None if args.no_lpv else StabilizerLPVPlant(model, plant)
    scen = b747_scenario()
    summary = run_fdi_experiment(ctrl, bank, plant, lpv, lambda V, a, th, h: model.rho([V, a, 0.0, th, h]), scen,
                                 factor=args.factor, loss=args.loss_floor, outdir=args.output_dir,
                                 progress=not args.quiet)
    summary["controller"] = {"steps_linear": design["steps"], "targets": {"gamma_settling_s": 15.0,
                                                                          "speed_settling_s": 45.0}}
    summary["artifacts"] = {"written": written}
    return summary, write(f"fdi_summary_{scen.name}.json", summary)


def add_fdi_sim_command(subparsers):
    """Add ``fdi-sim`` (:func:`design.closed_loop.fdi_sim_cli.add_fdi_sim_parser`), run by :func:`fdi_sim_command`."""
    from design.closed_loop.fdi_sim_cli import add_fdi_sim_parser
    add_fdi_sim_parser(subparsers).set_defaults(func=fdi_sim_command)


def fdi_sim_command(args):
    """``python -m design fdi-sim``: the 747 experiment for an aircraft with a stabiliser, else FASER's
    (:func:`design.closed_loop.fdi_sim_cli.run_fdi_sim_command`)."""
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    plant = AircraftPlant(load_aircraft(args.aircraft))
    if "stabilizer" not in plant.surfaces:
        return run_fdi_sim_command(args)
    check_fdi_sim_args(args)
    if args.model:
        raise ClosedLoopError("model: the 747's model is built from its data (--filters and --controller may be given)")
    out = args.output_dir
    os.makedirs(out, exist_ok=True)

    def write(name, obj):
        path = os.path.join(out, name)
        with open(path, "w") as fh:
            json.dump(obj, fh, indent=1)
        return path

    summary, path = run_b747_fdi_sim(args, plant, write)
    return report_fdi_summary(summary, path, out)
