"""Run one scenario through the FMUs: ``run_scenario(path_or_scenario, out_dir)``.

The steps, each a function that ``run``, ``check``, ``sweep``, ``test`` and ``campaign`` compose:

* :func:`prepare_run`: read and check the scenario; find the FMUs (building
  missing ones with :func:`fmus.build.build_fmus`); trim the aircraft at the
  scenario's flight condition (an impossible trim is a ScenarioError naming
  ``trim.*``); declare the wiring (:mod:`harness.closed_loop`) and check it
  (:mod:`harness.wiring`) before instantiating anything (``harness check``
  stops here);
* :func:`simulate`: co-simulate (:mod:`harness.master`) with a progress bar;
* :func:`run_summary`: the metrics (:mod:`harness.metrics`) and the summary;
* :func:`write_run_files`: ``timeseries.csv``, ``summary.json`` and the plots
  (:mod:`harness.report`);
* :func:`check_completed`: :class:`RunFailed` (or :class:`RunInterrupted`)
  for a run that stopped early; it still wrote all three with what it logged.
"""
import atexit
import hashlib
import json
import os
import shutil
import signal
import sys
import tempfile
from dataclasses import dataclass

import numpy as np

from fmus.components import FMU_SPECS, OPTIONAL_SPECS
from harness.closed_loop import FMU_FILES, closed_loop_wiring, fdi_key, trim_references
from harness.master import Master
from harness.metrics import detection_metrics
from harness.report import write_plots, write_summary, write_timeseries
from harness.scenario import Scenario, ScenarioError, load_scenario
from harness.signals import SignalNote, signal_name
from harness.wiring import check_wiring

DEFAULT_FMU_DIR = os.path.join("build", "fmus")


_EXTRACTED = {}


def extract_once(path):
    """Folder of the extracted FMU, extracted once per process (same bytes -> same folder).

    pythonfmu slaves run in the host's Python: the first copy of a module
    (``models``, a slave script) imported in a process stays in ``sys.modules``
    and keeps finding its data files where it was extracted. The folders are
    therefore kept until the process exits, and reused by later runs.
    """
    from fmpy import extract
    with open(path, "rb") as fh:
        key = hashlib.sha256(fh.read()).hexdigest()
    folder = _EXTRACTED.get(key)
    if folder is None or not os.path.isdir(folder):
        if not _EXTRACTED:
            atexit.register(_remove_extracted)
        folder = extract(path, tempfile.mkdtemp(prefix="harness_fmu_"))
        _EXTRACTED[key] = folder
    return folder


def _remove_extracted():
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)


class RunFailed(RuntimeError):
    """The co-simulation stopped before its end; files were written with what was logged."""


class RunInterrupted(RunFailed):
    """SIGINT or SIGTERM stopped the co-simulation; files were written with what was logged (status
    ``interrupted``); ``signum`` is the signal's number."""

    def __init__(self, message, signum=signal.SIGINT):
        super().__init__(message)
        self.signum = signum


#: The files a run writes in its output folder (cleared before a run, with those an earlier
#: summary.json lists, so that old and new results never sit side by side).
RESULT_FILES = ("timeseries.csv", "summary.json", "flight.png", "residuals.png")


def check_result_paths(out_dir):
    """ScenarioError naming ``-o`` unless ``out_dir`` can be a folder and every result file in it a file
    (a folder named timeseries.csv, a file where the folder should be, ...), checked before the run."""
    from design.common.output_paths import OutputPathError, check_output_path
    try:
        check_output_path(out_dir, "folder")
        for name in RESULT_FILES:
            check_output_path(os.path.join(out_dir, name), "file")
    except OutputPathError as err:
        raise ScenarioError(f"-o: {err}") from None


def clear_results(out_dir):
    """Remove the result files of an earlier run from ``out_dir`` (only those: other files stay)."""
    names = set(RESULT_FILES)
    try:
        with open(os.path.join(out_dir, "summary.json")) as fh:
            listed = json.load(fh).get("files", [])
        names.update(n for n in listed if isinstance(n, str) and n == os.path.basename(n))
    except (OSError, ValueError, AttributeError):
        pass
    for name in sorted(names):
        path = os.path.join(out_dir, name)
        if os.path.isfile(path) or os.path.islink(path):
            os.remove(path)


