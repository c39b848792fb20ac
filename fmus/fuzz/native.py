"""Fuzz a native FMU: its own C sources and ``driver.c`` compiled with AddressSanitizer and
UndefinedBehaviorSanitizer (no recovery), the sequences of :mod:`fmus.fuzz.sequences` piped through it.

Any sanitizer report, crash, hang (a sequence longer than ``timeout`` seconds) or state-machine violation
(:func:`fmus.fuzz.sequences.check_statuses`) is a finding.
"""
import hashlib
import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile

from fmus.fuzz.sequences import SequenceGenerator, check_statuses, format_call, variables_of

DRIVER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "driver.c")
SANITIZE = ("-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")


def fmu_sources(unzipped):
    """(FMI version, C files of the FMU's sources folder) from an extracted FMU."""
    md = ET.parse(os.path.join(unzipped, "modelDescription.xml")).getroot()
    version = 3 if md.get("fmiVersion", "2.0").startswith("3") else 2
    if version == 2:
        files = [f.get("name") for f in md.find("CoSimulation/SourceFiles")]
    else:
        bd = ET.parse(os.path.join(unzipped, "sources", "buildDescription.xml")).getroot()
        files = [f.get("name") for f in bd.iter("SourceFile")]
    return version, files


def _compile(cmd, cwd):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if "error" in ln] or proc.stderr.splitlines() or ["?"]
        raise RuntimeError(f"fuzz driver: the C compiler failed: {lines[0]}")


def build_driver(unzipped, out, object_cache=None):
    """Compile the sanitized driver of the FMU extracted in ``unzipped`` into ``out``; returns the FMI version.

    ``object_cache``: a folder where the objects are kept by content (the compiler flags, the source and the
    headers it may include), so that a second driver of the same FMU compiles nothing. Across FMUs the shared
    sources (runtime, plant, FMI API) are compiled once per FMU: their headers include the FMU's own
    ``model_names.h`` (its symbol prefix), so their objects differ from one FMU to the next.
    """
    cc = os.environ.get("CC", "cc")
    version, files = fmu_sources(unzipped)
    src = os.path.join(unzipped, "sources")
    flags = ["-std=c99", "-g", "-O1", *SANITIZE, "-Wall", "-Wextra", "-Werror", f"-DFMI_VERSION={version}", "-I", "."]
    objects = []
    for name in [DRIVER] + files:
        path = name if os.path.isabs(name) else os.path.join(src, name)
        with open(path, "rb") as fh:
            text = fh.read()
        key = None
        if object_cache is not None:
            own = b"model_data.h" in text       # the FMU's own object: its generated header is part of the key
            headers = b"".join(h.encode() + b"\0" + open(os.path.join(src, h), "rb").read()
                               for h in sorted(os.listdir(src)) if h.endswith(".h") and (own or h != "model_data.h"))
            key = hashlib.sha256(b"\0".join((cc.encode(), " ".join(flags).encode(), text, headers))).hexdigest()[:24]
            cached = os.path.join(object_cache, key + ".o")
            if os.path.exists(cached):
                objects.append(cached)
                continue
        obj = os.path.join(unzipped, os.path.basename(name) + ".o")
        _compile([cc, *flags, "-c", "-o", obj, path], src)
        if key is not None:
            cached = os.path.join(object_cache, key + ".o")
            os.replace(obj, cached)         # atomic: parallel passes may share the cache
            obj = cached
        objects.append(obj)
    _compile([cc, *SANITIZE, "-o", out, *objects, "-lm"], src)
    return version


