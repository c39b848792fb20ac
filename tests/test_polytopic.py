"""Theorem 1/2 (design/polytope.py), the LMI synthesis (design/gs_synthesis.py), the maps and the CLI.

The "Must show" items of issue 3:

* the descriptor polytope reproduces the LPV system: max nu-gap <= 1e-6 over
  the full 50 x 50 grid for FASER longitudinal (the CLI and the benchmark do
  the full grid for every case; here the other three cases use 15 x 15 to
  keep the suite fast);
* the state-space polytope has interior nu-gap > 0 (and 0 at the vertices);
* the LTI model's nu-gap is 0 at its design point and grows away from it;
* GS-dsc stabilises the LPV system at every point of a 50 x 50 grid
  (closed-loop eigenvalues), with a positive stability margin and nu-gap < b;
* infeasible LMIs, failed assumptions and regions outside the data: one-line errors.

Independent truths: closed-loop eigenvalues, the Lyapunov inequality (15)
re-evaluated at interior points with numpy, the LMIs re-evaluated at the
vertices, and an evaluation of F(theta) from the JSON artifact alone.
"""
import io
import itertools
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from design.__main__ import main as design_main
from design.polytopic.synthesis import LMIInfeasibleError, SynthesisError, synthesize_gain_scheduled
from design.numerics.nugap import nugap, stability_margin
from design.polytopic.polytope import (DescriptorLPV, PolytopeError, SchedulingParameter, Theorem1AssumptionError,
                             descriptor_polytope, vertex_weights, vertices)
from design.polytopic.design import build_design
from design.polytopic.maps import (compute_maps, full_state_realisation, initial_responses, map_grid,
                                   summarize_maps)


@pytest.fixture(scope="module")
def designs(faser):
    out = {}
    for aircraft in ("faser", "b747"):
        for axis in ("longitudinal", "lateral"):
            out[aircraft, axis] = build_design(aircraft, axis, model=faser if aircraft == "faser" else None)
    return out


def gap(design, kind, theta):
    P = full_state_realisation(*design.plant(theta), "LPV")
    return nugap(full_state_realisation(*design.design_model(kind, theta), kind), P)


# ------------------------------------------------------------------ Theorem 1
def _synthetic_lpv(g=3):
    """E, A, B multi-affine in f_j with nonlinear monotone f_j (exp, 1/x, x^3): exact for Theorem 1."""
    params = [SchedulingParameter("a", 0.0, 1.0, math.exp, "exp(a)"),
              SchedulingParameter("b", 1.0, 3.0, lambda x: 1.0 / x, "1/b"),
              SchedulingParameter("c", 0.5, 2.0, lambda x: x ** 3, "c^3")][:g]
    rng = np.random.default_rng(5)
    n, m = 3, 3
    terms = {S: (rng.normal(size=(n, n)) * 0.2, rng.normal(size=(n, n)) * 0.3, rng.normal(size=(n, m)) * 0.3)
             for r in range(g + 1) for S in itertools.combinations(range(g), r)}

    def matrices(theta):
        f = [p.f(t) for p, t in zip(params, theta)]
        E, A, B = np.eye(n) * 3.0, np.eye(n) * 0.5, np.eye(n)
        for S, (e, a, b) in terms.items():
            w = math.prod(f[j] for j in S)
            E, A, B = E + w * e, A + w * a, B + w * b
        return E, A, B
    return DescriptorLPV(matrices, params)


def test_theorem1_reproduces_a_multiaffine_system_exactly():
    lpv = _synthetic_lpv(3)
    poly = descriptor_polytope(lpv)
    assert poly.n_vertices == 8
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta = [p.lower + rng.random() * (p.upper - p.lower) for p in lpv.parameters]
        w = vertex_weights(lpv.parameters, theta)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0, abs=1e-14)
        for got, want in zip(poly.matrices(theta), lpv(theta)):
            assert np.allclose(got, want, rtol=1e-12, atol=1e-12)


