"""Co-simulation benchmark: real-time factor through the FMUs and against python-control's nlsys loop.

    PYTHONPATH=. .venv/bin/python benchmarks/cosim.py [--scenario harness/scenarios/default.toml]
                                                      [--stop-time 120] [--fmus build/fmus] [--repeat 5]

Prints, for the scenario (default: the library's default fault scenario at 100 Hz):

* the harness run through the FMUs (best of ``--repeat`` runs): wall time
  and processor time of the stepping loop, the real-time factors they give,
  and the cost per communication step of each FMU instance (its doStep plus
  the get/set calls the master makes on it, and the master's own work for
  it); the processor-time figure is the one to compare across machines
  that are busy with other work, the wall-clock one is what a user waits;
* the same closed loop (aircraft, H-infinity controller, FDI filter bank,
  the scenario's faults and references, same 0.01 s step) built from
  python-control ``nlsys`` discrete-time blocks joined by
  ``control.interconnect`` and simulated with ``input_output_response``;
  the largest difference between the two runs' airspeed and residuals;
* the plant's own cost per step (``AircraftPlant.step_rk4`` and
  ``outputs`` called directly), i.e. what any host pays before FMI.

Target (issue 5): >= 50x real time at 100 Hz through the FMUs, and faster
than the python-control loop.
"""
import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def harness_run(scenario, fmu_dir, repeat=1):
    """(summary of the fastest of ``repeat`` runs, its columns, its data)."""
    from harness.report import read_timeseries
    from harness.run import run_scenario
    best = None
    for _ in range(repeat):
        out = tempfile.mkdtemp(prefix="bench_cosim_")
        summary = run_scenario(scenario, out, fmu_dir=fmu_dir, progress=False)
        if best is None or summary["wall_time_s"] < best[0]["wall_time_s"]:
            best = (summary, out)
    summary, out = best
    columns, data = read_timeseries(os.path.join(out, "timeseries.csv"))
    return summary, columns, data


