"""FMI robustness of both backends (issue 22 points 1-4, 14, 15 and the call-sequence fuzzer;
docs/fmi-robustness.md).

Truth: AddressSanitizer and UndefinedBehaviorSanitizer (memory safety, no undefined behaviour), the FMI 2.0
and 3.0 state machines (fmus.fuzz.sequences.ALLOWED, written from the standard, not from the FMUs' code),
the exit status of real processes, CPU time measured by the OS.
"""
import math
import os
import subprocess
import sys
import time
import zipfile

import pytest

from fmus.components import FMU_SPECS
from fmu_test_support import REPO, SingleFmu, built_fmus, built_native_fmus

OK, DISCARD, ERROR = 0, 2, 3


def _native_fmu(name, key, fmi_version, aircraft):
    """One native FMU: from the shared set of the aircraft and FMI version, except the 747's FMI 3.0 aircraft
    (no other module uses that set), built alone; both once per source digest (tests/fmu_test_support.py)."""
    only = (key,) if (fmi_version, aircraft) == (3, "b747") else None
    return os.path.join(built_native_fmus(fmi_version, aircraft, only=only), name + ".fmu")


def _python_fmu(name, aircraft):
    """One pythonfmu FMU of the aircraft's shared set."""
    return os.path.join(built_fmus(aircraft), name + ".fmu")


@pytest.fixture(scope="module")
def sanitizer_objects(tmp_path_factory):
    """A folder of sanitized objects kept by content for the module (fmus.fuzz.native.build_driver): the drivers of
    the same FMU, and the sources every FMU shares, are compiled once, not once per test or sequence script."""
    return str(tmp_path_factory.mktemp("sanitizer_objects"))


def _vr(path, name):
    from fmpy import read_model_description
    return next(v.valueReference for v in read_model_description(path).modelVariables if v.name == name)


# ---------------------------------------------------------------------------------------------- point 1
#: Open loop, thrust command 0 from the 747's default start, 100 Hz: the state diverges (airspeed and
#: altitude become NaN near t = 97 s).
STEPS_747 = 12000


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_diverging_747_ends_in_discard_naming_the_state_under_sanitizers(fmi_version, sanitizer_objects):
    from fmus.fuzz.native import run_script
    path = _native_fmu("AircraftFmu", "aircraft", fmi_version, "b747")
    calls = [("I", 1), ("S", 0.0), ("E", ()), ("X", ()), ("SR", [(_vr(path, "thrust_cmd"), 0.0)])]
    calls += [("D", (k * 0.01, 0.01)) for k in range(STEPS_747)] + [("F", ())]
    statuses, log, rc = run_script(path, calls, timeout=240, object_cache=sanitizer_objects)
    assert rc == 0 and "Sanitizer" not in log and "runtime error" not in log, log[-3000:]
    steps = statuses[5:-1]
    first = next(k for k, s in enumerate(steps) if s != OK)
    assert steps[first] == DISCARD and 50.0 < first * 0.01 < STEPS_747 * 0.01, (first, steps[first])
    errors = [ln for ln in log.splitlines() if ln.startswith("[3]")]
    assert f"step at t = {first * 0.01:.6g} s: altitude: " in errors[0] and "outside the ISA model range" in errors[0], \
        errors[0]
    # the next doStep (the script goes on at the next point) is an Error: FMI 2.0, stepFailed allows no doStep;
    # FMI 3.0 (Step Mode still), the point does not continue the refused step; the error state after both
    assert set(steps[first + 1:]) == {ERROR}
    assert ("not allowed in state step failed" if fmi_version == 2 else "does not continue the last step") \
        in errors[1], errors[1]


