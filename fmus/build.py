"""Build the project's FMUs from the current design artifacts, reproducibly.

``build_fmus(out_dir)`` (CLI: ``python -m fmus build -o DIR``):

1. makes sure the design artifacts exist under ``artifacts_dir``
   (default ``build/design``), running the design step that writes each
   missing one (``python -m design hinf ...``, ``fdi-model``, ``fdi``, ...);
2. stages each FMU's resources: its slave script, the project code it
   imports (``models/`` with the aircraft data, the ``fmus`` helpers, the
   ``design`` evaluator modules), its artifacts, a manifest
   (``project_code.json``: sha256 of every vendored file) and a
   ``requirements.txt`` of what the host's Python must provide;
3. packs it with pythonfmu's ``FmuBuilder`` and rewrites the archive with
   sorted entries and fixed time stamps (with the content-derived guid of
   :mod:`fmus.slave_base` the same inputs give the same bytes);
4. validates every FMU with ``fmpy.validation.validate_fmu`` (a problem
   fails the build) and writes ``DIR/build_manifest.json``.

The FMUs are listed in :data:`FMU_SPECS`; each has a unique script and
class name (pythonfmu imports a slave script by its module name).
"""
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLAVES_DIR = os.path.join(REPO_ROOT, "fmus", "slaves")
DEFAULT_ARTIFACTS_DIR = os.path.join("build", "design")
DEFAULT_OUTPUT_DIR = os.path.join("build", "fmus")
DEFAULT_TRIM = {"speed": 25.0, "altitude": 100.0, "gamma": 0.0}
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
HOST_REQUIREMENTS = ("numpy", "scipy")


class FmuBuildError(ValueError):
    """A build step failed; the message names the FMU and the step."""


@dataclass
class DesignStep:
    """A design command that writes one artifact: ``python -m design <args...> -o <artifact>``.

    ``args`` may contain ``{artifacts}`` (the artifacts folder) and ``{aircraft}``.
    """
    artifact: str
    args: tuple
    needs: tuple = ()


@dataclass
class FmuSpec:
    """One FMU: its slave script, class, vendored code and artifacts.

    Attributes
    ----------
    key : str, short name (``aircraft``, ``fault_injector``, ...)
    script : str, file name in fmus/slaves/ (unique module name)
    model_identifier : str, the slave class name (unique)
    fmus_modules : tuple of str, modules of the fmus package the slave imports
    design_modules : tuple of str, modules of the design package the slave imports
        (every FMU carries the union of these over all specs, see vendored_modules)
    artifacts : tuple of (resource name, artifact file name in the artifacts folder)
    """
    key: str
    script: str
    model_identifier: str
    fmus_modules: tuple = ("slave_base.py",)
    design_modules: tuple = ()
    artifacts: tuple = ()
    description: str = ""
    extra: dict = field(default_factory=dict)


DESIGN_STEPS = {
    "hinf_controller.json": DesignStep("hinf_controller.json", ("hinf", "--aircraft", "{aircraft}")),
    "polytopic.json": DesignStep("polytopic.json", ("polytopic", "--aircraft", "{aircraft}", "--grid", "0")),
    "fdi_model.json": DesignStep("fdi_model.json", ("fdi-model", "--aircraft", "{aircraft}")),
    # decay rate 1/s: filter poles near -1 1/s (the default 0 gives poles near -5e-4 1/s: residuals that
    # take minutes to build up and to decay); the FDI FMU's default thresholds were measured for it
    "fdi_filters.json": DesignStep("fdi_filters.json", ("fdi", "{artifacts}/fdi_model.json", "--decay-rate", "1.0",
                                                        "--quiet"), needs=("fdi_model.json",)),
}

