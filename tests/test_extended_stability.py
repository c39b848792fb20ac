"""Extended local stability (Shin, Definition 2): design/extended_stability.py."""
import json
import math

import numpy as np
import pytest

from design.flight import extended_stability as es
from design.__main__ import main
from design.flight.trim import trim
from models.aircraft_data import load_aircraft
from models.atmosphere import density
from models.rigid_body import IDX, RigidBodyModel


@pytest.fixture(scope="module")
def model():
    return RigidBodyModel(load_aircraft("faser"))


@pytest.fixture(scope="module")
def equilibria(model):
    return es.equilibrium_set(model, 0.0, 6)


# ----------------------------------------------------------------- Eq. 4

def _brute_force(grid, eq, W):
    out = []
    for g in grid:
        best, best_d = None, math.inf
        for j, e in enumerate(eq):
            d = math.hypot(W[0][0] * (g[0] - e[0]) + W[0][1] * (g[1] - e[1]),
                           W[1][0] * (g[0] - e[0]) + W[1][1] * (g[1] - e[1]))
            if d < best_d:        # strict: ties keep the lowest index
                best, best_d = j, d
        out.append(best)
    return out


def test_default_weight_is_si_identity():
    assert np.array_equal(es.default_weight(), np.eye(2))


def test_box_weight_is_inverse_ranges():
    W = es.box_weight()
    assert W[0, 0] == pytest.approx(1.0 / (60.96 - 15.24))
    assert W[1, 1] == pytest.approx(1.0 / math.radians(9.5))
    assert W[0, 1] == W[1, 0] == 0.0


@pytest.mark.parametrize("W", [None, es.box_weight(), [1.0 / 45.72, 0.1 / math.radians(9.5)],
                               [[0.02, 0.5], [0.1, 6.0]]])
def test_reference_assignment_matches_brute_force(model, W):
    eq = [(p.speed, p.alpha) for p in es.equilibrium_set(model, 0.0, 16)]
    rng = np.random.default_rng(1)
    grid = np.column_stack([rng.uniform(15.24, 60.96, 300), rng.uniform(*es.PAPER_ALPHA_RANGE, 300)])
    grid = np.vstack([grid, [[V, a] for V in np.linspace(15.24, 60.96, 10)
                             for a in np.linspace(*es.PAPER_ALPHA_RANGE, 10)]])
    Wm = es.default_weight() if W is None else es._as_weight(W)
    got = es.assign_references(grid, eq, W)
    assert got.tolist() == _brute_force(grid, eq, Wm.tolist())


def test_weight_changes_the_assignment(model):
    """A high-speed, high-alpha point: the unit-free W sends it to the low-speed end; W = I (SI) by speed."""
    eq = [(p.speed, p.alpha) for p in es.equilibrium_set(model, 0.0, 16)]
    point = [(40.64, math.radians(10.0))]
    assert es.assign_references(point, eq, es.box_weight())[0] == 0
    assert es.assign_references(point, eq)[0] == int(np.argmin([abs(e[0] - 40.64) for e in eq]))


def test_ties_go_to_lowest_index():
    eq = [(10.0, 0.0), (20.0, 0.0)]
    assert es.assign_references([(15.0, 0.0)], eq, np.eye(2)).tolist() == [0]


# ----------------------------------------------------------------- classifier on synthetic trajectories

T_GRID = np.arange(0.0, 300.0 + 1e-9, 0.05)


def _z(*columns):
    return np.column_stack([np.broadcast_to(c, T_GRID.shape) for c in columns])


def _classify(z, **kw):
    return es.classify_trajectory(T_GRID, z, epsilon=0.01, settle_time=200.0, t_final=300.0, **kw)


