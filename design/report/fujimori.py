"""Claims of Fujimori, "A polytopic model of aircraft and gain scheduling state feedback control".

The paper's aircraft (Isozaki et al.'s variable-stability airplane, H
1000-7000 m, V 50-150 m/s) has no public data; the project runs the same
construction on four cases: FASER and the B747 (NASA CR-2144 cruise), each
longitudinal and lateral (``python -m design polytopic``, 50 x 50 maps). A
claim is checked in every case and the cases decide the status together
(:func:`by_cases`): reproduced when it holds in all four, refuted when it holds
in none, different setup when it holds on some of the aircraft and axes only
(the claim then depends on the airplane, which is the setup that differs).
Each check is a ``judge_*`` function of the computed map figures, so a test
can change a figure and see every status.
"""
import os

import numpy as np

from design.report.registry import BY_CASES_RULE, Claim, Outcome, by_cases, pct
from design.report.workspace import ROOT

EXACT_NUGAP = 1e-9        # a nu-gap at most this is zero (model exact)
NONZERO_NUGAP = 1e-3      # a nu-gap at least this is a visible model error
RESPONSE_RTOL = 1e-9      # Figs. 7-9: design-model response equal to the LPV response (relative)
MONOTONE_MIN = 0.99       # Fig. 1: share of grid steps away from the design point that do not lower the nu-gap
NEAR_SHARE = 0.5          # Figs. 4-5: robust points 'near' a point: concentration (see _near) at least this
AIRCRAFT = ("faser", "b747")
_NEEDS = tuple(f"polytopic_{a}" for a in AIRCRAFT)


def _cases(ws):
    """[(label, axis record)] over the aircraft and axes whose artifacts could be made."""
    out, errors = [], []
    for a in AIRCRAFT:
        try:
            art = ws.artifact(f"polytopic_{a}")
        except ValueError as err:
            errors.append(str(err))
            continue
        for axis, rec in art["axes"].items():
            out.append((f"{a.upper()} {axis}", rec))
    if not out:
        raise ValueError("; ".join(errors))
    return out, errors


def _figures(ws, cases, suffix):
    figs = []
    for _, rec in cases:
        for p in rec.get("plots", []):
            if p.endswith(suffix):
                figs.append(ws.figure(p if os.path.isabs(p) else os.path.join(ROOT, p)))
    return figs


def _setup_note(errors):
    return ("Different data from the paper's (FASER and B747 instead of the paper's airplane, whose data "
            "are not public); the LMIs, weights (Q = 0.1 I, R = 1) and maps are the paper's."
            + (" Missing: " + "; ".join(errors) if errors else ""))


def _maps(cases):
    return {label: rec["maps"] for label, rec in cases}


def judge_fig3(maps, errors=()):
    holds = {k: m["DSC"]["max_nugap"] <= EXACT_NUGAP for k, m in maps.items()}
    return by_cases(holds, errors), holds


def judge_fig2(maps, errors=()):
    holds = {k: m["SS"]["min_nugap"] <= EXACT_NUGAP and m["SS"]["max_nugap"] >= NONZERO_NUGAP
             for k, m in maps.items()}
    return by_cases(holds, errors), holds


def judge_fig1(maps, errors=()):
    holds = {k: m["LTI"]["min_nugap"] <= EXACT_NUGAP
             and m["LTI"]["location"]["nugap_monotone_fraction"] >= MONOTONE_MIN for k, m in maps.items()}
    return by_cases(holds, errors), holds


def concentration(d):
    """How near a point the robust set lies: (mean distance of all grid points - of the robust ones) /
    (all - of the same number of points taken nearest first); 1 = the robust points are the nearest ones,
    0 = no nearer than the grid on average (nan when nothing or everything is robust)."""
    span = d["all"] - d["nearest"]
    return (d["all"] - d["robust"]) / span if span > 0 else float("nan")


def _near(loc, key):
    c = concentration(loc[key])
    return c == c and c >= NEAR_SHARE                     # nan: nothing robust, or the whole grid


