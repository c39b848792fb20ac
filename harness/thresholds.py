"""Alarm thresholds designed for a false-alarm rate: ``python -m harness thresholds``.

The command lives in the harness because it runs FMU campaigns (models <- design <- fmus <- harness: a
design step may not import what it runs). One call does the whole chain, deterministically:

1. **Cost check.** Before anything runs, the design campaign's fault-free flight time (every fault-free
   run's length plus each fault run's time before its onset, from the sampled parameters) must reach
   what the false-alarm target needs: with zero false alarms observed in H hours the one-sided 95 %
   upper bound of the rate is -ln(0.05) / H = 2.996 / H per hour, so a target of 1 per hour needs
   H >= 3.0 h. A smaller campaign is refused, naming the runs it would need.
2. **Disjoint seeds.** The run seeds (the scenario seed of every run, :meth:`Campaign.parameters`) of
   the design and of the evaluation campaign must not share a value, nor their ``base_seed``.
3. **Design runs.** Every run of the design campaign is co-simulated with the FMUs (local processes);
   the residuals of the filter bank FMU are kept.
4. **Choice.** For each residual c and each candidate window T (:data:`WINDOWS`), the rms series of
   the alarm test (:func:`design.fdi.alarm.rms_series`, the FMU's recursion) is computed on every run;
   the threshold tau_c(T) is the largest rms over the time c is not excused (outside its own faults and
   their grace): the smallest threshold with no false alarm in the design campaign, so the upper bound
   is 2.996 / H. With ``[fdi] threshold_rule = "tail"`` the threshold is instead extrapolated from the
   exceedance tail of the per-run peaks to ``design_false_alarms_per_hour`` shared among the residuals
   (equally, or by the weights ``[fdi] design_rate_shares``; :func:`tail_threshold`; never below the
   largest peak, so the bound holds too): the largest peak of a few hundred runs is exceeded by about one
   new run in that many, which a held-out campaign of the same size sees. The window is the candidate with
   the highest detection probability of the design campaign's faults on c (rms above tau within
   [onset, stop + grace)) among those whose median design delay is <= 2 s for each fault kind whose delay
   the filter sets (:data:`DELAY_KINDS`: biases and losses of effectiveness, each on its own; all
   candidates, if none), the shorter window (rule "max") or the lower threshold (rule "tail") on a tie.
5. **Thresholds file** ``-o FILE``: the chosen (threshold, window) per residual with the provenance
   (campaign file and sha256, base seed, runs, seeds, flight hours, fault-free hours, the bound, the
   per-window table); ``python -m fmus build --thresholds FILE`` ships it as the FMU defaults.
6. **Evaluation** (``--evaluation EVAL.toml``): the native FMUs the campaign's runs use are built with the
   file into ``--work DIR/fmus`` and the evaluation campaign runs on them (:func:`harness.campaign.run_campaign`,
   the FMUs' default alarm parameters, their ``alarm.*`` outputs); ``DIR/evaluation.md`` is the table
   (false alarms per flight hour with the 95 % interval; detection and isolation probabilities and
   delay quantiles per fault kind, channel and turbulence level) and ``DIR/evaluation.png`` its plot.
   ``--evaluate-only FILE`` runs this step alone for a committed thresholds file (:func:`evaluate_file`:
   the seeds are checked against the design seeds its provenance records); the reproduction report reads
   such held-out campaigns (``design/report/heldout.py``).
"""
import hashlib
import json
import math
import os
import sys

import numpy as np

from harness.campaign_file import CampaignError, load_campaign

#: Candidate RMS windows (s) of the alarm test.
WINDOWS = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0)
CONFIDENCE = 0.95
MAX_MEDIAN_DELAY_S = 2.0
#: The fault kinds whose detection delay the filter and the test set, each held to MAX_MEDIAN_DELAY_S on its own
#: by the window choice: a bias and a loss of effectiveness act on the residual from the onset. A stuck
#: surface is seen only once the manoeuvre moves the command away from the stuck position, so its delay is the
#: manoeuvre's (docs/fdi-evaluation-projection.md).
DELAY_KINDS = ("bias", "loss_of_effectiveness")
#: Scales of the designed threshold at which the evaluation table gives the ROC.
ROC_SCALES = (0.25, 0.5, 1.0, 2.0)


def hours_needed(target_per_hour, confidence=CONFIDENCE):
    """Fault-free flight hours for which zero false alarms give an upper bound <= the target (h)."""
    return -math.log(1.0 - confidence) / target_per_hour


def fault_free_hours(campaign):
    """Flight hours during which no fault acts in the campaign's runs (from the sampled parameters)."""
    total = 0.0
    for i in range(campaign.runs):
        p = campaign.parameters(i)
        total += campaign.stop_time if p["fault_channel"] == "none" else p["onset"]
    return total / 3600.0


def run_seeds(campaign):
    """The scenario seed of every run (list of int)."""
    return [campaign.run_seed(i) for i in range(campaign.runs)]


def check_disjoint(design, evaluation):
    """CampaignError unless the two campaigns' base seeds and run seeds differ."""
    if design.base_seed == evaluation.base_seed:
        raise CampaignError(f"--evaluation: base_seed {evaluation.base_seed} is the design campaign's; the "
                            "evaluation must use other seeds")
    shared = set(run_seeds(design)) & set(run_seeds(evaluation))
    if shared:
        raise CampaignError(f"--evaluation: {len(shared)} run seed(s) shared with the design campaign (e.g. "
                            f"{min(shared)}); choose another base_seed")


