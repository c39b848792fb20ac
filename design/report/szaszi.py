"""Claims of Szaszi, Marcos, Balas and Bokor, "LPV detection filter design for a Boeing 747-100/200 aircraft".

The project implements the geometric design for any affine LPV model and
flies the paper's Section 6 experiment on FASER (``python -m design
fdi-sim``: H-infinity controller, elevator and thrust loss of effectiveness,
on the affine LPV plant and on the nonlinear plant); the worked example of
Appendix A is reproduced exactly (:func:`design.fdi.examples.appendix_report`);
Fig. 1 and Table 1 come from the project's 747 affine LPV model
(``python -m design fdi-model --aircraft b747``, issue 13).
"""
import contextlib
import csv
import functools
import io
import itertools
import json
import math
import os

import numpy as np

from design.report.registry import BY_CASES_RULE, Claim, Outcome, by_cases
from design.report.workspace import ROOT

DECOUPLED = 1e-6          # Appendix A: leakage and fault-free residual relative to the own-fault response
PRINTED_WRONG = 1e-2      # the printed filters leak at least this much
ESTIMATE_RTOL = 0.05      # 'exact estimation': |mean residual - mean fault| <= 5 % of the mean fault
TRANSIENT = 0.05          # a visible residual transient: peak |r| above this fraction of the threshold
SHORT_PERIOD_TOL = math.radians(0.1)   # Fig. 1: alpha (rad) and q (rad/s) errors not discernible in a plot
TABLE1_RTOL = 0.10        # Table 1: range ends within 10 % of the printed ones
TRACK_BAND = 0.05         # Fig. 4: tracking kept = error back within this fraction of the commanded change
ERROR_MARGIN = 0.10       # Fig. 7: 'larger' = the nonlinear estimate error exceeds the LPV one by 10 % of it
SETTLING_TARGET_S = {"gamma": 15.0, "V": 45.0}   # Sec. 5: the controller's settling-time objectives
CROSS_MAX = 0.10          # Sec. 5 'de-coupled': the other output's peak <= 10 % of its own commanded change
GUST_RATIO_MAX = 0.5      # Sec. 5 'rejection of gusts': closed-loop steady deviation <= half the airplane's own
SEP_EXACT = 1e-8          # Sec. 6 separation: closed-loop = open-loop fault-to-residual response (relative)
SEP_VISIBLE = 1e-3        # ... and with a 5 % error in A the loop visibly enters the residual
TRIM_ALPHA_RTOL = 0.10    # Sec. 4 trim: alpha within 10 % of the printed one
TRIM_THRUST_RTOL = 0.05   # ... thrust per engine within 5 %
TRIM_STAB_ATOL = 0.002    # ... stabiliser within 0.002 rad (0.11 deg), with the elevator held at the printed one
# What a data assumption may plausibly be (a 747-100/200 flies between about 0.8 and 1.15 of CR-2144's
# 288.8 t cruise weight, and its cg range is about 0.13-0.33 cbar about CR-2144's 0.25).
TRIM_MASS_PLAUSIBLE = (0.80, 1.15)
TRIM_CG_PLAUSIBLE = (-0.12, 0.08)
_SIM = ("fdi_sim",)
_AIRCRAFT = {"fdi_sim": "FASER", "b747_fdi_sim": "the 747"}


def _appendix(ws):
    def compute():
        from design.fdi.examples import appendix_report
        path, rel = ws.new_figure("szaszi_appendix_residuals.png")
        with contextlib.redirect_stdout(io.StringIO()) as text:
            table = appendix_report(plot_path=path)
        return {"table": table, "figure": rel if os.path.exists(path) else None, "text": text.getvalue()}
    return ws.memo("appendix", compute)


def check_appendix_algorithm(ws):
    a = _appendix(ws)
    designed = next(v for k, v in a["table"].items() if k.startswith("designed"))
    worst = max(max(v["leak"], v["fault_free"]) for v in designed.values())
    ok = worst <= DECOUPLED
    return Outcome("reproduced" if ok else "refuted",
                   "designed bank: " + "; ".join(f"r_{f}: leak {v['leak']:.1e}, fault-free {v['fault_free']:.1e}"
                                                 for f, v in designed.items()),
                   f"with rho(t) sweeping [0, 1] and random inputs, each residual's response to the other fault and "
                   f"without faults <= {DECOUPLED:g} x its response to its own fault", [a["figure"]],
                   note="The subspaces, P, H and M of Eqs. 35-42 come out of the algorithm as printed (test "
                        "tests/test_fdi_geometric.py); the values printed by the algorithm are below.",
                   numbers=designed, details=a["text"])


def check_appendix_printed(ws):
    a = _appendix(ws)
    printed = a["table"]["Eq. 48 as printed"]
    worst = max(max(v["leak"], v["fault_free"]) for v in printed.values())
    corrected = a["table"]["Eq. 48 corrected (printed D1)"]
    worst_c = max(max(v["leak"], v["fault_free"]) for v in corrected.values())
    ok = worst <= DECOUPLED
    return Outcome("reproduced" if ok else "refuted",
                   "as printed: " + "; ".join(f"r_{f}: leak {v['leak']:.2g}, fault-free {v['fault_free']:.2g}"
                                              for f, v in printed.items())
                   + f"; assembled from the printed D1 (Eq. 47): worst {worst_c:.1e}",
                   f"decoupled if leak and fault-free response <= {DECOUPLED:g} (printed filters wrong if >= "
                   f"{PRINTED_WRONG:g})", [a["figure"]],
                   note="The printed N1, G1 and G2 do not decouple; the filters assembled from the printed gains do.",
                   numbers={"printed": printed, "corrected": corrected})


def _vertices(params):
    return itertools.product(*[(p["min"], p["max"]) for p in params])


def isolability(model):
    """Proposition 4 on its own for every fault of an affine LPV model.

    Returns
    -------
    dict fault -> {others, dim_L, dim_S_star, dim_overlap}: S* is the smallest PV unobservability subspace
    containing the other faults' directions; isolable iff S* ∩ L_fault = 0 (dim_overlap 0)
    """
    from design.fdi.geometric import isolation_analysis
    return {a.fault: {"others": a.others, "dim_L": int(a.L_own.shape[1]), "dim_S_star": int(a.S_star.shape[1]),
                      "dim_overlap": int(a.overlap.shape[1])} for a in isolation_analysis(model)}


def judge_isolability(tables, errors=()):
    holds = {k: all(v["dim_overlap"] == 0 for v in t.values()) for k, t in tables.items()}
    return by_cases(holds, errors), holds


def check_isolability(ws):
    from design.fdi.affine_lpv import load_model, validate_model_dict
    from design.fdi.examples import APPENDIX_MODEL_PATH
    tables, errors = {}, []
    for label, name in (("FASER longitudinal", "fdi_model"), ("the 747", "b747_fdi_model")):
        try:
            tables[label] = isolability(validate_model_dict(ws.artifact(name)))
        except ValueError as err:
            errors.append(f"{label}: {err}")
    tables["Appendix A example"] = isolability(load_model(APPENDIX_MODEL_PATH))
    status, holds = judge_isolability(tables, errors)
    return Outcome(
        status,
        "; ".join(f"{k}: " + ", ".join(f"{f} (dim L {v['dim_L']}, dim S* {v['dim_S_star']}, dim S* ∩ L "
                                       f"{v['dim_overlap']})" for f, v in t.items()) for k, t in tables.items()),
        "for each fault: S* = the smallest parameter-varying unobservability subspace containing the other faults "
        "(PVCAISA then PVUOSA over all the A_i), isolable iff S* ∩ L = 0" + BY_CASES_RULE,
        note="The condition computed alone, before any filter is designed (design/fdi/geometric.py).", numbers={"tables": tables, "holds": holds,
                                                               "errors": errors})


