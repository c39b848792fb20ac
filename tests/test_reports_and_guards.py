"""Guards before work starts, honest reports and FMU provenance: run lengths the harness cannot hold
are refused naming stop_time, bad scenario files name file and key, the metrics separate unmonitored
faults, and the FMUs say which aircraft data and design point they were built from."""
import hashlib
import json
import math
import os
import subprocess
import sys
import tomllib
import zipfile

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, REPO, built_fmus, built_native_fmus

SCENARIOS = os.path.join(REPO, "harness", "scenarios")


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


def _raw(name="nominal"):
    with open(os.path.join(SCENARIOS, f"{name}.toml"), "rb") as fh:
        return tomllib.load(fh)


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "harness", *args], capture_output=True, text=True, env=env,
                          cwd=REPO, timeout=300)


# ---------------------------------------------------------------------- run length
@pytest.mark.parametrize("stop_time", [1e6, 1e9, 1e20, 1e308])
def test_a_run_length_the_harness_cannot_hold_is_refused_naming_stop_time(stop_time, fmu_dir, tmp_path):
    """Each exits 2 with one line naming stop_time, before any FMU is instantiated, in seconds."""
    import time
    path = tmp_path / "long.toml"
    path.write_text(open(os.path.join(SCENARIOS, "nominal.toml")).read()
                    .replace("stop_time = 120.0", f"stop_time = {stop_time!r}"))
    t0 = time.time()
    proc = _cli("run", str(path), "-o", str(tmp_path / "out"), "--fmus", fmu_dir, "-q")
    assert proc.returncode == 2, proc.stderr[-500:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m harness run: stop_time: "), lines
    assert time.time() - t0 < 120
    assert not (tmp_path / "out" / "timeseries.csv").exists()


def test_the_memory_estimate_is_an_upper_bound_of_what_a_run_holds(tmp_path):
    """BYTES_PER_LOGGED_VALUE against the Python memory a real run's time series takes (tracemalloc
    peak over the run, minus the same run's peak at a tenth of the length: the FMUs' own part). The native
    FMUs: the same variables logged, and their own memory is C's, which tracemalloc does not see (with the
    pythonfmu ones tracing their Python steps was 20 of this test's 23 s)."""
    import tracemalloc
    from harness.run import BYTES_PER_LOGGED_VALUE, run_scenario
    from harness.scenario import parse_scenario
    fmu_dir = built_native_fmus(2)
    peaks = {}
    for k, stop in enumerate((2.0, 2.0, 20.0)):    # the first run (not counted) imports and caches what it needs
        raw = _raw()
        raw["stop_time"] = stop
        raw.pop("command")
        sc = parse_scenario(raw, f"mem{stop:g}")
        if k:
            tracemalloc.start()
        run_scenario(sc, str(tmp_path / f"o{k}"), fmu_dir=fmu_dir, progress=False)
        if k:
            peaks[stop] = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
    columns = len(open(tmp_path / "o2" / "timeseries.csv").readline().split(","))
    per_value = (peaks[20.0] - peaks[2.0]) / ((2000 - 200) * columns)
    assert 8 < per_value <= BYTES_PER_LOGGED_VALUE, per_value


# ---------------------------------------------------------------------- scenario messages
def test_a_fault_at_or_after_stop_time_is_refused():
    from harness.scenario import ScenarioError, parse_scenario
    raw = _raw("elevator_loe")
    raw["fault"][0]["start"] = 120.0
    raw["fault"][0]["stop"] = 130.0
    with pytest.raises(ScenarioError, match=r"^fault\[0\]\.start: 120 s is at or after stop_time 120 s"):
        parse_scenario(raw)


def test_a_binary_scenario_file_names_the_file_and_the_problem(tmp_path):
    from harness.scenario import ScenarioError, load_scenario
    path = tmp_path / "scenario.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(path))
    text = str(err.value)
    assert text.startswith(f"{path}: not a TOML text file: byte 0x89 at offset 0") and "\n" not in text
    path.write_bytes(b"name = \"x\"\x00\x00")
    with pytest.raises(ScenarioError, match="NUL byte at offset 10"):
        load_scenario(str(path))


def test_an_impossible_flight_path_angle_is_reported_under_trim_gamma_and_a_bad_aircraft_file_names_the_field(
        tmp_path):
    from harness.run import trim_scenario
    from harness.scenario import ScenarioError, parse_scenario
    raw = _raw()
    raw["trim"]["gamma"] = 0.3          # inside the bound of trim.gamma (0.35 rad), past FASER's thrust
    with pytest.raises(ScenarioError, match=r"^trim\.gamma: no trim at gamma = 0\.3 rad: thrust:"):
        trim_scenario(parse_scenario(raw))
    raw["trim"] = {"speed": 3.0, "altitude": 100.0, "gamma": 0.1}      # no level trim either: the speed
    with pytest.raises(ScenarioError, match=r"^trim\.speed: "):
        trim_scenario(parse_scenario(raw))
    data = json.load(open(os.path.join(REPO, "models", "data", "faser.json")))
    del data["mass_kg"]
    (tmp_path / "faser_aero_tables.json").write_bytes(
        open(os.path.join(REPO, "models", "data", "faser_aero_tables.json"), "rb").read())
    (tmp_path / "broken.json").write_text(json.dumps(data))
    raw = _raw()
    raw["aircraft"] = str(tmp_path / "broken.json")
    with pytest.raises(ScenarioError) as err:
        trim_scenario(parse_scenario(raw))
    assert str(err.value).startswith("aircraft: ") and "mass_kg: missing field" in str(err.value)


# ---------------------------------------------------------------------- metrics
def _series(t, on_intervals):
    a = np.zeros(t.shape)
    for lo, hi in on_intervals:
        a[(t >= lo) & (t < hi)] = 1.0
    return a


def test_alarms_while_only_unmonitored_channels_are_faulted_are_not_false_alarms():
    from harness.metrics import detection_metrics
    from harness.scenario import FaultSpec
    t = np.round(np.arange(0, 60.0 + 1e-9, 0.01), 10)
    faults = [FaultSpec("rudder", "bias", 10.0, 20.0, 0.05), FaultSpec("elevator", "bias", 30.0, 40.0, 0.02)]
    alarms = {"elevator": _series(t, [(12.0, 13.0), (30.5, 41.0), (50.0, 51.0)]),
              "thrust": _series(t, [(24.0, 24.5), (35.0, 36.0)])}       # 24 s: within the rudder's grace
    results, false_alarms, unmonitored = detection_metrics(t, faults, alarms, grace=5.0)
    assert unmonitored == [{"residual": "residual.elevator", "time_s": 12.0, "faulted": ["rudder"]},
                           {"residual": "residual.thrust", "time_s": 24.0, "faulted": ["rudder"]}]
    # 35 s: the elevator (monitored) is faulted -> an isolation failure, a false alarm; 50 s: nothing faulted
    assert false_alarms == [{"residual": "residual.thrust", "time_s": 35.0},
                            {"residual": "residual.elevator", "time_s": 50.0}]
    rudder, elevator = results
    assert rudder["monitored"] is False and rudder["detected"] is False
    assert elevator["detected"] and elevator["detection_time_s"] == 30.5 and elevator["isolated"] is False


def test_a_second_fault_on_a_channel_is_credited_only_with_an_onset_after_its_own_start():
    from harness.metrics import detection_metrics
    from harness.scenario import FaultSpec
    t = np.round(np.arange(0, 60.0 + 1e-9, 0.01), 10)
    faults = [FaultSpec("elevator", "loss_of_effectiveness", 10.0, 20.0, 0.5),
              FaultSpec("elevator", "bias", 15.0, 25.0, 0.02),
              FaultSpec("elevator", "bias", 35.0, 40.0, 0.02)]
    # one alarm from 10.2 s to 26 s (covering the second fault's start), another from 36.1 s
    alarms = {"elevator": _series(t, [(10.2, 26.0), (36.1, 37.0)])}
    results, false_alarms, _ = detection_metrics(t, faults, alarms, grace=5.0)
    first, second, third = results
    assert first["detected"] and first["detection_time_s"] == 10.2
    assert second["detected"] is False and second["detection_delay_s"] is None      # not separable
    assert third["detected"] and third["detection_delay_s"] == pytest.approx(1.1)
    assert false_alarms == []


def test_the_printed_table_has_a_monitored_column(fmu_dir, tmp_path):
    from harness.run import format_metrics_table, run_scenario
    from harness.scenario import parse_scenario
    raw = _raw()
    raw["stop_time"] = 6.0
    raw.pop("command")
    raw["fault"] = [{"channel": "rudder", "kind": "bias", "start": 2.0, "stop": 4.0, "magnitude": 0.01},
                    {"channel": "elevator", "kind": "bias", "start": 4.0, "magnitude": 0.02}]
    summary = run_scenario(parse_scenario(raw, "monitored"), str(tmp_path), fmu_dir=fmu_dir, progress=False)
    table = format_metrics_table(summary).splitlines()
    header = table[1].split()
    assert "monitored" in header
    rows = {line.split()[0]: line.split() for line in table[2:4]}
    assert rows["rudder"][header.index("monitored")] == "False"
    assert rows["rudder"][header.index("detected")] == "-"
    assert rows["elevator"][header.index("monitored")] == "True"
    assert rows["elevator"][header.index("detected")] == "True"
    assert "alarms_during_unmonitored_faults" in summary


# ---------------------------------------------------------------------- provenance
def test_fmus_record_the_aircraft_data_and_design_point_they_were_built_from(fmu_dir):
    from fmus.components import FMU_SPECS
    from harness.run import fmu_provenance
    want = {n: hashlib.sha256(open(os.path.join(REPO, "models", "data", n), "rb").read()).hexdigest()
            for n in ("faser.json", "faser_aero_tables.json")}
    manifest = json.load(open(os.path.join(fmu_dir, "build_manifest.json")))
    assert manifest["aircraft_data"]["sha256"] == want["faser.json"]
    hinf = json.load(open(os.path.join(ARTIFACTS, "hinf_controller.json")))
    for spec in FMU_SPECS:
        path = os.path.join(fmu_dir, spec.model_identifier + ".fmu")
        record = fmu_provenance(path)
        data = record["aircraft_data"]
        assert data["name"] == "faser" and data["sha256"] == want["faser.json"]
        assert data["aero_tables_sha256"] == want["faser_aero_tables.json"]
        assert manifest["fmus"][spec.key]["provenance"]["aircraft_data"] == data
        with zipfile.ZipFile(path) as z:
            assert b"<VendorAnnotations>" in z.read("modelDescription.xml")
        if spec.key == "hinf_controller":
            assert record["design_point"] == {"altitude_m": hinf["trim"]["altitude_m"],
                                              "gamma_rad": hinf["trim"]["gamma_rad"],
                                              "speed_m_s": hinf["trim"]["speed_m_s"]}
        if spec.key == "aircraft":
            assert record["design_point"] == {"altitude_m": 100.0, "gamma_rad": 0.0, "speed_m_s": 25.0}


def test_a_scenario_naming_another_aircraft_is_refused_naming_aircraft(fmu_dir, tmp_path):
    path = tmp_path / "b747.toml"
    path.write_text(open(os.path.join(SCENARIOS, "nominal.toml")).read()
                    .replace('aircraft = "faser"', 'aircraft = "b747"'))
    proc = _cli("run", str(path), "-o", str(tmp_path / "out"), "--fmus", fmu_dir, "-q")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m harness run: aircraft: the FMUs in ")
    assert "are built for faser, the scenario flies b747" in lines[0]
    assert not (tmp_path / "out").exists()
