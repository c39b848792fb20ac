"""The FMUs the project builds, whatever the backend: one :class:`FmuSpec` per
component, the design artifacts each needs and the design step that writes a
missing one (:func:`ensure_artifacts`), and the aircraft FMU's configuration
(the trim it starts from).

May import: ``models``, ``design``.
"""
import contextlib
import os
import subprocess
import sys
from dataclasses import dataclass

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_ARTIFACTS_DIR = os.path.join("build", "design")
DEFAULT_OUTPUT_DIR = os.path.join("build", "fmus")
DEFAULT_TRIM = {"speed": 25.0, "altitude": 100.0, "gamma": 0.0}


class FmuBuildError(ValueError):
    """A build step failed; the message names the FMU and the step."""


@dataclass
class DesignStep:
    """A design command that writes one artifact: ``python -m design <args...> -o <artifact>``.

    ``args`` may contain ``{artifacts}`` (the artifacts folder), ``{aircraft}``, ``{decay_rate}`` (FDI_DECAY_RATE)
    and ``{<need>}`` (the path of the artifact ``<need>.json`` it needs).
    """
    artifact: str
    args: tuple
    needs: tuple = ()


@dataclass(frozen=True)
class DesignPoint:
    """Where an FMU's design point (:func:`design_point`) is read.

    ``artifact``: the artifact file name ("": the trim of the aircraft data's default initial state, see
    :func:`operating_choices`); ``path``: the keys leading, in that artifact, to the dict with ``speed_m_s``,
    ``altitude_m`` and ``gamma_rad`` (a missing one is 0); ``region``: the keys leading to the design region the
    point records as ``region`` (() for none).
    """
    artifact: str
    path: tuple = ()
    region: tuple = ()


@dataclass
class FmuSpec:
    """One FMU, the one registry of a component: everything the two backends' builds, the harness and the tests
    need to know about it (see "Adding a component" in docs/fmus.md).

    Attributes
    ----------
    key : str, short name (``aircraft``, ``fault_injector``, ...; ``fmus build --only``, the build manifest)
    script : str, file name in fmus/pythonfmu/slaves/ of the module holding the slave class; also the
        file name of the FMU's entry script (a unique top-level module name, see fmus.pythonfmu.build)
    model_identifier : str, the slave class name (unique); the FMU file is ``<model_identifier>.fmu``
        (:attr:`file_name`)
    harness_key : str, the name the harness gives the FMU (``harness.closed_loop.FMU_FILES``,
        ``harness.run.INSTANCE_OF``): the scenario's ``controller`` value for a controller (``hinf``,
        ``gain_scheduled``, ``envelope``), ``fdi``/``fdi_full`` for the FDI banks, else the instance name
    instance : str, the FMU's instance in the closed-loop wiring (``harness.closed_loop``): ``controller`` for
        every longitudinal controller, ``fdi`` for both FDI banks
    native_c : str, the C file in fmus/native/c/ implementing it ("": no native FMU); its ``model_data.h`` is
        written by ``fmus.native.codegen.GENERATORS[native_c]``
    native_sources : tuple of str, C sources it needs beyond ``fmus.native.build.COMMON_SOURCES``
    fmus_modules : tuple of str, modules of the fmus package the slave imports (paths relative to fmus/;
        the slave's own module is added by fmus.pythonfmu.build.vendored_modules)
    design_modules : tuple of str, modules of the design package the slave imports (paths relative to design/)
        (every FMU carries the union of these over all specs, see vendored_modules)
    artifacts : tuple of (resource name, artifact file name in the artifacts folder; for an aircraft other
        than FASER the file is ``<aircraft>_<name>``, see :func:`artifact_file`)
    design_steps : tuple of DesignStep, the design commands writing those artifacts (:data:`DESIGN_STEPS`)
    design_point : DesignPoint or None, where the flight condition it was designed for is read (None: it has
        none; :func:`design_point`)
    alarm_bank : str, the bank (design.fdi.alarm BANKS) of the alarm thresholds file it ships ("": none)
    residual_names : tuple, (artifact, list key, name key): where the names of its residuals are read,
        ``[entry[name key] for entry in artifact[list key]]`` (the thresholds file is checked against them
        before the build; () : none)
    description : str, one line (the build manifest, the component table of docs/fmu-variables.md)
    needs_surfaces : tuple of str, surfaces the slave names (an aircraft without them gets no such FMU,
        see :func:`specs_for_aircraft`)
    needs_propulsion : str, propulsion kind the design needs ("propeller": the envelope controller)
    default_scenario : str, harness/scenarios file whose start, stop and step are the FMU's DefaultExperiment
        (see :func:`default_experiment`)
    slave_script : str, the module in fmus/pythonfmu/slaves/ holding the slave class when it is not ``script``
        ("": ``script``; an FMU whose slave subclasses another's, e.g. ``fdi_lon_bank``)
    """
    key: str
    script: str
    model_identifier: str
    harness_key: str = ""
    instance: str = ""
    native_c: str = ""
    native_sources: tuple = ()
    fmus_modules: tuple = ("pythonfmu/slave_base.py",)
    design_modules: tuple = ()
    artifacts: tuple = ()
    design_steps: tuple = ()
    design_point: DesignPoint = None
    alarm_bank: str = ""
    residual_names: tuple = ()
    description: str = ""
    needs_surfaces: tuple = ()
    needs_propulsion: str = ""
    default_scenario: str = "default.toml"
    slave_script: str = ""

    @property
    def file_name(self):
        """The FMU's file name in an FMU folder, ``<model_identifier>.fmu``."""
        return self.model_identifier + ".fmu"