def judge_fig4(maps, errors=()):
    holds = {k: m["LTI"]["robust_stability_paper_fraction"] < 1.0 and m["LTI"]["location"]["robust_at_lti_point"]
             and _near(m["LTI"]["location"], "mean_distance_lti_point") for k, m in maps.items()}
    return by_cases(holds, errors), holds


def judge_fig5(maps, errors=()):
    holds = {k: m["SS"]["robust_stability_paper_fraction"] < 1.0
             and m["SS"]["location"]["robust_at_vertices"] == 1.0
             and _near(m["SS"]["location"], "mean_distance_vertex") for k, m in maps.items()}
    return by_cases(holds, errors), holds


def judge_fig6(maps, errors=()):
    holds = {k: m["DSC"]["robust_stability_paper_fraction"] == 1.0 for k, m in maps.items()}
    return by_cases(holds, errors), holds


def judge_closed_loop(maps, errors=()):
    holds = {k: all(m[d]["closed_loop_lpv_stable_points"] == m[d]["points"]
                    and m[d]["max_closed_loop_real_part_lpv"] < 0 for d in ("LTI", "SS", "DSC"))
             for k, m in maps.items()}
    return by_cases(holds, errors), holds


def judge_figs789(diff, errors=()):
    holds = {k: v["DSC"] <= RESPONSE_RTOL and v["LTI"] >= NONZERO_NUGAP and v["SS"] > RESPONSE_RTOL
             for k, v in diff.items()}
    return by_cases(holds, errors), holds


TV_DECAY = 0.01          # Sec. 6: the time-varying response falls below 1 % of its start within the sweep


def judge_time_varying(ratios, errors=()):
    holds = {k: v["final_ratio"] <= TV_DECAY for k, v in ratios.items()}
    return by_cases(holds, errors), holds


def _per_case(cases, fn):
    return "; ".join(f"{label}: {fn(rec['maps'])}" for label, rec in cases)


def _holding(holds):
    """'holds in X, Y; not in Z' for a note."""
    yes = [k for k, v in holds.items() if v]
    no = [k for k, v in holds.items() if not v]
    return "holds in " + (", ".join(yes) or "no case") + ("; not in " + ", ".join(no) if no else "")


def check_fig3(ws):
    cases, errors = _cases(ws)
    status, holds = judge_fig3(_maps(cases), errors)
    return Outcome(status,
                   "max nu-gap over the grid " + _per_case(cases, lambda m: f"{m['DSC']['max_nugap']:.1e}"),
                   f"max nu-gap(descriptor polytope, LPV) <= {EXACT_NUGAP:g} on the map grid" + BY_CASES_RULE,
                   _figures(ws, cases, "_nugap.png"), note=_setup_note(errors) + " " + _holding(holds) + ".",
                   numbers={label: rec["maps"]["DSC"] for label, rec in cases})


def check_fig2(ws):
    cases, errors = _cases(ws)
    status, holds = judge_fig2(_maps(cases), errors)
    return Outcome(status,
                   "nu-gap min / max " + _per_case(cases, lambda m: f"{m['SS']['min_nugap']:.1e} / "
                                                                    f"{m['SS']['max_nugap']:.3g}"),
                   f"min nu-gap <= {EXACT_NUGAP:g} (at the vertices, which are grid points) and max >= "
                   f"{NONZERO_NUGAP:g}" + BY_CASES_RULE, _figures(ws, cases, "_nugap.png"),
                   note=_setup_note(errors) + " " + _holding(holds) + ".",
                   numbers={label: rec["maps"]["SS"] for label, rec in cases})


