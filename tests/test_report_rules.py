"""The report's rules can come out every way: each status is reached by changing what was computed.

The map figures are computed for real (FASER longitudinal, a 6 x 6 grid) and
then edited: made to satisfy a claim in every case (reproduced), to fail it in
one case (different setup) and in every case (refuted). The 747 trim rule is
fed the real trim breakdown and edited the same way. A rule that ignored the
computed values, or could only ever give two of the statuses, fails here.
"""
import copy
import os
import math

import pytest

from design.report import fujimori
from design.report.szaszi import judge_b747_trim


@pytest.fixture(scope="module")
def faser_maps():
    from design.flight.stability_derivatives import DEFAULT_REGIONS, faser_model
    from design.polytopic.design import build_design
    from design.polytopic.maps import compute_maps, summarize_maps
    design = build_design("faser", "longitudinal", DEFAULT_REGIONS["faser"], model=faser_model())
    return summarize_maps(compute_maps(design, n=6, progress=False))


def _set(m, d, key, value, sub=None):
    if sub is None:
        m[d][key] = value
    else:
        m[d]["location"][key] = value if sub is True else dict(m[d]["location"][key], **sub)


# judge -> (make the claim hold in a case, make it fail in a case)
def _hold_fig3(m): _set(m, "DSC", "max_nugap", 0.0)
def _fail_fig3(m): _set(m, "DSC", "max_nugap", 0.2)
def _hold_fig2(m): _set(m, "SS", "min_nugap", 0.0); _set(m, "SS", "max_nugap", 0.1)
def _fail_fig2(m): _set(m, "SS", "max_nugap", 0.0)
def _hold_fig1(m): _set(m, "LTI", "min_nugap", 0.0); _set(m, "LTI", "nugap_monotone_fraction", 1.0, True)
def _fail_fig1(m): _set(m, "LTI", "nugap_monotone_fraction", 0.6, True)
def _hold_fig4(m):
    _set(m, "LTI", "robust_stability_paper_fraction", 0.3)
    _set(m, "LTI", "robust_at_lti_point", True, True)
    _set(m, "LTI", "mean_distance_lti_point", None, {"robust": 0.2, "all": 0.8, "nearest": 0.15})
def _fail_fig4(m): _set(m, "LTI", "mean_distance_lti_point", None, {"robust": 0.7, "all": 0.8, "nearest": 0.15})
def _hold_fig5(m):
    _set(m, "SS", "robust_stability_paper_fraction", 0.4)
    _set(m, "SS", "robust_at_vertices", 1.0, True)
    _set(m, "SS", "mean_distance_vertex", None, {"robust": 0.1, "all": 0.36, "nearest": 0.08})
def _fail_fig5(m): _set(m, "SS", "robust_stability_paper_fraction", 1.0)
def _hold_fig6(m): _set(m, "DSC", "robust_stability_paper_fraction", 1.0)
def _fail_fig6(m): _set(m, "DSC", "robust_stability_paper_fraction", 0.9)
def _hold_cl(m):
    for d in ("LTI", "SS", "DSC"):
        _set(m, d, "closed_loop_lpv_stable_points", m[d]["points"])
        _set(m, d, "max_closed_loop_real_part_lpv", -0.1)
def _fail_cl(m): _set(m, "SS", "closed_loop_lpv_stable_points", m["SS"]["points"] - 1)


JUDGES = {
    "fig3": (fujimori.judge_fig3, _hold_fig3, _fail_fig3),
    "fig2": (fujimori.judge_fig2, _hold_fig2, _fail_fig2),
    "fig1": (fujimori.judge_fig1, _hold_fig1, _fail_fig1),
    "fig4": (fujimori.judge_fig4, _hold_fig4, _fail_fig4),
    "fig5": (fujimori.judge_fig5, _hold_fig5, _fail_fig5),
    "fig6": (fujimori.judge_fig6, _hold_fig6, _fail_fig6),
    "lmi": (fujimori.judge_closed_loop, _hold_cl, _fail_cl),
}


