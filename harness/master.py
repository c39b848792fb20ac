"""Fixed-step co-simulation master over fmpy's FMI 2.0 co-simulation interface.

Algorithm (communication step h, points t_k = t_0 + k h, k = 0..N)
------------------------------------------------------------------
Set-up (FMI 2.0 initialisation): instantiate every FMU, set the parameters
and the constant inputs, ``fmi2SetupExperiment(t_0)`` and
``fmi2EnterInitializationMode`` on every FMU; then, still in initialisation
mode, every input a connection or a master source determines is set: the
sources of t_0 first, then for each instance in the plan's order its inputs
known so far are set and its outputs read (their initial values, computed
from the parameters and inputs set) and passed on; the inputs fed by
instances later in the order (no direct feedthrough: the wiring check
refuses loops) are set last. Only then ``fmi2ExitInitializationMode`` is
called on every FMU, so each FMU leaves initialisation at the state its
parameters and its inputs at t_0 imply (the filter bank at ``w = P x(t_0)``
and its nominal actuators at the measured ones, the controller at rest
about its ``trim.*`` parameters).

At each communication point t_k:

1. for each instance in the plan's order (every instance after the
   instances feeding its direct-feedthrough inputs, see
   :mod:`harness.wiring`): set its inputs that changed since they were
   last set - the master-computed sources (reference commands) of t_k and
   the outputs of the instances before it - with one ``fmi2SetReal`` /
   ``fmi2SetBoolean`` call each; read its outputs at t_k (one
   ``fmi2GetReal`` / ``fmi2GetBoolean`` call each) and pass them on to
   the inputs they drive;
2. log the point (every output read at t_k);
3. if k < N, for each instance: set its inputs that changed after it was
   read (outputs of instances later in the order), then call
   ``fmi2DoStep(t_k, h)``. The inputs stay as set at t_k over the whole
   step (zero-order hold).

So outputs are propagated in dependency (Gauss-Seidel) order *within* a
communication point, which resolves direct feedthrough (a controller's D
term, the aircraft's fault feedthrough) exactly at t_k, while the steps
themselves are Jacobi: every FMU advances from t_k to t_k+1 on inputs of
t_k, and no FMU sees another's output at t_k+1 before its own step. An
algebraic loop is refused by the wiring check. An FMI input keeps its value
until it is set again, so setting only the values that changed gives every
FMU exactly the inputs a master setting all of them would.

Cost: the stepping loop makes at most one set, one get (per type) and one
``fmi2DoStep`` call per instance per point, through the FMU's C functions
directly (fmpy's wrappers around them are used for the set-up only); the
logged values are kept as the tuples read and assembled into the time series
at the end; the objects that exist when the loop starts are frozen for the
garbage collector (``gc.freeze``, after one full collection so that no
garbage of earlier work is frozen and kept: 40 runs in one process grew by
10 MB a run without it) until it ends, so the collections the
loop's allocations trigger do not walk the whole heap (measured over the
default scenario: 95-164 ms of collections in a 2.3-3 s run before, 17 ms
after). :attr:`Result.step_cost` gives each instance's share.

A failure (an FMU returning fmi2Discard/Error/Fatal, an exception) stops
the run; everything logged up to the last complete point is kept, and
:attr:`Result.failure` says which FMU failed, in which call, at what time,
and the messages that FMU logged at error or fatal status during the
failing communication point, in full. Clean-up follows FMI 2.0: an FMU that
returned fmi2Fatal gets no further call (not even ``fmi2FreeInstance``); one
that returned fmi2Error is freed without ``fmi2Terminate``; every other FMU
is terminated and freed.

SIGINT (Ctrl-C) during :meth:`Master.run` (in the main thread) does not
raise inside an FMU: the master's handler only notes it, the loop stops at
the next communication point, the FMUs are terminated and freed, and the
Result has ``status == "interrupted"`` with everything logged so far.
"""
import gc
import signal
import threading
import time
from ctypes import c_double, c_size_t, c_void_p
from dataclasses import dataclass, field

import numpy as np

from harness.wiring import Port