def test_vertex_order_is_the_papers():
    p = (SchedulingParameter("H", 1000, 7000, lambda h: -h), SchedulingParameter("V", 50, 150, lambda v: v))
    assert vertices(p).tolist() == [[1000, 50], [1000, 150], [7000, 50], [7000, 150]]
    w = vertex_weights(p, [1000, 150])
    assert w.tolist() == [0.0, 1.0, 0.0, 0.0]


def test_theorem1_assumption_errors_name_what_fails():
    def one_param(f, lo, hi, entry):
        P = [SchedulingParameter("t", lo, hi, f, "f(t)")]
        return DescriptorLPV(lambda th: (np.eye(2), np.array([[entry(th[0]), 1.0], [0.0, -1.0]]), np.ones((2, 1))), P)
    with pytest.raises(Theorem1AssumptionError, match=r"\(a1-i\) fails: A\(theta\) is not affine in f\(t\) "
                                                     r"\(parameter t\).*entry \(1, 1\)") as e:
        descriptor_polytope(one_param(lambda t: t, 0.0, 2.0, lambda t: t * t))
    assert "\n" not in str(e.value)
    with pytest.raises(Theorem1AssumptionError, match=r"\(a1-ii\) fails: f\(t\) takes the same value"):
        descriptor_polytope(one_param(math.cos, -1.0, 1.0, math.cos))
    # f = t^2 on [-1, 2]: (a1-i), (a1-ii) hold but the weights go negative (Eq. 7; the paper's A.3 overlooks it)
    with pytest.raises(Theorem1AssumptionError, match=r"Eq\. \(7\) fails: a weight of f\(t\) is negative"):
        descriptor_polytope(one_param(lambda t: t * t, -1.0, 2.0, lambda t: t * t))
    singular = DescriptorLPV(lambda th: (np.diag([1.0, th[0] - 1.0]), -np.eye(2), np.ones((2, 1))),
                             [SchedulingParameter("t", 0.0, 1.0, lambda t: t, "t")])
    with pytest.raises(Theorem1AssumptionError, match=r"E\(theta\) is singular at t = 1"):
        descriptor_polytope(singular)
    with pytest.raises(PolytopeError, match="lower bound 2 must be below upper bound 1"):
        SchedulingParameter("t", 2, 1, lambda t: t)
    with pytest.raises(PolytopeError, match="theta: expected 1 values"):
        singular([0.5, 0.5])


# ----------------------------------------------------- the three design models
def test_descriptor_polytope_reproduces_the_lpv_system(designs):
    worst = {}
    for key, d in designs.items():
        n = 50 if key == ("faser", "longitudinal") else 15
        H, V = map_grid(d.region, n)
        worst[key] = max(gap(d, "DSC", np.array([h, v])) for h in H for v in V)
    assert max(worst.values()) <= 1e-6, worst


def test_state_space_polytope_is_exact_only_at_the_vertices(designs):
    for key, d in designs.items():
        for v in vertices(d.ss.parameters):
            assert gap(d, "SS", v) < 1e-9
        H, V = map_grid(d.region, 7)
        interior = max(gap(d, "SS", np.array([h, v])) for h in H[1:-1] for v in V[1:-1])
        assert interior > 1e-3, (key, interior)


def test_lti_nugap_grows_away_from_its_design_point(designs):
    for key, d in designs.items():
        h0, v0 = d.lti_point
        assert gap(d, "LTI", np.array([h0, v0])) < 1e-9
        r = d.region
        far = (r.h_min if h0 == r.h_max else r.h_max, r.v_max if v0 == r.v_min else r.v_min)
        for end in (far, (h0, far[1]), (far[0], v0)):           # diagonal and the two edges
            path = [np.array([h0 + s * (end[0] - h0), v0 + s * (end[1] - v0)]) for s in np.linspace(0, 1, 9)]
            gaps = [gap(d, "LTI", th) for th in path]
            assert all(b >= a - 1e-9 for a, b in zip(gaps, gaps[1:])), (key, end, gaps)
        assert gap(d, "LTI", np.array(far)) > 0.1