@pytest.mark.parametrize("name", sorted(JUDGES))
def test_every_fujimori_rule_reaches_all_three_statuses(faser_maps, name):
    judge, hold, fail = JUDGES[name]
    cases = {label: copy.deepcopy(faser_maps) for label in ("A longitudinal", "B longitudinal", "C lateral")}
    for m in cases.values():
        hold(m)
    assert judge(cases)[0] == "reproduced"
    assert judge(cases, errors=["D: not computed"])[0] == "different setup"     # a missing case is not a pass
    fail(cases["B longitudinal"])
    status, holds = judge(cases)
    assert status == "different setup" and holds == {"A longitudinal": True, "B longitudinal": False,
                                                     "C lateral": True}
    for m in cases.values():
        fail(m)
    assert judge(cases)[0] == "refuted"


def test_fig1_and_fig4_hold_on_computed_faser_maps_and_fig5_does_not(faser_maps):
    """On the real maps: Fix-LQR's nu-gap grows away from its design point, its robust points sit near it;
    GS-ss is robust everywhere, so 'only near the vertices' fails."""
    real = {"FASER longitudinal": faser_maps}
    loc = faser_maps["LTI"]["location"]
    assert loc["nugap_monotone_fraction"] >= fujimori.MONOTONE_MIN
    assert fujimori.judge_fig1(real)[0] == "reproduced"
    assert loc["robust_at_lti_point"] and loc["mean_distance_lti_point"]["robust"] < loc["mean_distance_lti_point"]["all"]
    d = loc["mean_distance_lti_point"]
    assert d["nearest"] <= d["robust"] + 1e-12          # nothing is nearer than the nearest points
    assert fujimori.judge_fig4(real)[0] == "reproduced"
    assert fujimori.judge_fig5(real)[0] == "refuted"
    assert faser_maps["SS"]["robust_stability_paper_fraction"] == 1.0


def test_monotone_fraction_against_constructed_maps():
    from design.polytopic.maps import monotone_fraction
    import numpy as np
    i, j = np.meshgrid(np.arange(5), np.arange(4), indexing="ij")
    bowl = (i - 4.0) ** 2 + j ** 2            # grows away from (4, 0)
    assert monotone_fraction(bowl, 4, 0) == 1.0
    assert monotone_fraction(-bowl, 4, 0) == 0.0
    dented = bowl.astype(float)
    dented[0, 3] = 0.0                        # lower than both its nearer neighbours: 2 of 31 steps fail
    assert math.isclose(monotone_fraction(dented, 4, 0), 29 / 31)


@pytest.fixture(scope="module")
def trim_breakdown():
    from design.report.b747_trim import trim_breakdown
    return trim_breakdown()


def test_b747_trim_rule_reaches_all_three_statuses(trim_breakdown):
    b = copy.deepcopy(trim_breakdown)
    assert judge_b747_trim(b)[0] == "different setup"         # as computed: a 10 % lighter airplane closes alpha
    b["project"].update({k: b["paper"][k] for k in ("alpha_rad", "thrust_per_engine_N", "stabilizer_rad")})
    assert judge_b747_trim(b)[0] == "reproduced"
    b = copy.deepcopy(trim_breakdown)
    b["closing"].update({"mass scale": 0.5, "cg shift aft (cbar)": float("nan")})
    assert judge_b747_trim(b)[0] == "refuted"