def check_same_bank(evaluation, bank):
    """CampaignError unless the evaluation campaign's runs fly the bank the thresholds are for."""
    flown = evaluation.scenario(0)[0].fdi_bank
    if flown != bank:
        raise CampaignError(f"--evaluation: fdi.bank: the evaluation campaign flies the {flown} bank; the "
                            f"thresholds are for the {bank} bank")


def design_run(campaign_raw, run_id, fmu_dir):
    """One design run: {run_id, status, time step, residuals {c: list}, faults [(channel, start, stop)],
    turbulence, error}. Never raises."""
    from harness.campaign_file import parse_campaign
    from harness.run import run_scenario
    out = {"run_id": run_id, "status": "failed", "error": None}
    try:
        campaign = parse_campaign(campaign_raw, campaign_raw.get("name", "campaign"))
        scenario, params = campaign.scenario(run_id)
        summary = run_scenario(scenario, None, fmu_dir=fmu_dir, progress=False, build_missing=False, log=None,
                               write_files=False, keep_result=True)
        result = summary.pop("result")
        if summary["status"] != "completed":
            raise RuntimeError(summary.get("failure") or summary["status"])
        out.update(status="completed", step=scenario.step_size, grace=scenario.grace,
                   turbulence=params["turbulence"],
                   faults=[(f.channel, f.start, f.stop) for f in scenario.faults],
                   fault_kinds=[f.kind for f in scenario.faults],      # the window's delay criterion (choose)
                   residuals={c.split(".", 1)[1]: np.asarray(result.column(c), dtype=float)
                              for c in result.columns if c.startswith("residual.")},
                   # each residual's channel as the aircraft has it (actual deflection, rad, or thrust, N): the
                   # loss-of-effectiveness part of the detectability bound (harness.detectability)
                   actuators=residual_actuators(result.columns, result.column),
                   time=np.asarray(result.time, dtype=float))
    except Exception as err:      # a failed run is reported, never silently dropped
        out["error"] = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"[:300]
    return out


def residual_actuators(columns, column):
    """{residual name: the actual deflection (rad) or thrust (N) of the channel it reads one to one} from a run's
    result columns (``column(name)`` -> its series): ``delta_<channel>`` or ``<channel>`` (thrust). A group
    residual of the full bank (``right_aileron+left_aileron``) has unit fault gain on its first channel (the
    projection's h_g^T L_g1 = 1, design.fdi.scheduled_projection), so it is that channel's actuator; a
    residual without such a column has none (no loss-of-effectiveness bound)."""
    from harness.metrics import GROUP_SEPARATOR
    out = {}
    for c in columns:
        if not c.startswith("residual."):
            continue
        name = c.split(".", 1)[1]
        first = name.split(GROUP_SEPARATOR)[0]
        for a in (f"delta_{first}", first):
            if a in columns and a != c:
                out[name] = np.asarray(column(a), dtype=float)
                break
    return out


