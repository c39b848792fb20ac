"""The ``python -m design envelope-controller`` command: design the envelope tracking controller
(:mod:`design.control.envelope`), check it, write the ``envelope-controller`` artifact and its plots.

Checks (all recorded in the artifact's ``checks`` block):

* frozen-parameter closed-loop eigenvalues (interpolated gains, aircraft
  linearised at each point, actuator and engine lags) on a dense grid that
  includes the mid-cells of the design grid; any eigenvalue with real part
  above ``-MIN_DECAY`` fails the command;
* the nonlinear closed loop (:func:`simulate_envelope_loop`: the plant of
  :mod:`models.plant` at 100 Hz, the controller evaluated like the FMU) after
  a 0.05 rad flight-path-angle step and, separately, a 2 m/s speed step at
  each trim of ``STEP_SPEEDS`` x ``STEP_ALTITUDES`` (20 points): 2 % settling
  time, overshoot, peak cross-coupling. A step goes up unless the thrust at
  full throttle cannot hold the climb (gamma) or the new speed would leave
  the region (speed): then it goes down.
"""
import json
import math
import os
import sys
import time

import numpy as np

from design.control.envelope import (DEFAULT_ALTITUDES, DEFAULT_SPEEDS, MIN_DECAY, EnvelopeDesignError,
                                     design_envelope_controller, frozen_eigenvalues)
from design.control.envelope_schedule import EnvelopeController, EnvelopeSchedule

STEP_SPEEDS = (16.0, 20.0, 25.0, 30.0, 33.0)
STEP_ALTITUDES = (0.0, 1000.0, 2000.0, 3000.0)
GAMMA_STEP = 0.05
SPEED_STEP = 2.0


def initial_plant_state(plant, point):
    """Plant state (19,) at a TrimPoint (actuators at the trim deflections, engine at trim thrust)."""
    from models.plant import SURFACES
    from models.rigid_body import STATE_NAMES as RIGID
    values = {name: float(point.x[i]) for i, name in enumerate(RIGID)}
    values.update({s: float(point.u[1 + k]) for k, s in enumerate(SURFACES)})
    values["thrust"] = float(point.u[0])
    return plant.initial_state(values)


def simulate_envelope_loop(schedule, plant, point, references, t_final, dt=0.01):
    """Nonlinear closed loop: plant (RK4, one substep) and controller, Jacobi steps like the harness.

    Parameters
    ----------
    schedule : EnvelopeSchedule
    plant : models.plant.AircraftPlant
    point : TrimPoint, the initial trim
    references : callable t -> (gamma_ref rad, speed_ref m/s)
    t_final, dt : s

    Returns
    -------
    dict of ndarrays: ``t`` (n,), ``V``, ``gamma``, ``h``, ``alpha``, ``q``, ``theta``, ``throttle``,
    ``gamma_ref``, ``speed_ref``, ``thrust_cmd``, ``elevator_cmd`` (n,)
    """
    from models.plant import COMMAND_NAMES
    x = initial_plant_state(plant, point)
    hold = list(plant.hold_commands(x))
    iT, ie = COMMAND_NAMES.index("thrust_cmd"), COMMAND_NAMES.index("elevator_cmd")
    loop = EnvelopeController(schedule, hold[iT], hold[ie])
    n = int(round(t_final / dt)) + 1
    keys = ("V", "gamma", "h", "alpha", "q", "theta", "throttle")
    log = {k: np.empty(n) for k in keys + ("gamma_ref", "speed_ref", "thrust_cmd", "elevator_cmd")}
    t = np.arange(n) * dt
    for k in range(n):
        y = plant.outputs(x)
        g_ref, v_ref = references(t[k])
        m = {"gamma_ref": g_ref, "speed_ref": v_ref, **{s: y[s] for s in keys}}
        T_cmd, de_cmd = loop.output(m)
        for s in keys:
            log[s][k] = y[s]
        log["gamma_ref"][k], log["speed_ref"][k] = g_ref, v_ref
        log["thrust_cmd"][k], log["elevator_cmd"][k] = T_cmd, de_cmd
        if k == n - 1:
            break
        cmd = list(hold)
        cmd[iT], cmd[ie] = T_cmd, de_cmd
        loop.step(m, dt)
        x = plant.step_rk4(x, cmd, None, dt, 1)
    log["t"] = t
    return log


def settling_time(t, y, target, start, band):
    """Time after ``start`` (s) from which |y - target| <= band for good (0 if always inside)."""
    after = t >= start
    outside = np.flatnonzero(after & (np.abs(y - target) > band))
    return float(t[outside[-1]] - start + (t[1] - t[0])) if outside.size else 0.0


