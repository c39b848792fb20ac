"""The per-residual share of the tail rule's design rate (``[fdi] design_rate_shares``) and the reuse of saved
design runs (``python -m harness thresholds --design-runs``).

Truth: the tail rule's own closed form (:func:`harness.thresholds.tail_threshold` at the residual's part of the
rate, computed here from the shares by hand), the sum of the parts, and the campaign's sampled parameters.
"""
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from harness.campaign_file import CampaignError, parse_campaign
from harness.thresholds import check_design_runs, choose, residual_rates, rising_steps, tail_threshold

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEP = 0.01
RUN_S = 60.0
CHANNELS = ["elevator", "right_aileron+left_aileron", "rudder"]


def _raw(**fdi):
    return {"name": "x", "aircraft": "faser", "runs": 2, "base_seed": 1, "stop_time": 10.0, "step_size": 0.01,
            "fdi": dict({"threshold_rule": "tail", "design_false_alarms_per_hour": 0.1}, **fdi)}


@pytest.mark.parametrize("shares, text", [
    ({"rudder": 0.0}, "fdi.design_rate_shares.rudder: must be a number > 0, got 0.0"),
    ({"rudder": float("nan")}, "fdi.design_rate_shares.rudder: must be a number > 0"),
    ({"rudder": -1.0}, "fdi.design_rate_shares.rudder: must be a number > 0"),
    ({"rudder": True}, "fdi.design_rate_shares.rudder: must be a number > 0"),
    ({"rudder": "2"}, "fdi.design_rate_shares.rudder: must be a number > 0"),
    ({"rudr": 2.0}, "fdi.design_rate_shares.rudr: not a residual"),
    ({"right_aileron+left_wing": 2.0}, "fdi.design_rate_shares.right_aileron+left_wing: not a residual"),
    ({}, "fdi.design_rate_shares: must be a table"),
    (3.0, "fdi.design_rate_shares: must be a table"),
])
def test_bad_shares_are_refused_naming_the_key(shares, text):
    with pytest.raises(CampaignError, match=text.replace("+", r"\+").replace("(", r"\(")):
        parse_campaign(_raw(design_rate_shares=shares))


def test_shares_need_the_tail_rule():
    with pytest.raises(CampaignError, match='fdi.design_rate_shares: only with threshold_rule = "tail"'):
        parse_campaign(_raw(threshold_rule="max", design_rate_shares={"rudder": 2.0}))


def test_good_shares_parse():
    parse_campaign(_raw(design_rate_shares={"rudder": 2.0, "right_aileron+left_aileron": 0.5}))


