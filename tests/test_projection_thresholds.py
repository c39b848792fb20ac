"""Designed thresholds for the longitudinal projection bank with air data (``[fdi] bank = "projection"``,
FdiLonBankFmu): the thresholds files, profiles and campaigns know the bank, per aircraft.

Truth: the refusals as a user meets them (one line naming the field, exit 2), the committed files against the
campaigns they record (sha256, seeds, fault-free hours recomputed, the Poisson bound), the held-out campaigns'
seeds against every other campaign's.
"""
import hashlib
import json
import math
import os
import subprocess
import sys

import pytest

from fmu_test_support import REPO

CAMPAIGNS = os.path.join(REPO, "harness", "campaigns")


def _doc(bank="projection", aircraft="faser", **change):
    doc = {"format": "fdi-alarm-thresholds", "version": 1, "aircraft": aircraft, "bank": bank,
           "channels": {"elevator": {"threshold": 0.004, "window": 0.5}, "thrust": {"threshold": 1.5, "window": 1.0}},
           "provenance": {"campaign": "test"}}
    doc.update(change)
    return doc


def _run(tmp_path, fdi_lines):
    scen = tmp_path / "s.toml"
    scen.write_text('name = "s"\naircraft = "faser"\nstop_time = 1.0\nstep_size = 0.01\n'
                    '[trim]\nspeed = 25.0\naltitude = 100.0\n[fdi]\n' + fdi_lines)
    return subprocess.run([sys.executable, "-m", "harness", "run", str(scen), "-o", str(tmp_path / "out"),
                           "--fmus", str(tmp_path / "none")], cwd=str(tmp_path),
                          env=dict(os.environ, PYTHONPATH=REPO), capture_output=True, text=True)


def test_a_scenario_of_the_projection_bank_reads_a_projection_thresholds_file(tmp_path):
    from harness.scenario import parse_scenario
    path = tmp_path / "p.json"
    path.write_text(json.dumps(_doc()))
    s = parse_scenario({"name": "p", "aircraft": "faser", "stop_time": 1.0, "step_size": 0.01,
                        "trim": {"speed": 25.0, "altitude": 100.0},
                        "fdi": {"bank": "projection", "thresholds": str(path)}})
    assert s.fdi_bank == "projection"
    assert s.thresholds == {"elevator": 0.004, "thrust": 1.5} and s.windows == {"elevator": 0.5, "thrust": 1.0}


@pytest.mark.parametrize("case,text", [
    ("observer file", "fdi.thresholds: t.json: bank: built for the longitudinal bank, not the projection bank"),
    ("projection file, observer bank", "fdi.thresholds: t.json: bank: built for the projection bank, not the "
                                       "longitudinal bank"),
    ("nan", "fdi.thresholds: t.json: channels.thrust.threshold: must be positive and finite, got nan"),
    ("negative", "fdi.thresholds: t.json: channels.elevator.threshold: must be positive and finite, got -0.004"),
    ("missing", "fdi.thresholds: t.json: channels: missing"),
    ("aircraft", "fdi.thresholds: t.json: aircraft: built for b747, not faser"),
    ("profile", "fdi.thresholds: no thresholds profile 'windy' for the projection bank of faser"),
    ("bank", "fdi.bank: 'lateral' is not one of longitudinal, full, projection"),
])
def test_a_bad_projection_thresholds_file_is_one_line_exit_2(case, text, tmp_path):
    doc = _doc(bank="longitudinal" if case == "observer file" else "projection",
               aircraft="b747" if case == "aircraft" else "faser")
    if case == "nan":
        doc["channels"]["thrust"]["threshold"] = "NAN"
    if case == "negative":
        doc["channels"]["elevator"]["threshold"] = -0.004
    if case == "missing":
        del doc["channels"]
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc).replace('"NAN"', "NaN"))
    bank = {"projection file, observer bank": "longitudinal", "bank": "lateral"}.get(case, "projection")
    proc = _run(tmp_path, f'bank = "{bank}"\nthresholds = "{"windy" if case == "profile" else path}"\n')
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], proc.stderr


