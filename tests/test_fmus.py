"""The FMUs: fmpy validation, complete model descriptions, reproducible builds, and each FMU
against an independent computation (the plant stepped directly, FaultSchedule, the design
package's own LTI controller evaluator)."""
import hashlib
import math
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, REPO, SingleFmu, assert_step_fails_naming, built_fmus


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


def _path(fmu_dir, spec_key):
    from fmus.components import spec_by_key
    return os.path.join(fmu_dir, spec_by_key(spec_key).model_identifier + ".fmu")


def test_every_fmu_passes_fmpy_validation(fmu_dir):
    from fmpy.validation import validate_fmu
    from fmus.components import FMU_SPECS
    for spec in FMU_SPECS:
        path = _path(fmu_dir, spec.key)
        assert validate_fmu(path) == [], spec.key


def test_script_and_class_names_are_unique():
    from fmus.components import FMU_SPECS
    scripts = [s.script for s in FMU_SPECS]
    classes = [s.model_identifier for s in FMU_SPECS]
    assert len(set(scripts)) == len(scripts) and len(set(classes)) == len(classes)


def test_model_descriptions_are_complete(fmu_dir):
    """Every variable has a description, causality and variability; Reals have units that are
    defined; parameters and inputs have start values; every output is an initial unknown."""
    from fmus.components import FMU_SPECS
    for spec in FMU_SPECS:
        with zipfile.ZipFile(_path(fmu_dir, spec.key)) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        units = {u.get("name") for u in root.find("UnitDefinitions")}
        variables = list(root.find("ModelVariables"))
        assert variables
        outputs = []
        for i, sv in enumerate(variables, start=1):
            assert sv.get("description"), (spec.key, sv.get("name"))
            assert sv.get("causality") and sv.get("variability"), (spec.key, sv.get("name"))
            real = sv.find("Real")
            if real is not None:
                assert real.get("unit") in units, (spec.key, sv.get("name"))
            typ = list(sv)[0]
            if sv.get("causality") in ("parameter", "input"):
                assert typ.get("start") is not None, (spec.key, sv.get("name"))
            if sv.get("causality") == "output":
                outputs.append(str(i))
        structure = root.find("ModelStructure")
        assert [u.get("index") for u in structure.find("Outputs")] == outputs
        assert sorted(u.get("index") for u in structure.find("InitialUnknowns")) == sorted(outputs)
        assert "generationDateAndTime" not in root.attrib


def test_build_is_reproducible(fmu_dir, tmp_path):
    """Building again from the same sources gives the same bytes (content-derived guid, fixed zip stamps).

    The second build runs in a fresh process, as a user's does: a test process that loaded a pythonfmu FMU
    in-process may have imported pythonfmu from that FMU's resources (without its binaries; build_fmu
    refuses to build then)."""
    out = str(tmp_path / "again")
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "--only", "fault_injector", "-o", out,
                           "--artifacts", ARTIFACTS], cwd=str(tmp_path), env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name in ("FaultInjectorFmu.fmu",):
        a = hashlib.sha256(open(os.path.join(fmu_dir, name), "rb").read()).hexdigest()
        b = hashlib.sha256(open(os.path.join(out, name), "rb").read()).hexdigest()
        assert a == b


def test_fmus_carry_the_project_code_they_import(fmu_dir):
    """The resources hold models/ (with the data), the fmus helpers, the design evaluators and a manifest."""
    import json
    with zipfile.ZipFile(_path(fmu_dir, "fdi_filter_bank")) as z:
        names = set(z.namelist())
        manifest = json.loads(z.read("resources/project_code.json"))
    for f in ("resources/models/plant.py", "resources/models/data/faser.json", "resources/fmus/pythonfmu/slave_base.py",
              "resources/design/fdi/filter_bank.py", "resources/design/fdi/model.py",
              "resources/artifacts/fdi_filters.json", "resources/pythonfmu/fmi2slave.py",
              "resources/requirements.txt", "resources/fdi_filter_bank_fmu.py"):
        assert f in names, f
    assert "models/plant.py" in manifest["files"]


