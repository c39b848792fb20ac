"""Scenario files as test cases: collect them, check them, run them, report them (text and JUnit XML).

Used by ``python -m harness test PATH...`` and by the pytest plugin (:mod:`harness.pytest_plugin`).
One scenario file is one test case; its ``[expect]`` table (:mod:`harness.expectations`) says what must
pass. Every case is read and checked (scenario keys, expectations, FMUs, trim, wiring, logged signals,
run size) before the first one runs, so bad input costs no run.

FMU folders (``--fmus``): ``DIR`` for every aircraft, or ``AIRCRAFT=DIR`` for one (both may be given,
the named one wins); without them, :func:`harness.run.default_fmu_dir` of each scenario's aircraft.
"""
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from xml.etree import ElementTree

from harness.expectations import check_logged, evaluate
from harness.scenario import ScenarioError, load_scenario


@dataclass
class Case:
    """A checked scenario file ready to run."""
    path: str
    scenario: object          # harness.scenario.Scenario
    fmu_dir: str

    @property
    def name(self):
        return self.scenario.name

    @property
    def case_id(self):
        """``path::name`` (the path relative to the working directory when under it)."""
        return f"{display_path(self.path)}::{self.name}"


@dataclass
class CaseResult:
    """One case's outcome. ``failure``: why the run stopped early (None: it completed); ``error``: why the
    case could not run at all (an FMU folder changed after the checks, ...), as pytest's errors."""
    case_id: str
    name: str
    path: str
    outcomes: list = field(default_factory=list)     # harness.expectations.Outcome
    failure: str = None
    error: str = None
    duration_s: float = 0.0
    summary: dict = None                             # the run's summary (None when the run failed)
    result: object = None                            # the logged harness.master.Result (run_case keep_result)

    @property
    def failed_outcomes(self):
        return [o for o in self.outcomes if not o.passed]

    @property
    def passed(self):
        return self.error is None and not self.failed_outcomes


def display_path(path):
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


# ---------------------------------------------------------------------------------------------- collection
def collect_files(paths, pattern="*.toml"):
    """Scenario files of ``paths`` (files as given, folders searched recursively for ``pattern``), sorted,
    each once; ScenarioError naming a path that does not exist or a folder without scenario files."""
    import fnmatch
    found = []
    for p in paths:
        if os.path.isfile(p):
            found.append(p)
        elif os.path.isdir(p):
            inside = sorted(os.path.join(d, n) for d, _, names in os.walk(p) for n in names
                            if fnmatch.fnmatch(n, pattern))
            if not inside:
                raise ScenarioError(f"{p}: no scenario files ({pattern}) in this folder")
            found += inside
        else:
            raise ScenarioError(f"{p}: no such file or folder")
    seen, unique = set(), []
    for f in found:
        key = os.path.realpath(f)
        if key not in seen:
            seen.add(key)
            unique.append(f)
    return unique


def parse_fmu_dirs(values):
    """``--fmus`` values -> {aircraft or None (every aircraft): folder}; ScenarioError for a repeated one."""
    dirs = {}
    for v in values or ():
        aircraft, sep, folder = v.partition("=")
        key, folder = (aircraft, folder) if sep and os.sep not in aircraft else (None, v)
        if not folder:
            raise ScenarioError(f"--fmus: {v!r}: give DIR or AIRCRAFT=DIR")
        if key in dirs:
            raise ScenarioError(f"--fmus: two folders for {key or 'every aircraft'} ({dirs[key]}, {folder})")
        dirs[key] = folder
    return dirs


def fmu_dir_for(aircraft, fmu_dirs):
    from harness.run import default_fmu_dir
    return fmu_dirs.get(aircraft) or fmu_dirs.get(None) or default_fmu_dir(aircraft)


def prepare_case(path, fmu_dirs=None, build_missing=True, log=sys.stderr, scenario=None):
    """Read (unless ``scenario`` is given) and check one scenario file -> Case.

    Raises ScenarioError / WiringError, one line starting with the path."""
    from harness.run import prepare_run
    try:
        scenario = scenario or load_scenario(path)
        fmu_dir = fmu_dir_for(scenario.aircraft, fmu_dirs or {})
        prepared = prepare_run(scenario, fmu_dir, build_missing, log)
        check_logged(scenario.expect, [name for name, _ in prepared.wiring.logs])
    except ValueError as err:
        raise type(err)(f"{display_path(path)}: {err}") from None
    return Case(path, scenario, fmu_dir)