def test_b747_trim_breakdown_against_the_lift_balance(trim_breakdown):
    """Independent truth: at fixed speed and altitude the wing-body lift needed scales with the weight, so the
    alpha the mass scale closes satisfies CL0 + CLalpha alpha ~ s W / (q S) (the tail's share shifts a little)."""
    b = trim_breakdown
    s = b["closing"]["mass scale"]
    a0, a1 = b["project"]["alpha_rad"], b["paper"]["alpha_rad"]
    # CL_w(alpha) is affine: CL_w(a1) / CL_w(a0) = s when the tail and thrust shares are the same fraction
    by_mass = {v["value"]: v["alpha_rad"] for v in b["variations"] if v["assumption"] == "mass scale"}
    slope = (by_mass[1.1] - by_mass[0.9]) / 0.2                     # d alpha / d scale (affine in the scale)
    assert math.isclose(a0 + slope * (s - 1.0), a1, abs_tol=2e-4)
    # tau moves the stabiliser in proportion (the lift of the tail is fixed by the moment balance), not alpha
    taus = {v["value"]: v for v in b["variations"] if v["assumption"] == "stabiliser tau"}
    assert abs(taus[0.3]["alpha_rad"] - a0) < 1e-9
    assert math.isclose(taus[0.6]["stabilizer_rad"] / taus[0.3]["stabilizer_rad"], 2.0, rel_tol=1e-6)
    # the model gives CR-2144's own trim alpha where the table's CL is the weight's (within 0.2 deg)
    for c in b["conditions"]:
        assert abs(c["model_alpha_rad"] - c["table_alpha_rad"]) < math.radians(0.2), c


def test_eq72_printed_row_factors_are_evaluated_and_the_rule_reaches_all_statuses():
    from design.report.shin import FORM_EXACT, FORM_WRONG, gravity_form_errors, judge_form_erratum
    e = gravity_form_errors(n=300)
    # the Vdot row has no misprinted factor; the other two are off by V sqrt(C_beta) and sqrt(V) (> 3 at 15 m/s)
    assert e["printed"][0] <= FORM_EXACT and min(e["printed"][1:]) >= 1.0
    assert max(e["corrected"]) <= FORM_EXACT
    assert judge_form_erratum(max(e["printed"]), max(e["corrected"])) == "refuted"
    assert judge_form_erratum(0.0, 0.0) == "reproduced"
    assert judge_form_erratum(FORM_WRONG * 10, FORM_WRONG) == "different setup"
    assert judge_form_erratum(FORM_EXACT * 10, 0.0) == "different setup"


def test_b747_additional_conditions_rule_reaches_all_statuses():
    """Real pulse runs at two other conditions (short), then errors edited: all, one, none within the bound."""
    from design.report.b747_conditions import pulse_errors
    from design.report.szaszi import SHORT_PERIOD_TOL, judge_conditions
    errors = pulse_errors(conditions=((5000.0, 180.0), (11000.0, 250.0)), t_final=8.0)
    assert judge_conditions(errors)[0] == "reproduced"
    assert all(v["alpha_error_rad"] < SHORT_PERIOD_TOL for v in errors.values())
    first = next(iter(errors))
    errors[first]["q_error_rad_s"] = 2 * SHORT_PERIOD_TOL
    assert judge_conditions(errors)[0] == "different setup"
    for v in errors.values():
        v["alpha_error_rad"] = 2 * SHORT_PERIOD_TOL
    assert judge_conditions(errors)[0] == "refuted"


@pytest.fixture(scope="module")
def b747_design():
    """Controller, LPV FDI model and filter bank of the 747, designed for real as its experiment does."""
    from design.closed_loop.stabilizer_sim import build_b747_artifacts
    from design.report.b747_conditions import b747_plant
    design, _, model, bank = build_b747_artifacts(b747_plant())
    return design, model, bank


@pytest.fixture(scope="module")
def b747_hinf_objectives(b747_design):
    """The 747 controller measured on its plant."""
    from design.report.hinf_objectives import objectives
    d = b747_design[0]
    return objectives(d["artifact"], {"gamma": 0.05, "V": 10.0}), d