def check_filter_design(ws):
    bank = ws.artifact("fdi_filters")
    params = bank["parameters"]
    rows = {}
    for f in bank["filters"]:
        N = np.asarray(f["N"], float)
        worst = max(np.linalg.eigvals(N[0] + np.tensordot(np.asarray(v), N[1:], axes=1)).real.max()
                    for v in _vertices(params))
        rows[f["fault"]] = {"insensitive_to": f["insensitive_to"], "max_real_eig_N_vertices": float(worst),
                            "max_vertex_lmi_eig": f["checks"]["max_vertex_lmi_eig"]}
    ok = all(r["max_real_eig_N_vertices"] < 0 and r["max_vertex_lmi_eig"] < 0 for r in rows.values()) and \
        len(rows) >= 2
    return Outcome("reproduced" if ok else "refuted",
                   "; ".join(f"filter for {k} (blind to {', '.join(v['insensitive_to'])}): max Re eig N over the "
                             f"{2 ** len(params)} vertices {v['max_real_eig_N_vertices']:.3g} 1/s, LMI max eig "
                             f"{v['max_vertex_lmi_eig']:.2g}" for k, v in rows.items()),
                   "one filter per fault, each blind to the others (Proposition 4), N(rho) Hurwitz at every vertex of "
                   "the parameter box (recomputed here from the filter file) and the Eq. 16 LMI negative there",
                   note="FASER longitudinal FDI model with 9 scheduling parameters and the fictitious input, instead "
                        "of the 747's.", numbers=rows)


def _run(ws, plant, faulty=True, sim="fdi_sim"):
    s = ws.artifact(sim)
    name = s["scenario"]["name"]
    want = name if faulty else f"{name}_fault_free"
    return s, next(r for r in s["runs"] if r["plant"] == plant and r["scenario"] == want)


def _figure(ws, s, tag):
    for p in s.get("files", []):
        if p.endswith(f"fdi_residuals_{tag}.png"):
            return ws.figure(p if os.path.isabs(p) else os.path.join(ROOT, p))
    return None


def _bank(ws, s, sim):
    """The filter bank the experiment ran with: the FASER artifact, or the file the 747 experiment wrote."""
    if sim == "fdi_sim":
        return ws.artifact("fdi_filters")
    path = next(p for p in s["artifacts"]["written"] if p.endswith("fdi_filters.json"))
    with open(path if os.path.isabs(path) else os.path.join(ROOT, path)) as fh:
        return json.load(fh)


def _profile(path, aircraft):
    """A committed thresholds profile (checked) and the grace of the design campaign it records (s)."""
    import tomllib
    from design.fdi.alarm import load_thresholds
    doc = load_thresholds(os.path.join(ROOT, path), aircraft=aircraft)
    with open(os.path.join(ROOT, doc["provenance"]["campaign"]), "rb") as fh:
        grace = float(tomllib.load(fh).get("fdi", {}).get("grace", 10.0))
    return doc, grace


def experiment_cases(s, doc, grace):
    """The closed-loop experiment's runs judged with a designed thresholds profile's alarm test.

    Per run of the fdi-sim experiment ``s`` (LPV and nonlinear plant with faults; both fault-free runs of the
    manoeuvre, and the nonlinear plant's fault-free run of the held-out manoeuvre, the square wave 1.4 x
    larger and its period 0.8 x, another speed step), the alarm of each residual is the profile's: the
    windowed rms of r (:func:`design.fdi.alarm.rms_series`, the FMUs' statistic; |r| at window 0) above the
    profile's threshold, judged by :func:`design.fdi.detection.detection_metrics` (the harness's definitions)
    with ``grace`` (s). No threshold comes from these runs.

    Returns
    -------
    dict case -> {"faults": n, "detected": n, "isolated": n, "false_alarms": n, "delays_s": {channel: s},
    "peak_over_threshold": {residual: peak statistic outside its excused times / threshold}}
    """
    from types import SimpleNamespace
    from design.fdi.alarm import rms_series
    from design.fdi.detection import detection_metrics, excused_mask
    name = s["scenario"]["name"]
    faults = [SimpleNamespace(channel=f["channel"], kind=f["kind"], start=float(f["start_s"]),
                              stop=math.inf if f["stop_s"] is None else float(f["stop_s"]),
                              magnitude=f.get("magnitude")) for f in s["scenario"]["faults"]]
    chans = doc["channels"]
    runs = [("lpv plant, faults", "lpv", name, faults), ("nonlinear plant, faults", "nonlinear", name, faults),
            ("lpv plant, fault-free", "lpv", f"{name}_fault_free", []),
            ("nonlinear plant, fault-free", "nonlinear", f"{name}_fault_free", []),
            ("nonlinear plant, held-out manoeuvre", "nonlinear", s["validation_scenario"]["name"], [])]
    out = {}
    for label, plant, scen, fl in runs:
        d = _csv_of(s, plant, scen, ("t_s",) + tuple(f"r_{c}" for c in chans))
        t = d["t_s"]
        step = float(np.median(np.diff(t)))
        stat = {c: rms_series(d[f"r_{c}"], step, float(e.get("window", 0.0))) for c, e in chans.items()}
        alarms = {c: stat[c] > float(e["threshold"]) for c, e in chans.items()}
        monitors = {c: (c,) for c in chans}
        per, false, _ = detection_metrics(t, fl, alarms, grace, monitors)
        peaks = {}
        for c, e in chans.items():
            free = ~excused_mask(t, fl, c, grace, (c,))
            peaks[c] = float(stat[c][free].max() / float(e["threshold"])) if free.any() else None
        out[label] = {"faults": len(per), "detected": sum(bool(f["detected"]) for f in per),
                      "isolated": sum(bool(f["isolated"]) for f in per), "false_alarms": len(false),
                      "delays_s": {f["channel"]: f["detection_delay_s"] for f in per},
                      "peak_over_threshold": peaks}
    return out


def experiment_holds(v):
    """One experiment run judged: no false alarm, every fault detected and isolated."""
    return bool(v["false_alarms"] == 0 and v["detected"] == v["faults"] and v["isolated"] == v["faults"])


def judge_detection_held_out(summaries, missing=(), runs=None):
    """Status of a detection claim over held-out campaigns (:mod:`design.report.heldout`) and, optionally,
    the experiment's runs judged with the same designed thresholds (:func:`experiment_cases`).

    ``summaries``: {case: :func:`design.report.heldout.summarize` dict}; ``missing``: [(case, reason,
    command)] of the campaigns without a current result; ``runs``: {case: :func:`experiment_cases` entry}.
    Any missing gives "not attempted" (a partial judgement would hide the missing case); else by case
    (:func:`design.report.heldout.holds`, :func:`experiment_holds`)."""
    from design.report.heldout import holds as case_holds
    if missing:
        return "not attempted", {}
    h = {k: case_holds(v) for k, v in summaries.items()}
    h.update({k: experiment_holds(v) for k, v in (runs or {}).items()})
    return by_cases(h), h


