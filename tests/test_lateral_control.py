"""The lateral-directional controller: the scheduled law's interpolation, closed-loop stability
re-checked on the nonlinear plant at the envelope corners, the FMU against the law evaluated
directly, heading and roll scenarios through the FMUs, and the scenario checks."""
import math
import os

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, REPO, SingleFmu, built_fmus, built_native_fmus

SCENARIOS = os.path.join(REPO, "harness", "scenarios")


@pytest.fixture(scope="module")
def small_design():
    """A coarse design (3 x 2 grid) made in the test: the law file the tests interpolate."""
    from design.control.lateral import design_lateral_controller
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    return design_lateral_controller(RigidBodyModel(load_aircraft("faser")), n_speeds=3, n_altitudes=2,
                                     n_check_speeds=4, n_check_altitudes=2)


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


@pytest.fixture(scope="module")
def library_fmu_dir():
    """The native FMI 2.0 FMUs, for the library scenarios flown here (heading_change, roll_step): their pythonfmu
    flights are tests/test_native_fmus.py's (test_native_loop_equals_pythonfmu_loop flies each library scenario
    through both backends, meets its [expect] table and holds the two runs within 1e-9 of each other), so the
    same flight is not flown through the pythonfmu FMUs twice; the bounds checked here are degrees and m/s."""
    return built_native_fmus(2)


def test_gains_are_the_grid_values_at_nodes_and_bilinear_between(small_design):
    from design.control.lateral_law import LateralLaw
    law = LateralLaw(small_design)
    K = np.array(small_design["gains"])
    V, H = small_design["grid"]["speed_m_s"], small_design["grid"]["altitude_m"]
    for j, h in enumerate(H):
        for i, v in enumerate(V):
            Kg, k, clipped = law.gains(v, h)
            assert np.array_equal(Kg, K[j, i]) and not clipped
    Kmid, _, _ = law.gains(0.5 * (V[0] + V[1]), 0.5 * (H[0] + H[1]))
    assert np.allclose(Kmid, 0.25 * (K[0, 0] + K[0, 1] + K[1, 0] + K[1, 1]), rtol=1e-13, atol=1e-13)
    Kout, _, clipped = law.gains(V[-1] + 10.0, H[0] - 50.0)
    assert clipped and np.array_equal(Kout, K[0, -1])


def test_heading_error_is_wrapped_and_the_bank_command_limited(small_design):
    from design.control.lateral_law import LateralLaw, wrap_angle
    law = LateralLaw(small_design)
    assert wrap_angle(2 * math.pi - 0.1) == pytest.approx(-0.1)
    # 350 deg to 10 deg is a right turn of 20 deg, not a left turn of 340
    assert law.bank_command(1.0, math.radians(350.0), math.radians(10.0), 0.0, True) == pytest.approx(math.radians(20.0))
    assert law.bank_command(5.0, 0.0, 1.0, 0.0, True) == law.bank_limit
    assert law.bank_command(5.0, 0.0, 1.0, 0.1, False) == pytest.approx(0.1)


def test_design_rejects_bad_grids_with_one_line(tmp_path):
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=REPO)
    p = subprocess.run([sys.executable, "-m", "design", "lateral", "--speeds", "30", "20", "-o", str(tmp_path / "x.json")],
                       capture_output=True, text=True, env=env, cwd=REPO)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "speeds" in p.stderr


