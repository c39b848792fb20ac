"""Quasi-LPV models of the longitudinal motion (design.qlpv.methods, Shin Sections 3-5) against the nonlinear model.

Truths that do not come from the code under test: the direct 6-DOF equations
(models.rigid_body) for f(x1) and the vector field, the complex-step
Jacobians of design.flight.linearize at the trim points, numpy eigenvalues, the
extended-stability simulations of design.flight.extended_stability, brute-force
nearest-neighbour search for Eq. 4, and a switching-system growth argument
for the Lyapunov infeasibility.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from design.qlpv import methods as qlpv
from design.flight.linearize import jacobians, longitudinal
from design.numerics.lyapunov import common_lyapunov
from design.qlpv.grid import (deviation_form, direct_derivative, f_direct, longitudinal_grid, parse_grid_spec,
                              GridError)
from design.qlpv.lp import LPInfeasibleError
from models import matrix_form as mf

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def grid20(faser):
    return longitudinal_grid(faser, 20, 20)


@pytest.fixture(scope="session")
def shin20(grid20):
    return qlpv.shin_model(grid20)


@pytest.fixture(scope="session")
def single20(grid20):
    return qlpv.single_reference(grid20)


@pytest.fixture(scope="session")
def jacobian20(grid20):
    return qlpv.jacobian_set(grid20)


def rel(a, b):
    """max |a - b| / max |b| (per call)."""
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


# --------------------------------------------------------------------------- grid and references

def test_grid_envelope_equilibria_and_references(faser, grid20):
    g = grid20
    assert g.speeds[0] == pytest.approx(15.24) and g.speeds[-1] == pytest.approx(60.96)
    assert math.degrees(g.alphas[0]) == pytest.approx(0.5) and math.degrees(g.alphas[-1]) == pytest.approx(10.0)
    assert np.all(np.diff(g.alphas) > 0) and np.allclose(np.diff(g.speeds), np.diff(g.speeds)[0])
    # Equilibria: level trims at every grid speed, numbered by speed, residual tiny.
    assert len(g.equilibria) == 20 and np.all(np.diff(g.eq_x1[:, 0]) > 0)
    for p in g.equilibria:
        assert p.residual_norm <= 1e-9
    # Eq. 4 by brute force (independent of the module's argmin).
    for k in range(g.n_points):
        d = [np.linalg.norm(g.W @ (g.x1[k] - e)) for e in g.eq_x1]
        assert g.ref_index[k] == int(np.argmin(d))
    # Reference points are equilibria: the direct model is at rest there.
    assert g.is_reference.sum() == 10
    for k in np.nonzero(g.is_reference)[0]:
        p = g.equilibria[g.ref_index[k]]
        assert np.allclose(g.x1[k], [p.speed, p.alpha], rtol=0, atol=0)
        x = p.x[[0, 1, 4, 7]]
        assert np.abs(direct_derivative(g, x, [p.thrust, p.elevator, 0, 0])).max() <= 1e-9
    # Moved alpha nodes stay within half a spacing of the uniform axis.
    uniform = np.linspace(g.alphas[0], g.alphas[-1], 20)
    assert np.abs(g.alphas - uniform).max() < 0.5 * (uniform[1] - uniform[0])


def test_grid_spec_errors():
    assert parse_grid_spec("20x20") == (20, 20)
    for bad in ("20", "1x5", "axb", "3x3x3"):
        with pytest.raises(GridError, match="grid"):
            parse_grid_spec(bad)


def test_eq46_zero_pattern_holds_for_the_exact_matrix_form(faser, grid20):
    """V and alpha columns of A(x1, theta) zero, a34 = 0, row 4 = [0 0 1 0] at every grid point and any theta;
    f_4 = q_r = 0. (The exact gravity column depends on theta, the pattern does not.)"""
    form = deviation_form(grid20)
    rng = np.random.default_rng(0)
    for theta in (form.x_ref[:, 3], form.x_ref[:, 3] + rng.uniform(-0.5, 0.5, grid20.n_points)):
        A, _, _ = mf.longitudinal_matrices(faser, grid20.x1[:, 0], grid20.x1[:, 1], theta, form.x_ref[:, 3], 0.0)
        assert np.all(A[:, :, :2] == 0.0)
        assert np.all(A[:, 2, 3] == 0.0)
        assert np.all(A[:, 3] == np.array([0.0, 0.0, 1.0, 0.0]))
    assert np.all(form.f[:, 3] == 0.0)


def test_f_of_eq12_equals_the_direct_model(grid20):
    form = deviation_form(grid20)
    fd = np.array([f_direct(grid20, form, k) for k in range(grid20.n_points)])
    assert rel(form.f, fd) <= 1e-12


# --------------------------------------------------------------------------- Must show: Eq. 21 and Eq. 13

@pytest.mark.parametrize("which", ["shin", "single"])
def test_reference_points_A_f_equals_the_jacobian(faser, grid20, shin20, single20, which):
    q = shin20 if which == "shin" else single20
    refs = np.nonzero(q.is_reference)[0]
    assert refs.size == (10 if which == "shin" else 1)
    for k in refs:
        p = grid20.equilibria[q.ref_index[k]]
        A_jac = longitudinal(*jacobians(faser, p.x, p.u))[0]
        assert rel(q.A[k], A_jac) <= 1e-8
        assert np.allclose(q.B[k], longitudinal(*jacobians(faser, p.x, p.u))[1], rtol=1e-10, atol=1e-12)


def test_eq21_limit_of_f_over_the_offset(grid20, shin20):
    """E at a reference is lim f(x1) / (x1 - x1_r): the remainder |f - E dx| / |dx| shrinks like |dx|."""
    form = deviation_form(grid20)
    k = int(np.nonzero(grid20.is_reference)[0][4])
    E = shin20.E[k]
    rng = np.random.default_rng(1)
    for _ in range(3):
        d = rng.normal(size=2) * np.array([1.0, 0.01])      # m/s, rad
        ratios = []
        for h in (1e-1, 1e-2, 1e-3):
            x = form.x_ref[k].copy()
            x[:2] += h * d
            f = direct_derivative(grid20, x, form.u_ref[k])
            ratios.append(np.linalg.norm(f - E @ (h * d)) / np.linalg.norm(h * d))
        assert ratios[1] < 0.15 * ratios[0] and ratios[2] < 0.15 * ratios[1]


@pytest.mark.parametrize("which", ["shin", "single"])
def test_substitution_identity_at_every_other_grid_point(grid20, shin20, single20, which):
    """f(x1) of the DIRECT model equals E(x1) (x1 - x1_r) to 1e-9 relative at every non-reference point."""
    q = shin20 if which == "shin" else single20
    form = deviation_form(grid20, q.ref_index)
    free = np.nonzero(~q.is_reference)[0]
    fd = np.array([f_direct(grid20, form, k) for k in free])
    Ex = np.einsum("nij,nj->ni", q.E[free], q.x_tilde1[free])
    scale = np.maximum(np.abs(fd).max(axis=0), 1e-300)
    assert (np.abs(Ex - fd).max(axis=0) / scale).max() <= 1e-9
    assert qlpv.summarize(q)["substitution_residual_rel"] <= 1e-9


def test_node_models_reproduce_the_nonlinear_vector_field(grid20, shin20):
    """At a grid node, A_f (x - x_r) + B (u - u_r) = direct derivative for any q and input (theta = theta_r)."""
    rng = np.random.default_rng(2)
    q = shin20
    for k in rng.choice(grid20.n_points, 40, replace=False):
        x = np.r_[grid20.x1[k], rng.uniform(-0.5, 0.5), q.x_ref[k, 3]]
        u = q.u_ref[k] + np.r_[rng.uniform(-5, 5), np.radians(rng.uniform(-5, 5, 3))]
        model = q.A[k] @ (x - q.x_ref[k]) + q.B[k] @ (u - q.u_ref[k])
        assert rel(model, direct_derivative(grid20, x, u)) <= 1e-9


# --------------------------------------------------------------------------- stability

def test_A_p_is_singular_off_reference_and_unstable_somewhere(shin20):
    """A_p has parallel first columns off the references (det = 0): never Hurwitz; count the unstable ones."""
    free = ~shin20.is_reference
    A_p = shin20.A_p[free]
    dets = np.abs(np.linalg.det(A_p)) / np.prod(np.linalg.norm(A_p, axis=2), axis=1)
    assert dets.max() <= 1e-12
    s = qlpv.summarize(shin20)
    ev = np.linalg.eigvals(shin20.A_p)
    assert s["A_p_unstable"] == int(np.sum(ev.real.max(axis=1) > 1e-9)) > 0
    assert s["A_p_not_hurwitz"] == int(free.sum())


def test_shin_A_f_hurwitz_at_every_grid_point_and_certificate_rows_hold(shin20, grid20):
    ev = np.linalg.eigvals(shin20.A)
    assert ev.real.max() < 0.0
    # The LP solution satisfies its rows (evaluated here from A_f's own characteristic polynomial).
    from design.numerics import routh_hurwitz as rh
    for k in np.nonzero(~shin20.is_reference)[0][::7]:
        coef = np.real(np.poly(shin20.A[k]))[1:]
        assert coef[0] >= 1.0 and coef[1] >= 1.0 and coef[2] > 0.0 and coef[3] > 0.0
        assert np.all(rh.hurwitz_determinants(coef) > 0.0)


def test_A_f_hurwitz_where_the_nonlinear_model_is_extended_locally_stable(faser):
    """Definition 2 by the extended-stability simulations on a 6 x 6 grid; LP rows only where stable."""
    g = longitudinal_grid(faser, 6, 6)
    mask, res = qlpv.extended_stability_mask(g)
    assert mask.sum() == res["summary"]["counts"]["stable"] >= 30
    q = qlpv.shin_model(g, stable=mask)
    ev = np.linalg.eigvals(q.A)
    assert np.all(ev[mask].real.max(axis=1) < 0.0)
    assert qlpv.summarize(q)["A_not_hurwitz_where_stable"] == 0


def test_paper_relaxation_a_gt_c_contradicts_the_jacobians(grid20):
    """FASER's own Jacobians violate a > c above 27 m/s, so Eq. 49 cannot hold near those references."""
    coef = np.array([np.real(np.poly(A))[1:] for A in grid20.eq_A])
    fast = grid20.eq_x1[:, 0] > 27.0
    assert np.all(coef[fast, 0] < coef[fast, 2])
    assert np.all(coef[~fast & (grid20.eq_x1[:, 0] < 24.0), 0] > coef[~fast & (grid20.eq_x1[:, 0] < 24.0), 2])
    assert np.all(np.linalg.eigvals(grid20.eq_A).real.max(axis=1) < 0.0)


