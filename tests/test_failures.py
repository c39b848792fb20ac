"""Runs that fail keep their results: an FMU's fmi2Discard (the open-loop aircraft diverging under an
elevator bias) or fmi2Fatal (a bad parameter), SIGINT, and an output folder holding an earlier run.
Real FMUs, real fmpy, real subprocesses and signals."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fmu_test_support import REPO, SingleFmu, built_fmus

#: Open loop, elevator bias 0.1 rad from 1 s: the plant diverges and leaves the atmosphere model's
#: range at about 13 s (the aircraft FMU's step cannot be computed: fmi2Discard with the reason logged).
DIVERGING = """name = "diverging"
aircraft = "faser"
stop_time = 20.0
step_size = 0.01
controller = "open_loop"
[trim]
speed = 25.0
altitude = 100.0
[[fault]]
channel = "elevator"
kind = "bias"
start = 1.0
magnitude = 0.1
"""


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


def _env():
    return dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")


def _cli(*args):
    return subprocess.Popen([sys.executable, "-m", "harness", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env(), cwd=REPO)


def test_a_diverging_plant_fails_the_run_with_its_reason_and_keeps_the_results(fmu_dir, tmp_path):
    from harness.run import RunFailed, run_scenario
    from harness.scenario import load_scenario
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING)
    with pytest.raises(RunFailed) as err:
        run_scenario(load_scenario(str(path)), str(tmp_path / "out"), fmu_dir=fmu_dir, progress=False)
    summary = json.load(open(tmp_path / "out" / "summary.json"))
    assert summary["status"] == "failed"
    # the slave's own reason in full, not pythonfmu's "[doStep] PyObject_CallMethod"
    assert summary["failure"].startswith("aircraft: fmi2DoStep at t = 13.03 s failed: ")
    assert "altitude:" in summary["failure"] and "outside the ISA model range" in summary["failure"]
    assert "PyObject_CallMethod" not in summary["failure"] and "outside the ISA model range" in str(err.value)
    # fmi2Discard leaves every instance in a state where fmi2Terminate is allowed (FMI 2.0, 4.2.4)
    assert summary["fmu_closing"] == {"faults": "terminated and freed", "aircraft": "terminated and freed",
                                      "fdi": "terminated and freed"}
    from harness.report import read_timeseries
    columns, data = read_timeseries(str(tmp_path / "out" / "timeseries.csv"))
    assert 1000 < data.shape[0] < 2001 and data[-1, 0] == pytest.approx(summary["simulated_time_s"])
    for name in ("flight.png", "residuals.png"):
        assert os.path.getsize(tmp_path / "out" / name) > 0


def _nominal_master(fmu_dir):
    """The nominal closed loop's Master, its wiring and its extracted FMUs (as harness run sets them up)."""
    from harness.master import Master
    from harness.run import extract_once, reference_function, trim_scenario
    from harness.scenario import load_scenario
    from harness.ssp import scenario_wiring
    from harness.wiring import check_wiring
    scenario = load_scenario(os.path.join(REPO, "harness", "scenarios", "nominal.toml"))
    wiring, mds = scenario_wiring(scenario, fmu_dir)
    trim_outputs = trim_scenario(scenario)[4]
    unzip = {inst: extract_once(wiring.fmus[inst]) for inst in wiring.fmus}
    master = Master(wiring, check_wiring(wiring, mds), mds, scenario.step_size, 100, 0.0,
                    reference_function(scenario, trim_outputs))
    return master, wiring, unzip


def test_after_fmi2fatal_no_call_reaches_that_fmu_and_the_others_are_terminated(fmu_dir):
    """A filter bank given a NaN threshold fails fmi2ExitInitializationMode with fmi2Fatal: the master
    sends it nothing more (the slave logs any call that reaches it after fmi2Fatal: none is logged)
    and terminates and frees the three others."""
    from harness.wiring import Port
    master, wiring, unzip = _nominal_master(fmu_dir)
    wiring.parameters[Port("fdi", "threshold.thrust")] = float("nan")
    result = master.run(unzip)
    assert result.status == "failed"
    assert result.failure.startswith("fdi: fmi2ExitInitializationMode at t = 0 s failed: ")
    assert "threshold.thrust: nan is not a finite number" in result.failure
    assert result.closing == {"aircraft": "terminated and freed", "faults": "terminated and freed",
                              "controller": "terminated and freed", "fdi": "no call after fmi2Fatal"}
    assert not any("after fmi2Fatal" in m for _, _, m in result.messages)


