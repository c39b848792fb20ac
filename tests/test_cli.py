"""The documented command-line contract of `python -m design`, run as users run it."""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(*args):
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "design", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_trim_json_contract():
    res = run("trim", "--aircraft", "faser", "--speed", "30.48", "--altitude", "0", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("alpha_rad", "theta_rad", "thrust_N", "elevator_rad", "residual_norm"):
        assert key in out
    assert out["residual_norm"] <= 1e-9
    assert out["theta_rad"] == pytest.approx(out["alpha_rad"])


def test_trim_gamma_option():
    res = run("trim", "--speed", "25", "--altitude", "100", "--gamma", "0.05", "--json")
    out = json.loads(res.stdout)
    assert out["theta_rad"] == pytest.approx(out["alpha_rad"] + 0.05)


def test_linearize_json_contract():
    res = run("linearize", "--aircraft", "faser", "--speed", "30.48", "--altitude", "0", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert len(out["states"]) == len(out["A"]) == len(out["A"][0]) == 12
    assert len(out["inputs"]) == len(out["B"][0]) == 7
    assert out["lon_states"] == ["V", "alpha", "q", "theta"]
    assert len(out["A_lon"]) == 4 and len(out["B_lon"][0]) == 4


@pytest.mark.parametrize("args, word", [
    (("trim", "--speed", "3"), "lift"),
    (("trim", "--speed", "45"), "thrust"),
    (("trim", "--aircraft", "b777", "--speed", "30"), "aircraft"),
    (("trim", "--speed", "30", "--altitude", "25000"), "altitude"),
    (("linearize", "--speed", "3", "--json"), "lift"),
])
def test_impossible_trim_exits_nonzero_with_one_line(args, word):
    res = run(*args)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], res.stderr
    assert res.stdout == ""


def test_locus_artifact(tmp_path):
    path = tmp_path / "locus.json"
    res = run("locus", "--n-speeds", "4", "--altitudes", "0", "500", "-o", str(path))
    assert res.returncode == 0, res.stderr
    art = json.loads(path.read_text())
    assert art["format"] == "jacobian-lpv-set" and len(art["points"]) == 8
    p = art["points"][0]
    for key in ("alpha_rad", "linearization", "lon_modes", "lat_modes"):
        assert key in p
    assert p["linearization"]["states"][0] == "V" and p["linearization"]["state_units"][0] == "m/s"