def aircraft_models(scenario):
    """(AircraftData, RigidBodyModel, AircraftPlant) of the scenario's aircraft (ScenarioError naming ``aircraft``)."""
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    from models.rigid_body import RigidBodyModel
    try:
        data = load_aircraft(scenario.aircraft)
    except ValueError as err:
        text = str(err).removeprefix("aircraft: ")
        raise ScenarioError(f"aircraft: {scenario.aircraft}: {text}") from None
    return data, RigidBodyModel(data), AircraftPlant(data)


def aircraft_models_key(scenario):
    """What :func:`aircraft_models` depends on (the key under which a :class:`RunCache` keeps them)."""
    return (scenario.aircraft,)


def trim_scenario(scenario, models=None):
    """(AircraftPlant, TrimPoint, initial state dict, hold-command dict, measured outputs at trim).

    ``models``: :func:`aircraft_models` of the scenario, made here when None."""
    from design.flight.trim import TrimError, trim
    from fmus.components import initial_state_from_trim, operating_choices
    from models.atmosphere import G0
    data, model, plant = models if models is not None else aircraft_models(scenario)
    tr = scenario.trim
    _, held, extra = operating_choices(data)     # surfaces held in trim (the 747's elevator), Vdot_g
    try:
        point = trim(model, tr.speed, tr.altitude, tr.gamma, held=held)
    except (TrimError, ValueError) as err:
        text = str(err)
        key = text.split(":")[0]
        if key not in ("altitude", "gamma", "speed"):
            # the flight-path angle is to blame when the same speed and altitude trim in level flight
            key = "gamma" if tr.gamma != 0.0 and _level_trim_exists(model, tr, held) else "speed"
        if key == "gamma" and "gamma" not in text:
            text = f"no trim at gamma = {tr.gamma:g} rad: {text}"
        raise ScenarioError(f"trim.{key}: {text}") from None
    x0 = initial_state_from_trim(plant, point)
    initial = {name: float(x0[i]) for i, name in enumerate(plant.state_names)}
    hold = dict(zip(plant.command_names, (float(v) for v in plant.hold_commands(x0))))
    outputs = plant.outputs(x0)
    if "Vdot_g" in extra:       # the aircraft FMU's extra output, as it computes it
        outputs["Vdot_g"] = float(plant.derivatives(x0, plant.hold_commands(x0))[0]) / G0
    return plant, point, initial, hold, outputs


def _level_trim_exists(model, trim_spec, held=None):
    from design.flight.trim import TrimError, trim
    try:
        trim(model, trim_spec.speed, trim_spec.altitude, 0.0, held=held)
    except (TrimError, ValueError):
        return False
    return True


#: Memory a run may use for its time series (the logged tuples, the assembled array and the CSV
#: text), checked before anything is instantiated; BYTES_PER_LOGGED_VALUE is measured (see
#: docs/harness.md, "Run length"): a longer run is refused naming stop_time.
MEMORY_BUDGET = 2 * 1024 ** 3
BYTES_PER_LOGGED_VALUE = 64


def check_run_size(scenario, wiring):
    """ScenarioError naming ``stop_time`` when the time series would not fit in MEMORY_BUDGET."""
    rows = scenario.n_steps + 1
    values = rows * (len(wiring.logs) + 1)
    need = values * BYTES_PER_LOGGED_VALUE
    if need > MEMORY_BUDGET:
        most = MEMORY_BUDGET // (BYTES_PER_LOGGED_VALUE * (len(wiring.logs) + 1)) - 1
        raise ScenarioError(
            f"stop_time: {scenario.stop_time:g} s at steps of {scenario.step_size:g} s logs {rows:.3g} points of "
            f"{len(wiring.logs) + 1} signals (about {need / 1024 ** 3:.3g} GiB); the harness holds at most "
            f"{MEMORY_BUDGET / 1024 ** 3:g} GiB, {most:.3g} points here ({most * scenario.step_size:.4g} s): "
            f"shorten stop_time or lengthen step_size")


def reference_function(scenario, trim_outputs):
    """t -> {"<signal>_ref": value}: trim value plus the scenario's commands (speed_ref uses V)."""
    base = trim_references(trim_outputs)
    commanded = (("speed_ref", "speed"), ("gamma_ref", "gamma"), ("heading_ref", "heading"), ("roll_ref", "roll"))

    def sources(t):
        values = dict(base)
        for name, signal in commanded:
            values[name] = scenario.reference(signal, base[name], t)
        return values
    return sources


