"""Fixed-step co-simulation master over fmpy's FMI 2.0 and FMI 3.0 co-simulation interfaces.

Algorithm (communication step h, points t_k = t_0 + k h, k = 0..N)
------------------------------------------------------------------
Set-up (initialisation as the FMI standard has it): instantiate every FMU,
set the parameters and the constant inputs, enter initialisation mode on
every FMU (FMI 2.0: ``fmi2SetupExperiment(t_0)`` then
``fmi2EnterInitializationMode``; FMI 3.0: ``fmi3EnterInitializationMode``
with start time t_0); then, still in initialisation mode, every input a
connection or a master source determines is set: the sources of t_0 first,
then for each instance in the plan's order its outputs are read (their
initial values, computed from the parameters and the inputs set so far) and
passed on at once to the inputs they drive, so that an instance's inputs
from instances before it in the order are set before its outputs are read
and those from instances after it (no direct feedthrough: the wiring check
refuses loops) before it leaves initialisation mode. Only then every FMU
leaves initialisation mode, so each one leaves it at the state its
parameters and its inputs at t_0 imply (the filter bank at ``w = P x(t_0)``
and its nominal actuators at the measured ones, the controller at rest
about its ``trim.*`` parameters).

At each communication point t_k:

1. the master-computed sources (reference commands) of t_k are set on the
   instances they drive, when they differ from those of t_k-1 (one set call
   per instance);
2. for each instance in the plan's order (every instance after the
   instances feeding its direct-feedthrough inputs, see
   :mod:`harness.wiring`): its outputs at t_k are read with one get call
   per type, and each destination instance gets the values it takes from
   them with one set call per type (an FMI input keeps its value until it
   is set again);
3. the point is logged (every output read at t_k);
4. if k < N, every instance steps from t_k to t_k+1 (``fmi2DoStep`` /
   ``fmi3DoStep``). The inputs stay as set at t_k over the whole step
   (zero-order hold).

So outputs are propagated in dependency (Gauss-Seidel) order *within* a
communication point, which resolves direct feedthrough (a controller's D
term, the aircraft's fault feedthrough) exactly at t_k, while the steps
themselves are Jacobi: every FMU advances from t_k to t_k+1 on inputs of
t_k, and no FMU sees another's output at t_k+1 before its own step. An
algebraic loop is refused by the wiring check.

Cost: the stepping loop makes, per point, one get call per instance and
type, one set call per connected pair of instances and type, and one step
call per instance, through the FMU's C functions directly (fmpy's wrappers
are used for the set-up only), with arguments made once before the loop:
an instance's outputs are read into one buffer, ordered so that the values
each destination takes from it are one contiguous slice, and the set call
of that destination reads them from there, so no value passes through
Python; the buffer is copied into the run's log with one ``memmove``. The
reference commands are evaluated over the whole time grid before the loop
(``source_table``, or ``sources`` called at each point during the
set-up). The objects that exist when the loop starts are frozen for the
garbage collector (``gc.freeze``, after one full collection so that no
garbage of earlier work is frozen and kept) until it ends.
:attr:`Result.step_cost` gives each instance's share, timed on one
communication point in :data:`COST_SAMPLE` (the clock calls would cost as
much as a native FMU's step if every point were timed).

A failure (an FMU returning Discard, Error or Fatal, an exception) stops
the run; everything logged up to the last complete point is kept, and
:attr:`Result.failure` says which FMU failed, in which call, at what time,
and the messages that FMU logged at discard, error or fatal status during
the failing communication point, in full. An FMI 3.0 FMU whose
``fmi3DoStep`` asks to terminate the simulation, or returns early, stops
the run the same way (the master has no event handling). Clean-up follows
the standard: an FMU that returned Fatal gets no further call (not even
free instance); one that returned Error is freed without terminate; every
other FMU is terminated and freed.

Reuse (:class:`InstancePool`): a master given a pool takes its instances
from it and gives them back after the run instead of freeing them: each one
is terminated and reset (``fmi2Terminate`` + ``fmi2Reset``, ``fmi3Terminate``
+ ``fmi3Reset``), which puts it back in the instantiated state with its
start values, so the next run sets its parameters and initialises it as a
fresh instance. An instance whose run failed (Discard, Error, Fatal) or
whose reset failed is freed (or, after Fatal, left alone) and not kept. A
campaign worker loads each FMU once and runs thousands of scenarios on it.

SIGINT (Ctrl-C) or SIGTERM during :meth:`Master.run` (in the main thread) does not
raise inside an FMU: the master's handler only notes it, the loop stops at
the next communication point, the FMUs are terminated and freed, and the
Result has ``status == "interrupted"`` with everything logged so far.
"""
import gc
import signal
import threading
import time
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p, memmove, sizeof
from dataclasses import dataclass, field

