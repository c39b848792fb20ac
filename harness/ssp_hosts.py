"""The SSP archive of :mod:`harness.ssp` run by two other co-simulation hosts: libcosim (pip ``libcosimpy``)
and ecos (pip ``ecospy``), each recorded at every communication point for comparison with the harness.

Both read the archive as written (components, connections, the one named parameter set of every
component, the references held at trim as constant inputs) and step it with a fixed step. Each
runner returns ``(columns, data)``: columns ``instance.variable`` of :data:`RECORDED`, one row per
communication point 0, h, ..., stop (the values after the host's initialisation at t = 0, then after
each step), Booleans as 0/1.

ecos gives the harness's run to the bit (FMI 2.0 and 3.0). libcosim 0.0.6 steps every component and then
reads its outputs before it sets the new inputs, so an output with direct feedthrough (the filter bank's
residuals) lags one step; it reads FMI 1.0 and 2.0 only and refuses the FMI 3.0 archive ("Unsupported FMI
version": libcosimpy's CosimLocalSlave then holds a null slave, and adding it to an execution crashes the
process; the FMUs are not at fault). See docs/platforms.md.
"""
import os

#: The signals each host run records (instance, variable).
RECORDED = (("aircraft", "V"), ("aircraft", "alpha"), ("aircraft", "q"), ("aircraft", "theta"), ("aircraft", "h"),
            ("aircraft", "thrust"), ("aircraft", "delta_elevator"), ("fdi", "residual.elevator"),
            ("fdi", "residual.thrust"), ("fdi", "alarm.elevator"), ("fdi", "alarm.thrust"))


def _variables(ssp_path):
    """{instance: {variable name: (value reference, type)}} of the archive's FMUs."""
    import tempfile
    import zipfile
    from fmpy import read_model_description
    from fmpy.ssp.ssd import find_components, read_ssd
    ssd = read_ssd(ssp_path, validate=False)
    out = {}
    with zipfile.ZipFile(ssp_path) as z, tempfile.TemporaryDirectory(prefix="ssp_vars_") as tmp:
        for comp in find_components(ssd.system):
            path = z.extract(comp.source, tmp)
            md = read_model_description(path)
            out[comp.name] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
    return out


def quiet_libcosim():
    """libcosim logs at debug level by default (thousands of lines per load): warnings and errors only."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.WARNING)


def run_libcosim(ssp_path, step_size, stop_time):
    """libcosim's fixed-step execution of the archive (``cosim_ssp_fixed_step_execution_create``); returns
    (columns, data)."""
    import numpy as np
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    variables = _variables(ssp_path)
    quiet_libcosim()
    from libcosimpy._internal import get_last_error_message
    try:                            # libcosim counts time in integer nanoseconds
        execution = CosimExecution.from_ssp_file(os.path.abspath(ssp_path), step_size=int(round(step_size * 1e9)))
    except AssertionError:
        raise RuntimeError(f"libcosim: {ssp_path}: {get_last_error_message()}") from None
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    n_steps = int(round(stop_time / step_size))
    rows = []

    def record():
        row = []
        for inst, name in RECORDED:
            vr, kind = variables[inst][name]
            if kind == "Boolean":
                row.append(float(observer.last_boolean_values(index[inst], [vr])[0]))
            else:
                row.append(float(observer.last_real_values(index[inst], [vr])[0]))
        rows.append(row)
    execution.step(1)               # libcosim initialises on the first step: record from its state at t = 0 on
    record()
    for _ in range(n_steps - 1):
        execution.step(1)
        record()
    return [f"{i}.{n}" for i, n in RECORDED], np.array(rows)


def run_ecos(ssp_path, step_size, stop_time, parameter_set):
    """ecos's run of the archive with its one named parameter set ``parameter_set``; returns (columns, data)."""
    import numpy as np
    from ecospy.EcosSimulation import EcosSimulation
    n_steps = int(round(stop_time / step_size))
    rows = []
    with EcosSimulation(step_size=step_size, ssp_path=os.path.abspath(ssp_path)) as sim:
        sim.init(parameter_set=parameter_set)

        def record():
            rows.append([float(sim.get_bool(f"{i}::{n}")) if n.startswith("alarm.") else sim.get_real(f"{i}::{n}")
                         for i, n in RECORDED])
        record()
        for _ in range(n_steps):
            sim.step()
            record()
        sim.terminate()
    return [f"{i}.{n}" for i, n in RECORDED], np.array(rows)