def reference_table(scenario, trim_outputs, times):
    """{"<signal>_ref": ndarray (n,)}: :func:`reference_function` at every time of ``times`` (s), vectorised."""
    base = trim_references(trim_outputs)
    commanded = (("speed_ref", "speed"), ("gamma_ref", "gamma"), ("heading_ref", "heading"), ("roll_ref", "roll"))
    times = np.asarray(times, dtype=float)
    table = {name: np.full(times.shape, value, dtype=float) for name, value in base.items()}
    for name, signal in commanded:
        table[name] = scenario.references(signal, base[name], times)
    return table


def default_fmu_dir(aircraft):
    """The FMU folder of an aircraft: ``build/fmus`` for FASER, ``build/fmus_<aircraft>`` otherwise."""
    return DEFAULT_FMU_DIR if aircraft == "faser" else f"{DEFAULT_FMU_DIR}_{aircraft}"


def _check_fmu_aircraft(scenario, fmu_dir):
    """ScenarioError when the folder's build manifest says its FMUs are another aircraft's."""
    try:
        with open(os.path.join(fmu_dir, "build_manifest.json")) as fh:
            built = json.load(fh).get("aircraft")
    except (OSError, ValueError):
        return
    if built is not None and built != scenario.aircraft:
        raise ScenarioError(f"aircraft: the FMUs in {fmu_dir} are built for {built}, the scenario flies "
                            f"{scenario.aircraft} (build them with python -m fmus build --aircraft "
                            f"{scenario.aircraft} -o DIR and pass --fmus DIR)")


#: The wiring's instance of each FMU key of :func:`locate_fmus` (``fmus.components.FmuSpec.instance``).
INSTANCE_OF = {spec.harness_key: spec.instance for spec in FMU_SPECS + OPTIONAL_SPECS}
#: The fmus.components spec key (``fmus build --only``) of each FMU key of :func:`locate_fmus`.
SPEC_KEY = {spec.harness_key: spec.key for spec in FMU_SPECS + OPTIONAL_SPECS}


def _native_build(fmu_dir):
    """The build manifest of a folder of native FMUs (None for pythonfmu FMUs or no manifest)."""
    try:
        with open(os.path.join(fmu_dir, "build_manifest.json")) as fh:
            manifest = json.load(fh)
    except (OSError, ValueError):
        return None
    if manifest.get("backend") != "native":
        return None
    return manifest


def scenario_fmu_keys(scenario):
    """The ``fmus build`` keys (:data:`fmus.components.FMU_SPECS` and the optional specs) of the FMUs a
    scenario runs: the aircraft, the fault injector, its controllers, the environment and sensors it uses, its
    FDI bank (what :func:`locate_fmus` looks for)."""
    keys = ["aircraft", "faults"] + ([] if scenario.controller == "open_loop" else [scenario.controller])
    keys += ["lateral"] if scenario.lateral_controller else []
    keys += [k for k, wanted in (("environment", scenario.wind), ("sensors", scenario.sensors)) if wanted is not None]
    return [SPEC_KEY[k] for k in keys + [fdi_key(scenario)]]


def locate_fmus(scenario, fmu_dir, build_missing=True, log=sys.stderr):
    """{instance key: path} of the FMUs the scenario needs (``fdi`` only when it exists or can be built).

    ``fmu_dir`` None: :func:`default_fmu_dir` of the scenario's aircraft."""
    from fmus.build import build_fmus
    if fmu_dir is None:
        fmu_dir = default_fmu_dir(scenario.aircraft)
    _check_fmu_aircraft(scenario, fmu_dir)
    native = _native_build(fmu_dir)          # a native folder holds what its build made: nothing is added
    keys = ["aircraft", "faults"] + ([] if scenario.controller == "open_loop" else [scenario.controller])
    keys += ["lateral"] if scenario.lateral_controller else []
    spec_key = SPEC_KEY
    keys += [k for k, wanted in (("environment", scenario.wind), ("sensors", scenario.sensors)) if wanted is not None]
    from fmus.components import default_specs
    known = {s.key for s in default_specs(scenario.aircraft)}
    fdi = fdi_key(scenario)
    if spec_key[fdi] in known or os.path.isfile(os.path.join(fmu_dir, FMU_FILES[fdi])):
        keys.append(fdi)
    missing = [k for k in keys if not os.path.isfile(os.path.join(fmu_dir, FMU_FILES[k]))]
    if missing and native is not None:
        k = missing[0]
        why = native.get("skipped", {}).get(spec_key[k])
        raise ScenarioError(f"{spec_key[k]}: the scenario needs {FMU_FILES[k]}, which the native FMU folder "
                            f"{fmu_dir} lacks" + (f" (build: {why})" if why else ""))
    if missing and build_missing:
        buildable = [spec_key[k] for k in missing if spec_key[k] in known]
        if buildable:
            if log is not None:
                log.write(f"harness: building missing FMUs {', '.join(buildable)} into {fmu_dir}\n")
            build_fmus(fmu_dir, only=buildable, aircraft=scenario.aircraft, log=log)
    paths = {}
    for k in keys:
        path = os.path.join(fmu_dir, FMU_FILES[k])
        if not os.path.isfile(path):
            if INSTANCE_OF[k] == "fdi":
                continue
            raise ScenarioError(f"controller: {path} is missing (build it with python -m fmus build)"
                                if INSTANCE_OF[k] == "controller" else
                                f"lateral_controller: {path} is missing (build it with python -m fmus build)"
                                if k == "lateral" else f"{k}: {path} is missing")
        paths[k] = path
    return paths


