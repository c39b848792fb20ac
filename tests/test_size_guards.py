"""Size guards: a grid or count whose cost explodes is refused before any work, exit status 2 and one line
naming the option (with the estimate and the limit); the FDI design refuses a model too large for its LMI."""
import json
import os
import subprocess
import sys
import time

import pytest

from design.common.cost_limits import CostLimitError, check_size

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_check_size_names_the_option_the_estimate_and_the_limit():
    check_size("grid", 10, 10, "grid points")                 # at the limit: accepted
    with pytest.raises(CostLimitError) as err:
        check_size("grid", 1_000_000, 10_000, "grid points", seconds_per_unit=0.007, bytes_per_unit=55e3)
    assert str(err.value) == ("grid: 1000000 grid points (about 117 min and 55 GB of memory) is above the limit of "
                              "10000 grid points")


def _affine_model(path, n_states, n_parameters):
    """An affine LPV model file (the project's format) of the given size: A0 = -I, two isolable faults."""
    n, p = n_states, n_parameters
    zero = [[0.0] * n for _ in range(n)]
    eye = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]

    def column(k):
        return [[1.0] if i == k else [0.0] for i in range(n)]
    model = {"parameters": [{"name": f"r{i}", "min": -1.0, "max": 1.0} for i in range(p)],
             "states": [f"x{i}" for i in range(n)], "inputs": ["u"], "outputs": [f"y{i}" for i in range(n)],
             "A": [[[-v for v in row] for row in eye]] + [zero] * p, "B": [column(0)] * (p + 1), "C": eye,
             "faults": [{"name": "f1", "L": [column(0)] * (p + 1)}, {"name": "f2", "L": [column(1)] * (p + 1)}]}
    path.write_text(json.dumps(model))
    return str(path)


def _design(argv, capsys):
    from design.__main__ import main
    t0 = time.perf_counter()
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    return code, err, elapsed


@pytest.mark.parametrize("argv, text", [
    (["qlpv", "--grid", "1000x1000", "-o", "{tmp}/q.json"], "grid: 1000000 grid points"),
    (["polytopic", "--grid", "1000", "-o", "{tmp}/p.json"], "grid: 1000000 map points"),
    (["stability", "--grid", "1000x1000", "-o", "{tmp}/s.json"], "grid: 1000000 grid points"),
    (["stability", "--n-equilibria", "100000", "-o", "{tmp}/s.json"], "n-equilibria: 100000 equilibria"),
    (["stability", "--t-final", "1e9", "-o", "{tmp}/s.json"], "t-final: must be in"),
    (["locus", "--n-speeds", "1000000", "-o", "{tmp}/l.json"], "n-speeds: 1000000 trim points"),
    (["locus", "--n-speeds", "5000", "--altitudes", "0", "100", "200", "-o", "{tmp}/l.json"],
     "n-speeds: 15000 trim points"),
    (["demo", "--n-speeds", "1000000", "--output-dir", "{tmp}"], "n-speeds: 1000000 trim points"),
    (["fdi-model", "--samples", "10000000", "-o", "{tmp}/m.json"], "samples: 10000000 random states"),
    (["fdi", "{model22}", "-o", "{tmp}/f.json"], "model: 22 scheduling parameters"),
    (["fdi", "{model30}", "-o", "{tmp}/f.json"], "model: 30 states over 512 vertices"),
])
def test_design_refuses_an_exploding_size_before_any_work(tmp_path, capsys, argv, text):
    subs = {"tmp": str(tmp_path), "model22": _affine_model(tmp_path / "m22.json", 5, 22),
            "model30": _affine_model(tmp_path / "m30.json", 30, 9)}
    argv = [a.format(**subs) for a in argv]
    code, err, elapsed = _design(argv, capsys)
    assert code == 2 and len(err) == 1 and text in err[0], err
    assert "limit" in err[0] or "must be in" in err[0]
    assert elapsed < 30.0, f"refused only after {elapsed:.1f} s"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m22.json", "m30.json"]     # nothing written


def test_the_fdi_size_limits_let_the_projects_model_through():
    from design.fdi.affine_lpv import load_model
    from design.fdi.geometric import check_design_size
    check_design_size(load_model(os.path.join(REPO, "design", "fdi", "data", "appendix_example.json")))


def test_qlpv_1000x1000_is_refused_at_once_as_a_process():
    """The issue's case: it reached 17.5 GB in 60 s; now one line and exit 2 before the grid is built."""
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.run([sys.executable, "-m", "design", "qlpv", "--grid", "1000x1000", "-o", os.devnull],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "grid: 1000000 grid points" in lines[0], proc.stderr


@pytest.mark.parametrize("value, text", [("1e9", "must be in [35, 600] s"), ("nan", "must be finite")])
def test_harness_hosts_stop_time_is_bounded(tmp_path, capsys, value, text):
    from harness.__main__ import main
    with pytest.raises(SystemExit) as exc:
        main(["hosts", "-o", str(tmp_path / "h"), "--stop-time", value])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and "--stop-time" in err[0] and text in err[0], err
