"""Native (C) FMUs against pythonfmu FMUs against python-control, and the native FMUs in a C master.

    PYTHONPATH=. .venv/bin/python benchmarks/native_cosim.py [--scenario harness/scenarios/default.toml]
        [--native-fmus build/fmus_native] [--fmus build/fmus] [--repeat 5] [--no-python-control]
        [--fdi-bank longitudinal|full|projection]

Prints, side by side, for the scenario (default: the library's default fault scenario, 120 s at 100 Hz):

* the harness (fmpy master) through the native FMI 2.0 FMUs (``python -m fmus build --backend native``,
  built into ``--native-fmus`` when missing), best of ``--repeat`` runs, and through the native FMI 3.0
  FMUs (``--fmi-version 3``, ``--native3-fmus``);
* the harness through the pythonfmu FMUs (``--fmus``, built when missing), best of ``--repeat``;
* python-control's ``nlsys`` loop of the same closed loop (:func:`cosim.python_control_loop`);
* the native FMUs in ``benchmarks/c_master.c``, a small FMI 2.0 master in C (compiled here with the
  system compiler) that runs the harness's own wiring and plan (the same initialisation, order and
  Jacobi steps; like the harness, one set call per instance and type with the inputs that changed, one
  get call per instance and type, the logged plant states and residuals read at every point), best of
  ``--repeat``; its last communication point is compared with the harness's.

Targets (issue 14): native >= 500x real time through the fmpy master, >= 5000x in a C host.

Measured (2-core shared machine, one run, best of 5): fmpy master 892x (11.2 us per step; 799x through
the FMI 3.0 FMUs; 305x, 32.8 us, before harness/master.py was changed), pythonfmu 61x, python-control
16x, C master 5837x (1.7 us per step; 2563x, 3.9 us, before the C was made faster).

Where the time goes in the C master (``perf record -F 20000`` of ``c_master PLAN``, shares of the
stepping loop's samples): aircraft 37 %, filter bank 27 %, libm 18 % (pow 8 %: the ISA pressure, the
propeller's cube root, the hold's truncation bound; sincos 6 %, tan 2 %: the rigid body), the master's
own set/get 8 %, controller 6 %, fault injector 4 %. By function: the filter bank's zero-order hold
17.5 % (assembly of the scheduled matrices over their nonzero pattern, nine Taylor terms), the
aerodynamic rows 10.5 %, the rigid body 9 %, the propeller solvers 8.6 %, the controller's state
update 3.6 %, the FMI get/set functions and their checks about 6 %. See docs/benchmarks.md ("Benchmark of the native FMUs").
"""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

TYPE_CODES = {"Real": 0, "Float64": 0, "Integer": 1, "Int32": 1, "Enumeration": 1, "Boolean": 2}


def ensure_fmus(folder, backend, fmi_version=2):
    from fmus.build import build_fmus
    from fmus.components import FMU_SPECS, specs_for_aircraft
    specs, _ = specs_for_aircraft(list(FMU_SPECS), "faser")
    if backend == "native":             # what the native backend builds (the rest is skipped)
        from fmus.native.build import not_covered
        specs = [s for s in specs if not not_covered(s)]
    names = [f"{s.model_identifier}.fmu" for s in specs]
    if not all(os.path.isfile(os.path.join(folder, n)) for n in names):
        print(f"building the {backend} FMUs into {folder}")
        kwargs = {"fmi_version": fmi_version, "platforms": "host"} if backend == "native" else {}
        build_fmus(folder, backend=backend, log=None, **kwargs)