#: Design regions recorded in the FMUs' artifacts: instance key -> (resource, reader of (speed, altitude) ranges).
def _envelope_region(art):
    return art["region"]["speed_m_s"], art["region"]["altitude_m"]


def _fdi_region(art):
    env = art["scheduling"]["box"]["envelope"]
    return env["speed_m_s"], env["altitude_m"]


DESIGN_REGIONS = {"envelope": ("resources/artifacts/envelope_controller.json", _envelope_region,
                               "envelope controller"),
                  "fdi": ("resources/artifacts/fdi_model.json", _fdi_region, "FDI filter bank")}


def design_region(key, path):
    """((speed low, high) m/s, (altitude low, high) m, label) an FMU was designed for, or None (no region
    recorded for this FMU). ScenarioError naming the FMU, the artifact and the key for a bad artifact."""
    import zipfile
    from design.common.artifact_schema import ArtifactError, check_artifact, parse_artifact
    if key not in DESIGN_REGIONS:
        return None
    resource, reader, label = DESIGN_REGIONS[key]
    try:
        with zipfile.ZipFile(path) as z:
            raw = z.read(resource)
    except (KeyError, OSError, zipfile.BadZipFile):
        return None
    try:
        art = check_artifact(os.path.basename(resource), parse_artifact(raw, f"{path}:{resource}"),
                             f"{path}:{resource}")
    except ArtifactError as err:
        raise ScenarioError(f"{key}: {err}") from None
    try:
        (v0, v1), (h0, h1) = reader(art)
    except KeyError:                    # checked by the schema: absent, not wrong (no region recorded)
        return None
    return (float(v0), float(v1)), (float(h0), float(h1)), label


def check_design_region(scenario, paths, region_of=None):
    """ScenarioError naming ``trim.speed`` or ``trim.altitude`` when the trim lies outside an FMU's design region.

    ``region_of``: :func:`design_region` or a cached twin (:meth:`RunCache.design_region`)."""
    tr = scenario.trim
    for key, path in paths.items():
        region = (region_of or design_region)(key, path)
        if region is None:
            continue
        (v0, v1), (h0, h1), label = region
        where = f"the region the FMUs were designed for ({label}: V {v0:g}-{v1:g} m/s, h {h0:g}-{h1:g} m)"
        if not v0 <= tr.speed <= v1:
            raise ScenarioError(f"trim.speed: {tr.speed:g} m/s is outside {where}")
        if not h0 <= tr.altitude <= h1:
            raise ScenarioError(f"trim.altitude: {tr.altitude:g} m is outside {where}")
def fmu_provenance(path):
    """{"aircraft_data": {...}, "design_point": {...}} an FMU's model description records, or None."""
    import zipfile
    from xml.etree import ElementTree
    from fmus.pythonfmu.slave_base import PROVENANCE_TOOL
    with zipfile.ZipFile(path) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    tool = root.find(f"VendorAnnotations/Tool[@name='{PROVENANCE_TOOL}']/Provenance")       # FMI 2.0
    if tool is None:
        tool = root.find(f"Annotations/Annotation[@type='{PROVENANCE_TOOL}']/Provenance")   # FMI 3.0
    if tool is None or tool.find("AircraftData") is None:
        return None
    point = tool.find("DesignPoint")
    return {"aircraft_data": dict(tool.find("AircraftData").attrib),
            "design_point": None if point is None else {k: float(v) for k, v in point.attrib.items()}}