# --------------------------------------------------------------- the controllers
def test_gs_dsc_stabilises_every_point_of_a_50x50_grid(designs):
    for key, d in designs.items():
        H, V = map_grid(d.region, 50)
        worst = -np.inf
        for h in H:
            for v in V:
                th = np.array([h, v])
                A, B = d.plant(th)
                worst = max(worst, np.linalg.eigvals(A - B @ d.gain("DSC", th)).real.max())
        assert worst < 0, key


def test_gain_of_eq23_is_theorem2s_transform_and_gives_the_same_closed_loop(designs):
    d = designs["b747", "longitudinal"]
    ctrl = d.controllers["DSC"]
    th = np.array([8000.0, 231.0])
    F = d.gain("DSC", th)
    Ft = ctrl.transformed_gain(th)
    assert np.allclose(F, d.Tu(th) @ Ft @ np.linalg.inv(d.Tx(th)), rtol=1e-12)
    E, A, B = d.lpv(th)
    Et, At, Bt = d.transformed(th)
    e1 = np.sort_complex(np.linalg.eigvals(np.linalg.solve(E, A - B @ F)))
    e2 = np.sort_complex(np.linalg.eigvals(np.linalg.solve(Et, At - Bt @ Ft)))
    assert np.allclose(e1, e2, rtol=1e-9, atol=1e-12)


def test_lmis_and_the_lyapunov_inequality_hold(designs):
    """Re-evaluate LMIs (21)-(22) at the vertices and Eq. (15) inside the box, independently of the module."""
    for key, d in designs.items():
        for kind in ("DSC", "SS"):
            ctrl = d.controllers[kind]
            poly, X, M = ctrl.polytope, ctrl.X, ctrl.M
            n, m = X.shape[0], M.shape[1]
            Q, Rm = 0.1 * np.eye(n), np.eye(m)
            assert np.linalg.eigvalsh(X).min() > 0
            for i in range(poly.n_vertices):       # Eq. (17), the un-Schur'ed form of (21)
                G = poly.A[i] @ X @ poly.E[i].T - poly.B[i] @ M[i]
                L = G + G.T + poly.E[i] @ X @ Q @ X @ poly.E[i].T + M[i].T @ Rm @ M[i]
                assert np.linalg.eigvalsh(L).max() < 0
            P = np.linalg.inv(X)
            rng = np.random.default_rng(1)
            for _ in range(30):
                th = np.array([p.lower + rng.random() * (p.upper - p.lower) for p in poly.parameters])
                E, A, B = poly.matrices(th)
                Ft = ctrl.transformed_gain(th)
                Acl = np.linalg.solve(E, A - B @ Ft)
                lyap = Acl.T @ P + P @ Acl + Q + Ft.T @ Rm @ Ft
                assert np.linalg.eigvalsh(0.5 * (lyap + lyap.T)).max() < 0, (key, kind)


def test_infeasible_lmi_is_a_one_line_error():
    # an unstable mode that no input reaches: no X, M_i can exist
    P = (SchedulingParameter("t", 0.0, 1.0, lambda t: t, "t"),)
    lpv = DescriptorLPV(lambda th: (np.eye(2), np.array([[1.0 + th[0], 0.0], [0.0, -1.0]]), np.array([[0.0], [1.0]])), P)
    with pytest.raises(LMIInfeasibleError, match=r"GS: LMIs \(21\)-\(22\) are infeasible over the 2 vertices") as e:
        synthesize_gain_scheduled(descriptor_polytope(lpv), 0.1, 1.0)
    assert "\n" not in str(e.value)
    with pytest.raises(SynthesisError, match="Q: must be 2 x 2"):
        synthesize_gain_scheduled(descriptor_polytope(lpv), np.eye(3), 1.0)