@pytest.mark.parametrize("aircraft", ["faser", "b747"])
def test_table_lookups_take_nan_and_out_of_range_arguments_under_sanitizers(aircraft, tmp_path):
    """deriv_entries (747) and spline_locate (FASER) over NaN, +-inf, +-1e300 and out-of-table arguments:
    no out-of-bounds read (ASan), NaN in gives NaN out, an index always inside the table."""
    with zipfile.ZipFile(_native_fmu("AircraftFmu", "aircraft", 2, aircraft)) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    exe = tmp_path / "lookup"
    proc = subprocess.run(["cc", "-std=c99", "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                           "-I", ".", "-o", str(exe), os.path.join(REPO, "tests", "native", "lookup_driver.c"),
                           "plant.c", "linalg.c", "-lm"], cwd=src, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and "Sanitizer" not in run.stderr and "runtime error" not in run.stderr, run.stderr
    rows = [ln.split() for ln in run.stdout.splitlines()]
    if aircraft == "b747":
        assert len(rows) == 15 * 15
        for _, mach, h, n_nan, n_finite in rows:
            if mach == "nan" or h == "nan":
                assert int(n_nan) == 24, (mach, h)
            elif abs(float(mach)) < 1e9 and abs(float(h)) < 1e9:
                assert int(n_finite) == 24, (mach, h)
    else:
        assert len(rows) == 15 and all(0 <= int(r[2]) for r in rows)


def test_pythonfmu_747_divergence_is_a_discard_not_ok_with_nan_states():
    """The pythonfmu aircraft on the same open loop: the step where the state becomes non-finite returns
    Discard (pythonfmu's do_step False) with a message naming the state, never OK with NaN states."""
    from fmpy.fmi1 import FMICallException
    f = SingleFmu(_python_fmu("AircraftFmu", "b747"))
    try:
        f.initialize()
        f.set_named("thrust_cmd", 0.0)
        states = [n for n in f.vars if n in ("V", "h", "alpha", "theta")]
        status = None
        for k in range(STEPS_747):
            try:
                f.fmu.doStep(k * 0.01, 0.01)
            except FMICallException as err:
                status = err.status
                break
            assert all(math.isfinite(v) for v in f.get(states)), (k, f.get(states))
        assert status == DISCARD, status
        errors = [m for s, m in f.messages if s == 3]
        assert errors and "altitude: " in errors[-1] and "outside the ISA model range" in errors[-1], errors[-1:]
    finally:
        f.close()


# ---------------------------------------------------------------------------------------------- helpers
class Fmu:
    """A native or pythonfmu FMU driven through fmpy, FMI 2.0 or 3.0, every call's status kept (no raising)."""

    def __init__(self, path, fmi_version=2):
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import FMICallException
        self.md = read_model_description(path)
        self.version = fmi_version
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self._exc = FMICallException
        unzipped = extract(path)
        if fmi_version == 2:
            from ctypes import byref
            from fmpy import calloc, free
            from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                                   fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
            from fmpy.logging import addLoggerProxy
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda c, i, s, cat, m: self.messages.append((s, m.decode())))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(cb))
            self._cb = cb
            import fmu_test_support
            fmu_test_support._PROXIED[:] = [cb]
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="robust")
            from fmus.pythonfmu.host_exit import finalize_at_exit
            finalize_at_exit(self.fmu.dll)
            self.fmu.instantiate(callbacks=cb, loggingOn=True)
        else:
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=unzipped,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="robust")
            self.fmu.instantiate(loggingOn=True,
                                 logMessage=lambda env, s, cat, m: self.messages.append((s, m.decode())))

    def call(self, name, *args):
        """Status of one call (0 OK ... 4 Fatal)."""
        try:
            getattr(self.fmu, name)(*args)
            return OK
        except self._exc as err:
            return err.status

    def init(self, start=0.0, **values):
        if self.version == 2:
            assert self.call("setupExperiment", None, start) == OK
            assert self.call("enterInitializationMode") == OK
        else:
            assert self.call("enterInitializationMode", None, start) == OK
        for name, v in values.items():
            assert self.set(name, v) == OK
        assert self.call("exitInitializationMode") == OK

    def set(self, name, value):
        t = next(v.type for v in self.md.modelVariables if v.name == name)
        kind = {"Real": "Real", "Float64": "Float64", "Integer": "Integer", "Int32": "Int32", "Boolean": "Boolean"}[t]
        return self.call("set" + kind, [self.vr[name]], [value])

    def get(self, name):
        t = next(v.type for v in self.md.modelVariables if v.name == name)
        return getattr(self.fmu, "get" + t)([self.vr[name]])[0]

    def step(self, t, h):
        return self.call("doStep", t, h)

    def last_error(self):
        """The last Error or Fatal message (not pythonfmu's own "Fatal py exception" line after a slave's)."""
        errors = [m for s, m in self.messages if s >= 3 and not m.startswith("Fatal py exception")]
        return errors[-1] if errors else ""

    def free(self):
        self.fmu.fmi2FreeInstance(self.fmu.component) if self.version == 2 else \
            self.fmu.fmi3FreeInstance(self.fmu.component)