def check_aircraft(scenario, paths):
    """ScenarioError naming ``aircraft`` unless every FMU was built from the scenario's aircraft data."""
    from fmus.components import aircraft_data_record
    try:
        data = aircraft_data_record(scenario.aircraft)
    except ValueError as err:
        raise ScenarioError(f"aircraft: {scenario.aircraft}: {str(err).removeprefix('aircraft: ')}") from None
    for key, path in paths.items():
        built = fmu_provenance(path)
        folder = os.path.dirname(path) or "."
        if built is None:
            raise ScenarioError(f"aircraft: {path} records no aircraft data (built before FMUs recorded it): "
                                f"rebuild with python -m fmus build -o {folder}")
        name = built["aircraft_data"].get("name")
        if name != data["name"]:
            raise ScenarioError(f"aircraft: the scenario names {data['name']!r} but {path} was built for {name!r}: "
                                f"build FMUs for it (python -m fmus build --aircraft {data['name']} -o DIR) and "
                                f"run with --fmus DIR")
        for field in ("sha256", "aero_tables_sha256"):
            if built["aircraft_data"].get(field) != data.get(field):
                raise ScenarioError(f"aircraft: {path} was built from other {name} data ({field} "
                                    f"{str(built['aircraft_data'].get(field))[:12]}..., the data now "
                                    f"{str(data.get(field))[:12]}...): rebuild with python -m fmus build -o {folder}")


def fdi_thresholds(md, scenario):
    """{parameter: value} for the FDI FMU's ``threshold.<ch>`` parameters and {residual.<ch>: threshold} used."""
    params, used = {}, {}
    names = {v.name: v for v in md.modelVariables}
    for key, value in scenario.thresholds.items():
        name = key if key.startswith("threshold.") else f"threshold.{key.removeprefix('residual.')}"
        if name not in names:
            known = sorted(n.split(".", 1)[1] for n in names if n.startswith("threshold."))
            raise ScenarioError(f"fdi.thresholds.{key}: no such residual; known: {', '.join(known)}")
        params[name] = value
    for key, value in scenario.windows.items():          # the alarm test's windows (design.fdi.alarm)
        name = f"window.{key.removeprefix('window.')}"
        if name not in names:
            known = sorted(n.split(".", 1)[1] for n in names if n.startswith("window."))
            raise ScenarioError(f"fdi.windows.{key}: no such residual; known: {', '.join(known) or 'none (rebuild the FDI FMU)'}")
        params[name] = value
    for n, v in names.items():
        if n.startswith("threshold."):
            if scenario.thresholds_file and n not in params:        # a profile must cover every residual
                raise ScenarioError(f"fdi.thresholds: {os.path.basename(scenario.thresholds_file)}: "
                                    f"channels.{n.split('.', 1)[1]}: missing")
            used["residual." + n.split(".", 1)[1]] = params.get(n, float(v.start))
    return params, used


def _stamp(path):
    """(size, mtime) of a file: a cached result about it is stale when this changes."""
    st = os.stat(path)
    return st.st_size, st.st_mtime_ns


class RunCache:
    """What the runs of one process share, so that a run pays for its stepping and little else.

    * the FMUs a scenario needs, located and checked (:func:`locate_fmus`,
      :func:`check_aircraft`) once per folder and kind of scenario, their
      design regions, model descriptions and extracted folders once per file
      (each checked against the file's size and mtime at every use);
    * the aircraft models (:func:`aircraft_models`) once per
      :func:`aircraft_models_key`;
    * the FMU instances: loaded and instantiated once, reset after each run
      (:class:`harness.master.InstancePool`).

    Everything cached is what the same call would compute again: a run
    through the cache gives the same result as a run without it (a test
    checks this to the bit, for both FMU backends and FMI 2.0 and 3.0).
    """

    def __init__(self):
        from harness.master import InstancePool
        self.pool = InstancePool()
        self._memo = {}

    def memo(self, key, make, files=()):
        """``make()``, computed once per ``key`` and the stamps of ``files``."""
        key = (key, tuple(_stamp(f) for f in files))
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    def fmus(self, scenario, fmu_dir, build_missing, log):
        """:func:`locate_fmus` + :func:`check_aircraft`, once per folder and kind of scenario."""
        key = ("fmus", os.path.abspath(fmu_dir), scenario.aircraft, scenario.controller, scenario.lateral_controller,
               scenario.wind is None, scenario.sensors is None, fdi_key(scenario))
        found = self._memo.get(key)
        if found is not None:
            paths, stamps = found
            try:
                if all(_stamp(p) == st for p, st in zip(paths.values(), stamps)):
                    return paths
            except OSError:
                pass
        paths = locate_fmus(scenario, fmu_dir, build_missing, log)
        check_aircraft(scenario, paths)
        self._memo[key] = (paths, [_stamp(p) for p in paths.values()])
        return paths

    def model_description(self, path):
        from fmpy import read_model_description
        return self.memo(("md", path), lambda: read_model_description(path), (path,))

    def extracted(self, path):
        return self.memo(("unzip", path), lambda: extract_once(path), (path,))

    def design_region(self, key, path):
        return self.memo(("region", key, path), lambda: design_region(key, path), (path,))

    def aircraft_models(self, scenario):
        return self.memo(("aircraft", aircraft_models_key(scenario)), lambda: aircraft_models(scenario))

    def close(self):
        self.pool.close()


