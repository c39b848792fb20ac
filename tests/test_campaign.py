"""Turbulence and sensors in the FMU loop, and campaigns on a real local Dask cluster (small and short)."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from fmu_test_support import REPO, built_fmus
from harness.campaign_file import CampaignError, parse_campaign
from harness.scenario import parse_scenario

BASE = {"name": "t", "aircraft": "faser", "stop_time": 4.0, "step_size": 0.01,
        "trim": {"speed": 25.0, "altitude": 100.0}, "seed": 11,
        "fault": [{"channel": "elevator", "kind": "loss_of_effectiveness", "start": 2.0, "magnitude": 0.5}],
        "wind": {"turbulence": "moderate", "north": 2.0}, "sensors": {"noise": 1.0, "h": {"quantum": 0.1, "period": 0.1}}}


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


def _run(raw, fmu_dir):
    from harness.run import run_scenario
    s = run_scenario(parse_scenario(raw), None, fmu_dir=fmu_dir, progress=False, log=None, write_files=False,
                     keep_result=True)
    return s, s.pop("result")


def test_same_seed_bit_identical_runs_other_seed_differs(fmu_dir):
    s1, r1 = _run(BASE, fmu_dir)
    s2, r2 = _run(BASE, fmu_dir)
    _, r3 = _run(dict(BASE, seed=12), fmu_dir)
    assert s1["status"] == "completed"
    assert r1.columns == r2.columns
    assert np.array_equal(r1.data, r2.data, equal_nan=True)
    assert not np.allclose(r1.data[:, r1.columns.index("V")], r3.data[:, r3.columns.index("V")])
    # the turbulence reaches the aircraft, the noise the measurements, the quantised, 10 Hz altimeter holds
    wind_w = r1.column("wind.w")
    assert np.std(wind_w) > 0.05
    assert np.all(r1.column("wind.north") == 2.0)
    noise = r1.column("measured.q") - r1.column("q")
    assert 0.5e-3 < np.std(noise) < 2e-3                     # nominal 1e-3 rad/s
    h = r1.column("measured.h")
    assert np.allclose(h / 0.1, np.round(h / 0.1), atol=1e-9)
    steps = np.flatnonzero(np.diff(h) != 0) + 1
    assert np.all(np.isclose((r1.time[steps] / 0.1) % 1.0, 0.0, atol=1e-6) |
                  np.isclose((r1.time[steps] / 0.1) % 1.0, 1.0, atol=1e-6))


def test_aircraft_fmu_with_wind_equals_the_plant_stepped_directly(fmu_dir):
    """The wind logged by the master, fed to AircraftPlant.step_rk4, gives the logged airspeed to the bit."""
    from harness.run import trim_scenario
    from models.plant import COMMAND_NAMES, STATE_NAMES
    from models.rigid_body import WIND_NAMES
    raw = dict(BASE, sensors=None)
    raw.pop("sensors")
    raw["controller"] = "open_loop"
    scenario = parse_scenario(raw)
    _, r = _run(raw, fmu_dir)
    plant, _, initial, hold, _ = trim_scenario(scenario)
    x = [initial[n] for n in STATE_NAMES]
    u = [hold[n] for n in COMMAND_NAMES]
    from models.faults import ChannelFaults
    for k in range(len(r.time) - 1):
        wind = [float(r.column(f"wind.{n}")[k]) for n in WIND_NAMES]
        assert x[0] == r.column("V")[k] and x[1] == r.column("alpha")[k]
        eff = [1.0] * 7
        if r.time[k] >= 2.0:
            eff[1] = 0.5
        x = plant.step_rk4_values(x, u, ChannelFaults(effectiveness=eff).held(), 0.01, 1, wind)


def test_scenario_wind_and_sensor_keys_are_checked():
    from harness.scenario import ScenarioError
    for edit, key in ((lambda r: r["wind"].update(turbulence="gale"), "wind.turbulence"),
                      (lambda r: r["wind"].update(speed=3), "wind.speed"),
                      (lambda r: r["sensors"].update(zz={}), "sensors.zz"),
                      (lambda r: r["sensors"].update(q={"noise": -1.0}), "sensors.q.noise"),
                      (lambda r: r.update(seed=-1), "seed")):
        raw = json.loads(json.dumps(BASE))
        edit(raw)
        with pytest.raises(ScenarioError, match=f"^{key}"):
            parse_scenario(raw)


CAMPAIGN = {
    "name": "tiny", "aircraft": "faser", "runs": 3, "base_seed": 7, "stop_time": 3.0, "step_size": 0.01,
    "fdi": {"thresholds": {"elevator": 2e-3, "thrust": 10.0}, "roc_points": 12, "grace": 1.0},
    "sample": {"fault_channel": {"choices": ["elevator", "thrust", "none"]},
               "fault_kind": {"choices": ["loss_of_effectiveness", "bias"]},
               "onset": {"uniform": [1.0, 2.0]}, "speed": {"uniform": [23.0, 27.0]},
               "turbulence": {"choices": ["none", "light"]}, "noise": {"uniform": [0.5, 1.0]},
               "magnitude": {"loss_of_effectiveness": {"uniform": [0.3, 0.8]},
                             "bias": {"elevator": {"uniform": [0.01, 0.02]}, "thrust": {"uniform": [1.0, 2.0]}}}},
}


def _write_campaign(path, raw):
    def toml_value(v):
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
        if isinstance(v, list):
            return "[" + ", ".join(toml_value(x) for x in v) + "]"
        return json.dumps(v)
    lines = [f"{k} = {toml_value(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    for k, v in raw.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_campaign_file_errors_name_the_key():
    for edit, key in ((lambda r: r.update(runs=0), "runs"),
                      (lambda r: r["sample"].update(fault_channel={"choices": ["aileron"]}), "sample.fault_channel"),
                      (lambda r: r["sample"].update(speed={"uniform": [30.0, 20.0]}), "sample.speed.uniform"),
                      (lambda r: r["sample"]["magnitude"].pop("bias"), "sample.magnitude.bias"),
                      (lambda r: r["sample"].update(onset={"uniform": [1.0, 5.0]}), "sample.onset"),
                      (lambda r: r.update(colour=1), "colour"),
                      (lambda r: r["fdi"].update(roc_range={"elevator": [1.0, 0.1]}), "fdi.roc_range.elevator")):
        raw = json.loads(json.dumps(CAMPAIGN))
        edit(raw)
        with pytest.raises(CampaignError, match=f"^{key}"):
            parse_campaign(raw)
    c = parse_campaign(json.loads(json.dumps(CAMPAIGN)))
    assert c.parameters(2) == c.parameters(2)                    # a run's draw depends on its id alone
    assert c.parameters(1) != c.parameters(2)
    # the seed alone (run_seed: the disjointness checks of thresholds) is the seed of the full draw, computed
    # here from numpy's SeedSequence as the docs state it (entropy [base_seed, run_id], first 32-bit word, 31 bits)
    for i in range(5):
        expected = int(np.random.SeedSequence([c.base_seed, i]).generate_state(1)[0] & 0x7FFFFFFF)
        assert c.run_seed(i) == c.parameters(i)["seed"] == expected


def test_normal_draws_are_truncated_to_the_checked_range():
    """`normal = [mean, sd]` draws within mean +- 3 sd (the range the bounds are checked over): the 4.9-sd wind
    draw of run 1398 of the example campaign (14.7 m/s, beyond the 0.5 x trim-speed bound) is drawn again
    inside it and the run's scenario is built; a first draw inside the range is numpy's normal draw itself
    (recomputed here from the run's seed sequence); the draws follow the truncated normal (scipy.stats.truncnorm,
    Kolmogorov-Smirnov)."""
    from scipy import stats
    from harness.campaign_file import load_campaign
    c = load_campaign(os.path.join(REPO, "harness", "campaigns", "example.toml"))
    mean, sd = c.sample["wind_east"].args
    n = 6000
    east = np.array([c.parameters(i)["wind_east"] for i in range(n)])
    assert np.all(np.abs(east - mean) <= 3.0 * sd)
    # untruncated, as numpy draws it: the stream of run i in SAMPLED order (wind_east is the 12th number drawn
    # when the earlier draws are one number each, as uniform, choices and a normal inside the range are)
    def first_draw(i):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([c.base_seed, i])))
        rng.random(3)                                   # fault_channel, fault_kind, onset (duration: constant)
        rng.random(4)                                   # speed, altitude (gamma: constant), turbulence, noise
        north = rng.normal(*c.sample["wind_north"].args)
        return north, rng.normal(mean, sd)
    plain = [first_draw(i) for i in range(n)]
    inside = [i for i, (nn, e) in enumerate(plain) if abs(nn) <= 3.0 * c.sample["wind_north"].args[1]
              and abs(e - mean) <= 3.0 * sd]
    assert len(inside) > 0.99 * n
    assert all(east[i] == plain[i][1] for i in inside)
    assert abs(plain[1398][1] - 14.74) < 0.01 and abs(east[1398] - mean) <= 3.0 * sd
    c.scenario(1398)                                    # within every bound: the run is built
    ks = stats.kstest(east, stats.truncnorm(-3.0, 3.0, loc=mean, scale=sd).cdf)
    assert ks.pvalue > 1e-3, ks


def _same_row(a, b, skip=()):
    """Rows equal entry by entry (NaN equal to NaN)."""
    assert set(a) == set(b)
    for k in a:
        if k in skip:
            continue
        x, y = a[k], b[k]
        if isinstance(x, list):
            assert np.array_equal(np.array(x, dtype=float), np.array(y, dtype=float), equal_nan=True), k
        elif isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), k
        else:
            assert x == y, k
    return True


def test_campaign_on_a_local_dask_cluster_resumes_and_keeps_failures(fmu_dir, tmp_path):
    """Real LocalCluster (2 workers): rows persisted, resume skips finished runs, a failed run is a row,
    a row equals the same run repeated in this process, statistics agree with the rows."""
    import pyarrow.parquet as pq
    from harness.campaign import run_campaign, run_case
    raw = json.loads(json.dumps(CAMPAIGN))
    raw["sample"]["speed"] = {"choices": [25.0, 24.0, 3.0]}     # 3 m/s: no trim (runs 2 and 3 with base_seed 7)
    path = _write_campaign(tmp_path / "tiny.toml", raw)
    out = str(tmp_path / "out")
    first = run_campaign(path, out, workers=2, runs=2, fmu_dir=fmu_dir, progress=False, log=None)
    rows1 = pq.read_table(os.path.join(out, "runs.parquet")).to_pylist()
    assert [r["run_id"] for r in rows1] == [0, 1] and first["runs"] == 2
    stats = run_campaign(path, out, workers=2, runs=5, fmu_dir=fmu_dir, progress=False, log=None)
    rows = pq.read_table(os.path.join(out, "runs.parquet")).to_pylist()
    assert [r["run_id"] for r in rows] == list(range(5))
    for a, b in zip(rows1, rows[:2]):
        assert _same_row(a, b)                          # not redone (its wall time and worker are the same)
    speeds = [r["speed_m_s"] for r in rows]
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["speed_m_s"] for r in failed] == [s for s in speeds if s == 3.0] and failed, [r["error"] for r in failed]
    assert all("trim.speed" in r["error"] for r in failed)
    assert stats["failed"] == len(failed) and stats["completed"] == 5 - len(failed)
    ok = [r for r in rows if r["status"] == "completed"]
    assert ok, "every sampled run failed: change base_seed"
    # the worker's row equals the same run in this process (same seeds -> bit-identical simulation)
    campaign_meta = json.load(open(os.path.join(out, "campaign.json")))
    again = run_case(campaign_meta["campaign"], ok[0]["run_id"], fmu_dir, campaign_meta["threshold_grid"])
    assert _same_row(again, ok[0], skip=("wall_time_s", "worker", "stepping_s", "stepping_cpu_s", "cpu_time_s"))
    # statistics recomputed independently from the rows
    hours = sum(r["simulated_s"] for r in ok) / 3600.0
    assert stats["flight_hours"] == pytest.approx(hours)
    assert stats["false_alarms"]["count"] == sum(r["false_alarms"] for r in ok)
    for ch, e in stats["roc"].items():
        grid = np.array(e["thresholds"])
        rate = np.sum([r[f"false_alarms.{ch}"] for r in ok], axis=0) / (sum(r[f"nominal_s.{ch}"] for r in ok) / 3600)
        assert np.allclose(e["false_alarms_per_hour"], rate)
        # false alarms at a grid threshold happen in a run iff its non-excused max exceeds it
        for r in ok:
            assert [c > 0 for c in r[f"false_alarms.{ch}"]] == [r[f"nominal_max.{ch}"] > g for g in grid]
    for p in stats["per_fault"]:
        rs = [r for r in ok if (r["fault_channel"], r["fault_kind"]) == (p["channel"], p["kind"])]
        assert p["runs"] == len(rs) and p["detected"] == sum(r["detected"] for r in rs)
    assert sum(map(sum, stats["confusion"]["counts"])) == len(ok)
    for f in ("statistics.json", "roc.png", "confusion.png", "detection.png", "delays.png"):
        assert os.path.isfile(os.path.join(out, f))
    # another campaign into the same folder is refused
    raw["base_seed"] = 8
    with pytest.raises(CampaignError, match="^-o"):
        run_campaign(_write_campaign(tmp_path / "other.toml", raw), out, workers=1, runs=1, fmu_dir=fmu_dir,
                     progress=False, log=None)


def test_campaign_cli_bad_option_exits_2_with_one_line(tmp_path):
    path = _write_campaign(tmp_path / "c.toml", dict(CAMPAIGN, runs=0))
    env = dict(os.environ, PYTHONPATH=REPO)
    p = subprocess.run([sys.executable, "-m", "harness", "campaign", path, "-o", str(tmp_path / "o")],
                       capture_output=True, text=True, env=env, cwd=REPO)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "runs" in p.stderr
    p = subprocess.run([sys.executable, "-m", "harness", "campaign", path, "-o", str(tmp_path / "o"),
                        "--workers", "0"], capture_output=True, text=True, env=env, cwd=REPO)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--workers" in p.stderr
