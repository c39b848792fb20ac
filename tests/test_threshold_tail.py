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
from harness.thresholds import choose, onset_count, rising_steps, tail_threshold

STEP = 0.01                     # s
RUN_S = 60.0


def _design(samples, rate, **kw):
    nominal = np.ones(samples.shape[1], dtype=bool)
    steps = [rising_steps(r, nominal) for r in samples]
    hours = samples.size * STEP / 3600.0
    return tail_threshold(samples.max(axis=1), steps, hours, rate, **kw)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_tail_threshold_meets_the_rate_of_exponential_samples(seed):
    """Samples Exp(beta), 100 per second: the rate of x exceedances is 360000 e^(-x / beta) per hour (repeats
    negligible that far out: an exceeding run has about one onset). The fitted level meets the design
    rate within a factor 4 (two standard errors of the scale over k = 40 excesses: 1 / sqrt(40) of the
    ln(120) = 4.8 scales extrapolated); the threshold is never below the largest design peak."""
    rng = np.random.default_rng(seed)
    beta, rate = 0.01, 0.05
    samples = rng.exponential(beta, size=(400, int(RUN_S / STEP)))
    per_hour = 3600.0 / STEP
    tau, fit = _design(samples, rate, k=40)
    assert fit["k"] == 40 and fit["beta"] == pytest.approx(beta, rel=0.4)
    assert 1.0 <= fit["multiplicity"] < 1.5     # slightly above 1: a run's second-largest sample near its peak
    x = fit["extrapolated"]
    true_rate = per_hour * math.exp(-x / beta)
    assert rate / 4.0 < true_rate < 4.0 * rate, (x, true_rate)
    assert tau == max(x, samples.max())


def test_onset_count_is_the_rising_edges_of_the_alarm():
    """onset_count(rising_steps) at any level equals the rising edges of (r > x) counted directly, where the
    residual is not excused (the evaluation's false alarms)."""
    rng = np.random.default_rng(5)
    r = np.abs(rng.normal(size=3000)).cumsum() % 3.0
    nominal = rng.random(3000) > 0.2
    lows, highs = rising_steps(r, nominal)
    for x in (0.1, 0.7, 1.5, 2.9):
        on = r > x
        direct = np.count_nonzero(on & ~np.concatenate(([False], on[:-1])) & nominal)
        assert onset_count(lows, highs, x) == direct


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