#: Decay rate (1/s) of the FDI filter bank ``fmus build`` designs, per aircraft (default 1.0). FASER: poles
#: near -1 1/s, for which the FDI FMU's default thresholds were measured; the 747: 0.5 1/s, the rate of its
#: Python closed loop (``python -m design fdi-sim --aircraft b747``), whose residuals the scenarios' thresholds fit.
FDI_DECAY_RATE = {"faser": 1.0, "b747": 0.5}

FMU_SPECS = (
    FmuSpec("aircraft", "aircraft_fmu.py", "AircraftFmu", harness_key="aircraft", instance="aircraft",
            native_c="aircraft.c",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py"),
            design_point=DesignPoint(""),
            description="nonlinear aircraft with actuators, engine and fault inputs"),
    FmuSpec("fault_injector", "fault_injector_fmu.py", "FaultInjectorFmu", harness_key="faults", instance="faults",
            native_c="fault_injector.c",
            description="timed actuator faults as parameters"),
    FmuSpec("hinf_controller", "hinf_controller_fmu.py", "HinfControllerFmu", harness_key="hinf",
            instance="controller", native_c="lti_controller.c",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/lti.py", "pythonfmu/lti_slave.py"),
            artifacts=(("hinf_controller.json", "hinf_controller.json"),),
            design_steps=(DesignStep("hinf_controller.json", ("hinf", "--aircraft", "{aircraft}")),),
            design_point=DesignPoint("hinf_controller.json", ("trim",)),
            description="H-infinity LTI controller"),
    FmuSpec("envelope_controller", "envelope_controller_fmu.py", "EnvelopeControllerFmu", harness_key="envelope",
            instance="controller", native_c="envelope.c",
            design_modules=("control/envelope_schedule.py",), needs_propulsion="propeller",
            artifacts=(("envelope_controller.json", "envelope_controller.json"),),
            design_steps=(DesignStep("envelope_controller.json", ("envelope-controller", "--aircraft", "{aircraft}",
                                                                  "--no-steps", "--quiet")),),
            default_scenario="envelope_climb.toml",
            description="envelope-wide gamma/speed tracking controller (LQI gains on a V x h grid)"),
    FmuSpec("gain_scheduled_controller", "gain_scheduled_controller_fmu.py", "GainScheduledControllerFmu",
            harness_key="gain_scheduled", instance="controller", native_c="gain_scheduled.c",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/gain_schedule.py"),
            artifacts=(("polytopic.json", "polytopic.json"),),
            design_steps=(DesignStep("polytopic.json", ("polytopic", "--aircraft", "{aircraft}", "--grid", "0")),),
            design_point=DesignPoint("polytopic.json", ("derivatives", "reference"), region=("region",)),
            default_scenario="gain_scheduled_elevator.toml",
            description="gain-scheduled (GS-dsc) state feedback of the polytopic design",
            needs_surfaces=("right_aileron", "left_aileron", "rudder")),
    FmuSpec("lateral_controller", "lateral_controller_fmu.py", "LateralControllerFmu", harness_key="lateral",
            instance="lateral", native_c="lateral.c",
            design_modules=("control/lateral_law.py",),
            artifacts=(("lateral_controller.json", "lateral_controller.json"),),
            design_steps=(DesignStep("lateral_controller.json", ("lateral", "--aircraft", "{aircraft}", "--quiet")),),
            default_scenario="heading_change.toml",
            description="scheduled lateral-directional controller: roll and heading hold, yaw damping",
            needs_surfaces=("right_aileron", "left_aileron", "right_flap", "left_flap", "rudder"),
            needs_propulsion="propeller"),
    FmuSpec("fdi_filter_bank", "fdi_filter_bank_fmu.py", "FdiFilterBankFmu", harness_key="fdi", instance="fdi",
            native_c="filter_bank.c", native_sources=("alarm.h", "alarm.c"),
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py", "pythonfmu/nominal_actuators.py",
                          "pythonfmu/alarm_slave.py"),
            design_modules=("fdi/filter_bank.py", "fdi/model.py", "fdi/stabilizer_lpv.py", "common/json_files.py",
                            "fdi/alarm.py"),
            artifacts=(("fdi_filters.json", "fdi_filters.json"), ("fdi_model.json", "fdi_model.json")),
            design_steps=(
                DesignStep("fdi_model.json", ("fdi-model", "--aircraft", "{aircraft}")),
                # decay rate 1/s: filter poles near -1 1/s (the default 0 gives poles near -5e-4 1/s: residuals that
                # take minutes to build up and to decay); the FDI FMU's default thresholds were measured for it
                DesignStep("fdi_filters.json", ("fdi", "{fdi_model}", "--decay-rate", "{decay_rate}", "--quiet"),
                           needs=("fdi_model.json",))),
            design_point=DesignPoint("fdi_model.json", ("reference",)), alarm_bank="longitudinal",
            residual_names=("fdi_filters.json", "filters", "fault"),
            description="geometric LPV FDI filter bank with alarm thresholds"),
    FmuSpec("fdi_full_bank", "fdi_full_bank_fmu.py", "FdiFullBankFmu", harness_key="fdi_full", instance="fdi",
            native_c="full_bank.c", native_sources=("alarm.h", "alarm.c"),
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py", "pythonfmu/nominal_actuators.py"),
            design_modules=("fdi/scheduled_projection.py", "fdi/full_scheduling.py"),
            artifacts=(("fdi_full_bank.json", "fdi_full_bank.json"),
                       ("fdi_full_model.json", "fdi_full_model.json")),
            design_steps=(
                DesignStep("fdi_full_model.json", ("fdi-full-model", "--aircraft", "{aircraft}")),
                # the air-data bank (air.V, air.alpha, air.beta from the sensors FMU): decoupled from the translational
                # gust; the wind weight of light turbulence, the better one for the lateral rows in light and moderate
                # turbulence (docs/fdi-in-flight.md, "Air data: the full bank decoupled from the translational gust")
                DesignStep("fdi_full_bank.json", ("fdi-full-bank", "{fdi_full_model}", "--decay-rate", "1.0",
                                                  "--air-data", "--wind-level", "light", "--quiet"),
                           needs=("fdi_full_model.json",))),
            alarm_bank="full", residual_names=("fdi_full_bank.json", "groups", "name"),
            default_scenario="heading_change.toml",
            description="geometric FDI bank on the full model, decoupled at the measured flight condition: all seven "
                        "channels in isolable groups",
            needs_surfaces=("right_aileron", "left_aileron", "right_flap", "left_flap", "rudder"),
            needs_propulsion="propeller"),
    FmuSpec("environment", "environment_fmu.py", "EnvironmentFmu", harness_key="environment", instance="environment",
            native_c="environment.c", native_sources=("random_stream.h", "random_stream.c"),
            default_scenario="turbulence_noise.toml",
            description="Dryden turbulence and steady wind (the aircraft's wind inputs)"),
    FmuSpec("sensors", "sensors_fmu.py", "SensorsFmu", harness_key="sensors", instance="sensors",
            native_c="sensors.c", native_sources=("random_stream.h", "random_stream.c"),
            default_scenario="turbulence_noise.toml",
            description="sensor models: noise, bias, quantisation, sample rate"),
)