def test_the_project_code_check_is_remembered_yet_sees_a_changed_manifest_or_module(fmu_dir, tmp_path):
    """The comparison of the loaded project modules with an FMU's manifest (ProjectSlave.check_project_code),
    made once per process for the same manifest file and loaded modules: the FMU's own manifest gives no warning
    for this checkout's modules; a manifest rewritten with another digest for models/plant.py, or a module of
    the project imported (or removed) since, is compared again. Truth: sha256 of the files themselves."""
    import json
    import types
    from fmus.pythonfmu.slave_base import _project_code_warnings

    def check(path):
        st = os.stat(path)
        return _project_code_warnings(str(path), (st.st_size, st.st_mtime_ns, st.st_ino))

    with zipfile.ZipFile(_path(fmu_dir, "fdi_filter_bank")) as z:
        manifest = json.loads(z.read("resources/project_code.json"))
    import models.plant
    assert manifest["files"]["models/plant.py"] == hashlib.sha256(open(models.plant.__file__, "rb").read()).hexdigest()
    path = tmp_path / "project_code.json"

    def write(files):                  # a new file each time (os.replace), as a rebuild writes it
        (tmp_path / "new.json").write_text(json.dumps(dict(manifest, files=files)))
        os.replace(tmp_path / "new.json", path)
    write(manifest["files"])
    assert check(path) == () and check(path) == ()
    write(dict(manifest["files"], **{"models/plant.py": "0" * 64}))
    warnings = check(path)
    assert len(warnings) == 1 and warnings[0].startswith("models/plant.py: the loaded copy"), warnings
    write(manifest["files"])
    assert check(path) == ()
    probe = tmp_path / "probe.py"            # a project module loaded after the last check, not the FMU's copy
    probe.write_text("X = 1\n")
    write(dict(manifest["files"], **{"models/_check_probe.py": "0" * 64}))
    assert check(path) == ()
    module = types.ModuleType("models._check_probe")
    module.__file__ = str(probe)
    sys.modules["models._check_probe"] = module
    try:
        warnings = check(path)
        assert len(warnings) == 1 and warnings[0].startswith("models/_check_probe.py:"), warnings
    finally:
        del sys.modules["models._check_probe"]
    assert check(path) == ()


def _trim_state():
    from fmus.components import initial_state_from_trim
    from design.flight.trim import trim
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    from models.rigid_body import RigidBodyModel
    data = load_aircraft("faser")
    plant = AircraftPlant(data)
    return plant, initial_state_from_trim(plant, trim(RigidBodyModel(data), 25.0, 100.0))


def test_aircraft_fmu_equals_the_plant_stepped_directly(fmu_dir):
    """Open loop with command steps and an elevator loss of effectiveness: every output of the FMU
    equals AircraftPlant.step_rk4 / outputs to the last bit (same code, same arithmetic)."""
    from models.faults import ChannelFaults
    from models.plant import COMMAND_NAMES, OUTPUT_NAMES, STATE_NAMES
    plant, x = _trim_state()
    f = SingleFmu(_path(fmu_dir, "aircraft"))
    try:
        f.set(substeps=2, **{f"x0.{n}": x[i] for i, n in enumerate(STATE_NAMES)})
        f.initialize()
        u = plant.hold_commands(x)
        h = 0.01
        worst = 0.0
        for k in range(300):
            cmd = u.copy()
            cmd[1] += 0.02 if k >= 50 else 0.0          # elevator step
            cmd[0] += 2.0 if k >= 120 else 0.0          # thrust step
            eff = np.ones(7)
            if 150 <= k < 250:
                eff[1] = 0.4
            faults = ChannelFaults(effectiveness=eff)
            f.set(**dict(zip(COMMAND_NAMES, cmd)), **{"fault.elevator.effectiveness": eff[1]})
            got = f.get(list(OUTPUT_NAMES))
            want = plant.outputs(x, faults)
            worst = max(worst, max(abs(a - want[n]) for a, n in zip(got, OUTPUT_NAMES)))
            f.fmu.doStep(k * h, h)
            x = plant.step_rk4(x, cmd, faults, h, 2)
        assert worst == 0.0
    finally:
        f.close()


