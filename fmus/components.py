"""The FMUs the project builds, whatever the backend: one :class:`FmuSpec` per
component, the design artifacts each needs and the design step that writes a
missing one (:func:`ensure_artifacts`), and the aircraft FMU's configuration
(the trim it starts from).

May import: ``models``, ``design``.
"""
import os
import subprocess
import sys
from dataclasses import dataclass, field

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_ARTIFACTS_DIR = os.path.join("build", "design")
DEFAULT_OUTPUT_DIR = os.path.join("build", "fmus")
DEFAULT_TRIM = {"speed": 25.0, "altitude": 100.0, "gamma": 0.0}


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
    script : str, file name in fmus/pythonfmu/slaves/ of the module holding the slave class; also the
        file name of the FMU's entry script (a unique top-level module name, see fmus.pythonfmu.build)
    model_identifier : str, the slave class name (unique)
    fmus_modules : tuple of str, modules of the fmus package the slave imports (paths relative to fmus/;
        the slave's own module is added by fmus.pythonfmu.build.vendored_modules)
    design_modules : tuple of str, modules of the design package the slave imports (paths relative to design/)
        (every FMU carries the union of these over all specs, see vendored_modules)
    artifacts : tuple of (resource name, artifact file name in the artifacts folder)
    """
    key: str
    script: str
    model_identifier: str
    fmus_modules: tuple = ("pythonfmu/slave_base.py",)
    design_modules: tuple = ()
    artifacts: tuple = ()
    description: str = ""
    extra: dict = field(default_factory=dict)


DESIGN_STEPS = {
    "hinf_controller.json": DesignStep("hinf_controller.json", ("hinf", "--aircraft", "{aircraft}")),
    "polytopic.json": DesignStep("polytopic.json", ("polytopic", "--aircraft", "{aircraft}", "--grid", "0")),
    "lateral_controller.json": DesignStep("lateral_controller.json", ("lateral", "--aircraft", "{aircraft}",
                                                                      "--quiet")),
    "fdi_full_model.json": DesignStep("fdi_full_model.json", ("fdi-full-model", "--aircraft", "{aircraft}")),
    "fdi_full_filters.json": DesignStep("fdi_full_filters.json", ("fdi", "{artifacts}/fdi_full_model.json",
                                                                  "--decay-rate", "1.0", "--quiet"),
                                        needs=("fdi_full_model.json",)),
    "fdi_model.json": DesignStep("fdi_model.json", ("fdi-model", "--aircraft", "{aircraft}")),
    # decay rate 1/s: filter poles near -1 1/s (the default 0 gives poles near -5e-4 1/s: residuals that
    # take minutes to build up and to decay); the FDI FMU's default thresholds were measured for it
    "fdi_filters.json": DesignStep("fdi_filters.json", ("fdi", "{artifacts}/fdi_model.json", "--decay-rate", "1.0",
                                                        "--quiet"), needs=("fdi_model.json",)),
}

FMU_SPECS = (
    FmuSpec("aircraft", "aircraft_fmu.py", "AircraftFmu",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py"),
            description="nonlinear aircraft with actuators, engine and fault inputs"),
    FmuSpec("fault_injector", "fault_injector_fmu.py", "FaultInjectorFmu",
            description="timed actuator faults as parameters"),
    FmuSpec("hinf_controller", "hinf_controller_fmu.py", "HinfControllerFmu",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/lti.py", "pythonfmu/lti_slave.py"),
            artifacts=(("hinf_controller.json", "hinf_controller.json"),),
            description="H-infinity LTI controller"),
    FmuSpec("gain_scheduled_controller", "gain_scheduled_controller_fmu.py", "GainScheduledControllerFmu",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/gain_schedule.py"),
            artifacts=(("polytopic.json", "polytopic.json"),),
            description="gain-scheduled (GS-dsc) state feedback of the polytopic design"),
    FmuSpec("lateral_controller", "lateral_controller_fmu.py", "LateralControllerFmu",
            design_modules=("control/lateral_law.py",),
            artifacts=(("lateral_controller.json", "lateral_controller.json"),),
            description="scheduled lateral-directional controller: roll and heading hold, yaw damping"),
    FmuSpec("fdi_filter_bank", "fdi_filter_bank_fmu.py", "FdiFilterBankFmu",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py"),
            design_modules=("fdi/filter_bank.py", "fdi/model.py", "common/json_files.py"),
            artifacts=(("fdi_filters.json", "fdi_filters.json"), ("fdi_model.json", "fdi_model.json")),
            description="geometric LPV FDI filter bank with alarm thresholds"),
    FmuSpec("fdi_full_bank", "fdi_full_bank_fmu.py", "FdiFullBankFmu",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py", "pythonfmu/nominal_actuators.py"),
            design_modules=("fdi/filter_bank.py", "fdi/full_scheduling.py"),
            artifacts=(("fdi_full_filters.json", "fdi_full_filters.json"),
                       ("fdi_full_model.json", "fdi_full_model.json")),
            description="geometric FDI filter bank on the full model: all seven channels in isolable groups"),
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
    from design.flight.trim import trim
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