_PROCESS_CACHE = []


def process_cache():
    """The :class:`RunCache` of this process (made at the first call; a campaign worker's runs share it)."""
    if not _PROCESS_CACHE:
        _PROCESS_CACHE.append(RunCache())
    return _PROCESS_CACHE[0]


@dataclass
class PreparedRun:
    """A scenario checked and its closed loop set up, nothing instantiated (:func:`prepare_run`).

    Attributes
    ----------
    scenario : harness.scenario.Scenario
    fmu_dir : str, the FMU folder
    paths : dict, FMU key (:data:`INSTANCE_OF`) -> FMU file
    point : design.flight.trim.TrimPoint, the trim of the scenario's flight condition
    trim_outputs : dict, the aircraft's measured outputs at trim (SI)
    mds : dict, instance -> fmpy ModelDescription
    thresholds : dict, ``residual.<channel>`` -> the alarm threshold used
    wiring : harness.wiring.Wiring;  plan : harness.wiring.Plan (checked)
    """
    scenario: Scenario
    fmu_dir: str
    paths: dict
    point: object
    trim_outputs: dict
    mds: dict
    thresholds: dict
    wiring: object
    plan: object


def prepare_run(scenario, fmu_dir=None, build_missing=True, log=sys.stderr, cache=None):
    """Everything ``harness run`` checks and sets up before it instantiates an FMU -> :class:`PreparedRun`.

    Reads the scenario (a path) or takes it (a Scenario); locates the FMUs (building missing ones when
    ``build_missing``) and checks they were built from the scenario's aircraft; checks the trim lies inside
    their design regions and exists; applies the scenario's thresholds and windows; declares the wiring and
    checks it and the run's size. ``fmu_dir`` None: :func:`default_fmu_dir` of the scenario's aircraft;
    ``cache``: a :class:`RunCache` (None: everything made here).

    Raises ScenarioError or WiringError (one line naming the key or port).
    """
    from fmpy import read_model_description
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    fmu_dir = default_fmu_dir(scenario.aircraft) if fmu_dir is None else fmu_dir
    if cache is None:
        paths = locate_fmus(scenario, fmu_dir, build_missing, log)
        check_aircraft(scenario, paths)
    else:
        paths = cache.fmus(scenario, fmu_dir, build_missing, log)
    check_design_region(scenario, paths, None if cache is None else cache.design_region)
    plant, point, initial, hold, trim_outputs = trim_scenario(scenario, None if cache is None
                                                              else cache.aircraft_models(scenario))
    mds = {}
    for k, path in paths.items():
        mds[INSTANCE_OF[k]] = read_model_description(path) if cache is None else cache.model_description(path)
    fdi_params, thresholds = fdi_thresholds(mds["fdi"], scenario) if "fdi" in mds else ({}, {})
    if scenario.thresholds and "fdi" not in mds:
        raise ScenarioError("fdi.thresholds: no FDI filter bank FMU to apply them to")
    wiring = closed_loop_wiring(scenario, fmu_dir, mds, initial, hold, fdi_params, trim_outputs,
                                span=plant.data.b)
    plan = check_wiring(wiring, mds)
    check_run_size(scenario, wiring)
    return PreparedRun(scenario, fmu_dir, paths, point, trim_outputs, mds, thresholds, wiring, plan)


