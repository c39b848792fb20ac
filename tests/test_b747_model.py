"""The Boeing 747 as data plus the derivative-table aerodynamic model (NASA CR-2144).

Truths used here do not come from the model: unit conversions done by hand,
the CR-2144 entries themselves at the tabulated conditions, its trim angle of
attack at FC9 and its modal tables (Table IX-5 longitudinal, IX-9/10 lateral,
FC9: 40,000 ft, Mach 0.8), the first-order actuator and engine laws in
closed form, and central finite differences.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from design.flight.linearize import input_maps, jacobians, lateral, longitudinal
from design.flight.trim import TrimError, trim
from models.aircraft_data import DataFileError, load_aircraft, parse_derivative_aircraft
from models.plant import AircraftPlant
from models.rigid_body import RigidBodyModel

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FT = 0.3048
FC9 = dict(speed=774.0 * FT, altitude=40000.0 * FT)


@pytest.fixture(scope="module")
def b747_data():
    return load_aircraft("b747")


@pytest.fixture(scope="module")
def b747(b747_data):
    return RigidBodyModel(b747_data)


def test_mass_inertia_geometry_in_si(b747_data):
    d = b747_data
    assert d.mass == pytest.approx(636636.0 / 32.174 * 14.5939, rel=1e-4)      # lb -> slug -> kg
    assert d.inertia[1, 1] == pytest.approx(33.1e6 * 14.5939 * 0.3048 ** 2, rel=1e-4)
    assert d.inertia[0, 2] == pytest.approx(-0.97e6 * 14.5939 * 0.3048 ** 2, rel=1e-3)
    assert d.S == pytest.approx(5500 * 0.3048 ** 2)
    assert d.aero_kind == "derivative-table" and d.trim_surface == "stabilizer"
    assert d.engine_count == 4


def test_table_reproduces_the_tabulated_entries(b747):
    aero = b747.aero
    raw = {c["id"]: c for c in b747.data.derivative_table["conditions"]}
    for fc in (3, 5, 7, 9, 10):
        c = raw[fc]
        for name in ("CLalpha", "Cmalpha", "Cmq", "Cmdeltae", "Clp", "Cnr"):
            assert aero.entry(name, c["mach"], c["altitude_m"]) == pytest.approx(c[name], rel=1e-12)


def test_cm0_slope_is_the_tabulated_mach_derivative(b747):
    aero = b747.aero
    for mach, h, fc in ((0.75, 12192.0, (8, 9)), (0.72, 6096.0, (6, 7))):
        d = 1e-6
        slope = (aero.entry("Cm0", mach + d, h) - aero.entry("Cm0", mach - d, h)) / (2 * d)
        assert slope == pytest.approx(aero.entry("CmM", mach, h), rel=1e-6)


def test_complex_step_matches_finite_differences(b747):
    p = trim(b747, 241.0, 9000.0)
    A, B = jacobians(b747, p.x, p.u)
    for j in (0, 1, 4, 9):
        e = np.zeros(12)
        e[j] = 1e-5 * max(1.0, abs(p.x[j]))
        fd = (b747.derivatives(p.x + e, p.u) - b747.derivatives(p.x - e, p.u)) / (2 * e[j])
        assert np.allclose(A[:, j], fd, rtol=1e-5, atol=1e-8)


def test_fc9_trim_angle_of_attack(b747):
    p = trim(b747, **FC9)
    assert p.residual_norm < 1e-9
    assert math.degrees(p.alpha) == pytest.approx(4.6, abs=0.3)    # CR-2144 Table IX-3


def test_fc9_modes_against_cr2144(b747):
    p = trim(b747, **FC9)
    A, B = jacobians(b747, p.x, p.u)
    lon_names, lon_map, lat_names, lat_map = input_maps(p.input_names)
    ev = np.linalg.eigvals(longitudinal(A, B, lon_map)[0])
    ev = ev[np.argsort(abs(ev))]
    wn = abs(ev)
    zeta = -ev.real / wn
    assert wn[3] == pytest.approx(0.964, rel=0.05) and zeta[3] == pytest.approx(0.387, abs=0.03)   # short period
    assert wn[0] == pytest.approx(0.0673, rel=0.2) and zeta[0] == pytest.approx(0.0489, abs=0.02)  # phugoid
    ev = np.linalg.eigvals(lateral(A, B, lat_map)[0])
    real = sorted(e.real for e in ev if abs(e.imag) < 1e-9)
    dutch = [e for e in ev if e.imag > 1e-9][0]
    assert abs(dutch) == pytest.approx(0.947, rel=0.05)
    assert -dutch.real / abs(dutch) == pytest.approx(0.0349, abs=0.01)
    assert -real[0] == pytest.approx(0.562, rel=0.05)                 # roll
    assert -real[1] == pytest.approx(0.0073, rel=0.2)                 # spiral
    assert lon_names == ("thrust", "elevator", "stabilizer", "symmetric_aileron")
    assert lat_names == ("antisymmetric_aileron", "rudder")


def test_trim_at_the_paper_condition(b747):
    p = trim(b747, 241.0, 9000.0, held={"elevator": 0.0348})
    assert p.residual_norm < 1e-9
    assert p.elevator == 0.0348 and p.stabilizer is not None
    d = p.as_dict()
    assert d["thrust_per_engine_N"] * 4 == pytest.approx(d["thrust_N"])
    # The nonlinear equations at the trim: every rate (but the position rates) vanishes.
    xdot = b747.derivatives(p.x, p.u)
    assert np.abs(xdot[:9]).max() < 1e-9
    # The trim surface carries the moment: a stabiliser and elevator split that gives the same
    # total tail deflection trims at the same alpha (stabiliser = elevator / tau).
    q = trim(b747, 241.0, 9000.0)
    ratio = b747.data.derivative_table["stabilizer_effectiveness_ratio"]
    assert q.alpha == pytest.approx(p.alpha, abs=1e-12)
    assert q.stabilizer - p.stabilizer == pytest.approx(0.0348 / ratio, rel=1e-9)


def test_trim_errors_name_the_limit(b747):
    with pytest.raises(TrimError, match="^lift:"):
        trim(b747, 60.0, 9000.0)
    with pytest.raises(TrimError, match="^held.stabilizer:"):
        trim(b747, 241.0, 9000.0, held={"stabilizer": 0.0})
    with pytest.raises(TrimError, match="^held.flap:"):
        trim(b747, 241.0, 9000.0, held={"flap": 0.0})


def test_actuators_and_engines_are_the_papers_lags(b747_data):
    plant = AircraftPlant(b747_data)
    p = trim(plant.rigid_body, 241.0, 9000.0)
    x0 = plant.initial_state({"V": 241.0, "h": 9000.0, "alpha": p.alpha, "theta": p.theta,
                              "stabilizer": p.stabilizer, "thrust": p.thrust})
    assert plant.state_names[12:14] == ("delta_elevator", "delta_stabilizer")
    u = plant.hold_commands(x0)
    u[1] += 0.01          # elevator step 0.01 rad
    u[2] += 0.001         # stabiliser step
    u[0] += 1000.0        # thrust step (total)
    x = x0.copy()
    for _ in range(100):
        x = plant.step_rk4(x, u, dt=0.01, substeps=2)
    assert x[12] == pytest.approx(0.01 * (1 - math.exp(-27.0)), rel=1e-6)
    assert x[13] - x0[13] == pytest.approx(0.001 * (1 - math.exp(-0.5)), rel=1e-6)
    assert x[18] - x0[18] == pytest.approx(1000.0 * (1 - math.exp(-0.5)), rel=1e-6)
    out = plant.outputs(x)
    assert "stabilizer_eff" in out and out["throttle"] == pytest.approx(x[18] / plant.propulsion.max_thrust(241.0, 0.466), rel=0.01)


def test_bad_derivative_file_names_the_field(b747_data):
    raw = json.loads(json.dumps(b747_data.raw))
    raw["derivative_table"]["conditions"][0]["CLalpha"] = "x"
    with pytest.raises(DataFileError, match=r"^derivative_table.conditions\[0\].CLalpha:"):
        parse_derivative_aircraft(raw)
    raw = json.loads(json.dumps(b747_data.raw))
    del raw["actuators"]["per_surface"]["stabilizer"]["time_constant_s"]
    with pytest.raises(DataFileError, match=r"^actuators.per_surface.stabilizer.time_constant_s: missing"):
        parse_derivative_aircraft(raw)


def test_trim_cli_for_the_747():
    env = dict(os.environ, PYTHONPATH=ROOT)
    res = subprocess.run([sys.executable, "-m", "design", "trim", "--aircraft", "b747", "--speed", "241",
                          "--altitude", "9000", "--json"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("alpha_rad", "theta_rad", "thrust_N", "elevator_rad", "residual_norm", "stabilizer_rad",
                "thrust_per_engine_N"):
        assert key in out
    assert out["input_names"][2] == "stabilizer"
    res = subprocess.run([sys.executable, "-m", "design", "trim", "--speed", "30", "--elevator", "0.1"],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "elevator:" in res.stderr
