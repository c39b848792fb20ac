"""Loader of aircraft data files: the FASER file loads; each class of bad file is rejected by name."""
import copy
import json

import numpy as np
import pytest

from models.aircraft_data import DATA_DIR, DataFileError, load_aircraft, parse_aircraft


@pytest.fixture(scope="module")
def raw():
    with open(f"{DATA_DIR}/faser.json") as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def tables():
    with open(f"{DATA_DIR}/faser_aero_tables.json") as fh:
        return json.load(fh)


def test_faser_loads_with_source_credit(faser_data):
    assert faser_data.mass == pytest.approx(7.411)
    assert "UASLab/OpenFlight" in faser_data.source and "MIT" in faser_data.source
    assert faser_data.inertia_set == "umn_flight_matched"
    assert np.all(np.linalg.eigvalsh(faser_data.inertia) > 0)
    assert faser_data.surface_limit == pytest.approx(np.radians(25))


def test_other_inertia_set_selectable():
    d = load_aircraft("faser", inertia_set="nasa_faser")
    assert d.inertia[0, 2] == pytest.approx(-0.759258)


def test_unknown_aircraft():
    with pytest.raises(DataFileError, match="aircraft: unknown aircraft 'b777'"):
        load_aircraft("b777")


def _expect(raw, tables, match):
    with pytest.raises(DataFileError, match=match) as err:
        parse_aircraft(raw, tables)
    assert "\n" not in str(err.value)


def test_missing_field(raw, tables):
    bad = copy.deepcopy(raw)
    del bad["geometry"]["span_m"]
    _expect(bad, tables, r"geometry\.span_m: missing field")


def test_non_positive_mass(raw, tables):
    bad = copy.deepcopy(raw)
    bad["mass_kg"] = 0.0
    _expect(bad, tables, r"mass_kg: must be positive")


def test_inertia_not_positive_definite(raw, tables):
    bad = copy.deepcopy(raw)
    bad["inertia_sets"]["umn_flight_matched"]["Ixz_kgm2"] = 2.0   # Ixx Izz < Ixz^2
    _expect(bad, tables, r"inertia_sets\.umn_flight_matched: inertia matrix is not positive definite")


def test_wrong_table_shape(raw, tables):
    bad = copy.deepcopy(tables)
    bad["dC3_ele"]["ele"] = [-10.0, 0.0]   # data still has 3 deflections
    _expect(raw, bad, r"aero_tables\.dC3_ele\.data: shape")


def test_missing_table(raw, tables):
    bad = copy.deepcopy(tables)
    del bad["dC3_r"]
    _expect(raw, bad, r"aero_tables\.dC3_r: missing table")


def test_unknown_inertia_set(raw, tables):
    with pytest.raises(DataFileError, match="inertia_set: 'x' is not one of"):
        parse_aircraft(raw, tables, inertia_set="x")


def test_bad_json_file(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text("{ not json")
    with pytest.raises(DataFileError, match="not valid JSON"):
        load_aircraft(str(p))