import numpy as np

from harness.signals import STOP_SIGNALS, signal_name
from harness.wiring import Port


#: The callbacks last given to fmpy's logger proxy (``fmpy.logging.addLoggerProxy``): the proxy stores their
#: logger in a process-wide global and every fmpy FMU instantiated later with fmpy's default callbacks logs
#: through it, so it is kept alive here after its master is gone (freed, it crashed the next FMU that logged).
_PROXIED = []

#: One communication point in COST_SAMPLE (the first, then every COST_SAMPLE-th) is timed per instance.
COST_SAMPLE = 32

#: The kind of value the master moves for each variable type of FMI 2.0 and FMI 3.0 (as fmpy names them).
KIND_OF_TYPE = {"Real": "Real", "Float64": "Real", "Boolean": "Boolean",
                "Integer": "Integer", "Enumeration": "Integer", "Int32": "Integer"}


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
    step_cost : dict, instance -> mean wall time of its step + get/set calls per communication point, s
        (timed on one point in COST_SAMPLE)
    messages : list of (instance, status, message) the FMUs logged
    status : "completed", "failed" or "interrupted" (SIGINT or SIGTERM)
    closing : dict, instance -> how it was closed ("terminated and freed", "freed (after fmi2Error)",
        "no call after fmi2Fatal"; fmi3... for an FMI 3.0 FMU)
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
FMI_ERROR, FMI_FATAL = 3, 4


class Interrupted(Exception):
    """SIGINT arrived during a run (raised by the master between communication points)."""


class FmiCallError(RuntimeError):
    """An FMI function of the stepping loop returned Discard, Error or Fatal (or asked to stop)."""

    def __init__(self, call, status, detail=None, instance=None):
        label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else str(status)
        prefix = call[:4] if call.startswith("fmi") else "fmi2"
        super().__init__(detail or f"{call} returned {prefix}{label.capitalize()}")
        self.call = call
        self.status = status
        self.instance = instance            # the instance's name, when the loop knows it


def _c_library(path):
    """The FMU's library opened a second time as a ``ctypes.PyDLL``, for the stepping loop.

    Its functions are called without declared argument types (fmpy's
    functions and their declarations stay as they are): the loop passes
    ready-made ctypes objects, which spares ctypes converting every argument
    at every call (about 1 us per call with an array); and a PyDLL function
    keeps the interpreter lock during the call: a pythonfmu FMU, which runs
    in this interpreter, then does not have to take it back, and the master
    runs no other Python thread that could want it meanwhile.
    """
    from ctypes import PyDLL
    return PyDLL(path)