#: The callbacks last given to fmpy's logger proxy (``fmpy.logging.addLoggerProxy``): the proxy stores their
#: logger in a process-wide global and every fmpy FMU instantiated later with fmpy's default callbacks logs
#: through it, so it is kept alive here after its master is gone (freed, it crashed the next FMU that logged).
_PROXIED = []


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
    cpu_time : float, s, processor time of this process over the stepping loop
        (the FMUs run in-process; unlike wall_time it does not grow when other
        processes compete for the processor)
    setup_time : float, s
    step_cost : dict, instance -> mean wall time of its doStep + get/set calls per step, s
    messages : list of (instance, status, message) the FMUs logged
    status : "completed", "failed" or "interrupted" (SIGINT)
    closing : dict, instance -> how it was closed ("terminated and freed", "freed (after fmi2Error)",
        "no call after fmi2Fatal")
    """
    time: np.ndarray
    columns: list
    data: np.ndarray
    failure: object = None
    wall_time: float = 0.0
    cpu_time: float = 0.0
    setup_time: float = 0.0
    step_cost: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    status: str = "completed"
    closing: dict = field(default_factory=dict)

    def column(self, name):
        return self.data[:, self.columns.index(name)]


FMI_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
FMI2_ERROR, FMI2_FATAL = 3, 4


class Interrupted(Exception):
    """SIGINT arrived during a run (raised by the master between communication points)."""


class FmiCallError(RuntimeError):
    """An FMI function of the stepping loop returned fmi2Discard, fmi2Error or fmi2Fatal."""

    def __init__(self, call, status):
        label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else str(status)
        super().__init__(f"{call} returned fmi2{label.capitalize()}")
        self.call = call
        self.status = status


def _c_function(inst, name):
    """The FMU's C function ``name`` for the stepping loop, called with ctypes arguments only.

    A function object of its own, from the FMU's library opened a second time
    as a ``ctypes.PyDLL`` (fmpy's functions and their declared argument types
    stay as they are), without declared argument types: the loop passes
    ready-made ctypes objects, which spares ctypes converting every argument
    at every call (about 1 us per call with an array), and a PyDLL function
    keeps the interpreter lock during the call: a pythonfmu FMU, which runs
    in this interpreter, then does not have to take it back, and the master
    runs no other Python thread that could want it meanwhile. Returns the
    fmi2Status as an int.
    """
    from ctypes import PyDLL, c_int
    if inst.loop_library is None:
        inst.loop_library = PyDLL(inst.fmu.dll._name)
    f = inst.loop_library[name]
    f.argtypes = None
    f.restype = c_int
    return f


class _Instance:
    """One FMU instance: fmpy's FMU2Slave for the set-up, its C functions for the stepping loop."""

    def __init__(self, name, path, md, unzip_dir, callbacks):
        from fmpy.fmi2 import FMU2Slave
        self.name = name
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self.component = c_void_p(self.fmu.component)
        self.loop_library = None
        self._do_step = _c_function(self, "fmi2DoStep")
        self._h = c_double(0.0)
        self.real_inputs = self.bool_inputs = None  # _InputBlock, set by the master's plan
        self.input_blocks = ()                      # those of the two that exist
        self.readers = []                           # _OutputBlock per type read at each point
        self.cost = 0.0

    def set_values(self, names, values):
        """Set named variables of any type (set-up: parameters and constants)."""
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

    def flush_inputs(self):
        """Set the inputs that changed since they were last set (at most one call per type)."""
        for block in self.input_blocks:
            block.flush()

    def do_step(self, t, h):
        if h != self._h.value:
            self._h = c_double(h)
        status = self._do_step(self.component, c_double(t), self._h, 1)
        if status > 1:
            raise FmiCallError("fmi2DoStep", status)


class _InputBlock:
    """The inputs of one type of one instance that the stepping loop drives.

    Writers put values into ``pending`` (entries in the order of ``names``);
    :meth:`flush` sends the entries that differ from what was last sent in
    one ``fmi2SetReal`` / ``fmi2SetBoolean`` call. Entries never written
    (``None``) are not sent: the FMU keeps its start value.
    """

    def __init__(self, inst, names, kind):
        from fmpy.fmi2 import fmi2Boolean, fmi2Real, fmi2ValueReference
        self.names = list(names)
        self.index = {n: j for j, n in enumerate(self.names)}
        self.n = len(self.names)
        self.vrs = [inst.vars[n].valueReference for n in self.names]
        self.value_type = fmi2Real if kind == "Real" else fmi2Boolean
        self.all_vrs = (fmi2ValueReference * self.n)(*self.vrs)
        self.all_values = (self.value_type * self.n)()
        self.some_vrs = (fmi2ValueReference * self.n)()      # the first k entries: the k that changed
        self.some_values = (self.value_type * self.n)()
        self.call_name = "fmi2SetReal" if kind == "Real" else "fmi2SetBoolean"
        self.call = _c_function(inst, self.call_name)
        self.component = inst.component
        self.c_n = c_size_t(self.n)
        self.pending = [None] * self.n
        self.sent = [None] * self.n

    def flush(self):
        pending, sent = self.pending, self.sent
        if pending == sent:
            return
        changed = [j for j in range(self.n) if pending[j] is not None and pending[j] != sent[j]]
        if len(changed) == self.n:
            self.all_values[:] = pending
            status = self.call(self.component, self.all_vrs, self.c_n, self.all_values)
        elif changed:
            k = len(changed)
            self.some_vrs[:k] = [self.vrs[j] for j in changed]
            self.some_values[:k] = [pending[j] for j in changed]
            status = self.call(self.component, self.some_vrs, c_size_t(k), self.some_values)
        else:
            status = 0
        if status > 1:
            raise FmiCallError(self.call_name, status)
        self.sent = list(pending)