def test_theorem1_for_more_parameters_feeds_the_synthesis():
    lpv = _synthetic_lpv(3)
    poly = descriptor_polytope(lpv)
    assert max(np.linalg.eigvals(np.linalg.solve(poly.E[i], poly.A[i])).real.max() for i in range(8)) > 0
    ctrl = synthesize_gain_scheduled(poly, 0.1, 1.0, name="g3")
    assert ctrl.M.shape == (8, 3, 3)
    rng = np.random.default_rng(2)
    for _ in range(50):          # closed loop of the (exact) polytope = the LPV system, anywhere in the box
        th = [p.lower + rng.random() * (p.upper - p.lower) for p in lpv.parameters]
        E, A, B = lpv(th)
        assert np.linalg.eigvals(np.linalg.solve(E, A - B @ ctrl.gain(th))).real.max() < 0


# ------------------------------------------------------------ maps and responses
def test_maps_margins_and_robust_stability(designs):
    d = designs["faser", "longitudinal"]
    maps = compute_maps(d, n=6, progress=False)
    s = summarize_maps(maps)
    assert s["DSC"]["max_nugap"] <= 1e-6
    assert s["DSC"]["min_margin_lpv"] > 0 and s["DSC"]["robust_stability_paper_fraction"] == 1.0
    assert s["DSC"]["robust_stability_vinnicombe_fraction"] == 1.0
    assert s["SS"]["max_nugap"] > 1e-3 and s["LTI"]["max_nugap"] > s["SS"]["max_nugap"]
    # margins are what stability_margin gives at a grid point
    i, j = 2, 3
    th = np.array([maps["H"][i], maps["V"][j]])
    b = stability_margin(full_state_realisation(*d.plant(th), "P"), d.gain("SS", th))
    assert maps["margin_lpv"]["SS"][i, j] == pytest.approx(b, rel=1e-12)
    assert np.all((maps["margin_lpv"]["DSC"] > 0) & (maps["margin_lpv"]["DSC"] <= 1))


def test_responses_agree_only_for_the_exact_model(designs):
    for key in (("faser", "longitudinal"), ("b747", "lateral")):
        r = initial_responses(designs[key])
        diff = {k: np.abs(r[k]["lpv"] - r[k]["design"]).max() / np.abs(r[k]["lpv"]).max() for k in ("LTI", "SS", "DSC")}
        assert diff["DSC"] < 1e-9, (key, diff)
        assert diff["SS"] > 1e-5 and diff["LTI"] > 1e-3, (key, diff)
        assert np.abs(r["DSC"]["lpv"][-1]).max() < 0.05 * np.abs(r["DSC"]["lpv"][0]).max()   # decays


# ------------------------------------------------------------------- the CLI
def _isa_density(H, c):
    """rho(H) from the artifact's constants only (an implementation independent of models/atmosphere.py)."""
    Hg = c["r0_m"] * H / (c["r0_m"] + H)
    T0, p0, L, g0, R = c["T0_K"], c["p0_Pa"], c["L_K_m"], c["g0_m_s2"], c["R_J_kgK"]
    if Hg <= 11000.0:
        T = T0 + L * Hg
        p = p0 * (T / T0) ** (-g0 / (L * R))
    else:
        T = T0 + L * 11000.0
        p = p0 * (T / T0) ** (-g0 / (L * R)) * math.exp(-g0 * (Hg - 11000.0) / (R * T))
    return p / (R * T)


