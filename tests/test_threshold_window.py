"""The window choice of the threshold design (``harness.thresholds.choose``): the median design delay is held to
2 s for each fault kind whose delay the filter sets (bias, loss of effectiveness), not pooled over all faults.

Truth: closed forms of the windowed RMS test (:func:`design.fdi.alarm.rms_series`, s_k = (1 - a) s_{k-1} + a r_k^2
with a = 1 - exp(-h / T)): a step b from zero crosses tau at t = -T ln(1 - tau^2 / b^2); a residual that is A on
every other sample and 0 between has an rms of A at T = 0 and tends to A / sqrt(2) for T >> h.
"""
import math

import numpy as np
import pytest

from harness.thresholds import DELAY_KINDS, MAX_MEDIAN_DELAY_S, choose, meets_delay

STEP = 0.01                     # s
RUN_S = 60.0
ONSET = 30.0
A = 1.0


def _runs(with_kinds=True):
    """20 fault-free runs (A on every other sample) and one run per fault: 2 large biases (2 A), 3 small ones
    (0.75 A), 6 large losses (2 A) and a small stuck fault (0.75 A), each a step from zero at the onset."""
    n = int(RUN_S / STEP)
    t = np.arange(n) * STEP
    runs = []
    for _ in range(20):
        r = np.zeros(n)
        r[::2] = A
        runs.append({"time": t, "step": STEP, "grace": 5.0, "faults": [], "turbulence": "none",
                     "residuals": {"elevator": r}, "fault_kinds": []})
    for kind, b, count in (("bias", 2 * A, 2), ("bias", 0.75 * A, 3), ("loss_of_effectiveness", 2 * A, 6),
                           ("stuck", 0.75 * A, 1)):
        for _ in range(count):
            r = np.where(t >= ONSET, b, 0.0)
            runs.append({"time": t, "step": STEP, "grace": 5.0, "faults": [("elevator", ONSET, math.inf)],
                         "turbulence": "none", "residuals": {"elevator": r}, "fault_kinds": [kind]})
    if not with_kinds:
        for run in runs:
            del run["fault_kinds"]
    return runs


def _crossing(tau, b, window):
    return -window * math.log1p(-(tau / b) ** 2)


def test_the_window_meets_the_delay_of_each_kind_not_the_pooled_median():
    """At T = 4 s the pooled median delay is fast (eight fast faults of twelve) and every fault is detected, but
    the small biases are slow (3 of 5 biases, about 9 s): the per-kind criterion rules T = 4 s out and takes
    T = 0 (biases and losses at 0 s, the small biases and the stuck fault missed)."""
    chosen, table = choose(_runs(), ["elevator"], 1.0, windows=(0.0, 4.0))
    r0, r4 = table["elevator"]
    assert r0["threshold"] == pytest.approx(A, rel=1e-12)
    assert r4["threshold"] == pytest.approx(A / math.sqrt(2.0), rel=0.01)
    slow = _crossing(r4["threshold"], 0.75 * A, 4.0)
    fast = _crossing(r4["threshold"], 2 * A, 4.0)
    assert slow > 8.0 and fast < 0.6
    assert r4["detected"] == r4["fault_runs"] == 12
    assert r4["median_delay_s"] == pytest.approx(fast, abs=STEP)
    assert r4["median_delay_by_kind_s"]["bias"] == pytest.approx(slow, abs=STEP)
    assert r4["median_delay_by_kind_s"]["loss_of_effectiveness"] == pytest.approx(fast, abs=STEP)
    assert r4["detected_by_kind"] == {"bias": 5, "loss_of_effectiveness": 6, "stuck": 1}
    assert r0["detected_by_kind"] == {"bias": 2, "loss_of_effectiveness": 6, "stuck": 0}
    assert r0["median_delay_by_kind_s"] == {"bias": 0.0, "loss_of_effectiveness": 0.0, "stuck": None}
    assert r0["fault_runs_by_kind"] == {"bias": 5, "loss_of_effectiveness": 6, "stuck": 1}
    assert not meets_delay(r4) and meets_delay(r0)
    assert chosen["elevator"] == {"threshold": r0["threshold"], "window": 0.0}


