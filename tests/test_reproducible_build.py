"""Reproducible builds: two builds from scratch (every design step run again, into two different artifact
folders, from two different working folders, one by ``python -m fmus build`` and one by the tests' shared
in-process build) give byte-identical design artifacts and FMUs, and no wall-clock time or absolute path is in
any FMU."""
import json
import os
import subprocess
import sys
import zipfile

import pytest

from fmu_test_support import ARTIFACTS, design_artifacts, design_log

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TIMING_KEYS = ("time_s", "elapsed", "wall_time", "timestamp", "datetime", "_date")
DESIGNED = "missing, running: python -m design"


def _read(folder, names=None):
    return {n: open(os.path.join(folder, n), "rb").read() for n in sorted(names or os.listdir(folder))}


def _build(root):
    """``python -m fmus build -o ROOT/fmus --artifacts ROOT/design`` run from ``root``, designs included."""
    env = dict(os.environ, PYTHONPATH=REPO, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "-o", os.path.join(root, "fmus"),
                           "--artifacts", os.path.join(root, "design")], cwd=root, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    from fmus.components import DESIGN_STEPS
    assert proc.stderr.count(DESIGNED) == len(DESIGN_STEPS)   # every design ran
    return {sub: _read(os.path.join(root, sub)) for sub in ("design", "fmus")}


def _shared_build(out):
    """The FMUs built in this process into ``out`` (:func:`fmus.build.build_fmus`, the committed thresholds files,
    as ``fmus build`` ships them) from the tests' shared FASER artifacts, whose folder started empty: every design
    step ran once for it (its log says so). (The tests' shared FMUs carry the banks' measured thresholds instead,
    so they are not the ones compared.)"""
    from fmus.build import build_fmus
    from fmus.components import DESIGN_STEPS
    design_artifacts("faser")          # the shared artifacts, designed from scratch (the shared FMUs are not needed)
    log = design_log("faser")
    for name in DESIGN_STEPS:
        assert log.count(f"fmus build: {name} {DESIGNED}") >= 1, (name, log)
    build_fmus(out, ARTIFACTS, aircraft="faser", log=None)
    return os.path.dirname(out), {"design": _read(ARTIFACTS, [n for n in DESIGN_STEPS] + [".lock"]),
                                  "fmus": _read(out)}


@pytest.fixture(scope="module")
def two_builds(tmp_path_factory):
    a = tmp_path_factory.mktemp("build_a")
    b = tmp_path_factory.mktemp("build_b")
    return (str(a), _build(str(a))), _shared_build(str(b / "fmus"))


@pytest.mark.slow
def test_two_builds_from_scratch_are_byte_identical(two_builds):
    from fmus.components import FMU_SPECS
    (_, a), (_, b) = two_builds
    assert sorted(a["fmus"]) == sorted(b["fmus"]) and sorted(a["design"]) == sorted(b["design"])
    assert len([n for n in a["fmus"] if n.endswith(".fmu")]) == len(FMU_SPECS)
    for sub in ("design", "fmus"):
        for name in a[sub]:
            assert a[sub][name] == b[sub][name], f"{sub}/{name} differs between the two builds"


def _timing_keys(obj, where=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            if any(t in k.lower() for t in TIMING_KEYS):
                yield f"{where}.{k}"
            yield from _timing_keys(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _timing_keys(v, f"{where}[{i}]")


@pytest.mark.slow
def test_no_timing_and_no_absolute_path_in_any_fmu(two_builds):
    (root_a, a), (root_b, _) = two_builds
    paths = {REPO, root_a, root_b, os.path.dirname(root_a), os.path.realpath(root_a), os.path.expanduser("~")}
    for name, data in a["fmus"].items():
        if not name.endswith(".fmu"):
            continue
        with zipfile.ZipFile(os.path.join(root_a, "fmus", name)) as z:
            for entry in z.namelist():
                if entry.startswith("binaries/"):
                    continue
                text = z.read(entry).decode("utf-8")
                for p in paths:
                    assert p not in text, f"{name}:{entry} holds the path {p}"
                if entry.endswith(".json"):
                    keys = list(_timing_keys(json.loads(text)))
                    assert not keys, f"{name}:{entry} holds timings {keys}"
                if entry == "modelDescription.xml":
                    assert "generationDateAndTime" not in text
