"""The longitudinal projection bank as an FMU (``fmus build --only fdi_lon_bank``, ``[fdi] bank = "projection"``).

The same slave and C as FASER's full bank, with the bank file's lists (states, rows, channels, air data): native
FMI 2.0 and 3.0 against pythonfmu (which runs design.fdi.scheduled_projection itself) in closed loops with
turbulence, sensor noise, air data and a fault, both aircraft; the default build does not contain it.
"""
import json
import os
import shutil

import numpy as np
import pytest

from fmu_test_support import built_fmus, built_native_fmus

SCENARIO = {"aircraft": "faser", "stop_time": 8.0, "step_size": 0.01, "controller": "hinf", "seed": 24,
            "trim": {"speed": 25.0, "altitude": 100.0},
            "fault": [{"channel": "thrust", "kind": "bias", "start": 4.0, "magnitude": 3.0}],
            "fdi": {"bank": "projection", "thresholds": {"elevator": 0.05, "thrust": 2.0}},
            "sensors": {"noise": 1.0}, "wind": {"turbulence": "moderate", "north": 3.0}}
B747 = dict(SCENARIO, aircraft="b747", trim={"speed": 241.0, "altitude": 7000.0},
            fault=[{"channel": "elevator", "kind": "bias", "start": 4.0, "magnitude": 0.01}],
            fdi={"bank": "projection", "thresholds": {"elevator": 0.005, "thrust": 3e4}},
            wind={"turbulence": "moderate", "north": 10.0})


def _folder(tmp_path, name, full_set, lon):
    """A folder with the default FMUs and the projection bank's FMU (what `fmus build --only fdi_lon_bank -o DIR`
    adds to a built folder)."""
    out = tmp_path / name
    shutil.copytree(full_set, out)
    shutil.copy(os.path.join(lon, "FdiLonBankFmu.fmu"), out)
    return str(out)


def _run(raw, folder, out):
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    summary = run_scenario(parse_scenario(json.loads(json.dumps(raw)), "projection"), out, fmu_dir=folder,
                           progress=False)
    names, data = read_timeseries(os.path.join(out, "timeseries.csv"))
    return summary, {n: data[:, i] for i, n in enumerate(names)}


@pytest.mark.parametrize("aircraft", ["faser", "b747"])
def test_native_equals_pythonfmu_on_both_fmi_versions(aircraft, tmp_path):
    """Moderate turbulence, nominal noise with the air data, a bias from 4 s: every residual and alarm output of
    the native FMU (FMI 2.0 and 3.0) equals pythonfmu's to 1e-9 of its peak (the 747's thrust residual is of
    1e4 N); the faulty channel's residual reads the bias."""
    raw = SCENARIO if aircraft == "faser" else B747
    sets = {"pythonfmu": (built_fmus(aircraft), built_fmus(aircraft, only=("fdi_lon_bank",))),
            "native2": (built_native_fmus(2, aircraft), built_native_fmus(2, aircraft, only=("fdi_lon_bank",))),
            "native3": (built_native_fmus(3, aircraft), built_native_fmus(3, aircraft, only=("fdi_lon_bank",)))}
    runs = {name: _run(raw, _folder(tmp_path, name, *folders), str(tmp_path / f"run_{name}"))
            for name, folders in sets.items()}
    cols = [c for c in runs["pythonfmu"][1] if c.startswith(("residual.", "alarm.", "alarm_rms.", "alarm_time."))]
    assert {"residual.elevator", "residual.thrust"} <= set(cols)
    for name in ("native2", "native3"):
        for c in cols:
            ref = runs["pythonfmu"][1][c]
            diff = np.abs(runs[name][1][c] - ref).max()
            assert diff <= 1e-9 * max(1.0, np.abs(ref).max()), (name, c, diff)
    col = runs["native2"][1]
    channel, size = raw["fault"][0]["channel"], raw["fault"][0]["magnitude"]
    late = col["time"] >= 7.0
    assert abs(np.mean(col[f"residual.{channel}"][late]) - size * (1 - np.exp(-3 * (0.5 if aircraft == "b747" else 1)))) \
        < 0.5 * size, np.mean(col[f"residual.{channel}"][late])


def test_the_default_build_has_the_bank_where_it_is_the_default_longitudinal_bank():
    """``fmus build`` without --only builds FdiLonBankFmu for an aircraft whose default longitudinal bank is the
    projection bank (the 747: a scenario naming no bank flies it; an observer scenario names "longitudinal"),
    and not for FASER (the observer bank stays its default); the spec is found by key."""
    from fmus.components import DEFAULT_LON_BANK, FMU_SPECS, OPTIONAL_SPECS, spec_by_key
    from harness.scenario import parse_scenario
    assert "fdi_lon_bank" not in {s.key for s in FMU_SPECS}
    assert spec_by_key("fdi_lon_bank") is OPTIONAL_SPECS[0]
    for aircraft, trim in (("faser", {"speed": 25.0, "altitude": 100.0}), ("b747", {"speed": 241.0, "altitude": 7000.0})):
        raw = {"aircraft": aircraft, "stop_time": 1.0, "step_size": 0.01, "trim": trim}
        assert parse_scenario(raw, "x").fdi_bank == DEFAULT_LON_BANK[aircraft]
        has = os.path.isfile(os.path.join(built_native_fmus(2, aircraft), "FdiLonBankFmu.fmu"))
        assert has == (DEFAULT_LON_BANK[aircraft] == "projection"), aircraft
        assert os.path.isfile(os.path.join(built_native_fmus(2, aircraft), "FdiFilterBankFmu.fmu"))
    assert DEFAULT_LON_BANK["b747"] == "projection"