def prepare_cases(paths, fmu_dirs=None, keyword=None, build_missing=True, log=sys.stderr):
    """Collect, select (``keyword``, as pytest's -k, on the case id) and check every case -> list of Case."""
    matcher = keyword_matcher(keyword) if keyword else None
    cases, names = [], {}
    for f in collect_files(paths):
        try:
            scenario = load_scenario(f)
        except ScenarioError as err:
            raise ScenarioError(f"{display_path(f)}: {err}") from None
        if matcher is not None and not matcher(f"{display_path(f)}::{scenario.name}"):
            continue
        if scenario.name in names:
            raise ScenarioError(f"{display_path(f)}: name: {scenario.name!r} is also the name of "
                                f"{display_path(names[scenario.name])}; case names must differ")
        names[scenario.name] = f
        cases.append(prepare_case(f, fmu_dirs, build_missing, log, scenario))
    return cases


# ---------------------------------------------------------------------------------------------- -k
def keyword_matcher(expression):
    """pytest's ``-k``: case-insensitive substrings of the case id combined with and, or, not and parentheses.

    Returns a function case id -> bool; ScenarioError (naming ``-k``) for a malformed expression."""
    import re
    tokens = re.findall(r"\(|\)|[^\s()]+", expression)
    if not tokens:
        raise ScenarioError("-k: empty expression")
    pos = 0

    def peek():
        return tokens[pos] if pos < len(tokens) else None

    def take():
        nonlocal pos
        pos += 1
        return tokens[pos - 1]

    def parse_or():
        left = parse_and()
        while peek() == "or":
            take()
            right = parse_and()
            left = (lambda a, b: lambda s: a(s) or b(s))(left, right)
        return left

    def parse_and():
        left = parse_not()
        while peek() == "and":
            take()
            right = parse_not()
            left = (lambda a, b: lambda s: a(s) and b(s))(left, right)
        return left

    def parse_not():
        if peek() == "not":
            take()
            inner = parse_not()
            return lambda s: not inner(s)
        if peek() == "(":
            take()
            inner = parse_or()
            if peek() != ")":
                raise ScenarioError(f"-k: {expression!r}: missing ')'")
            take()
            return inner
        word = peek()
        if word is None or word in ("and", "or", ")"):
            raise ScenarioError(f"-k: {expression!r}: expected a word at {'the end' if word is None else repr(word)}")
        take()
        return lambda s: word.lower() in s.lower()

    match = parse_or()
    if pos != len(tokens):
        raise ScenarioError(f"-k: {expression!r}: unexpected {tokens[pos]!r}")
    return match


# ---------------------------------------------------------------------------------------------- running
def run_case(case, out_dir=None, build_missing=False, keep_result=False):
    """Run one Case and evaluate its expectations -> CaseResult.

    ``out_dir`` None: nothing is written (only the summary is kept); else the run's files go there. A run
    that stops midway is a result with ``failure`` set (its expectations then only see the status).
    ``keep_result``: the CaseResult also holds the logged :class:`harness.master.Result` of a run that
    completed (its time series, what ``timeseries.csv`` would hold), for a caller that compares runs.
    SIGINT (RunInterrupted, KeyboardInterrupt) is not caught."""
    from harness.run import RunFailed, RunInterrupted, run_scenario
    sc = case.scenario
    start = time.perf_counter()
    summary, series, failure = None, None, None
    try:
        summary = run_scenario(sc, out_dir, fmu_dir=case.fmu_dir, progress=False, build_missing=build_missing,
                               log=None, write_files=out_dir is not None, keep_result=True)
    except RunInterrupted:
        raise
    except RunFailed as err:
        failure = str(err).splitlines()[0]
    except (ValueError, OSError) as err:     # ScenarioError, WiringError, a missing file: the case cannot run
        error = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        return CaseResult(case.case_id, case.name, case.path, duration_s=time.perf_counter() - start, error=error)
    result = None
    if summary is not None:
        result = summary.pop("result")
        series = {"time": result.time} | {c: result.column(c) for c in result.columns}
    outcomes = evaluate(sc.expect, summary, series, sc.faults, sc.grace, failure)
    return CaseResult(case.case_id, case.name, case.path, outcomes, failure=failure,
                      duration_s=time.perf_counter() - start, summary=summary,
                      result=result if keep_result else None)