#: FMUs ``fmus build`` builds only when named (``--only``): not part of the default build, whose FMUs and
#: vendored code they leave unchanged (their slave classes live in a module every FMU carries).
OPTIONAL_SPECS = (
    FmuSpec("fdi_lon_bank", "fdi_lon_bank_fmu.py", "FdiLonBankFmu", harness_key="fdi_lon", instance="fdi",
            native_c="full_bank.c", native_sources=("alarm.h", "alarm.c"), slave_script="fdi_full_bank_fmu.py",
            fmus_modules=("pythonfmu/slave_base.py", "pythonfmu/shared_models.py", "pythonfmu/nominal_actuators.py"),
            design_modules=("fdi/scheduled_projection.py", "fdi/full_scheduling.py"),
            artifacts=(("fdi_lon_bank.json", "fdi_lon_bank.json"),),
            design_steps=(DesignStep("fdi_lon_bank.json", ("fdi-lon-bank", "--aircraft", "{aircraft}", "--quiet")),),
            alarm_bank="projection", residual_names=("fdi_lon_bank.json", "groups", "name"),
            description="scheduled projection FDI bank of the longitudinal motion with air data (thrust, elevator; "
                        "any aircraft; docs/fdi-in-flight.md)"),
)

#: The longitudinal FDI bank (``[fdi] bank``, design.fdi.alarm BANKS) a scenario flies when it names none and has
#: no heading or roll command, per aircraft (default "longitudinal", the observer bank FdiFilterBankFmu):
#: "projection", the longitudinal projection bank with air data, where it meets more of issue 24's targets on
#: its held-out campaign than the observer bank (docs/fdi-evaluation-projection.md); its FMU FdiLonBankFmu
#: is then part of the aircraft's default build (:func:`default_specs`), with its thresholds file.
DEFAULT_LON_BANK = {"faser": "longitudinal", "b747": "projection"}