def test_hinf_objectives_against_the_synthesis_checks_and_every_rule_status(b747_hinf_objectives):
    from design.report import szaszi
    o, design = b747_hinf_objectives
    # independent of the report's own closing of the loop: the synthesis' step checks (their horizon permitting)
    assert o["closed_loop_max_real_pole"] == pytest.approx(float(design["closed_loop_poles"].real.max()), rel=1e-6)
    assert o["settling_s"]["gamma"] == pytest.approx(design["steps"]["gamma_step"]["settling_time_2pct_s"], abs=0.02)
    # a head gust the loop rejects fully in V needs integral action on V: the steady V error is near zero
    assert abs(o["gust"]["head"]["V"]["closed"]) < 0.05 * abs(o["gust"]["head"]["V"]["open"])
    for judge, key, good, bad in ((szaszi.judge_settling, "settling_s", 1.0, 1e3),
                                  (szaszi.judge_decoupling, "cross", 0.0, 1.0)):
        m = copy.deepcopy(o)
        for k in m[key]:
            m[key][k] = good
        assert judge(m)[0] == "reproduced"
        first = next(iter(m[key]))
        m[key][first] = bad
        assert judge(m)[0] == "different setup"
        for k in m[key]:
            m[key][k] = bad
        assert judge(m)[0] == "refuted"
    m = copy.deepcopy(o)
    for rows in m["gust"].values():
        for v in rows.values():
            v["ratio"] = 0.1
    assert szaszi.judge_gust(m)[0] == "reproduced"
    m["gust"]["vertical"]["gamma"]["ratio"] = 0.9
    assert szaszi.judge_gust(m)[0] == "different setup"
    for rows in m["gust"].values():
        for v in rows.values():
            v["ratio"] = 2.0
    assert szaszi.judge_gust(m)[0] == "refuted"


def test_closed_loop_rules_reach_all_statuses():
    """The Sec. 6 rules on case dictionaries of the shape their compute functions return (the quick report
    runs those on real experiments: tests/test_report.py)."""
    from design.report import szaszi
    band = {"band_gamma": 0.0025, "band_V": 0.5, "window_s": [0, 1]}
    ok, off = dict(band, gamma=0.001, V=0.1), dict(band, gamma=0.02, V=0.1)
    assert szaszi.judge_tracking({"a": {"elevator": ok, "thrust": ok}})[0] == "reproduced"
    assert szaszi.judge_tracking({"a": {"elevator": ok, "thrust": off}})[0] == "different setup"
    assert szaszi.judge_tracking({"a": {"elevator": off, "thrust": off}})[0] == "refuted"
    t = szaszi.TRANSIENT
    assert szaszi.judge_gamma_effect({"x": {"r1": t / 2, "r2": t / 3}})[0] == "reproduced"
    assert szaszi.judge_gamma_effect({"x": {"r1": t / 2, "r2": 3 * t}})[0] == "different setup"
    assert szaszi.judge_gamma_effect({"x": {"r1": 2 * t, "r2": 3 * t}})[0] == "refuted"
    assert szaszi.judge_nonlinear_error({"e": {"lpv": 0.01, "nonlinear": 0.05}})[0] == "reproduced"
    assert szaszi.judge_nonlinear_error({"e": {"lpv": 0.01, "nonlinear": 0.05},
                                         "t": {"lpv": 0.01, "nonlinear": -0.0105}})[0] == "different setup"
    assert szaszi.judge_nonlinear_error({"t": {"lpv": 0.01, "nonlinear": -0.0105}})[0] == "refuted"


def test_time_varying_response_against_frozen_theta_and_the_rule():
    """A trajectory that stays at one theta equals the LTI free response (matrix exponential of the frozen
    loop); the sweep with GS-dsc decays; the rule reaches every status."""
    import numpy as np
    import scipy.linalg as sla
    from design.flight.stability_derivatives import DEFAULT_REGIONS, faser_model
    from design.polytopic.design import build_design
    from design.polytopic.maps import time_varying_response
    d = build_design("faser", "longitudinal", DEFAULT_REGIONS["faser"], model=faser_model())
    th = np.asarray(d.lti_point, float)
    r = time_varying_response(d, "DSC", t_final=5.0, dt=0.1, trajectory=lambda t: th)
    A, B = d.plant(th)
    x_ref = sla.expm((A - B @ d.gain("DSC", th)) * 5.0) @ r["x"][0]
    assert np.allclose(r["x"][-1], x_ref, rtol=1e-9, atol=1e-12)
    sweep = time_varying_response(d, "DSC", t_final=60.0)
    assert sweep["final_ratio"] < fujimori.TV_DECAY and sweep["theta"][len(sweep["t"]) // 2] == pytest.approx(
        [DEFAULT_REGIONS["faser"].h_min + DEFAULT_REGIONS["faser"].h_max - th[0],
         DEFAULT_REGIONS["faser"].v_min + DEFAULT_REGIONS["faser"].v_max - th[1]])
    good, bad = {"final_ratio": 1e-5}, {"final_ratio": 0.5}
    assert fujimori.judge_time_varying({"a": good, "b": good})[0] == "reproduced"
    assert fujimori.judge_time_varying({"a": good, "b": bad})[0] == "different setup"
    assert fujimori.judge_time_varying({"a": bad, "b": bad})[0] == "refuted"