def check_fig1(ws):
    cases, errors = _cases(ws)
    status, holds = judge_fig1(_maps(cases), errors)
    return Outcome(status,
                   "nu-gap 0 at " + _per_case(cases, lambda m: f"{tuple(m['lti_point_H_V'])}, max "
                                                               f"{m['LTI']['max_nugap']:.3g} at "
                                                               f"({m['LTI']['max_nugap_at_H_V'][0]:.0f}, "
                                                               f"{m['LTI']['max_nugap_at_H_V'][1]:.1f}), "
                                                               f"{m['LTI']['location']['nugap_monotone_fraction']:.1%}"
                                                               " of the steps away from it non-decreasing"),
                   f"nu-gap <= {EXACT_NUGAP:g} at the design point and, along at least {MONOTONE_MIN:.0%} of the "
                   "grid steps (in H and in V) away from it, not decreasing ('monotonously increased')" + BY_CASES_RULE,
                   _figures(ws, cases, "_nugap.png"),
                   note=_setup_note(errors) + " The design point is the region's (H_max, V_min), as the paper's "
                                              "(7000 m, 50 m/s). " + _holding(holds) + ".",
                   numbers={label: rec["maps"]["LTI"] for label, rec in cases})


def _rs(cases, d):
    return [rec["maps"][d]["robust_stability_paper_fraction"] for _, rec in cases]


def _where(m, d, key):
    loc = m[d]["location"][key]
    return (f"mean distance of the robust points {loc['robust']:.2f} (grid {loc['all']:.2f}, nearest "
            f"{loc['nearest']:.2f}: concentration {concentration(loc):.2f})")


def check_fig4(ws):
    cases, errors = _cases(ws)
    status, holds = judge_fig4(_maps(cases), errors)
    fr = _rs(cases, "LTI")
    return Outcome(status,
                   "robustly stable on " + _per_case(
                       cases, lambda m: pct(m["LTI"]["robust_stability_paper_fraction"]) + " of the grid, "
                       + _where(m, "LTI", "mean_distance_lti_point") + " to the design point"),
                   "nu-gap(P_d, P_lpv) < b(P_lpv, F) on less than 100 % of the grid, at the design point, and the "
                   f"robust points near it: concentration >= {NEAR_SHARE:g} (1 when they are the points nearest "
                   "it, 0 when no nearer than the grid on average; normalised distances)" + BY_CASES_RULE,
                   _figures(ws, cases, "_robust_stability.png") + _figures(ws, cases, "_margin.png"),
                   note=_setup_note(errors) + " " + _holding(holds) + ".",
                   numbers={"fractions": dict(zip([c[0] for c in cases], fr)),
                            "location": {label: rec["maps"]["LTI"]["location"] for label, rec in cases}})


def check_fig5(ws):
    cases, errors = _cases(ws)
    status, holds = judge_fig5(_maps(cases), errors)
    fr = _rs(cases, "SS")
    mins = {label: {d: rec["maps"][d]["min_margin_lpv"] for d in ("LTI", "SS", "DSC")} for label, rec in cases}
    dsc_smallest = sum(1 for m in mins.values() if m["DSC"] <= min(m["LTI"], m["SS"]))
    return Outcome(
        status,
        "robustly stable on " + _per_case(cases, lambda m: pct(m["SS"]["robust_stability_paper_fraction"])
                                          + " of the grid, " + _where(m, "SS", "mean_distance_vertex")
                                          + " to the nearest vertex"),
        "GS-ss robustly stable (nu-gap < b) on less than 100 % of the grid, at the four vertices, and the robust "
        f"points near them: concentration about the nearest vertex >= {NEAR_SHARE:g} (as fujimori.fig4)"
        + BY_CASES_RULE,
        _figures(ws, cases, "_robust_stability.png") + _figures(ws, cases, "_margin.png"),
        note=_setup_note(errors) + " " + _holding(holds) + ". Where it does not hold, the state-space polytope's "
             "nu-gap stays below GS-ss's margin everywhere, so GS-ss is robust over the whole region, not only near "
             f"the vertices. GS-dsc has the smallest minimum margin of the three laws in {dsc_smallest} of "
             f"{len(mins)} cases (min b: "
             + "; ".join(f"{k}: Fix-LQR {v['LTI']:.3g}, GS-ss {v['SS']:.3g}, GS-dsc {v['DSC']:.3g}"
                         for k, v in mins.items())
             + "): its robust stability comes from its zero model error, not from a larger margin.",
        numbers={"fractions": dict(zip([c[0] for c in cases], fr)), "min_margins": mins,
                 "location": {label: rec["maps"]["SS"]["location"] for label, rec in cases}})