def _campaign_text(k, v):
    ub = v["false_alarm_upper_95"]
    return (f"{k}: {v['runs']} runs, {v['flight_hours']:.2f} h, false alarms {v['false_alarms']}"
            + (f" (95 % upper bound {ub:.2g}/h)" if ub is not None else "")
            + f", losses of effectiveness detected {v['loss_detected']} of {v['loss_runs']}, all faults detected "
              f"{v['detected']} of {v['fault_runs']}, isolated {v['isolated']} of {v['detected']} detected")


def _experiment_text(k, v):
    peaks = ", ".join(f"{c} {p:.2g}" for c, p in v["peak_over_threshold"].items() if p is not None)
    if not v["faults"]:
        return f"{k}: false alarms {v['false_alarms']} (peak statistic / threshold {peaks})"
    return (f"{k}: detected {v['detected']} of {v['faults']}, isolated {v['isolated']}, false alarms "
            f"{v['false_alarms']}, delays " + ", ".join(f"{c} {d:.2f} s" if d is not None else f"{c} -"
                                                       for c, d in v["delays_s"].items()))


_JUDGED = ("in each campaign: no false alarm, every loss of effectiveness (the paper's fault kind) detected, "
           "every detected fault isolated (biases and stuck surfaces shown, not judged: biases below the "
           "profile's detectability bound are missed by design, a surface stuck where the command holds it "
           "leaves nothing to see)")


def stuck_note(tables):
    """One sentence per campaign on its stuck-fault runs (:func:`design.report.heldout.stuck_table` rows)."""
    out = []
    for label, table in tables.items():
        rows = (table or {}).get("rows")
        if not rows:
            continue
        seen = [r for r in rows if r["detected"]]
        missed = [r for r in rows if not r["detected"]]
        part = "; ".join(f"run {r['run']} {r['channel']} from {r['onset_s']:.0f} s: {r['offset_over_threshold']:.2f}"
                         + (" (detected)" if r["detected"] else " (missed)") for r in rows)
        out.append(f"{label}: {len(missed)} of {len(rows)} stuck surfaces missed; max |stuck value - command| over "
                   f"the fault window / threshold: {part}"
                   + (f" (the missed ones at most {max(r['offset_over_threshold'] for r in missed):.2f}, the "
                      f"detected at least {min(r['offset_over_threshold'] for r in seen):.2f})" if missed and seen
                      else ""))
    if not out:
        return ""
    return (" A stuck surface freezes where it is at the onset: the fault the residual reads is the stuck value "
            "minus the command, so one stuck at its trim while the command holds still (steady flight after the "
            "manoeuvre) is invisible until the command moves. " + ". ".join(out)
            + " (scripts/stuck_surfaces.py replays the runs on the campaign's FMUs).")


def _held_out_outcome(ws, held_out, rule, note, runs=None, figures=()):
    """Outcome of a detection claim judged on the held-out campaigns ``held_out`` (run by the report at the
    full size when missing, :func:`design.report.heldout.held_out_result`) and the experiment cases ``runs``."""
    from design.report.heldout import held_out_result, stuck_table, summarize
    summaries, missing, read, stuck = {}, [], {}, {}
    for h in held_out:
        stats, folder, reason = held_out_result(ws, h)
        if stats is None:
            missing.append((h.label, reason, h.command()))
        else:
            summaries[h.label] = summarize(stats)
            read[h.label] = folder
            stuck[h.label] = stuck_table(ws, h, folder)
    status, holds = judge_detection_held_out(summaries, missing, runs)
    commands = [h.command() for h in held_out]
    if missing:
        return Outcome("not attempted", "-", rule,
                       note="No current result of: " + "; ".join(f"{c} ({r}); make it with: {cmd}"
                                                                  for c, r, cmd in missing) + ". " + note,
                       numbers={"missing": [{"case": c, "reason": r, "command": cmd} for c, r, cmd in missing],
                                "cases": summaries, "runs": runs or {}})
    value = "; ".join([_campaign_text(k, v) for k, v in summaries.items()]
                      + [_experiment_text(k, v) for k, v in (runs or {}).items()])
    figures = list(figures) + [t["figure"] for t in stuck.values() if t and t.get("figure")]
    return Outcome(status, value, rule, figures,
                   note=note + stuck_note(stuck) + " Campaign folders read: "
                        + "; ".join(f"{k}: {f}" for k, f in read.items())
                        + ". Commands that make them: " + "; ".join(commands) + ".",
                   numbers={"cases": summaries, "runs": runs or {}, "holds": holds, "commands": commands,
                            "folders": read, "stuck": stuck})


def check_detection(ws, sim="fdi_sim"):
    """szaszi.detection on FASER: the calm profile's held-out campaigns and the experiment's runs, judged with
    the calm profile's designed thresholds (not the experiment's own)."""
    from design.report.heldout import FASER_CALM_PROFILE, FASER_HELD_OUT
    s = ws.artifact(sim)
    doc, grace = _profile(FASER_CALM_PROFILE, "faser")
    runs = experiment_cases(s, doc, grace)
    name = s["scenario"]["name"]
    thr = ", ".join(f"{c} {e['threshold']:.3g} (window {e.get('window', 0.0):g} s)" for c, e in doc["channels"].items())
    rule = (f"thresholds: {FASER_CALM_PROFILE} ({thr}; designed by python -m harness thresholds on "
            f"{doc['provenance'].get('campaign')}, whose runs are in none of the cases); runs: its FMU campaigns "
            "that designed nothing, the held-out evaluation campaign (the design manoeuvre, other seeds) and a "
            "campaign on the paper's manoeuvre (heldout_faser_paper_manoeuvre.toml: the square wave 25-100 s of "
            f"50 s period and the 3 m/s step, which no design campaign flies), {_JUDGED}; and the fdi-sim "
            f"experiment '{name}' with the profile's alarm test (grace {grace:g} s): on the LPV and the nonlinear "
            "plant every fault detected and isolated, no false alarm, and no alarm in the fault-free runs and "
            "the held-out manoeuvre" + BY_CASES_RULE
            + "; not attempted when a campaign has no current result (the full report runs them itself, the "
              "quick one does not)")
    note = (f"Scenario '{name}' on FASER (fdi-sim). The experiment's own thresholds (2 x its fault-free peak, "
            "taken from the same manoeuvre) are not used for this row.")
    return _held_out_outcome(ws, FASER_HELD_OUT, rule, note, runs,
                             [_figure(ws, s, f"lpv_{name}"), _figure(ws, s, f"nonlinear_{name}")])


def check_exact_estimate(ws, sim="fdi_sim"):
    s, run = _run(ws, "lpv", sim=sim)
    est = run["estimation"]
    _, nl = _run(ws, "nonlinear", sim=sim)
    gains = {f["fault"]: f["dc_gain"]["over_box"] for f in _bank(ws, s, sim)["filters"]}
    ok = all(abs(v["relative_error"]) <= ESTIMATE_RTOL for v in est.values())
    return Outcome(
        "reproduced" if ok else "different setup",
        "mean residual / mean fault - 1 on the LPV plant: " + ", ".join(f"{k} {v['relative_error']:+.1%}"
                                                                       for k, v in est.items())
        + "; nonlinear plant: " + ", ".join(f"{k} {v['relative_error']:+.1%}" for k, v in nl["estimation"].items()),
        f"|mean residual - mean fault| <= {ESTIMATE_RTOL:.0%} of the mean fault over the fault window",
        [_figure(ws, s, f"lpv_{s['scenario']['name']}")],
        note=f"{_AIRCRAFT[sim]}: the elevator fault direction depends on the scheduling parameters, so the "
             "residual's frozen-rho steady-state gain to it varies over the box (elevator filter: "
             f"{gains['elevator']['min'][0]:.2f}-{gains['elevator']['max'][0]:.2f}; thrust: "
             f"{gains['thrust']['min'][0]:.3f}-{gains['thrust']['max'][0]:.3f}) and equals 1 only at the "
             "reference rho where it is normalised: the estimate is exact where the fault acts only if the "
             "gain there is 1." + (" On FASER the fault acts far from the reference condition; on the 747 near "
                                   "it (docs/models-and-data.md, the 747's closed loop)." if sim == "fdi_sim" else ""),
        numbers={"lpv": est, "nonlinear": nl["estimation"], "dc_gain_over_box": gains})