def test_prop4_row_on_real_models_and_a_fault_put_inside_s_star():
    """The Appendix A example is isolable; give f1 the direction of f2 and the condition (computed again) fails:
    the rule sees it case by case."""
    import numpy as np
    from design.fdi.examples import APPENDIX_MODEL_PATH
    from design.fdi.affine_lpv import load_model
    from design.report.szaszi import isolability, judge_isolability
    good = isolability(load_model(APPENDIX_MODEL_PATH))
    assert all(v["dim_overlap"] == 0 for v in good.values())
    m = load_model(APPENDIX_MODEL_PATH)
    f1, f2 = m.faults
    f1.L = [np.array(L, float).copy() for L in f2.L]
    bad = isolability(m)
    assert any(v["dim_overlap"] > 0 for v in bad.values())
    assert judge_isolability({"a": good, "b": good})[0] == "reproduced"
    assert judge_isolability({"a": good, "b": bad})[0] == "different setup"
    assert judge_isolability({"b": bad})[0] == "refuted"


def test_transient_rule_measures_the_model_difference_beyond_the_sampling_error():
    from design.report.szaszi import TRANSIENT, judge_transients
    model = {"lpv": 0.01, "nonlinear": 0.01 + 2 * TRANSIENT}
    sampling = {"lpv": 0.06, "nonlinear": 0.06 + TRANSIENT / 2}
    assert judge_transients({"start": model, "stop": model})[0] == "reproduced"
    assert judge_transients({"start": sampling, "stop": model})[0] == "different setup"
    assert judge_transients({"start": sampling, "stop": sampling})[0] == "refuted"


def _experiment(tmp_path, spike=0.0, leak=0.0, late=False):
    """A constructed fdi-sim summary (CSV files as the experiment writes them): an elevator fault on [20, 40) s
    whose residual jumps to 3 x the threshold (at 30 s instead when ``late``: still within the window), the
    thrust residual ``leak`` x its threshold while it acts, and a fault-free spike of ``spike`` x threshold
    at 50 s in the held-out manoeuvre."""
    import numpy as np
    t = np.round(np.arange(0.0, 60.0 + 1e-9, 0.01), 10)
    acting = (t >= (30.0 if late else 20.0)) & (t < 40.0)
    files = []

    def write(plant, scen, re, rt):
        p = tmp_path / f"fdi_{plant}_{scen}.csv"
        p.write_text("t_s,r_elevator,r_thrust\n" + "\n".join(f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, b, c in zip(t, re, rt)))
        files.append(str(p))
    zero = np.zeros_like(t)
    for plant in ("lpv", "nonlinear"):
        write(plant, "x", 0.003 * acting, leak * 0.5 * ((t >= 20.0) & (t < 40.0)))
        write(plant, "x_fault_free", zero, zero)
    write("nonlinear", "x_validation", 0.001 * spike * (t == 50.0), zero)
    return {"scenario": {"name": "x", "faults": [{"channel": "elevator", "kind": "bias", "start_s": 20.0,
                                                 "stop_s": 40.0, "magnitude": 0.003}]},
            "validation_scenario": {"name": "x_validation"}, "files": files}