def test_single_reference_model_loses_stability(single20, jacobian20):
    assert qlpv.summarize(single20)["A_not_hurwitz"] > 100
    assert qlpv.summarize(jacobian20)["A_not_hurwitz"] == 0


def test_single_reference_least_squares_is_a_minimum(grid20, single20):
    """The variation objective, recomputed independently by loops, does not decrease under perturbations."""
    q = single20
    nV, nA = grid20.shape
    E = q.E.reshape(nV, nA, 4, 2)
    scale = np.maximum(np.abs(qlpv.particular_solution(q.f, q.x_tilde1, grid20.W, q.is_reference)[0]).max(axis=0),
                       1e-300)
    xs = (grid20.speeds - grid20.speeds[0]) / (grid20.speeds[-1] - grid20.speeds[0])
    ys = (grid20.alphas - grid20.alphas[0]) / (grid20.alphas[-1] - grid20.alphas[0])

    def objective(Ef):
        total = 0.0
        for i in range(3):
            for j in range(2):
                v = Ef[:, :, i, j] / scale[i, j]
                total += np.sum((np.diff(v, axis=0) / np.diff(xs)[:, None]) ** 2) / ((nV - 1) * nA)
                total += np.sum((np.diff(v, axis=1) / np.diff(ys)[None, :]) ** 2) / (nV * (nA - 1))
        return total

    J0 = objective(E)
    rng = np.random.default_rng(3)
    n = q.n.reshape(nV, nA, 2)
    free = ~q.is_reference.reshape(nV, nA)
    for _ in range(20):
        dphi = rng.normal(size=(nV, nA, 3)) * 1e-3 * free[:, :, None] * np.abs(q.phi).max()
        Ep = E.copy()
        Ep[:, :, :3, :] += dphi[:, :, :, None] * n[:, :, None, :]
        assert objective(Ep) >= J0 * (1 - 1e-9)