def write_c_plan(scenario, fmu_dir, path, windows_paths=False):
    """The harness's wiring of ``scenario`` over the FMUs in ``fmu_dir`` as c_master's plan file (FMI 2.0 or 3.0:
    the guid is the instantiation token; ``windows_paths``: the extracted folders as wine sees them, Z:\\...).

    Returns (instances in plan order, [(instance, variable, vr)] logged at the end)."""
    from fmpy import read_model_description
    from harness.closed_loop import closed_loop_wiring
    from harness.run import INSTANCE_OF, extract_once, fdi_thresholds, locate_fmus, reference_function, trim_scenario
    from harness.wiring import check_wiring
    plant, point, initial, hold, trim_outputs = trim_scenario(scenario)
    paths = locate_fmus(scenario, fmu_dir, build_missing=False)
    mds = {INSTANCE_OF[k]: read_model_description(p) for k, p in paths.items()}
    fdi_params, _ = fdi_thresholds(mds["fdi"], scenario) if "fdi" in mds else ({}, {})
    wiring = closed_loop_wiring(scenario, fmu_dir, mds, initial, hold, fdi_params, trim_outputs, span=plant.data.b)
    plan = check_wiring(wiring, mds)
    names = list(wiring.fmus)
    index = {n: i for i, n in enumerate(names)}
    var = {n: {v.name: v for v in mds[n].modelVariables} for n in names}
    lines = [str(len(names))]
    for n in names:
        md = mds[n]
        folder = extract_once(wiring.fmus[n])
        if windows_paths:
            folder = "Z:" + os.path.abspath(folder).replace("/", "\\")
        token = md.guid if md.fmiVersion.startswith("2") else md.instantiationToken
        lines.append(f"{n} {folder} {md.coSimulation.modelIdentifier} {token}")
    params = list(wiring.parameters.items()) + list(wiring.constants.items())
    lines.append(str(len(params)))
    for port, value in params:
        v = var[port.instance][port.variable]
        lines.append(f"{index[port.instance]} {TYPE_CODES[v.type]} {v.valueReference} {float(value)!r}")
    lines.append(str(len(wiring.connections)))
    for c in wiring.connections:
        s = var[c.src.instance][c.src.variable]
        d = var[c.dst.instance][c.dst.variable]
        lines.append(f"{index[c.src.instance]} {TYPE_CODES[s.type]} {s.valueReference} "
                     f"{index[c.dst.instance]} {d.valueReference}")
    lines.append(" ".join(str(index[n]) for n in plan.order))
    sources = list(wiring.sources.items())
    times = scenario.step_size * np.arange(scenario.n_steps + 1)
    refs = reference_function(scenario, trim_outputs)
    lines.append(f"{len(sources)} {scenario.n_steps} {scenario.step_size!r}")
    for port, _ in sources:
        lines.append(f"{index[port.instance]} {var[port.instance][port.variable].valueReference}")
    for t in times:
        values = refs(float(t))
        lines.append(" ".join(repr(float(values[name])) for _, name in sources))
    logged = [("aircraft", nm) for nm in ("V", "alpha", "q", "theta", "h", "thrust")]
    logged += [("fdi", v.name) for v in mds.get("fdi", read_model_description(paths["aircraft"])).modelVariables
               if "fdi" in mds and v.name.startswith("residual.")]
    lines.append(str(len(logged)))
    lines += [f"{index[i]} {var[i][n].valueReference}" for i, n in logged]
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return [(i, n, var[i][n].valueReference) for i, n in logged]