def test_classifier_converging():
    decay = np.exp(-0.05 * T_GRID)
    r = _classify(_z(0.1 * decay * np.cos(T_GRID), 0.05 * decay, 0.0, 0.05 * decay * np.sin(T_GRID)))
    assert r["status"] == "stable"
    # ||z|| < 0.01 from about ln(0.112 / 0.01) / 0.05 = 48 s on
    assert 40.0 < r["time_to_converge_s"] < 50.0
    assert r["final_error"] < 1e-6


def test_classifier_diverging():
    grow = 1e-3 * np.exp(0.02 * T_GRID)
    r = _classify(_z(grow * np.sin(0.5 * T_GRID), grow * np.cos(0.5 * T_GRID), 0.0, 0.0))
    assert r["status"] == "diverged"
    assert r["time_to_converge_s"] is None


def test_classifier_converging_elsewhere():
    decay = np.exp(-0.1 * T_GRID)
    r = _classify(_z(0.03 + 0.2 * decay * np.cos(T_GRID), 0.1 * decay, 0.0, -0.02 + 0.0 * decay))
    assert r["status"] == "converged_elsewhere"
    assert r["final_error"] == pytest.approx(math.hypot(0.03, 0.02), rel=1e-9)


def test_classifier_slow_is_not_converged():
    # still above epsilon at t_final, but moving (not settled) and decaying (not diverging)
    assert _classify(_z(0.5 * np.exp(-0.01 * T_GRID), 0.0, 0.0, 0.0))["status"] == "not_converged"
    # below epsilon only after T
    assert _classify(_z(0.5 * np.exp(-0.017 * T_GRID), 0.0, 0.0, 0.0))["status"] == "not_converged"


def test_classifier_terminations_and_certificates():
    z = _z(0.05, 0.0, 0.0, 0.0)
    assert _classify(z, termination="box")["status"] == "diverged"
    assert _classify(z, termination="data_range", message="alpha")["status"] == "failed"
    assert _classify(z, termination="solver")["status"] == "failed"
    with pytest.raises(ValueError):
        _classify(z, termination="bogus")
    # a record that ends early without a reason is a failure
    assert es.classify_trajectory(T_GRID[:100], np.zeros((100, 4)), t_final=300.0)["status"] == "failed"
    # certificates decide short records
    t, zs = T_GRID[:400], np.zeros((400, 4))
    zs[:100, 0] = 0.05
    ok = es.classify_trajectory(t, zs, certificate={"upper": 0.008, "limit_lower": -0.001})
    assert ok["status"] == "stable" and ok["time_to_converge_s"] == pytest.approx(t[100])
    zs[:, 0] += 0.02
    away = es.classify_trajectory(t, zs, certificate={"upper": 0.03, "limit_lower": 0.019})
    assert away["status"] == "converged_elsewhere"
    # an inconclusive certificate decides nothing: a short record then is a failure, not "stable"
    zs[:, 0] = 0.0
    vague = es.classify_trajectory(t, zs, certificate={"upper": 0.012, "limit_lower": 0.005})
    assert vague["status"] == "failed"


# ----------------------------------------------------------------- simulations of the FASER

def test_equilibrium_family_in_altitude(model):
    """The same input holds any altitude at the same alpha and dynamic pressure (docstring claim)."""
    p = trim(model, 30.48, 0.0, thrust_limit="none")
    for h in (-200.0, 80.0, 500.0):
        x = p.x.copy()
        x[IDX["h"]] = h
        x[IDX["V"]] = p.speed * math.sqrt(density(0.0) / density(h))
        assert np.abs(model.derivatives(x, p.u)[:IDX["h"]]).max() < 1e-12


def test_altitude_drift_and_certificate(model):
    """Top corner of the box: FASER sinks tens of metres, the limit speed moves by 0.2-0.3 %, and the
    certificate about the moving equilibrium x_eq(h) still stops the run early (result as full horizon)."""
    ref = trim(model, 60.96, 0.0, thrust_limit="none")
    x1 = (60.96, math.radians(10.0))
    fast = es.simulate_point(model, x1, ref)
    full = es.simulate_point(model, x1, ref, early_stop=False)
    assert fast["certified"] and fast["t_end_s"] < 60.0
    assert fast["status"] == full["status"] == "stable"
    assert fast["time_to_converge_s"] == full["time_to_converge_s"]
    assert full["final_altitude_m"] < -20.0
    assert -5e-3 < full["limit_speed_offset"] < -1e-3      # lower, denser: slower
    assert full["final_error"] == pytest.approx(-full["limit_speed_offset"], rel=0.05)
    assert fast["certificate"]["upper"] < 0.01