FMU_SPECS = (
    FmuSpec("aircraft", "aircraft_fmu.py", "AircraftFmu",
            description="nonlinear aircraft with actuators, engine and fault inputs"),
    FmuSpec("fault_injector", "fault_injector_fmu.py", "FaultInjectorFmu",
            description="timed actuator faults as parameters"),
    FmuSpec("hinf_controller", "hinf_controller_fmu.py", "HinfControllerFmu",
            fmus_modules=("slave_base.py", "lti.py", "lti_slave.py"),
            artifacts=(("hinf_controller.json", "hinf_controller.json"),),
            description="H-infinity LTI controller"),
    FmuSpec("gain_scheduled_controller", "gain_scheduled_controller_fmu.py", "GainScheduledControllerFmu",
            fmus_modules=("slave_base.py", "gain_schedule.py"),
            artifacts=(("polytopic.json", "polytopic.json"),),
            description="gain-scheduled (GS-dsc) state feedback of the polytopic design"),
    FmuSpec("fdi_filter_bank", "fdi_filter_bank_fmu.py", "FdiFilterBankFmu",
            design_modules=("fdi_filter_bank.py", "fdi_model.py", "json_files.py"),
            artifacts=(("fdi_filters.json", "fdi_filters.json"), ("fdi_model.json", "fdi_model.json")),
            description="geometric LPV FDI filter bank with alarm thresholds"),
)


def spec_by_key(key):
    for spec in FMU_SPECS:
        if spec.key == key:
            return spec
    raise FmuBuildError(f"fmu: unknown FMU {key!r}; known: {', '.join(s.key for s in FMU_SPECS)}")


# ---------------------------------------------------------------------- design artifacts
def ensure_artifacts(specs, artifacts_dir, aircraft="faser", log=sys.stderr):
    """Run the design steps whose artifacts are missing; return {artifact name: path}."""
    needed = []
    for spec in specs:
        for _, name in spec.artifacts:
            if name not in needed:
                needed.append(name)
    paths = {}
    for name in needed:
        _ensure_one(name, artifacts_dir, aircraft, log, paths)
    return paths


def _ensure_one(name, artifacts_dir, aircraft, log, paths):
    if name in paths:
        return
    path = os.path.join(artifacts_dir, name)
    step = DESIGN_STEPS.get(name)
    if step is not None:
        for dep in step.needs:
            _ensure_one(dep, artifacts_dir, aircraft, log, paths)
    if not os.path.isfile(path):
        if step is None:
            raise FmuBuildError(f"artifact {name}: missing in {artifacts_dir} and no design step writes it")
        args = [a.format(artifacts=artifacts_dir, aircraft=aircraft) for a in step.args]
        cmd = [sys.executable, "-m", "design", *args, "-o", path]
        if log is not None:
            log.write(f"fmus build: {name} missing, running: python -m design {' '.join(args)} -o {path}\n")
            log.flush()
        env = dict(os.environ)
        env["PYTHONPATH"] = REPO_ROOT + os.pathsep + env.get("PYTHONPATH", "")
        proc = subprocess.run(cmd, cwd=os.getcwd(), env=env, capture_output=True, text=True)
        if proc.returncode != 0 or not os.path.isfile(path):
            last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
            raise FmuBuildError(f"artifact {name}: python -m design {args[0]} failed: {last}")
    paths[name] = path


def aircraft_config(aircraft="faser", trim_condition=None, substeps=1):
    """The aircraft FMU's ``artifacts/aircraft.json``: data name, default initial state (trim), substeps."""
    from design.trim import trim
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    from models.rigid_body import RigidBodyModel
    cond = dict(DEFAULT_TRIM, **(trim_condition or {}))
    data = load_aircraft(aircraft)
    point = trim(RigidBodyModel(data), cond["speed"], cond["altitude"], cond["gamma"])
    x0 = initial_state_from_trim(AircraftPlant(data), point)
    return {"format": "aircraft-fmu-config", "version": 1, "aircraft": aircraft,
            "trim": point.as_dict(), "initial_state": x0.tolist(), "substeps": int(substeps)}


def initial_state_from_trim(plant, point):
    """Plant state (19,) at a TrimPoint: rigid-body trim, actuators at the trim deflections, engine at trim thrust."""
    from models.plant import SURFACES
    from models.rigid_body import STATE_NAMES as RIGID
    values = {name: float(point.x[i]) for i, name in enumerate(RIGID)}
    values.update({s: float(point.u[1 + k]) for k, s in enumerate(SURFACES)})
    values["thrust"] = float(point.u[0])
    return plant.initial_state(values)