def compile_c_master(out):
    from fmus.native.build import fmi_header_dir
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "c_master.c")
    cmd = [os.environ.get("CC", "cc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", fmi_header_dir(2),
           "-o", out, src, "-ldl"]
    subprocess.run(cmd, check=True)
    return out


def run_c_master(exe, plan, repeat):
    best = None
    for _ in range(repeat):
        final = plan + ".final.csv"
        proc = subprocess.run([exe, plan, final], capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"})
        if proc.returncode != 0:
            raise SystemExit(f"c_master failed ({proc.returncode}): {proc.stderr.strip()[-300:]}")
        fields = proc.stdout.split()
        figures = dict(zip(fields[::2], (float(v) for v in fields[1::2])))
        if best is None or figures["wall"] < best[0]["wall"]:
            with open(final) as fh:
                values = [float(line.rsplit(",", 1)[1]) for line in fh]
            best = (figures, values)
    return best


def main(argv=None):
    from cosim import harness_run, python_control_loop
    from harness.scenario import load_scenario
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default=os.path.join(REPO, "harness", "scenarios", "default.toml"))
    p.add_argument("--native-fmus", default=os.path.join(REPO, "build", "fmus_native"))
    p.add_argument("--native3-fmus", default=os.path.join(REPO, "build", "fmus_native3"),
                   help="native FMI 3.0 FMUs")
    p.add_argument("--fmus", default=os.path.join(REPO, "build", "fmus"), help="pythonfmu FMUs")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--no-python-control", action="store_true")
    p.add_argument("--fdi-bank", choices=("longitudinal", "full", "projection"), default=None,
                   help="fly this FDI bank (the scenario's [fdi] bank; default: the scenario's); projection: "
                        "FdiLonBankFmu is built into the folders when missing")
    args = p.parse_args(argv)
    sc = load_scenario(args.scenario)
    if args.fdi_bank is not None:
        import tomllib
        from harness.scenario import parse_scenario
        with open(args.scenario, "rb") as fh:
            raw = tomllib.load(fh)
        raw.setdefault("fdi", {})["bank"] = args.fdi_bank
        sc = parse_scenario(raw, sc.name)
    repeat = max(1, args.repeat)
    ensure_fmus(args.native_fmus, "native")
    ensure_fmus(args.native3_fmus, "native", fmi_version=3)
    ensure_fmus(args.fmus, "pythonfmu")
    if sc.fdi_bank == "projection":
        from fmus.build import build_fmus
        for folder, kwargs in ((args.native_fmus, {"backend": "native", "platforms": "host"}),
                               (args.native3_fmus, {"backend": "native", "platforms": "host", "fmi_version": 3}),
                               (args.fmus, {})):
            if not os.path.isfile(os.path.join(folder, "FdiLonBankFmu.fmu")):
                print(f"building FdiLonBankFmu into {folder}")
                build_fmus(folder, only=["fdi_lon_bank"], log=None, **kwargs)
    print(f"FDI bank: {sc.fdi_bank}")
    print(f"scenario {sc.name}: {sc.stop_time:g} s at {1 / sc.step_size:g} Hz ({sc.n_steps} communication steps)")
    rows = []
    s_c, cols_c, data_c = harness_run(sc, args.native_fmus, repeat)
    rows.append(("native FMUs, fmpy master", s_c["wall_time_s"], s_c["cpu_time_s"]))
    s_3, cols_3, data_3 = harness_run(sc, args.native3_fmus, repeat)
    rows.append(("native FMI 3.0 FMUs, fmpy master", s_3["wall_time_s"], s_3["cpu_time_s"]))
    s_py, cols_py, data_py = harness_run(sc, args.fmus, repeat)
    rows.append(("pythonfmu FMUs, fmpy master", s_py["wall_time_s"], s_py["cpu_time_s"]))
    if not args.no_python_control:
        wall, _, _ = python_control_loop(sc)
        rows.append(("python-control nlsys loop", wall, None))
    with tempfile.TemporaryDirectory(prefix="bench_c_master_") as tmp:
        exe = compile_c_master(os.path.join(tmp, "c_master"))
        plan = os.path.join(tmp, "plan.txt")
        logged = write_c_plan(sc, args.native_fmus, plan)
        figures, final = run_c_master(exe, plan, repeat)
    rows.append(("native FMUs, C master (benchmarks/c_master.c)", figures["wall"], figures["cpu"]))
    print(f"{'loop':48s} {'wall s':>8s} {'x real time':>12s} {'us/step':>8s} {'cpu x real time':>16s}")
    for name, wall, cpu in rows:
        cpu_text = f"{sc.stop_time / cpu:16.0f}" if cpu else f"{'-':>16s}"
        print(f"{name:48s} {wall:8.3f} {sc.stop_time / wall:12.0f} {1e6 * wall / sc.n_steps:8.1f} {cpu_text}")
    print(f"native FMUs per instance (fmpy master): " + ", ".join(
        f"{k} {1e6 * v:.1f} us" for k, v in sorted(s_c["step_cost_s"].items(), key=lambda kv: -kv[1])))
    last = {n: data_c[-1, cols_c.index(n)] for n in cols_c}
    worst = max(abs(v - last[n]) / max(abs(last[n]), 1e-300) for (_, n, _), v in zip(logged, final))
    print(f"C master vs harness at the last point ({len(final)} signals): largest relative difference {worst:.3g}")
    dv = np.abs(data_c[:, cols_c.index("V")] - data_py[:, cols_py.index("V")]).max()
    print(f"native vs pythonfmu harness runs: max |dV| = {dv:.3g} m/s")
    same = cols_3 == cols_c and np.array_equal(data_3, data_c)
    print(f"native FMI 3.0 vs FMI 2.0 harness runs: {'identical' if same else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