def check_fig6(ws):
    cases, errors = _cases(ws)
    status, holds = judge_fig6(_maps(cases), errors)
    fr = _rs(cases, "DSC")
    return Outcome(status,
                   "robustly stable on " + _per_case(cases, lambda m: pct(m["DSC"]["robust_stability_paper_fraction"]))
                   + " of the grid", "GS-dsc robustly stable (nu-gap < b) at every grid point" + BY_CASES_RULE,
                   _figures(ws, cases, "_robust_stability.png") + _figures(ws, cases, "_margin.png"),
                   note=_setup_note(errors) + " " + _holding(holds) + ".",
                   numbers={"fractions": dict(zip([c[0] for c in cases], fr))})


def check_closed_loop(ws):
    cases, errors = _cases(ws)
    status, holds = judge_closed_loop(_maps(cases), errors)
    rows = {label: {d: (rec["maps"][d]["closed_loop_lpv_stable_points"], rec["maps"][d]["points"],
                        rec["maps"][d]["max_closed_loop_real_part_lpv"]) for d in ("LTI", "SS", "DSC")}
            for label, rec in cases}
    return Outcome(status,
                   "; ".join(f"{k}: GS-dsc stable at {v['DSC'][0]}/{v['DSC'][1]} points (max real part "
                             f"{v['DSC'][2]:.3g} 1/s)" for k, v in rows.items()),
                   "closed loop A - B F(theta) of each law Hurwitz at every map grid point (checked after each LMI)"
                   + BY_CASES_RULE,
                   note=_setup_note(errors) + " " + _holding(holds) + ".",
                   numbers={k: {d: list(x) for d, x in v.items()} for k, v in rows.items()})


def _designs(ws):
    """{(aircraft, axis): the synthesised polytopic design of the aircraft's default region}, built once per
    report run (the initial-condition and the time-varying checks fly the same designs)."""
    def compute():
        from design.flight.stability_derivatives import DEFAULT_REGIONS, faser_model
        from design.polytopic.design import build_design
        out = {}
        for a in AIRCRAFT:
            model = faser_model() if a == "faser" else None
            for axis in ("longitudinal", "lateral"):
                out[(a, axis)] = build_design(a, axis, DEFAULT_REGIONS[a], model=model)
        return out
    return ws.memo("polytopic_designs", compute)


def _responses(ws):
    def compute():
        from design.polytopic.design import DESIGNS
        from design.polytopic.maps import initial_responses
        out = {}
        for a in AIRCRAFT:
            for axis in ("longitudinal", "lateral"):
                r = initial_responses(_designs(ws)[(a, axis)])
                out[f"{a.upper()} {axis}"] = {
                    k: float(np.abs(r[k]["lpv"] - r[k]["design"]).max() / np.abs(r[k]["lpv"]).max())
                    for k in DESIGNS}
        return out
    return ws.memo("polytopic_responses", compute)


def check_figs789(ws):
    cases, errors = _cases(ws)
    diff = _responses(ws)
    status, holds = judge_figs789(diff, errors)
    return Outcome(status,
                   "max |x_lpv - x_design| / max |x_lpv|: " + "; ".join(
                       f"{k}: Fix-LQR {v['LTI']:.2g}, GS-ss {v['SS']:.2g}, GS-dsc {v['DSC']:.1e}" for k, v in diff.items()),
                   f"GS-dsc: relative difference <= {RESPONSE_RTOL:g}; Fix-LQR >= {NONZERO_NUGAP:g}; GS-ss > "
                   f"{RESPONSE_RTOL:g} (initial-condition responses at the region's centre)" + BY_CASES_RULE,
                   _figures(ws, cases, "_responses.png"),
                   note=_setup_note(errors) + " The paper's Figs. 7-9 are at (4000 m, 100 m/s), the centre of its "
                                              "region; here the centre of each case's region.", numbers=diff)


