"""Shared fixtures: the FASER model is built once per test session."""
import pytest

from models.aircraft_data import load_aircraft
from models.rigid_body import RigidBodyModel


@pytest.fixture(scope="session")
def faser_data():
    return load_aircraft("faser")


@pytest.fixture(scope="session")
def faser(faser_data):
    return RigidBodyModel(faser_data)