def test_aircraft_outputs_read_in_any_order_or_mixed_with_inputs_agree(fmu_dir):
    """One getReal of all outputs (answered from the slave's output vector), of a shuffled subset, of
    single outputs, and of outputs mixed with inputs (the per-variable path) give the same values."""
    from models.plant import OUTPUT_NAMES
    f = SingleFmu(_path(fmu_dir, "aircraft"))
    try:
        f.initialize()
        f.set(**{"fault.elevator.effectiveness": 0.7, "fault.elevator.bias": 0.01, "elevator_cmd": -0.05})
        for k in range(3):
            f.fmu.doStep(k * 0.01, 0.01)
        all_values = dict(zip(OUTPUT_NAMES, f.get(list(OUTPUT_NAMES))))
        rng = np.random.default_rng(3)
        subset = list(rng.permutation(OUTPUT_NAMES)[:11])
        assert f.get(subset) == [all_values[n] for n in subset]
        assert [f.get([n])[0] for n in OUTPUT_NAMES] == [all_values[n] for n in OUTPUT_NAMES]
        mixed = ["elevator_eff", "elevator_cmd", "V", "fault.elevator.bias", "nz"]
        got = f.get(mixed)
        assert got[1] == -0.05 and got[3] == 0.01
        assert [got[0], got[2], got[4]] == [all_values["elevator_eff"], all_values["V"], all_values["nz"]]
        assert all_values["elevator_eff"] == pytest.approx(0.7 * all_values["delta_elevator"] + 0.01, abs=1e-15)
    finally:
        f.close()


def test_aircraft_fmu_nan_input_fails_the_step_naming_the_input(fmu_dir):
    f = SingleFmu(_path(fmu_dir, "aircraft"))
    try:
        f.initialize()
        f.fmu.doStep(0.0, 0.01)
        f.set(elevator_cmd=math.nan)
        assert_step_fails_naming(f, 0.01, 0.01, "input elevator_cmd: nan")
        f.set(elevator_cmd=0.0, **{"fault.thrust.effectiveness": 1.5})
        assert_step_fails_naming(f, 0.01, 0.01, "fault.thrust.effectiveness")
        # two non-finite inputs: the first declared is named; once both are finite again the step runs
        f.set(**{"fault.thrust.effectiveness": 1.0}, rudder_cmd=-math.inf, thrust_cmd=math.nan)
        assert_step_fails_naming(f, 0.01, 0.01, "input thrust_cmd")
        f.set(thrust_cmd=10.0)
        assert_step_fails_naming(f, 0.01, 0.01, "input rudder_cmd")
        f.set(rudder_cmd=0.0)
        f.fmu.doStep(0.01, 0.01)
    finally:
        f.close()


def test_fault_injector_outputs_follow_the_fault_schedule(fmu_dir):
    from models.faults import CHANNELS, FaultSchedule, TimedFault
    from harness.closed_loop import fault_slot_parameters
    from harness.scenario import FaultSpec
    specs = [FaultSpec("elevator", "loss_of_effectiveness", 0.5, 1.2, 0.3), FaultSpec("thrust", "bias", 0.8, 2.0, -1.5),
             FaultSpec("rudder", "stuck", 1.0, 1.5), FaultSpec("elevator", "additive", 1.1, 1.6, 0.01)]
    schedule = FaultSchedule([TimedFault(s.channel, s.kind, s.start, s.stop, s.magnitude) for s in specs])
    f = SingleFmu(_path(fmu_dir, "fault_injector"))
    try:
        f.set(**fault_slot_parameters(specs))
        f.initialize()
        names = [f"{c}.{k}" for c in CHANNELS for k in ("effectiveness", "stuck", "bias", "additive", "active")]
        h = 0.01
        for k in range(250):
            t = k * h
            got = dict(zip(names, f.get(names)))
            want = schedule.at(t)
            for i, c in enumerate(CHANNELS):
                assert got[f"{c}.effectiveness"] == want.effectiveness[i]
                assert got[f"{c}.stuck"] == bool(want.stuck[i])
                assert got[f"{c}.bias"] == want.bias[i]
                assert got[f"{c}.additive"] == want.additive[i]
                assert got[f"{c}.active"] == any(s.channel == c and s.start <= t < s.stop for s in specs)
            f.fmu.doStep(t, h)
    finally:
        f.close()