def _time_varying(ws):
    def compute():
        from design.polytopic.maps import time_varying_response
        out = {}
        for a in AIRCRAFT:
            for axis in ("longitudinal", "lateral"):
                r = time_varying_response(_designs(ws)[(a, axis)], "DSC")
                out[f"{a.upper()} {axis}"] = {"final_ratio": r["final_ratio"], "peak_ratio": r["peak_ratio"],
                                              "t_final_s": float(r["t"][-1])}
        return out
    return ws.memo("polytopic_time_varying", compute)


def check_time_varying(ws):
    ratios = _time_varying(ws)
    status, holds = judge_time_varying(ratios)
    return Outcome(status,
                   "||x(t_end)|| / ||x0|| with GS-dsc: " + "; ".join(
                       f"{k}: {v['final_ratio']:.1e} (peak {v['peak_ratio']:.3g})" for k, v in ratios.items()),
                   "the LPV plant with GS-dsc while (H, V) sweeps from the LTI design point to the opposite corner "
                   "of the region and back in 120 s: the free response from the Figs. 7-9 initial state falls "
                   f"below {TV_DECAY:.0%} of its start" + BY_CASES_RULE,
                   note="A time-varying simulation of the LPV plant (theta held over 0.1 s steps, exact matrix "
                        "exponentials; design/polytopic/maps.py), not of the nonlinear airplane, and without "
                        "guidance commands: the paper's suggested nonlinear evaluation with command tracking is "
                        "not made.", numbers={"ratios": ratios, "holds": holds})


CLAIMS = [
    Claim("fujimori", "fujimori.fig3", "Theorem 1, Eq. 39, Fig. 3",
          "The descriptor polytopic model is exactly the LPV system: nu-gap zero over the entire region.",
          "nu-gap 'zero over the entire flight region'", check_fig3, _NEEDS),
    Claim("fujimori", "fujimori.fig2", "Fig. 2", "The state-space polytopic model is exact at the four vertices "
          "only.", "nu-gap 'zero at the four vertices, but not zero in the intermediate flight region'",
          check_fig2, _NEEDS),
    Claim("fujimori", "fujimori.fig1", "Fig. 1", "The nu-gap of the LTI design model grows monotonically away from "
          "its design point.", "'monotonously increased' from (7000 m, 50 m/s)", check_fig1, _NEEDS),
    Claim("fujimori", "fujimori.fig4", "Figs. 1 and 4, Eq. 43", "Fix-LQR is robustly stable only near its design "
          "point.", "robust stability 'near the design point'", check_fig4, _NEEDS),
    Claim("fujimori", "fujimori.fig5", "Figs. 2 and 5, Eq. 43", "GS-ss is robustly stable only near the four "
          "vertices.", "robust stability 'near ... the four vertices'", check_fig5, _NEEDS),
    Claim("fujimori", "fujimori.fig6", "Figs. 3 and 6, Eq. 43", "GS-dsc is robustly stable over the entire flight "
          "region.", "'guaranteed over the entire flight region by GS-dsc'", check_fig6, _NEEDS),
    Claim("fujimori", "fujimori.lmi", "Eqs. 15-23", "The LMIs give gain-scheduled feedback laws that stabilise the "
          "LPV system (quadratic stability at the vertices).", "stabilising gains", check_closed_loop, _NEEDS),
    Claim("fujimori", "fujimori.figs7-9", "Figs. 7-9", "With GS-dsc the design-model response equals the LPV "
          "response; with Fix-LQR and GS-ss the model error shows.",
          "'no difference between both responses' (Fig. 9); differences in Figs. 7-8", check_figs789, _NEEDS),
    Claim("fujimori", "fujimori.sec6-time-varying", "Sec. 6", "GS-dsc stabilises the responses in a time-varying "
          "simulation across the flight region.", "'GS-dsc may show acceptable control performance also in the "
          "nonlinear time-varying simulation'", check_time_varying),
]