def _read_csv(path, columns):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {c: np.array([float(r[c]) for r in rows]) for c in columns}




def transient_peaks(s, thr, window=0.0):
    """Peak |r_elevator| / threshold in the 10 s after the gamma square wave starts and stops, fault-free runs
    on the LPV plant (no model difference: what is left is the filter's sampling) and on the nonlinear plant.

    ``window`` (s) > 0: the peak of the alarm test's windowed rms of r_elevator
    (:func:`design.fdi.alarm.rms_series`, the FMUs' statistic) instead of |r_elevator|.

    Returns
    -------
    dict "start t s" / "stop t s" -> {"lpv": float, "nonlinear": float}
    """
    from design.fdi.alarm import rms_series
    name = s["scenario"]["name"]
    sq = s["scenario"]["gamma_square"]
    stop = min(sq["stop_s"], s["scenario"]["duration_s"] - 10.0)
    data = {plant: _csv_of(s, plant, f"{name}_fault_free", ("t_s", "r_elevator")) for plant in ("lpv", "nonlinear")}
    for d in data.values():
        step = float(np.median(np.diff(d["t_s"]))) if d["t_s"].size > 1 else 0.0
        d["r_elevator"] = rms_series(d["r_elevator"], step, float(window))
    out = {}
    for label, t0 in (("start", sq["start_s"]), ("stop", stop)):
        row = {}
        for plant, d in data.items():
            sel = (d["t_s"] >= t0) & (d["t_s"] <= t0 + 10.0)
            row[plant] = float(np.abs(d["r_elevator"][sel]).max() / thr)
        out[f"{label} {t0:g} s"] = row
    return out


def judge_transients(peaks):
    """By window: a transient the model difference makes, visible by itself: the nonlinear plant's peak exceeds
    the LPV plant's (the filter's own sampling error, same window) by more than TRANSIENT x threshold."""
    holds = {k: v["nonlinear"] - v["lpv"] > TRANSIENT for k, v in peaks.items()}
    return by_cases(holds), holds


def check_transients(ws, sim="fdi_sim"):
    s = ws.artifact(sim)
    name = s["scenario"]["name"]
    sq = s["scenario"]["gamma_square"]
    thr = s["thresholds"]["r_elevator"]
    peaks = transient_peaks(s, thr)
    status, holds = judge_transients(peaks)
    return Outcome(
        status,
        "fault-free runs, peak |r_elevator| / threshold in the 10 s after the gamma command starts and stops, LPV "
        "plant / nonlinear plant: " + ", ".join(f"{k}: {v['lpv']:.3g} / {v['nonlinear']:.3g}" for k, v in peaks.items()),
        f"a transient of the paper's kind = the nonlinear plant's peak |r_elevator| exceeds the LPV plant's in the "
        f"same window by more than {TRANSIENT:g} x threshold (the LPV plant has no model difference, so its peak "
        "is the filter's own sampling error; what the nonlinear plant adds is the model difference's)"
        + BY_CASES_RULE,
        [_figure(ws, s, f"nonlinear_{name}_fault_free")],
        note=("The paper explains its transients by the difference between its LPV and nonlinear models while "
              "the trim changes. " + _holding(holds) + ". In a window where the LPV plant's peak is about as large as "
              "the nonlinear one's, the transient is the filter's discretisation, not the model difference.")
        + f" (Scenario '{name}': square wave {sq['start_s']:g}-{sq['stop_s']:g} s; thresholds from the "
          "experiment's own rule.)",
        numbers={"peak_over_threshold": peaks, "threshold": thr, "holds": holds})


def _calm_profile():
    """The 747's calm-air thresholds profile as committed (designed on its own design campaign)."""
    from design.fdi.alarm import load_thresholds
    from design.report.heldout import CALM_PROFILE
    return load_thresholds(os.path.join(ROOT, CALM_PROFILE), aircraft="b747")


def check_transients_b747(ws):
    """szaszi.transients on the 747, scaled by the calm profile's designed elevator threshold (not one taken
    from the experiment's own manoeuvre)."""
    from design.report.heldout import CALM_PROFILE
    s = ws.artifact("b747_fdi_sim")
    name = s["scenario"]["name"]
    sq = s["scenario"]["gamma_square"]
    doc = _calm_profile()
    entry = doc["channels"]["elevator"]
    thr, window = float(entry["threshold"]), float(entry.get("window", 0.0))
    peaks = transient_peaks(s, thr, window)
    status, holds = judge_transients(peaks)
    stat = "|r_elevator|" if window == 0.0 else f"the {window:g} s windowed rms of r_elevator"
    return Outcome(
        status,
        f"fault-free runs, peak {stat} / {thr:.3g} rad (the calm profile's designed threshold) in the 10 s after "
        "the gamma command starts and stops, LPV plant / nonlinear plant: "
        + ", ".join(f"{k}: {v['lpv']:.3g} / {v['nonlinear']:.3g}" for k, v in peaks.items()),
        f"runs: the fdi-sim experiment '{name}' (the paper's manoeuvre, which no thresholds design campaign flies), "
        f"fault-free, on the LPV and the nonlinear plant; threshold: {CALM_PROFILE} (designed by python -m harness "
        f"thresholds on {doc['provenance'].get('campaign')}, other runs and another manoeuvre), the FMUs' "
        f"alarm statistic ({stat}); a transient of the paper's kind = the nonlinear plant's peak exceeds the LPV "
        f"plant's in the same window by more than {TRANSIENT:g} x threshold (the LPV plant has no model "
        "difference, so its peak is the filter's own sampling error)" + BY_CASES_RULE,
        [_figure(ws, s, f"nonlinear_{name}_fault_free")],
        note=("The paper explains its transients by the difference between its LPV and nonlinear models while "
              "the trim changes. " + _holding(holds) + ". The threshold is the one the 747's calm-air library "
              "scenarios fly, designed on the calm design campaign; the experiment's own thresholds (2 x its "
              "fault-free peak) are no longer used for this row.")
        + f" (Scenario '{name}': square wave {sq['start_s']:g}-{sq['stop_s']:g} s.)",
        numbers={"peak_over_threshold": peaks, "threshold": thr, "window_s": window, "profile": CALM_PROFILE,
                 "holds": holds})


def check_detection_b747(ws):
    """szaszi.detection-b747: the 747's calm profile on its held-out campaigns."""
    from design.report.heldout import B747_HELD_OUT
    rule = ("runs: the FMU campaigns of the calm thresholds profile (fmus/thresholds/calm/b747_longitudinal.json, "
            "designed on thresholds_b747_calm_design.toml) that designed nothing: its held-out evaluation campaign "
            "(other seeds) and a campaign on the paper's manoeuvre (a 0.05 rad climb 25-100 s and a 10 m/s step, "
            f"which no design campaign flies); {_JUDGED}" + BY_CASES_RULE
            + "; not attempted when a campaign has no current result (the full report runs them itself, the quick "
              "one does not)")
    note = ("The fdi-sim experiment's own thresholds (taken from the same manoeuvre's fault-free run) are not used "
            "for this row; docs/fdi-evaluation.md gives the full tables.")
    return _held_out_outcome(ws, B747_HELD_OUT, rule, note)


