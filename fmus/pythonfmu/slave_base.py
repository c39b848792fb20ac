"""Common base of the project's pythonfmu slaves: complete model descriptions and input checks.

pythonfmu 0.7.0 writes a minimal ``modelDescription.xml``: no units, no
``InitialUnknowns``, no output dependencies, a random ``guid`` and the build
time. :class:`ProjectSlave` fills in what FMI 2.0 asks for and what fmpy's
validation checks, and makes the description reproducible:

* every Real carries a ``unit`` and the units are declared in
  ``UnitDefinitions`` (SI base-unit exponents);
* ``ModelStructure/Outputs`` lists each output's direct-feedthrough inputs
  (``dependencies=""`` for an output that depends on no input, so a master
  can order the FMUs and find algebraic loops);
* ``ModelStructure/InitialUnknowns`` lists every output (all are
  ``initial="calculated"``) with the inputs and parameters it depends on;
* ``guid`` is a name-based UUID of the description and of every resource
  file (code and design artifacts), and ``generationDateAndTime`` is left
  out, so the same sources give the same FMU byte for byte.

A slave script derives from this class under the name ``Fmi2Slave``
(``from fmus.pythonfmu.slave_base import ProjectSlave as Fmi2Slave``) and must have a
module name and class name no other FMU uses: pythonfmu imports the script
by its module name, and two FMUs whose scripts share a name cannot be
loaded in one process.

Error status: pythonfmu 0.7.0 turns ``do_step() -> False`` into
``fmi2Discard`` and an exception into ``fmi2Fatal`` (the exception text is
lost: the binary logs only ``Fatal py exception encountered: [doStep]
PyObject_CallMethod``). Subclasses implement :meth:`ProjectSlave.step`;
the base's ``do_step`` (and its get/set methods) turn an exception nobody
expected (a diverging state leaving the atmosphere model's range, a bug)
into a logged fmi2Fatal message with the exception's type and text, then
fail through :meth:`ProjectSlave.fail_fatal` (references pinned as below).
Expected errors are not exceptions: a slave logs a one-line message at
``fmi2Error`` status naming the input or parameter, then returns False from ``do_step``
(the master sees ``fmi2Discard`` and the logged message); errors in the
set-up (bad parameters) log the message and raise (``fmi2Fatal``) through
:meth:`ProjectSlave.fail_setup`, which first pins the references pythonfmu
0.7.0 releases twice after an exception (:func:`pin_before_fatal`); without
that the host process crashes later in the garbage collector.
"""
import ctypes
import functools
import hashlib
import json
import math
import os
import sys
import uuid
import weakref
from operator import itemgetter
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

#: SI base-unit exponents of every unit the project's FMUs use (FMI 2.0 BaseUnit attributes).
UNITS = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
}

#: The project packages a slave may carry in its resources (checked against what is loaded).
PROJECT_PACKAGES = ("models", "design", "fmus")
MANIFEST = "project_code.json"
PROVENANCE = "provenance.json"          # resources file: aircraft data and design point (see fmus.components)
DEFAULT_EXPERIMENT = "default_experiment.json"  # resources file: start, stop, step of the default scenario
PROVENANCE_TOOL = "aircraft-lpv-fdi"    # VendorAnnotations/Tool name carrying it in the model description
_GUID_NAMESPACE = uuid.UUID("6b1d6f0e-3c55-5d38-9a7e-0d5a1a2b3c4d")

#: s, relative to max(1 s, |end of the last step|): how far a doStep's currentCommunicationPoint may be from
#: the end of the last step (the native runtime's RT_TIME_TOLERANCE).
STEP_TIME_TOLERANCE = 1e-9
#: The largest ``substeps`` parameter (RK4 steps per communication step) a slave accepts (the native runtime's
#: RT_MAX_SUBSTEPS).
MAX_SUBSTEPS = 100000
#: The declared bounds of every ``substeps`` parameter (``add_integer(..., **SUBSTEPS_BOUNDS)``).
SUBSTEPS_BOUNDS = {"min": 1, "max": MAX_SUBSTEPS}

CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
             "output": Fmi2Causality.output, "local": Fmi2Causality.local}


_COMPENSATED_FATALS = []     # instance names whose references were compensated, for tests


def pin_before_fatal(slave):
    """Take one more reference to what pythonfmu 0.7.0 releases twice after an exception.

    When a slave method raises, the binary's ``handle_py_exception``
    (``PySlaveInstance.cpp``) calls ``cleanPyObject()``, which releases the
    slave's class, the slave instance and its log queue but does not reset
    those pointers; ``fmi2FreeInstance`` later runs ``cleanPyObject()`` again
    and releases them a second time. The second release frees objects that
    are still in use and the process crashes later, typically in the
    garbage collector. Call this right before an exception leaves a slave
    method. The extra references are taken with ``Py_IncRef`` and not stored
    anywhere (a stored pointer would dangle once the binary has released the
    object twice): after both releases the counts are where a normal
    instance's are after ``fmi2FreeInstance``, and the instance is freed then.
    """
    for obj in (slave, type(slave), slave.binary_log_queue()):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
    _COMPENSATED_FATALS.append(slave.instance_name)