# ---------------------------------------------------------------------------------------------- point 2
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_native_filter_bank_refuses_a_step_beyond_the_substep_bound_without_undefined_behaviour(fmi_version,
                                                                                                 sanitizer_objects):
    """h = 1e12 and 1e7 s: Discard naming the bound, before any work (UBSan: no float-to-int overflow);
    h = 1 s (a few substeps) still steps."""
    from fmus.fuzz.native import run_script
    path = os.path.join(built_native_fmus(fmi_version), "FdiFilterBankFmu.fmu")
    for h in (1e12, 1e7):
        started = time.process_time()
        statuses, log, rc = run_script(path, [("I", 1), ("S", 0.0), ("E", ()), ("X", ()), ("D", (0.0, h)),
                                              ("F", ())], timeout=60, object_cache=sanitizer_objects)
        assert rc == 0 and "runtime error" not in log and "Sanitizer" not in log, log[-2000:]
        assert statuses[4] == DISCARD, statuses
        assert "more than the bound 100000; use a smaller communication step" in log, log
        assert time.process_time() - started < 30.0       # (the driver's CPU is its own; this is ours)
    f = Fmu(path, fmi_version)
    try:
        f.init()
        assert f.step(0.0, 1.0) == OK
    finally:
        f.free()


def test_pythonfmu_filter_bank_refuses_a_step_beyond_the_substep_bound():
    f = Fmu(os.path.join(built_fmus(), "FdiFilterBankFmu.fmu"))
    try:
        f.init()
        started = time.process_time()
        assert f.step(0.0, 1e7) == DISCARD
        assert time.process_time() - started < 5.0, "the refused step did work"
        assert "more than the bound 100000; use a smaller communication step" in f.last_error(), f.last_error()
    finally:
        f.free()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_native_substeps_parameter_beyond_the_bound_is_refused_naming_it(fmi_version):
    f = Fmu(os.path.join(built_native_fmus(fmi_version), "AircraftFmu.fmu"), fmi_version)
    try:
        if fmi_version == 2:
            f.call("setupExperiment", None, 0.0)
            f.call("enterInitializationMode")
        else:
            f.call("enterInitializationMode", None, 0.0)
        assert f.set("substeps", 2 ** 31 - 1) == OK
        assert f.call("exitInitializationMode") == ERROR
        assert "substeps: must be an integer >= 1 and <= 100000, got 2147483647" in f.last_error()
    finally:
        f.free()


# ---------------------------------------------------------------------------------------------- point 3
FAULT = {"fault1.channel": 2, "fault1.kind": 1, "fault1.start": 0.3, "fault1.stop": 0.6, "fault1.magnitude": 0.25}


def _effectiveness_over(f, t0, n, h=0.01):
    out = []
    for k in range(n):
        assert f.step(t0 + k * h, h) == OK
        out.append(f.get("elevator.effectiveness"))
    return out