def test_the_after_fatal_detector_sees_a_forbidden_call(fmu_dir):
    """The check above can fail: a host that calls fmi2Terminate after the fatal set-up is logged."""
    from fmpy.fmi1 import FMICallException
    from fmus.components import spec_by_key
    f = SingleFmu(os.path.join(fmu_dir, spec_by_key("fdi_filter_bank").model_identifier + ".fmu"), name="doomed")
    f.set(**{"threshold.thrust": float("nan")})
    f.fmu.setupExperiment(startTime=0.0)
    f.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as err:
        f.fmu.exitInitializationMode()
    assert err.value.status == 4
    assert any(s == 3 and "threshold.thrust: nan is not a finite number" in m for s, m in f.messages)
    f.fmu.terminate()                          # forbidden after fmi2Fatal: the slave notes it
    assert any("fmi2Terminate called after fmi2Fatal" in m for s, m in f.messages)


def test_twenty_cli_runs_of_the_diverging_scenario_exit_1_never_a_signal(fmu_dir, tmp_path):
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING)
    codes, lines = [], []
    for batch in range(10):                   # two at a time (the machine has two cores)
        procs = [_cli("run", str(path), "-o", str(tmp_path / f"out{batch}_{j}"), "--fmus", fmu_dir, "-q")
                 for j in range(2)]
        for p in procs:
            out, err = p.communicate(timeout=300)
            codes.append(p.returncode)
            lines.append(err.strip().splitlines())
    assert codes == [1] * 20, codes
    for err_lines in lines:
        assert len(err_lines) == 1 and "aircraft: fmi2DoStep at t = 13.03 s failed" in err_lines[0], err_lines
        assert "outside the ISA model range" in err_lines[0]
    for batch in range(10):
        for j in range(2):
            summary = json.load(open(tmp_path / f"out{batch}_{j}" / "summary.json"))
            assert summary["status"] == "failed"
            assert sorted(summary["files"]) == ["flight.png", "residuals.png", "summary.json", "timeseries.csv"]


def test_sigint_writes_partial_results_with_status_interrupted_and_exits_130(fmu_dir, tmp_path):
    text = open(os.path.join(REPO, "harness", "scenarios", "nominal.toml")).read()
    path = tmp_path / "long.toml"
    path.write_text(text.replace("stop_time = 120.0", "stop_time = 1200.0"))
    out = tmp_path / "out"
    log = tmp_path / "stderr.txt"
    with open(log, "w") as err_file:
        p = subprocess.Popen([sys.executable, "-m", "harness", "run", str(path), "-o", str(out), "--fmus", fmu_dir],
                             stdout=subprocess.DEVNULL, stderr=err_file, env=_env(), cwd=REPO)
        t0 = time.time()
        while "co-simulating" not in log.read_text() and time.time() - t0 < 120 and p.poll() is None:
            time.sleep(0.05)
        time.sleep(0.5)                         # inside the stepping loop
        p.send_signal(signal.SIGINT)
        p.wait(timeout=120)
    err = log.read_text()
    assert p.returncode == 130, (p.returncode, err[-500:])
    last = err.strip().splitlines()[-1]
    assert last.startswith("python -m harness run: interrupted (SIGINT) at t = ")
    summary = json.load(open(out / "summary.json"))
    assert summary["status"] == "interrupted" and summary["failure"].startswith("interrupted (SIGINT)")
    assert set(summary["fmu_closing"].values()) == {"terminated and freed"}
    from harness.report import read_timeseries
    _, data = read_timeseries(str(out / "timeseries.csv"))
    assert 1 < data.shape[0] < 120001 and np.all(np.isfinite(data))
    assert os.path.isfile(out / "flight.png") and os.path.isfile(out / "residuals.png")


def test_a_run_into_a_used_folder_leaves_no_old_result_beside_the_new(fmu_dir, tmp_path):
    """A completed run, then a failing one into the same folder: every result file is the new run's;
    a file of the user's stays."""
    from harness.run import RunFailed, run_scenario
    from harness.scenario import load_scenario, parse_scenario
    import tomllib
    out = tmp_path / "out"
    raw = tomllib.loads(open(os.path.join(REPO, "harness", "scenarios", "nominal.toml")).read())
    raw["stop_time"] = 2.0
    raw.pop("command")
    run_scenario(parse_scenario(raw, "first"), str(out), fmu_dir=fmu_dir, progress=False)
    (out / "notes.txt").write_text("mine")
    (out / "extra.png").write_text("an earlier run's plot")
    old = json.load(open(out / "summary.json"))
    old["files"].append("extra.png")
    json.dump(old, open(out / "summary.json", "w"))
    path = tmp_path / "diverging.toml"
    path.write_text(DIVERGING.replace("controller = \"open_loop\"", "controller = \"open_loop\"\n"
                                      "description = \"second\""))
    t_before = time.time()
    with pytest.raises(RunFailed):
        run_scenario(load_scenario(str(path)), str(out), fmu_dir=fmu_dir, progress=False)
    summary = json.load(open(out / "summary.json"))
    assert summary["scenario"] == "diverging" and summary["status"] == "failed"
    assert sorted(os.listdir(out)) == ["flight.png", "notes.txt", "residuals.png", "summary.json", "timeseries.csv"]
    for name in summary["files"]:
        assert os.path.getmtime(out / name) >= t_before - 1.0