def default_lon_bank(aircraft="faser"):
    """The ``[fdi] bank`` of a scenario of the aircraft that names none (and flies no lateral command)."""
    return DEFAULT_LON_BANK.get(aircraft, "longitudinal")


def default_specs(aircraft="faser"):
    """The specs ``fmus build`` builds without ``--only`` for the aircraft (before :func:`specs_for_aircraft`):
    :data:`FMU_SPECS`, and FdiLonBankFmu where the projection bank is the aircraft's default longitudinal bank."""
    extra = [s for s in OPTIONAL_SPECS if s.key == "fdi_lon_bank" and default_lon_bank(aircraft) == "projection"]
    return list(FMU_SPECS) + extra


#: The design step of each artifact file name (from the specs' ``design_steps``: those a default build runs).
DESIGN_STEPS = {step.artifact: step for spec in FMU_SPECS for step in spec.design_steps}
#: ... and those of the optional specs (run when such an FMU is built and its artifact is missing).
OPTIONAL_DESIGN_STEPS = {step.artifact: step for spec in OPTIONAL_SPECS for step in spec.design_steps}
#: The committed thresholds files ``<aircraft>_<bank>.json`` (written by ``python -m harness thresholds``) that
#: ``fmus build`` ships as the FDI FMUs' defaults when no --thresholds is given.
DEFAULT_THRESHOLDS_DIR = os.path.join(REPO_ROOT, "fmus", "thresholds")


def alarm_thresholds(paths, aircraft="faser"):
    """{bank: (path, checked document)} of the thresholds files to ship: ``paths`` (a list of files, each
    for this aircraft and a bank, one per bank) or, with None, the committed defaults of the aircraft in
    :data:`DEFAULT_THRESHOLDS_DIR` that exist. ThresholdsFileError naming the file otherwise."""
    from design.fdi.alarm import BANKS, ThresholdsFileError, load_thresholds
    if paths is None:
        paths = [p for p in (os.path.join(DEFAULT_THRESHOLDS_DIR, f"{aircraft}_{b}.json") for b in BANKS)
                 if os.path.isfile(p)]
    out = {}
    for path in paths:
        doc = load_thresholds(path, aircraft=aircraft)
        if doc["bank"] in out:
            raise ThresholdsFileError(f"{os.path.basename(path)}: bank: a second file for the {doc['bank']} bank "
                                      f"(the first: {os.path.basename(out[doc['bank']][0])})")
        out[doc["bank"]] = (path, doc)
    return out