class _OutputBlock:
    """Outputs of one type of one instance, read with one ``fmi2GetReal`` / ``fmi2GetBoolean`` call.

    Every tuple of values read is also appended to ``log`` (the time series
    is assembled from it after the run).
    """

    def __init__(self, inst, names, kind):
        from fmpy.fmi2 import fmi2Boolean, fmi2Real, fmi2ValueReference
        self.names = list(names)
        self.index = {n: j for j, n in enumerate(self.names)}
        self.n = len(self.names)
        self.vr = (fmi2ValueReference * self.n)(*[inst.vars[n].valueReference for n in self.names])
        self.values = ((fmi2Real if kind == "Real" else fmi2Boolean) * self.n)()
        self.call_name = "fmi2GetReal" if kind == "Real" else "fmi2GetBoolean"
        self.call = _c_function(inst, self.call_name)
        self.component = inst.component
        self.c_n = c_size_t(self.n)
        self.pushes = []        # (destination _InputBlock, first, stop, getter of the source values)
        self.log = []

    def read_and_push(self):
        status = self.call(self.component, self.vr, self.c_n, self.values)
        if status > 1:
            raise FmiCallError(self.call_name, status)
        values = tuple(self.values)         # a tuple of numbers: the garbage collector skips it
        self.log.append(values)
        for block, first, stop, pick in self.pushes:
            block.pending[first:stop] = pick(values)