# --------------------------------------------------------------------------- infeasible LP

def test_infeasible_lp_names_the_conflicting_groups(faser):
    g = longitudinal_grid(faser, 6, 6)
    with pytest.raises(LPInfeasibleError) as info:
        qlpv.shin_model(g, max_slope={("a11", "V"): 0.0, ("a11", "alpha"): 0.0})
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("lp: infeasible")
    (conflict,) = info.value.conflicts
    kinds = sorted(gid[0] for gid in conflict["groups"])
    assert kinds.count("jacobian") == 2 and "max_slope" in kinds
    assert "Jacobian limit (Eq. 21) at reference" in msg and "max_slope[a11" in msg
    # The two references named do have different a11 (so a constant a11 cannot fit both).
    pts = [gid[1] for gid in conflict["groups"] if gid[0] == "jacobian"]
    a11 = [g.eq_A[g.ref_index[k]][0, 0] for k in pts]
    assert abs(a11[0] - a11[1]) > 1e-3
    # Irreducible: dropping any one group makes the rest feasible.
    lp = _lp_of(g, {("a11", "V"): 0.0, ("a11", "alpha"): 0.0})
    assert not lp.feasible(conflict["groups"])
    for gid in conflict["groups"]:
        assert lp.feasible([h for h in conflict["groups"] if h != gid])