def simulate(prepared, progress=False, log=sys.stderr, cache=None, record=None):
    """Co-simulate a :class:`PreparedRun` -> (harness.master.Result, the number of the signal that
    stopped it or 0). ``progress``: a progress bar on ``log``; ``cache`` as in :func:`prepare_run`;
    ``record``: a predicate on the logged column names (None: every column of the wiring's logs): only
    the columns it keeps are copied at each point and assembled into the Result (same values, fewer
    columns; a campaign keeps what its metrics need, :data:`harness.campaign.RECORDED`)."""
    import dataclasses
    from design.common.progress import ProgressBar
    scenario, wiring = prepared.scenario, prepared.wiring
    if record is not None:
        wiring = dataclasses.replace(wiring, logs=[(c, p) for c, p in wiring.logs if record(c)])
    unzip = {inst: (extract_once if cache is None else cache.extracted)(wiring.fmus[inst]) for inst in wiring.fmus}
    times = scenario.step_size * np.arange(scenario.n_steps + 1)
    master = Master(wiring, prepared.plan, prepared.mds, scenario.step_size, scenario.n_steps, 0.0,
                    source_table=reference_table(scenario, prepared.trim_outputs, times),
                    pool=None if cache is None else cache.pool)
    bar = ProgressBar(scenario.n_steps, f"co-simulating {scenario.name}", stream=log if progress else None)
    with bar:
        result = master.run(unzip, progress=bar)
    return result, master.interrupted


def run_summary(prepared, result):
    """The summary of a run (what ``summary.json`` holds, without its ``files``): the detection metrics
    (:func:`harness.metrics.detection_metrics` on the FDI FMU's alarm flags), the trim, timings, messages."""
    scenario, point = prepared.scenario, prepared.point
    # the FMU's alarm flags alarm.<residual> (not its alarm_rms.* and alarm_time.* outputs)
    alarms = {c.split(".", 1)[1]: result.column(c) for c in result.columns
              if c.startswith("alarm.") and f"residual.{c.split('.', 1)[1]}" in result.columns}
    faults, false_alarms, unmonitored_alarms = detection_metrics(result.time, scenario.faults, alarms,
                                                                 scenario.grace)
    simulated = float(result.time[-1] - result.time[0]) if len(result.time) > 1 else 0.0
    summary = {
        "scenario": scenario.name, "description": scenario.description, "aircraft": scenario.aircraft,
        "controller": scenario.controller, "lateral_controller": scenario.lateral_controller,
        "fdi_bank": scenario.fdi_bank, "status": result.status,
        "failure": result.failure, "fmu_closing": result.closing,
        "trim": point.as_dict() | {"x": None, "u": None, "state_names": None, "input_names": None},
        "faults": faults, "false_alarms": false_alarms,
        "alarms_during_unmonitored_faults": unmonitored_alarms, "thresholds": prepared.thresholds,
        "grace_s": scenario.grace, "monitored_channels": sorted(alarms),
        "step_size_s": scenario.step_size, "n_steps": scenario.n_steps, "stop_time_s": scenario.stop_time,
        "simulated_time_s": simulated, "wall_time_s": result.wall_time, "setup_time_s": result.setup_time,
        "realtime_factor": simulated / result.wall_time if result.wall_time > 0 else None,
        "cpu_time_s": result.cpu_time,
        "cpu_realtime_factor": simulated / result.cpu_time if result.cpu_time > 0 else None,
        "step_cost_s": result.step_cost, "fmus": {k: os.path.abspath(p) for k, p in prepared.paths.items()},
        "ordering": ("outputs propagated in dependency order at each communication point, "
                     "then every FMU steps t_k -> t_k+1 on inputs of t_k (Jacobi steps)"),
        "messages": [f"{i} [{s}] {m}" for i, s, m in result.messages if s != "ok"][:50],
    }
    summary["trim"] = {k: v for k, v in summary["trim"].items() if v is not None}
    return summary


def write_run_files(prepared, result, summary, out_dir):
    """Write ``timeseries.csv``, the plots and ``summary.json`` (its ``files`` added to ``summary``) in
    ``out_dir``, each whole; returns the number of a signal that came meanwhile (it acts once they are
    written), or None."""
    with SignalNote() as note:      # the files are written whole: a signal now acts once they are
        files = [write_timeseries(result, os.path.join(out_dir, "timeseries.csv"))]
        files += write_plots(result, prepared.scenario, prepared.thresholds, out_dir)
        summary["files"] = [os.path.basename(f) for f in files] + ["summary.json"]
        write_summary(summary, os.path.join(out_dir, "summary.json"))
    return note.signum


def check_completed(result, stop_signal, out_dir=None, late_signal=None):
    """RunInterrupted when a signal stopped the run (``stop_signal``) or came while its files were written
    (``late_signal``), RunFailed when it stopped early; nothing for a completed run. ``out_dir``: where its
    files were written (None: none were)."""
    if result.status == "interrupted":
        raise RunInterrupted(f"{result.failure}; kept {len(result.time)} logged points in {out_dir}", stop_signal)
    if late_signal is not None:
        raise RunInterrupted(f"interrupted ({signal_name(late_signal)}) while writing the files of the "
                             f"{result.status} run; they are complete in {out_dir}", late_signal)
    if result.failure is not None:
        where = f" in {out_dir}" if out_dir is not None else ""
        raise RunFailed(f"{result.failure} (kept {len(result.time)} logged points{where})")