# ---------------------------------------------------------------------- staging and packing
def _sha256(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def _copy_package(src_pkg, dst_pkg, modules=None):
    """Copy a package (all .py and data files, or only ``modules`` + __init__.py), no caches."""
    os.makedirs(dst_pkg, exist_ok=True)
    if modules is None:
        for dirpath, dirnames, filenames in os.walk(src_pkg):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            rel = os.path.relpath(dirpath, src_pkg)
            os.makedirs(os.path.join(dst_pkg, rel), exist_ok=True)
            for fn in sorted(filenames):
                if fn.endswith((".pyc", ".pyo")):
                    continue
                shutil.copyfile(os.path.join(dirpath, fn), os.path.join(dst_pkg, rel, fn))
    else:
        for fn in ("__init__.py",) + tuple(modules):
            src = os.path.join(src_pkg, fn)
            if not os.path.isfile(src):
                raise FmuBuildError(f"{os.path.basename(src_pkg)}/{fn}: missing in the repository")
            shutil.copyfile(src, os.path.join(dst_pkg, fn))


def vendored_modules():
    """(fmus modules, design modules) every FMU carries: the union over FMU_SPECS.

    Every FMU carries the same project code, not just what its own slave
    imports: in one Python process the first copy of a package imported
    (``fmus``, ``design``) serves every FMU, so the first FMU loaded must
    hold the modules all the others need.
    """
    fm, dm = [], []
    for spec in FMU_SPECS:
        fm += [m for m in spec.fmus_modules if m not in fm]
        dm += [m for m in spec.design_modules if m not in dm]
    return tuple(fm), tuple(dm)


def stage_resources(spec, stage_dir, artifact_paths, aircraft="faser", substeps=1):
    """Fill ``stage_dir`` with what goes into the FMU's resources (besides the script and pythonfmu)."""
    fmus_modules, design_modules = vendored_modules()
    _copy_package(os.path.join(REPO_ROOT, "models"), os.path.join(stage_dir, "models"))
    _copy_package(os.path.join(REPO_ROOT, "fmus"), os.path.join(stage_dir, "fmus"), fmus_modules)
    _copy_package(os.path.join(REPO_ROOT, "design"), os.path.join(stage_dir, "design"), design_modules)
    art_dir = os.path.join(stage_dir, "artifacts")
    os.makedirs(art_dir, exist_ok=True)
    sources = {}
    for resource_name, artifact in spec.artifacts:
        shutil.copyfile(artifact_paths[artifact], os.path.join(art_dir, resource_name))
        sources[resource_name] = {"artifact": artifact, "sha256": _sha256(artifact_paths[artifact])}
    if spec.key == "fdi_filter_bank":
        _warn_threshold_calibration(artifact_paths["fdi_filters.json"])
    if spec.key == "aircraft":
        with open(os.path.join(art_dir, "aircraft.json"), "w") as fh:
            json.dump(aircraft_config(aircraft, substeps=substeps), fh, indent=1, sort_keys=True)
    files = {}
    for pkg in ("models", "fmus", "design"):
        root = os.path.join(stage_dir, pkg)
        for dirpath, _, filenames in os.walk(root):
            for fn in filenames:
                if fn.endswith(".py"):
                    path = os.path.join(dirpath, fn)
                    files[os.path.relpath(path, stage_dir).replace(os.sep, "/")] = _sha256(path)
    with open(os.path.join(stage_dir, "project_code.json"), "w") as fh:
        json.dump({"files": dict(sorted(files.items())), "artifacts": sources}, fh, indent=1, sort_keys=True)
    with open(os.path.join(stage_dir, "requirements.txt"), "w") as fh:
        fh.write(host_requirements())
    return [os.path.join(stage_dir, n) for n in sorted(os.listdir(stage_dir))]


def _warn_threshold_calibration(path, log=sys.stderr):
    """Warn when the bank was not designed with the decay rate the default thresholds were measured for."""
    try:
        with open(path) as fh:
            rate = json.load(fh).get("created_by", {}).get("options", {}).get("decay_rate")
    except (OSError, ValueError):
        return
    from importlib import import_module
    sys.path.insert(0, SLAVES_DIR)
    try:
        expected = import_module("fdi_filter_bank_fmu").THRESHOLDS_MEASURED_FOR_DECAY_RATE
    finally:
        sys.path.remove(SLAVES_DIR)
    if rate != expected and log is not None:
        log.write(f"fmus build: warning: {path} was designed with decay rate {rate!r}; the FDI FMU's default "
                  f"thresholds were measured for {expected}: set thresholds in the scenarios ([fdi] thresholds)\n")


def host_requirements():
    """requirements.txt text: the packages the host's Python needs, at the versions of this build."""
    from importlib.metadata import version
    lines = ["# Packages the FMU host's Python must provide (pythonfmu itself ships inside the FMU).",
             "# Install with: pythonfmu deploy -f THIS.fmu   (or pip install -r resources/requirements.txt)"]
    lines += [f"{name}=={version(name)}" for name in HOST_REQUIREMENTS]
    return "\n".join(lines) + "\n"


def normalize_zip(src, dst):
    """Rewrite an FMU archive with sorted entries and fixed time stamps and permissions."""
    with zipfile.ZipFile(src) as zin:
        entries = sorted((info.filename, zin.read(info.filename)) for info in zin.infolist()
                         if not info.is_dir())
    tmp = dst + ".tmp"
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for name, data in entries:
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            info.create_system = 3
            zout.writestr(info, data)
    os.replace(tmp, dst)


def build_fmu(spec, out_dir, artifact_paths, aircraft="faser", substeps=1):
    """Build, normalise and validate one FMU; returns its path."""
    from pythonfmu.builder import FmuBuilder
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"fmus_{spec.key}_") as tmp:
        stage = os.path.join(tmp, "stage")
        os.makedirs(stage)
        project_files = stage_resources(spec, stage, artifact_paths, aircraft, substeps)
        raw_dir = os.path.join(tmp, "raw")
        try:
            raw = FmuBuilder.build_FMU(os.path.join(SLAVES_DIR, spec.script), dest=raw_dir,
                                       project_files=project_files)
        except Exception as err:     # pythonfmu instantiates the slave: report what it said
            raise FmuBuildError(f"{spec.key}: pythonfmu build failed: {type(err).__name__}: {err}") from None
        target = os.path.join(out_dir, f"{spec.model_identifier}.fmu")
        normalize_zip(str(raw), target)
    problems = validate(target)
    if problems:
        raise FmuBuildError(f"{spec.key}: fmpy validation: {problems[0]} ({len(problems)} problem(s))")
    return target


