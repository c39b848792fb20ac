"""The tail rule of the threshold design (``harness.thresholds.tail_threshold``, ``[fdi] threshold_rule = "tail"``).

Truth: closed forms of the exceedance rate of i.i.d. samples (exponential: N e^(-x / beta) per hour; |Gaussian|:
2 N (1 - Phi(x / sigma))), the windowless test being |r| > tau; and the design's own counts (no design false
alarm at the chosen threshold).
"""
import math

import numpy as np
import pytest
from scipy.stats import norm

from harness.campaign_file import CampaignError, parse_campaign
from harness.thresholds import choose, tail_threshold

STEP = 0.01                     # s
RUN_S = 60.0


def _peaks_and_onsets(samples):
    peaks = samples.max(axis=1)

    def onsets(u):
        above = (samples > u).astype(np.int8)
        return np.count_nonzero(np.diff(above, axis=1, prepend=0) > 0, axis=1)
    return peaks, onsets


def _design(samples, rate, **kw):
    peaks, onsets = _peaks_and_onsets(samples)
    hours = samples.size * STEP / 3600.0
    return tail_threshold(peaks, onsets, hours, rate, **kw)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_tail_threshold_meets_the_rate_of_exponential_samples(seed):
    """Samples Exp(beta), 100 per second: the rate of x exceedances is 360000 e^(-x / beta) per hour (minus the
    repeats, negligible that far out). With the unbiased scale (confidence 0.5) the design rate is met within a
    factor 4 (two standard errors of the scale over k = 40 excesses, 1 / sqrt(40) of the ln(120) = 4.8 scales
    extrapolated); with the 95 % upper scale the true rate is below it."""
    rng = np.random.default_rng(seed)
    beta, rate = 0.01, 0.05
    samples = rng.exponential(beta, size=(400, int(RUN_S / STEP)))
    per_hour = 3600.0 / STEP

    def true_rate(x):
        return per_hour * math.exp(-x / beta)
    tau, fit = _design(samples, rate, k=40, confidence=0.5)
    assert fit["k"] == 40 and fit["beta_hat"] == pytest.approx(beta, rel=0.4)
    x = fit["extrapolated"]             # the fitted level (the threshold is never below the largest peak)
    assert rate / 4.0 < true_rate(x) < 4.0 * rate, (x, true_rate(x))
    assert tau == max(x, samples.max())
    tau95, fit95 = _design(samples, rate, k=40)
    assert fit95["beta_upper"] > fit95["beta_hat"] and fit95["extrapolated"] > x
    assert true_rate(fit95["extrapolated"]) < rate
    assert tau95 >= samples.max()


def test_tail_threshold_is_conservative_for_gaussian_samples():
    """|N(0, sigma)| has a lighter tail than the exponential the rule fits: the true rate at the designed
    threshold (2 N (1 - Phi(tau / sigma)) per hour) is below the design rate."""
    rng = np.random.default_rng(7)
    sigma, rate = 0.003, 0.1
    samples = np.abs(rng.normal(0.0, sigma, size=(240, int(RUN_S / STEP))))
    tau, fit = _design(samples, rate)
    true = 2.0 * 3600.0 / STEP * norm.sf(fit["extrapolated"] / sigma)
    assert true < rate and tau >= samples.max()
    assert fit["multiplicity"] >= 1.0


def test_choose_tail_counts_the_other_channels_faults_and_sets_no_design_false_alarm():
    """choose(rule="tail") on synthetic runs: the threshold is above every rms outside the residual's own faults
    (including a large excursion during another channel's fault, counted as the evaluation counts it) and above
    the "max" rule's; the fault on the residual's own channel is detected."""
    rng = np.random.default_rng(3)
    n = int(RUN_S / STEP)
    t = np.arange(n) * STEP
    runs = []
    for i in range(60):
        r = rng.normal(0.0, 0.01, n)
        faults = []
        if i == 5:                      # another channel's fault moves this residual: not excused
            faults = [("thrust", 30.0, math.inf)]
            r[t >= 30.0] += 0.05
        if i == 6:                      # its own fault: excused
            faults = [("elevator", 30.0, math.inf)]
            r[t >= 30.0] += 0.2
        runs.append({"time": t, "step": STEP, "grace": 5.0, "faults": faults, "turbulence": "none",
                     "residuals": {"elevator": r}})
    tail, table = choose(runs, ["elevator"], 1.0, windows=(0.0,), rule="tail", design_rate=0.1)
    mx, _ = choose(runs, ["elevator"], 1.0, windows=(0.0,))
    nominal_peak = max(float(np.abs(r["residuals"]["elevator"][t < 30.0] if k == 6 else
                                    r["residuals"]["elevator"]).max()) for k, r in enumerate(runs))
    assert mx["elevator"]["threshold"] == pytest.approx(nominal_peak, rel=1e-12)
    assert tail["elevator"]["threshold"] >= mx["elevator"]["threshold"]
    assert table["elevator"][0]["tail"]["hours"] == pytest.approx((59 * RUN_S + 30.0) / 3600.0, rel=1e-3)
    assert table["elevator"][0]["detected"] == 1


@pytest.mark.parametrize("key, value, text", [
    ("threshold_rule", "median", "fdi.threshold_rule: must be"),
    ("design_false_alarms_per_hour", 0.0, "fdi.design_false_alarms_per_hour: must be a number > 0"),
    ("design_false_alarms_per_hour", float("nan"), "fdi.design_false_alarms_per_hour: must be a number > 0"),
])
def test_bad_rule_keys_are_refused_naming_the_key(key, value, text):
    raw = {"name": "x", "aircraft": "faser", "runs": 2, "base_seed": 1, "stop_time": 10.0, "step_size": 0.01,
           "fdi": {key: value}}
    with pytest.raises(CampaignError, match=text):
        parse_campaign(raw)
