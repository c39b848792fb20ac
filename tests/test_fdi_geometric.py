"""Geometric LPV FDI filter bank: model files, subspace algorithms, LMI design, decoupling in simulation.

Truths used here do not come from the code under test: hand derivations of
the paper's Appendix A example, random models built with a known W*/S* in
hidden coordinates (design.fdi.examples.random_solvable_model), simulation of
plant + filters with scipy solve_ivp at tight tolerances, eigenvalues.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from design.fdi import geometric as fg
from design.fdi import subspaces as ss
from design.__main__ import main as design_main
from design.fdi.affine_lpv import ModelFileError, affine_eval, box_vertices, validate_model_dict
from design.fdi.examples import (APPENDIX_MODEL_PATH, PRINTED_D0, appendix_model, box_trajectory,
                                 paper_gain_filters, printed_appendix_filters, random_solvable_model,
                                 simulate_open_loop, smooth_signal)
from design.fdi.filter_bank import FilterBank, FilterBankFileError, filter_bank_rhs

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
E = np.eye(3)


@pytest.fixture(scope="module")
def appendix():
    return appendix_model()


@pytest.fixture(scope="module")
def appendix_bank(appendix):
    designs = fg.design_filter_bank(appendix, decay_rate=0.5, progress=False)
    return designs, fg.bank_to_dict(designs, appendix, {"decay_rate": 0.5})


# ------------------------------------------------------------------ model files

def appendix_dict():
    with open(APPENDIX_MODEL_PATH) as fh:
        return json.load(fh)


def test_appendix_file_loads(appendix):
    assert appendix.A.shape == (2, 3, 3) and appendix.B.shape == (2, 3, 2) and appendix.C.shape == (2, 3)
    assert [f.name for f in appendix.faults] == ["f1", "f2"]
    assert np.allclose(appendix.A_at([0.3]), [[-2, 0, 0], [0, -0.7, 0.5], [0, 0.8, -1]])
    assert "003_e650e4efadef59ba" in appendix.description and "Appendix A" in appendix.description


def _mutate(fn):
    d = appendix_dict()
    fn(d)
    return d


MALFORMED = [
    ("missing parameters", lambda d: d.pop("parameters"), r"^parameters: missing key"),
    ("missing states", lambda d: d.pop("states"), r"^states: missing key"),
    ("missing A", lambda d: d.pop("A"), r"^A: missing key"),
    ("missing C", lambda d: d.pop("C"), r"^C: missing key"),
    ("missing faults", lambda d: d.pop("faults"), r"^faults: missing key"),
    ("missing L", lambda d: d["faults"][1].pop("L"), r"^faults\[1\]\.L: missing key"),
    ("missing max", lambda d: d["parameters"][0].pop("max"), r"^parameters\[0\]\.max: missing key"),
    ("A term wrong shape", lambda d: d["A"][1].pop(), r"^A\[1\]: expected a 3 x 3 matrix"),
    ("B wrong width", lambda d: [row.append(0.0) for row in d["B"][0]], r"^B\[0\]: expected a 3 x 2 matrix"),
    ("C wrong shape", lambda d: d["C"].pop(), r"^C: expected a 2 x 3 matrix"),
    ("A three terms (non-affine)", lambda d: d["A"].append(d["A"][1]), r"^A: expected 2 affine terms.*got 3"),
    ("B one term", lambda d: d["B"].pop(), r"^B: expected 2 affine terms.*got 1"),
    ("L three terms", lambda d: d["faults"][0]["L"].append(d["faults"][0]["L"][1]),
     r"^faults\[0\]\.L: expected 2 affine terms"),
    ("L terms of different width", lambda d: d["faults"][0]["L"].__setitem__(1, [[0, 0], [0, 0], [0, 0]]),
     r"^faults\[0\]\.L\[1\]: expected a 3 x 1 matrix"),
    ("NaN in C", lambda d: d["C"][0].__setitem__(1, float("nan")), r"^C: entry \[0\]\[1\] is nan"),
    ("inf in A", lambda d: d["A"][1][2].__setitem__(0, float("inf")), r"^A\[1\]: entry \[2\]\[0\] is inf"),
    ("NaN range", lambda d: d["parameters"][0].__setitem__("min", float("nan")), r"^parameters\[0\]\.min: expected a finite"),
    ("inverted range", lambda d: d["parameters"][0].update(min=2.0), r"^parameters\[0\] \(rho\): min 2.0 must be less"),
    ("string in matrix", lambda d: d["A"][0][0].__setitem__(0, "x"), r"^A\[0\]: not a numeric matrix"),
    ("duplicate states", lambda d: d.__setitem__("states", ["x1", "x1", "x3"]), r"^states: duplicate names"),
    ("duplicate faults", lambda d: d["faults"][1].update(name="f1"), r"^faults: duplicate names"),
    ("zero fault", lambda d: d["faults"][0].update(L=[[[0], [0], [0]], [[0], [0], [0]]]), r"^faults\[0\]\.L \(f1\): the fault direction is zero"),
    ("D wrong shape", lambda d: d.__setitem__("D", [[0, 0]]), r"^D: expected a 2 x 2 matrix"),
    ("no faults", lambda d: d.__setitem__("faults", []), r"^faults: expected a non-empty list"),
    ("reference_rho outside", lambda d: d.__setitem__("reference_rho", [2.0]),
     r"^reference_rho: rho = 2.0 is outside \[0.0, 1.0\]"),
    ("reference_rho length", lambda d: d.__setitem__("reference_rho", [0.1, 0.2]),
     r"^reference_rho: expected a list of 1 finite numbers"),
]


@pytest.mark.parametrize("name,mutate,pattern", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_model_is_rejected_with_one_line_naming_the_key(name, mutate, pattern):
    with pytest.raises(ModelFileError, match=pattern) as err:
        validate_model_dict(_mutate(mutate))
    assert "\n" not in str(err.value)


def test_malformed_files_through_the_cli(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_mutate(lambda d: d["A"].append(d["A"][1]))))
    out = tmp_path / "f.json"
    assert design_main(["fdi", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("python -m design fdi: A: expected 2 affine terms")
    assert not out.exists()
    bad.write_text('{"parameters": [ NaN')
    assert design_main(["fdi", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not valid JSON" in err
    bad.write_text(json.dumps(_mutate(lambda d: d["C"][0].__setitem__(0, float("nan")))))   # JSON NaN literal
    assert design_main(["fdi", str(bad), "-o", str(out)]) == 2
    assert "C: entry [0][0] is nan" in capsys.readouterr().err


# ------------------------------------------------------------------ Appendix A

def test_appendix_subspaces_match_eq_34_and_hand_derivation(appendix):
    """W_i* = L_i (no L_i in Ker C), S_2* = W_2* + Ker C = span{e2, e3} (Eq. 34), S_1* = span e1."""
    a1, a2 = fg.isolation_analysis(appendix)        # filters detecting f1 (blind to f2) and f2
    assert a1.fault == "f1" and a2.fault == "f2"
    assert ss.equal(a1.W_star, E[:, [1]]) and ss.equal(a1.S_star, E[:, [1, 2]])     # S_2* of the paper
    assert ss.equal(a2.W_star, E[:, [0]]) and ss.equal(a2.S_star, E[:, [0]])        # S_1* of the paper
    assert a1.solvable and a2.solvable
    # PVUOSA history: S^0 = W* + Ker C is already the fixed point for S_2*, and shrinks for S_1*
    _, dims2 = fg.pvuosa(appendix.A, appendix.C, E[:, [1]], return_history=True)
    _, dims1 = fg.pvuosa(appendix.A, appendix.C, E[:, [0]], return_history=True)
    assert dims2[0] == 2 and dims2[-1] == 2 and dims1[0] == 2 and dims1[-1] == 1


def test_appendix_eq_32_taken_literally_does_not_give_eq_34(appendix):
    """Eq. 32 iterates from W_2* instead of S^0 = W_2* + Ker C (Proposition 3); literally it gives span e2."""
    A, C = appendix.A, appendix.C
    W2 = E[:, [1]]
    ker_c = ss.kernel(C)
    literal = ss.subspace_sum(W2, ss.intersection(ss.intersection(ss.inverse_image(A[0], W2), ker_c),
                                                  ss.intersection(ss.inverse_image(A[1], W2), ker_c)))
    assert ss.equal(literal, W2)
    assert not ss.equal(literal, fg.pvuosa(A, C, W2))
    assert ss.equal(fg.pvuosa(A, C, W2), E[:, [1, 2]])


def test_appendix_P_H_M_match_eqs_35_to_42(appendix):
    """The printed P_i (35), Vbar_i (40), H_i (41), M_i (42) are right: the algorithm gives them exactly."""
    designs = {a.fault: fg.quotient_pieces(appendix, a) for a in fg.isolation_analysis(appendix)}
    paper_w1, paper_w2 = designs["f2"], designs["f1"]     # paper's filter 1 is blind to f1
    assert np.allclose(paper_w1.P, [[0, 1, 0], [0, 0, 1]]) and np.allclose(paper_w2.P, [[1, 0, 0]])
    assert np.allclose(paper_w1.H, [[0, 1]]) and np.allclose(paper_w2.H, [[1, 0]])
    assert np.allclose(paper_w1.M, [[1, 0]]) and np.allclose(paper_w2.M, [[1]])
    assert np.allclose(paper_w1.H @ appendix.C, [[0, 1, 0]]) and np.allclose(paper_w2.H @ appendix.C, [[1, 0, 0]])
    # the quotient maps P (A_j + D0_j C) P^T
    assert np.allclose(paper_w1.A0, [[[-1, 0.5], [0.5, -1]], [[1, 0], [1, 0]]])
    assert np.allclose(paper_w2.A0, [[[-2]], [[0]]])


def _invariant(A, D, C, S):
    return all(ss.contains(S, ss.apply(Al + Dl @ C, S)) for Al, Dl in zip(A, D))


def test_appendix_printed_D0_gains(appendix):
    """Eq. 38: the printed D0^1 and (read affinely) D0^2 make S_1*, S_2* invariant; the text around them is not right."""
    A, C = appendix.A, appendix.C
    D01 = np.array(PRINTED_D0["w1"], float)
    D02 = np.array(PRINTED_D0["w2"], float)
    assert _invariant(A, D01, C, E[:, [0]]) and _invariant(A, D02, C, E[:, [1, 2]])
    # "D_00^1(1,2) = 0 ... all the others arbitrary" is wrong: the constrained entries are (2,1) and (3,1)
    free = np.zeros((2, 3, 2))
    free[:, 0, 1] = 7.0                     # entry (1,2) arbitrary: still invariant
    free[:, 0, 0] = -3.0
    assert _invariant(A, free, C, E[:, [0]])
    bad = np.zeros((2, 3, 2))
    bad[0, 1, 0] = 1.0                      # entry (2,1) nonzero: invariance lost
    assert not _invariant(A, bad, C, E[:, [0]])
    # "specify A_j + D_0j^1 C = 0" is impossible: the third column of C is zero
    D_ls = -A[0] @ np.linalg.pinv(C)
    assert np.linalg.norm(A[0] + D_ls @ C) == pytest.approx(np.linalg.norm(A[0][:, 2]))
    assert np.linalg.norm(A[0][:, 2]) > 1.0
    # our minimum-norm D0 differs from the printed one only in its S*-part: P D0 agrees
    designs = {a.fault: fg.quotient_pieces(appendix, a) for a in fg.isolation_analysis(appendix)}
    assert np.allclose(designs["f2"].P @ D01, designs["f2"].P @ designs["f2"].D0)
    assert np.allclose(designs["f1"].P @ D02, designs["f1"].P @ designs["f1"].D0)


def test_appendix_printed_D1_is_valid_and_eq_48_is_not(appendix):
    """Eq. 47 gains stabilise; assembling them gives filters that differ from the printed Eq. 48."""
    pg = {d.fault: d for d in paper_gain_filters(appendix)}
    printed = {f["fault"]: f for f in printed_appendix_filters()["filters"]}
    w1, w2 = pg["f2"], pg["f1"]
    # D1^1 cancels the rho-term of A0: N_1 is constant and Hurwitz
    assert np.allclose(w1.N[1], 0) and np.allclose(w1.N[0], [[-0.4407, 0.5], [-0.5932, -1.0]])
    assert np.all(np.linalg.eigvals(w1.N[0]).real < -0.7)
    assert np.allclose(w2.N, [[[-3.5]], [[0.0]]])
    # right in Eq. 48: N_2, F_1, F_2, M_i, H_i
    assert np.allclose(printed["f1"]["N"], w2.N)
    assert np.allclose(printed["f2"]["F"], w1.F) and np.allclose(printed["f1"]["F"], w2.F)
    # wrong in Eq. 48: N_1 (first column is D1 instead of A0 + D1 M), G_1 (D1 in the y1 column
    # instead of the y2 column), G_2 (sign: the filter needs +[1.5 0] y, i.e. G_2 = [-1.5 0])
    assert not np.allclose(printed["f2"]["N"], w1.N)
    assert np.allclose(np.array(printed["f2"]["N"])[:, :, 0], w1.D1[:, :, 0])
    assert not np.allclose(printed["f2"]["G"], w1.G)
    assert np.allclose(np.array(printed["f2"]["G"])[:, :, 0], w1.G[:, :, 1])
    assert np.allclose(np.array(printed["f1"]["G"]), -w2.G)
    # and the printed N_1 is not even Hurwitz at rho = 0 (det < 0)
    assert np.max(np.linalg.eigvals(np.array(printed["f2"]["N"])[0]).real) > 0


def _simulate_cases(model, bank, seed=0, t_end=20.0, amplitude=1.0):
    """Simulations with no fault and with each fault alone (same inputs and rho(t)); returns dict case -> sim."""
    rng = np.random.default_rng(seed)
    rho = box_trajectory(rng, model.rho_min, model.rho_max)
    u = smooth_signal(rng, len(model.inputs))
    widths = [f.L.shape[2] for f in model.faults]
    fault_sig = smooth_signal(rng, sum(widths), amplitude)
    sims = {"none": simulate_open_loop(model, bank, t_end, rho, u, lambda t: np.zeros(sum(widths)))}
    start = np.cumsum([0] + widths)
    for j, f in enumerate(model.faults):
        def v(t, j=j):
            out = np.zeros(sum(widths))
            out[start[j]:start[j + 1]] = 0.5 + fault_sig(t)[start[j]:start[j + 1]]
            return out
        sims[f.name] = simulate_open_loop(model, bank, t_end, rho, u, v)
    return sims


def _leakage_table(model, bank, sims):
    """Relative leakage of each residual to each other fault and the size of its response to its own fault."""
    fb = FilterBank(bank)
    table = {}
    for k, name in enumerate(fb.faults):
        sl = fb.residual_slices[k]
        own = np.abs(sims[name]["r"][:, sl] - sims["none"]["r"][:, sl]).max()
        free = np.abs(sims["none"]["r"][:, sl]).max()
        leak = max(np.abs(sims[g.name]["r"][:, sl] - sims["none"]["r"][:, sl]).max()
                   for g in model.faults if g.name != name)
        table[name] = {"own": own, "leak": leak / own, "fault_free": free / own}
    return table


def test_appendix_decoupling_in_simulation_printed_vs_algorithm(appendix, appendix_bank):
    """Simulated with rho(t) sweeping [0, 1]: the designed bank and the corrected Eq. 48 decouple; Eq. 48 as printed does not."""
    _, bank = appendix_bank
    ours = _leakage_table(appendix, bank, _simulate_cases(appendix, bank, t_end=10.0))
    for name, row in ours.items():
        assert row["leak"] <= 1e-8 and row["fault_free"] <= 1e-8 and row["own"] > 0.1, (name, row)
    corrected = paper_gain_filters(appendix)
    for d in corrected:
        d.X = np.eye(d.order)
    cbank = fg.bank_to_dict(corrected, appendix)
    fixed = _leakage_table(appendix, cbank, _simulate_cases(appendix, cbank, t_end=10.0))
    for name, row in fixed.items():
        assert row["leak"] <= 1e-8 and row["fault_free"] <= 1e-8, (name, row)
    printed = printed_appendix_filters()
    bad = _leakage_table(appendix, printed, _simulate_cases(appendix, printed, t_end=10.0))
    assert bad["f2"]["leak"] > 1e-2           # printed w_1 (for f2) responds to f1
    assert bad["f2"]["fault_free"] > 1e-1     # ... and to the inputs with no fault at all
    assert bad["f1"]["fault_free"] > 1e-1     # printed w_2: wrong sign of G, nonzero without faults


def test_appendix_designed_bank_checks(appendix_bank, appendix):
    designs, bank = appendix_bank
    for d, f in zip(designs, bank["filters"]):
        N = np.array(f["N"])
        X = np.array(f["X"])
        assert np.all(np.linalg.eigvalsh(X) > 0)
        for rho in box_vertices(appendix.rho_min, appendix.rho_max):
            Nv = affine_eval(N, rho)
            assert np.max(np.linalg.eigvals(Nv).real) < -0.5 + 1e-6
            assert np.max(np.linalg.eigvalsh(Nv.T @ X + X @ Nv + 2 * 0.5 * X)) < 0
        for rho in np.linspace(0, 1, 101):
            assert np.max(np.linalg.eigvals(affine_eval(N, [rho])).real) < -0.5 + 1e-6
    # D1 of the f2 filter cancels the rho-term of A0 exactly as the paper's Eq. 47 does
    assert np.allclose(designs[1].D1[1], [[-1.0], [-1.0]], atol=1e-6)
    assert np.allclose(designs[1].N[1], 0, atol=1e-6)


# ------------------------------------------------------------------ random solvable models

RANDOM_CASES = [(1, 0, (2, 1)), (3, 1, (2, 1)), (2, 2, (1, 1, 1))]


@pytest.fixture(scope="module", params=RANDOM_CASES, ids=[f"N{c[0]}-seed{c[1]}-faults{len(c[2])}" for c in RANDOM_CASES])
def random_case(request):
    n_par, seed, dims = request.param
    model, truth = random_solvable_model(n_par, seed, fault_dims=dims)
    designs = fg.design_filter_bank(model, decay_rate=0.5, progress=False)
    return model, truth, designs, fg.bank_to_dict(designs, model, {"decay_rate": 0.5})


def test_random_model_subspaces_equal_the_constructed_answer(random_case):
    model, truth, designs, _ = random_case
    for d in designs:
        assert ss.equal(d.W_star, truth["W_star"][d.fault])
        assert ss.equal(d.S_star, truth["S_star"][d.fault])


def test_random_model_invariance_properties_of_S_star(random_case):
    model, _, designs, _ = random_case
    ker_c = ss.kernel(model.C)
    spaces = {f.name: fg.fault_subspace(f.L) for f in model.faults}
    for d in designs:
        W, S = d.W_star, d.S_star
        Lbar = ss.subspace_sum(*[spaces[o] for o in d.insensitive_to])
        assert ss.contains(W, Lbar) and ss.contains(S, W)
        # W* is parameter-varying (C, A)-invariant: A_l (W ∩ Ker C) ⊆ W for every l
        assert all(ss.contains(W, ss.apply(Al, ss.intersection(W, ker_c))) for Al in model.A)
        # S* is a fixed point of PVUOSA and is made invariant by D0(rho) at every rho
        fixed = ss.subspace_sum(W, ss.intersection(*[ss.inverse_image(Al, S) for Al in model.A], ker_c))
        assert ss.equal(fixed, S)
        assert _invariant(model.A, d.D0, model.C, S)
        rng = np.random.default_rng(0)
        for rho in model.rho_min + rng.random((5, model.n_parameters)) * (model.rho_max - model.rho_min):
            Acl = model.A_at(rho) + affine_eval(d.D0, rho) @ model.C
            assert np.linalg.norm(d.P @ Acl @ S) < 1e-9 * np.linalg.norm(Acl)
        # S* ⊆ Ker H C, Ker HC = Ker C + S*, M P = H C, S* ∩ L_i = 0
        assert np.linalg.norm(d.H @ model.C @ S) < 1e-10 * np.linalg.norm(d.H @ model.C)
        assert ss.equal(ss.kernel(d.H @ model.C), ss.subspace_sum(ker_c, S))
        assert np.allclose(d.M @ d.P, d.H @ model.C, atol=1e-12)
        assert ss.intersection(S, spaces[d.fault]).shape[1] == 0


def test_random_model_filters_stable_with_verified_certificate(random_case):
    """From the file's N and X (not the design's own checks): Hurwitz at vertices and inside, LMI < 0 at vertices."""
    model, _, _, bank = random_case
    rng = np.random.default_rng(1)
    inside = model.rho_min + rng.random((300, model.n_parameters)) * (model.rho_max - model.rho_min)
    for f in bank["filters"]:
        N, X = np.array(f["N"]), np.array(f["X"])
        assert np.all(np.linalg.eigvalsh(X) > 0)
        for rho in box_vertices(model.rho_min, model.rho_max):
            Nv = affine_eval(N, rho)
            assert np.max(np.linalg.eigvalsh(Nv.T @ X + X @ Nv + 2 * 0.5 * X)) < 0
            assert np.max(np.linalg.eigvals(Nv).real) < -0.5 * (1 - 1e-6)
        for rho in inside:
            assert np.max(np.linalg.eigvals(affine_eval(N, rho)).real) < -0.5 * (1 - 1e-6)


def test_random_model_residuals_blind_to_other_faults_while_rho_varies(random_case):
    model, _, _, bank = random_case
    sims = _simulate_cases(model, bank, seed=3)
    rho = sims["none"]["rho"]
    assert np.all(rho >= model.rho_min) and np.all(rho <= model.rho_max)
    assert np.all(rho.max(axis=0) - rho.min(axis=0) > 0.5 * (model.rho_max - model.rho_min))   # really varies
    for name, row in _leakage_table(model, bank, sims).items():
        assert row["leak"] <= 1e-8, (name, row)
        assert row["fault_free"] <= 1e-8, (name, row)
        assert row["own"] > 0.05, (name, row)


def test_normalized_residual_equals_a_constant_fault_in_steady_state(random_case):
    """Frozen rho at the reference: a constant fault of size v gives a residual of size v (simulated, not computed)."""
    model, _, designs, bank = random_case
    ref = np.array(designs[0].dc_gain["reference_rho"])
    widths = [f.L.shape[2] for f in model.faults]
    for j, f in enumerate(model.faults):
        v = np.zeros(sum(widths))
        v[sum(widths[:j])] = 0.7
        sim = simulate_open_loop(model, bank, 40.0, lambda t: ref, lambda t: np.zeros(len(model.inputs)),
                                 lambda t: v, n_out=3)
        fb = FilterBank(bank)
        r = sim["r"][-1]
        k = fb.faults.index(f.name)
        assert r[fb.residual_slices[k]] == pytest.approx([0.7], rel=1e-6)
        others = np.delete(r, np.r_[fb.residual_slices[k]])
        assert np.all(np.abs(others) < 1e-9)
    for f in bank["filters"]:
        g = f["dc_gain"]["over_box"]
        assert g["min"][0] <= 1.0 + 1e-9 <= g["max"][0] + 2e-9


def test_pointwise_dc_gain_from_the_bank_file_matches_simulation(random_case):
    """Away from the reference the steady-state gain differs from 1; FilterBank.dc_gain predicts it exactly."""
    model, _, _, bank = random_case
    fb = FilterBank(bank)
    rho = model.rho_min + 0.15 * (model.rho_max - model.rho_min)
    widths = [f.L.shape[2] for f in model.faults]
    v = np.zeros(sum(widths))
    v[0] = 0.7
    sim = simulate_open_loop(model, bank, 40.0, lambda t: rho, lambda t: np.zeros(len(model.inputs)),
                             lambda t: v, n_out=3)
    k = fb.faults.index(model.faults[0].name)
    g = fb.dc_gain(k, rho)
    assert sim["r"][-1][fb.residual_slices[k]] == pytest.approx(g[:, 0] * 0.7, rel=1e-6)
    assert abs(g[0, 0] - 1.0) > 1e-3            # the constant normalisation is exact only at the reference
    assert fb.dc_gain(k, np.array(bank["filters"][k]["dc_gain"]["reference_rho"]))[0, 0] == pytest.approx(1.0)


def test_d_feedthrough_is_supported():
    model, _ = random_solvable_model(1, 5)
    model.D = np.random.default_rng(0).standard_normal(model.D.shape)
    model.has_D = True
    bank = fg.bank_to_dict(fg.design_filter_bank(model, decay_rate=0.5, progress=False), model)
    assert all("J" in f for f in bank["filters"])
    table = _leakage_table(model, bank, _simulate_cases(model, bank, seed=4, t_end=10.0))
    for row in table.values():
        assert row["leak"] <= 1e-8 and row["fault_free"] <= 1e-8


# ------------------------------------------------------------------ unsolvable problems

def _model_dict(A, C, faults, B=None, box=(-1.0, 1.0)):
    A = np.asarray(A, float)
    n = A.shape[1]
    B = np.zeros((A.shape[0], n, 1)) if B is None else np.asarray(B, float)
    return {"parameters": [{"name": f"rho{i + 1}", "min": box[0], "max": box[1]} for i in range(A.shape[0] - 1)],
            "states": [f"x{i}" for i in range(n)], "inputs": ["u"], "outputs": [f"y{i}" for i in range(len(C))],
            "A": A.tolist(), "B": B.tolist(), "C": C,
            "faults": [{"name": nm, "L": L} for nm, L in faults]}


def test_unsolvable_isolation_same_direction():
    model, _ = random_solvable_model(1, 0, fault_dims=(1, 1))
    d = model.to_dict()
    d["faults"].append({"name": "f3_copy", "L": d["faults"][0]["L"]})
    with pytest.raises(fg.IsolationError, match=r"isolation impossible for faults 'f1', 'f3_copy'") as err:
        fg.design_filter_bank(validate_model_dict(d), progress=False)
    assert "\n" not in str(err.value) and "'f2'" not in str(err.value).split(":")[0]


def test_unsolvable_isolation_through_the_dynamics(tmp_path, capsys):
    """Distinct directions, one output: x2 is unmeasured and feeds x1, so S* of either fault is everything."""
    A = [[[-1, 1], [0, -2]], [[0, 0], [0.5, 0]]]
    d = _model_dict(A, [[1, 0]], [("fa", [[[1], [0]], [[0], [0]]]), ("fb", [[[0], [1]], [[0], [0]]])])
    model = validate_model_dict(d)
    analyses = fg.isolation_analysis(model)
    assert all(a.S_star.shape[1] == 2 for a in analyses)
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    assert design_main(["fdi", str(path), "-o", str(tmp_path / "f.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "isolation impossible for faults 'fa', 'fb'" in err


def test_lmi_infeasible_gives_one_line_error():
    """Proposition 4 holds but no affine D1 stabilises: at rho = 0 the unmeasured x2' = x2 is disconnected."""
    A = [[[0, 0], [0, 1]], [[0, 1], [0, 0]]]
    model = validate_model_dict(_model_dict(A, [[1, 0]], [("f", [[[1], [0]], [[0], [0]]])]))
    assert fg.isolation_analysis(model)[0].solvable
    with pytest.raises(fg.FDIDesignError, match=r"LMI \(Eq. 16\) infeasible") as err:
        fg.design_filter_bank(model, progress=False)
    assert "\n" not in str(err.value)