def test_a_campaign_names_the_bank_its_runs_fly(tmp_path):
    """``[fdi] bank`` of a campaign file is every run's scenario bank; a bad value is refused naming it."""
    from harness.campaign_file import CampaignError, load_campaign
    for aircraft in ("faser", "b747"):
        for kind in ("design", "evaluation"):
            c = load_campaign(os.path.join(CAMPAIGNS, f"thresholds_{aircraft}_projection_{kind}.toml"))
            assert {c.scenario(i)[0].fdi_bank for i in range(5)} == {"projection"}
        observer = load_campaign(os.path.join(CAMPAIGNS, f"thresholds_{aircraft}_design.toml"))
        assert observer.scenario(0)[0].fdi_bank == "longitudinal"
    text = open(os.path.join(CAMPAIGNS, "thresholds_faser_projection_design.toml")).read()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('bank = "projection"', 'bank = "observer"'))
    with pytest.raises(CampaignError, match=r"^fdi\.bank: 'observer' is not one of"):
        load_campaign(str(bad))


def test_projection_campaigns_are_held_out_and_large_enough():
    """Own base seeds and run seeds (disjoint from every other thresholds or held-out campaign), the design's
    and the all-weather evaluation's fault-free hours each >= -ln(0.05) = 3.0 h (no false alarm proves <= 1 per
    hour), and the distribution of the observer bank's campaign of the same kind (every key but name, seeds,
    runs, bank)."""
    import tomllib
    from harness.campaign_file import load_campaign
    from harness.thresholds import check_disjoint, fault_free_hours, hours_needed
    files = sorted(f for f in os.listdir(CAMPAIGNS) if f.startswith(("thresholds_", "heldout_")))
    campaigns = {f: load_campaign(os.path.join(CAMPAIGNS, f)) for f in files}
    mine = [f for f in files if "_projection_" in f]
    assert len(mine) == 8
    for a in mine:
        if "_calm_evaluation" not in a:         # the calm profile's held-out campaigns are small, as the observer's
            assert fault_free_hours(campaigns[a]) >= hours_needed(1.0), a
        for b in files:
            if a != b:
                check_disjoint(campaigns[a], campaigns[b])
        raw = tomllib.load(open(os.path.join(CAMPAIGNS, a), "rb"))
        ref = tomllib.load(open(os.path.join(CAMPAIGNS, a.replace("_projection", "")), "rb"))
        for r in (raw, ref):
            for k in ("name", "base_seed", "runs"):
                r.pop(k)
            for k in ("bank", "threshold_rule", "design_false_alarms_per_hour"):   # the bank and its design rule
                r["fdi"].pop(k, None)
        assert raw == ref, a