def _holding(holds):
    yes = [k for k, v in holds.items() if v]
    no = [k for k, v in holds.items() if not v]
    return "Holds at " + (", ".join(yes) or "no window") + ("; not at " + ", ".join(no) if no else "")


def _sims(ws):
    """[(label, summary)] of the closed-loop experiments this report size made (FASER always, the 747 at full)."""
    out = []
    for sim in ("fdi_sim", "b747_fdi_sim"):
        try:
            out.append((sim, ws.artifact(sim)))
        except ValueError:
            continue
    if not out:
        raise ValueError("no closed-loop FDI experiment could be made")
    return out


def _csv_of(s, plant, scenario, columns):
    path = next(p for p in s["files"] if p.endswith(f"fdi_{plant}_{scenario}.csv"))
    return _read_csv(path if os.path.isabs(path) else os.path.join(ROOT, path), columns)


def tracking_errors(s, plant):
    """RMS of gamma - gamma_ref and V - V_ref over the last third of each fault window, and the settling bands.

    Returns
    -------
    dict channel -> {"gamma": rad, "V": m/s, "band_gamma": rad, "band_V": m/s, "window_s": [t0, t1]}; the
    bands are TRACK_BAND x the commanded changes (the square wave's amplitude, the speed step).
    """
    name = s["scenario"]["name"]
    d = _csv_of(s, plant, name, ("t_s", "gamma", "gamma_ref_rad", "V", "speed_ref_m_s"))
    band = {"gamma": TRACK_BAND * abs(s["scenario"]["gamma_square"]["amplitude_rad"]),
            "V": TRACK_BAND * abs(s["scenario"]["speed_step"]["size_m_s"])}
    out = {}
    for f in s["scenario"]["faults"]:
        stop = f["stop_s"] if f["stop_s"] is not None else s["scenario"]["duration_s"]
        t0 = stop - (stop - f["start_s"]) / 3.0
        sel = (d["t_s"] >= t0) & (d["t_s"] <= stop)
        row = {sig: float(np.sqrt(np.mean((d[sig][sel] - d[ref][sel]) ** 2)))
               for sig, ref in (("gamma", "gamma_ref_rad"), ("V", "speed_ref_m_s"))}
        row.update(band_gamma=band["gamma"], band_V=band["V"], window_s=[t0, stop])
        out[f["channel"]] = row
    return out


def judge_tracking(errors):
    """Fig. 4 by case (aircraft, plant, fault): the tracking error back within its settling bands."""
    holds = {f"{case}, {ch} fault": e["gamma"] <= e["band_gamma"] and e["V"] <= e["band_V"]
             for case, rows in errors.items() for ch, e in rows.items()}
    return by_cases(holds), holds


def check_tracking(ws):
    errors = {f"{_AIRCRAFT[sim]}, {plant} plant": tracking_errors(s, plant) for sim, s in _sims(ws)
              for plant in ("lpv", "nonlinear")}
    status, holds = judge_tracking(errors)
    return Outcome(
        status,
        "RMS tracking error over the last third of each fault window: " + "; ".join(
            f"{case}: " + ", ".join(f"{ch} fault gamma {e['gamma']:.2g} rad (band {e['band_gamma']:.2g}), "
                                    f"V {e['V']:.2g} m/s (band {e['band_V']:.2g})" for ch, e in rows.items())
            for case, rows in errors.items()),
        f"kept = RMS of gamma - gamma_ref and V - V_ref over the last third of each fault window within the "
        f"{TRACK_BAND:.0%} settling band of the commanded changes (square-wave amplitude, speed step)" + BY_CASES_RULE,
        note="The closed-loop experiments of szaszi.detection (FASER) and szaszi.detection-b747; the paper adds "
             "that the faults do affect the responses, so only the recovery is judged. A case that fails is one "
             "whose error has not settled back when the fault ends (see the responses figures of the experiment).",
        numbers={"rms": errors, "holds": holds})


def gamma_effect(s, thresholds):
    """Peak |r| / threshold on the LPV plant, fault-free, from the gamma command's start to 10 s after its stop."""
    name = s["scenario"]["name"]
    sq = s["scenario"]["gamma_square"]
    names = list(thresholds)
    d = _csv_of(s, "lpv", f"{name}_fault_free", ("t_s",) + tuple(names))
    sel = (d["t_s"] >= sq["start_s"]) & (d["t_s"] <= sq["stop_s"] + 10.0)
    return {r: float(np.abs(d[r][sel]).max() / thresholds[r]) for r in names}


def judge_gamma_effect(peaks):
    holds = {f"{case} {r}": v <= TRANSIENT for case, rows in peaks.items() for r, v in rows.items()}
    return by_cases(holds), holds


def check_gamma_effect(ws):
    peaks = {_AIRCRAFT[sim]: gamma_effect(s, s["thresholds"]) for sim, s in _sims(ws)}
    status, holds = judge_gamma_effect(peaks)
    return Outcome(
        status,
        "fault-free LPV-plant run, peak |r| / threshold while the gamma command moves: "
        + "; ".join(f"{case}: " + ", ".join(f"{r} {v:.3g}" for r, v in rows.items()) for case, rows in peaks.items()),
        f"negligible = peak |r| <= {TRANSIENT:g} x its threshold from the square wave's start to 10 s after its stop, "
        "per residual" + BY_CASES_RULE,
        note="On the LPV plant the filters see no model error, so what remains is the filters' own discretisation "
             "(zero-order hold of a moving rho).", numbers={"peak_over_threshold": peaks, "holds": holds})


def judge_nonlinear_error(errors):
    """Fig. 7 per aircraft and fault: |nonlinear relative error| > (1 + margin) |LPV relative error|."""
    holds = {k: abs(v["nonlinear"]) > (1.0 + ERROR_MARGIN) * abs(v["lpv"]) for k, v in errors.items()}
    return by_cases(holds), holds


def check_nonlinear_error(ws):
    errors = {}
    for sim, s in _sims(ws):
        _, lpv = _run(ws, "lpv", sim=sim)
        _, nl = _run(ws, "nonlinear", sim=sim)
        for ch in lpv["estimation"]:
            errors[f"{_AIRCRAFT[sim]} {ch}"] = {"lpv": lpv["estimation"][ch]["relative_error"],
                                               "nonlinear": nl["estimation"][ch]["relative_error"]}
    status, holds = judge_nonlinear_error(errors)
    return Outcome(
        status,
        "mean residual / mean fault - 1, LPV vs nonlinear plant: "
        + "; ".join(f"{k}: {v['lpv']:+.2%} vs {v['nonlinear']:+.2%}" for k, v in errors.items()),
        f"'larger' = |nonlinear error| > (1 + {ERROR_MARGIN:g}) |LPV error|, per aircraft and fault" + BY_CASES_RULE,
        note="Where it does not hold, the project's results contradict the paper's Fig. 7: the estimate error is "
             "set by the residual's steady-state gain to the fault direction (szaszi.exact), which the plant "
             "model does not change, not by the LPV-nonlinear model difference.",
        numbers={"relative_errors": errors, "holds": holds})