def test_a_bad_share_exits_2_with_one_line(tmp_path):
    """The command line: one line on stderr naming the key, exit 2, nothing built or run."""
    path = tmp_path / "c.toml"
    path.write_text('name = "x"\naircraft = "faser"\nruns = 2\nbase_seed = 1\nstop_time = 10.0\nstep_size = 0.01\n'
                    '[fdi]\nthreshold_rule = "tail"\ndesign_rate_shares = {rudder = -2.0}\n')
    proc = subprocess.run([sys.executable, "-m", "harness", "thresholds", str(path), "-o", str(tmp_path / "t.json"),
                           "--work", str(tmp_path / "w")], cwd=str(tmp_path), env=dict(os.environ, PYTHONPATH=REPO),
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "fdi.design_rate_shares.rudder: must be a number > 0" in lines[0], proc.stderr
    assert not (tmp_path / "w").exists() and not (tmp_path / "t.json").exists()


def test_residual_rates_sum_to_the_design_rate():
    equal = residual_rates(0.07, CHANNELS)
    assert all(v == 0.07 / 3 for v in equal.values())           # the former rule's value, bit for bit
    rates = residual_rates(0.07, CHANNELS, {"rudder": 3.0, "right_aileron+left_aileron": 2.0})
    assert rates["elevator"] == pytest.approx(0.07 / 6, rel=1e-15)
    assert rates["rudder"] == pytest.approx(0.07 * 3 / 6, rel=1e-15)
    assert rates["right_aileron+left_aileron"] == pytest.approx(0.07 * 2 / 6, rel=1e-15)
    assert sum(rates.values()) == pytest.approx(0.07, rel=1e-15)
    with pytest.raises(CampaignError, match="fdi.design_rate_shares.thrust: not a residual of this bank"):
        residual_rates(0.07, CHANNELS, {"thrust": 2.0})


def _runs(seed=4, n_runs=80):
    rng = np.random.default_rng(seed)
    n = int(RUN_S / STEP)
    t = np.arange(n) * STEP
    runs = []
    for _ in range(n_runs):
        runs.append({"time": t, "step": STEP, "grace": 5.0, "faults": [], "turbulence": "none",
                     "residuals": {c: rng.exponential(0.01, n) for c in CHANNELS}})
    return runs


def test_choose_gives_each_residual_the_tail_level_of_its_share():
    """With shares, each residual's threshold is the tail rule's level at its own part of the rate (computed
    here independently of choose's sharing); a larger share gives a lower threshold; no shares give the equal
    split exactly as before."""
    runs = _runs()
    shares = {"rudder": 4.0}
    chosen, table = choose(runs, CHANNELS, 1.0, windows=(0.0,), rule="tail", design_rate=0.06, shares=shares)
    equal, _ = choose(runs, CHANNELS, 1.0, windows=(0.0,), rule="tail", design_rate=0.06)
    nominal = np.ones(runs[0]["time"].size, dtype=bool)
    hours = len(runs) * RUN_S / 3600.0
    for c, part in (("elevator", 0.06 / 6), ("right_aileron+left_aileron", 0.06 / 6), ("rudder", 0.06 * 4 / 6)):
        rs = [r["residuals"][c] for r in runs]
        tau, fit = tail_threshold([r.max() for r in rs], [rising_steps(r, nominal) for r in rs], hours, part)
        assert chosen[c]["threshold"] == pytest.approx(tau, rel=1e-12), c
        assert table[c][0]["tail"]["rate_per_hour"] == pytest.approx(part, rel=1e-12)
        tau_eq, _ = tail_threshold([r.max() for r in rs], [rising_steps(r, nominal) for r in rs], hours, 0.06 / 3)
        assert equal[c]["threshold"] == pytest.approx(tau_eq, rel=1e-12), c
    assert chosen["rudder"]["threshold"] < equal["rudder"]["threshold"]
    assert chosen["elevator"]["threshold"] > equal["elevator"]["threshold"]


def _campaign():
    raw = {"name": "reuse", "aircraft": "faser", "runs": 3, "base_seed": 77, "stop_time": 10.0, "step_size": 0.01,
           "fdi": {"grace": 2.0},
           "sample": {"fault_channel": {"choices": ["elevator", "rudder"]},
                      "fault_kind": {"choices": ["bias", "stuck"]}, "onset": {"uniform": [2.0, 6.0]},
                      "turbulence": {"choices": ["none", "light"]},
                      "magnitude": {"bias": {"uniform": [0.02, 0.05]}}}}
    return parse_campaign(raw)


def _saved(campaign):
    runs = []
    for i in range(campaign.runs):
        scenario, params = campaign.scenario(i)
        runs.append({"run_id": i, "status": "completed", "step": scenario.step_size, "grace": scenario.grace,
                     "turbulence": params["turbulence"], "faults": [(f.channel, f.start, f.stop) for f in scenario.faults],
                     "time": np.arange(0.0, scenario.stop_time + 1e-9, scenario.step_size), "residuals": {}})
    return runs


def test_saved_design_runs_are_checked_against_the_campaign():
    """The runs of the campaign pass (and get the fault kinds the campaign samples); another campaign's runs
    (other base seed: other onsets), a missing run or another length are refused naming the run."""
    campaign = _campaign()
    runs = check_design_runs(_saved(campaign), campaign)
    assert [r["fault_kinds"] for r in runs] == [[f.kind for f in campaign.scenario(i)[0].faults]
                                                for i in range(campaign.runs)]
    other = parse_campaign(dict(campaign.raw, base_seed=78))
    with pytest.raises(CampaignError, match="--design-runs: run 0 is not the campaign reuse's run 0"):
        check_design_runs(_saved(other), campaign)
    with pytest.raises(CampaignError, match="--design-runs: 2 design runs; the campaign reuse has 3"):
        check_design_runs(_saved(campaign)[:2], campaign)
    short = _saved(campaign)
    short[2]["time"] = short[2]["time"][:-100]
    with pytest.raises(CampaignError, match="--design-runs: run 2 is not"):
        check_design_runs(short, campaign)


def test_an_unreadable_design_runs_file_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "runs.pkl"
    bad.write_bytes(b"not a pickle")
    proc = subprocess.run([sys.executable, "-m", "harness", "thresholds",
                           os.path.join(REPO, "harness", "campaigns", "thresholds_faser_full_design.toml"),
                           "-o", str(tmp_path / "t.json"), "--work", str(tmp_path / "w"), "--fmus",
                           str(tmp_path / "no_fmus"), "--design-runs", str(bad)],
                          cwd=str(tmp_path), env=dict(os.environ, PYTHONPATH=REPO), capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "t.json").exists()


def test_the_committed_full_bank_file_uses_its_campaigns_shares():
    """fmus/thresholds/faser_full.json: the shares and rate its provenance records are its design campaign
    file's, each chosen candidate's tail fit is at that residual's part of the rate (recomputed here from the
    campaign's weights), and each threshold is the fit's level, never below the largest design peak."""
    import json
    import tomllib
    doc = json.load(open(os.path.join(REPO, "fmus", "thresholds", "faser_full.json")))
    prov = doc["provenance"]
    fdi = tomllib.load(open(os.path.join(REPO, prov["campaign"]), "rb"))["fdi"]
    assert prov["design_false_alarms_per_hour"] == fdi["design_false_alarms_per_hour"]
    assert prov.get("design_rate_shares") == fdi.get("design_rate_shares")
    weights = {c: float((fdi.get("design_rate_shares") or {}).get(c, 1.0)) for c in doc["channels"]}
    for c, e in doc["channels"].items():
        row = [r for r in prov["candidates"][c] if r["window_s"] == e["window"]]
        assert len(row) == 1, c
        fit = row[0]["tail"]
        part = fdi["design_false_alarms_per_hour"] * weights[c] / sum(weights.values())
        assert fit["rate_per_hour"] == pytest.approx(part, rel=1e-12), c
        assert e["threshold"] == max(fit["extrapolated"], fit["largest_peak"]), c