def harness_reference(result):
    """(columns, data) of :data:`RECORDED` from the harness's run of the archive (:func:`harness.ssp.run_ssp`)."""
    import numpy as np
    col = {n: i for i, n in enumerate(result.columns)}
    names = [f"{i}.{n}" for i, n in RECORDED]
    return names, np.column_stack([result.data[:, col[n]].astype(float) for n in names])


def alarm_onsets(columns, data, step_size, first_time=0.0):
    """{alarm column: [times (s) at which it switches on]} of a run whose first row is at ``first_time``."""
    import numpy as np
    out = {}
    for j, name in enumerate(columns):
        if ".alarm." in name:
            on = np.nonzero((data[1:, j] > 0.5) & (data[:-1, j] <= 0.5))[0] + 1
            out[name] = [round(first_time + step_size * k, 9) for k in on]
    return out


#: How to get each SSP host where its Python package cannot be imported (ecospy's libecosc links libtbb).
HOST_INSTALL = {"ecos": "pip ecospy from requirements.lock; its libecosc needs Debian's libtbb12 (apt-get install libtbb12)",
                "libcosim": "pip libcosimpy from requirements.lock"}


def host_unavailable(host):
    """Why the SSP host ``host`` ("ecos" or "libcosim") cannot run on this machine (its package or a shared
    library it links is missing: one line with how to get it), or None when it can be imported."""
    module = {"ecos": "ecospy.EcosSimulation", "libcosim": "libcosimpy.CosimExecution"}[host]
    try:
        __import__(module)
    except (ImportError, OSError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        return f"{host} cannot load ({first}); install: {HOST_INSTALL[host]}"
    return None


def compare_ssp_hosts(ssp_path, step_size, stop_time, unzip_dir, hosts=("ecos", "libcosim"), parameter_set=None):
    """Run the archive in the harness and in each host; {host: {max_abs_diff {column: value}, alarm_onsets,
    harness_alarm_onsets, lag_steps}}, {host: {"unavailable": one line}} (a host this machine cannot load:
    :func:`host_unavailable`) or {host: {"error": one line}} (a host refusing or failing on the archive).

    libcosim's rows start at t = h (it initialises on its first step); ``lag_steps`` is the number of steps
    by which an output with direct feedthrough lags the harness's: 0 for ecos, 1 for libcosim (it reads every
    output after the step and before the new inputs are set: the filter bank's residual r = M w - H y, which
    passes its measured inputs y straight through, shows r(t_k) + H (y_k - y_k-1); the states, which no
    feedthrough reaches within a step, agree)."""
    import numpy as np
    from harness.ssp import run_ssp
    names, ref = harness_reference(run_ssp(ssp_path, step_size, stop_time, unzip_dir))
    out = {}
    for host in hosts:
        missing = host_unavailable(host)
        if missing:
            out[host] = {"unavailable": missing}
            continue
        try:
            if host == "ecos":
                columns, data = run_ecos(ssp_path, step_size, stop_time, parameter_set)
                first, lag, ref_rows = 0.0, 0, ref
            else:
                columns, data = run_libcosim(ssp_path, step_size, stop_time)
                first, lag, ref_rows = step_size, 1, ref[1:]
        except (ImportError, OSError, RuntimeError) as err:
            out[host] = {"error": f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"}
            continue
        n = min(len(data), len(ref_rows))
        diff = np.abs(data[:n] - ref_rows[:n]).max(axis=0)
        out[host] = {"max_abs_diff": {c: float(d) for c, d in zip(columns, diff)},
                     "alarm_onsets": alarm_onsets(columns, data, step_size, first),
                     "harness_alarm_onsets": alarm_onsets(names, ref, step_size), "lag_steps": lag}
    return out