def fuzz_native_fmu(path, sequences, seed, timeout=10.0, batch=None, object_cache=None):
    """Run ``sequences`` random call sequences through the sanitized driver of the native FMU at ``path``.

    Parameters
    ----------
    path : str, a native FMU (with its ``sources/``)
    sequences : int
    seed : int, the generator's seed (the same seed, the same sequences)
    timeout : float, s, the most one sequence may take
    batch : int or None, sequences per driver process (default: all in one)
    object_cache : str or None, see :func:`build_driver`

    Returns
    -------
    dict with ``fmu``, ``fmi_version``, ``sequences``, ``calls``, ``statuses`` (count of each status),
    ``findings`` (list of str: sanitizer reports, crashes, hangs, state-machine violations; empty: clean)
    """
    from fmpy import read_model_description
    md = read_model_description(path)
    gen = SequenceGenerator(variables_of(md), seed)
    report = {"fmu": os.path.basename(path), "sequences": sequences, "calls": 0, "statuses": {}, "findings": []}
    with tempfile.TemporaryDirectory(prefix="fuzz_native_") as tmp:
        with zipfile.ZipFile(path) as z:
            z.extractall(tmp)
        exe = os.path.join(tmp, "driver")
        version = build_driver(tmp, exe, object_cache)
        report["fmi_version"] = version
        env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1",
                   UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
        batch = batch or sequences
        done = 0
        while done < sequences and not report["findings"]:
            n = min(batch, sequences - done)
            seqs = [gen.sequence() for _ in range(n)]
            lines = []
            for k, calls in enumerate(seqs):
                lines.append(f"SEQ {done + k}")
                lines += [format_call(op, args) for op, args in calls]
                lines.append("END")
            try:
                proc = subprocess.run([exe, str(int(max(1, round(timeout))))], input="\n".join(lines) + "\n",
                                      capture_output=True, text=True, env=env, timeout=timeout * n + 30)
            except subprocess.TimeoutExpired:
                report["findings"].append(f"driver did not finish sequences {done}..{done + n - 1}")
                break
            results = {}
            for line in proc.stdout.splitlines():
                k, _, digits = line.partition(" ")
                results[int(k)] = [int(c) for c in digits]
            if proc.returncode != 0 or "runtime error" in proc.stderr or "Sanitizer" in proc.stderr:
                failed = min(set(range(done, done + n)) - set(results), default=None)
                where = f"sequence {failed} (seed {seed})" if failed is not None else f"seed {seed}"
                text = proc.stderr.strip().splitlines()
                summary = next((ln for ln in text if "SUMMARY" in ln or "runtime error" in ln or "HANG" in ln),
                               text[-1] if text else f"exit status {proc.returncode}")
                report["findings"].append(f"{where}: {summary}")
                if failed is not None:
                    report["reproducer"] = "\n".join(format_call(op, a) for op, a in seqs[failed - done])
                break
            for k, calls in enumerate(seqs):
                statuses = results.get(done + k)
                if statuses is None or len(statuses) != len(calls):
                    report["findings"].append(f"sequence {done + k}: no statuses from the driver")
                    break
                report["calls"] += len(calls)
                for s in statuses:
                    report["statuses"][s] = report["statuses"].get(s, 0) + 1
                problem = check_statuses(calls, statuses, version)
                if problem:
                    report["findings"].append(f"sequence {done + k} (seed {seed}): {problem}")
                    report["reproducer"] = "\n".join(format_call(op, a) for op, a in calls)
                    break
            done += n
    return report


def run_script(path, calls, timeout=60.0, log=True, workdir=None, object_cache=None):
    """Run one call sequence (a list of (op, args), see fmus.fuzz.sequences) on the native FMU at ``path``
    through its sanitized driver (``object_cache``: see :func:`build_driver`).

    Returns
    -------
    (statuses, stderr, exit status): the status of each call (list of int), the driver's stderr (the FMU's
    log messages "[status] message" with ``log``, and any sanitizer report), the driver's exit status
    """
    lines = ["SEQ 0"] + [format_call(op, args) for op, args in calls] + ["END"]
    with tempfile.TemporaryDirectory(prefix="fuzz_script_", dir=workdir) as tmp:
        with zipfile.ZipFile(path) as z:
            z.extractall(tmp)
        exe = os.path.join(tmp, "driver")
        build_driver(tmp, exe, object_cache)
        env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0", UBSAN_OPTIONS="print_stacktrace=1")
        proc = subprocess.run([exe, str(int(timeout)), "log" if log else "quiet"], input="\n".join(lines) + "\n",
                              capture_output=True, text=True, env=env, timeout=timeout + 30)
    statuses = []
    for line in proc.stdout.splitlines():
        k, _, digits = line.partition(" ")
        statuses = [int(c) for c in digits]
    return statuses, proc.stderr, proc.returncode