def run_scenario(scenario, out_dir, fmu_dir=None, progress=True, build_missing=True, log=sys.stderr,
                 write_files=True, keep_result=False, cache=None):
    """Run a scenario (path or Scenario) and write its files in ``out_dir``: :func:`prepare_run`,
    :func:`simulate`, :func:`run_summary`, :func:`write_run_files`, :func:`check_completed`.

    ``fmu_dir`` None: :func:`default_fmu_dir` of the scenario's aircraft.
    ``write_files=False`` writes nothing (``out_dir`` may be None); ``keep_result=True`` puts the logged
    :class:`harness.master.Result` in the summary under ``"result"`` (not JSON: for a caller that computes
    more from the time series).

    Returns
    -------
    dict, the summary (also written to ``out_dir/summary.json``)

    ``cache``: a :class:`RunCache` whose FMU instances, checks and models the
    run reuses (None: everything made for this run and freed after it).

    Raises
    ------
    ScenarioError
        Bad scenario, impossible trim, missing FMU (nothing is run).
    WiringError
        A port is not connected or mismatched (nothing is run).
    RunFailed
        The run stopped early (files written with what was logged).
    RunInterrupted
        SIGINT or SIGTERM stopped it (a RunFailed; files written, status ``interrupted``).
    design.common.atomic_files.OutputWriteError
        A result file could not be written (disk full): none is left partly written.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if write_files:
        check_result_paths(out_dir)
    prepared = prepare_run(scenario, fmu_dir, build_missing, log, cache)
    summary, result = run_prepared(prepared, out_dir if write_files else None, progress, log, cache)
    if keep_result:
        summary["result"] = result
    return summary


def run_prepared(prepared, out_dir, progress=False, log=sys.stderr, cache=None):
    """Run a :class:`PreparedRun` and write its files in ``out_dir`` (None: none written; the result files of
    an earlier run there are removed first) -> (summary, harness.master.Result). Raises as :func:`run_scenario`."""
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        clear_results(out_dir)
    result, stop_signal = simulate(prepared, progress, log, cache)
    summary = run_summary(prepared, result)
    late = write_run_files(prepared, result, summary, out_dir) if out_dir is not None else None
    check_completed(result, stop_signal, out_dir, late)
    return summary, result


def format_metrics_table(summary):
    """Plain-text table of the per-fault metrics and the false alarms."""
    lines = [f"scenario {summary['scenario']}: {summary['status']}, realtime factor "
             f"{summary['realtime_factor']:.1f}x" if summary.get("realtime_factor") else
             f"scenario {summary['scenario']}: {summary['status']}"]
    lines.append(f"{'channel':14s} {'kind':22s} {'start':>7s} {'stop':>7s} {'monitored':>9s} {'detected':>8s} "
                 f"{'t_detect':>9s} {'delay':>7s} {'isolated':>8s}")
    for f in summary["faults"]:
        stop = "-" if f["stop_s"] is None else f"{f['stop_s']:.2f}"
        td = "-" if f["detection_time_s"] is None else f"{f['detection_time_s']:.2f}"
        dl = "-" if f["detection_delay_s"] is None else f"{f['detection_delay_s']:.2f}"
        detected, isolated = (str(f["detected"]), str(f["isolated"])) if f["monitored"] else ("-", "-")
        lines.append(f"{f['channel']:14s} {f['kind']:22s} {f['start_s']:7.2f} {stop:>7s} "
                     f"{str(f['monitored']):>9s} {detected:>8s} {td:>9s} {dl:>7s} {isolated:>8s}")
    if not summary["faults"]:
        lines.append("(no fault injected)")
    for key, label in (("false_alarms", "false alarms"),
                       ("alarms_during_unmonitored_faults", "alarms during unmonitored faults")):
        fa = summary.get(key, [])
        if key == "false_alarms" or fa:
            lines.append(f"{label}: {len(fa)}" + ("" if not fa else ": " + ", ".join(
                f"{a['residual']} at {a['time_s']:.2f} s" for a in fa[:10]) + (" ..." if len(fa) > 10 else "")))
    return "\n".join(lines)