def run_cases(cases, workers=1, out_dir=None, report=None):
    """Run every case (``workers`` > 1: that many processes) -> list of CaseResult in the order of ``cases``.

    ``report``: called with each CaseResult as it finishes. ``out_dir``: each case's files in
    ``out_dir/<case name>``."""
    def case_dir(case):
        return None if out_dir is None else os.path.join(out_dir, case.name)

    results = {}
    if workers <= 1 or len(cases) <= 1:
        for i, case in enumerate(cases):
            results[i] = run_case(case, case_dir(case))
            if report is not None:
                report(results[i])
    else:
        # spawn: each worker imports fmpy and the FMUs afresh (no state forked from this process)
        with ProcessPoolExecutor(max_workers=min(workers, len(cases)), mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(run_case, case, case_dir(case)): i for i, case in enumerate(cases)}
            try:
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    if report is not None:
                        report(results[futures[future]])
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    return [results[i] for i in range(len(cases))]


# ---------------------------------------------------------------------------------------------- reporting
def failure_message(result):
    """One line: the failed expectations with measured value and limit (``; `` between them)."""
    return "; ".join(o.line() for o in result.failed_outcomes)


def format_case(result, verbose=False):
    """Lines printed for one case: ``PASS|FAIL case_id (duration, checks)`` and each failed expectation
    indented (``verbose``: every check, ``ok`` or ``FAILED`` in front)."""
    if result.error is not None:
        return [f"ERROR {result.case_id} ({result.duration_s:.1f} s): {result.error}"]
    head = f"{'PASS' if result.passed else 'FAIL'} {result.case_id} ({result.duration_s:.1f} s, " \
           f"{len(result.outcomes)} checks)"
    if verbose:
        return [head] + [f"    {'ok    ' if o.passed else 'FAILED'} {o.line()}" for o in result.outcomes]
    return [head] + [f"    {o.line()}" for o in result.failed_outcomes]


def format_totals(results, wall_s):
    failed = sum(not r.passed and r.error is None for r in results)
    errors = sum(r.error is not None for r in results)
    return f"{len(results) - failed - errors} passed, {failed} failed" + (f", {errors} errors" if errors else "") \
        + f" in {wall_s:.1f} s"


def junit_classname(path):
    """The classname pytest's --junitxml gives an item of this file (the plugin's): its path, dots for
    separators (pytest strips only a .py extension)."""
    return display_path(path).replace(os.sep, ".").replace("/", ".")


def write_junit(results, path, wall_s, suite="harness test"):
    """JUnit XML in the form pytest's ``--junitxml`` writes (xunit2): testsuites > testsuite > testcase,
    each check's measured value a ``<property>`` of its case, a failed case with ``<failure message="...">``
    holding the failed checks' measured values and limits; returns the path."""
    import datetime
    import socket
    from design.common.atomic_files import write_text      # whole or not at all (disk full: OutputWriteError)
    failures = sum(not r.passed and r.error is None for r in results)
    errors = sum(r.error is not None for r in results)
    root = ElementTree.Element("testsuites", name=suite)
    ts = ElementTree.SubElement(root, "testsuite", name=suite, errors=str(errors), failures=str(failures), skipped="0",
                                tests=str(len(results)), time=f"{wall_s:.3f}",
                                timestamp=datetime.datetime.now(datetime.timezone.utc).isoformat(),
                                hostname=socket.gethostname())
    for r in results:
        tc = ElementTree.SubElement(ts, "testcase", classname=junit_classname(r.path), name=r.name,
                                    time=f"{r.duration_s:.3f}")
        if r.outcomes:        # every check's measured value, as pytest writes recorded properties
            props = ElementTree.SubElement(tc, "properties")
            for o in r.outcomes:
                ElementTree.SubElement(props, "property", name=o.key, value=o.measured)
        if r.error is not None:
            ElementTree.SubElement(tc, "error", message=r.error).text = r.error
        elif not r.passed:
            fail = ElementTree.SubElement(tc, "failure", message=failure_message(r))
            fail.text = "\n".join(("FAIL " if not o.passed else "pass ") + o.line() for o in r.outcomes)
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    write_text(path, '<?xml version="1.0" encoding="utf-8"?>' + ElementTree.tostring(root, encoding="unicode"))
    return path