@pytest.mark.parametrize("backend,fmi_version", [("native", 2), ("native", 3), ("pythonfmu", 2)])
@pytest.mark.parametrize("point", ["nan", "jump"])
def test_a_non_finite_or_jumping_point_is_refused_and_the_injector_switches_after_reset(backend, fmi_version, point):
    """doStep(NaN) or a point 1 s past the last step's end: Error (native; pythonfmu can only answer
    Discard) with a message; every later doStep refused; after reset and a new initialisation the
    continued clock switches the fault on at 0.3 s and off at 0.6 s exactly."""
    path = os.path.join(built_native_fmus(fmi_version) if backend == "native" else built_fmus(),
                        "FaultInjectorFmu.fmu")
    f = Fmu(path, fmi_version)
    refused = ERROR if backend == "native" else DISCARD
    try:
        f.init(**FAULT)
        assert f.step(0.0, 0.01) == OK
        bad = float("nan") if point == "nan" else 1.01
        assert f.step(bad, 0.01) == refused
        text = "is not a finite number" if point == "nan" else "does not continue the last step, which ended at 0.01 s"
        assert "currentCommunicationPoint" in f.last_error() and text in f.last_error(), f.last_error()
        assert f.step(0.01, 0.01) == refused                 # the error state: no step until a reset
        assert f.call("reset") == OK
        f.init(**FAULT)
        eff = _effectiveness_over(f, 0.0, 80)
        expected = [0.75 if 0.3 <= (k + 1) * 0.01 + 1e-12 and (k + 1) * 0.01 + 1e-12 < 0.6 else 1.0 for k in range(80)]
        assert eff == expected
    finally:
        f.free()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_native_non_finite_start_time_is_an_error(fmi_version):
    f = Fmu(os.path.join(built_native_fmus(fmi_version), "FaultInjectorFmu.fmu"), fmi_version)
    try:
        status = f.call("setupExperiment", None, float("inf")) if fmi_version == 2 else \
            f.call("enterInitializationMode", None, float("inf"))
        assert status == ERROR and "startTime inf s is not a finite number" in f.last_error()
    finally:
        f.free()


# ---------------------------------------------------------------------------------------------- point 4
FMU_NAMES = tuple(spec.model_identifier for spec in FMU_SPECS)     # every FMU of the registry


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_native_set_and_do_step_after_terminate_are_errors_on_every_fmu(fmi_version):
    """After terminate: set (an input, of each type the FMU has) and doStep return Error with a message
    naming the call and the state; get still answers; after that only reset helps (the error state)."""
    for name in FMU_NAMES:
        f = Fmu(os.path.join(built_native_fmus(fmi_version), name + ".fmu"), fmi_version)
        try:
            f.init()
            assert f.step(0.0, 0.01) == OK, name
            assert f.call("terminate") == OK, name
            inputs = [v for v in f.md.modelVariables if v.causality == "input"]
            outputs = [v for v in f.md.modelVariables if v.causality == "output"]
            assert f.get(outputs[0].name) is not None
            if inputs:
                v = inputs[0]
                assert f.set(v.name, 1.0 if v.type in ("Real", "Float64") else 1) == ERROR, name
                assert f"Set{'Real' if fmi_version == 2 else 'Float64'}" in f.last_error() or "Set" in f.last_error()
                assert "not allowed in state terminated" in f.last_error(), (name, f.last_error())
            assert f.step(0.01, 0.01) == ERROR, name
            assert "DoStep: not allowed in state" in f.last_error(), (name, f.last_error())
            assert f.call("reset") == OK
            f.init()
            assert f.step(0.0, 0.01) == OK, name
        finally:
            f.free()


def test_pythonfmu_set_and_do_step_after_terminate_are_refused():
    """pythonfmu can answer a set only with OK or Fatal, a doStep with OK, Discard or Fatal: after
    terminate a doStep is Discard and a set Fatal, each with a message."""
    path = os.path.join(built_fmus(), "AircraftFmu.fmu")
    f = Fmu(path)
    try:
        f.init()
        assert f.step(0.0, 0.01) == OK
        assert f.call("terminate") == OK
        assert f.step(0.01, 0.01) == DISCARD
        assert "fmi2DoStep: not allowed after fmi2Terminate" in f.last_error()
        assert f.set("elevator_cmd", 0.01) == 4
        assert "fmi2SetReal: not allowed after fmi2Terminate" in f.last_error()
    finally:
        f.free()