def check_b747_fig1(ws):
    m = ws.artifact("b747_fdi_model")
    pc = m["pulse_check"]
    err = dict(zip(pc["states"], pc["max_abs_error"]))
    ok = err["alpha"] <= SHORT_PERIOD_TOL and err["q"] <= SHORT_PERIOD_TOL
    return Outcome(
        "reproduced" if ok else "refuted",
        f"{abs(math.degrees(pc['amplitude_rad'])):g} deg elevator pulse for {pc['duration_s']:g} s at "
        f"{pc['speed_m_s']:g} m/s, {pc['altitude_m']:g} m, {pc['t_final_s']:g} s: max |LPV - nonlinear| "
        + ", ".join(f"{k} {v:.3g}" for k, v in err.items()) + " (SI)",
        f"short period indistinguishable: max |alpha error| and max |q error| <= {SHORT_PERIOD_TOL:g} rad, rad/s "
        f"(0.1 deg, 0.1 deg/s)", [ws.figure(ws.build_figure("b747_fig1_elevator_pulse.png"))],
        note="The project's 747 (NASA CR-2144 derivatives, issue 13) and its affine LPV FDI model "
             "(design/fdi/stabilizer_lpv.py), flown with rho from the LPV model's own state; the phugoid drifts "
             "apart slowly (terms frozen at the reference), as in the paper's Fig. 1.", numbers=pc)


def check_b747_table1(ws):
    rows = ws.artifact("b747_fdi_model")["table1"]
    rel = []
    for r in rows:
        span = max(abs(r["paper_min"]), abs(r["paper_max"]))
        rel.append(max(abs(r["min"] - r["paper_min"]), abs(r["max"] - r["paper_max"])) / span)
    ok = max(rel) <= TABLE1_RTOL
    table = "\n".join(f"{r['name']:18s} {r['unit']:7s} model {r['min']:11.5g} .. {r['max']:11.5g}   printed "
                      f"{r['paper_min']:11.5g} .. {r['paper_max']:11.5g}" for r in rows)
    n_ok = sum(1 for x in rel if x <= TABLE1_RTOL)
    return Outcome(
        "reproduced" if ok else "different setup",
        f"{n_ok} of {len(rows)} ranges within {TABLE1_RTOL:.0%} of the printed ends (worst end off by {max(rel):.3g} x "
        f"the printed magnitude)", f"both ends of every range within {TABLE1_RTOL:.0%} of the printed ones",
        note="Computed from the project's 747 LPV model over the stated envelope (h 3000-12000 m, alpha -2..10 deg, "
             "V 80-300 m/s). The printed ranges belong to another envelope (1/V is V 150-280 m/s: the erratum row "
             "szaszi.table1) and the control-derivative rows use the paper's own, unstated, units; where the "
             "definitions match the orders agree (docs/models-and-data.md, the 747's affine LPV model for FDI).",
        numbers={"rows": rows, "relative_difference": rel}, details=table)


def _trim_breakdown(ws):
    def compute():
        from design.report.b747_trim import trim_breakdown
        return trim_breakdown()
    return ws.memo("b747_trim_breakdown", compute)


def judge_b747_trim(numbers):
    """Status and rule of the Sec. 4 trim claim from its computed numbers.

    ``numbers``: ``paper`` and ``project`` (alpha_rad, thrust_per_engine_N, stabilizer_rad) and ``closing``
    (the mass scale and the cg shift that give the paper's alpha). Reproduced when alpha, thrust and
    stabiliser agree within the tolerances; different setup when they do not but a data assumption within
    its plausible range (mass, cg) closes the alpha; refuted when none does.
    """
    p, q, c = numbers["paper"], numbers["project"], numbers["closing"]
    agree = (abs(q["alpha_rad"] - p["alpha_rad"]) <= TRIM_ALPHA_RTOL * abs(p["alpha_rad"])
             and abs(q["thrust_per_engine_N"] - p["thrust_per_engine_N"]) <= TRIM_THRUST_RTOL * p["thrust_per_engine_N"]
             and abs(q["stabilizer_rad"] - p["stabilizer_rad"]) <= TRIM_STAB_ATOL)
    mass, cg = c["mass scale"], c["cg shift aft (cbar)"]
    closable = (math.isfinite(mass) and TRIM_MASS_PLAUSIBLE[0] <= mass <= TRIM_MASS_PLAUSIBLE[1]) or \
        (math.isfinite(cg) and TRIM_CG_PLAUSIBLE[0] <= cg <= TRIM_CG_PLAUSIBLE[1])
    status = "reproduced" if agree else ("different setup" if closable else "refuted")
    rule = (f"reproduced: |alpha - paper| <= {TRIM_ALPHA_RTOL:.0%}, thrust per engine within {TRIM_THRUST_RTOL:.0%}, "
            f"stabiliser within {TRIM_STAB_ATOL:g} rad (elevator held at the paper's); otherwise different setup "
            f"when a mass scale in [{TRIM_MASS_PLAUSIBLE[0]:g}, {TRIM_MASS_PLAUSIBLE[1]:g}] or a cg shift in "
            f"[{TRIM_CG_PLAUSIBLE[0]:g}, {TRIM_CG_PLAUSIBLE[1]:g}] cbar gives the paper's alpha, refuted when neither does")
    return status, rule


def check_b747_trim(ws):
    from design.report.b747_trim import sensitivity, table_text
    b = _trim_breakdown(ws)
    status, rule = judge_b747_trim(b)
    p, q, c = b["paper"], b["project"], b["closing"]
    sens = sensitivity(b)
    return Outcome(
        status,
        f"alpha {q['alpha_rad']:.4f} rad ({q['alpha_rad'] / p['alpha_rad'] - 1:+.0%}), thrust per engine "
        f"{q['thrust_per_engine_N']:.0f} N ({q['thrust_per_engine_N'] / p['thrust_per_engine_N'] - 1:+.1%}), "
        f"stabiliser {q['stabilizer_rad']:.4f} rad with the elevator at {q['elevator_rad']:g} rad; the paper's alpha "
        f"needs a mass scale {c['mass scale']:.3f}, or a cg {c['cg shift aft (cbar)']:+.2f} cbar aft, or an alpha axis "
        f"rotated by {c['alpha axis rotation (rad)']:+.4f} rad",
        rule,
        note="Re-trimmed with one assumption of the 747 data varied at a time (design/report/b747_trim.py). "
             f"Largest alpha change over the varied values: mass (0.8-1.1) {sens['mass scale']:.4f} rad, cg "
             f"(+-0.1 cbar) {sens['cg shift aft (cbar)']:.4f} rad, stabiliser effectiveness tau (0.3-0.6) "
             f"{sens['stabiliser tau']:.1e} rad: with the elevator held, the stabiliser's lift is fixed by the "
             "moment balance, so tau moves only the stabiliser angle, not alpha. The model reproduces CR-2144's own "
             "tabulated trim alpha at its conditions (details), so its alpha at 9000 m is CR-2144's interpolated; "
             "a weight about 10 % below CR-2144's cruise weight is the single assumption that closes the gap, the "
             "documented wing incidence (2 deg) would widen it.",
        numbers=b, details=table_text(b))


def judge_conditions(errors):
    """Status of 'similar results at other conditions': by condition, alpha and q errors within Fig. 1's bound."""
    holds = {k: v["alpha_error_rad"] <= SHORT_PERIOD_TOL and v["q_error_rad_s"] <= SHORT_PERIOD_TOL
             for k, v in errors.items()}
    return by_cases(holds), holds


