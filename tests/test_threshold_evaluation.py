"""The evaluation of designed thresholds: statistics per turbulence level, the detectability bound, the
thresholds profiles scenarios name.

Truth: hand counts of a small runs table and the Poisson interval's definition; the bound against the closed
form of the instantaneous test on white Gaussian noise; the residual's fault gain from a fault-only run of
the real FMUs (a bias is read one to one); the refusals as a user meets them.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from fmu_test_support import REPO, built_native_fmus


# ---------------------------------------------------------------- per turbulence level (campaign_stats)
def _row(run_id, channel, kind, level, detected, false_alarms, seconds=60.0, delay=1.0):
    return {"run_id": run_id, "status": "completed", "fault_channel": channel, "fault_kind": kind,
            "turbulence": level, "detected": None if channel == "none" else detected,
            "isolated": None if channel == "none" else detected,
            "detection_delay_s": delay if detected else None, "false_alarms": false_alarms,
            "identified": channel if detected else "none", "simulated_s": seconds, "onset_s": 20.0,
            "false_alarms.elevator": [0, 0], "nominal_s.elevator": seconds, "window_max.elevator": None,
            "first_alarm_s.elevator": [math.nan, math.nan]}


def test_statistics_per_turbulence_level_are_the_hand_counts():
    from harness.campaign import rows_reader
    from harness.campaign_stats import compute_statistics, poisson_rate_interval
    rows = [_row(0, "elevator", "bias", "none", True, 0, delay=0.5), _row(1, "elevator", "bias", "none", False, 0),
            _row(2, "elevator", "bias", "moderate", True, 1, delay=3.0), _row(3, "none", None, "moderate", False, 2),
            _row(4, "none", None, "none", False, 0, seconds=3600.0)]
    meta = {"name": "t", "thresholds": {"elevator": 0.1}, "threshold_grid": {"elevator": [0.1, 1.0]},
            "target_false_alarms_per_hour": 1.0}
    stats = compute_statistics(rows_reader(rows, meta), meta)
    per = {(p["channel"], p["kind"], p["turbulence"]): p for p in stats["per_fault_turbulence"]}
    assert set(per) == {("elevator", "bias", "none"), ("elevator", "bias", "moderate")}
    assert per[("elevator", "bias", "none")]["runs"] == 2 and per[("elevator", "bias", "none")]["detection_probability"] == 0.5
    assert per[("elevator", "bias", "none")]["delay"]["median_s"] == 0.5
    assert per[("elevator", "bias", "moderate")]["delay"]["median_s"] == 3.0
    levels = stats["false_alarms_by_turbulence"]
    assert levels["moderate"]["count"] == 3 and levels["moderate"]["flight_hours"] == pytest.approx(120 / 3600)
    assert levels["none"]["count"] == 0 and levels["none"]["flight_hours"] == pytest.approx((120 + 3600) / 3600)
    assert levels["moderate"]["interval_95_per_flight_hour"] == list(poisson_rate_interval(3, 120 / 3600))
    assert levels["none"]["upper_bound_95_per_flight_hour"] == pytest.approx(-math.log(0.05) / (3720 / 3600))
    assert stats["false_alarms"]["count"] == 3


# ---------------------------------------------------------------- the detectability bound
def _noise_runs(sigma, n_runs, stop=80.0, step=0.01, u=None, seed=1):
    rng = np.random.default_rng(seed)
    t = step * np.arange(int(round(stop / step)) + 1)
    return [{"time": t, "step": step, "faults": [], "turbulence": "none", "residuals": {"c": rng.normal(0, sigma, t.size)},
             "actuators": {} if u is None else {"c": np.full(t.size, u)}} for _ in range(n_runs)]


def test_bias_bound_of_the_instantaneous_test_is_the_closed_form():
    """Window 0 on white Gaussian noise: P(detect within N samples) = 1 - (Phi((tau-b)/s) - Phi((-tau-b)/s))^N;
    the bound solves it for 0.8; the loss bound is the bias bound over the constant deflection u."""
    from scipy.optimize import brentq
    from scipy.stats import norm
    from harness.detectability import detectability_bound
    sigma, tau, horizon, u = 1.0, 4.0, 0.5, 20.0
    runs = _noise_runs(sigma, 40, u=u)
    bound = detectability_bound(runs, {"c": {"threshold": tau, "window": 0.0}}, horizon=horizon)["c"]
    n = 50                                            # samples in [t0, t0 + 0.5 s) at 0.01 s
    p = lambda b: 1 - (norm.cdf((tau - b) / sigma) - norm.cdf((-tau - b) / sigma)) ** n
    exact = brentq(lambda b: p(b) - 0.8, 0.0, tau)
    assert bound["onsets"] == 40 * 6                   # onsets 20, 30, ..., 60 s (80 s runs, 20 s horizon)
    assert bound["overall"]["bias"] == pytest.approx(exact, abs=0.08)    # 240 Monte Carlo pairs
    exact_loss = brentq(lambda k: 1 - (norm.cdf((tau + k * u) / sigma) - norm.cdf((-tau + k * u) / sigma)) ** n - 0.9,
                        0.0, 1.0)
    assert bound["overall"]["loss_of_effectiveness"] == pytest.approx(exact_loss, abs=0.08 / u)
    # the level's own threshold: the largest |n| of the runs, so a bias just above it minus the noise
    own = bound["by_turbulence"]["none"]["own_threshold"]
    assert own == pytest.approx(max(np.abs(r["residuals"]["c"]).max() for r in runs), rel=1e-12)


def test_bias_bound_is_the_threshold_for_a_noise_free_residual_and_the_window_delays_it():
    """n = 0: the rms of a step b from the onset is b sqrt(1 - exp(-(t - t0)/T)) (closed form), so with a
    horizon H the bound is tau / sqrt(1 - exp(-H'/T)), H' the last sample's time in the horizon."""
    from harness.detectability import detectability_bound
    runs = _noise_runs(0.0, 2)
    tau, T, H = 0.02, 2.0, 1.0
    got = detectability_bound(runs, {"c": {"threshold": tau, "window": T}}, horizon=H)["c"]["overall"]["bias"]
    a = -math.expm1(-0.01 / T)
    k = 100                                            # samples t0 .. t0 + 0.99 s: 100 terms of the recursion
    assert got == pytest.approx(tau / math.sqrt(1 - (1 - a) ** k), rel=2e-3)


def test_a_bias_is_read_one_to_one_by_its_residual(tmp_path):
    """The independent check of the bound's premise: a fault-only run (calm air, no sensors) with an
    elevator bias of 0.01 rad and a thrust bias of 2 N, against the same run without the fault."""
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    base = {"name": "gain", "aircraft": "faser", "stop_time": 30.0, "step_size": 0.01, "controller": "hinf",
            "trim": {"speed": 25.0, "altitude": 100.0}, "fdi": {"thresholds": {"elevator": 10.0, "thrust": 1e4}}}
    fmus = built_native_fmus(2)
    results = {}
    for name, faults in (("nominal", []), ("bias", [
            {"channel": "elevator", "kind": "bias", "start": 10.0, "magnitude": 0.01},
            {"channel": "thrust", "kind": "bias", "start": 10.0, "magnitude": 2.0}])):
        raw = dict(base, fault=faults)
        s = run_scenario(parse_scenario(raw), str(tmp_path / name), fmu_dir=fmus, progress=False, log=None,
                         write_files=False, keep_result=True)
        results[name] = s["result"]
    t = np.asarray(results["bias"].time)
    late = t >= 20.0                                   # after the filter's transient (decay rate 1 /s)
    for ch, b in (("elevator", 0.01), ("thrust", 2.0)):
        diff = np.asarray(results["bias"].column(f"residual.{ch}")) - np.asarray(results["nominal"].column(f"residual.{ch}"))
        assert np.allclose(diff[late], b, rtol=0.02), (ch, diff[late].min(), diff[late].max())


def test_the_full_banks_group_residual_reads_its_first_channel_one_to_one(tmp_path):
    """The bound's premise for the full bank's names: a fault-only run (calm air, no sensors, the shipped
    air-data bank) with a right-aileron bias of 0.01 rad and a thrust bias of 2 N, against the same run without
    the fault, gives 0.01 rad in ``right_aileron+left_aileron`` and 2 N in ``thrust`` (the group's unit gain is on
    its first channel); the design runs take that channel's actual deflection as the group's actuator (the
    loss-of-effectiveness bound), the thrust as the thrust residual's."""
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    from harness.thresholds import residual_actuators
    base = {"name": "gain", "aircraft": "faser", "stop_time": 30.0, "step_size": 0.01, "controller": "hinf",
            "lateral_controller": True, "trim": {"speed": 25.0, "altitude": 100.0}, "fdi": {"bank": "full"}}
    fmus = built_native_fmus(2)
    results = {}
    for name, faults in (("nominal", []), ("bias", [
            {"channel": "right_aileron", "kind": "bias", "start": 10.0, "magnitude": 0.01},
            {"channel": "thrust", "kind": "bias", "start": 10.0, "magnitude": 2.0}])):
        raw = dict(base, fault=faults)
        s = run_scenario(parse_scenario(raw), str(tmp_path / name), fmu_dir=fmus, progress=False, log=None,
                         write_files=False, keep_result=True)
        results[name] = s["result"]
    res = results["bias"]
    t = np.asarray(res.time)
    late = t >= 20.0
    for ch, b in (("right_aileron+left_aileron", 0.01), ("thrust", 2.0)):
        diff = np.asarray(res.column(f"residual.{ch}")) - np.asarray(results["nominal"].column(f"residual.{ch}"))
        assert np.allclose(diff[late], b, rtol=0.02), (ch, diff[late].min(), diff[late].max())
    act = residual_actuators(res.columns, res.column)
    assert set(act) == {"elevator", "thrust", "right_aileron+left_aileron", "right_flap+left_flap", "rudder"}
    for name, column in (("right_aileron+left_aileron", "delta_right_aileron"), ("right_flap+left_flap", "delta_right_flap"),
                         ("thrust", "thrust"), ("elevator", "delta_elevator")):
        assert np.array_equal(act[name], np.asarray(res.column(column), dtype=float)), name


# ---------------------------------------------------------------- thresholds profiles in scenarios
def _doc(**change):
    doc = {"format": "fdi-alarm-thresholds", "version": 1, "aircraft": "faser", "bank": "longitudinal",
           "channels": {"elevator": {"threshold": 0.02, "window": 1.0}, "thrust": {"threshold": 3.0, "window": 0.5}},
           "provenance": {"campaign": "test"}}
    doc.update(change)
    return doc


def test_a_scenario_flies_the_thresholds_file_it_names(tmp_path):
    from harness.scenario import parse_scenario
    path = tmp_path / "t.json"
    path.write_text(json.dumps(_doc()))
    raw = {"name": "p", "aircraft": "faser", "stop_time": 1.0, "step_size": 0.01, "trim": {"speed": 25.0, "altitude": 100.0}, "fdi": {"thresholds": str(path), "windows": {"thrust": 2.0}}}
    s = parse_scenario(raw)
    assert s.thresholds == {"elevator": 0.02, "thrust": 3.0}
    assert s.windows == {"elevator": 1.0, "thrust": 2.0}           # the scenario's own window table wins
    assert s.thresholds_file == str(path)


@pytest.mark.parametrize("value,text", [
    ("NAN", "fdi.thresholds: bad.json: channels.elevator.threshold: must be positive and finite, got nan"),
    (-1.0, "fdi.thresholds: bad.json: channels.elevator.threshold: must be positive and finite, got -1.0"),
    ("aircraft", "fdi.thresholds: bad.json: aircraft: built for b747, not faser"),
    ("profile", "fdi.thresholds: no thresholds profile 'windy' for the longitudinal bank of faser"),
])
def test_a_bad_thresholds_profile_is_one_line_exit_2(value, text, tmp_path):
    bad = tmp_path / "bad.json"
    if value == "aircraft":
        doc = _doc(aircraft="b747")
    else:
        doc = _doc()
        doc["channels"]["elevator"]["threshold"] = value
    bad.write_text(json.dumps(doc).replace('"NAN"', "NaN"))
    scen = tmp_path / "s.toml"
    scen.write_text(f'name = "s"\naircraft = "faser"\nstop_time = 1.0\nstep_size = 0.01\n'
                    f'[trim]\nspeed = 25.0\naltitude = 100.0\n[fdi]\nthresholds = '
                    f'"{"windy" if value == "profile" else bad}"\n')
    proc = subprocess.run([sys.executable, "-m", "harness", "run", str(scen), "-o", str(tmp_path / "out"),
                           "--fmus", str(tmp_path / "none")], cwd=str(tmp_path),
                          env=dict(os.environ, PYTHONPATH=REPO), capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], proc.stderr


@pytest.mark.parametrize("profile, campaign, text", [
    ("fmus/thresholds/calm/b747_longitudinal.json", "thresholds_b747_calm_design.toml",
     "--evaluation: base_seed 74901 is the design campaign's"),
    ("fmus/thresholds/calm/faser_longitudinal.json", "heldout_b747_paper_manoeuvre.toml",
     "--evaluate-only: faser_longitudinal.json: aircraft: built for faser, not b747"),
    (None, "heldout_b747_paper_manoeuvre.toml", "--evaluate-only: give the thresholds file and --evaluation"),
])
def test_evaluate_only_refuses_the_design_seeds_and_another_aircraft(profile, campaign, text, tmp_path):
    """Checked before anything is built or run: one line, exit 2."""
    args = ["--evaluate-only", os.path.join(REPO, profile)] if profile else \
        [os.path.join(REPO, "harness", "campaigns", campaign), "--evaluate-only", os.path.join(REPO, CALM_B747)]
    proc = subprocess.run([sys.executable, "-m", "harness", "thresholds", *args, "--evaluation",
                           os.path.join(REPO, "harness", "campaigns", campaign), "--work", str(tmp_path / "w")],
                          cwd=str(tmp_path), env=dict(os.environ, PYTHONPATH=REPO), capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], proc.stderr
    assert not (tmp_path / "w").exists()


CALM_B747 = os.path.join("fmus", "thresholds", "calm", "b747_longitudinal.json")


def test_a_thresholds_file_missing_a_residual_of_the_fmu_is_refused_naming_it(tmp_path):
    from harness.run import run_scenario
    from harness.scenario import ScenarioError, parse_scenario
    path = tmp_path / "part.json"
    doc = _doc()
    del doc["channels"]["thrust"]
    path.write_text(json.dumps(doc))
    s = parse_scenario({"name": "p", "aircraft": "faser", "stop_time": 0.1, "step_size": 0.01, "trim": {"speed": 25.0, "altitude": 100.0},
                        "fdi": {"thresholds": str(path)}})
    with pytest.raises(ScenarioError, match=r"^fdi.thresholds: part.json: channels.thrust: missing$"):
        run_scenario(s, str(tmp_path / "o"), fmu_dir=built_native_fmus(2), progress=False, log=None, write_files=False)


def test_a_full_bank_campaign_reads_the_full_banks_residuals():
    from harness.campaign import campaign_residuals
    from harness.campaign_file import load_campaign
    folder = built_native_fmus(2)
    assert set(campaign_residuals(folder)) == {"elevator", "thrust"}
    assert {"elevator", "thrust", "rudder", "right_aileron+left_aileron"} <= set(campaign_residuals(folder, "full"))
    design = load_campaign(os.path.join(REPO, "harness", "campaigns", "thresholds_faser_full_design.toml"))
    assert design.scenario(0)[0].fdi_bank == "full"


def test_the_evaluation_builds_the_fmus_its_campaign_runs():
    """scenario_fmu_keys (what --evaluate-only builds) is what locate_fmus finds for the runs in a folder of
    every FMU, for the longitudinal and the full bank's campaigns."""
    from harness.campaign_file import load_campaign
    from harness.run import SPEC_KEY, locate_fmus, scenario_fmu_keys
    folder = built_native_fmus(2)
    for name in ("thresholds_faser_calm_evaluation.toml", "heldout_faser_paper_manoeuvre.toml",
                 "thresholds_faser_full_evaluation.toml"):
        campaign = load_campaign(os.path.join(REPO, "harness", "campaigns", name))
        for i in range(3):
            scenario = campaign.scenario(i)[0]
            found = locate_fmus(scenario, folder, build_missing=False, log=None)
            assert sorted(scenario_fmu_keys(scenario)) == sorted(SPEC_KEY[k] for k in found), (name, i)


def test_every_profile_design_campaign_has_its_own_seeds():
    """The seeds of each design campaign differ from every evaluation campaign's (and the other designs')."""
    from harness.campaign_file import load_campaign
    from harness.thresholds import check_disjoint, fault_free_hours, hours_needed
    folder = os.path.join(REPO, "harness", "campaigns")
    files = sorted(f for f in os.listdir(folder) if f.startswith(("thresholds_", "heldout_")))
    campaigns = {f: load_campaign(os.path.join(folder, f)) for f in files}
    assert len(files) >= 8
    for a in files:
        if "_design" in a:
            assert fault_free_hours(campaigns[a]) >= hours_needed(1.0), a
        for b in files:
            if a < b:
                check_disjoint(campaigns[a], campaigns[b])


def test_fmus_build_ships_the_air_data_full_bank_with_its_designed_thresholds(tmp_path):
    """What ``python -m fmus build`` makes by default for FASER's full bank (the command, a fresh folder): the bank
    of the air-data design step (the FMU takes air.V, air.alpha, air.beta; the artifact has the air_data block
    and the light-turbulence weight) with the committed all-weather thresholds file as its defaults; the file is
    what the design command wrote for the committed design campaign (its sha256 and seeds, the fault-free hours
    recomputed from the campaign, the Poisson bound -ln(0.05) / H <= 1 per hour), its seeds disjoint from the
    held-out evaluation's, and each channel's value the candidate table's at its window."""
    import hashlib
    from fmpy import read_model_description
    from design.fdi.alarm import load_thresholds
    from fmu_test_support import design_artifacts
    from harness.campaign_file import load_campaign
    from harness.thresholds import check_disjoint, fault_free_hours, run_seeds
    art = design_artifacts()
    out = tmp_path / "fmus"
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "--backend", "native", "--platforms", "host",
                           "--only", "fdi_full_bank", "--artifacts", art, "-o", str(out)],
                          capture_output=True, text=True, cwd=REPO, env=dict(os.environ, PYTHONPATH=REPO))
    assert proc.returncode == 0, proc.stderr
    bank = json.load(open(os.path.join(art, "fdi_full_bank.json")))
    assert bank["air_data"]["inputs"] == ["air.V", "air.alpha", "air.beta"] and bank["wind_weight"]["level"] == "light"
    md = read_model_description(str(out / "FdiFullBankFmu.fmu"))
    var = {v.name: v for v in md.modelVariables}
    assert all(var[n].causality == "input" for n in ("air.V", "air.alpha", "air.beta"))
    path = os.path.join(REPO, "fmus", "thresholds", "faser_full.json")
    names = [g["name"] for g in bank["groups"]]
    doc = load_thresholds(path, aircraft="faser", bank="full", channels=names)
    for c, e in doc["channels"].items():
        assert float(var[f"threshold.{c}"].start) == pytest.approx(e["threshold"], rel=1e-12), c
        assert float(var[f"window.{c}"].start) == pytest.approx(e["window"], abs=1e-12), c
        row = [r for r in doc["provenance"]["candidates"][c] if r["window_s"] == e["window"]]
        assert len(row) == 1 and row[0]["threshold"] == e["threshold"], c
    manifest = json.load(open(out / "build_manifest.json"))
    shipped = manifest["fmus"]["fdi_full_bank"]["alarm_thresholds"]
    assert shipped["sha256"] == hashlib.sha256(open(path, "rb").read()).hexdigest()
    prov = doc["provenance"]
    campaign_path = os.path.join(REPO, prov["campaign"])
    assert prov["campaign_sha256"] == hashlib.sha256(open(campaign_path, "rb").read()).hexdigest()
    design = load_campaign(campaign_path)
    assert prov["seeds"] == run_seeds(design) and prov["base_seed"] == design.base_seed
    assert prov["fault_free_hours"] == pytest.approx(fault_free_hours(design), rel=1e-12)
    assert prov["upper_bound_per_hour"] == pytest.approx(-math.log(0.05) / prov["fault_free_hours"], rel=1e-9)
    assert prov["upper_bound_per_hour"] <= 1.0 and prov["design_false_alarms"] == 0
    check_disjoint(design, load_campaign(os.path.join(REPO, prov["evaluation"]["campaign"])))