class InstanceLogQueue(list):
    """The log list pythonfmu's binary holds for one slave instance; freeing it releases the instance.

    pythonfmu 0.7.0's ``fmi2FreeInstance`` drops its references to the slave
    and to the list it drains the slave's log messages from
    (``_get_log_queue``) and calls no Python method. A slave is tied up in
    reference cycles (its variables' getters and setters are closures over
    it), so without help it would live on, with its plant, arrays and
    artifacts, until the garbage collector's next full collection: in a
    process with a large heap that can be hundreds of freed instances later.
    :meth:`ProjectSlave._get_log_queue` hands the binary an
    ``InstanceLogQueue`` whose only strong reference is the binary's (the
    slave keeps a weak proxy to log into); when the binary lets it go
    (``fmi2FreeInstance``, or ``fmi2Reset``, which replaces the instance) its
    ``__del__`` calls :meth:`ProjectSlave.release`, and the instance is freed
    there and then.
    """

    __slots__ = ("owner", "__weakref__")

    def __del__(self):
        owner, self.owner = self.owner, None
        if owner is not None:
            owner.release()


def keep_module_globals(namespace):
    """Take one more reference to a slave entry script's module globals; call it at the script's top level.

    Works around a reference-counting bug of pythonfmu 0.7.0's FMU binary
    (``findClass`` in ``PySlaveInstance.cpp``): at every ``fmi2Instantiate``
    it executes the entry script again with the module's globals
    (``PyModule_GetDict``, a *borrowed* reference) and then calls
    ``Py_DECREF`` on that dict. Each instantiation thus drops one reference
    the binary never took; after a few instantiations in one process the
    module's dict is freed and the next instantiation fails
    (``AttributeError: module has no attribute '<class>'``) or crashes. The
    script's top level runs once per import and once per instantiation, so
    one reference taken here per execution balances the binary's extra
    decrement. The reference is taken with ``Py_IncRef`` and not stored
    (a stored one would grow a list by one entry per instantiation).
    """
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))


def drop_repeated_resources_path(resources):
    """Remove the copy of ``resources`` that pythonfmu 0.7.0 puts in front of ``sys.path`` at each instantiation.

    The binary's ``PySlaveInstance`` constructor inserts the FMU's resources
    folder at ``sys.path[0]`` at every ``fmi2Instantiate`` and never removes
    it: 1000 instantiations leave 1000 copies, and every import that misses
    looks through all of them. Called from :class:`ProjectSlave`'s
    constructor (which the binary runs right after the insertion): when the
    first entry is ``resources`` and ``resources`` is also further down, the
    first one goes (the folder stays on the path once, for the imports the
    slave makes later). The string object itself stays allocated (about 100
    bytes per instantiation: the binary holds a reference it never releases).
    """
    path = sys.path
    if path and path[0] == resources and resources in path[1:]:
        del path[0]


def read_default_experiment(resources):
    """pythonfmu's DefaultExperiment of ``resources/default_experiment.json`` (start_time, stop_time, step_size
    in s, written by fmus.pythonfmu.build.stage_resources from the component's default scenario), or None when
    the file is absent."""
    from pythonfmu import DefaultExperiment
    if resources is None or not os.path.isfile(os.path.join(resources, DEFAULT_EXPERIMENT)):
        return None
    with open(os.path.join(resources, DEFAULT_EXPERIMENT)) as fh:
        data = json.load(fh)
    return DefaultExperiment(start_time=data["start_time"], stop_time=data["stop_time"], step_size=data["step_size"])


class Bounds:
    """The range a parameter's value must lie in: FMI ``min`` <= value <= ``max`` (either may be None: no bound),
    and value > ``min`` when ``min_exclusive`` (the description still says ``min``: FMI bounds are inclusive).

    Declared with the variable (:meth:`ProjectSlave.add_real` / :meth:`ProjectSlave.add_integer`), written as
    its ``min``/``max`` attributes in both backends' model descriptions and checked by both runtimes at
    exitInitializationMode (:func:`bound_refusal`; the native runtime's ``rt_check_parameter_bounds``, the same
    message). A Real parameter must also be finite, bounded or not.
    """

    __slots__ = ("min", "max", "min_exclusive")

    def __init__(self, min=None, max=None, min_exclusive=False):
        if min is None and max is None:
            raise SlaveConfigurationError("Bounds: give min, max or both")
        if min_exclusive and min is None:
            raise SlaveConfigurationError("Bounds: min_exclusive needs a min")
        if min is not None and max is not None and not min < max:
            raise SlaveConfigurationError(f"Bounds: min {min!r} is not below max {max!r}")
        self.min, self.max, self.min_exclusive = min, max, bool(min_exclusive)

    def __repr__(self):
        return f"Bounds(min={self.min!r}, max={self.max!r}, min_exclusive={self.min_exclusive})"

    def phrase(self, integer, unit=None):
        """What a value must be, as the refusal says it: ``an integer >= 1 and <= 100000``, ``positive``,
        ``a finite number in [0, 3600] s``, ``>= 0 m`` (numbers as C's ``%g``; the native runtime's
        ``bounds_phrase`` writes the same)."""
        u = f" {unit}" if unit and unit != "1" else ""
        low = None if self.min is None else (">" if self.min_exclusive else ">=") + f" {self.min:g}"
        high = None if self.max is None else f"<= {self.max:g}"
        if integer:
            return "an integer " + " and ".join(p for p in (low, high) if p)
        if self.max is None:
            return "positive" if self.min_exclusive and self.min == 0 else f"{low}{u}"
        if self.min is None:
            return f"{high}{u}"
        return f"a finite number in {'(' if self.min_exclusive else '['}{self.min:g}, {self.max:g}]{u}"

    def holds(self, value):
        """Whether ``value`` lies in the bounds."""
        if self.min is not None and not (value > self.min if self.min_exclusive else value >= self.min):
            return False
        return self.max is None or value <= self.max