def check_b747_conditions(ws):
    from design.report.b747_conditions import CONDITIONS, T_FINAL_S, pulse_errors
    errors = ws.memo("b747_pulse_conditions", pulse_errors)
    status, holds = judge_conditions(errors)
    return Outcome(
        status,
        "max |LPV - nonlinear| after the 6 deg, 4 s pulse: " + "; ".join(
            f"{k}: alpha {v['alpha_error_rad']:.2g} rad, q {v['q_error_rad_s']:.2g} rad/s" for k, v in errors.items()),
        f"at each of {len(CONDITIONS)} trims inside the envelope (own LPV model, frozen terms there), alpha and q "
        f"errors <= {SHORT_PERIOD_TOL:g} (as szaszi.fig1) over {T_FINAL_S:g} s" + BY_CASES_RULE,
        note="The paper does not say which conditions it tried; these span the FDI envelope around the Fig. 1 "
             "point (design/report/b747_conditions.py). Only the short period is compared (the phugoid, as in "
             "Fig. 1, drifts apart slowly).", numbers={"conditions": errors, "holds": holds})


def _b747_controller(ws):
    s = ws.artifact("b747_fdi_sim")
    path = next(p for p in s["artifacts"]["written"] if p.endswith("hinf_controller.json"))
    with open(path if os.path.isabs(path) else os.path.join(ROOT, path)) as fh:
        art = json.load(fh)
    sizes = {"gamma": abs(s["scenario"]["gamma_square"]["amplitude_rad"]), "V": abs(s["scenario"]["speed_step"]["size_m_s"])}

    def compute():
        from design.report.hinf_objectives import objectives
        return objectives(art, sizes)
    return ws.memo("b747_hinf_objectives", compute)


def judge_settling(o):
    holds = {k: o["settling_s"][k] <= SETTLING_TARGET_S[k] for k in SETTLING_TARGET_S}
    return by_cases(holds), holds


def judge_decoupling(o):
    holds = {k: v <= CROSS_MAX for k, v in o["cross"].items()}
    return by_cases(holds), holds


def judge_gust(o):
    holds = {f"{g} gust, {out}": v["ratio"] <= GUST_RATIO_MAX for g, rows in o["gust"].items() for out, v in rows.items()}
    return by_cases(holds), holds


_HINF_NOTE = ("The 747 controller the closed-loop experiment flies (szaszi.detection-b747), closed around its own "
              "linear design plant at its trim (design/report/hinf_objectives.py).")


def check_hinf_settling(ws):
    o = _b747_controller(ws)
    status, holds = judge_settling(o)
    return Outcome(status, f"2 % settling time: gamma {o['settling_s']['gamma']:.1f} s, V {o['settling_s']['V']:.1f} s",
                   f"gamma <= {SETTLING_TARGET_S['gamma']:g} s after a gamma_ref step, V <= {SETTLING_TARGET_S['V']:g} s "
                   "after a speed_ref step (linear closed loop)" + BY_CASES_RULE, note=_HINF_NOTE,
                   numbers={"settling_s": o["settling_s"], "holds": holds, "steps": o["steps"]})


def check_hinf_decoupling(ws):
    o = _b747_controller(ws)
    status, holds = judge_decoupling(o)
    c, sz = o["cross"], o["command_sizes"]
    return Outcome(status, f"gamma command {sz['gamma']:g} rad: peak |V| {c['gamma_step']:.1%} of the {sz['V']:g} m/s "
                           f"speed command; speed command: peak |gamma| {c['speed_step']:.1%} of the gamma command",
                   f"decoupled = the other tracked output's peak <= {CROSS_MAX:.0%} of its own commanded change in the "
                   "experiment (the linear responses scaled to the experiment's command sizes)" + BY_CASES_RULE,
                   note=_HINF_NOTE, numbers={"cross": c, "command_sizes": sz, "holds": holds})


def check_hinf_gust(ws):
    o = _b747_controller(ws)
    status, holds = judge_gust(o)
    return Outcome(status, "steady deviation per m/s of gust, closed loop / airplane alone: " + "; ".join(
                       f"{g}: gamma {r['gamma']['ratio']:.2g}, V {r['V']['ratio']:.2g}" for g, r in o["gust"].items()),
                   f"rejected = closed-loop steady deviation of gamma and V <= {GUST_RATIO_MAX:g} x the airplane's own "
                   "(controls held) for a steady head and a steady vertical gust" + BY_CASES_RULE,
                   note=_HINF_NOTE + " The gusts enter through the plant's air-relative aerodynamics (the wind "
                                     "input the aircraft FMU takes).", numbers={"gust": o["gust"], "holds": holds})


def _separation_inputs(ws):
    """[(label, model dict, bank dict, controller dict)] for FASER and, when made, the 747."""
    out = [("FASER", ws.artifact("fdi_model"), ws.artifact("fdi_filters"), ws.artifact("hinf"))]
    try:
        s = ws.artifact("b747_fdi_sim")
    except ValueError:
        return out
    files = {}
    for key in ("fdi_model.json", "fdi_filters.json", "hinf_controller.json"):
        path = next(p for p in s["artifacts"]["written"] if p.endswith(key))
        with open(path if os.path.isabs(path) else os.path.join(ROOT, path)) as fh:
            files[key] = json.load(fh)
    out.append(("the 747", files["fdi_model.json"], files["fdi_filters.json"], files["hinf_controller.json"]))
    return out


def judge_separation(results):
    holds = {k: max(v["nominal"].values()) <= SEP_EXACT and max(v["uncertain"].values()) >= SEP_VISIBLE
             for k, v in results.items()}
    return by_cases(holds), holds


def check_separation(ws):
    from design.report.separation import separation

    def compute():
        return {label: separation(m, b, c) for label, m, b, c in _separation_inputs(ws)}
    results = ws.memo("separation", compute)
    status, holds = judge_separation(results)
    return Outcome(
        status,
        "; ".join(f"{k}: max relative |H_closed - H_open| nominal {max(v['nominal'].values()):.1e}, with A x "
                  f"(1 + {v['delta']:g}) {max(v['uncertain'].values()):.2g}" for k, v in results.items()),
        f"at the reference rho, fault-to-residual frequency responses (1e-3..1e2 rad/s) with the H-infinity loop "
        f"closed and with the actuators held: equal within {SEP_EXACT:g} of the own fault's response in the "
        f"nominal case, different by at least {SEP_VISIBLE:g} when the plant's A is 5 % off the filter's model"
        + BY_CASES_RULE,
        note="Two separately built state-space systems (design/report/separation.py): the filter is fed by the "
             "measured outputs and the actuator outputs, so in the nominal case the loop cancels out of the "
             "residual, which is F_closed = F_open S^-1 seen from the inputs the filter takes.",
        numbers={"results": results, "holds": holds})


EPR_REASON = (
    "The paper names an engine model that 'transforms Engine Pressure Ratio (EPR) command inputs into thrust, Tn, "
    "based on the true airspeed' but gives neither its equations nor its data, and its printed trim 'EPR = 0.021 "
    "radians' is not an engine pressure ratio (a running turbofan's EPR is above 1; an angle unit has no meaning "
    "for it), so nothing in the paper fixes the EPR-to-thrust map. The nonlinear model it belongs to (Refs. 20-21, "
    "Marcos' thesis among them) is not public data this project has; no JT9D EPR-thrust map over Mach and altitude was found in "
    "the public sources searched, and a map invented to fit the one printed trim point would be a number "
    "typed in, not a model. The open-loop validation (szaszi.fig1) therefore holds the thrust at its trim value; with the EPR held "
    "constant, as in the paper, the thrust would follow the airspeed through the phugoid, which the project's run "
    "does not model.")


