"""Fixed-step co-simulation master over fmpy's FMI 2.0 co-simulation interface.

Algorithm (communication step h, points t_k = t_0 + k h, k = 0..N)
------------------------------------------------------------------
Set-up: extract and instantiate every FMU, set the parameters and the
constant inputs, ``fmi2SetupExperiment(t_0)``, enter and exit initialisation
mode.

At each communication point t_k:

1. set the master-computed source inputs (reference commands) at t_k;
2. for each instance in the plan's order (every instance after the
   instances feeding its direct-feedthrough inputs, see
   :mod:`harness.wiring`): read its outputs at t_k (one ``fmi2GetReal`` /
   ``fmi2GetBoolean`` call each) and set them on the connected inputs;
3. log the row of t_k;
4. if k < N, call ``fmi2DoStep(t_k, h)`` on every instance. The inputs
   stay as set at t_k over the whole step (zero-order hold).

So outputs are propagated in dependency (Gauss-Seidel) order *within* a
communication point, which resolves direct feedthrough (a controller's D
term, the aircraft's fault feedthrough) exactly at t_k, while the steps
themselves are Jacobi: every FMU advances from t_k to t_k+1 on inputs of
t_k, and no FMU sees another's output at t_k+1 before its own step. An
algebraic loop is refused by the wiring check.

A failure (an FMU returning fmi2Discard/Error/Fatal, an exception) stops
the run; everything logged up to the last complete point is kept, and
:attr:`Result.failure` says which FMU failed, in which call, at what time,
and the last message that FMU logged.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from harness.wiring import Port


class SimulationError(RuntimeError):
    """A co-simulation that stopped before its end; the message says where and why."""


@dataclass
class Result:
    """Logged time series of a run.

    Attributes
    ----------
    time : ndarray (n_rows,), s
    columns : list of str
    data : ndarray (n_rows, n_columns)
    failure : str or None, why the run stopped early
    wall_time : float, s, of the stepping loop (set-up excluded)
    setup_time : float, s
    step_cost : dict, instance -> mean wall time of its doStep + get/set calls per step, s
    messages : list of (instance, status, message) the FMUs logged
    """
    time: np.ndarray
    columns: list
    data: np.ndarray
    failure: object = None
    wall_time: float = 0.0
    setup_time: float = 0.0
    step_cost: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)

    def column(self, name):
        return self.data[:, self.columns.index(name)]


class _Instance:
    """One FMU instance with its value-reference bookkeeping."""

    def __init__(self, name, path, md, unzip_dir, callbacks):
        from fmpy.fmi2 import FMU2Slave
        self.name = name
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self.read_real, self.read_bool = [], []       # value references read at each point
        self.cost = 0.0

    def set_values(self, names, values):
        real = [(self.vars[n].valueReference, float(v)) for n, v in zip(names, values)
                if self.vars[n].type == "Real"]
        boolean = [(self.vars[n].valueReference, bool(v)) for n, v in zip(names, values)
                   if self.vars[n].type == "Boolean"]
        integer = [(self.vars[n].valueReference, int(v)) for n, v in zip(names, values)
                   if self.vars[n].type in ("Integer", "Enumeration")]
        if real:
            self.fmu.setReal([r for r, _ in real], [v for _, v in real])
        if boolean:
            self.fmu.setBoolean([r for r, _ in boolean], [v for _, v in boolean])
        if integer:
            self.fmu.setInteger([r for r, _ in integer], [v for _, v in integer])


class Master:
    """Runs a checked wiring.

    Parameters
    ----------
    wiring : harness.wiring.Wiring
    plan : harness.wiring.Plan (from check_wiring)
    model_descriptions : dict, instance -> fmpy ModelDescription
    step_size : float, s
    n_steps : int
    start_time : float, s
    sources : callable t -> dict {source name: value}, the master-computed inputs
    """

    def __init__(self, wiring, plan, model_descriptions, step_size, n_steps, start_time=0.0, sources=None):
        self.wiring = wiring
        self.plan = plan
        self.mds = model_descriptions
        self.h = float(step_size)
        self.n_steps = int(n_steps)
        self.t0 = float(start_time)
        self.sources = sources or (lambda t: {})
        self.messages = []
        self._callbacks = None

    # ------------------------------------------------------------------ logging callback
    def _make_callbacks(self):
        from ctypes import byref
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free
        label = ["ok", "warning", "discard", "error", "fatal", "pending"]

        def logger(component, instance_name, status, category, message):
            self.messages.append((instance_name.decode(errors="replace"), label[status] if 0 <= status < 6 else status,
                                  message.decode(errors="replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(cb))
        except Exception:                               # pragma: no cover - fmpy without the proxy
            pass
        self._callbacks = cb
        return cb

    def last_message(self, instance):
        for inst, status, msg in reversed(self.messages):
            if inst == instance and status in ("error", "fatal", "discard", "warning"):
                return msg
        return None

    # ------------------------------------------------------------------ run
    def run(self, unzip_dirs, progress=None):
        """Co-simulate; returns a Result (``failure`` set when it stopped early).

        Parameters
        ----------
        unzip_dirs : dict, instance -> folder of the extracted FMU
        progress : design.progress.ProgressBar or None
        """
        t_setup = time.perf_counter()
        cb = self._make_callbacks()
        columns = [c for c, _ in self.wiring.logs]
        data = np.full((self.n_steps + 1, len(columns)), np.nan)
        times = self.t0 + self.h * np.arange(self.n_steps + 1)
        rows = 0
        failure = None
        instances = {}
        stage = "instantiate"
        current = None
        wall = 0.0
        try:
            for name in self.plan.order:
                current = name
                instances[name] = _Instance(name, self.wiring.fmus[name], self.mds[name], unzip_dirs[name], cb)
            stage = "set parameters"
            for name, inst in instances.items():
                current = name
                params = [(p.variable, v) for p, v in self.wiring.parameters.items() if p.instance == name]
                consts = [(p.variable, v) for p, v in self.wiring.constants.items() if p.instance == name]
                if params or consts:
                    inst.set_values([n for n, _ in params + consts], [v for _, v in params + consts])
            for stage_name, call in (("fmi2SetupExperiment", lambda f: f.setupExperiment(startTime=self.t0)),
                                     ("fmi2EnterInitializationMode", lambda f: f.enterInitializationMode()),
                                     ("fmi2ExitInitializationMode", lambda f: f.exitInitializationMode())):
                stage = stage_name
                for name, inst in instances.items():
                    current = name
                    call(inst.fmu)
            plan = self._point_plan(instances)
            setup_time = time.perf_counter() - t_setup
            t_loop = time.perf_counter()
            for k in range(self.n_steps + 1):
                t = times[k]
                stage = "communication point"
                row = data[k]
                src = self.sources(t)
                for name in self.plan.order:
                    current = name
                    c0 = time.perf_counter()
                    inst = instances[name]
                    p = plan[name]
                    if p["sources"]:
                        inst.set_values(p["sources"], [src[s] for s in p["source_names"]])
                    values = []
                    for reader in p["readers"]:
                        values.extend(reader.read())
                    for push in p["pushes"]:
                        push.write(values)
                    for col, i in p["logs"]:
                        row[col] = values[i]
                    inst.cost += time.perf_counter() - c0
                rows = k + 1
                if k == self.n_steps:
                    break
                stage = "fmi2DoStep"
                for name in self.plan.order:
                    current = name
                    c0 = time.perf_counter()
                    instances[name].fmu.doStep(currentCommunicationPoint=t, communicationStepSize=self.h)
                    instances[name].cost += time.perf_counter() - c0
                if progress is not None:
                    progress.update()
            wall = time.perf_counter() - t_loop
        except Exception as err:   # an FMU call failed: keep what was logged, say why
            wall = time.perf_counter() - t_loop if "t_loop" in locals() else 0.0
            setup_time = locals().get("setup_time", time.perf_counter() - t_setup)
            t_fail = locals().get("t", self.t0)             # the communication point being worked on
            msg = self.last_message(current) if current else None
            detail = msg or f"{type(err).__name__}: {err}"
            failure = f"{current}: {stage} at t = {t_fail:.6g} s failed: {detail}"
        finally:
            for inst in instances.values():
                try:
                    inst.fmu.terminate()
                except Exception:
                    pass
                try:
                    inst.fmu.freeInstance()
                except Exception:
                    pass
        steps = max(rows - 1, 1)
        cost = {name: inst.cost / steps for name, inst in instances.items()}
        return Result(time=times[:rows], columns=columns, data=data[:rows], failure=failure, wall_time=wall,
                      setup_time=setup_time, step_cost=cost, messages=list(self.messages))

    def _point_plan(self, instances):
        """Per instance: sources to set, readers of its outputs, pushes to other instances, log columns."""
        plan = {}
        for name in self.plan.order:
            inst = instances[name]
            srcs = [(p.variable, s) for p, s in self.wiring.sources.items() if p.instance == name]
            read = []
            for c in self.wiring.connections:
                if c.src.instance == name:
                    read.append(c.src.variable)
            for column, port in self.wiring.logs:
                if port.instance == name:
                    read.append(port.variable)
            read = list(dict.fromkeys(read))
            real = [v for v in read if inst.vars[v].type == "Real"]
            boolean = [v for v in read if inst.vars[v].type == "Boolean"]
            other = [v for v in read if v not in real and v not in boolean]
            if other:
                raise ValueError(f"{name}.{other[0]}: only Real and Boolean signals can be connected or logged")
            order = real + boolean                       # the order of the values list
            index = {v: i for i, v in enumerate(order)}
            readers = []
            if real:
                readers.append(_Access(inst, [inst.vars[v].valueReference for v in real], "Real"))
            if boolean:
                readers.append(_Access(inst, [inst.vars[v].valueReference for v in boolean], "Boolean"))
            pushes = []
            for dst in self.plan.order:
                conns = [c for c in self.wiring.connections if c.src.instance == name and c.dst.instance == dst]
                for kind in ("Real", "Boolean"):
                    sel = [c for c in conns if instances[dst].vars[c.dst.variable].type == kind]
                    if sel:
                        pushes.append(_Push(instances[dst], [index[c.src.variable] for c in sel],
                                            [instances[dst].vars[c.dst.variable].valueReference for c in sel],
                                            kind))
            logs = [(col, index[port.variable]) for col, (column, port) in enumerate(self.wiring.logs)
                    if port.instance == name]
            plan[name] = {"sources": [v for v, _ in srcs], "source_names": [s for _, s in srcs],
                          "readers": readers, "pushes": pushes, "logs": logs}
        return plan


class _Access:
    """Reads a fixed list of value references with preallocated ctypes arrays (one FMI call)."""

    def __init__(self, inst, vrs, kind):
        from fmpy.fmi2 import fmi2Boolean, fmi2Real, fmi2ValueReference
        self.n = len(vrs)
        self.vr = (fmi2ValueReference * self.n)(*vrs)
        self.kind = kind
        if kind == "Real":
            self.values = (fmi2Real * self.n)()
            self.call = inst.fmu.fmi2GetReal
        else:
            self.values = (fmi2Boolean * self.n)()
            self.call = inst.fmu.fmi2GetBoolean
        self.component = inst.fmu.component

    def read(self):
        self.call(self.component, self.vr, self.n, self.values)
        return self.values[:]


class _Push:
    """Sets connected inputs from a values list; only the values that changed since the last push.

    An FMI input keeps its value until it is set again, so skipping an
    unchanged value gives the FMU exactly the same inputs.
    """

    def __init__(self, dst, src_index, dst_vrs, kind):
        from fmpy.fmi2 import fmi2Boolean, fmi2Real, fmi2ValueReference
        self.src_index = src_index
        self.dst_vrs = dst_vrs
        self.last = [None] * len(src_index)
        self.vr_type = fmi2ValueReference
        self.value_type = fmi2Real if kind == "Real" else fmi2Boolean
        self.call = dst.fmu.fmi2SetReal if kind == "Real" else dst.fmu.fmi2SetBoolean
        self.component = dst.fmu.component

    def write(self, values):
        vrs, vals = [], []
        last = self.last
        for j, i in enumerate(self.src_index):
            v = values[i]
            if v != last[j] or v != v:          # changed, or NaN (always passed on)
                last[j] = v
                vrs.append(self.dst_vrs[j])
                vals.append(v)
        if vrs:
            n = len(vrs)
            self.call(self.component, (self.vr_type * n)(*vrs), n, (self.value_type * n)(*vals))


def port(text):
    """'instance.variable' -> Port (convenience for building wirings)."""
    return Port.parse(text)
