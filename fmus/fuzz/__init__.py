"""The FMI call-sequence fuzzer: ``python -m fmus fuzz [--fmus DIR] [--sequences N] [--seed S]``.

For every FMU in a folder: random call sequences (:mod:`fmus.fuzz.sequences`) from instantiation to
freeInstance, with set/get of every type on random value references (invalid ones included), values
including NaN, +-inf, huge and negative ones, doStep with random points and steps, reset and terminate.
A native FMU (one with ``sources/``) runs them through a C driver compiled with its sources under
AddressSanitizer and UndefinedBehaviorSanitizer (:mod:`fmus.fuzz.native`); a pythonfmu FMU through fmpy in
a child process (:mod:`fmus.fuzz.python_fmus`). A sanitizer report, crash, hang or a status the FMI state
machine does not allow is a finding. See docs/fmi-robustness.md.
"""
import glob
import os
import tempfile
import zipfile


def is_native(path):
    """True for an FMU that carries C sources and no pythonfmu slave (a native FMU)."""
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    return any(n.startswith("sources/") and n.endswith(".c") for n in names) and \
        "resources/slavemodule.txt" not in names


def fuzz_folder(fmu_dir, sequences, seed, timeout=10.0, log=print, object_cache=None):
    """Fuzz every ``*.fmu`` in ``fmu_dir``; returns the list of reports (see fmus.fuzz.native.fuzz_native_fmu).

    The seed of FMU i (sorted by file name) is ``seed + i``. ``object_cache``: a folder for the sanitized
    objects (:func:`fmus.fuzz.native.build_driver`), shared with other passes; default a temporary one.
    """
    from fmus.fuzz.native import fuzz_native_fmu
    from fmus.fuzz.python_fmus import fuzz_pythonfmu_fmu
    paths = sorted(glob.glob(os.path.join(fmu_dir, "*.fmu")))
    if not paths:
        raise ValueError(f"--fmus: no .fmu files in {fmu_dir}")
    reports = []
    with tempfile.TemporaryDirectory(prefix="fuzz_objects_") as scratch:
        cache = object_cache or scratch
        for i, path in enumerate(paths):
            if is_native(path):
                report = fuzz_native_fmu(path, sequences, seed + i, timeout=timeout, object_cache=cache)
                report["backend"] = "native (ASan+UBSan)"
            else:
                report = fuzz_pythonfmu_fmu(path, sequences, seed + i, timeout=max(timeout, 120.0))
                report["backend"] = "pythonfmu (fmpy)"
            reports.append(report)
            if log:
                status = "clean" if not report["findings"] else f"FINDING: {report['findings'][0]}"
                log(f"{report['fmu']:32s} FMI {report.get('fmi_version', '?')} {report['backend']:20s} "
                    f"{report['sequences']} sequences, {report['calls']} calls: {status}")
    return reports