def validate(path):
    """fmpy's validation problems of an FMU (empty list: valid)."""
    from fmpy.validation import validate_fmu
    return validate_fmu(path)


def build_fmus(out_dir=DEFAULT_OUTPUT_DIR, artifacts_dir=DEFAULT_ARTIFACTS_DIR, only=None, aircraft="faser",
               substeps=1, log=sys.stderr):
    """Build the FMUs (all, or the keys in ``only``) into ``out_dir``.

    Returns
    -------
    dict, the build manifest also written to ``out_dir/build_manifest.json``:
    ``fmus`` {key: {file, model_identifier, sha256, artifacts}}
    """
    from design.progress import ProgressBar
    specs = [spec_by_key(k) for k in only] if only else list(FMU_SPECS)
    artifact_paths = ensure_artifacts(specs, artifacts_dir, aircraft, log)
    manifest = {"format": "fmu-build-manifest", "version": 1, "aircraft": aircraft, "fmus": {}}
    old = _read_manifest(out_dir)
    with ProgressBar(len(specs), "building FMUs", stream=log) as bar:
        for spec in specs:
            path = build_fmu(spec, out_dir, artifact_paths, aircraft, substeps)
            manifest["fmus"][spec.key] = {
                "file": os.path.basename(path), "model_identifier": spec.model_identifier,
                "description": spec.description, "sha256": _sha256(path),
                "artifacts": {a: _sha256(artifact_paths[a]) for _, a in spec.artifacts}}
            bar.update()
    if only and old:
        merged = dict(old.get("fmus", {}))
        merged.update(manifest["fmus"])
        manifest["fmus"] = merged
    with open(os.path.join(out_dir, "build_manifest.json"), "w") as fh:
        json.dump(manifest, fh, indent=1, sort_keys=True)
    return manifest


def _read_manifest(out_dir):
    try:
        with open(os.path.join(out_dir, "build_manifest.json")) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None