def python_control_loop(scenario):
    """The same loop from python-control nlsys blocks (dt = step); returns (wall s, t, V, residuals)."""
    import control
    from design.closed_loop.simulation import FILTER_INPUT_SIGNALS, _ZOHFilterBank, load_bank
    from design.fdi.model import SchedulingFunction
    from design.control.hinf import load_controller
    from harness.run import reference_function, trim_scenario
    from models.plant import COMMAND_NAMES, OUTPUT_NAMES, STATE_NAMES
    art = os.path.join(REPO, "build", "design")
    plant, _, initial, hold, trim_out = trim_scenario(scenario)
    ctrl = load_controller(os.path.join(art, "hinf_controller.json"))
    bank_dict = json.load(open(os.path.join(art, "fdi_filters.json")))
    bank = load_bank(bank_dict)
    zoh = _ZOHFilterBank(bank)
    sched = SchedulingFunction.from_block(json.load(open(os.path.join(art, "fdi_model.json")))["scheduling"])
    faults = scenario and __import__("models.faults", fromlist=["FaultSchedule"]).FaultSchedule(
        [f.timed_fault() for f in scenario.faults])
    h = scenario.step_size
    refs = reference_function(scenario, trim_out)

    def plant_upd(t, x, u, params):
        cmd = np.array([u[0], u[1]] + [hold[n] for n in COMMAND_NAMES[2:]])
        return plant.step_rk4(x, cmd, faults.at(t), h, scenario.substeps)

    def plant_out(t, x, u, params):
        y = plant.outputs(x, faults.at(t))
        return np.array([y[n] for n in OUTPUT_NAMES])

    ix = {n: i for i, n in enumerate(OUTPUT_NAMES)}
    air = control.nlsys(plant_upd, plant_out, inputs=["thrust_cmd", "elevator_cmd"],
                        outputs=list(OUTPUT_NAMES), states=list(STATE_NAMES), dt=h, name="aircraft")
    Ad, Bd = ctrl.discretize(h)
    K = control.ss(Ad, Bd, ctrl.C, ctrl.D, dt=h, inputs=[f"c_{n}" for n in ctrl.inputs],
                   outputs=["du_T", "du_e"], name="controller")
    fb_out = list(bank_dict["outputs"])
    fb_in = list(bank_dict["inputs"])
    meas = sorted(set(fb_out) | {"V", "alpha", "theta", "h"} |
                  {FILTER_INPUT_SIGNALS[s] for s in fb_in if isinstance(FILTER_INPUT_SIGNALS[s], str)})

    def signals(u):
        y = dict(zip(meas, u))
        yf = np.array([y[s] for s in fb_out])
        uf = np.array([FILTER_INPUT_SIGNALS[s] if isinstance(FILTER_INPUT_SIGNALS[s], float) else y[FILTER_INPUT_SIGNALS[s]]
                       for s in fb_in])
        return yf, uf, sched(y["V"], y["alpha"], y["theta"], y["h"])

    def fdi_upd(t, w, u, params):
        yf, uf, rho = signals(u)
        return zoh.step(w, rho, yf, uf, h)

    def fdi_out(t, w, u, params):
        if not u[meas.index("V")] > 0.0:        # interconnect's fixed-point iteration starts from zeros
            return np.zeros(bank.n_r)
        yf, uf, _ = signals(u)
        return bank.M @ w - bank.H @ yf + bank.J @ uf

    fdi = control.nlsys(fdi_upd, fdi_out, inputs=meas, outputs=[f"r_{f}" for f in bank.faults],
                        states=bank.n_w, dt=h, name="fdi")
    # offsets: controller works on deviations; a static block adds them
    off_in = ctrl.input_offsets
    off_out = ctrl.output_offsets
    sum_in = control.nlsys(None, lambda t, x, u, p: u - off_in, inputs=[f"m_{n}" for n in ctrl.inputs],
                           outputs=[f"c_{n}" for n in ctrl.inputs], dt=h, name="offset_in")
    sum_out = control.nlsys(None, lambda t, x, u, p: u + off_out, inputs=["du_T", "du_e"],
                            outputs=["thrust_cmd", "elevator_cmd"], dt=h, name="offset_out")
    conns = [[f"offset_in.m_{n}", f"aircraft.{n}"] for n in ctrl.inputs if not n.endswith("_ref")]
    conns += [[f"controller.c_{n}", f"offset_in.c_{n}"] for n in ctrl.inputs]
    conns += [["offset_out.du_T", "controller.du_T"], ["offset_out.du_e", "controller.du_e"]]
    conns += [["aircraft.thrust_cmd", "offset_out.thrust_cmd"], ["aircraft.elevator_cmd", "offset_out.elevator_cmd"]]
    conns += [[f"fdi.{n}", f"aircraft.{n}"] for n in meas]
    loop = control.interconnect([air, K, fdi, sum_in, sum_out], connections=conns,
                                inplist=[f"offset_in.m_{n}" for n in ctrl.inputs if n.endswith("_ref")],
                                inputs=[n for n in ctrl.inputs if n.endswith("_ref")],
                                outlist=["aircraft.V"] + [f"fdi.r_{f}" for f in bank.faults],
                                outputs=["V"] + [f"r_{f}" for f in bank.faults], dt=h, check_unused=False)
    n = scenario.n_steps + 1
    T = np.arange(n) * h
    U = np.array([[refs(t)[name] for t in T] for name in ctrl.inputs if name.endswith("_ref")])
    x_plant = np.array([initial[s] for s in STATE_NAMES])
    y0 = plant.outputs(x_plant, faults.at(0.0))
    w0 = bank.initial_state(np.array([y0[s] for s in bank_dict["states"]]))
    X0 = np.concatenate([x_plant, np.zeros(ctrl.n), w0])
    t0 = time.perf_counter()
    resp = control.input_output_response(loop, T, U, X0)
    wall = time.perf_counter() - t0
    return wall, resp.time, resp.outputs