def test_grid_point_at_an_equilibrium_stays_there(model, equilibria):
    p = equilibria[2]
    r = es.extended_stability(model, speeds=[p.speed], alphas=[p.alpha], n_equilibria=6, t_final=60.0,
                              settle_time=30.0, early_stop=False, progress=False)
    (pt,) = r["points"]
    assert pt["reference_index"] == 2
    assert pt["status"] == "stable"
    assert pt["time_to_converge_s"] == 0.0
    assert pt["max_error"] < 1e-9
    assert abs(pt["final_altitude_m"]) < 1e-6
    # with the early stop it is certified as soon as the certificate is allowed (min_time)
    quick = es.simulate_point(model, (p.speed, p.alpha), p)
    assert quick["certified"] and quick["t_end_s"] == es.DEFAULT_MIN_TIME and quick["status"] == "stable"


def test_lateral_states_stay_zero(model, equilibria):
    """Large longitudinal transient (10 deg, 5 m/s off trim): beta, p, r, phi, psi, east stay zero."""
    ref = equilibria[1]
    r = es.simulate_point(model, (ref.speed + 5.0, math.radians(10.0)), ref, t_final=40.0, settle_time=20.0,
                          early_stop=False, keep_trajectory=True)
    X = r["x"]
    assert np.ptp(X[:, IDX["V"]]) > 1.0 and np.ptp(X[:, IDX["theta"]]) > 0.05   # it really moved
    for name in ("beta", "p", "r", "phi", "psi", "east"):
        assert np.abs(X[:, IDX[name]]).max() <= 1e-12, name
    assert r["max_abs_lateral"] <= 1e-12


def test_faser_small_grid_all_converge_with_speed_weighted_reference(model):
    """Known-stable FASER: with references of nearby speed (W = I, SI units) every point converges."""
    r = es.extended_stability(model, grid=(3, 3), n_equilibria=6, W=np.eye(2), t_final=180.0,
                              settle_time=120.0, progress=False)
    assert r["summary"]["counts"]["stable"] == 9, [p["status"] for p in r["points"]]
    assert r["summary"]["max_abs_lateral"] <= 1e-12
    for p in r["points"]:
        assert p["final_error"] < 0.01
        assert 0.0 <= p["time_to_converge_s"] <= 120.0
    json.dumps(r, allow_nan=False)


def test_early_stop_agrees_with_full_horizon(model):
    """Unit-free W on 3 x 3: (38.1 m/s, 10 deg) takes the 15.24 m/s trim and departs."""
    kw = dict(grid=(3, 3), n_equilibria=6, t_final=150.0, settle_time=100.0, progress=False, W=es.box_weight())
    fast = es.extended_stability(model, early_stop=True, **kw)
    full = es.extended_stability(model, early_stop=False, **kw)
    assert [p["status"] for p in fast["points"]] == [p["status"] for p in full["points"]]
    for a, b in zip(fast["points"], full["points"]):
        assert a["time_to_converge_s"] == b["time_to_converge_s"]
    assert fast["summary"]["total_nfev"] < full["summary"]["total_nfev"]
    bad = [p for p in fast["points"] if p["status"] != "stable"]
    assert [(round(p["speed_m_s"], 2), round(p["alpha_deg"], 2), p["reference_index"], p["status"])
            for p in bad] == [(38.1, 10.0, 0, "diverged")]
    assert "left the box" in bad[0]["message"]