def bound_refusal(name, value, bounds, integer, unit=None):
    """The one-line refusal of ``value`` for the parameter ``name`` (None when it lies in ``bounds``).

    ``<name>: must be <phrase>, got <value>`` (the value as C's ``%.17g``, an integer as a whole number:
    the native runtime writes the same line).
    """
    if bounds.holds(value):
        return None
    shown = str(int(value)) if integer else format(float(value), ".17g")
    return f"{name}: must be {bounds.phrase(integer, unit)}, got {shown}"


class SlaveConfigurationError(ValueError):
    """A slave's resources or parameters are not usable; the message names the file or parameter."""


class SlaveFailure(RuntimeError):
    """An unexpected exception in a slave method, re-raised after its message was logged (fmi2Fatal)."""


class StepClock:
    """The time of a slave that counts its steps, s.

    After n steps of one size h from ``t_start`` the time is ``t_start + n h``
    (as a master computes its communication points t_k = t_0 + k h), not a
    running sum of the steps, so that an event at a communication point (a
    fault's start, a sensor's sample instant) falls on it exactly. A step of
    another size restarts the count at that step's start. The native
    runtime's ``StepClock`` (``fmus/native/c/runtime.c``) is the same
    arithmetic.
    """

    def __init__(self):
        self.time = self.t_start = 0.0
        self.n_steps = 0
        self.last_step = None

    def start(self, start_time):
        """fmi2SetupExperiment: the clock at ``start_time``, no step counted."""
        self.time = self.t_start = float(start_time)
        self.n_steps = 0

    def step(self, current_time, step_size):
        """Advance over the step (current_time, step_size); returns the new time."""
        self.n_steps = self.n_steps + 1 if step_size == self.last_step else 1
        self.t_start = self.t_start if step_size == self.last_step else current_time
        self.last_step = step_size
        self.time = self.t_start + self.n_steps * step_size
        return self.time


class VectorOutput:
    """Outputs computed together by one function, cached until :meth:`invalidate`.

    ``compute()`` returns a list whose entries already have their variables'
    types (Python floats for Real outputs, bools for Boolean ones: they are
    handed to pythonfmu unconverted); ``getter(i)`` is the getter of entry
    ``i`` for :meth:`ProjectSlave.add_real`. When every value reference of a
    get call belongs to one VectorOutput, the slave answers it with one
    ``compute`` (if needed) and one indexing pass instead of one getter call
    per variable.
    """

    def __init__(self, compute):
        self.compute = compute
        self._values = None

    def values(self):
        """The cached list (computed on first use after an invalidate)."""
        values = self._values
        if values is None:
            values = self._values = self.compute()
        return values

    def invalidate(self):
        self._values = None

    def getter(self, i):
        return VectorItem(self, i)

    def reader(self, indices):
        """Callable () -> [values()[i] for i in indices]."""
        indices = list(indices)
        if len(indices) == 1:
            i = indices[0]
            return lambda: [self.values()[i]]
        pick = itemgetter(*indices)
        return lambda: list(pick(self.values()))


class VectorItem:
    """Getter of one entry of a VectorOutput."""

    __slots__ = ("vector", "index")

    def __init__(self, vector, index):
        self.vector = vector
        self.index = index

    def __call__(self):
        return self.vector.values()[self.index]


