"""``python -m design fdi-model`` for an aircraft with a trimming stabiliser (the 747 of the FDI paper).

Trims at the reference point (stabiliser trims, elevator 0), builds
:class:`design.fdi.stabilizer_lpv.StabilizerFDIModel`, measures it against
the nonlinear equations, computes the paper's Table 1 quantities over the
envelope beside the printed ones, and with ``--plot-dir`` flies the paper's
Fig. 1 (elevator pulse, 9000 m, 241 m/s) on the nonlinear plant and the LPV
model. Writes the affine LPV model file (with ``table1`` and ``pulse_check``).
"""
import json
import math
import os

from design.fdi.stabilizer_lpv import (N_PARAMETERS, PAPER_ENVELOPE, PARAMETERS, PARAMETER_UNITS, STATES,
                                       StabilizerFDIModel, approximation_report, paper_table1_ranges,
                                       plot_pulse_comparison, pulse_comparison)
from design.flight.trim import trim

FIG1 = {"speed_m_s": 241.0, "altitude_m": 9000.0, "amplitude_rad": -math.radians(6.0), "start_s": 1.0,
        "duration_s": 4.0, "t_final_s": 100.0}


def _envelope(args):
    env = dict(PAPER_ENVELOPE)
    for key, given in (("speed_m_s", args.speed_range), ("alpha_rad", args.alpha_range),
                       ("altitude_m", args.altitude_range), ("gamma_rad", args.gamma_range)):
        if given is not None:
            lo, hi = given
            if not lo < hi:
                raise ValueError(f"{key.split('_')[0]}-range: must be LOW HIGH with LOW < HIGH, got {lo:g} {hi:g}")
            env[key] = (float(lo), float(hi))
    return env


def run_stabilizer_fdi_model(args, plant):
    """Body of the command for ``plant`` (an AircraftPlant with a stabiliser); prints a summary."""
    speed = 241.0 if args.speed is None else args.speed
    altitude = 7000.0 if args.altitude is None else args.altitude
    env = _envelope(args)
    ref = trim(plant.rigid_body, speed, altitude, held={"elevator": 0.0})
    model = StabilizerFDIModel(plant.rigid_body, ref)
    d = model.to_dict(env, created_by="python -m design fdi-model")
    d["approximation"] = approximation_report(model, n_samples=max(1, args.samples), envelope=env)
    d["table1"] = paper_table1_ranges(model, env)
    files = []
    if args.plot_dir:
        fig_ref = trim(plant.rigid_body, FIG1["speed_m_s"], FIG1["altitude_m"], held={"elevator": 0.0})
        fig_model = StabilizerFDIModel(plant.rigid_body, fig_ref)
        pulse = pulse_comparison(fig_model, plant, amplitude=FIG1["amplitude_rad"], start=FIG1["start_s"],
                                 duration=FIG1["duration_s"], t_final=FIG1["t_final_s"])
        d["pulse_check"] = dict(FIG1, states=list(STATES), max_abs_error=pulse["max_abs_error"],
                                rms_error=pulse["rms_error"])
        files = plot_pulse_comparison(pulse, args.plot_dir)
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, "w") as fh:
        json.dump(d, fh, indent=1)
    print(f"FDI model of {plant.data.name} at {speed:g} m/s, {altitude:g} m (stabiliser {ref.stabilizer:.5f} rad, "
          f"thrust {ref.thrust:.1f} N): inputs elevator, stabilizer, thrust, fictitious; {N_PARAMETERS} parameters")
    for p, unit in zip(d["parameters"], PARAMETER_UNITS):
        print(f"  {p['name']:22s} [{p['min']: .5g}, {p['max']: .5g}] {unit}")
    print("Table 1 of the paper, computed from this model over the envelope (printed values in brackets):")
    for row in d["table1"]:
        print(f"  {row['name']:16s} {row['min']: .5g} .. {row['max']: .5g} {row['unit']}   "
              f"[{row['paper_min']:.5g} .. {row['paper_max']:.5g}]")
    err = d["approximation"]["derivative_max_abs_error"]
    print(f"max |f_LPV - f_nonlinear| over {d['approximation']['n_samples']} random states: "
          + ", ".join(f"{s} {e:.3g}" for s, e in zip(STATES, err)))
    if "pulse_check" in d:
        pc = d["pulse_check"]
        print("Fig. 1 elevator pulse, max / RMS |LPV - nonlinear|: "
              + ", ".join(f"{s} {a:.3g} / {r:.3g}" for s, a, r in zip(STATES, pc["max_abs_error"], pc["rms_error"])))
    print(f"wrote {args.output}" + (f" and {len(files)} plots in {args.plot_dir}" if files else ""))

