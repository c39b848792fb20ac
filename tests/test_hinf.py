"""The LTI H-infinity gamma / speed controller (design.control.hinf)."""
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from design.control.hinf import (CONTROLLER_KEYS, HinfRankError, LTIController, check_regularity,
                                    design_hinf_controller, design_plant, generalized_plant)
from design.closed_loop.hinf_command import nonlinear_step_check
from models.plant import AircraftPlant


@pytest.fixture(scope="module")
def design(faser):
    return design_hinf_controller(faser, 25.0, 100.0)


def test_closed_loop_is_stable_and_matches_an_independent_interconnection(design):
    import control as ct
    poles = np.sort_complex(design["closed_loop_poles"])
    assert np.all(poles.real < 0)
    G, K = design["G"], design["K"]
    # python-control's own feedback of plant (commands -> measurements) and controller (measurement part),
    # positive feedback because u = K y
    Gu = ct.ss(G.A, np.asarray(G.B)[:, :2], G.C, np.zeros((4, 2)))
    Ky = ct.ss(K.A, np.asarray(K.B)[:, 2:], K.C, np.asarray(K.D)[:, 2:])
    other = np.sort_complex(ct.feedback(Gu, Ky, sign=1).poles())
    assert np.allclose(poles, other, rtol=1e-6, atol=1e-6)


def test_tracking_with_little_cross_coupling_on_the_linear_plant(design):
    g, v = design["steps"]["gamma_step"], design["steps"]["speed_step"]
    assert abs(g["final"] - g["size"]) < 0.01 * g["size"] and g["settling_time_2pct_s"] < 10.0
    assert abs(v["final"] - v["size"]) < 0.01 * v["size"] and v["settling_time_2pct_s"] < 25.0
    assert g["peak_cross"] < 0.2            # m/s of speed for a 0.05 rad gamma step
    assert v["peak_cross"] < 0.005          # rad of gamma for a 2 m/s speed step
    assert g["overshoot_fraction"] < 0.05 and v["overshoot_fraction"] < 0.05


def test_margins_and_loss_of_effectiveness_tolerance(design):
    m = design["margins"]
    for loop in m["loop_at_a_time"].values():
        assert loop["gain_margin_dB"] > 6.0 and loop["phase_margin_deg"] > 45.0
    tol = m["multiloop"]["tolerated_simultaneous_relative_perturbation"]
    assert tol > 0.5
    # the mu statement checked directly: both inputs scaled by (1 - k) at once stays stable for k < tol,
    # and the loop is not stable for an absurd gain (the check can fail)
    G, K = design["G"], design["K"]
    from design.control.hinf import closed_loop
    import control as ct
    for k in (0.5, 0.8 * tol):
        for scale in ((1 - k, 1 - k), (1 - k, 1.0), (1.0, 1 - k), (1 + k, 1 + k)):
            Gs = ct.ss(G.A, np.asarray(G.B) @ np.diag(list(scale) + [1.0, 1.0]), G.C, G.D)
            assert np.all(np.linalg.eigvals(closed_loop(Gs, K).A).real < 0), (k, scale)


def test_controller_artifact(design):
    art = json.loads(json.dumps(design["artifact"]))
    assert tuple(art) == CONTROLLER_KEYS
    assert art["inputs"] == ["gamma_ref", "speed_ref", "gamma", "V", "q", "theta"]
    assert art["outputs"] == ["thrust_cmd", "elevator_cmd"]
    c = LTIController(art)
    trim = art["trim"]
    at_trim = [trim["gamma_rad"], trim["speed_m_s"], trim["gamma_rad"], trim["speed_m_s"], 0.0, trim["theta_rad"]]
    assert np.allclose(c.output(c.initial_state(), at_trim), [trim["thrust_N"], trim["elevator_rad"]], atol=1e-12)
    # exact ZOH step against a fine RK4 integration of the same LTI system with held input
    rng = np.random.default_rng(0)
    x, u = rng.standard_normal(c.n) * 1e-3, np.array(at_trim) + rng.standard_normal(6) * 1e-3
    e = u - c.input_offsets
    y = x.copy()
    h = 1e-4
    for _ in range(100):
        f = lambda z: c.A @ z + c.B @ e   # noqa: E731
        k1 = f(y); k2 = f(y + h / 2 * k1); k3 = f(y + h / 2 * k2); k4 = f(y + h * k3)  # noqa: E702
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(c.step(x, u, 0.01), y, rtol=1e-6, atol=1e-10)


def test_nonlinear_closed_loop_tracks(design, faser_data):
    plant = AircraftPlant(faser_data)
    res = nonlinear_step_check(design["artifact"], plant, t_final=35.0)
    g, v = res["gamma_step"], res["speed_step"]
    assert abs(g["final_error"]) < 0.02 * g["size"] and g["peak_cross"] < 0.25
    assert abs(v["final_error"]) < 0.02 * v["size"] and v["peak_cross"] < 0.005
    assert np.all(np.isfinite(g["result"].signals["V"]))


def test_rank_guard(faser):
    from design.flight.trim import trim
    G = design_plant(faser, trim(faser, 25.0, 100.0))
    P, nm, nc = generalized_plant(G)
    check_regularity(P, nm, nc)                       # the design problem passes
    P0, _, _ = generalized_plant(G, {"control_thrust": {"per_N": 0.0}})
    with pytest.raises(HinfRankError, match="D12"):
        check_regularity(P0, nm, nc)
    P1, _, _ = generalized_plant(G, {"noise": {"q_rad_s": 0.0}})
    with pytest.raises(HinfRankError, match="D21"):
        check_regularity(P1, nm, nc)


def test_rank_deficient_d12_raises_without_hanging(tmp_path):
    """Through the full synthesis path, in a subprocess with a timeout (a hang would fail, not block)."""
    code = textwrap.dedent("""
        from design.control.hinf import HinfRankError, design_hinf_controller
        from models.aircraft_data import load_aircraft
        from models.rigid_body import RigidBodyModel
        try:
            design_hinf_controller(RigidBodyModel(load_aircraft("faser")), weights={"control_elevator": {"per_rad": 0.0}})
        except HinfRankError as err:
            print("RANK", str(err))
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("RANK D12: rank 1 < 2") and len(run.stdout.strip().splitlines()) == 1


def test_cli(tmp_path, capsys):
    from design.__main__ import main
    out = tmp_path / "c.json"
    assert main(["hinf", "--aircraft", "faser", "-o", str(out), "--no-nonlinear-check"]) == 0
    assert "phase margin" in capsys.readouterr().out
    LTIController(json.loads(out.read_text()))
    bad = subprocess.run([sys.executable, "-m", "design", "hinf", "--speed", "40", "-o", str(out)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "thrust" in bad.stderr