@pytest.mark.parametrize("speed, altitude", [(15.0, 0.0), (34.0, 3000.0), (15.0, 3000.0), (34.0, 0.0)])
def test_nonlinear_heading_change_at_the_envelope_corners(small_design, speed, altitude):
    """The nonlinear plant (actuators, engine, longitudinal commands held at trim) with the law:
    a 30 deg heading change settles to 2 % within 30 s, sideslip below 1.5 deg, bank within the limit
    plus 5 deg -- at the corners of the envelope, where the coarse design has no interior point."""
    from design.control.lateral_law import LateralLaw
    from design.flight.trim import trim
    from fmus.components import initial_state_from_trim
    from models.aircraft_data import load_aircraft
    from models.plant import CIDX, IDX, AircraftPlant
    from models.rigid_body import RigidBodyModel
    law = LateralLaw(small_design)
    data = load_aircraft("faser")
    plant = AircraftPlant(data)
    pt = trim(RigidBodyModel(data), speed, altitude, 0.0, thrust_limit="none")
    x = np.asarray(initial_state_from_trim(plant, pt), float)
    u0 = np.asarray(plant.hold_commands(x), float)
    target, z, dt = math.radians(30.0), 0.0, 0.01
    psi, beta, phi = [], [], []
    for k in range(int(45.0 / dt)):
        m = {n: x[IDX[n]] for n in ("V", "h", "beta", "phi", "theta", "psi", "p", "r")}
        m.update(heading_ref=target, roll_ref=0.0)
        (ra, la, rud), e, _ = law.evaluate(m, z)
        c = u0.copy()
        c[CIDX["right_aileron_cmd"]], c[CIDX["left_aileron_cmd"]], c[CIDX["rudder_cmd"]] = ra, la, rud
        z = law.integrate(z, e, dt)
        x = np.asarray(plant.step_rk4(x, c, None, dt), float)
        psi.append(x[IDX["psi"]]), beta.append(x[IDX["beta"]]), phi.append(x[IDX["phi"]])
    psi = np.array(psi)
    assert np.all(np.abs(psi[int(30.0 / dt):] - target) < 0.02 * target)
    assert np.max(np.abs(beta)) < math.radians(1.5)
    assert np.max(np.abs(phi)) < law.bank_limit + math.radians(5.0)


def test_lateral_fmu_equals_the_law_and_integrates_the_bank_error(fmu_dir):
    import json
    from design.control.lateral_law import LateralLaw
    from fmus.components import spec_by_key
    art = json.load(open(os.path.join(ARTIFACTS, "lateral_controller.json")))
    law = LateralLaw(art)
    f = SingleFmu(os.path.join(fmu_dir, spec_by_key("lateral_controller").model_identifier + ".fmu"), name="lat1")
    m = {"V": 22.0, "h": 700.0, "beta": 0.01, "p": -0.05, "r": 0.03, "phi": 0.1, "theta": 0.05, "psi": 0.2,
         "heading_ref": 0.6, "roll_ref": 0.0}
    f.set(**m)
    f.initialize()
    names = ["right_aileron_cmd", "left_aileron_cmd", "rudder_cmd", "bank_cmd"]
    (ra, la, rud), e, _ = law.evaluate(m, 0.0)
    got = f.get(names)
    assert np.allclose(got, [ra, la, rud, m["phi"] - e], rtol=0, atol=1e-15)
    f.fmu.doStep(0.0, 0.01)
    f.fmu.doStep(0.01, 0.01)
    z = law.integrate(law.integrate(0.0, e, 0.01), e, 0.01)
    (ra2, la2, rud2), _, _ = law.evaluate(m, z)
    assert np.allclose(f.get(names[:3]), [ra2, la2, rud2], rtol=0, atol=1e-15)
    assert f.get(["schedule_clipped"]) == [False]
    f.close()


def _run(name, tmp_path, fmu_dir, **edits):
    import tomllib
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    with open(os.path.join(SCENARIOS, f"{name}.toml"), "rb") as fh:
        raw = tomllib.load(fh)
    raw.update(edits)
    summary = run_scenario(parse_scenario(raw, name), str(tmp_path), fmu_dir=fmu_dir, progress=False)
    columns, data = read_timeseries(os.path.join(tmp_path, "timeseries.csv"))
    return summary, {c: data[:, i] for i, c in enumerate(columns)}