def step_table(rigid_body, schedule, speeds=STEP_SPEEDS, altitudes=STEP_ALTITUDES, t_step=2.0, t_final=60.0,
               dt=0.01, progress=None):
    """Nonlinear gamma and speed step responses at each (speed, altitude): list of dict rows."""
    from design.flight.trim import trim
    from models.plant import AircraftPlant
    plant = AircraftPlant(rigid_body.data)
    m, g = rigid_body.mass, 9.80665
    rows = []
    for h in altitudes:
        for V in speeds:
            point = trim(rigid_body, V, h, 0.0)
            climb_thrust = point.thrust + m * g * math.sin(GAMMA_STEP)
            g_step = GAMMA_STEP if climb_thrust < 0.95 * point.max_thrust else -GAMMA_STEP
            v_step = SPEED_STEP if V + SPEED_STEP <= schedule.region["speed_m_s"][1] else -SPEED_STEP
            row = {"speed_m_s": V, "altitude_m": h}
            for name, size in (("gamma", g_step), ("speed", v_step)):
                def refs(t, name=name, size=size):
                    on = size if t >= t_step else 0.0
                    return (on, V) if name == "gamma" else (0.0, V + on)
                r = simulate_envelope_loop(schedule, plant, point, refs, t_final, dt)
                own = r["gamma"] if name == "gamma" else r["V"] - V
                other = r["V"] - V if name == "gamma" else r["gamma"]
                band = 0.02 * abs(size)
                row[f"{name}_step"] = size
                row[f"{name}_settling_s"] = settling_time(r["t"], own, size, t_step, band)
                row[f"{name}_overshoot"] = float(max(0.0, np.max((own - size) * np.sign(size)) / abs(size)))
                row[f"{name}_final_error"] = float(own[-1] - size)
                row[f"{name}_peak_cross"] = float(np.max(np.abs(other)))
                row[f"{name}_response"] = r
            rows.append(row)
            if progress is not None:
                progress.update()
    return rows