def plant_cost(scenario, n=2000):
    from harness.run import trim_scenario
    plant, _, initial, hold, _ = trim_scenario(scenario)
    from models.plant import COMMAND_NAMES, STATE_NAMES
    x = np.array([initial[s] for s in STATE_NAMES])
    u = np.array([hold[c] for c in COMMAND_NAMES])
    t0 = time.perf_counter()
    for _ in range(n):
        x = plant.step_rk4(x, u, None, scenario.step_size, scenario.substeps)
    t1 = time.perf_counter()
    for _ in range(n):
        plant.outputs(x)
    t2 = time.perf_counter()
    return (t1 - t0) / n, (t2 - t1) / n


def main(argv=None):
    from harness.scenario import load_scenario
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default=os.path.join(REPO, "harness", "scenarios", "default.toml"))
    p.add_argument("--stop-time", type=float, default=None, help="s (default: the scenario's)")
    p.add_argument("--fmus", default=os.path.join(REPO, "build", "fmus"))
    p.add_argument("--repeat", type=int, default=5, help="harness runs; the fastest is reported (default 5)")
    p.add_argument("--no-python-control", action="store_true")
    args = p.parse_args(argv)
    sc = load_scenario(args.scenario)
    if args.stop_time:
        sc.stop_time = args.stop_time
    print(f"scenario {sc.name}: {sc.stop_time:g} s at {1 / sc.step_size:g} Hz ({sc.n_steps} communication steps), "
          f"controller {sc.controller}, {len(sc.faults)} fault(s)")
    summary, columns, data = harness_run(sc, args.fmus, max(1, args.repeat))
    total = sum(summary["step_cost_s"].values())
    print(f"FMUs (fmpy master, best of {max(1, args.repeat)}): wall {summary['wall_time_s']:.2f} s, real-time factor "
          f"{summary['realtime_factor']:.1f}x, {1e6 * summary['wall_time_s'] / sc.n_steps:.0f} us per step "
          f"(set-up {summary['setup_time_s']:.2f} s)")
    print(f"  processor time {summary['cpu_time_s']:.2f} s: {summary['cpu_realtime_factor']:.1f}x real time, "
          f"{1e6 * summary['cpu_time_s'] / sc.n_steps:.0f} us per step")
    print(f"  master outside the instances: "
          f"{1e6 * (summary['wall_time_s'] / sc.n_steps - total):.1f} us/step")
    for inst, cost in sorted(summary["step_cost_s"].items(), key=lambda kv: -kv[1]):
        print(f"  {inst:11s} {1e6 * cost:7.1f} us/step  ({100 * cost / total:4.1f} %)")
    step, out = plant_cost(sc)
    print(f"plant code alone: step_rk4 {1e6 * step:.1f} us, outputs {1e6 * out:.1f} us per step "
          f"(ceiling {sc.step_size / (step + out):.0f}x real time before any FMI overhead)")
    if not args.no_python_control:
        wall, t, y = python_control_loop(sc)
        rtf = sc.stop_time / wall
        print(f"python-control nlsys interconnection: wall {wall:.2f} s, real-time factor {rtf:.1f}x "
              f"({summary['realtime_factor'] / rtf:.2f} x slower than the FMUs)" if rtf > summary["realtime_factor"]
              else f"python-control nlsys interconnection: wall {wall:.2f} s, real-time factor {rtf:.1f}x "
                   f"(the FMU loop is {summary['realtime_factor'] / rtf:.2f} times faster)")
        dV = np.max(np.abs(y[0] - data[:, columns.index("V")]))
        dr = [np.max(np.abs(y[1 + i] - data[:, columns.index(c)]))
              for i, c in enumerate(c for c in columns if c.startswith("residual."))]
        print(f"  max |V_fmu - V_nlsys| = {dV:.3g} m/s, max residual difference {max(dr):.3g}")


if __name__ == "__main__":
    main()