def _picker(indices):
    """values -> tuple of values[i] for i in indices (operator.itemgetter, always a tuple)."""
    from operator import itemgetter
    if len(indices) == 1:
        i = indices[0]
        return lambda values: (values[i],)
    return itemgetter(*indices)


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
        self.interrupted = False

    def _catch_sigint(self):
        """Replace the SIGINT handler by one that only notes the signal; returns the old one (or None)."""
        if threading.current_thread() is not threading.main_thread():
            return None
        old = signal.getsignal(signal.SIGINT)

        def note(signum, frame):
            self.interrupted = True
        signal.signal(signal.SIGINT, note)
        return signal.SIG_DFL if old is None else old

    # ------------------------------------------------------------------ logging callback
    def _make_callbacks(self):
        from ctypes import byref
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free

        def logger(component, instance_name, status, category, message):
            label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else status
            self.messages.append((instance_name.decode(errors="replace"), label, message.decode(errors="replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(cb))
            _PROXIED[:] = [cb]          # fmpy's proxy keeps this logger in one global: it must outlive the master
        except Exception:                               # pragma: no cover - fmpy without the proxy
            pass
        self._callbacks = cb
        return cb

    def last_message(self, instance):
        for inst, status, msg in reversed(self.messages):
            if inst == instance and status in ("error", "fatal", "discard", "warning"):
                return msg
        return None

    def failure_messages(self, instance, since=0):
        """The messages ``instance`` logged at discard, error or fatal status from ``since`` on, joined.

        pythonfmu's own line for an exception ("Fatal py exception encountered: [doStep]
        PyObject_CallMethod") is left out when the slave logged its reason itself.
        """
        found = [msg for inst, status, msg in self.messages[since:]
                 if inst == instance and status in ("discard", "error", "fatal")]
        own = [m for m in found if not m.startswith("Fatal py exception encountered")]
        found = own or found
        return " | ".join(found) if found else self.last_message(instance)

    # ------------------------------------------------------------------ run
    def run(self, unzip_dirs, progress=None):
        """Co-simulate; returns a Result (``failure`` set when it stopped early).

        Parameters
        ----------
        unzip_dirs : dict, instance -> folder of the extracted FMU
        progress : design.common.progress.ProgressBar or None
        """
        t_setup = time.perf_counter()
        cb = self._make_callbacks()
        times = self.t0 + self.h * np.arange(self.n_steps + 1)
        rows = 0
        failure = None
        instances = {}
        stage = "instantiate"
        current = None
        setup_time = wall = cpu = 0.0
        t_loop = cpu_loop = None
        froze = False
        t = self.t0
        mark = 0                    # index of the first message of the current communication point
        status = "completed"
        worst = {}                  # instance -> fmi2Status of a failed call (error, fatal)
        old_sigint = self._catch_sigint()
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
                                     ("fmi2EnterInitializationMode", lambda f: f.enterInitializationMode())):
                stage = stage_name
                for name, inst in instances.items():
                    current = name
                    call(inst.fmu)
            stage = "plan"
            current = None
            source_inputs = self._build_blocks(instances)
            order = [instances[name] for name in self.plan.order]
            # initialisation mode: every connected input gets its value at t_0, in dependency order
            stage = "initialisation mode"
            src = self.sources(self.t0)
            for block, j, source_name in source_inputs:
                block.pending[j] = src[source_name]
            for inst in order:
                current = inst.name
                inst.flush_inputs()
                for reader in inst.readers:
                    reader.read_and_push()
            for inst in order:              # inputs from instances later in the order
                current = inst.name
                inst.flush_inputs()
            for inst in order:
                for reader in inst.readers:
                    reader.log.clear()      # the time series starts with the first communication point
            stage = "fmi2ExitInitializationMode"
            for inst in order:
                current = inst.name
                inst.fmu.exitInitializationMode()
            h, n_steps, sources = self.h, self.n_steps, self.sources
            clock = time.perf_counter
            setup_time = clock() - t_setup
            # What exists now is not garbage: the collections the loop triggers skip it
            # (unless the host froze objects itself: then its choice stands).
            froze = gc.get_freeze_count() == 0
            if froze:
                gc.collect()        # garbage of earlier work is freed now, not frozen with the live objects
                gc.freeze()
            if self.interrupted:
                raise Interrupted()
            cpu_loop = time.process_time()
            t_loop = clock()
            messages = self.messages
            for k in range(n_steps + 1):
                t = float(times[k])
                stage = "communication point"
                mark = len(messages)
                src = sources(t)
                for block, j, source_name in source_inputs:
                    block.pending[j] = src[source_name]
                for inst in order:
                    current = inst.name
                    c0 = clock()
                    inst.flush_inputs()
                    for reader in inst.readers:
                        reader.read_and_push()
                    inst.cost += clock() - c0
                rows = k + 1
                if k == n_steps:
                    break
                stage = "fmi2DoStep"
                for inst in order:
                    current = inst.name
                    c0 = clock()
                    inst.flush_inputs()
                    inst.do_step(t, h)
                    inst.cost += clock() - c0
                if progress is not None:
                    progress.update()
                if self.interrupted:
                    raise Interrupted()
            wall = clock() - t_loop
            cpu = time.process_time() - cpu_loop
        except Exception as err:   # an FMU call failed or SIGINT came: keep what was logged, say why
            wall = time.perf_counter() - t_loop if t_loop is not None else 0.0
            cpu = time.process_time() - cpu_loop if cpu_loop is not None else 0.0
            if t_loop is None:
                setup_time = time.perf_counter() - t_setup
            if isinstance(err, Interrupted):
                status = "interrupted"
                failure = f"interrupted (SIGINT) at t = {t:.6g} s"
            else:
                status = "failed"
                if isinstance(err, FmiCallError):
                    stage = err.call
                code = getattr(err, "status", None)         # FmiCallError and fmpy's FMICallException
                if current and code in (FMI2_ERROR, FMI2_FATAL):
                    worst[current] = code
                msg = self.failure_messages(current, mark if t_loop is not None else 0) if current else None
                detail = msg or f"{type(err).__name__}: {err}"
                detail = detail.removeprefix(f"{current}: ")
                failure = f"{current}: {stage} at t = {t:.6g} s failed: {detail}"
        finally:
            if froze:
                gc.unfreeze()
            closing = self._close(instances, worst)
            if old_sigint is not None:
                signal.signal(signal.SIGINT, old_sigint)
            self._callbacks = None          # the logger closure refers to this master: no cycle outlives the run
        if status == "completed" and self.interrupted:      # SIGINT during the clean-up of a finished run
            status, failure = "interrupted", f"interrupted (SIGINT) at t = {t:.6g} s"
        steps = max(rows - 1, 1)
        cost = {name: inst.cost / steps for name, inst in instances.items()}
        columns, data = self._time_series(instances, rows)
        return Result(time=times[:rows], columns=columns, data=data, failure=failure, wall_time=wall,
                      cpu_time=cpu, setup_time=setup_time, step_cost=cost, messages=list(self.messages),
                      status=status, closing=closing)

    @staticmethod
    def _close(instances, worst):
        """End every instance as FMI 2.0 allows after its last status; returns {instance: what was done}."""
        closing = {}
        for name, inst in instances.items():
            code = worst.get(name)
            if code == FMI2_FATAL:          # no further call of any kind reaches this FMU
                closing[name] = "no call after fmi2Fatal"
                continue
            if code != FMI2_ERROR:
                try:
                    inst.fmu.terminate()
                except Exception:
                    pass
            try:
                inst.fmu.freeInstance()
            except Exception:
                pass
            closing[name] = "freed (after fmi2Error)" if code == FMI2_ERROR else "terminated and freed"
        return closing

    def _build_blocks(self, instances):
        """Create every instance's input and output blocks and the pushes between them.

        Returns
        -------
        list of (_InputBlock, index, source name): the inputs the master's sources drive
        """
        w = self.wiring
        kinds = ("Real", "Boolean")
        # inputs per destination and type: sources first, then connections grouped by source instance
        for name in self.plan.order:
            inst = instances[name]
            for kind in kinds:
                names = [p.variable for p in w.sources if p.instance == name and inst.vars[p.variable].type == kind]
                for src in self.plan.order:
                    names += [c.dst.variable for c in w.connections if c.dst.instance == name and c.src.instance == src
                              and inst.vars[c.dst.variable].type == kind]
                bad = [p.variable for p in w.sources if p.instance == name and inst.vars[p.variable].type not in kinds]
                bad += [c.dst.variable for c in w.connections if c.dst.instance == name
                        and inst.vars[c.dst.variable].type not in kinds]
                if bad:
                    raise ValueError(f"{name}.{bad[0]}: only Real and Boolean signals can be connected")
                block = _InputBlock(inst, names, kind) if names else None
                if kind == "Real":
                    inst.real_inputs = block
                else:
                    inst.bool_inputs = block
            inst.input_blocks = tuple(b for b in (inst.real_inputs, inst.bool_inputs) if b is not None)
        # outputs read at each point: connected or logged
        for name in self.plan.order:
            inst = instances[name]
            read = [c.src.variable for c in w.connections if c.src.instance == name]
            read += [port.variable for _, port in w.logs if port.instance == name]
            read = list(dict.fromkeys(read))
            other = [v for v in read if inst.vars[v].type not in kinds]
            if other:
                raise ValueError(f"{name}.{other[0]}: only Real and Boolean signals can be connected or logged")
            inst.readers = []
            for kind in kinds:
                names = [v for v in read if inst.vars[v].type == kind]
                if not names:
                    continue
                reader = _OutputBlock(inst, names, kind)
                for dst in self.plan.order:
                    block = instances[dst].real_inputs if kind == "Real" else instances[dst].bool_inputs
                    conns = [c for c in w.connections if c.src.instance == name and c.dst.instance == dst
                             and instances[dst].vars[c.dst.variable].type == kind]
                    if conns:
                        first = block.index[conns[0].dst.variable]
                        reader.pushes.append((block, first, first + len(conns),
                                              _picker([reader.index[c.src.variable] for c in conns])))
                inst.readers.append(reader)
        sources = []
        for port, source_name in w.sources.items():
            inst = instances[port.instance]
            block = inst.real_inputs if inst.vars[port.variable].type == "Real" else inst.bool_inputs
            sources.append((block, block.index[port.variable], source_name))
        return sources

    def _time_series(self, instances, rows):
        """(columns, data (rows, n_columns)) of the logged signals from the outputs read at each point."""
        columns = [c for c, _ in self.wiring.logs]
        data = np.full((rows, len(columns)), np.nan)
        for col, (_, port) in enumerate(self.wiring.logs):
            inst = instances.get(port.instance)
            for reader in (inst.readers if inst is not None else []):
                if port.variable in reader.index and rows:
                    j = reader.index[port.variable]
                    data[:, col] = [values[j] for values in reader.log[:rows]]
        return columns, data


def port(text):
    """'instance.variable' -> Port (convenience for building wirings)."""
    return Port.parse(text)