def test_fault_injector_rejects_a_bad_slot_naming_the_parameter(fmu_dir):
    from fmpy.fmi1 import FMICallException
    f = SingleFmu(_path(fmu_dir, "fault_injector"))
    try:
        f.set(**{"fault2.channel": 2, "fault2.kind": 1, "fault2.start": 1.0, "fault2.stop": 2.0,
                 "fault2.magnitude": 1.7})
        with pytest.raises(FMICallException):
            f.initialize()
        assert any("fault2.magnitude" in m for s, m in f.messages if s == 3)
    finally:
        try:
            f.fmu.freeInstance()
        except Exception:
            pass


def test_hinf_fmu_equals_the_design_packages_controller_evaluator(fmu_dir):
    """The FMU (fmus.pythonfmu.lti) against design.control.hinf.LTIController, written independently."""
    import json
    from design.control.hinf import LTIController
    art = json.load(open(os.path.join(ARTIFACTS, "hinf_controller.json")))
    ref = LTIController(art)
    f = SingleFmu(_path(fmu_dir, "hinf_controller"))
    try:
        f.initialize()
        rng = np.random.default_rng(3)
        x = ref.initial_state()
        h = 0.01
        worst = 0.0
        for k in range(400):
            u = np.array(art["input_offsets"]) + rng.normal(scale=[0.02, 0.5, 0.02, 0.5, 0.05, 0.02])
            f.set(**dict(zip(ref.inputs, u)))
            got = np.array(f.get(ref.outputs))
            want = ref.output(x, u)
            worst = max(worst, float(np.max(np.abs(got - want) / (1.0 + np.abs(want)))))
            f.fmu.doStep(k * h, h)
            x = ref.step(x, u, h)
        assert worst < 1e-12
    finally:
        f.close()


def test_hinf_fmu_results_do_not_depend_on_when_the_outputs_are_read(fmu_dir):
    """The controller computes its next state with its output when the output is read before a step,
    and alone otherwise: reading at every point or only at every third gives the same numbers to the bit."""
    import json
    art = json.load(open(os.path.join(ARTIFACTS, "hinf_controller.json")))
    rng = np.random.default_rng(5)
    inputs = [np.array(art["input_offsets"]) + rng.normal(scale=0.02, size=len(art["inputs"])) for _ in range(60)]
    runs = []
    for every in (1, 3):
        f = SingleFmu(_path(fmu_dir, "hinf_controller"), name=f"read_every_{every}")
        try:
            f.initialize()
            seen = {}
            for k, u in enumerate(inputs):
                f.set(**dict(zip(art["inputs"], u)))
                if k % every == 0:
                    seen[k] = f.get(art["outputs"])
                f.fmu.doStep(k * 0.01, 0.01)
            runs.append(seen)
        finally:
            f.close()
    assert all(runs[0][k] == y for k, y in runs[1].items())
    assert np.ptp(np.array(list(runs[0].values())), axis=0).max() > 1e-6      # the outputs do move