class _PitchUnstable:
    """FASER with a destabilising pitch stiffness added about the trim alpha: Definition 1 fails."""

    def __init__(self, base, alpha0, k=400.0):
        self.base, self.alpha0, self.k = base, alpha0, k

    def __getattr__(self, name):
        return getattr(self.base, name)

    def derivatives(self, x, u):
        xdot = self.base.derivatives(x, u)
        xdot[IDX["q"]] = xdot[IDX["q"]] + self.k * (x[IDX["alpha"]] - self.alpha0)
        return xdot


def test_unstable_model_is_detected(model):
    ref = trim(model, 30.48, 0.0, thrust_limit="none")
    bad = _PitchUnstable(model, ref.alpha)
    assert not es._Reference(bad, ref, 0.01, 0.5).locally_stable     # Definition 1 fails
    r = es.simulate_point(bad, (ref.speed, ref.alpha + math.radians(1.0)), ref, t_final=60.0, settle_time=30.0)
    assert r["status"] in ("diverged", "failed")
    assert r["t_end_s"] < 10.0 and not r["certified"]
    # the same start on the real FASER converges
    assert es.simulate_point(model, (ref.speed, ref.alpha + math.radians(1.0)), ref, t_final=60.0,
                             settle_time=30.0)["status"] == "stable"


def test_quadratic_lyapunov_decay():
    A = np.array([[-0.02, 0.7, 0.0], [-0.7, -0.02, 0.0], [0.0, 0.0, -5.0]])
    P, mu = es.quadratic_lyapunov(A)
    assert mu == pytest.approx(0.04, rel=1e-6)
    assert np.all(np.linalg.eigvalsh(-(A.T @ P + P @ A) - mu * P) > -1e-12)
    assert es.quadratic_lyapunov(np.diag([-1.0, 0.1])) == (None, None)


def test_bad_options(model):
    with pytest.raises(ValueError, match="settle_time"):
        es.extended_stability(model, grid=(1, 1), t_final=10.0, settle_time=20.0, progress=False)
    with pytest.raises(ValueError, match="epsilon"):
        es.extended_stability(model, grid=(1, 1), epsilon=0.0, progress=False)
    with pytest.raises(ValueError, match="W"):
        es.assign_references([(20.0, 0.1)], [(20.0, 0.1)], np.eye(3))


# ----------------------------------------------------------------- outputs and CLI

def test_cli_writes_json_and_plot(tmp_path, capsys):
    out = tmp_path / "stab.json"
    rc = main(["stability", "--aircraft", "faser", "--grid", "2x2", "--n-equilibria", "4", "--t-final", "120",
               "--settle-time", "80", "-o", str(out), "--plot-dir", str(tmp_path / "plots")])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["format"] == "extended-stability" and len(data["points"]) == 4
    for p in data["points"]:
        assert p["status"] in es.STATUSES
        assert 0 <= p["reference_index"] < 4
        assert {"speed_m_s", "alpha_rad", "reference_speed_m_s", "reference_alpha_rad", "final_error",
                "time_to_converge_s"} <= set(p)
    assert (tmp_path / "plots" / "extended_stability.png").stat().st_size > 10000
    assert "grid points stable" in capsys.readouterr().out


def test_cli_bad_grid_exits_2(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["stability", "--grid", "3by3", "-o", str(tmp_path / "x.json")])
    assert exc.value.code == 2
    assert main(["stability", "--grid", "2x2", "--settle-time", "400", "-o", str(tmp_path / "x.json")]) == 2


def test_demo_hook(model, tmp_path):
    result, files, line = es.demo_extended_stability(model, str(tmp_path), grid=(2, 2), progress=False,
                                                     n_equilibria=4, t_final=120.0, settle_time=80.0)
    assert (tmp_path / "design" / "faser_extended_stability.json").exists()
    assert (tmp_path / "plots" / "extended_stability.png").exists()
    assert len(files) == 2 and f"/{len(result['points'])} grid points stable" in line