def test_heading_change_scenario_through_the_fmus(library_fmu_dir, tmp_path):
    """heading_change.toml: +30 deg at 10 s, back at 60 s; the heading follows within 1 deg after
    30 s, sideslip stays below 1 deg (coordinated turns), the airspeed within 1 m/s of the trim."""
    summary, d = _run("heading_change", tmp_path, library_fmu_dir)
    assert summary["status"] == "completed" and summary["lateral_controller"]
    assert summary["fdi_bank"] == "full" and summary["false_alarms"] == []     # the default with a heading command
    t, psi, ref = d["time"], d["psi"], d["heading_ref"]
    assert ref[np.searchsorted(t, 30.0)] == pytest.approx(math.radians(30.0))
    settled = ((t > 40.0) & (t < 60.0)) | (t > 90.0)
    assert np.max(np.abs(psi[settled] - ref[settled])) < math.radians(1.0)
    assert np.max(np.abs(d["beta"])) < math.radians(1.0)
    assert np.max(np.abs(d["V"] - 25.0)) < 1.0


def test_roll_step_scenario_holds_the_bank_angle(library_fmu_dir, tmp_path):
    summary, d = _run("roll_step", tmp_path, library_fmu_dir)
    t, phi, ref = d["time"], d["phi"], d["roll_ref"]
    for t0, t1 in ((20.0, 30.0), (50.0, 60.0)):
        w = (t >= t0) & (t < t1)
        assert np.max(np.abs(phi[w] - ref[w])) < math.radians(0.5)
    assert abs(ref[np.searchsorted(t, 50.0)]) == pytest.approx(math.radians(20.0))


def test_without_the_lateral_controller_the_spiral_mode_diverges_at_15_m_s(fmu_dir, tmp_path):
    """The reason for the lateral controller: at 15 m/s the H-infinity loop alone lets a small bank
    grow (spiral mode); with the lateral controller it decays."""
    import tomllib
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    phis = {}
    for lateral in (False, True):
        raw = {"aircraft": "faser", "stop_time": 60.0, "step_size": 0.01, "controller": "hinf",
               "lateral_controller": lateral, "trim": {"speed": 15.0, "altitude": 100.0},
               "fault": [{"channel": "rudder", "kind": "additive", "start": 1.0, "stop": 2.0, "magnitude": 0.02}]}
        out = tmp_path / f"lat{lateral}"
        run_scenario(parse_scenario(raw, "spiral"), str(out), fmu_dir=fmu_dir, progress=False)
        columns, data = read_timeseries(os.path.join(out, "timeseries.csv"))
        phis[lateral] = np.abs(data[:, columns.index("phi")])
    assert phis[False][-1] > 2 * phis[False][500]              # open: growing
    assert phis[True][-1] < 0.01 * np.max(phis[True])           # closed: decayed


@pytest.mark.parametrize("edit, key", [
    (lambda r: r["command"].append({"signal": "roll", "shape": "step", "start": 1, "stop": 2, "amplitude": 0.1}),
     "command: heading and roll"),
    (lambda r: r.update(lateral_controller=False), "lateral_controller: a heading command needs"),
    (lambda r: r.update(controller="gain_scheduled"), "lateral_controller: the gain-scheduled"),
    (lambda r: r.update(lateral_controller="yes"), "lateral_controller: must be true or false"),
    (lambda r: r.update(fdi={"bank": "lateral"}), "fdi.bank"),
    (lambda r: r.update(fdi={"bank": "longitudinal"}), "fdi.bank: \"longitudinal\" false-alarms on heading"),
])
def test_lateral_scenario_errors_name_the_key(edit, key):
    import tomllib
    from harness.scenario import ScenarioError, parse_scenario
    with open(os.path.join(SCENARIOS, "heading_change.toml"), "rb") as fh:
        raw = tomllib.load(fh)
    edit(raw)
    with pytest.raises(ScenarioError, match=key):
        parse_scenario(raw)