class _Instance:
    """One FMU instance: fmpy's FMU2Slave / FMU3Slave for the set-up, its C functions for the stepping loop.

    Attributes of the loop
    ----------------------
    version : 2 or 3
    component : c_void_p, the fmi2Component / fmi3Instance
    get_call, set_call : dict, kind ("Real", "Boolean") -> (C function, its name)
    value_type : dict, kind -> ctypes type of one value
    step_args : tuple, the arguments of the step call after (component, t, h)
    """

    def __init__(self, name, path, md, unzip_dir, master):
        self.name = name
        self.md = md
        self.unzip_dir = unzip_dir
        self.version = 3 if str(md.fmiVersion).startswith("3") else 2
        self.vars = {v.name: v for v in md.modelVariables}
        ident = md.coSimulation.modelIdentifier
        if self.version == 2:
            from fmpy.fmi2 import FMU2Slave
            from fmus.pythonfmu.host_exit import finalize_at_exit
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=ident, instanceName=name)
            finalize_at_exit(self.fmu.dll)      # a pythonfmu binary: no abort at exit (fmus.pythonfmu.host_exit)
            self.fmu.instantiate(callbacks=master.fmi2_callbacks(), loggingOn=True)
        else:
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate(loggingOn=True, logMessage=master.fmi3_logger(name))
        self.prefix = f"fmi{self.version}"
        self.component = c_void_p(self.fmu.component)
        library = _c_library(self.fmu.dll._name)

        def c_function(call):
            f = library[call]
            f.argtypes = None
            f.restype = c_int
            return f, call
        if self.version == 2:
            self.get_call = {"Real": c_function("fmi2GetReal"), "Boolean": c_function("fmi2GetBoolean")}
            self.set_call = {"Real": c_function("fmi2SetReal"), "Boolean": c_function("fmi2SetBoolean")}
            self.value_type = {"Real": c_double, "Boolean": c_int}
            self.step_args = (1,)                               # noSetFMUStatePriorToCurrentPoint
        else:
            self.get_call = {"Real": c_function("fmi3GetFloat64"), "Boolean": c_function("fmi3GetBoolean")}
            self.set_call = {"Real": c_function("fmi3SetFloat64"), "Boolean": c_function("fmi3SetBoolean")}
            self.value_type = {"Real": c_double, "Boolean": c_bool}
            # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            self.step_flags = (c_bool(False), c_bool(False), c_bool(False), c_double(0.0))
            self.step_args = (c_bool(True),) + tuple(byref(f) for f in self.step_flags)
        self.step_call = c_function(f"{self.prefix}DoStep")
        self.cost = 0.0

    def kind(self, variable):
        return KIND_OF_TYPE.get(self.vars[variable].type)

    def set_values(self, names, values):
        """Set named variables of any type (set-up: parameters and constants)."""
        groups = {"Real": [], "Boolean": [], "Integer": []}
        for n, v in zip(names, values):
            kind = self.kind(n)
            if kind is None:
                raise ValueError(f"{self.name}.{n}: variables of type {self.vars[n].type} cannot be set")
            convert = float if kind == "Real" else bool if kind == "Boolean" else int
            groups[kind].append((self.vars[n].valueReference, convert(v)))
        setters = ({"Real": self.fmu.setReal, "Boolean": self.fmu.setBoolean, "Integer": self.fmu.setInteger}
                   if self.version == 2 else
                   {"Real": self.fmu.setFloat64, "Boolean": self.fmu.setBoolean, "Integer": self.fmu.setInt32})
        for kind, pairs in groups.items():
            if pairs:
                setters[kind]([r for r, _ in pairs], [v for _, v in pairs])

    def enter_initialization_mode(self, start_time):
        """(name of the FMI call, its result) for a failure message; FMI 2.0 sets up the experiment first."""
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time)

    def loop_call(self, call, *args):
        """A call of the stepping loop: (C function, arguments, name of the call, this instance)."""
        f, name = call
        return (f, (self.component,) + args, name, self)

    def check_step_flags(self):
        """FmiCallError when an FMI 3.0 step asked to terminate or returned early (the master cannot follow)."""
        if self.version == 3:
            _, terminate, early, last = self.step_flags
            if terminate.value:
                raise FmiCallError("fmi3DoStep", FMI_ERROR, "fmi3DoStep asked to terminate the simulation")
            if early.value:
                raise FmiCallError("fmi3DoStep", FMI_ERROR,
                                   f"fmi3DoStep returned early at t = {last.value:.6g} s (this master does not "
                                   "handle early return)")


class _OutputBuffer:
    """The outputs of one type of one instance read at each point, into one buffer the set calls read from.

    ``names`` is the order of the buffer: for each destination instance the
    variables it takes from this one, in the order of its inputs (a variable
    feeding two destinations is read twice), then the logged variables read
    for nothing else. ``index`` gives the first position of each variable.
    """

    def __init__(self, inst, names, kind, rows, logged=None):
        self.inst = inst
        self.kind = kind
        self.names = list(names)
        self.index = {}
        for j, n in enumerate(self.names):
            self.index.setdefault(n, j)
        #: the variables of this buffer in the run's time series (None: all); a buffer with none is not logged
        self.logged_names = set(self.names) if logged is None else set(logged) & set(self.names)
        self.n = len(self.names)
        self.value_type = inst.value_type[kind]
        self.values = (self.value_type * self.n)()
        self.vrs = (c_uint * self.n)(*[inst.vars[n].valueReference for n in self.names])
        self.get = inst.loop_call(inst.get_call[kind], *self.value_args(inst, self.vrs, self.n, self.values))
        self.row_bytes = self.n * sizeof(self.value_type)
        # row k: the values read at t_k (only for a buffer holding a logged variable)
        self.log = (self.value_type * (self.n * rows))() if self.logged_names else None

    @staticmethod
    def value_args(inst, vrs, n, values):
        """The arguments of a get/set call after the instance: (vrs, nvr, values), and nValues in FMI 3.0
        (= nvr, every variable a scalar)."""
        return (vrs, c_size_t(n), values) if inst.version == 2 else (vrs, c_size_t(n), values, c_size_t(n))

    def set_from(self, dst, dst_names, first):
        """The set call of ``dst``'s inputs ``dst_names`` from this buffer's entries first.. (one per name)."""
        m = len(dst_names)
        vrs = (c_uint * m)(*[dst.vars[n].valueReference for n in dst_names])
        values = byref(self.values, first * sizeof(self.value_type))
        return dst.loop_call(dst.set_call[self.kind], *self.value_args(dst, vrs, m, values))

    def logged(self, rows):
        """ndarray (rows, n) of the values read at the first ``rows`` points: a view of the log, in its
        type (float64, int32 or bool; the caller converts the columns it takes)."""
        dtype = np.float64 if self.kind == "Real" else (np.int32 if self.value_type is c_int else np.bool_)
        data = np.frombuffer(self.log, dtype=dtype, count=rows * self.n)
        return data.reshape(rows, self.n)