def _lp_of(g, max_slope):
    """The LP of shin_model with the given caps (rebuilt through the public pieces)."""
    from design.numerics import routh_hurwitz as rh
    from design.qlpv.lp import ShinLP
    form = deviation_form(g)
    E_p, n = qlpv.particular_solution(form.f, form.x_tilde1, g.W, g.is_reference)
    from design.qlpv.grid import f_jacobian
    for k in np.nonzero(g.is_reference)[0]:
        E_p[k] = f_jacobian(g, form, k)
    A_p = form.A.copy()
    A_p[:, :, :2] += E_p
    gv = rh.charpoly_coefficient_vectors(A_p, np.c_[n, np.zeros((g.n_points, 2))])
    names, rows, mask, _, _ = qlpv._stability_rows(g, gv, form.ref_index, ~g.is_reference, "certified",
                                                   qlpv.DEFAULT_MARGIN, False)
    return ShinLP(g.shape, g.speeds, g.alphas, A_p, n, gv, g.is_reference, rows, mask, names,
                  max_slope=max_slope, element_floor=qlpv.element_floor(g, form.f))


def test_infeasible_point_rows_are_named_and_really_conflict(faser):
    """A margin no polynomial of the family can meet: the diagnosis names a point and its rows; an
    independent cvxpy model of exactly those rows in (a, b, c, d) = g [1 phi] is infeasible, and irreducible."""
    import cvxpy as cp
    from design.numerics import routh_hurwitz as rh
    margin = 1e5
    g = longitudinal_grid(faser, 3, 3)
    with pytest.raises(LPInfeasibleError) as info:
        qlpv.shin_model(g, margin=margin)
    assert "\n" not in str(info.value) and "rows" in str(info.value)
    c = info.value.conflicts[0]
    assert c["groups"][0][0] == "stability" and c["rows"]
    k = c["points"][0]
    form = deviation_form(g)
    E_p, n = qlpv.particular_solution(form.f, form.x_tilde1, g.W, g.is_reference)
    A_p = form.A[k].copy()
    A_p[:, :2] += E_p[k]
    gk = rh.charpoly_coefficient_vectors(A_p, np.r_[n[k], 0.0, 0.0])
    rows = {"a>1": lambda p: p[0] >= 1 + margin, "b>1": lambda p: p[1] >= 1 + margin,
            "c>0": lambda p: p[2] >= margin, "d>0": lambda p: p[3] >= margin,
            "a>c": lambda p: p[0] - p[2] >= margin, "b>c": lambda p: p[1] - p[2] >= margin}

    def feasible(names):
        phi = cp.Variable(3)
        coef = gk[:, 0] + gk[:, 1:] @ phi
        prob = cp.Problem(cp.Minimize(0), [rows[r](coef) for r in names])
        prob.solve(solver="HIGHS")
        return prob.status == "optimal"

    assert set(c["rows"]) <= set(rows)
    assert not feasible(c["rows"])
    for r in c["rows"]:
        assert feasible([s for s in c["rows"] if s != r])


# --------------------------------------------------------------------------- Lemma 1

def test_common_lyapunov_feasible_case_is_verified():
    rng = np.random.default_rng(4)
    P = np.diag([2.0, 1.0, 0.5, 3.0])
    mats = []
    for _ in range(30):
        Q = np.eye(4) + 0.3 * np.diag(rng.uniform(0, 1, 4))
        S = rng.normal(size=(4, 4))
        mats.append(np.linalg.solve(P, -Q + (S - S.T)))          # A^T P + P A = -2 Q
    out = common_lyapunov(np.array(mats), scaling=None)
    assert out["feasible"] and out["max_eig_lyapunov"] < 0.0


def test_common_lyapunov_infeasible_for_two_faser_jacobians(grid20):
    """No common P for the Jacobians at 15.24 and 17.65 m/s; independent proof: a periodic switching
    between them grows (spectral radius of exp(A1 t1) exp(A2 t2) > 1), impossible with any common P."""
    A1, A2 = grid20.eq_A[0], grid20.eq_A[1]
    out = common_lyapunov(np.array([A1, A2]))
    assert not out["feasible"] and out["t"] > 0.0
    best = 0.0
    for t1 in np.linspace(0.2, 6.0, 30):
        for t2 in np.linspace(0.2, 6.0, 30):
            M = scipy.linalg.expm(A1 * t1) @ scipy.linalg.expm(A2 * t2)
            best = max(best, float(np.abs(np.linalg.eigvals(M)).max()))
    assert best > 1.0