# ---------------------------------------------------------------------------------------------- point 14
@pytest.mark.parametrize("parameter", ["trim.thrust", "trim.elevator"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_pythonfmu_envelope_controller_refuses_non_finite_trim(parameter, value):
    f = Fmu(os.path.join(built_fmus(), "EnvelopeControllerFmu.fmu"))
    try:
        f.call("setupExperiment", None, 0.0)
        f.call("enterInitializationMode")
        assert f.set(parameter, value) == OK
        assert f.call("exitInitializationMode") == 4          # pythonfmu: fmi2Fatal, as the other slaves
        assert f"{parameter}: {value!r} is not a finite number" in f.last_error(), f.last_error()
    finally:
        f.free()


# ---------------------------------------------------------------------------------------------- declared bounds
def _bounded_variables(path):
    """(name, type, min, max) of every variable whose model description, as fmpy reads it, has a min or a max
    (floats; None where absent)."""
    from fmpy import read_model_description
    return [(v.name, v.type, None if v.min is None else float(v.min), None if v.max is None else float(v.max))
            for v in read_model_description(path).modelVariables if v.min is not None or v.max is not None]


def _outside(kind, low, high):
    """Values just outside each bound of a variable (an Integer's next whole number, a Real's bound -+ max(1, |bound|))."""
    def away(bound, sign):
        return int(bound) + sign if kind in ("Integer", "Int32") else bound + sign * max(1.0, abs(bound))
    return ([away(low, -1)] if low is not None else []) + ([away(high, 1)] if high is not None else [])


def _init_refusal(f, name, value):
    """Status of exitInitializationMode after ``name`` = ``value`` (a fresh or reset instance) and the last error."""
    if f.version == 2:
        assert f.call("setupExperiment", None, 0.0) == OK
        assert f.call("enterInitializationMode") == OK
    else:
        assert f.call("enterInitializationMode", None, 0.0) == OK
    assert f.set(name, value) == OK                   # the set is accepted; the bounds are checked at the end
    return f.call("exitInitializationMode"), f.last_error()


def test_the_declared_bounds_are_the_same_in_every_model_description_and_hold_the_start_values():
    """min/max as fmpy reads them from both backends' descriptions (FMI 2.0 and 3.0, schema-validated): the same
    variables and numbers everywhere, Integer bounds whole numbers, every start value within its bounds; the
    substeps, threshold and window parameters are among them."""
    from fmpy import read_model_description
    seen = {}
    for name in FMU_NAMES:
        per_backend = []
        for path in (os.path.join(built_fmus(), name + ".fmu"), os.path.join(built_native_fmus(2), name + ".fmu"),
                     os.path.join(built_native_fmus(3), name + ".fmu")):
            bounded = _bounded_variables(path)
            starts = {v.name: float(v.start) for v in read_model_description(path).modelVariables if v.start is not None
                      and v.type not in ("Boolean", "String")}
            for var, kind, low, high in bounded:
                assert low is None or low <= starts[var], (path, var, low, starts[var])
                assert high is None or starts[var] <= high, (path, var, high, starts[var])
                if kind in ("Integer", "Int32"):
                    assert all(b is None or b == int(b) for b in (low, high)), (path, var)
            per_backend.append([(var, low, high) for var, _, low, high in bounded])
        assert per_backend[0] == per_backend[1] == per_backend[2], name
        seen[name] = {var for var, _, _ in per_backend[0]}
    assert "substeps" in seen["AircraftFmu"] and "substeps" in seen["FdiFullBankFmu"]
    assert {"substeps", "threshold.thrust", "window.thrust", "threshold.elevator"} <= seen["FdiFilterBankFmu"]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_every_bounded_parameter_is_refused_outside_its_bounds_by_the_native_runtime(fmi_version):
    """For every variable with min/max in the model description (read by fmpy: nothing listed here), a value
    just outside each bound fails exitInitializationMode with Error and one line naming the variable and the
    bound; the bound itself (max) is accepted."""
    checked = 0
    for name in FMU_NAMES:
        path = os.path.join(built_native_fmus(fmi_version), name + ".fmu")
        bounded = _bounded_variables(path)
        if not bounded:
            continue
        f = Fmu(path, fmi_version)
        try:
            for var, kind, low, high in bounded:
                for value in _outside(kind, low, high):
                    status, message = _init_refusal(f, var, value)
                    bound = low if low is not None and value < low else high
                    assert status == ERROR, (name, var, value)
                    named = f"{bound:g}" in message or (bound == 0 and "must be positive" in message)  # (min 0 exclusive)
                    assert f"robust: {var}: must be " in message and named, (name, var, message)
                    assert f.call("reset") == OK
                    checked += 1
                if high is not None:
                    assert _init_refusal(f, var, int(high) if kind in ("Integer", "Int32") else high)[0] == OK, var
                    assert f.call("reset") == OK
        finally:
            f.free()
    assert checked >= 5


def test_the_pythonfmu_slaves_refuse_the_same_values_with_the_same_messages():
    """The pythonfmu FMUs, for every bounded variable of their descriptions: a value outside (below min, or above
    max when there is no min) fails exitInitializationMode (Fatal: pythonfmu's only refusal there) with the
    very message the native FMI 2.0 FMU logs for it."""
    checked = 0
    for name in FMU_NAMES:
        python_path = os.path.join(built_fmus(), name + ".fmu")
        native_path = os.path.join(built_native_fmus(2), name + ".fmu")
        for var, kind, low, high in _bounded_variables(python_path):
            value = _outside(kind, low, high)[0]
            messages = []
            for path, refused in ((python_path, 4), (native_path, ERROR)):
                f = Fmu(path)
                try:
                    status, message = _init_refusal(f, var, value)
                    assert status == refused, (path, var, value, status)
                    messages.append(message)
                finally:
                    f.free()
            assert messages[0] == messages[1], (name, var, messages)
            checked += 1
    assert checked >= 5


def test_fmus_build_refuses_a_default_substeps_outside_the_parameters_bounds(tmp_path):
    """``--substeps`` becomes the aircraft FMU's start value, which must lie in the declared bounds: one line,
    exit 2, nothing built."""
    for value in ("0", "100001"):
        proc = subprocess.run([sys.executable, "-m", "fmus", "build", "--only", "fault_injector", "--substeps", value,
                               "-o", str(tmp_path / "out")], capture_output=True, text=True, cwd=REPO,
                              env=dict(os.environ, PYTHONPATH=REPO))
        assert proc.returncode == 2 and proc.stderr == ("python -m fmus build: substeps: must be an integer >= 1 and "
                                                        f"<= 100000, got {value}\n"), proc.stderr
        assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------- fuzzer
#: The suite's fixed-seed pass (the long pass: docs/fmi-robustness.md).
NATIVE_SEQUENCES, PYTHONFMU_SEQUENCES, SEED = 200, 8, 22


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fuzzer_finds_nothing_in_the_native_fmus_under_sanitizers(fmi_version, sanitizer_objects):
    """Every native FMU of the FMI version: NATIVE_SEQUENCES random call sequences through the
    ASan+UBSan driver: no sanitizer report, crash, hang or status the state machine forbids; and the
    sequences reach every kind of outcome (steps that succeed, are discarded and are refused)."""
    from fmus.fuzz import fuzz_folder
    reports = fuzz_folder(built_native_fmus(fmi_version), NATIVE_SEQUENCES, SEED, log=None,
                          object_cache=sanitizer_objects)
    assert len(reports) == len(FMU_NAMES)
    for r in reports:
        assert r["findings"] == [], (r["fmu"], r["findings"], r.get("reproducer", "")[:3000])
        assert r["statuses"].get(OK, 0) > 0 and r["statuses"].get(ERROR, 0) > 0, r


def test_fuzzer_reports_a_sanitizer_finding_with_a_reproducer(tmp_path, sanitizer_objects):
    """The fuzzer itself: an FMU whose doStep writes out of bounds is reported, with the sequence."""
    from fmus.fuzz.native import fuzz_native_fmu
    src = os.path.join(built_native_fmus(2), "HinfControllerFmu.fmu")
    bad = tmp_path / "HinfControllerFmu.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "sources/runtime.c":
                data = data.replace(b"    status = rt_check_real_inputs(inst, t);",
                                    b"    { volatile double probe[2]; probe[(int)(2 + inst->v[0] * 0)] = 0; (void)probe; }\n"
                                    b"    status = rt_check_real_inputs(inst, t);")
                assert b"probe" in data
            zout.writestr(item, data)
    report = fuzz_native_fmu(str(bad), 50, SEED, object_cache=sanitizer_objects)   # its runtime.c: compiled anew
    finding = report["findings"][0] if report["findings"] else ""
    assert "out of bounds" in finding or "stack-buffer-overflow" in finding, report["findings"]
    assert report["reproducer"].startswith("I ")


def test_fuzzer_over_the_pythonfmu_fmus_no_crash_no_hang():
    from fmus.fuzz import fuzz_folder
    reports = fuzz_folder(built_fmus(), PYTHONFMU_SEQUENCES, SEED, log=None)
    assert len(reports) == len(FMU_NAMES)
    for r in reports:
        assert r["backend"].startswith("pythonfmu") and r["findings"] == [], (r["fmu"], r["findings"],
                                                                               r.get("reproducer", "")[:3000])


def test_fuzz_command_line_bad_folder_is_one_line_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fmus", "fuzz", "--fmus", str(tmp_path), "--sequences", "1"],
                          capture_output=True, text=True, cwd=REPO, env=dict(os.environ, PYTHONPATH=REPO))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no .fmu files" in proc.stderr, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "fmus", "fuzz", "--sequences", "0"], capture_output=True, text=True,
                          cwd=REPO, env=dict(os.environ, PYTHONPATH=REPO))
    assert proc.returncode == 2 and "--sequences" in proc.stderr, proc.stderr