class _SourceInputs:
    """The inputs of one type of one instance that the master's sources drive, with their values at every point.

    ``table`` holds row k, the values at t_k; ``changes`` the points at which a
    row differs from the one before (and 0), where the set call is made.
    """

    def __init__(self, inst, kind, names, columns):
        self.inst = inst
        self.names = list(names)
        n = len(self.names)
        value_type = inst.value_type[kind]
        table = np.column_stack([np.asarray(c, dtype=float) for c in columns])     # (rows, n)
        changed = np.ones(len(table), dtype=bool)
        changed[1:] = np.any(table[1:] != table[:-1], axis=1)
        self.changes = set(np.flatnonzero(changed).tolist())
        self.rows = [(value_type * n)(*(bool(v) if kind == "Boolean" else float(v) for v in row))
                     if changed[k] else None for k, row in enumerate(table)]
        self.values = (value_type * n)()
        self.row_bytes = n * sizeof(value_type)
        vrs = (c_uint * n)(*[inst.vars[v].valueReference for v in self.names])
        self.set = inst.loop_call(inst.set_call[kind], *_OutputBuffer.value_args(inst, vrs, n, self.values))

    def load(self, k):
        """Put the values of point k in the buffer the set call reads (only where they changed)."""
        memmove(self.values, self.rows[k], self.row_bytes)


def _call(entry):
    """Make one loop call; FmiCallError when it returns Discard, Error or Fatal."""
    f, args, name, inst = entry
    status = f(*args)
    if status > 1:
        raise FmiCallError(name, status, instance=inst.name)


def _calls(entries):
    """Make the loop calls ``entries`` (C function, arguments, call name, _Instance) in order."""
    for f, args, name, inst in entries:
        status = f(*args)
        if status > 1:
            raise FmiCallError(name, status, instance=inst.name)


def _calls_timed(entries, clock):
    """:func:`_calls`, each call's time added to its instance's ``cost``."""
    for f, args, name, inst in entries:
        c0 = clock()
        status = f(*args)
        inst.cost += clock() - c0
        if status > 1:
            raise FmiCallError(name, status, instance=inst.name)


def _steps(step_calls, t, h):
    """Every instance's step from ``t`` (c_double) by ``h`` (c_double), in order."""
    for f, component, rest, name, inst in step_calls:
        status = f(component, t, h, *rest)
        if status > 1:
            raise FmiCallError(name, status, instance=inst.name)


def _steps_timed(step_calls, t, h, clock):
    """:func:`_steps`, each step's time added to its instance's ``cost``."""
    for f, component, rest, name, inst in step_calls:
        c0 = clock()
        status = f(component, t, h, *rest)
        inst.cost += clock() - c0
        if status > 1:
            raise FmiCallError(name, status, instance=inst.name)


def _freeze_live_objects():
    """Freeze what exists now for the garbage collector (the collections the loop triggers skip it), after
    one full collection (garbage of earlier work is freed, not frozen); True when frozen. A host that froze
    objects itself keeps its choice (False)."""
    if gc.get_freeze_count() != 0:
        return False
    gc.collect()
    gc.freeze()
    return True


@dataclass
class _RunState:
    """Where a run is and what it has so far (the failure message and the Result are made from it).

    t : float, s, the current communication point; stage : str, the call or phase under way; current :
    str or None, the instance it concerns; mark : int, index of the first message of the current point;
    rows : int, complete points logged; sampled : int, points timed; instances : dict name -> _Instance;
    worst : dict name -> FMI_ERROR / FMI_FATAL of a failed call; buffers : list of _OutputBuffer;
    in_loop : bool, the stepping loop has started; setup_time, wall, cpu : float, s.
    """
    t: float
    stage: str = "instantiate"
    current: object = None
    mark: int = 0
    rows: int = 0
    sampled: int = 0
    instances: dict = field(default_factory=dict)
    worst: dict = field(default_factory=dict)
    buffers: list = field(default_factory=list)
    in_loop: bool = False
    status: str = "completed"
    failure: object = None
    setup_time: float = 0.0
    wall: float = 0.0
    cpu: float = 0.0


class _LoopCalls:
    """The calls of a communication point, made once before the loop.

    source_at : dict point -> the _SourceInputs whose values change there; point_calls : list of loop calls
    (get calls, each followed by the set calls its outputs drive); step_calls : list of (C function,
    component, arguments after (t, h), call name, _Instance) in plan order; fmi3_flags : list of
    (terminateSimulation, earlyReturn, _Instance) of the FMI 3.0 instances; logs : list of (log buffer,
    bytes per row, values buffer); order : list of _Instance in plan order.
    """

    def __init__(self, source_blocks, point_calls, buffers, order):
        self.source_at = {}
        for block in source_blocks:
            for k in block.changes:
                self.source_at.setdefault(k, []).append(block)
        self.point_calls = point_calls
        self.order = order
        self.step_calls = [(inst.step_call[0], inst.component, inst.step_args, inst.step_call[1], inst)
                           for inst in order]
        self.fmi3_flags = [(inst.step_flags[1], inst.step_flags[2], inst) for inst in order if inst.version == 3]
        self.logs = [(b.log, b.row_bytes, b.values) for b in buffers if b.log is not None]