#: The profile whose files are the FMU defaults (fmus/thresholds/<aircraft>_<bank>.json).
DEFAULT_PROFILE = "default"


def threshold_profile_path(profile, aircraft, bank):
    """The thresholds file of a profile: :data:`DEFAULT_PROFILE` -> ``fmus/thresholds/<aircraft>_<bank>.json``
    (what ``fmus build`` ships), another name -> ``fmus/thresholds/<profile>/<aircraft>_<bank>.json`` (a design
    over another stated distribution, e.g. ``calm``: calm air, the library scenarios' conditions)."""
    name = f"{aircraft}_{bank}.json"
    if profile == DEFAULT_PROFILE:
        return os.path.join(DEFAULT_THRESHOLDS_DIR, name)
    return os.path.join(DEFAULT_THRESHOLDS_DIR, profile, name)


def threshold_profiles(aircraft, bank):
    """Names of the profiles with a thresholds file for this aircraft and bank (sorted list)."""
    out = [DEFAULT_PROFILE] if os.path.isfile(threshold_profile_path(DEFAULT_PROFILE, aircraft, bank)) else []
    if os.path.isdir(DEFAULT_THRESHOLDS_DIR):
        out += sorted(d for d in os.listdir(DEFAULT_THRESHOLDS_DIR)
                      if os.path.isfile(threshold_profile_path(d, aircraft, bank)) and d != DEFAULT_PROFILE)
    return out


def artifact_file(name, aircraft="faser"):
    """File name of a design artifact in the artifacts folder: ``name`` for FASER, ``<aircraft>_<name>`` else."""
    return name if aircraft == "faser" else f"{aircraft}_{name}"


def specs_for_aircraft(specs, aircraft="faser"):
    """(specs the aircraft can have, {key: why skipped}): a spec whose ``needs_surfaces`` the aircraft lacks
    is skipped (the gain-scheduled regulator commands FASER's aileron pair and single rudder)."""
    from models.aircraft_data import load_aircraft
    data = load_aircraft(aircraft)
    surfaces = data.surfaces
    kept, skipped = [], {}
    for spec in specs:
        missing = [s for s in spec.needs_surfaces if s not in surfaces]
        if spec.needs_propulsion and data.propulsion_kind != spec.needs_propulsion:
            skipped[spec.key] = (f"{aircraft} has {data.propulsion_kind} propulsion; the design of this FMU "
                                 f"needs {spec.needs_propulsion} (throttle limits)")
        elif missing:
            skipped[spec.key] = (f"{aircraft} has no {', '.join(missing)} (its surfaces: {', '.join(surfaces)}); "
                                 f"the slave commands {', '.join(spec.needs_surfaces)}")
        else:
            kept.append(spec)
    return kept, skipped


def spec_by_key(key):
    for spec in FMU_SPECS + OPTIONAL_SPECS:
        if spec.key == key:
            return spec
    raise FmuBuildError(f"fmu: unknown FMU {key!r}; known: {', '.join(s.key for s in FMU_SPECS + OPTIONAL_SPECS)}")


# ---------------------------------------------------------------------- design artifacts
def ensure_artifacts(specs, artifacts_dir, aircraft="faser", log=sys.stderr):
    """Run the design steps whose artifacts are missing; return {artifact name: path}.

    The path of artifact ``name`` is ``artifacts_dir/artifact_file(name, aircraft)``."""
    needed = []
    for spec in specs:
        for _, name in spec.artifacts:
            if name not in needed:
                needed.append(name)
    paths = {}
    with _artifacts_lock(artifacts_dir, bool(needed)):
        for name in needed:
            _ensure_one(name, artifacts_dir, aircraft, log, paths)
    return paths


