"""The Boeing 747 in gusts: the derivative-table aerodynamics (coefficients over Mach and altitude) at the
velocity and rates relative to the gusting air, and the 747's closed loop in Dryden turbulence.

Truth: the air-relative velocity computed here with vectors (body velocity minus gust), the no-gust model
evaluated at it, and for a gust along the flight path the no-gust model at the raised airspeed.
"""
import math
import os

import numpy as np
import pytest

from design.flight.trim import trim
from fmu_test_support import built_fmus
from models.aircraft_data import load_aircraft
from fmus.components import initial_state_from_trim
from models.plant import AircraftPlant
from models.rigid_body import RigidBodyModel


@pytest.fixture(scope="module")
def plant_and_trim():
    data = load_aircraft("b747")
    plant = AircraftPlant(data)
    x0 = initial_state_from_trim(plant, trim(RigidBodyModel(data), 241.0, 7000.0, 0.0))
    return plant, x0.tolist()


def test_747_gust_coefficients_are_the_tables_at_the_air_relative_state(plant_and_trim):
    plant, x = plant_and_trim
    rb = plant.rigid_body
    act = [x[18]] + x[12:18]
    gust = [6.0, -3.0, 4.0, 0.01, -0.02, 0.015, 0.0, 0.0, 0.0]
    V, al, be = x[0], x[1], x[2]
    body = V * np.array([math.cos(al) * math.cos(be), math.sin(be), math.sin(al) * math.cos(be)])
    rel = body - np.array(gust[:3])
    Va = float(np.linalg.norm(rel))
    xr = list(x)
    xr[:6] = [Va, math.atan2(rel[2], rel[0]), math.asin(rel[1] / Va), x[3] - gust[3], x[4] - gust[4], x[5] - gust[5]]
    expected, qbar = rb.coefficients(xr, act)
    got, qbar_g = rb.gust_coefficients(x, act, gust)
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-15)
    assert qbar_g == pytest.approx(qbar, rel=1e-13)
    # the rates enter: the same gust without its rates gives other moments
    no_rates, _ = rb.gust_coefficients(x, act, gust[:3] + [0.0] * 6)
    assert abs(no_rates[4] - got[4]) > 1e-6


def test_a_747_head_gust_is_the_no_gust_model_at_the_higher_airspeed_and_mach(plant_and_trim):
    plant, x = plant_and_trim
    rb = plant.rigid_body
    act = [x[18]] + x[12:18]
    dV = 20.0
    al, be = x[1], x[2]
    head = [-dV * math.cos(al) * math.cos(be), -dV * math.sin(be), -dV * math.sin(al) * math.cos(be)]
    faster = list(x)
    faster[0] = x[0] + dV
    expected, qbar = rb.coefficients(faster, act)
    got, qbar_g = rb.gust_coefficients(x, act, head + [0.0] * 6)
    assert np.allclose(got, expected, rtol=1e-11, atol=1e-14)
    assert qbar_g == pytest.approx(qbar, rel=1e-12)
    # Mach moved with the airspeed: the tables give other coefficients than at the trim airspeed
    # with the dynamic pressure alone scaled (the derivatives depend on Mach)
    at_trim, qbar0 = rb.coefficients(x, act)
    assert qbar_g / qbar0 == pytest.approx(((x[0] + dV) / x[0]) ** 2, rel=1e-12)
    assert max(abs(a - b) for a, b in zip(got, at_trim)) > 1e-6


def test_747_closed_loop_flies_in_light_turbulence_through_the_fmus(tmp_path):
    """The 747's FMUs with the environment FMU: the run completes, the gusts reach the aircraft and move it."""
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    base = {"name": "b747_gusts", "aircraft": "b747", "stop_time": 20.0, "step_size": 0.01, "controller": "hinf",
            "seed": 3, "trim": {"speed": 241.0, "altitude": 7000.0}}
    fmu_dir = built_fmus("b747")
    runs = {}
    for level in ("none", "light"):
        sc = parse_scenario(dict(base, wind={"turbulence": level}), f"b747_{level}")
        summary = run_scenario(sc, str(tmp_path / level), fmu_dir=fmu_dir, progress=False, log=None)
        assert summary["status"] == "completed"
        runs[level] = read_timeseries(os.path.join(str(tmp_path / level), "timeseries.csv"))
    cols, calm = runs["none"]
    cols_t, gusty = runs["light"]
    q_calm, q_gusty = calm[:, cols.index("q")], gusty[:, cols_t.index("q")]
    assert np.abs(q_calm - q_calm[0]).max() < 1e-6          # at trim in calm air: holds the trim
    assert np.abs(q_gusty - q_calm).max() > 1e-4            # the gusts pitch it