class InstancePool:
    """FMU instances kept between the runs of one process, reset instead of freed (see the module docstring).

    One pool serves one thread at a time. The instances log into
    :attr:`messages` (the callbacks given at instantiation are the pool's,
    so they outlive any master); a master using the pool clears it at the
    start of each run.

    Attributes
    ----------
    messages : list of (instance, status, message)
    idle : dict, (instance name, extracted FMU folder) -> list of _Instance ready for a run
    instantiated, reused : int, instances made and runs served by a reset instance
    """

    def __init__(self):
        self.messages = []
        self.idle = {}
        self._fmi2_callbacks = self._python_logger = None
        self.instantiated = 0
        self.reused = 0

    def fmi2_callbacks(self):
        """The callbacks of every FMI 2.0 instance of the pool (made once; they live as long as the pool)."""
        if self._fmi2_callbacks is None:
            self._fmi2_callbacks, self._python_logger = _fmi2_callbacks(self.messages)
        return self._fmi2_callbacks

    def route_logs(self):
        """Make fmpy's process-wide logger proxy this pool's logger again (another master may have taken it)."""
        from fmpy.fmi2 import fmi2CallbackFunctions
        if self._fmi2_callbacks is not None:
            cb = fmi2CallbackFunctions()
            cb.logger = self._python_logger
            _route_fmi2_logs(cb)

    def take(self, name, path, md, unzip_dir, master):
        """An instance of the FMU ``path`` named ``name``: a reset one if the pool has one, else a new one."""
        free = self.idle.get((name, unzip_dir))
        if free:
            self.reused += 1
            return free.pop()
        self.instantiated += 1
        return _Instance(name, path, md, unzip_dir, master)

    def give_back(self, inst):
        """Terminate and reset ``inst`` and keep it; returns how it was closed (freed when the reset fails)."""
        try:
            inst.fmu.terminate()
            inst.fmu.reset()
        except Exception:
            try:
                inst.fmu.freeInstance()
            except Exception:
                pass
            return f"freed ({inst.prefix}Reset failed)"
        inst.cost = 0.0
        self.idle.setdefault((inst.name, inst.unzip_dir), []).append(inst)
        return f"terminated and reset ({inst.prefix}Reset, kept for the next run)"

    def close(self):
        """Free every idle instance (each is in the instantiated state after its reset)."""
        for insts in self.idle.values():
            for inst in insts:
                try:
                    inst.fmu.freeInstance()
                except Exception:
                    pass
        self.idle.clear()


def _fmi2_callbacks(messages):
    """(fmi2CallbackFunctions, its Python logger): the logger appends (instance, status, message) to ``messages``.

    fmpy's logger proxy (``fmpy.logging.addLoggerProxy``) formats a message
    in C and passes it to one process-wide logger, the one registered last
    (:meth:`InstancePool.route_logs` registers a pool's again).
    """
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy import calloc, free

    def logger(component, instance_name, status, category, message):
        label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else status
        messages.append((instance_name.decode(errors="replace"), label, message.decode(errors="replace")))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    python_logger = cb.logger
    _route_fmi2_logs(cb)
    return cb, python_logger


def _route_fmi2_logs(cb):
    """Register ``cb``'s logger with fmpy's proxy (the process-wide one from now on); kept alive in _PROXIED."""
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(cb))
        _PROXIED.append(cb)         # fmpy's proxy keeps this logger in one global: it must outlive the master
        del _PROXIED[:-8]
    except Exception:                               # pragma: no cover - fmpy without the proxy
        pass