def run_design_campaign(campaign, fmu_dir, workers, log):
    """Co-simulate every run (``workers`` processes); list of design_run results in run order."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing
    done = []
    ctx = multiprocessing.get_context("spawn")      # a fresh interpreter per worker (no FMU state inherited)
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(design_run, campaign.raw, i, fmu_dir) for i in range(campaign.runs)]
        for k, f in enumerate(futures):
            done.append(f.result())
            if log is not None and (k + 1) % max(1, campaign.runs // 10) == 0:
                log.write(f"thresholds: design run {k + 1} of {campaign.runs}\n")
                log.flush()
    failed = [r for r in done if r["status"] != "completed"]
    if failed:
        raise CampaignError(f"design run {failed[0]['run_id']} failed: {failed[0]['error']} ({len(failed)} failed); "
                            "a design campaign must complete every run")
    return done


#: The tail rule: the number of largest per-run fault-free peaks its exponential tail is fitted to.
TAIL_RUNS = 20
#: Quantiles of the unit exponential at which the alarm onsets of an exceeding run are measured.
_EXCESS_Q = -np.log1p(-(np.arange(10) + 0.5) / 10.0)


def rising_steps(rms, nominal):
    """The alarm onsets a threshold x would give on one run, as intervals: (lows, highs) of the samples i where
    the residual is not excused and rms rises (rms[i-1] < rms[i], rms[-1] = 0); an onset at x happens at i
    exactly when lows[i] <= x < highs[i] (the evaluation's definition, :mod:`design.fdi.detection`)."""
    rms = np.asarray(rms, dtype=float)
    prev = np.concatenate(([0.0], rms[:-1]))
    keep = nominal & (rms > prev)
    return prev[keep], rms[keep]


def onset_count(lows, highs, x):
    """The number of alarm onsets at threshold(s) x: #{i: lows[i] <= x < highs[i]} (array like x)."""
    x = np.asarray(x, dtype=float)
    return (np.searchsorted(np.sort(lows), x, side="right") - np.searchsorted(np.sort(highs), x, side="right"))


def tail_threshold(peaks, steps, hours, rate, k=TAIL_RUNS):
    """The threshold of the tail rule: the level whose false-alarm rate, extrapolated from the exceedance tail
    of the design runs, is ``rate`` per hour; never below the largest peak (no design false alarm).

    Peaks over threshold of the per-run peaks: above u, the (k+1)-th largest peak, the excesses of the k largest
    are exponential with scale beta (the Gumbel domain of the maximum of a Gaussian-like process; beta by
    maximum likelihood, their mean), so runs exceed a level x > u at the rate (k / hours) exp(-(x - u) / beta)
    per hour. An exceeding run gives m alarm onsets: m is measured on the k top runs, each at the level its
    own peak minus an exponential excess (ten quantiles of Exp(beta)), which is how far a new run exceeds a
    level in the tail (the windowless test chatters: several onsets per excursion). Solving
    m (k / hours) exp(-(tau - u) / beta) = rate: tau = u + beta ln(m k / (hours rate)).

    Parameters
    ----------
    peaks : array (n,), the largest test statistic (unit of the residual) of each run over the time its
        residual is not excused (runs with such time only)
    steps : list of n (lows, highs), each run's :func:`rising_steps`
    hours : float, h, the time the residual is not excused, over all runs
    rate : float, per hour, the design rate of this residual

    Returns
    -------
    tau : float
    fit : dict (u, beta, k, multiplicity, extrapolated: the level before the clamp to the largest peak,
        largest_peak, hours, rate_per_hour)
    """
    peaks = np.asarray(peaks, dtype=float)
    order = np.argsort(peaks)[::-1]
    k = int(min(k, peaks.size - 1))
    if k < 2 or not hours > 0:
        top = float(peaks.max()) if peaks.size else 1e-12
        return top, {"k": k, "largest_peak": top, "note": "too few runs for the tail; the largest peak"}
    x = peaks[order]
    u = float(x[k])
    beta = float(np.mean(x[:k] - u))
    counts = []
    for i in order[:k]:
        lows, highs = steps[i]
        counts.append(onset_count(lows, highs, peaks[i] - beta * _EXCESS_Q))
    m = max(1.0, float(np.mean(counts)))
    extrapolated = u + beta * math.log(max(m * k / (hours * rate), 1.0))
    tau = max(extrapolated, float(x[0]))
    return float(tau), {"u": u, "beta": beta, "k": k, "multiplicity": m, "extrapolated": float(extrapolated),
                        "largest_peak": float(x[0]), "hours": float(hours), "rate_per_hour": float(rate)}


def choose(runs, channels, target, windows=WINDOWS, rule="max", design_rate=None, shares=None):
    """The per-residual (threshold, window) and the per-window table from the design runs.

    ``rule``: "max", the threshold is the largest rms of the design runs while the residual is not excused (no
    design false alarm), a tie in detection goes to the shorter window; "tail", :func:`tail_threshold` with
    the design rate ``design_rate`` (per hour, all residuals together, default ``target``) shared among the
    residuals (:func:`residual_rates`: equally, or by the weights ``shares``), a tie in detection goes to the
    lower threshold. Either counts every time the residual is not excused, the other channels' faults
    included (an alarm there is a false alarm, as in the evaluation).

    Returns
    -------
    chosen : {c: {"threshold", "window"}}
    table : {c: [{"window_s", "threshold", "fault_runs", "detected", "detection_probability",
        "median_delay_s", "fault_free_peak_by_turbulence": {level: largest rms while not excused},
        "fault_runs_by_kind", "detected_by_kind", "median_delay_by_kind_s": {kind: ...} (runs with fault
        kinds), "tail": the fit (rule "tail")}]}

    The window: among the candidates that meet the delay criterion (:func:`meets_delay`: the median delay of
    each kind of :data:`DELAY_KINDS` at most 2 s; all candidates if none does), the highest design detection
    probability, then the tie-break of the rule.
    """
    from design.fdi.alarm import rms_series
    from harness.metrics import excused_mask, residual_of
    chosen, table = {}, {}
    rates = residual_rates(target if design_rate is None else design_rate, channels, shares)
    for c in channels:
        per_residual = rates[c]
        rows = []
        for T in windows:
            peak, series, by_level = 0.0, [], {}
            peaks, steps, hours = [], [], 0.0
            for run in runs:
                t = np.asarray(run["time"])
                faults = [_Fault(*f) for f in run["faults"]]
                rms = rms_series(run["residuals"][c], run["step"], T)
                nominal = ~excused_mask(t, faults, c, run["grace"])
                if nominal.any():
                    peak = max(peak, float(rms[nominal].max()))
                    level = run.get("turbulence", "none")
                    by_level[level] = max(by_level.get(level, 0.0), float(rms[nominal].max()))
                    if rule == "tail":
                        peaks.append(float(rms[nominal].max()))
                        steps.append(rising_steps(rms, nominal))
                    hours += float(np.count_nonzero(nominal)) * run["step"] / 3600.0
                series.append((t, faults, rms))
            fit = None
            if rule == "tail":
                tau, fit = tail_threshold(peaks, steps, hours, per_residual)
            else:
                tau = peak if peak > 0.0 else 1e-12
            delays = []
            n_fault = 0
            runs_by_kind, delays_by_kind = {}, {}
            for (t, faults, rms), run in zip(series, runs):
                kinds = run.get("fault_kinds") or [None] * len(faults)
                for f, kind in zip(faults, kinds):
                    if residual_of(f.channel, [c]) is None:
                        continue
                    n_fault += 1
                    if kind is not None:
                        runs_by_kind[kind] = runs_by_kind.get(kind, 0) + 1
                        delays_by_kind.setdefault(kind, [])
                    window = (t >= f.start) & (t < f.stop + run["grace"])
                    hits = np.flatnonzero(window & (rms > tau))
                    if hits.size:
                        delays.append(float(t[hits[0]] - f.start))
                        if kind is not None:
                            delays_by_kind[kind].append(delays[-1])
            row = {"window_s": T, "threshold": tau, "fault_runs": n_fault, "detected": len(delays),
                   "detection_probability": len(delays) / n_fault if n_fault else None,
                   "median_delay_s": float(np.median(delays)) if delays else None,
                   "fault_free_peak_by_turbulence": dict(sorted(by_level.items()))}
            if runs_by_kind:
                row["fault_runs_by_kind"] = dict(sorted(runs_by_kind.items()))
                row["detected_by_kind"] = {k: len(v) for k, v in sorted(delays_by_kind.items())}
                row["median_delay_by_kind_s"] = {k: float(np.median(v)) if v else None
                                                 for k, v in sorted(delays_by_kind.items())}
            if fit is not None:
                row["tail"] = fit
            rows.append(row)
        table[c] = rows
        pool = fast_windows(rows) or rows
        if rule == "tail":      # a tie in detection goes to the lowest threshold (a sustained bias b reads b)
            best = max(pool, key=lambda r: ((r["detection_probability"] or 0.0), -r["threshold"], -r["window_s"]))
        else:
            best = max(pool, key=lambda r: ((r["detection_probability"] or 0.0), -r["window_s"]))
        chosen[c] = {"threshold": best["threshold"], "window": best["window_s"]}
    return chosen, table


def residual_rates(design_rate, channels, shares=None):
    """Each residual's part of the tail rule's design rate (per hour): ``design_rate`` shared in proportion to
    the weights ``shares`` ({residual: weight > 0}, ``[fdi] design_rate_shares``; a residual not named weighs
    1), equally without them (None: design_rate / len(channels), the former rule). The parts sum to
    ``design_rate``, so the total budget the design states is unchanged by the sharing.

    Raises CampaignError (one line naming the key) for a share of no residual of ``channels``.
    """
    if not shares:
        return {c: design_rate / len(channels) for c in channels}
    unknown = sorted(set(shares) - set(channels))
    if unknown:
        raise CampaignError(f"fdi.design_rate_shares.{unknown[0]}: not a residual of this bank; its residuals: "
                            f"{', '.join(channels)}")
    weights = {c: float(shares.get(c, 1.0)) for c in channels}
    total = sum(weights.values())
    return {c: design_rate * w / total for c, w in weights.items()}


def meets_delay(row):
    """Whether a candidate window meets the delay criterion of the choice: the median design delay (s, over the
    detected design faults) of each kind of :data:`DELAY_KINDS` that the design has on the residual is at most
    :data:`MAX_MEDIAN_DELAY_S`; for design runs without fault kinds (saved before they were recorded), the
    median over all the residual's faults."""
    by_kind = row.get("median_delay_by_kind_s")
    if by_kind is None:
        return row["median_delay_s"] is not None and row["median_delay_s"] <= MAX_MEDIAN_DELAY_S
    kinds = [k for k in DELAY_KINDS if row["fault_runs_by_kind"].get(k)]
    if not kinds:           # only stuck faults on this residual: the pooled median
        return row["median_delay_s"] is not None and row["median_delay_s"] <= MAX_MEDIAN_DELAY_S
    return all(by_kind[k] is not None and by_kind[k] <= MAX_MEDIAN_DELAY_S for k in kinds)


def fast_windows(rows):
    """The candidate rows of one residual that meet :func:`meets_delay` (list, possibly empty)."""
    return [r for r in rows if meets_delay(r)]


DESIGN_RUNS_FILE = "design_runs.pkl"


def save_design_runs(runs, path):
    """Keep the design runs (residuals, actuators, faults) in the work folder (build/): the bound and the
    choice can be recomputed from them without re-running the campaign (:func:`load_design_runs`)."""
    import pickle
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path + ".tmp", "wb") as fh:
        pickle.dump(runs, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(path + ".tmp", path)


def load_design_runs(path):
    """The design runs saved by :func:`save_design_runs` (a file this command wrote under build/)."""
    import pickle
    with open(path, "rb") as fh:
        return pickle.load(fh)


def _finite(v):
    """JSON-ready copy: an unreached bound (inf) as the string "not reached"."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, float) and math.isinf(v):
        return "not reached"
    return v


class _Fault:
    def __init__(self, channel, start, stop):
        self.channel, self.start, self.stop = channel, start, stop


def _sha256(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def check_design_runs(runs, campaign, where="--design-runs"):
    """CampaignError (one line) unless ``runs`` (:func:`load_design_runs`) are the design runs of ``campaign``:
    one completed run per run id in order, each with the faults (channel, onset, end), turbulence level, time
    step and length the campaign samples for it (the onsets are continuous draws of its seeds, so 600 of them
    agree only for the same base seed and distribution). Runs saved without their fault kinds get them from
    the campaign (the kinds it samples for those runs). Returns the runs."""
    if not isinstance(runs, list) or len(runs) != campaign.runs:
        raise CampaignError(f"{where}: {len(runs) if isinstance(runs, list) else 'no'} design runs; the campaign "
                            f"{campaign.name} has {campaign.runs}")
    for i, run in enumerate(runs):
        scenario, params = campaign.scenario(i)
        faults = [(f.channel, f.start, f.stop) for f in scenario.faults]
        same = (isinstance(run, dict) and run.get("run_id") == i and run.get("status") == "completed"
                and [tuple(f) for f in run.get("faults", ())] == faults
                and run.get("turbulence") == params["turbulence"] and run.get("step") == scenario.step_size
                and abs(float(run["time"][-1]) - scenario.stop_time) <= scenario.step_size)
        if not same:
            raise CampaignError(f"{where}: run {i} is not the campaign {campaign.name}'s run {i} (its faults, "
                                "turbulence, step or length differ)")
        if "fault_kinds" not in run:
            run["fault_kinds"] = [f.kind for f in scenario.faults]
    return runs


def bank_residuals(fdi_fmu_path):
    """The residual names of an FDI FMU (its ``residual.*`` outputs, sorted)."""
    from fmpy import read_model_description
    md = read_model_description(fdi_fmu_path)
    return sorted(v.name.split(".", 1)[1] for v in md.modelVariables if v.name.startswith("residual."))


def design_thresholds(campaign_path, out_path, fmu_dir=None, workers=2, evaluation_path=None, work_dir=None,
                      log=sys.stderr, design_runs_path=None):
    """Run the design (and the evaluation) of the alarm thresholds; returns the thresholds document.

    ``design_runs_path``: the design runs saved by an earlier call on this campaign (``WORK/design_runs.pkl``),
    used instead of running them again (:func:`check_design_runs`): the choice's keys of ``[fdi]``
    (threshold_rule, design_false_alarms_per_hour, design_rate_shares) do not change the runs.

    Raises CampaignError (one line) for a bad or too small campaign, shared seeds, a failed run.
    """
    from design.fdi.alarm import THRESHOLDS_FORMAT, check_thresholds
    from harness.campaign_stats import rate_upper_bound
    from harness.closed_loop import FDI_KEYS
    from harness.run import locate_fmus
    campaign = load_campaign(campaign_path)
    target = campaign.target_false_alarms_per_hour
    if not target > 0:
        raise CampaignError("fdi.target_false_alarms_per_hour: the design needs a target > 0")
    if campaign.thresholds:
        raise CampaignError("fdi.thresholds: a design campaign runs the FMUs' residuals; give no thresholds")
    need, have = hours_needed(target), fault_free_hours(campaign)
    if have < need:
        per_run = have / campaign.runs
        raise CampaignError(f"runs: {campaign.runs} runs give {have:.2f} fault-free flight hours; a {CONFIDENCE:.0%} "
                            f"upper bound of {target:g} false alarm(s) per hour needs at least {need:.2f} h "
                            f"(about {math.ceil(need / per_run) if per_run > 0 else '?'} runs)")
    evaluation = load_campaign(evaluation_path) if evaluation_path else None
    if evaluation is not None:
        check_disjoint(campaign, evaluation)
        if evaluation.raw.get("aircraft") != campaign.raw.get("aircraft"):
            raise CampaignError("--evaluation: the evaluation campaign is for another aircraft")
        if evaluation.thresholds:
            raise CampaignError("--evaluation: fdi.thresholds: the evaluation runs the FMUs' defaults; give none")
    work_dir = work_dir or os.path.join("build", "thresholds")
    scenario, _ = campaign.scenario(0)
    bank = scenario.fdi_bank          # the alarm bank of the FDI FMU the runs fly (design.fdi.alarm BANKS)
    if evaluation is not None:
        check_same_bank(evaluation, bank)
    saved = None
    if design_runs_path is not None:       # checked before anything is built
        try:
            saved = load_design_runs(design_runs_path)
        except Exception as err:        # a missing file, pickle.UnpicklingError and the like: one line
            raise CampaignError(f"--design-runs: cannot read {design_runs_path}: {type(err).__name__}") from None
        saved = check_design_runs(saved, campaign)
    if fmu_dir is None:         # the native FMUs (their alarm defaults do not matter: the residuals are kept)
        fmu_dir = os.path.join(work_dir, "design_fmus")
        build_bank_fmus(fmu_dir, campaign.raw["aircraft"], bank, None, log)
    fmu_dir = os.path.abspath(fmu_dir)
    paths = locate_fmus(scenario, fmu_dir, build_missing=True, log=log)
    rule = campaign.raw.get("fdi", {}).get("threshold_rule", "max")
    design_rate = float(campaign.raw.get("fdi", {}).get("design_false_alarms_per_hour", target))
    shares = campaign.raw.get("fdi", {}).get("design_rate_shares")
    residual_rates(design_rate, bank_residuals(paths[FDI_KEYS[bank]]), shares)   # a bad name: before any run
    if saved is not None:
        runs = saved
        if log is not None:
            log.write(f"thresholds: design campaign {campaign.name}: the {len(runs)} design runs of "
                      f"{design_runs_path}\n")
    else:
        if log is not None:
            log.write(f"thresholds: design campaign {campaign.name}: {campaign.runs} runs, {have:.2f} fault-free "
                      f"flight hours (>= {need:.2f} h for a {CONFIDENCE:.0%} bound of {target:g}/h)\n")
            log.flush()
        runs = run_design_campaign(campaign, fmu_dir, workers, log)
        save_design_runs(runs, os.path.join(work_dir, DESIGN_RUNS_FILE))
    channels = sorted(runs[0]["residuals"])
    chosen, table = choose(runs, channels, target, rule=rule, design_rate=design_rate, shares=shares)
    from harness.detectability import detectability_bound
    bound = detectability_bound(runs, chosen)
    hours = sum(r["time"][-1] - r["time"][0] for r in runs) / 3600.0
    doc = {"format": THRESHOLDS_FORMAT, "version": 1, "aircraft": campaign.raw["aircraft"], "bank": bank,
           "test": "windowed RMS (design.fdi.alarm)",
           "channels": {c: {"threshold": chosen[c]["threshold"], "window": chosen[c]["window"]} for c in channels},
           "provenance": {
               "command": "python -m harness thresholds", "campaign": os.path.relpath(campaign_path),
               "campaign_sha256": _sha256(campaign_path), "base_seed": campaign.base_seed, "runs": campaign.runs,
               "seeds": run_seeds(campaign), "flight_hours": hours, "fault_free_hours": have,
               "design_false_alarms": 0, "target_false_alarms_per_hour": target, "confidence": CONFIDENCE,
               "threshold_rule": rule, "design_false_alarms_per_hour": design_rate,
               **({"design_runs_file": os.path.relpath(design_runs_path)} if saved is not None else {}),
               **({"design_rate_shares": dict(shares),
                   "design_rate_per_residual": residual_rates(design_rate, channels, shares)} if shares else {}),
               "upper_bound_per_hour": rate_upper_bound(0, have, CONFIDENCE),
               "fdi_fmu_sha256": _sha256(paths[FDI_KEYS[bank]]),
               "candidates": table, "detectability_bound": bound,
               "evaluation": None if evaluation is None else {
                   "campaign": os.path.relpath(evaluation_path), "base_seed": evaluation.base_seed,
                   "runs": evaluation.runs}}}
    check_thresholds(doc, os.path.basename(out_path), channels=channels)
    os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
    tmp = out_path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(_finite(doc), fh, indent=1, sort_keys=True, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, out_path)
    if log is not None:
        for c in channels:
            log.write(f"thresholds: residual.{c}: threshold {chosen[c]['threshold']:.6g}, window "
                      f"{chosen[c]['window']:g} s\n")
    if evaluation is not None:
        evaluate(doc, out_path, evaluation_path, work_dir, workers, log)
    return doc


def build_bank_fmus(fmu_dir, aircraft, bank, thresholds_path, log):
    """The native FMUs (this machine's binaries) of ``fmus build`` into ``fmu_dir``, and the bank's FDI FMU when
    the default build has none (the projection bank's, ``--only fdi_lon_bank``), with ``thresholds_path`` as
    the bank's alarm defaults (None: the committed ones). A folder with a build manifest is kept as it is
    when no thresholds file is given (the design runs read the residuals, not the alarms)."""
    from fmus.build import build_fmus
    from fmus.components import FMU_SPECS, OPTIONAL_SPECS, default_specs
    from harness.closed_loop import FDI_KEYS
    key = FDI_KEYS[bank]
    spec = next(s for s in FMU_SPECS + OPTIONAL_SPECS if s.harness_key == key)
    extra = spec not in default_specs(aircraft)
    thresholds = None if thresholds_path is None else [thresholds_path]
    have = os.path.isfile(os.path.join(fmu_dir, "build_manifest.json"))
    # this machine's binaries only: the FMUs run the campaign here (cross-compiling every platform with zig took
    # longer than the campaign)
    if thresholds_path is not None or not have:
        build_fmus(fmu_dir, aircraft=aircraft, backend="native", platforms="host", log=log,
                   thresholds=None if extra else thresholds)
    if extra and (thresholds_path is not None or not os.path.isfile(os.path.join(fmu_dir, spec.file_name))):
        build_fmus(fmu_dir, aircraft=aircraft, backend="native", platforms="host", log=log, only=[spec.key],
                   thresholds=thresholds)


def evaluate(doc, thresholds_path, evaluation_path, work_dir, workers, log, artifacts_dir=None, progress=False):
    """Build the native FMUs with the thresholds file and run the evaluation campaign on them; writes
    ``work_dir/evaluation.md`` and ``evaluation.png``; returns the campaign statistics.

    ``artifacts_dir``: the design artifacts folder of the FMU build (None: ``fmus build``'s default,
    build/design); ``progress``: the campaign's progress bar on stderr."""
    from fmus.build import build_fmus
    from fmus.components import DEFAULT_ARTIFACTS_DIR
    from harness.campaign import run_campaign
    fmu_dir = os.path.join(work_dir, "fmus")
    # this machine's binaries only: the FMUs run the campaign here (cross-compiling every platform with zig
    # took longer than the campaign)
    # the FMUs the campaign's runs use, no others (designing and compiling the rest took longer than the runs)
    from harness.run import scenario_fmu_keys
    campaign = load_campaign(evaluation_path)
    only = sorted({k for i in range(campaign.runs) for k in scenario_fmu_keys(campaign.scenario(i)[0])})
    build_fmus(fmu_dir, artifacts_dir=artifacts_dir or DEFAULT_ARTIFACTS_DIR, only=only, aircraft=doc["aircraft"],
               backend="native", thresholds=[thresholds_path], platforms="host", log=log)
    out = os.path.join(work_dir, "evaluation")
    stats = run_campaign(evaluation_path, out, workers=workers, fmu_dir=fmu_dir, progress=progress, log=log)
    text = evaluation_table(stats, doc, bound_check(out, doc))
    with open(os.path.join(work_dir, "evaluation.md"), "w") as fh:
        fh.write(text)
    evaluation_plot(stats, os.path.join(work_dir, "evaluation.png"))
    if log is not None:
        log.write(text)
    return stats


def evaluate_file(thresholds_path, evaluation_path, work_dir, workers=2, log=sys.stderr, artifacts_dir=None,
                  progress=False):
    """Evaluate a committed thresholds file on a held-out campaign without designing anything
    (``python -m harness thresholds --evaluate-only FILE --evaluation EVAL.toml --work DIR``): the checks of
    the design command (the file is a valid thresholds file of the campaign's aircraft, the campaign sets no
    thresholds, its base seed and run seeds are disjoint from the design's recorded in the file's
    provenance), then :func:`evaluate` (``artifacts_dir``, ``progress``: as there). Returns the campaign
    statistics.

    Raises CampaignError (one line) naming what is wrong.
    """
    from design.fdi.alarm import ThresholdsFileError, load_thresholds
    evaluation = load_campaign(evaluation_path)
    try:
        doc = load_thresholds(thresholds_path, aircraft=evaluation.raw.get("aircraft"))
    except ThresholdsFileError as err:
        raise CampaignError(f"--evaluate-only: {err}") from None
    if evaluation.thresholds:
        raise CampaignError("--evaluation: fdi.thresholds: the evaluation runs the FMUs' defaults; give none")
    check_same_bank(evaluation, doc["bank"])
    prov = doc["provenance"]
    if prov.get("base_seed") == evaluation.base_seed:
        raise CampaignError(f"--evaluation: base_seed {evaluation.base_seed} is the design campaign's; the "
                            "evaluation must use other seeds")
    shared = set(prov.get("seeds") or ()) & set(run_seeds(evaluation))
    if shared:
        raise CampaignError(f"--evaluation: {len(shared)} run seed(s) shared with the design campaign of "
                            f"{os.path.basename(thresholds_path)} (e.g. {min(shared)}); choose another base_seed")
    return evaluate(doc, thresholds_path, evaluation_path, work_dir, workers, log, artifacts_dir, progress)


def rewrite_evaluation(work_dir, thresholds_path):
    """Write ``work_dir/evaluation.md`` and ``evaluation.png`` again from the evaluation campaign's files
    (``work_dir/evaluation/statistics.json``, the runs) and the thresholds file, without running anything;
    returns the table's text."""
    from design.common.json_files import read_json
    stats = read_json(os.path.join(work_dir, "evaluation", "statistics.json"), CampaignError, "statistics file")
    doc = read_json(thresholds_path, CampaignError, "thresholds file")
    text = evaluation_table(stats, doc, bound_check(os.path.join(work_dir, "evaluation"), doc))
    with open(os.path.join(work_dir, "evaluation.md"), "w") as fh:
        fh.write(text)
    evaluation_plot(stats, os.path.join(work_dir, "evaluation.png"))
    return text


def bound_check(campaign_dir, doc):
    """Detection of the evaluation campaign's faults at and above the design's detectability bound:
    [{"residual", "kind", "bound", "runs", "detected"}] (biases of at least the bias bound, losses of at
    least the loss bound, on the residual's channel; read from ``campaign_dir/runs.parquet``)."""
    from harness.campaign import read_runs
    bound = doc["provenance"].get("detectability_bound") or {}
    rows = read_runs(campaign_dir, columns=["status", "fault_channel", "fault_kind", "magnitude", "detected"])
    rows = rows.to_pylist() if hasattr(rows, "to_pylist") else rows
    out = []
    for c, e in bound.items():
        for kind, key in (("bias", "bias"), ("loss_of_effectiveness", "loss_of_effectiveness")):
            b = e["overall"][key]
            if not isinstance(b, (int, float)) or math.isinf(b):
                continue
            mine = [r for r in rows if r["status"] == "completed" and r["fault_channel"] in c.split("+")
                    and r["fault_kind"] == kind and r["magnitude"] is not None and r["magnitude"] >= b]
            out.append({"residual": c, "kind": kind, "bound": b, "runs": len(mine),
                        "detected": sum(bool(r["detected"]) for r in mine)})
    return out


def evaluation_table(stats, doc, check=None):
    """Markdown table of an evaluation campaign's statistics (``check``: :func:`bound_check`'s rows)."""
    fa = stats["false_alarms"]
    lo, hi = fa["interval_95_per_flight_hour"]
    prov = doc["provenance"]
    lines = [f"Evaluation campaign `{stats['campaign']}` ({stats['completed']} of {stats['runs']} runs completed, "
             f"{stats['flight_hours']:.2f} flight hours), thresholds of `{prov['campaign']}` (base seed "
             f"{prov['base_seed']}, {prov['runs']} runs, {prov['fault_free_hours']:.2f} fault-free hours):", "",
             "| residual | threshold | window (s) |", "|---|---|---|"]
    for c, e in doc["channels"].items():
        lines.append(f"| {c} | {e['threshold']:.4g} | {e['window']:g} |")
    lines += ["", f"False alarms: {fa['count']} in {stats['flight_hours']:.2f} h = "
              f"{fa['per_flight_hour'] if fa['per_flight_hour'] is not None else float('nan'):.3g} per flight hour "
              f"(95 % interval {lo:.3g} to {hi:.3g}; {fa['runs_with_false_alarm']} runs with a false alarm).", ""]
    levels = stats.get("false_alarms_by_turbulence") or {}
    if levels:
        lines += ["| turbulence | flight hours | false alarms | per flight hour | 95 % interval |", "|---|---|---|---|---|"]
        for lv, e in levels.items():
            a, b = e["interval_95_per_flight_hour"]
            lines.append(f"| {lv} | {e['flight_hours']:.2f} | {e['count']} | "
                         f"{e['per_flight_hour'] if e['per_flight_hour'] is not None else float('nan'):.3g} | "
                         f"{a:.3g} to {b:.3g} |")
        lines.append("")
    lines += [
              "| channel | kind | turbulence | runs | P(detect) | P(isolate \\| detected) | delay median (s) | "
              "delay p90 (s) |", "|---|---|---|---|---|---|---|---|"]
    # per turbulence level when the statistics have it (else per channel and kind, all levels together)
    for p in stats.get("per_fault_turbulence") or [dict(q, turbulence="all", isolated_of_detected=(
            q["isolated"] / q["detected"] if q["detected"] else None)) for q in stats["per_fault"]]:
        d = p["delay"]
        iso = "-" if p["isolated_of_detected"] is None else f"{p['isolated_of_detected']:.2f}"
        med = "-" if d["median_s"] is None else f"{d['median_s']:.2f}"
        p90 = "-" if d["p90_s"] is None else f"{d['p90_s']:.2f}"
        lines.append(f"| {p['channel']} | {p['kind']} | {p['turbulence']} | {p['runs']} | "
                     f"{p['detection_probability']:.2f} | {iso} | {med} | {p90} |")
    roc = stats.get("roc") or {}
    if roc:
        lines += ["", "ROC over the threshold scale (the FMU's test statistic alarm_rms at its window, re-decided at "
                      "other thresholds from the runs; plot `evaluation/roc.png`):", "",
                  "| residual | scale | threshold | false alarms per hour | P(detect) |", "|---|---|---|---|---|"]
        for c, e in roc.items():
            grid = np.asarray(e["thresholds"], dtype=float)
            tau = doc["channels"].get(c, {}).get("threshold")
            if tau is None or grid.size == 0:
                continue
            for scale in ROC_SCALES:
                i = int(np.argmin(np.abs(np.log(grid / (scale * tau)))))
                rate, pd = e["false_alarms_per_hour"][i], e["detection_probability"][i]
                lines.append(f"| {c} | {grid[i] / tau:.2f} | {grid[i]:.4g} | "
                             f"{'-' if rate is None else f'{rate:.3g}'} | {'-' if pd is None else f'{pd:.2f}'} |")
    bound = doc["provenance"].get("detectability_bound")
    if bound:
        from harness.detectability import bound_table
        e0 = next(iter(bound.values()))
        lines += ["", f"Detectability bound (design campaign's fault-free runs, designed thresholds; detection within "
                      f"{e0['horizon_s']:g} s of the onset; bias with P >= {e0['bias_p']:g}, loss of effectiveness "
                      f"with P >= {e0['loe_p']:g}):", "", bound_table(bound).rstrip("\n")]
    if check:
        lines += ["", "Evaluation faults at and above the bound:", "",
                  "| residual | kind | bound | runs at or above | detected |", "|---|---|---|---|---|"]
        for r in check:
            lines.append(f"| {r['residual']} | {r['kind']} | {r['bound']:.3g} | {r['runs']} | {r['detected']} "
                         f"({r['detected'] / r['runs']:.2f}) |" if r["runs"] else
                         f"| {r['residual']} | {r['kind']} | {r['bound']:.3g} | 0 | - |")
    return "\n".join(lines) + "\n"


def evaluation_plot(stats, path):
    """Detection probability and isolated-of-detected per (channel, kind) and turbulence level."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    per = stats.get("per_fault_turbulence", [])
    fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(per) + 2), 4))
    x = np.arange(len(per))
    ax.bar(x - 0.2, [p["detection_probability"] for p in per], 0.4, label="detection probability")
    ax.bar(x + 0.2, [p["isolated_of_detected"] or 0.0 for p in per], 0.4, label="isolated / detected")
    ax.set_xticks(x, [f"{p['channel']}\n{p['kind'].replace('_', ' ')}\n{p['turbulence']} (n={p['runs']})"
                      for p in per], fontsize=7)
    ax.axhline(0.9, color="k", lw=0.6, ls="--")
    ax.set_ylim(0, 1.05)
    fa = stats["false_alarms"]
    ax.set_title(f"{stats['campaign']}: {fa['count']} false alarms in {stats['flight_hours']:.2f} h", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