def _gain_from_artifact(art, axis, H, V):
    """Eq. (23) from the JSON alone."""
    ax = art["axes"][axis]
    c = art["weights"]["isa"]["constants"]
    f = [_isa_density(H, c), V]
    phis = []
    for p, val in zip(art["parameters"], f):
        lo = (p["f_upper"] - val) / (p["f_upper"] - p["f_lower"])
        phis.append((lo, 1.0 - lo))
    alpha = [phis[0][i >> 1] * phis[1][i & 1] for i in range(4)]
    E = sum(a * np.array(vm["E"]) for a, vm in zip(alpha, ax["vertex_models"]))
    M = sum(a * np.array(Mi) for a, Mi in zip(alpha, ax["gs_dsc"]["M"]))
    X = np.array(ax["gs_dsc"]["X"])
    Tx = np.diag([V ** k for k in ax["transformation"]["Tx_V_exponents"]])
    Tu = np.diag([V ** k for k in ax["transformation"]["Tu_V_exponents"]])
    return Tu @ M @ np.linalg.inv(E).T @ np.linalg.inv(X) @ np.linalg.inv(Tx)


def test_cli_artifact_lets_f_be_evaluated_without_the_project(tmp_path, designs):
    path = tmp_path / "faser.json"
    with redirect_stdout(io.StringIO()):
        assert design_main(["polytopic", "--aircraft", "faser", "--grid", "0", "-o", str(path)]) == 0
    art = json.loads(path.read_text())
    assert art["format"] == "fujimori-polytopic-gs" and art["version"] == 1
    assert art["region"] == {"H_m": [0.0, 3000.0], "V_m_s": [15.0, 34.0]}
    for axis in ("longitudinal", "lateral"):
        for chk in art["axes"][axis]["check_values"]:
            F = _gain_from_artifact(art, axis, *chk["theta"])
            assert np.allclose(F, chk["F"], rtol=1e-9, atol=1e-12)
        # and the gain stabilises the project's LPV plant at an arbitrary point
        th = np.array([1234.0, 27.7])
        A, B = designs["faser", axis].plant(th)
        assert np.linalg.eigvals(A - B @ _gain_from_artifact(art, axis, *th)).real.max() < 0


def test_cli_region_outside_the_data_exits_2_with_one_line(tmp_path):
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = design_main(["polytopic", "--aircraft", "b747", "--v-min", "150", "--grid", "0",
                          "-o", str(tmp_path / "x.json")])
    assert rc == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and "outside the B747 data" in lines[0]
    assert not (tmp_path / "x.json").exists()


def test_centre_weights_option_keeps_exactness_and_raises_the_margin(designs):
    """R = 1 on u~ = V delta_e weighs the elevator by V^2; weights on (x, u) at the centre give a sturdier GS-dsc."""
    base = designs["b747", "longitudinal"]
    alt = build_design("b747", "longitudinal", dsc_weights="centre")
    H, V = map_grid(alt.region, 5)
    b_base, b_alt = [], []
    for h in H:
        for v in V:
            th = np.array([h, v])
            P = full_state_realisation(*alt.plant(th), "LPV")
            b_base.append(stability_margin(P, base.gain("DSC", th)))
            b_alt.append(stability_margin(P, alt.gain("DSC", th)))
    assert min(b_alt) > 5 * min(b_base) > 0
    with pytest.raises(ValueError, match="dsc_weights: must be one of"):
        build_design("b747", "longitudinal", dsc_weights="bogus")


def test_gain_outside_the_region_is_refused(designs):
    d = designs["faser", "longitudinal"]
    with pytest.raises(PolytopeError, match=r"theta: V = 40 m/s is outside the box \[15, 34\]"):
        d.gain("DSC", np.array([1000.0, 40.0]))


def test_lpv_model_error_against_the_nonlinear_model(designs, faser):
    """The frozen-derivative LPV system equals the trimmed Jacobian at its reference only (reported, not hidden)."""
    from design.polytopic.design import jacobian_nugaps
    rows = jacobian_nugaps(designs["faser", "longitudinal"], faser)
    assert rows[0]["nugap"] < 1e-8                       # the centre is the reference trim
    assert min(r["nugap"] for r in rows[1:]) > 0.01       # the corners are not