def test_model_reference_rho_is_the_default_normalisation_point():
    model = validate_model_dict(_mutate(lambda d: d.__setitem__("reference_rho", [0.2])))
    designs = fg.design_filter_bank(model, decay_rate=0.5, progress=False)
    assert all(d.dc_gain["reference_rho"] == [0.2] for d in designs)
    assert all(np.allclose(d.dc_gain["at_reference"], [[1.0]]) for d in designs)


def test_bad_options():
    model = appendix_model()
    with pytest.raises(fg.FDIDesignError, match="decay_rate"):
        fg.design_filter_bank(model, decay_rate=-1.0, progress=False)
    with pytest.raises(fg.FDIDesignError, match="reference_rho: .* outside"):
        fg.design_filter_bank(model, reference_rho=[2.0], progress=False)


# ------------------------------------------------------------------ bank file and evaluator

def test_bank_file_format_and_evaluator(appendix_bank, appendix):
    _, bank = appendix_bank
    assert bank["parameters"] == [{"name": "rho", "min": 0.0, "max": 1.0}]
    for f in bank["filters"]:
        assert {"fault", "N", "G", "F", "M", "H", "X"} <= set(f)
        assert len(f["N"]) == len(f["G"]) == len(f["F"]) == 2
    fb = FilterBank(json.loads(json.dumps(bank)))
    rng = np.random.default_rng(0)
    rho, w, y, u = [0.3], rng.standard_normal(fb.n_w), rng.standard_normal(2), rng.standard_normal(2)
    wd, r = filter_bank_rhs(bank, rho, w, y, u)
    for k, f in enumerate(bank["filters"]):
        sw = fb.state_slices[k]
        N, G, F = (affine_eval(np.array(f[key]), rho) for key in ("N", "G", "F"))
        assert np.allclose(wd[sw], N @ w[sw] - G @ y + F @ u)
        assert np.allclose(r[fb.residual_slices[k]], np.array(f["M"]) @ w[sw] - np.array(f["H"]) @ y)
    with pytest.raises(FilterBankFileError, match=r"filters\[0\]\.G: missing key"):
        FilterBank({"parameters": bank["parameters"], "filters": [{"fault": "f", "N": [[[1.0]], [[0.0]]]}]})
    broken = json.loads(json.dumps(bank))
    broken["filters"][1]["N"] = broken["filters"][1]["N"][:1]
    with pytest.raises(FilterBankFileError, match=r"filters\[1\]\.N: expected shape"):
        FilterBank(broken)