def test_experiment_cases_judge_the_runs_with_a_designed_profile(tmp_path):
    """The experiment's runs judged with a profile's thresholds (elevator 0.001 rad, thrust 0.5 N, window 0):
    counts and delays from constructed residuals; every status of the FASER detection rule is reached."""
    from design.report.szaszi import experiment_cases, judge_detection_held_out
    doc = {"channels": {"elevator": {"threshold": 0.001, "window": 0.0}, "thrust": {"threshold": 0.5,
                                                                                   "window": 0.0}}}
    good = experiment_cases(_experiment(tmp_path), doc, grace=5.0)
    f = good["nonlinear plant, faults"]
    assert (f["faults"], f["detected"], f["isolated"], f["false_alarms"]) == (1, 1, 1, 0)
    assert f["delays_s"]["elevator"] == pytest.approx(0.0, abs=1e-9)
    assert good["nonlinear plant, held-out manoeuvre"]["false_alarms"] == 0
    late = experiment_cases(_experiment(tmp_path, late=True), doc, grace=5.0)["lpv plant, faults"]
    assert late["delays_s"]["elevator"] == pytest.approx(10.0, abs=1e-6)
    spiked = experiment_cases(_experiment(tmp_path, spike=2.0), doc, grace=5.0)
    assert spiked["nonlinear plant, held-out manoeuvre"]["false_alarms"] == 1
    assert spiked["nonlinear plant, held-out manoeuvre"]["peak_over_threshold"]["elevator"] == pytest.approx(2.0)
    leaky = experiment_cases(_experiment(tmp_path, leak=2.0), doc, grace=5.0)
    assert leaky["lpv plant, faults"]["isolated"] == 0 and leaky["lpv plant, faults"]["detected"] == 1
    campaign = _held_out_summary(_good_rows())
    assert judge_detection_held_out({"c": campaign}, runs=good)[0] == "reproduced"
    assert judge_detection_held_out({"c": campaign}, runs=spiked)[0] == "different setup"
    bad = _held_out_summary([_campaign_row(0, "elevator", "loss_of_effectiveness", detected=False)])
    assert judge_detection_held_out({"c": bad}, runs={k: leaky[k] for k in ("lpv plant, faults",
                                                                           "nonlinear plant, faults")})[0] == "refuted"
    assert judge_detection_held_out({}, missing=[("c", "no result", "cmd")], runs=good)[0] == "not attempted"


def test_separation_on_the_747_designed_for_real(b747_design):
    """Controller, LPV model and filter bank designed as the 747 experiment does; closed loop = open loop in
    the nominal case, not with a 5 % error in A; the DC gain from the elevator fault to its residual equals the
    bank's own reference gain (normalised to 1 there); the rule reaches every status."""
    import numpy as np
    from design.report.separation import fault_to_residual, separation
    from design.report.szaszi import judge_separation
    design, model, bank = b747_design
    ctrl = design["artifact"]
    res = separation(model, bank, ctrl, omega=np.logspace(-3, 1, 12))
    assert max(res["nominal"].values()) < 1e-8
    assert max(res["uncertain"].values()) > 1e-3
    dc = fault_to_residual(model, bank, ctrl, closed=False, omega=[1e-9])
    assert abs(dc[("elevator", "elevator")][0]) == pytest.approx(1.0, rel=1e-6)
    assert abs(dc[("thrust", "elevator")][0]) < 1e-9 * abs(dc[("elevator", "elevator")][0])
    good = {"nominal": {"x": 1e-12}, "uncertain": {"x": 0.1}}
    bad = {"nominal": {"x": 0.2}, "uncertain": {"x": 0.1}}
    assert judge_separation({"a": good})[0] == "reproduced"
    assert judge_separation({"a": good, "b": bad})[0] == "different setup"
    assert judge_separation({"b": bad})[0] == "refuted"


def test_erratum_rule_reaches_every_status():
    from design.report.errata import judge_erratum
    assert judge_erratum({"a": "passed", "b": "passed"}, {"s": "passed"}) == "refuted"
    assert judge_erratum({"a": "failed", "b": "failed"}, {"s": "passed"}) == "reproduced"
    assert judge_erratum({"a": "failed"}, {}) == "reproduced"
    assert judge_erratum({"a": "failed", "b": "passed"}, {"s": "passed"}) == "different setup"
    assert judge_erratum({"a": "failed"}, {"s": "failed"}) == "different setup"
    assert judge_erratum({"a": "passed"}, {"s": "error"}) == "not attempted"
    assert judge_erratum({"a": "missing"}, {}) == "not attempted"