def test_a_slow_stuck_fault_does_not_rule_a_window_out():
    """The stuck fault's delay is the manoeuvre's: only :data:`DELAY_KINDS` are held to 2 s."""
    assert "stuck" not in DELAY_KINDS
    row = {"median_delay_s": 9.0, "fault_runs_by_kind": {"bias": 3, "stuck": 4},
           "median_delay_by_kind_s": {"bias": 1.5, "stuck": 9.0}}
    assert meets_delay(row)
    row["median_delay_by_kind_s"]["bias"] = MAX_MEDIAN_DELAY_S + 0.01
    assert not meets_delay(row)
    row["median_delay_by_kind_s"]["bias"] = None          # no bias detected: not fast
    assert not meets_delay(row)


def test_design_runs_without_kinds_keep_the_pooled_median():
    """Runs saved before the fault kinds were recorded: the pooled median (fast at T = 4 s), and the highest
    detection wins (T = 4 s, 12 of 12)."""
    chosen, table = choose(_runs(with_kinds=False), ["elevator"], 1.0, windows=(0.0, 4.0))
    assert "median_delay_by_kind_s" not in table["elevator"][1]
    assert chosen["elevator"]["window"] == 4.0


def _script(name):
    import importlib.util
    import os
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts", f"{name}.py")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_decay_rate_study_refilters_the_residual_exactly():
    """scripts/decay_rate_study.py: the bank's recursion r_k = a r_k-1 + (1 - a) v_k run on a step v = b from
    sample 1 on at one rate, re-filtered at another, is the closed form b (1 - a'^k) of that rate; at the same rate
    it gives the residual back."""
    study = _script("decay_rate_study")
    n, b = 500, 3.0
    k = np.arange(n)
    for rate, new in ((0.5, 2.0), (2.0, 0.25), (1.0, 1.0)):
        a, a2 = math.exp(-rate * STEP), math.exp(-new * STEP)
        r = b * (1.0 - a ** k)                          # the step response at ``rate`` (r_0 = 0)
        out = study.refilter(r, STEP, rate, new)
        assert np.allclose(out, b * (1.0 - a2 ** k), rtol=0.0, atol=1e-9 * b), (rate, new)


def test_stuck_visibility_healthy_actuator_is_the_closed_form_lag():
    """scripts/stuck_visibility.py: the healthy actuator from x0 under a constant command u is u + (x0 - u)
    exp(-(t - t0) / tau) (exact per step); with a rate limit it moves at that rate until the lag is slower; the
    position limit clips the command."""
    sv = _script("stuck_visibility")
    t = np.arange(400) * STEP
    cmd = np.full(400, 0.1)
    out = sv.healthy_response(cmd, t, 100, 0.0, 0.5)
    assert np.all(np.isnan(out[:100]))
    assert np.allclose(out[100:], 0.1 * (1.0 - np.exp(-(t[100:] - t[100]) / 0.5)), atol=1e-12)
    fast = sv.healthy_response(cmd, t, 0, 0.0, 0.01, rate_limit=1.0)
    assert np.allclose(fast[:10], t[:10] * 1.0, atol=1e-12)         # 1 rad/s while the lag would be faster
    assert fast[10] - fast[9] < 0.01 * 1.0                          # then the lag: (0.1 - 0.09)(1 - e^-1)
    clipped = sv.healthy_response(cmd * 10.0, t, 0, 0.0, 0.01, limit=0.2)
    assert clipped.max() <= 0.2 + 1e-12 and clipped[-1] == pytest.approx(0.2, rel=1e-9)


def test_the_slope_test_reads_a_bias_once_its_window_follows_the_onset():
    """scripts/decay_rate_study.py slope_series: a step b in the innovation from sample k0 on (the bank's residual
    b (1 - a^(k - k0 + 1)) there) makes the integrated innovation a ramp of slope b: the least-squares slope over
    the last N samples is 0 while the window lies before k0 and b (to rounding) once it lies after."""
    study = _script("decay_rate_study")
    n, k0, b, rate, T = 3000, 1500, 2.5e4, 0.5, 2.0
    a = math.exp(-rate * STEP)
    k = np.arange(n)
    r = np.where(k >= k0, b * (1.0 - a ** (k - k0 + 1)), 0.0)
    s = study.slope_series(r, STEP, rate, T)
    N = int(round(T / STEP))
    assert np.allclose(s[N - 1:k0], 0.0, atol=1e-6 * b)
    assert np.allclose(s[k0 + N - 1:], b, rtol=1e-9)
    assert np.all(np.diff(s[k0 - 1:k0 + N]) >= -1e-6 * b)         # it rises monotonically in between
