"""The harness master drives FMI 3.0 FMUs: the native FMI 3.0 build flies the same closed loops as the native
FMI 2.0 build (the same C behind two FMI interfaces: the time series must be identical, value for value), and
its failures are reported and closed as FMI 3.0 has it. Real FMUs, real fmpy, real C.

Truth: the FMI 2.0 run of the same FMUs' C (checked against the pythonfmu FMUs in test_native_fmus.py).
"""
import json
import os

import numpy as np
import pytest

from fmu_test_support import REPO, built_native_fmus
from test_failures import DIVERGING, _nominal_master

#: Each controller kind and both filter banks among them.
SCENARIOS = ("default", "gain_scheduled_elevator", "envelope_climb", "heading_change")


def _run(name, fmu_dir, out):
    from harness.scenario import load_scenario
    return _run_scenario_object(load_scenario(os.path.join(REPO, "harness", "scenarios", f"{name}.toml")),
                                fmu_dir, out)


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmi3_closed_loop_equals_the_fmi2_closed_loop(name, tmp_path):
    s2, (cols2, data2) = _run(name, built_native_fmus(2), str(tmp_path / "fmi2"))
    s3, (cols3, data3) = _run(name, built_native_fmus(3), str(tmp_path / "fmi3"))
    assert cols3 == cols2 and data3.shape == data2.shape
    assert np.array_equal(data3, data2), max(np.abs(data3 - data2).max(axis=0))
    for key in ("status", "faults", "false_alarms", "thresholds"):
        assert s3[key] == s2[key], key
    assert set(s3["step_cost_s"]) == set(s2["step_cost_s"]) and all(v > 0 for v in s3["step_cost_s"].values())
    with open(tmp_path / "fmi3" / "summary.json") as fh:
        assert json.load(fh)["status"] == "completed"


def test_an_fmi3_step_that_fails_stops_the_run_naming_fmi3dostep_and_keeps_the_results(tmp_path):
    from harness.report import read_timeseries
    from harness.run import RunFailed, run_scenario
    from harness.scenario import load_scenario
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING)
    with pytest.raises(RunFailed):
        run_scenario(load_scenario(str(path)), str(tmp_path / "out"), fmu_dir=built_native_fmus(3),
                     progress=False, build_missing=False, log=None)
    summary = json.load(open(tmp_path / "out" / "summary.json"))
    assert summary["status"] == "failed"
    assert summary["failure"].startswith("aircraft: fmi3DoStep at t = 13.03 s failed: step at t = 13.03 s: ")
    assert summary["fmu_closing"] == {"faults": "terminated and freed", "aircraft": "terminated and freed",
                                      "fdi": "terminated and freed"}
    _, data = read_timeseries(str(tmp_path / "out" / "timeseries.csv"))
    assert data.shape[0] == 1304 and data[-1, 0] == pytest.approx(13.03)


def test_an_fmi3_set_up_error_is_named_and_that_fmu_freed_without_terminate():
    from harness.wiring import Port
    master, wiring, unzip = _nominal_master(built_native_fmus(3))
    wiring.parameters[Port("fdi", "threshold.thrust")] = float("nan")
    result = master.run(unzip)
    assert result.status == "failed"
    assert result.failure == ("fdi: fmi3ExitInitializationMode at t = 0 s failed: "
                              "threshold.thrust: nan is not a finite number")
    assert result.closing == {"aircraft": "terminated and freed", "faults": "terminated and freed",
                              "controller": "terminated and freed", "fdi": "freed (after fmi3Error)"}


def test_fmi3_closed_loop_as_an_ssp_archive_validates_and_runs_as_the_harness(tmp_path):
    """SSP 1.0 has no FMI 3.0 types of its own: Float64 and Int32 variables become Real and Integer
    connectors. fmpy's read_ssd validates the archive; co-simulated from what it read, it equals the harness."""
    from fmpy.ssp.ssd import read_ssd
    from harness.scenario import load_scenario
    from harness.ssp import run_ssp, write_ssp
    sc = load_scenario(os.path.join(REPO, "harness", "scenarios", "default.toml"))
    sc.stop_time = 12.0
    path = write_ssp(sc, built_native_fmus(3), str(tmp_path / "closed_loop.ssp"))
    ssd = read_ssd(path, validate=True)
    assert sorted(e.name for e in ssd.system.elements) == ["aircraft", "controller", "faults", "fdi"]
    result = run_ssp(path, sc.step_size, sc.stop_time, str(tmp_path / "run"))
    assert result.failure is None
    _, (names, data) = _run_scenario_object(sc, built_native_fmus(3), str(tmp_path / "harness"))
    col = {n: i for i, n in enumerate(result.columns)}
    for name in ("V", "alpha", "q", "theta", "h", "thrust"):
        assert np.array_equal(result.data[:, col[f"aircraft.{name}"]], data[:, names.index(name)]), name


def _run_scenario_object(scenario, fmu_dir, out):
    from harness.report import read_timeseries
    from harness.run import run_scenario
    summary = run_scenario(scenario, out, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None)
    return summary, read_timeseries(os.path.join(out, "timeseries.csv"))
