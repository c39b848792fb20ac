"""The 747's affine LPV model for FDI (Szaszi et al., Section 4, Appendix B), against the nonlinear equations.

Truths: the nonlinear rigid body of models/ (the LPV model is built by hand
from its equations, so they must agree exactly where nothing is frozen),
the affine LPV file validator, closed-form dynamic pressures of the ISA
table and a simulation of the nonlinear plant.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from design.fdi.affine_lpv import validate_model_dict
from design.fdi.stabilizer_lpv import (PARAMETERS, StabilizerFDIModel, StabilizerLPVError, approximation_report,
                                       paper_table1_ranges, pulse_comparison)
from design.flight.trim import trim
from models.aircraft_data import load_aircraft
from models.atmosphere import density
from models.plant import AircraftPlant
from models.rigid_body import RigidBodyModel

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def plant():
    return AircraftPlant(load_aircraft("b747"))


@pytest.fixture(scope="module")
def model(plant):
    ref = trim(plant.rigid_body, 241.0, 7000.0, held={"elevator": 0.0})
    return StabilizerFDIModel(plant.rigid_body, ref)


def test_exact_at_the_reference_condition(model):
    """Frozen terms are taken at the reference V, alpha, h: there the LPV model is the nonlinear one for any q,
    theta (flight-path angle) and inputs."""
    ref = model.reference
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = [ref.speed, ref.alpha, rng.uniform(-0.1, 0.1), ref.alpha + rng.uniform(-0.3, 0.3), ref.altitude]
        u = [rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1), rng.uniform(0, 6e5), 1.0]
        f_nl = model.nonlinear_derivative(x, u)
        assert np.allclose(model.derivative(x, u), f_nl, rtol=1e-12, atol=1e-12)


def test_close_over_the_envelope(model):
    rep = approximation_report(model, n_samples=300)
    err, scale = np.array(rep["derivative_max_abs_error"]), np.array(rep["derivative_max_abs"])
    assert np.all(err <= 0.03 * scale + 1e-12)


def test_model_file_is_affine_and_faults_are_the_input_columns(model):
    d = model.to_dict()
    m = validate_model_dict(d)
    assert [p["name"] for p in d["parameters"]] == list(PARAMETERS) and len(PARAMETERS) == 9
    assert d["inputs"] == ["elevator", "stabilizer", "thrust", "fictitious"]
    rng = np.random.default_rng(2)
    lo, hi = np.array([p["min"] for p in d["parameters"]]), np.array([p["max"] for p in d["parameters"]])
    for _ in range(20):
        rho = rng.uniform(lo, hi)
        A, B = model.matrices(rho)
        assert np.allclose(m.A_at(rho), A) and np.allclose(m.B_at(rho), B)
        assert np.allclose(m.fault("elevator").at(rho)[:, 0], B[:, 0])       # Eq. 29: the elevator column
    A, B = model.matrices(model.reference_rho)
    assert np.allclose(m.fault("thrust").at(lo)[:, 0], B[:, 2])             # Eq. 30: constant, the reference column


def test_table1_dynamic_pressure_range(model):
    rows = {r["name"]: r for r in paper_table1_ranges(model, n=(5, 3, 4, 2))}
    assert rows["qbar"]["min"] == pytest.approx(0.5 * density(12000.0) * 80.0 ** 2)
    assert rows["qbar"]["max"] == pytest.approx(0.5 * density(3000.0) * 300.0 ** 2)
    assert rows["1/V"]["min"] == pytest.approx(1 / 300.0) and rows["1/V"]["max"] == pytest.approx(1 / 80.0)


def test_elevator_pulse_lpv_follows_the_nonlinear_plant(plant):
    ref = trim(plant.rigid_body, 241.0, 9000.0, held={"elevator": 0.0})
    m = StabilizerFDIModel(plant.rigid_body, ref)
    r = pulse_comparison(m, plant, amplitude=-math.radians(6.0), start=1.0, duration=4.0, t_final=30.0, dt=0.02)
    err = np.array(r["max_abs_error"])
    nl = r["nonlinear"]
    excursion = nl.max(axis=0) - nl.min(axis=0)
    assert excursion[1] > math.radians(3.0)                       # a real manoeuvre: alpha moves by degrees
    assert np.all(err[:4] <= 0.05 * excursion[:4]) and err[4] <= 0.05 * excursion[4]


def test_faser_is_refused():
    with pytest.raises(StabilizerLPVError, match="^aircraft:"):
        rb = RigidBodyModel(load_aircraft("faser"))
        StabilizerFDIModel(rb, trim(rb, 25.0, 100.0))


def test_fdi_model_cli_for_the_747(tmp_path):
    out = tmp_path / "m.json"
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, "-m", "design", "fdi-model", "--aircraft", "b747", "-o", str(out),
                          "--samples", "50"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    d = json.loads(out.read_text())
    assert len(d["parameters"]) == 9 and len(d["table1"]) == 9
    assert d["reference"]["altitude_m"] == 7000.0
    res = subprocess.run([sys.executable, "-m", "design", "fdi-model", "--aircraft", "b747", "-o", str(out),
                          "--speed-range", "300", "80"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert res.returncode == 2 and "speed-range:" in res.stderr and res.stderr.count("\n") == 1