def plot_envelope_checks(frozen, rows, outdir):
    """Frozen-eigenvalue map, settling-time maps and step responses (PNG under outdir). Returns paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(outdir, exist_ok=True)
    paths = []
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    V, H = frozen["speed_m_s"], frozen["altitude_m"]
    for a, key, label in ((ax[0], "max_real", "largest real part of the closed-loop eigenvalues (1/s)"),
                          (ax[1], "min_damping", "smallest damping ratio")):
        im = a.pcolormesh(V, H, frozen[key].T, shading="nearest")
        fig.colorbar(im, ax=a)
        a.set_xlabel("airspeed (m/s)")
        a.set_ylabel("altitude (m)")
        a.set_title(label, fontsize=9)
    fig.suptitle(f"frozen-parameter closed loop, {V.size} x {H.size} grid, interpolated gains, actuator lags")
    fig.tight_layout()
    paths.append(os.path.join(outdir, "frozen_eigenvalues.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    speeds = sorted({r["speed_m_s"] for r in rows})
    alts = sorted({r["altitude_m"] for r in rows})
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for a, name, unit in ((ax[0], "gamma", "0.05 rad flight-path-angle step"), (ax[1], "speed", "2 m/s speed step")):
        Z = np.array([[next(r[f"{name}_settling_s"] for r in rows if r["speed_m_s"] == v and r["altitude_m"] == h)
                       for v in speeds] for h in alts])
        im = a.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
        a.set_xticks(range(len(speeds)), [f"{v:g}" for v in speeds])
        a.set_yticks(range(len(alts)), [f"{h:g}" for h in alts])
        for i in range(len(alts)):
            for j in range(len(speeds)):
                a.text(j, i, f"{Z[i, j]:.1f}", ha="center", va="center", color="w", fontsize=9)
        fig.colorbar(im, ax=a)
        a.set_xlabel("airspeed (m/s)")
        a.set_ylabel("altitude (m)")
        a.set_title(f"2 % settling time (s) after a {unit}, nonlinear loop", fontsize=9)
    fig.tight_layout()
    paths.append(os.path.join(outdir, "step_settling.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for r in rows:
        lab = f"{r['speed_m_s']:g} m/s, {r['altitude_m']:g} m"
        g = r["gamma_response"]
        s = r["speed_response"]
        ax[0, 0].plot(g["t"], g["gamma"] / r["gamma_step"], lw=0.8, label=lab)
        ax[1, 0].plot(g["t"], g["thrust_cmd"] - g["thrust_cmd"][0], lw=0.8)
        ax[0, 1].plot(s["t"], (s["V"] - r["speed_m_s"]) / r["speed_step"], lw=0.8)
        ax[1, 1].plot(s["t"], s["thrust_cmd"] - s["thrust_cmd"][0], lw=0.8)
    ax[0, 0].set_ylabel("gamma / step")
    ax[0, 1].set_ylabel("(V - V_trim) / step")
    ax[1, 0].set_ylabel("thrust command change (N)")
    ax[1, 1].set_ylabel("thrust command change (N)")
    for a in ax[1]:
        a.set_xlabel("time (s)")
    for a in ax.flat:
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=6, ncol=2)
    ax[0, 0].set_title("flight-path-angle step (normalised)", fontsize=9)
    ax[0, 1].set_title("speed step (normalised)", fontsize=9)
    fig.tight_layout()
    paths.append(os.path.join(outdir, "step_responses.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _grid(text):
    import argparse
    try:
        a, b = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"check-grid: expected NVxNH (e.g. 33x13), got {text!r}") from None
    if a < 2 or b < 2 or a * b > 20000:
        raise argparse.ArgumentTypeError(f"check-grid: needs 2..20000 points with NV, NH >= 2, got {text!r}")
    return a, b


def add_envelope_parser(subparsers):
    p = subparsers.add_parser("envelope-controller",
                              help="envelope-wide gamma/speed tracking controller (LQI gains on a V x h grid) -> JSON")
    p.add_argument("--aircraft", default="faser", help="aircraft name or data JSON path (default faser)")
    from design.common.output_paths import output_dir, output_file
    p.add_argument("-o", "--output", type=output_file,
                   default=os.path.join("build", "design", "envelope_controller.json"),
                   help="artifact path (default build/design/envelope_controller.json)")
    p.add_argument("--check-grid", type=_grid, default=(4 * (len(DEFAULT_SPEEDS) - 1) + 1,
                                                         4 * (len(DEFAULT_ALTITUDES) - 1) + 1),
                   help="dense frozen-eigenvalue grid NVxNH over the region (default: every quarter design cell)")
    p.add_argument("--no-steps", action="store_true", help="skip the nonlinear step table (20 trims, ~30 s)")
    p.add_argument("--plot-dir", type=output_dir, default=os.path.join("build", "plots", "envelope"),
                   help="plot folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    p.set_defaults(func=run_envelope_command)
    return p


def run_envelope_command(args):
    from design.common.progress import ProgressBar
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    try:
        rb = RigidBodyModel(load_aircraft(args.aircraft))
    except ValueError as err:
        raise EnvelopeDesignError(f"aircraft: {str(err).splitlines()[0]}") from None
    stream = None if args.quiet else sys.stderr
    nV, nh = len(DEFAULT_SPEEDS), len(DEFAULT_ALTITUDES)
    t0 = time.perf_counter()
    with ProgressBar(nV * nh, "envelope controller: LQI designs", stream=stream) as bar:
        art = design_envelope_controller(rb, progress=bar)
    design_time = time.perf_counter() - t0      # printed, not stored: the artifact is reproducible
    sched = EnvelopeSchedule(art)
    (v0, v1), (h0, h1) = art["region"]["speed_m_s"], art["region"]["altitude_m"]
    cv, ch = args.check_grid
    with ProgressBar(cv * ch, "frozen eigenvalues", stream=stream) as bar:
        fr = frozen_eigenvalues(rb, art, np.linspace(v0, v1, cv), np.linspace(h0, h1, ch), progress=bar)
    worst = float(fr["max_real"].max())
    if not worst < -MIN_DECAY:
        i, j = np.unravel_index(np.argmax(fr["max_real"]), fr["max_real"].shape)
        raise EnvelopeDesignError(f"frozen closed loop: eigenvalue real part {worst:.4g} 1/s at "
                                  f"{fr['speed_m_s'][i]:g} m/s, {fr['altitude_m'][j]:g} m (needs < -{MIN_DECAY})")
    art["checks"]["frozen_grid"] = {"speeds": cv, "altitudes": ch, "max_real_eigenvalue": worst,
                                    "min_damping": float(fr["min_damping"].min())}
    rows = []
    if not args.no_steps:
        with ProgressBar(len(STEP_SPEEDS) * len(STEP_ALTITUDES), "nonlinear step table", stream=stream) as bar:
            rows = step_table(rb, sched, progress=bar)
        art["checks"]["step_table"] = [{k: v for k, v in r.items() if not k.endswith("_response")} for r in rows]
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    with open(args.output, "w") as fh:
        json.dump(art, fh, indent=1)
    plots = plot_envelope_checks(fr, rows, args.plot_dir) if rows else []
    if not args.quiet:
        print(f"envelope controller: {nV} x {nh} LQI designs in {design_time:.2f} s; frozen closed loop on "
              f"{cv} x {ch} points: max Re(eig) {worst:.4f} 1/s, min damping {fr['min_damping'].min():.3f}")
        if rows:
            print(f"{'V m/s':>6s} {'h m':>6s} {'gamma step':>10s} {'settle s':>8s} {'ovs %':>6s} "
                  f"{'V step':>7s} {'settle s':>8s} {'ovs %':>6s}")
            for r in rows:
                print(f"{r['speed_m_s']:6g} {r['altitude_m']:6g} {r['gamma_step']:10.3f} {r['gamma_settling_s']:8.2f} "
                      f"{100 * r['gamma_overshoot']:6.1f} {r['speed_step']:7.1f} {r['speed_settling_s']:8.2f} "
                      f"{100 * r['speed_overshoot']:6.1f}")
        print(f"wrote {args.output}" + (f" and {', '.join(plots)}" if plots else ""))
    return 0