def test_eq74_printed_h_is_evaluated():
    from design.report.shin import FORM_WRONG, gravity_form_errors, judge_form_erratum
    e = gravity_form_errors(n=300)
    assert min(e["eq74_printed"]) >= FORM_WRONG            # gravity counted twice in every row
    assert judge_form_erratum(max(e["eq74_printed"]), max(e["corrected"])) == "refuted"


# ---------------------------------------------------------------- the 747 judged on held-out campaigns
def _campaign_row(run_id, channel, kind, detected=True, isolated=None, false_alarms=0, seconds=120.0):
    isolated = detected if isolated is None else isolated
    return {"run_id": run_id, "status": "completed", "fault_channel": channel, "fault_kind": kind,
            "turbulence": "none", "detected": None if channel == "none" else detected,
            "isolated": None if channel == "none" else isolated,
            "detection_delay_s": 1.0 if detected and channel != "none" else None, "false_alarms": false_alarms,
            "identified": channel if detected else "none", "simulated_s": seconds, "onset_s": 40.0,
            "false_alarms.elevator": [0, 0], "nominal_s.elevator": seconds, "window_max.elevator": None,
            "first_alarm_s.elevator": [math.nan, math.nan]}


def _held_out_summary(rows):
    """The campaign statistics computed by the harness's own code from a runs table, then summarised."""
    from harness.campaign import rows_reader
    from harness.campaign_stats import compute_statistics
    from design.report.heldout import summarize
    meta = {"name": "t", "thresholds": {"elevator": 0.1}, "threshold_grid": {"elevator": [0.1, 1.0]},
            "target_false_alarms_per_hour": 1.0}
    return summarize(compute_statistics(rows_reader(rows, meta), meta))


def _good_rows():
    return [_campaign_row(0, "elevator", "loss_of_effectiveness"), _campaign_row(1, "thrust", "loss_of_effectiveness"),
            _campaign_row(2, "elevator", "bias", detected=False), _campaign_row(3, "none", None)]


def test_b747_held_out_detection_rule_reaches_every_status():
    """Counts as the harness computes them from a runs table; a missed bias (below the bound) is not judged,
    a false alarm, a missed loss or an unisolated detection is; a missing campaign is not attempted."""
    from design.report.szaszi import judge_detection_held_out
    good = _held_out_summary(_good_rows())
    assert (good["loss_runs"], good["loss_detected"], good["detected"], good["isolated"], good["false_alarms"]) == \
        (2, 2, 2, 2, 0)
    assert judge_detection_held_out({"eval": good, "paper": good})[0] == "reproduced"
    for spoil in ({2: _campaign_row(2, "elevator", "bias", detected=False, false_alarms=1)},
                  {1: _campaign_row(1, "thrust", "loss_of_effectiveness", detected=False)},
                  {0: _campaign_row(0, "elevator", "loss_of_effectiveness", isolated=False)}):
        rows = _good_rows()
        for i, r in spoil.items():
            rows[i] = r
        bad = _held_out_summary(rows)
        status, holds = judge_detection_held_out({"eval": good, "paper": bad})
        assert status == "different setup" and holds == {"eval": True, "paper": False}
        assert judge_detection_held_out({"eval": bad, "paper": bad})[0] == "refuted"
    assert judge_detection_held_out({"eval": good}, missing=[("paper", "no result", "cmd")])[0] == "not attempted"