class Master:
    """Runs a checked wiring.

    Parameters
    ----------
    wiring : harness.wiring.Wiring
    plan : harness.wiring.Plan (from check_wiring)
    model_descriptions : dict, instance -> fmpy ModelDescription (FMI 2.0 or 3.0)
    step_size : float, s
    n_steps : int
    start_time : float, s
    sources : callable t -> dict {source name: value}, the master-computed inputs, or None
    source_table : dict {source name: ndarray (n_steps + 1,)}, their values at the communication points
        (instead of ``sources``: a vectorised evaluation is cheaper than one call per point)
    pool : InstancePool or None, where the instances come from and go back to (reset) after the run;
        None: instantiated for this run and freed after it
    """

    def __init__(self, wiring, plan, model_descriptions, step_size, n_steps, start_time=0.0, sources=None,
                 source_table=None, pool=None):
        self.wiring = wiring
        self.plan = plan
        self.mds = model_descriptions
        self.h = float(step_size)
        self.n_steps = int(n_steps)
        self.t0 = float(start_time)
        self.sources = sources or (lambda t: {})
        self.source_table = source_table
        self.pool = pool
        self.messages = [] if pool is None else pool.messages
        self._callbacks = None
        self.interrupted = False

    def _catch_sigint(self):
        """Replace the SIGINT and SIGTERM handlers by ones that only note the signal (its number in
        ``self.interrupted``); returns {signal: old handler} ({} outside the main thread)."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        old = {}

        def note(signum, frame):
            self.interrupted = self.interrupted or signum
        for s in STOP_SIGNALS:
            previous = signal.getsignal(s)
            old[s] = signal.SIG_DFL if previous is None else previous
            signal.signal(s, note)
        return old

    # ------------------------------------------------------------------ logging callbacks
    def fmi2_callbacks(self):
        """The fmi2CallbackFunctions every FMI 2.0 instance of this run gets (made once; the pool's with a pool)."""
        if self.pool is not None:
            return self.pool.fmi2_callbacks()
        if self._callbacks is None:
            self._callbacks = _fmi2_callbacks(self.messages)[0]
        return self._callbacks

    def fmi3_logger(self, instance):
        """The logMessage callback of the FMI 3.0 instance ``instance`` (FMI 3.0 messages carry no instance name)."""
        messages = self.messages

        def log_message(environment, status, category, message):
            label = FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else status
            text = message.decode(errors="replace") if message else ""
            messages.append((instance, label, text))
        return log_message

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
    def _source_columns(self, times):
        """{source name: ndarray (n_points,)} of the master's sources at ``times``."""
        names = sorted(set(self.wiring.sources.values()))
        if self.source_table is not None:
            table = {}
            for name in names:
                if name not in self.source_table:
                    raise ValueError(f"source_table: no values for the source {name!r}")
                column = np.asarray(self.source_table[name], dtype=float)
                if column.shape != times.shape:
                    raise ValueError(f"source_table[{name!r}]: {column.shape[0] if column.ndim else 0} values, "
                                     f"expected one per communication point ({times.shape[0]})")
                table[name] = column
            return table
        rows = [self.sources(float(t)) for t in times]
        return {name: np.array([row[name] for row in rows], dtype=float) for name in names}

    def run(self, unzip_dirs, progress=None):
        """Co-simulate; returns a Result (``failure`` set when it stopped early).

        The parts, in order: :meth:`_instantiate`, :meth:`_set_up` (parameters, constant inputs, enter
        initialisation mode), :meth:`_initialise` (the calls of a point made once, the inputs of t_0 set,
        exit initialisation mode), :meth:`_step_loop`; a failure or a signal is described by
        :meth:`_failure`, and every instance is closed by :meth:`_close`.

        Parameters
        ----------
        unzip_dirs : dict, instance -> folder of the extracted FMU
        progress : design.common.progress.ProgressBar or None
        """
        t_setup = time.perf_counter()
        times = self.t0 + self.h * np.arange(self.n_steps + 1)
        state = _RunState(self.t0)
        froze = False
        old_signals = self._catch_sigint()
        if self.pool is not None:
            self.messages.clear()           # the pool's list: this run's messages only
            self.pool.route_logs()
        try:
            self._instantiate(state, unzip_dirs)
            self._set_up(state)
            calls = self._initialise(state, times)
            state.setup_time = time.perf_counter() - t_setup
            froze = _freeze_live_objects()
            if self.interrupted:
                raise Interrupted()
            self._step_loop(state, calls, times, progress)
        except Exception as err:   # an FMU call failed or SIGINT came: keep what was logged, say why
            if not state.in_loop:
                state.setup_time = time.perf_counter() - t_setup
            state.status, state.failure = self._failure(err, state)
        finally:
            if froze:
                gc.unfreeze()
            closing = self._close(state.instances, state.worst, self.pool if state.status == "completed" else None)
            for signum, handler in old_signals.items():
                signal.signal(signum, handler)
            self._callbacks = None          # made again for the next run
        if state.status == "completed" and self.interrupted:      # a signal during the clean-up of a finished run
            state.status, state.failure = "interrupted", self._interrupted_at(state.t)
        cost = {name: inst.cost / max(state.sampled, 1) for name, inst in state.instances.items()}
        columns, data = self._time_series(state.buffers, state.rows)
        return Result(time=times[:state.rows], columns=columns, data=data, failure=state.failure, wall_time=state.wall,
                      cpu_time=state.cpu, setup_time=state.setup_time, step_cost=cost, messages=list(self.messages),
                      status=state.status, closing=closing)

    def _instantiate(self, state, unzip_dirs):
        """Every instance of the plan, from the pool or new, into ``state.instances``."""
        state.stage = "instantiate"
        for name in self.plan.order:
            state.current = name
            if self.pool is not None:
                state.instances[name] = self.pool.take(name, self.wiring.fmus[name], self.mds[name], unzip_dirs[name],
                                                     self)
            else:
                state.instances[name] = _Instance(name, self.wiring.fmus[name], self.mds[name], unzip_dirs[name], self)

    def _set_up(self, state):
        """Parameters and constant inputs set on every instance, then every instance in initialisation mode."""
        state.stage = "set parameters"
        for name, inst in state.instances.items():
            state.current = name
            params = [(p.variable, v) for p, v in self.wiring.parameters.items() if p.instance == name]
            consts = [(p.variable, v) for p, v in self.wiring.constants.items() if p.instance == name]
            if params or consts:
                inst.set_values([n for n, _ in params + consts], [v for _, v in params + consts])
        for name, inst in state.instances.items():
            state.current = name
            state.stage = "fmi2SetupExperiment" if inst.version == 2 else "fmi3EnterInitializationMode"
            inst.enter_initialization_mode(self.t0)

    def _initialise(self, state, times):
        """The calls of a communication point made once (:class:`_LoopCalls`); in initialisation mode every
        connected input gets its value at t_0, in dependency order; then every instance leaves it."""
        state.stage = "plan"
        state.current = None
        source_blocks, point_calls, state.buffers = self._build_calls(state.instances, times)
        calls = _LoopCalls(source_blocks, point_calls, state.buffers, [state.instances[n] for n in self.plan.order])
        state.stage = "initialisation mode"
        for block in calls.source_at.get(0, ()):
            state.current = block.inst.name
            block.load(0)
            _call(block.set)
        for entry in point_calls:
            state.current = entry[3].name
            _call(entry)
        for inst in calls.order:
            state.current = inst.name
            state.stage = f"{inst.prefix}ExitInitializationMode"
            inst.fmu.exitInitializationMode()
        return calls

    def _step_loop(self, state, calls, times, progress):
        """The communication points t_0..t_N (see the module docstring): the sources, the outputs passed on,
        the log, the steps; one point in COST_SAMPLE timed per instance. Where it stopped goes into ``state``."""
        h, n_steps = c_double(self.h), self.n_steps
        clock = time.perf_counter
        source_at, point_calls, step_calls, fmi3, logs = (calls.source_at, calls.point_calls, calls.step_calls,
                                                          calls.fmi3_flags, calls.logs)
        messages = self.messages
        update_every = 64
        sampled = rows = mark = 0
        t, stage = float(times[0]), "communication point"
        state.in_loop = True
        cpu_loop = time.process_time()
        t_loop = clock()
        try:
            for k in range(n_steps + 1):
                t = float(times[k])
                stage = "communication point"
                mark = len(messages)
                changed = source_at.get(k)
                if changed is not None:
                    for block in changed:
                        block.load(k)
                        _call(block.set)
                timed = k % COST_SAMPLE == 0
                if timed:
                    sampled += 1
                    _calls_timed(point_calls, clock)
                else:
                    _calls(point_calls)
                for log, row_bytes, values in logs:
                    memmove(byref(log, k * row_bytes), values, row_bytes)
                rows = k + 1
                if k == n_steps:
                    break
                stage = "doStep"
                if timed:
                    _steps_timed(step_calls, c_double(t), h, clock)
                else:
                    _steps(step_calls, c_double(t), h)
                for terminate, early, inst in fmi3:
                    if terminate.value or early.value:
                        state.current = inst.name
                        inst.check_step_flags()
                if progress is not None and (k + 1) % update_every == 0:
                    progress.update(update_every)
                if self.interrupted:
                    raise Interrupted()
            if progress is not None and n_steps % update_every:
                progress.update(n_steps % update_every)
        finally:
            state.wall = clock() - t_loop
            state.cpu = time.process_time() - cpu_loop
            state.t, state.stage, state.mark, state.rows, state.sampled = t, stage, mark, rows, sampled

    def _failure(self, err, state):
        """(status, failure message) of a run stopped by ``err``; ``state.worst`` notes an Error or Fatal status."""
        if isinstance(err, Interrupted):
            return "interrupted", self._interrupted_at(state.t)
        stage, current = state.stage, state.current
        if isinstance(err, FmiCallError):
            stage = err.call
            current = err.instance or current
        elif stage == "doStep" and current in state.instances:
            stage = f"{state.instances[current].prefix}DoStep"
        code = getattr(err, "status", None)         # FmiCallError and fmpy's FMICallException
        if current and code in (FMI_ERROR, FMI_FATAL):
            state.worst[current] = code
        msg = self.failure_messages(current, state.mark if state.in_loop else 0) if current else None
        detail = msg or f"{type(err).__name__}: {err}"
        detail = detail.removeprefix(f"{current}: ")
        return "failed", f"{current}: {stage} at t = {state.t:.6g} s failed: {detail}"

    def _interrupted_at(self, t):
        return f"interrupted ({signal_name(self.interrupted)}) at t = {t:.6g} s"

    @staticmethod
    def _close(instances, worst, pool=None):
        """End every instance as the FMI standard allows after its last status; returns {instance: what was done}.

        With a pool (a run that completed), every instance is terminated, reset and given back to it."""
        closing = {}
        for name, inst in instances.items():
            if pool is not None:
                closing[name] = pool.give_back(inst)
                continue
            code = worst.get(name)
            if code == FMI_FATAL:           # no further call of any kind reaches this FMU
                closing[name] = f"no call after {inst.prefix}Fatal"
                continue
            if code != FMI_ERROR:
                try:
                    inst.fmu.terminate()
                except Exception:
                    pass
            try:
                inst.fmu.freeInstance()
            except Exception:
                pass
            closing[name] = f"freed (after {inst.prefix}Error)" if code == FMI_ERROR else "terminated and freed"
        return closing

    def _build_calls(self, instances, times):
        """The calls of a communication point, made once.

        Returns
        -------
        source_blocks : list of _SourceInputs, the inputs the master's sources drive
        point_calls : list of (C function, arguments, call name, _Instance), in order: each instance's
            get calls (plan order), each followed by the set calls of the inputs its outputs drive
        buffers : list of _OutputBuffer, every output buffer read at each point
        """
        w = self.wiring
        kinds = ("Real", "Boolean")
        rows = len(times)
        for c in w.connections:
            for port in (c.src, c.dst):
                if instances[port.instance].kind(port.variable) not in kinds:
                    raise ValueError(f"{port}: only Real and Boolean signals can be connected")
        for port in w.sources:
            if instances[port.instance].kind(port.variable) not in kinds:
                raise ValueError(f"{port}: only Real and Boolean signals can be driven by the master")
        for _, port in w.logs:
            if port.instance in instances and instances[port.instance].kind(port.variable) not in kinds:
                raise ValueError(f"{port}: only Real and Boolean signals can be logged")
        # the master's sources, per destination instance and kind
        columns = self._source_columns(times)
        source_blocks = []
        for name in self.plan.order:
            inst = instances[name]
            for kind in kinds:
                ports = [(p, s) for p, s in w.sources.items() if p.instance == name and inst.kind(p.variable) == kind]
                if ports:
                    source_blocks.append(_SourceInputs(inst, kind, [p.variable for p, _ in ports],
                                                       [columns[s] for _, s in ports]))
        # outputs read at each point: per destination the connected ones (contiguous), then the logged ones
        point_calls, buffers = [], []
        for name in self.plan.order:
            inst = instances[name]
            for kind in kinds:
                pairs = []                  # (destination, [(source variable, destination variable)])
                for dst in self.plan.order:
                    conns = [(c.src.variable, c.dst.variable) for c in w.connections
                             if c.src.instance == name and c.dst.instance == dst and inst.kind(c.src.variable) == kind]
                    if conns:
                        pairs.append((instances[dst], conns))
                names = [s for _, conns in pairs for s, _ in conns]
                logged = [p.variable for _, p in w.logs if p.instance == name and inst.kind(p.variable) == kind]
                names += [v for v in dict.fromkeys(logged) if v not in names]
                if not names:
                    continue
                buffer = _OutputBuffer(inst, names, kind, rows, logged)
                buffers.append(buffer)
                point_calls.append(buffer.get)
                first = 0
                for dst, conns in pairs:
                    point_calls.append(buffer.set_from(dst, [d for _, d in conns], first))
                    first += len(conns)
        return source_blocks, point_calls, buffers

    def _time_series(self, buffers, rows):
        """(columns, data (rows, n_columns)) of the logged signals from the outputs read at each point."""
        columns = [c for c, _ in self.wiring.logs]
        data = np.full((rows, len(columns)), np.nan)
        if not rows:
            return columns, data
        logged = {}
        for b in buffers:
            if b.log is None:
                continue
            block = b.logged(rows)
            for variable, j in b.index.items():
                if variable in b.logged_names:
                    logged.setdefault((b.inst.name, variable), (block, j))
        for col, (_, port) in enumerate(self.wiring.logs):
            found = logged.get((port.instance, port.variable))
            if found is not None:
                data[:, col] = found[0][:, found[1]]         # converted to float64 here, one column at a time
        return columns, data


def port(text):
    """'instance.variable' -> Port (convenience for building wirings)."""
    return Port.parse(text)