def test_cli_end_to_end(tmp_path):
    out = tmp_path / "filters.json"
    proc = subprocess.run([sys.executable, "-m", "design", "fdi", APPENDIX_MODEL_PATH, "-o", str(out),
                           "--decay-rate", "0.5"], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": ROOT, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr
    bank = json.loads(out.read_text())
    assert [f["fault"] for f in bank["filters"]] == ["f1", "f2"]
    assert bank["created_by"]["model_file"] == os.path.basename(APPENDIX_MODEL_PATH)   # no absolute path
    assert bank["created_by"]["options"]["decay_rate"] == 0.5
    assert "wrote" in proc.stdout


def test_badly_scaled_states_are_balanced_and_still_decouple():
    """States in wildly different units (scales 1e-3..1e3): the design on the balanced model still decouples."""
    model, truth = random_solvable_model(2, 0)
    sc = 10.0 ** np.random.default_rng(100).uniform(-3, 3, model.n_states)
    model.A = model.A * sc[None, :, None] / sc[None, None, :]
    model.B = model.B * sc[None, :, None]
    model.C = model.C / sc[None, :]
    for f in model.faults:
        f.L = f.L * sc[None, :, None]
    d, scaled = fg.balance_states(model)
    assert np.all(np.log2(d) == np.round(np.log2(d)))                        # powers of two: exact
    assert np.allclose(np.sort_complex(np.linalg.eigvals(scaled.A[0])), np.sort_complex(np.linalg.eigvals(model.A[0])))
    designs = fg.design_filter_bank(model, decay_rate=0.5, progress=False)
    for dsg in designs:
        assert ss.equal(dsg.S_star / sc[:, None], truth["S_star"][dsg.fault])
    bank = fg.bank_to_dict(designs, model)
    for name, row in _leakage_table(model, bank, _simulate_cases(model, bank, seed=5, t_end=10.0)).items():
        assert row["leak"] <= 1e-8 and row["fault_free"] <= 1e-8, (name, row)