@contextlib.contextmanager
def _artifacts_lock(artifacts_dir, needed):
    """Hold ``artifacts_dir/.lock`` (POSIX advisory lock) while artifacts are checked and designed, so that two
    builds sharing the folder (two ``fmus build`` commands, parallel test processes) never design the same
    artifact at once nor read one half-written. No lock where ``fcntl`` is missing (Windows)."""
    try:
        import fcntl
    except ImportError:
        fcntl = None
    if fcntl is None or not needed:
        yield
        return
    os.makedirs(artifacts_dir, exist_ok=True)
    with open(os.path.join(artifacts_dir, ".lock"), "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _ensure_one(name, artifacts_dir, aircraft, log, paths):
    if name in paths:
        return
    path = os.path.join(artifacts_dir, artifact_file(name, aircraft))
    step = DESIGN_STEPS.get(name) or OPTIONAL_DESIGN_STEPS.get(name)
    if step is not None:
        for dep in step.needs:
            _ensure_one(dep, artifacts_dir, aircraft, log, paths)
    if not os.path.isfile(path):
        if step is None:
            raise FmuBuildError(f"artifact {name}: missing in {artifacts_dir} and no design step writes it")
        fields = {"artifacts": artifacts_dir, "aircraft": aircraft,
                  "decay_rate": repr(FDI_DECAY_RATE.get(aircraft, 1.0))}
        fields.update({dep.removesuffix(".json"): paths[dep] for dep in step.needs})   # {fdi_model}: its path
        args = [a.format(**fields) if "{" in a else a for a in step.args]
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
    from design.common.artifact_schema import load_artifact
    load_artifact(path, FmuBuildError, name)     # every key the FMUs read, finite, of the right shape
    paths[name] = path


def operating_choices(data):
    """(default trim condition {speed, altitude, gamma}, held surfaces {name: rad} or None, extra aircraft
    outputs) of an aircraft, from its data file's ``controller`` block (FASER has none: DEFAULT_TRIM).

    ``reference`` gives the default trim (the controller's design point), ``held`` the surfaces held in the
    trim (the 747: the elevator at 0.0348 rad, the stabiliser trims), ``acceleration`` adds the aircraft
    output ``Vdot_g`` (the controller's fifth measurement).
    """
    block = (getattr(data, "raw", None) or {}).get("controller") or {}
    ref = block.get("reference") or {}
    cond = dict(DEFAULT_TRIM)
    if "speed_m_s" in ref:
        cond["speed"] = float(ref["speed_m_s"])
    if "altitude_m" in ref:
        cond["altitude"] = float(ref["altitude_m"])
    held = dict(block["held"]) if block.get("held") else None
    extra = ["Vdot_g"] if block.get("acceleration") else []
    return cond, held, extra
def aircraft_data_record(aircraft="faser"):
    """Which aircraft data an FMU is built from: {name, file, sha256} (and aero_tables, aero_tables_sha256).

    ``aircraft`` is a known name (``models/data/<name>.json``) or the path of a data JSON file;
    the files are named without their folder (no absolute path goes into an FMU).
    """
    import hashlib
    import json
    from models.aircraft_data import DATA_DIR, load_aircraft
    data = load_aircraft(aircraft)          # validated (DataFileError naming the field otherwise)
    path = aircraft if (os.sep in str(aircraft) or str(aircraft).endswith(".json")) else \
        os.path.join(DATA_DIR, f"{aircraft}.json")
    with open(path, "rb") as fh:
        raw = fh.read()
    record = {"name": data.name if aircraft == path else aircraft, "file": os.path.basename(path),
              "sha256": hashlib.sha256(raw).hexdigest()}
    tables_name = json.loads(raw).get("aero_tables")
    if isinstance(tables_name, str):                # the table file of a control-affine-tables aircraft
        tables = os.path.join(os.path.dirname(os.path.abspath(path)), tables_name)
        with open(tables, "rb") as fh:
            record.update(aero_tables=os.path.basename(tables),
                          aero_tables_sha256=hashlib.sha256(fh.read()).hexdigest())
    return record


def design_point(spec, artifact_paths, aircraft="faser"):
    """The flight condition an FMU was designed or configured for: {speed_m_s, altitude_m, gamma_rad}
    (plus ``region`` for the gain schedule), or None (the fault injector has none); where it is read is the
    spec's :class:`DesignPoint`."""
    import json
    where = spec.design_point
    if where is None:
        return None
    if not where.artifact:            # the aircraft: the trim of its default initial state
        from models.aircraft_data import load_aircraft
        cond = operating_choices(load_aircraft(aircraft))[0]
        return {"speed_m_s": cond["speed"], "altitude_m": cond["altitude"], "gamma_rad": cond["gamma"]}
    with open(artifact_paths[where.artifact]) as fh:
        art = json.load(fh)

    def dig(keys):
        value = art
        for key in keys:
            value = value[key]
        return value
    ref = dig(where.path)
    if where.region:
        ref = dict(ref, region=dig(where.region))
    point = {k: float(ref.get(k, 0.0)) for k in ("speed_m_s", "altitude_m", "gamma_rad")}
    if "region" in ref:
        point["region"] = ref["region"]
    return point


#: The scenario of an aircraft other than FASER whose start, stop and step the components of ``default.toml``
#: take (FASER's default scenario flies FASER).
AIRCRAFT_DEFAULT_SCENARIO = {"b747": "b747_nominal.toml"}
SCENARIOS_DIR = os.path.join(REPO_ROOT, "harness", "scenarios")


def default_experiment(spec, aircraft="faser"):
    """{"start_time", "stop_time", "step_size"} (s) of the FMU's DefaultExperiment: those of its default scenario
    (``spec.default_scenario`` in harness/scenarios, read as data; ``AIRCRAFT_DEFAULT_SCENARIO`` for the
    components of ``default.toml`` of another aircraft). FmuBuildError naming the file when it is unreadable."""
    import tomllib
    name = spec.default_scenario
    if name == "default.toml":
        name = AIRCRAFT_DEFAULT_SCENARIO.get(aircraft, name)
    path = os.path.join(SCENARIOS_DIR, name)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
        return {"start_time": float(data.get("start_time", 0.0)), "stop_time": float(data["stop_time"]),
                "step_size": float(data["step_size"])}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise FmuBuildError(f"{spec.key}: default scenario {path}: {type(err).__name__}: {err}") from None


def provenance(spec, artifact_paths, aircraft="faser"):
    """What goes into an FMU's ``resources/provenance.json`` and its model description."""
    return {"aircraft_data": aircraft_data_record(aircraft), "design_point": design_point(spec, artifact_paths, aircraft)}


def aircraft_config(aircraft="faser", trim_condition=None, substeps=1):
    """The aircraft FMU's ``artifacts/aircraft.json``: data name, default initial state (trim), substeps,
    extra outputs (see :func:`operating_choices`)."""
    from design.flight.trim import trim
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    from models.rigid_body import RigidBodyModel
    data = load_aircraft(aircraft)
    default, held, extra = operating_choices(data)
    cond = dict(default, **(trim_condition or {}))
    point = trim(RigidBodyModel(data), cond["speed"], cond["altitude"], cond["gamma"], held=held)
    x0 = initial_state_from_trim(AircraftPlant(data), point)
    config = {"format": "aircraft-fmu-config", "version": 1, "aircraft": aircraft,
              "trim": point.as_dict(), "initial_state": x0.tolist(), "substeps": int(substeps)}
    if extra:
        config["extra_outputs"] = extra
    return config


def channels_config(aircraft="faser"):
    """The fault injector's ``artifacts/channels.json``: the aircraft's fault channels in models.faults order."""
    from models.aircraft_data import load_aircraft
    data = load_aircraft(aircraft)
    return {"format": "fault-channels", "version": 1, "aircraft": aircraft,
            "channels": ["thrust"] + list(data.surfaces)}


def sensors_config(aircraft="faser"):
    """The sensors FMU's ``artifacts/sensors.json``: the signals it measures, which follow the aircraft's
    actuator set (:func:`models.sensors.sensed_signals` of its surfaces)."""
    from models.aircraft_data import load_aircraft
    from models.sensors import sensed_signals
    return {"format": "sensed-signals", "version": 1, "aircraft": aircraft,
            "signals": list(sensed_signals(tuple(load_aircraft(aircraft).surfaces)))}


def initial_state_from_trim(plant, point):
    """Plant state (19,) at a TrimPoint: rigid-body trim, actuators at the trim deflections, engine at trim thrust."""
    from models.rigid_body import STATE_NAMES as RIGID
    values = {name: float(point.x[i]) for i, name in enumerate(RIGID)}
    values.update({s: float(point.u[1 + k]) for k, s in enumerate(plant.surfaces)})
    values["thrust"] = float(point.u[0])
    return plant.initial_state(values)
