"""Per-step cost of the FDI filter bank FMU: the slave's Python and the FMI calls around it.

    PYTHONPATH=. .venv/bin/python benchmarks/fdi_fmu_step.py [--fmu PATH ...] [--steps 3000] [--repeat 5]

Without ``--fmu`` the FDI FMU is built from the repository sources (``fmus.build``, artifacts in
build/design) into a temporary folder. Each FMU is measured in a fresh Python process that
imports only fmpy and the FMU's own resources (so FMUs built from other sources, e.g. an older
checkout, are measured with their own code), driving it like the harness does at each
communication point: set the nine Real inputs (slowly varying, so the propeller's full-throttle
solve and the scheduling see new values), get the Real outputs (residuals and rho), get the
Boolean outputs (alarms), doStep(0.01 s). Printed per step, the best of ``--repeat`` runs of
``--steps`` steps, in processor time (the figure that holds on a busy machine):

* slave Python, calling the slave object's methods directly (no FMI layer): the whole sequence,
  the set alone, and their difference (get Real + get Boolean + doStep: the filter bank's
  share of the co-simulation budget, about 25 us of the 200 us a 50x real-time step allows);
* the same sequence through the FMU's C API (fmpy's ctypes functions, no Python wrappers).
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def measure(path, steps, repeat):
    """Print the figures of one FMU (runs in the child process: fmpy and the FMU's resources only)."""
    import importlib
    import math
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2Boolean, fmi2Real, fmi2ValueReference
    unzipped = str(extract(path))
    md = read_model_description(unzipped)
    ins = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    ivr = [v.valueReference for v in ins]
    start = [float(v.start) for v in ins]
    rvr = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    bvr = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Boolean"]
    inputs = [[s + 1e-4 * math.sin(0.01 * k) * (1.0 + abs(s)) for s in start] for k in range(steps)]
    clock = time.process_time

    resources = os.path.join(unzipped, "resources")
    sys.path.insert(0, resources)
    with open(os.path.join(resources, "slavemodule.txt")) as fh:       # pythonfmu names the script here
        module = importlib.import_module(fh.read().strip())
    slave = getattr(module, md.coSimulation.modelIdentifier)(instance_name="bench", resources=resources)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    best_all = best_set = math.inf
    for _ in range(repeat):
        t = 0.0
        c0 = clock()
        for values in inputs:
            slave.set_real(ivr, values)
            slave.get_real(rvr)
            slave.get_boolean(bvr)
            slave.do_step(t, 0.01)
            t += 0.01
        c1 = clock()
        for values in inputs:
            slave.set_real(ivr, values)
        c2 = clock()
        best_all = min(best_all, 1e6 * (c1 - c0) / steps)
        best_set = min(best_set, 1e6 * (c2 - c1) / steps)
    work = best_all - best_set
    print(f"{path}")
    print(f"  slave Python: set + get Real + get Boolean + doStep {best_all:.1f} us/step, set alone {best_set:.1f}")
    print(f"  get Real + get Boolean + doStep: {work:.1f} us/step")

    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="bench_c")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    m, nr, nb = len(ivr), len(rvr), len(bvr)
    c_ivr, c_rvr, c_bvr = (fmi2ValueReference * m)(*ivr), (fmi2ValueReference * nr)(*rvr), (fmi2ValueReference * nb)(*bvr)
    c_in = [(fmi2Real * m)(*values) for values in inputs]
    c_r, c_b = (fmi2Real * nr)(), (fmi2Boolean * nb)()
    dll, comp = fmu.dll, fmu.component
    best_c = math.inf
    for _ in range(repeat):
        t = 0.0
        c0 = clock()
        for values in c_in:
            dll.fmi2SetReal(comp, c_ivr, m, values)
            dll.fmi2GetReal(comp, c_rvr, nr, c_r)
            dll.fmi2GetBoolean(comp, c_bvr, nb, c_b)
            dll.fmi2DoStep(comp, fmi2Real(t), fmi2Real(0.01), 1)
            t += 0.01
        best_c = min(best_c, 1e6 * (clock() - c0) / steps)
    print(f"  through the C API (set + get Real + get Boolean + doStep): {best_c:.1f} us/step")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmu", action="append", help="FDI FMU to measure (repeatable; default: build one)")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--measure", help=argparse.SUPPRESS)       # the child process
    args = p.parse_args(argv)
    if args.measure:
        measure(args.measure, args.steps, args.repeat)
        return
    paths = args.fmu
    if not paths:
        sys.path.insert(0, REPO)
        from fmus.build import build_fmus
        from fmus.components import spec_by_key
        out = tempfile.mkdtemp(prefix="bench_fdi_fmu_")
        build_fmus(out, os.path.join(REPO, "build", "design"), only=["fdi_filter_bank"], log=None)
        paths = [os.path.join(out, spec_by_key("fdi_filter_bank").model_identifier + ".fmu")]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    for path in paths:
        subprocess.run([sys.executable, os.path.abspath(__file__), "--measure", os.path.abspath(path),
                        "--steps", str(args.steps), "--repeat", str(args.repeat)],
                       env=env, cwd=tempfile.gettempdir(), check=True)


if __name__ == "__main__":
    main()