def test_held_out_result_is_read_only_when_current(tmp_path):
    """A campaign folder is used only for the committed campaign file and thresholds file, all runs done."""
    import hashlib
    import json
    import tomllib
    from design.report.heldout import B747_HELD_OUT, read_held_out
    from design.report.workspace import ROOT
    h = B747_HELD_OUT[1]
    build = tmp_path / "build"
    assert read_held_out(h, str(build))[0] is None and "no campaign result" in read_held_out(h, str(build))[1]
    with open(os.path.join(ROOT, h.campaign), "rb") as fh:
        campaign = tomllib.load(fh)
    sha = hashlib.sha256(open(os.path.join(ROOT, h.profile), "rb").read()).hexdigest()
    ev, fm = build / h.work / "evaluation", build / h.work / "fmus"
    ev.mkdir(parents=True)
    fm.mkdir(parents=True)
    stats = {"runs": campaign["runs"], "completed": campaign["runs"], "marker": 1}

    def write(camp, sha256, st):
        (ev / "campaign.json").write_text(json.dumps({"campaign": camp}))
        (ev / "statistics.json").write_text(json.dumps(st))
        (fm / "build_manifest.json").write_text(json.dumps({"fmus": {"fdi": {"alarm_thresholds": {"sha256": sha256}},
                                                                     "aircraft": {}}}))
    write(campaign, sha, stats)
    got, reason = read_held_out(h, str(build))
    assert reason is None and got["marker"] == 1
    write(dict(campaign, runs=campaign["runs"] + 1), sha, stats)
    assert "another version" in read_held_out(h, str(build))[1]
    write(campaign, "0" * 64, stats)
    assert "do not carry" in read_held_out(h, str(build))[1]
    write(campaign, sha, dict(stats, completed=campaign["runs"] - 1))
    assert "incomplete" in read_held_out(h, str(build))[1]


def test_transient_peaks_with_a_window_are_the_alarm_statistic(tmp_path):
    """transient_peaks on constructed fault-free runs: window 0 is |r| / tau, a window the FMUs' rms recursion."""
    import numpy as np
    from design.fdi.alarm import rms_series
    from design.report.szaszi import transient_peaks
    t = np.round(np.arange(0.0, 60.0 + 1e-9, 0.01), 10)
    r = {"lpv": 0.001 * np.sin(t), "nonlinear": 0.001 * np.sin(t) + 0.004 * ((t >= 20) & (t < 22))}
    files = []
    for plant, x in r.items():
        p = tmp_path / f"fdi_{plant}_x_fault_free.csv"
        p.write_text("t_s,r_elevator\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, x)))
        files.append(str(p))
    s = {"scenario": {"name": "x", "duration_s": 60.0, "gamma_square": {"start_s": 15.0, "stop_s": 40.0}},
         "files": files}
    p0 = transient_peaks(s, 0.002)
    sel = (t >= 15) & (t <= 25)
    assert p0["start 15 s"]["nonlinear"] == pytest.approx(np.abs(r["nonlinear"][sel]).max() / 0.002)
    p1 = transient_peaks(s, 0.002, window=1.0)
    assert p1["start 15 s"]["nonlinear"] == pytest.approx(rms_series(r["nonlinear"], 0.01, 1.0)[sel].max() / 0.002)
    assert p1["start 15 s"]["nonlinear"] < p0["start 15 s"]["nonlinear"]


def test_the_report_runs_a_held_out_campaign_into_its_own_folder_only(tmp_path):
    """The command the full report runs writes under its build directory only (work folder, FMU design
    artifacts), reads the committed files, and names every campaign the rows use exactly once."""
    import tomllib
    from design.report.heldout import ARTIFACTS_WORK, B747_HELD_OUT, FASER_HELD_OUT
    from design.report.workspace import ROOT
    build = str(tmp_path / "report" / "build")
    works = [h.work for h in FASER_HELD_OUT + B747_HELD_OUT]
    assert len(set(works)) == len(works)
    for h in FASER_HELD_OUT + B747_HELD_OUT:
        argv = h.argv(build)
        opt = dict(zip(argv[1::2], argv[2::2]))
        assert opt["--work"] == os.path.join(build, h.work) and opt["--artifacts"] == os.path.join(build, ARTIFACTS_WORK)
        assert all(os.path.isfile(opt[k]) and opt[k].startswith(ROOT) for k in ("--evaluate-only", "--evaluation"))
        with open(opt["--evaluation"], "rb") as fh:          # the profile of the campaign's aircraft
            assert os.path.basename(opt["--evaluate-only"]) == f"{tomllib.load(fh)['aircraft']}_longitudinal.json"