# ---------------------------------------------------------------------------------------------- point 15
#: The audit's closed loop (FASER, 22 m/s, 150 m, thrust loss, pythonfmu FMUs), 1 s instead of 90 s: the abort
#: happens at process exit whatever the run's length (fmus.pythonfmu.host_exit).
SHORT_THRUST_LOSS = """name = "exit_abort"
aircraft = "faser"
stop_time = 1.0
step_size = 0.01
controller = "hinf"
[trim]
speed = 22.0
altitude = 150.0
[[fault]]
channel = "thrust"
kind = "loss_of_effectiveness"
start = 0.5
stop = 0.9
magnitude = 0.5
"""
N_PROCESSES = 20


def test_pythonfmu_closed_loop_processes_exit_0_twenty_of_twenty(tmp_path):
    """20 ``harness run`` processes of the short thrust-loss loop through the pythonfmu FMUs, two at a time:
    every one exits 0 (before the fix about one in ten died with SIGABRT at exit)."""
    scenario = tmp_path / "exit_abort.toml"
    scenario.write_text(SHORT_THRUST_LOSS)
    fmu_dir = built_fmus()
    env = dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    codes = []
    for k in range(0, N_PROCESSES, 2):
        procs = [subprocess.Popen([sys.executable, "-m", "harness", "run", "-q", "-o", str(tmp_path / f"run{j}"),
                                   "--fmus", fmu_dir, str(scenario)], cwd=REPO, env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                 for j in (k, k + 1)]
        for p in procs:
            _, err = p.communicate(timeout=600)
            codes.append((p.returncode, err.strip().splitlines()[-1:] if p.returncode else ""))
    assert [c for c, _ in codes] == [0] * N_PROCESSES, codes
    assert all((tmp_path / f"run{j}" / "summary.json").exists() for j in range(N_PROCESSES))