def test_gain_scheduled_fmu_applies_the_design_packages_check_gains(fmu_dir):
    """At the artifact's check points (gains computed by design.polytopic.synthesis), the FMU's commands
    equal trim - F x for a state perturbation x, in both axes."""
    import json
    art = json.load(open(os.path.join(ARTIFACTS, "polytopic.json")))
    f = SingleFmu(_path(fmu_dir, "gain_scheduled_controller"))
    try:
        trim = {"trim.V": 25.0, "trim.alpha": 0.07, "trim.theta": 0.07, "trim.elevator": -0.07, "trim.thrust": 11.0}
        f.set(**trim)
        f.initialize()
        dx_lon = np.array([0.0, 0.01, -0.02, 0.015])     # [u from the check point's V, alpha, q, theta]
        x_lat = np.array([0.02, 0.05, -0.03, 0.1])
        worst = 0.0
        for cv_lon, cv_lat in zip(art["axes"]["longitudinal"]["check_values"], art["axes"]["lateral"]["check_values"]):
            H, V = cv_lon["theta"]
            assert cv_lat["theta"] == [H, V]
            f.set(h=H, V=V + 0.0, alpha=0.07 + dx_lon[1], q=dx_lon[2], theta=0.07 + dx_lon[3],
                  beta=x_lat[0], p=x_lat[1], r=x_lat[2], phi=x_lat[3])
            # the schedule point's airspeed is the measured V, so x_lon[0] = V - trim.V
            de, ra, la, dr, clipped = f.get(["elevator_cmd", "right_aileron_cmd", "left_aileron_cmd", "rudder_cmd",
                                             "schedule_clipped"])
            x_lon = np.array([V - trim["trim.V"], dx_lon[1], dx_lon[2], dx_lon[3]])
            want_de = trim["trim.elevator"] - float((np.array(cv_lon["F"]) @ x_lon)[0])
            a, want_dr = -(np.array(cv_lat["F"]) @ x_lat)
            worst = max(worst, abs(de - want_de), abs(la - a), abs(ra + a), abs(dr - want_dr))
            assert not clipped
        assert worst < 1e-12
    finally:
        f.close()


_FATAL_THEN_FREE = r"""
import gc, sys
sys.path.insert(0, sys.argv[2])
from fmu_test_support import SingleFmu
from fmpy.fmi1 import FMICallException
for i in range(6):
    f = SingleFmu(sys.argv[1], name=f"bad{i}")
    f.set(**{"fault1.channel": 2, "fault1.kind": 1, "fault1.start": 1.0, "fault1.stop": 2.0,
             "fault1.magnitude": 1.7})
    try:
        f.initialize()
    except FMICallException:
        pass
    f.fmu.freeInstance()
    del f
    gc.collect()
import fmus.pythonfmu.slave_base as sb
print(len(sb._COMPENSATED_FATALS))
"""


def test_fatal_setup_then_free_does_not_corrupt_the_host(fmu_dir):
    """pythonfmu 0.7.0 releases the slave twice after an exception (see fmus.pythonfmu.slave_base.pin_before_fatal).

    Six fatal initialisations, each followed by fmi2FreeInstance and a full
    garbage collection, in a fresh process: it must exit normally (before the
    fix the collector crashed the process), with the references of each
    failed instance compensated once.
    """
    import subprocess
    import sys
    here = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, PYTHONPATH=os.path.dirname(here))
    res = subprocess.run([sys.executable, "-c", _FATAL_THEN_FREE, _path(fmu_dir, "fault_injector"), here],
                         capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "6"


def test_an_artifact_of_an_older_version_fails_the_build_naming_the_file(fmu_dir, tmp_path):
    """An artifact the current design code cannot read (here: another scheduling parameter order, as an
    older version wrote) fails the FMU build with one line naming the artifact files and the remedy."""
    import json
    from fmus.build import build_fmus
    from fmus.components import FmuBuildError
    for name in ("fdi_model.json", "fdi_filters.json"):
        data = json.load(open(os.path.join(ARTIFACTS, name)))
        if name == "fdi_model.json":
            data["scheduling"]["parameters_order"] = list(reversed(data["scheduling"]["parameters_order"]))
        (tmp_path / name).write_text(json.dumps(data))
    with pytest.raises(FmuBuildError) as err:
        build_fmus(str(tmp_path / "fmus"), str(tmp_path), only=["fdi_filter_bank"], log=None)
    text = str(err.value)
    assert "\n" not in text and text.startswith("fdi_filter_bank: pythonfmu build failed: FDIModelError: ")
    assert str(tmp_path / "fdi_model.json") in text and "made again when deleted" in text