def check_b747_epr(ws):
    return Outcome("not attempted", "-", "the EPR model would be compared with the paper's trim (EPR 0.021 -> "
                   "39 439 N per engine at 241 m/s) and used in the Fig. 1 run", note=EPR_REASON)


CLAIMS = [
    Claim("szaszi", "szaszi.appendix", "Appendix A, Eqs. 30-47",
          "The design procedure (PVCAISA, PVUOSA, P_i, H_i, M_i, D0, the LMI for D1) gives residual generators that "
          "decouple the two faults of the academic example.", "decoupled residuals for f1 and f2",
          check_appendix_algorithm),
    Claim("szaszi", "szaszi.eq48", "Appendix A, Eq. 48", "The printed filters decouple the faults.",
          "N_1, G_1, N_2, G_2 as printed", check_appendix_printed,
          erratum="Szaszi et al., Appendix A: the printed N1, G1 and G2 of Eq. 48 are wrong (the filters do not "
                  "decouple); filters assembled from the printed gains do."),
    Claim("szaszi", "szaszi.prop4", "Sec. 3, Proposition 4",
          "Each fault is isolable from the others: the smallest unobservability subspace containing the other "
          "faults meets its direction only in 0.", "S* ∩ L_1 = 0 for the elevator and throttle faults",
          check_isolability, ("fdi_model", "b747_fdi_model")),
    Claim("szaszi", "szaszi.design", "Sec. 3, Proposition 4, Eq. 16",
          "For the aircraft's longitudinal LPV model with a fictitious input, elevator and thrust faults are "
          "isolable and the LMI gives quadratically stable filters.", "two filters, elevator and throttle",
          check_filter_design, ("fdi_filters",)),
    Claim("szaszi", "szaszi.detection", "Sec. 6, Figs. 5 and 7",
          "In closed loop with the H-infinity controller both faults are detected and isolated, on the LPV model and "
          "on the nonlinear model.", "'the effect of the failures is decoupled'", check_detection, _SIM),
    Claim("szaszi", "szaszi.exact", "Sec. 6, Fig. 5",
          "On the LPV model the residuals give an exact estimate of the elevator and throttle faults.",
          "'the residuals give an exact estimation of elevator and throttle fault'", check_exact_estimate,
          ("fdi_sim", "fdi_filters")),
    Claim("szaszi", "szaszi.transients", "Sec. 6, Fig. 7",
          "On the nonlinear model the elevator residual shows transients when the flight-path-angle command starts "
          "and stops (25 s and 100 s).", "transients at 25 s and 100 s", check_transients, _SIM),
    Claim("szaszi", "szaszi.fig1", "Sec. 4, Fig. 1",
          "The 747 affine LPV model reproduces the nonlinear response to a 6 deg, 4 s elevator pulse; the short "
          "period shows no discernible difference.", "'almost perfect approximation to the nonlinear model short "
          "period'", check_b747_fig1, ("b747_fdi_model",)),
    Claim("szaszi", "szaszi.table1-values", "Table 1, Appendix B",
          "The nine scheduling parameters of the 747 longitudinal LPV model range over the printed values.",
          "qbar 4103.9..43577 Pa, qbar/V 27.36..155.63, 1/V 0.0035714..0.0066667, gamma -0.349..0.349, "
          "CL_basic qbar/V 0.539..179.8, dCL/ddel qbar/V 0.196..0.400, CD_Mach qbar 73.7..1350, dCm/ddel qbar "
          "-448.4..-116.4, Cm_basic qbar -7012..4358", check_b747_table1, ("b747_fdi_model",)),
    Claim("szaszi", "szaszi.detection-b747", "Sec. 6, Figs. 5 and 7 (the 747)",
          "The same, on the project's 747 (CR-2144 derivatives) with its H-infinity loop.",
          "'the effect of the failures is decoupled'", check_detection_b747),
    Claim("szaszi", "szaszi.exact-b747", "Sec. 6, Fig. 5 (the 747)",
          "On the 747's LPV model the residuals give an exact estimate of the elevator and throttle faults.",
          "'the residuals give an exact estimation of elevator and throttle fault'",
          functools.partial(check_exact_estimate, sim="b747_fdi_sim"), ("b747_fdi_sim",)),
    Claim("szaszi", "szaszi.transients-b747", "Sec. 6, Fig. 7 (the 747)",
          "On the nonlinear 747 the elevator residual shows transients when the flight-path-angle command starts "
          "and stops (25 s and 100 s).", "transients at 25 s and 100 s",
          check_transients_b747, ("b747_fdi_sim",)),
    Claim("szaszi", "szaszi.hinf-settling", "Sec. 5",
          "The LTI H-infinity controller tracks gamma and V commands with settling times of 15 s and 45 s.",
          "settling times 15 s (gamma) and 45 s (V)", check_hinf_settling, ("b747_fdi_sim",)),
    Claim("szaszi", "szaszi.hinf-decoupling", "Sec. 5-6, Fig. 4",
          "The controller decouples the flight-path-angle and velocity commands.",
          "'de-coupled tracking'; 'the command decoupling objective is achieved'", check_hinf_decoupling,
          ("b747_fdi_sim",)),
    Claim("szaszi", "szaszi.hinf-gust", "Sec. 5", "The controller rejects gust disturbances.",
          "'the rejection of gust disturbances'", check_hinf_gust, ("b747_fdi_sim",)),
    Claim("szaszi", "szaszi.tracking", "Sec. 6, Fig. 4",
          "The controller keeps the tracking performance despite the faults.",
          "'the controller guarantees the tracking performance despite of the fault'", check_tracking, _SIM),
    Claim("szaszi", "szaszi.gamma-negligible", "Sec. 6, Fig. 5",
          "On the LPV plant the flight-path-angle command has a negligible effect on the residuals.",
          "'The impact of the flight path angle command on the residuals is negligible'", check_gamma_effect, _SIM),
    Claim("szaszi", "szaszi.nonlinear-error", "Sec. 6, Fig. 7",
          "On the nonlinear plant the fault estimation error is larger than on the LPV model.",
          "'the fault estimation error is larger than for the LPV model case'", check_nonlinear_error, _SIM),
    Claim("szaszi", "szaszi.separation", "Sec. 6 (Refs. 24-25)",
          "With no model uncertainty the closed-loop filter is the open-loop one (F_closed = F_open S^-1); with "
          "uncertainty the separation is lost.", "'F_closed = F_open S^-1 ... equivalent on the nominal case'",
          check_separation, ("fdi_model", "fdi_filters", "hinf")),
    Claim("szaszi", "szaszi.trim-b747", "Sec. 4 (trim for Fig. 1)",
          "Straight, level flight at 9000 m and 241 m/s trims at the printed alpha, thrust, elevator and stabiliser.",
          "alpha 0.0209 rad, Tn 39 439 N per engine, elevator 0.0348 rad, stabiliser -0.0094 rad", check_b747_trim),
    Claim("szaszi", "szaszi.conditions-b747", "Sec. 4",
          "Additional flight conditions and manoeuvres gave results similar to Fig. 1.",
          "'Additional flight conditions and manoeuvres were tested yielding similar results'", check_b747_conditions),
    Claim("szaszi", "szaszi.epr-b747", "Sec. 4, Fig. 1 (engine model)",
          "An engine model turns the EPR command into thrust from the true airspeed; at trim EPR 0.021 gives "
          "39 439 N per engine.", "EPR = 0.021 'radians', Tn = 39 439 N", check_b747_epr),
]
