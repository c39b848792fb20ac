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