class ProjectSlave(Fmi2Slave):
    """pythonfmu slave with units, dependencies, input checks and a reproducible description.

    Subclasses declare their variables with :meth:`add_real`,
    :meth:`add_integer` and :meth:`add_boolean` (never pythonfmu's
    ``register_variable`` directly; a parameter's bounds with it) and
    implement :meth:`initialize_model` (what ``exit_initialization_mode``
    runs after the declared checks) and :meth:`step` (what ``do_step`` runs).
    """

    author = "aircraft-lpv-fdi"
    #: FMI variableNamingConvention; "flat" lets names carry characters such as "+" (group residuals)
    naming_convention = "structured"
    license = "MIT"
    version = "1"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        drop_repeated_resources_path(self.resources)
        self.default_experiment = read_default_experiment(self.resources)
        self._units = {}            # value reference -> unit
        self._feedthrough = {}      # output name -> tuple of input names (direct feedthrough)
        self._initial_deps = {}     # output name -> tuple of input/parameter names, or None (all)
        self._real_inputs = []      # (name, getter) of Real inputs, for the NaN check
        self._real_parameters = []  # (name, getter) of Real parameters, checked at exitInitializationMode
        self.bounds = {}            # parameter name -> Bounds (declared with the variable)
        self._bounded_parameters = []   # (name, getter, Bounds, is Integer, unit), checked at exitInitializationMode
        self._input_order = {}      # value reference of a Real input -> declaration index
        self._nonfinite = {}        # declaration index -> (name, value) of Real inputs set to NaN/inf
        self.project_code_warnings = []
        self._accessor_cache = {}
        self.failed_fatally = False     # set by fail_fatal: no host call may follow
        # the FMI state as far as pythonfmu lets a slave see it (docs/fmi-robustness.md)
        self._terminated = False        # fmi2Terminate was called: no set, no doStep (until fmi2Reset)
        self._step_end = None           # s, where the next doStep must start (None: setupExperiment not seen)
        self._point_refused = False     # a doStep point was refused: no doStep until fmi2Reset
        self._last_call = {}        # (kind, type) -> (value references, accessors) of the last call

    # ------------------------------------------------------------------ life cycle
    def _get_log_queue(self):
        """The list the binary drains log messages from: an :class:`InstanceLogQueue` (see there)."""
        queue = InstanceLogQueue(self.log_queue)      # messages logged before the binary asked
        queue.owner = self
        self._binary_queue = weakref.ref(queue)
        self.log_queue = weakref.proxy(queue)
        return queue

    def binary_log_queue(self):
        """The list object the binary holds (the log list itself before the binary asked for it)."""
        ref = self.__dict__.get("_binary_queue")
        queue = ref() if ref is not None else None
        return queue if queue is not None else self.log_queue

    def release(self):
        """Drop everything the instance holds, breaking its reference cycles (at ``fmi2FreeInstance``)."""
        self.__dict__.clear()

    # ------------------------------------------------------------------ variables
    def add_real(self, name, causality, unit, description, getter, setter=None, start=None,
                 variability=None, feedthrough=(), initial_dependencies=None, min=None, max=None,
                 min_exclusive=False):
        """Declare a Real variable.

        Parameters
        ----------
        name : str, FMI structured name
        causality : {"parameter", "input", "output", "local"}
        unit : str, a key of UNITS
        description : str
        getter : callable () -> float
        setter : callable (float) -> None, for parameters and inputs
        start : float, required for parameters and inputs
        variability : {"fixed", "tunable", "continuous", "discrete"}, optional
            Default: "fixed" for parameters, "continuous" otherwise.
        feedthrough : iterable of str
            Outputs only: the inputs this output depends on directly (at
            the same time instant).
        initial_dependencies : iterable of str or None
            Outputs only: inputs and parameters the initial value depends on
            (None: all of them).
        min, max : float, optional
            Parameters only: the value's bounds (:class:`Bounds`, in ``unit``), the FMI ``min``/``max``
            attributes, checked at exitInitializationMode; ``min_exclusive``: the value must exceed ``min``.
        """
        if unit not in UNITS:
            raise SlaveConfigurationError(f"{name}: unit {unit!r} is not declared in fmus.pythonfmu.slave_base.UNITS")
        var = self._declare(Real, name, causality, description, getter, setter, start, variability,
                            feedthrough, initial_dependencies)
        self._units[var.value_reference] = unit
        self._declare_bounds(var, causality, unit, min, max, min_exclusive)
        if causality == "input":
            self._input_order[var.value_reference] = len(self._real_inputs)
            self._real_inputs.append((name, getter))
        elif causality == "parameter":
            self._real_parameters.append((name, getter))
        return var

    def add_integer(self, name, causality, description, getter, setter=None, start=None, variability=None,
                    min=None, max=None):
        """Declare an Integer parameter or input (see :meth:`add_real`; ``min``/``max``: whole numbers)."""
        var = self._declare(Integer, name, causality, description, getter, setter, start,
                            variability or ("fixed" if causality == "parameter" else "discrete"), (), None)
        self._declare_bounds(var, causality, None, min, max, False)
        return var

    def _declare_bounds(self, var, causality, unit, low, high, exclusive):
        """Keep the variable's :class:`Bounds` (none when ``low`` and ``high`` are None)."""
        if low is None and high is None and not exclusive:
            return
        if causality != "parameter":
            raise SlaveConfigurationError(f"{var.name}: bounds are checked for parameters only, not a {causality}")
        bounds = Bounds(low, high, exclusive)
        if not bounds.holds(var.start):
            raise SlaveConfigurationError(f"{var.name}: start {var.start!r} is outside its own bounds {bounds!r}")
        self.bounds[var.name] = bounds
        self._bounded_parameters.append((var.name, var.getter, bounds, isinstance(var, Integer), unit))

    def add_boolean(self, name, causality, description, getter, setter=None, start=None,
                    feedthrough=(), initial_dependencies=None):
        """Declare a Boolean parameter, input or output (variability discrete or fixed)."""
        return self._declare(Boolean, name, causality, description, getter, setter, start,
                             "fixed" if causality == "parameter" else "discrete",
                             feedthrough, initial_dependencies)

    def _declare(self, cls, name, causality, description, getter, setter, start, variability,
                 feedthrough, initial_dependencies):
        if causality not in CAUSALITY:
            raise SlaveConfigurationError(f"{name}: causality {causality!r} is not one of {sorted(CAUSALITY)}")
        if variability is None:
            variability = "fixed" if causality == "parameter" else "continuous"
        kwargs = dict(causality=CAUSALITY[causality], description=description,
                      variability=getattr(Fmi2Variability, variability), getter=getter)
        if causality in ("parameter", "input"):
            if setter is None or start is None:
                raise SlaveConfigurationError(f"{name}: a {causality} needs a setter and a start value")
            kwargs["setter"] = setter
            if causality == "parameter":
                kwargs["initial"] = Fmi2Initial.exact
        else:
            kwargs["initial"] = Fmi2Initial.calculated
            kwargs["setter"] = setter
        var = cls(name, start=start, **kwargs)
        self.register_variable(var, nested=False)
        if causality == "output":
            self._feedthrough[name] = tuple(feedthrough)
            self._initial_deps[name] = None if initial_dependencies is None else tuple(initial_dependencies)
        return var

    # ------------------------------------------------------------------ fast get/set
    # pythonfmu's get_real/set_real check every variable's type on every call;
    # here the accessors of a list of value references are resolved once (see _accessors).
    @staticmethod
    def item_getter(store, key):
        """Getter of ``store[key]`` for :meth:`add_real` and friends."""
        return lambda: store[key]

    @staticmethod
    def item_setter(store, key, then=None):
        """Setter of ``store[key]``; ``then()`` runs after each set (e.g. to drop cached outputs)."""
        if then is None:
            def set_value(v):
                store[key] = v
        else:
            def set_value(v):
                store[key] = v
                then()
        return set_value

    # the master asks for the same value references at every communication
    # point, so the accessors are resolved (and type-checked) once per list;
    # the list of the last call of each kind is compared first (cheaper than
    # hashing it).
    def _accessors(self, vrs, cls, kind):
        last = self._last_call.get((kind, cls))
        if last is not None and last[0] == vrs:
            return last[1]
        key = (kind, cls, tuple(vrs))
        acc = self._accessor_cache.get(key)
        if acc is None:
            acc = []
            for vr in vrs:
                var = self.vars[vr]
                if not isinstance(var, cls):
                    raise TypeError(f"Variable with valueReference={vr} is not of type {cls.__name__}!")
                fn = var.getter if kind == "get" else var.setter
                if fn is None:
                    raise TypeError(f"Variable {var.name} (valueReference={vr}) cannot be set")
                acc.append(fn)
            self._accessor_cache[key] = acc
        self._last_call[(kind, cls)] = (list(vrs), acc)
        return acc

    def _reader(self, vrs, cls, convert):
        """Callable () -> list of the values of ``vrs`` (one VectorOutput read when they all come from one)."""
        last = self._last_call.get(("read", cls))
        if last is not None and last[0] == vrs:
            return last[1]
        key = ("read", cls, tuple(vrs))
        read = self._accessor_cache.get(key)
        if read is None:
            getters = self._accessors(vrs, cls, "get")
            vectors = {id(g.vector): g.vector for g in getters if isinstance(g, VectorItem)}
            if len(vectors) == 1 and all(isinstance(g, VectorItem) for g in getters):
                read = next(iter(vectors.values())).reader([g.index for g in getters])
            else:
                def read():
                    return [convert(g()) for g in getters]
            self._accessor_cache[key] = read
        self._last_call[("read", cls)] = (list(vrs), read)
        return read

    def get_real(self, vrs):
        try:
            return self._reader(vrs, Real, float)()
        except Exception as err:
            self.fail_fatal(f"fmi2GetReal: {type(err).__name__}: {err}")

    def get_boolean(self, vrs):
        try:
            return self._reader(vrs, Boolean, bool)()
        except Exception as err:
            self.fail_fatal(f"fmi2GetBoolean: {type(err).__name__}: {err}")

    # ------------------------------------------------------------------ stepping
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        """fmi2SetupExperiment: the first doStep must start at ``start_time`` (a slave that overrides this
        calls it first)."""
        self._step_end = float(start_time)

    def do_step(self, current_time, step_size):
        """pythonfmu's entry point: :meth:`step` after the checks of :meth:`step_refusal` (refused: logged,
        fmi2Discard); an unexpected exception fails with its message logged."""
        if self.failed_fatally:
            self.note_call_after_fatal("fmi2DoStep")
            return False
        refusal = self.step_refusal(current_time, step_size)
        if refusal is not None:
            self.log_error(refusal)
            return False
        try:
            ok = self.step(current_time, step_size)
        except Exception as err:
            self.fail_fatal(f"fmi2DoStep at t = {current_time:.6g} s: {type(err).__name__}: {err}")
        if ok:
            self._step_end = current_time + step_size
        return ok

    def step_refusal(self, current_time, step_size):
        """Why fmi2DoStep(current_time, step_size) is not allowed now (one line), or None.

        After fmi2Terminate; a non-finite point, or one that does not continue the last step (the start
        time before the first) within ``STEP_TIME_TOLERANCE`` relative to max(1 s, |end|), after which
        every further doStep is refused until fmi2Reset (pythonfmu cannot return fmi2Error: the slave
        answers fmi2Discard and behaves as an instance in the error state); a step size that is not finite
        and positive. The native runtime's ``rt_do_step`` makes the same checks.
        """
        if self._terminated:
            return "fmi2DoStep: not allowed after fmi2Terminate (reset or free the instance)"
        if self._point_refused:
            return "fmi2DoStep: not allowed after a refused communication point (reset or free the instance)"
        end = self._step_end
        if not math.isfinite(current_time):
            self._point_refused = True
            return f"fmi2DoStep: currentCommunicationPoint {float(current_time)!r} s is not a finite number"
        if end is not None:
            tol = STEP_TIME_TOLERANCE * max(1.0, abs(end))
            if not abs(current_time - end) <= tol:
                self._point_refused = True
                return (f"fmi2DoStep: currentCommunicationPoint {current_time!r} s does not continue the last step, "
                        f"which ended at {end!r} s (tolerance {tol:.3g} s)")
        if not (math.isfinite(step_size) and step_size > 0.0 and math.isfinite(current_time + step_size)):
            return f"fmi2DoStep: communication step size {float(step_size)!r} s must be finite and positive"
        return None

    def step(self, current_time, step_size):
        """Advance from current_time by step_size (s); True, or False after logging why (fmi2Discard)."""
        raise NotImplementedError(f"{type(self).__name__} must implement step(current_time, step_size)")

    def get_integer(self, vrs):
        try:
            return [int(g()) for g in self._accessors(vrs, Integer, "get")]
        except Exception as err:
            self.fail_fatal(f"fmi2GetInteger: {type(err).__name__}: {err}")

    def _refuse_set_after_terminate(self, call):
        """fmi2Fatal (logged) for a set after fmi2Terminate: pythonfmu's only answer other than OK to a set."""
        if self._terminated:
            self.fail_fatal(f"{call}: not allowed after fmi2Terminate (reset or free the instance)")

    def set_real(self, vrs, values):
        self._refuse_set_after_terminate("fmi2SetReal")
        try:
            self._set_real(vrs, values)
        except Exception as err:
            self.fail_fatal(f"fmi2SetReal: {type(err).__name__}: {err}")

    def _set_real(self, vrs, values):
        for s, v in zip(self._accessors(vrs, Real, "set"), values):
            s(v)
        # Track non-finite inputs here, once per set, rather than reading every input at every step.
        if self._nonfinite or not math.isfinite(sum(values)):     # (a finite sum: all finite)
            order = self._input_order
            for vr, v in zip(vrs, values):
                i = order.get(vr)
                if i is None:
                    continue
                if math.isfinite(v):
                    self._nonfinite.pop(i, None)
                else:
                    self._nonfinite[i] = (self._real_inputs[i][0], v)

    def set_boolean(self, vrs, values):
        self._refuse_set_after_terminate("fmi2SetBoolean")
        try:
            for s, v in zip(self._accessors(vrs, Boolean, "set"), values):
                s(v)
        except Exception as err:
            self.fail_fatal(f"fmi2SetBoolean: {type(err).__name__}: {err}")

    def set_integer(self, vrs, values):
        self._refuse_set_after_terminate("fmi2SetInteger")
        try:
            for s, v in zip(self._accessors(vrs, Integer, "set"), values):
                s(v)
        except Exception as err:
            self.fail_fatal(f"fmi2SetInteger: {type(err).__name__}: {err}")

    # ------------------------------------------------------------------ checks
    def first_nonfinite_input(self):
        """Name and value of the first Real input (in declaration order) that is NaN or infinite, or None.

        Kept up to date by :meth:`set_real` (every FMI set goes through it); start values are finite.
        """
        if not self._nonfinite:
            return None
        return self._nonfinite[min(self._nonfinite)]

    def check_parameters(self):
        """Fail the set-up (:meth:`fail_setup`, fmi2Fatal) naming the first Real parameter that is NaN or infinite,
        then the first parameter outside its declared :class:`Bounds` (each in declaration order).

        Run by :meth:`exit_initialization_mode` before the slave's own :meth:`initialize_model` (the native
        runtime's ``rt_exit_initialization`` makes the same checks in the same order, with the same messages).
        """
        for name, getter in self._real_parameters:
            value = getter()
            if not math.isfinite(value):
                self.fail_setup(f"{name}: {float(value)!r} is not a finite number")
        for name, getter, bounds, integer, unit in self._bounded_parameters:
            refusal = bound_refusal(name, getter(), bounds, integer, unit)
            if refusal is not None:
                self.fail_setup(refusal)

    def exit_initialization_mode(self):
        """fmi2ExitInitializationMode: the declared parameter checks (:meth:`check_parameters`), then the
        slave's :meth:`initialize_model`."""
        self.check_parameters()
        self.initialize_model()

    def initialize_model(self):
        """What the slave does at the end of initialisation, its parameters checked (state from the start
        values, its own consistency checks through :meth:`fail_setup`)."""

    def inputs_are_finite(self, current_time):
        """False (after logging the input's name and value) when a Real input is NaN or infinite.

        The common first check of every ``do_step``: ``if not self.inputs_are_finite(t): return False``.
        """
        bad = self.first_nonfinite_input()
        if bad is None:
            return True
        self.log_error(f"input {bad[0]}: {bad[1]!r} is not a finite number (at t = {current_time:.6g} s)")
        return False

    def log_error(self, message):
        """Log one line at fmi2Error status (the master shows it with the failed call)."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

    def fail_setup(self, message):
        """Log an error naming the parameter and raise (pythonfmu reports fmi2Fatal)."""
        self.log_error(message)
        self.failed_fatally = True          # pythonfmu returns fmi2Fatal: no further call may come
        pin_before_fatal(self)
        raise SlaveConfigurationError(message)

    def fail_fatal(self, message):
        """Log ``message`` at fmi2Fatal status (the host sees the reason in full) and raise (fmi2Fatal).

        For exceptions nobody expected; the references pythonfmu 0.7.0
        releases twice are pinned first (:func:`pin_before_fatal`), so a host
        that frees the instance afterwards (FMI 2.0 allows no call after
        fmi2Fatal; some hosts free anyway) does not crash.
        """
        self.log(f"{self.instance_name}: {message}", Fmi2Status.fatal)
        self.failed_fatally = True
        pin_before_fatal(self)
        raise SlaveFailure(message)

    def note_call_after_fatal(self, call):
        """Log (fmi2Error) a call a host made after this instance returned fmi2Fatal (FMI 2.0 forbids it)."""
        if self.failed_fatally:
            self.log_error(f"{call} called after fmi2Fatal")

    def terminate(self):
        self.note_call_after_fatal("fmi2Terminate")
        self._terminated = True

    def resource_path(self, *parts):
        """Absolute path of a file in the FMU's resources folder."""
        if self.resources is None:
            raise SlaveConfigurationError("resources: the FMU was instantiated without a resources location")
        return os.path.join(self.resources, *parts)

    def load_json_resource(self, *parts):
        """Parsed JSON of a resource file; SlaveConfigurationError naming the file if unreadable."""
        path = self.resource_path(*parts)
        try:
            with open(path) as fh:
                return json.load(fh)
        except (OSError, ValueError) as err:
            raise SlaveConfigurationError(f"resources/{'/'.join(parts)}: {err}") from None

    def check_project_code(self):
        """Compare the loaded project modules with the copies in this FMU's resources.

        In a Python host the first copy of ``models``/``design``/``fmus``
        imported wins (the repository's, when the host runs inside it, or
        the first FMU's). Each FMU carries a manifest (sha256 of every
        vendored file); a loaded module whose file differs is logged as a
        warning naming the file (the FMUs are stale: rebuild them).

        The comparison is made once per process for the same manifest file (path, size, modification time,
        inode) and the same loaded project modules (:func:`_project_code_warnings`); every instance logs its
        warnings.

        Returns
        -------
        list of str, the warnings (also in ``project_code_warnings``)
        """
        try:
            path = self.resource_path(MANIFEST)
            st = os.stat(path)
        except (SlaveConfigurationError, OSError):
            return []
        try:
            warnings = list(_project_code_warnings(path, (st.st_size, st.st_mtime_ns, st.st_ino)))
        except SlaveConfigurationError:
            return []
        for w in warnings:
            self.log(f"{self.instance_name}: {w}", Fmi2Status.warning)
        self.project_code_warnings = warnings
        return warnings

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options=None):
        """FMI 2.0 model description with units, dependencies and initial unknowns (see module doc)."""
        root = super().to_xml(model_options or {})
        root.attrib.pop("generationDateAndTime", None)
        root.set("variableNamingConvention", self.naming_convention)
        names = {vr: v.name for vr, v in self.vars.items()}
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        inputs = [v.name for v in self.vars.values() if v.causality == Fmi2Causality.input]
        params = [v.name for v in self.vars.values() if v.causality == Fmi2Causality.parameter]

        # units on the Real elements, and their definitions
        used = []
        for sv in root.find("ModelVariables"):
            vr = int(sv.get("valueReference"))
            bounds = self.bounds.get(sv.get("name"))
            if bounds is not None:          # the declared bounds as FMI min/max (whole numbers for an Integer)
                integer = sv.find("Integer")
                typed = integer if integer is not None else sv.find("Real")
                for key, value in (("min", bounds.min), ("max", bounds.max)):
                    if value is not None:
                        typed.set(key, str(int(value)) if integer is not None else repr(float(value)))
            real = sv.find("Real")
            if real is not None and vr in self._units:
                real.set("unit", self._units[vr])
                if self._units[vr] not in used:
                    used.append(self._units[vr])
        if used:
            unit_defs = Element("UnitDefinitions")
            for u in sorted(used):
                unit = SubElement(unit_defs, "Unit", name=u)
                if UNITS[u]:
                    SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})
            position = list(root).index(root.find("CoSimulation")) + 1
            root.insert(position, unit_defs)

        # model structure: outputs with their feedthrough, then initial unknowns
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        out_names = [v.name for v in self.vars.values() if v.causality == Fmi2Causality.output]
        if out_names:
            outputs = SubElement(structure, "Outputs")
            for name in out_names:
                deps = self._feedthrough.get(name, ())
                _unknown(outputs, index[name], [index[d] for d in deps], names)
            initial = SubElement(structure, "InitialUnknowns")
            for name in out_names:
                deps = self._initial_deps.get(name)
                deps = inputs + params if deps is None else deps
                _unknown(initial, index[name], sorted(index[d] for d in deps), names)

        self._add_provenance(root)
        root.set("guid", "{" + str(self._content_guid(root)) + "}")
        return root

    def _add_provenance(self, root):
        """``VendorAnnotations/Tool[@name=aircraft-lpv-fdi]/Provenance`` with the aircraft data and design point of
        ``resources/provenance.json`` (written by the build), when there is one."""
        path = os.path.join(self.resources or "", PROVENANCE)
        if not self.resources or not os.path.isfile(path):
            return
        with open(path) as fh:
            record = json.load(fh)
        annotations = Element("VendorAnnotations")
        tool = SubElement(annotations, "Tool", name=PROVENANCE_TOOL)
        holder = SubElement(tool, "Provenance")         # a Tool holds one element (FMI 2.0 schema)
        data = record.get("aircraft_data") or {}
        SubElement(holder, "AircraftData", {k: str(data[k]) for k in sorted(data)})
        point = record.get("design_point")
        if point:
            attrib = {k: repr(float(v)) for k, v in sorted(point.items()) if not isinstance(v, dict)}
            element = SubElement(holder, "DesignPoint", attrib)
            for name, bounds in sorted((k, v) for k, v in point.items() if isinstance(v, dict)):
                for key, (low, high) in sorted(bounds.items()):
                    SubElement(element, "Range", {"group": name, "name": key, "min": repr(float(low)),
                                                  "max": repr(float(high))})
        position = list(root).index(root.find("ModelVariables"))
        root.insert(position, annotations)

    def _content_guid(self, root):
        """Name-based UUID of the description (without guid) and of every resource file."""
        from xml.etree.ElementTree import tostring
        h = hashlib.sha256()
        root.attrib.pop("guid", None)
        h.update(tostring(root))
        if self.resources and os.path.isdir(self.resources):
            for dirpath, dirnames, filenames in os.walk(self.resources):
                dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
                for fn in sorted(filenames):
                    path = os.path.join(dirpath, fn)
                    h.update(os.path.relpath(path, self.resources).replace(os.sep, "/").encode())
                    with open(path, "rb") as fh:
                        h.update(fh.read())
        return uuid.uuid5(_GUID_NAMESPACE, h.hexdigest())