def test_common_lyapunov_reported_for_each_model(shin20, single20, jacobian20):
    r_single = common_lyapunov(single20.A)
    assert not r_single["feasible"] and r_single["n_not_hurwitz"] > 0 and r_single["status"] == "skipped"
    r_jac = common_lyapunov(jacobian20.A)
    assert r_jac["n_distinct"] == 20 and not r_jac["feasible"]


# --------------------------------------------------------------------------- command line

def run_cli(*args):
    """The command as users run it (a subprocess)."""
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "design", "qlpv", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def run_main(capsys, *args):
    """The same entry point in-process (faster); returns (exit code, stdout, stderr)."""
    from design.__main__ import main
    rc = main(["qlpv", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def check_artifact(path, method, nV, nA):
    d = json.loads(path.read_text())
    assert d["method"] == method
    assert d["states"] == ["V", "alpha", "q", "theta"]
    assert d["inputs"] == ["thrust", "elevator", "symmetric_aileron", "symmetric_flap"]
    assert [p["name"] for p in d["parameters"]] == ["V", "alpha"]
    assert [p["unit"] for p in d["parameters"]] == ["m/s", "rad"]
    assert len(d["parameters"][0]["grid"]) == nV and len(d["parameters"][1]["grid"]) == nA
    for key in ("A", "B"):
        assert np.array(d[key]).shape == (nV, nA, 4, 4)
    assert np.array(d["is_reference"]).shape == (nV, nA)
    assert all(isinstance(v, bool) for row in d["is_reference"] for v in row)
    assert np.array(d["reference"]).shape == (nV, nA, 2)
    assert ("A_p" in d) == (method == "shin")
    if method == "shin":
        assert np.array(d["A_p"]).shape == (nV, nA, 4, 4)
    # The reference of a point marked is_reference is the point itself.
    ref = np.array(d["reference"])
    grid = np.stack(np.meshgrid(d["parameters"][0]["grid"], d["parameters"][1]["grid"], indexing="ij"), axis=-1)
    isr = np.array(d["is_reference"])
    assert np.array_equal(ref[isr], grid[isr])
    return d


def test_cli_contract_subprocess(tmp_path):
    out = tmp_path / "q.json"
    res = run_cli("--aircraft", "faser", "--method", "shin", "--grid", "6x5", "-o", str(out),
                  "--plot-dir", str(tmp_path / "plots"), "--quiet")
    assert res.returncode == 0, res.stderr
    check_artifact(out, "shin", 6, 5)
    assert sorted(os.listdir(tmp_path / "plots")) == ["qlpv_a11.png", "qlpv_eigenvalues_shin.png",
                                                      "qlpv_grid_shin.png"]


@pytest.mark.parametrize("method, grid", [("single-reference", (5, 4)), ("jacobian", (4, 6))])
def test_cli_contract_other_methods(tmp_path, capsys, method, grid):
    out = tmp_path / "q.json"
    rc, stdout, err = run_main(capsys, "--method", method, "--grid", f"{grid[0]}x{grid[1]}", "-o", str(out),
                               "--no-plots", "--quiet")
    assert rc == 0, err
    assert f"qlpv {method}" in stdout
    check_artifact(out, method, *grid)


def test_cli_infeasible_lp_exits_nonzero_with_one_line(tmp_path, capsys):
    rc, _, err = run_main(capsys, "--grid", "6x6", "--max-slope", "a11=0", "-o", str(tmp_path / "q.json"),
                          "--no-plots", "--quiet")
    assert rc != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "infeasible" in lines[0] and "Jacobian limit" in lines[0] and "a11" in lines[0]
    assert not (tmp_path / "q.json").exists()


@pytest.mark.parametrize("args, word", [(("--grid", "1x5"), "grid"), (("--max-slope", "a99=1"), "max-slope"),
                                        (("--aircraft", "b777"), "aircraft"),
                                        (("--stability", "/nonexistent.json"), "stability")])
def test_cli_bad_input_one_line(tmp_path, capsys, args, word):
    rc, _, err = run_main(capsys, *args, "--grid", "3x3", "-o", str(tmp_path / "q.json"), "--no-plots", "--quiet") \
        if "--grid" not in args else run_main(capsys, *args, "-o", str(tmp_path / "q.json"), "--no-plots", "--quiet")
    assert rc != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], err