def test_evaluate_only_refuses_a_campaign_of_another_bank(tmp_path):
    """The observer bank's committed file on the projection bank's held-out campaign: one line, exit 2, before
    anything is built."""
    proc = subprocess.run([sys.executable, "-m", "harness", "thresholds", "--evaluate-only",
                           os.path.join(REPO, "fmus", "thresholds", "b747_longitudinal.json"), "--evaluation",
                           os.path.join(CAMPAIGNS, "thresholds_b747_projection_evaluation.toml"),
                           "--work", str(tmp_path / "w")],
                          cwd=str(tmp_path), env=dict(os.environ, PYTHONPATH=REPO), capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and ("--evaluation: fdi.bank: the evaluation campaign flies the projection bank; the "
                                "thresholds are for the longitudinal bank") in lines[0], proc.stderr
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("aircraft", ["faser", "b747"])
@pytest.mark.parametrize("profile", ["default", "calm"])
def test_committed_projection_thresholds_are_what_their_design_campaign_gives(aircraft, profile):
    """Each committed thresholds file of the projection bank records the design campaign it came from: its
    sha256, base seed and every run seed, the fault-free hours recomputed from the campaign (>= 3.0 h) and the
    Poisson bound -ln(0.05) / H <= 1 per hour; each channel's value is the candidate table's at its window (no
    value set by hand); its seeds are disjoint from its held-out evaluation campaign's."""
    from design.fdi.alarm import load_thresholds
    from fmus.components import threshold_profile_path
    from harness.campaign_file import load_campaign
    from harness.thresholds import check_disjoint, fault_free_hours, run_seeds
    path = threshold_profile_path(profile, aircraft, "projection")
    doc = load_thresholds(path, aircraft=aircraft, bank="projection", channels=["elevator", "thrust"])
    prov = doc["provenance"]
    kind = "projection_calm" if profile == "calm" else "projection"
    assert prov["campaign"] == f"harness/campaigns/thresholds_{aircraft}_{kind}_design.toml"
    campaign_path = os.path.join(REPO, prov["campaign"])
    assert prov["campaign_sha256"] == hashlib.sha256(open(campaign_path, "rb").read()).hexdigest()
    design = load_campaign(campaign_path)
    assert prov["seeds"] == run_seeds(design) and prov["base_seed"] == design.base_seed
    assert prov["fault_free_hours"] == pytest.approx(fault_free_hours(design), rel=1e-12)
    assert prov["fault_free_hours"] >= 3.0 and prov["design_false_alarms"] == 0
    assert prov["upper_bound_per_hour"] == pytest.approx(-math.log(0.05) / prov["fault_free_hours"], rel=1e-9)
    assert prov["upper_bound_per_hour"] <= 1.0
    for c, e in doc["channels"].items():
        row = [r for r in prov["candidates"][c] if r["window_s"] == e["window"]]
        assert len(row) == 1 and row[0]["threshold"] == e["threshold"], c
        largest = max(row[0]["fault_free_peak_by_turbulence"].values())
        if prov.get("threshold_rule", "max") == "tail":
            # the tail fit's level, never below the largest fault-free rms of the design runs
            fit = row[0]["tail"]
            assert fit["largest_peak"] == largest and fit["rate_per_hour"] == pytest.approx(
                prov["design_false_alarms_per_hour"] / len(doc["channels"]), rel=1e-12), c
            assert e["threshold"] == max(fit["extrapolated"], largest), c
        else:
            # the threshold is the largest fault-free rms of the design runs over the turbulence levels
            assert e["threshold"] == largest, c
    evaluation = load_campaign(os.path.join(CAMPAIGNS, f"thresholds_{aircraft}_{kind}_evaluation.toml"))
    check_disjoint(design, evaluation)


@pytest.mark.parametrize("profile", ["default", "calm"])
def test_the_candidate_script_prints_each_committed_files_choice(profile):
    """scripts/threshold_candidates.py (the docs' candidate tables) on each committed projection file: one row
    per residual and candidate window, the chosen window marked, its threshold the file's (4 significant
    digits); a file that is not a thresholds file is one line, exit 2."""
    from fmus.components import threshold_profile_path
    for aircraft in ("faser", "b747"):
        path = threshold_profile_path(profile, aircraft, "projection")
        doc = json.load(open(path))
        proc = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "threshold_candidates.py"), path],
                              capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=REPO))
        assert proc.returncode == 0, proc.stderr
        rows = [line.split("|")[1:-1] for line in proc.stdout.splitlines() if line.startswith("| ") and
                not line.startswith("| residual")]
        rows = [[cell.strip() for cell in r] for r in rows]
        for c, e in doc["channels"].items():
            mine = [r for r in rows if r[0] == c]
            assert len(mine) == len(doc["provenance"]["candidates"][c])
            chosen = [r for r in mine if r[1].endswith("*")]
            assert len(chosen) == 1 and float(chosen[0][1][:-1]) == e["window"], (aircraft, c)
            assert float(chosen[0][2]) == pytest.approx(e["threshold"], rel=1e-3), (aircraft, c)
    proc = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "threshold_candidates.py"),
                           os.path.join(REPO, "README.md")], capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