#: {(manifest path, its (size, mtime_ns, inode)): (len(sys.modules), the loaded project modules as (name,
#: module) pairs, the warnings)}: the last comparison made with each manifest file (see _project_code_warnings).
_PROJECT_CODE_CHECKS = {}


def _loaded_project_modules():
    """(name, module) of every loaded module of PROJECT_PACKAGES that has a file, in sys.modules order."""
    return tuple((name, module) for name, module in list(sys.modules.items())
                 if name.partition(".")[0] in PROJECT_PACKAGES and getattr(module, "__file__", None))


def _project_code_warnings(path, stamp):
    """The warnings of :meth:`ProjectSlave.check_project_code` for the manifest file ``path`` (its ``stamp``: size,
    mtime_ns, inode), as a tuple of str.

    Remembered per manifest file and stamp (a rewritten manifest is read again) as long as the loaded project
    modules are the same: sys.modules as long as it was and every module of the last comparison still loaded
    under its name (a module imported, removed or replaced since changes one or the other); otherwise (and the
    first time) sys.modules is scanned and compared. A loaded module's file digest is taken once per process
    (:func:`_loaded_file_digest`). SlaveConfigurationError when the manifest is unreadable.
    """
    key = (path, stamp)
    known = _PROJECT_CODE_CHECKS.get(key)
    if known is not None and known[0] == len(sys.modules) and \
            all(sys.modules.get(name) is module for name, module in known[1]):
        return known[2]
    try:
        with open(path) as fh:
            files = json.load(fh).get("files", {})
    except (OSError, ValueError, AttributeError) as err:
        raise SlaveConfigurationError(f"resources/{MANIFEST}: {err}") from None
    size = len(sys.modules)
    loaded = _loaded_project_modules()
    warnings = []
    for name, module in loaded:
        mpath = module.__file__
        rel = name.replace(".", "/") + ("/__init__.py" if mpath.endswith("__init__.py") else ".py")
        expected = files.get(rel)
        if expected is None:
            continue
        digest = _loaded_file_digest(mpath)
        if digest is not None and digest != expected:
            warnings.append(f"{rel}: the loaded copy ({mpath}) differs from this FMU's resources copy; "
                            f"rebuild the FMUs (python -m fmus build)")
    if len(_PROJECT_CODE_CHECKS) >= 256:        # many FMU copies in one process: keep the memory bounded
        _PROJECT_CODE_CHECKS.clear()
    _PROJECT_CODE_CHECKS[key] = (size, loaded, tuple(warnings))
    return tuple(warnings)


@functools.lru_cache(maxsize=None)
def _loaded_file_digest(path):
    """sha256 of a loaded module's file (None if unreadable), once per process: the code loaded does not change."""
    try:
        with open(path, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        return None


def _unknown(parent, index, dep_indices, names):
    attrib = {"index": str(index), "dependencies": " ".join(str(i) for i in dep_indices)}
    if dep_indices:
        attrib["dependenciesKind"] = " ".join("dependent" for _ in dep_indices)
    SubElement(parent, "Unknown", attrib)
