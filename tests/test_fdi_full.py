"""The full-model FDI bank of the seven channels: Proposition 4 decides the groups (checked against
the input Jacobian itself and against constructed directions), the scheduling reproduces the rigid
body, and the FMU bank detects and isolates faults on the lateral channels without setting off the
longitudinal residuals (and the other way round) in co-simulation."""
import math
import os

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, built_fmus


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


@pytest.fixture(scope="module")
def reference():
    from design.fdi.full_model import reference_matrices
    from design.flight.trim import trim
    from models.aircraft_data import load_aircraft
    from models.rigid_body import RigidBodyModel
    rb = RigidBodyModel(load_aircraft("faser"))
    point = trim(rb, 25.0, 100.0, 0.0, thrust_limit="none")
    A, B = reference_matrices(rb, point)
    return rb, point, A, B


def test_set_partitions_are_counted_by_the_bell_numbers():
    from design.fdi.full_model import set_partitions
    assert [sum(1 for _ in set_partitions(range(n))) for n in range(8)] == [1, 1, 2, 5, 15, 52, 203, 877]
    parts = list(set_partitions("abcd"))
    assert len({tuple(sorted(tuple(sorted(g)) for g in p)) for p in parts}) == len(parts)


def test_grouping_of_constructed_directions():
    """Directions e1, e2, -e1, e1 + e3 with C = I: a and c share a line, d is independent of both:
    the finest grouping is {a, c}, {b}, {d}."""
    from design.fdi.full_model import finest_isolable_grouping
    n = 8
    e = np.eye(n)
    dirs = {"a": e[0], "b": e[1], "c": -e[0], "d": e[0] + e[2]}
    best = finest_isolable_grouping(np.zeros((n, n)), dirs, channels=("a", "b", "c", "d"))
    assert best == [[["a", "c"], ["b"], ["d"]]]


def test_faser_aileron_pair_and_flap_pair_share_directions(reference):
    """The reason for the groups, from the Jacobian alone: the left aileron column is minus the right
    one and the two flap columns are equal; the five remaining directions are independent."""
    _, _, _, B = reference
    ra, la, rf, lf = B[:, 2], B[:, 3], B[:, 4], B[:, 5]
    assert np.linalg.norm(ra + la) <= 1e-12 * np.linalg.norm(ra)
    assert np.linalg.norm(rf - lf) <= 1e-12 * np.linalg.norm(rf)
    five = B[:, [0, 1, 2, 4, 6]]
    sv = np.linalg.svd(five / np.linalg.norm(five, axis=0), compute_uv=False)
    assert sv[-1] > 0.05


def test_proposition_4_groups_of_the_model_file():
    import json
    from design.fdi.full_model import format_isolation
    d = json.load(open(os.path.join(ARTIFACTS, "fdi_full_model.json")))
    iso = d["isolation"]
    single = {r["group"]: r["solvable"] for r in iso["per_channel"]}
    assert single == {"thrust": True, "elevator": True, "right_aileron": False, "left_aileron": False,
                      "right_flap": False, "left_flap": False, "rudder": True}
    assert iso["groups"] == ["thrust", "elevator", "right_aileron+left_aileron", "right_flap+left_flap", "rudder"]
    assert all(r["solvable"] for r in iso["per_group"])
    assert "finest isolable grouping" in format_isolation(d)


def test_scheduling_reproduces_the_rigid_body(reference):
    """A_ref y + rho = f(x, u) (the rigid-body equations) at random states and inputs."""
    from design.fdi.full_scheduling import STATES, FullScheduling
    from models.rigid_body import IDX
    rb, point, A, _ = reference
    sched = FullScheduling({"kind": "rigid-body-remainder", "aircraft": "faser", "A_ref": A.tolist()})
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.array(point.x, float)
        x[[IDX[s] for s in STATES]] += rng.normal(scale=[2, .05, .05, .5, .3, .3, .4, .1])
        u = np.array(point.u, float) + rng.normal(scale=[2] + [.05] * 6)
        y = [x[IDX[s]] for s in STATES]
        rho = sched.values(y, x[IDX["h"]], list(u))
        f = rb.derivatives(x, u)[[IDX[s] for s in STATES]]
        assert np.allclose(A @ y + np.array(rho), f, rtol=1e-12, atol=1e-12)


def _run(raw, out, fmu_dir):
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    summary = run_scenario(parse_scenario(raw, raw["name"]), str(out), fmu_dir=fmu_dir, progress=False)
    return summary, read_timeseries(os.path.join(out, "timeseries.csv"))


@pytest.fixture(scope="module")
def baseline(fmu_dir, tmp_path_factory):
    """The fault-free run with the commands of the fault runs below (35 s)."""
    from harness.fault_table import base_scenario
    return _run(base_scenario("nominal", stop_time=35.0), tmp_path_factory.mktemp("baseline"), fmu_dir)


def _fault_run(tmp_path, fmu_dir, channel, kind, baseline, magnitude=None):
    from harness.fault_table import evaluate_run, fault_scenario
    raw = fault_scenario(channel, kind, start=10.0, stop=25.0, stop_time=35.0)
    if magnitude is not None:
        raw["fault"][0]["magnitude"] = magnitude
    summary, (columns, data) = _run(raw, tmp_path / f"{channel}_{kind}", fmu_dir)
    row = evaluate_run(summary, columns, data, baseline[1])
    return summary, row, {c: data[:, i] for i, c in enumerate(columns)}


def test_fault_free_manoeuvres_raise_no_alarm_and_stay_off_the_other_axis(baseline):
    """The baseline (heading changes and flight-path square wave together): no alarm; the
    flight-path square wave alone is checked against the lateral residuals in the fault table."""
    summary, (columns, data) = baseline
    assert summary["status"] == "completed" and summary["false_alarms"] == []
    assert not data[:, [i for i, c in enumerate(columns) if c.startswith("alarm.")]].any()


@pytest.mark.parametrize("channel, kind", [("rudder", "bias"), ("right_aileron", "bias"), ("left_aileron", "additive"),
                                           ("right_flap", "bias"), ("thrust", "bias")])
def test_full_bank_detects_and_isolates_without_cross_talk(tmp_path, fmu_dir, baseline, channel, kind):
    """A fault on one channel during heading changes and a flight-path square wave: its (group)
    residual alarms, no other does, no false alarm, and what the fault adds to the residuals of the
    other axis stays below 10 % of their thresholds."""
    summary, row, _ = _fault_run(tmp_path, fmu_dir, channel, kind, baseline)
    assert row["detected"] and row["isolated"], row
    assert row["delay_s"] < 0.5
    assert summary["false_alarms"] == []
    assert row["fault_cross_axis_max_ratio"] < 0.1, row


def test_group_residual_sign_tells_the_side_it_cannot_isolate(tmp_path, fmu_dir, baseline):
    """The aileron group residual is v_right - v_left: equal biases on the two sides give residuals
    of opposite sign and about the bias in size (unit DC gain at the reference)."""
    peaks = {}
    for ch in ("right_aileron", "left_aileron"):
        _, _, d = _fault_run(tmp_path, fmu_dir, ch, "bias", baseline, magnitude=0.03)
        t, r = d["time"], d["residual.right_aileron+left_aileron"]
        peaks[ch] = np.median(r[(t > 15.0) & (t < 25.0)])
    assert peaks["right_aileron"] == pytest.approx(0.03, rel=0.2)
    assert peaks["left_aileron"] == pytest.approx(-0.03, rel=0.2)


def test_fault_table_subset(tmp_path, fmu_dir):
    """The table command's machinery on two rows: rows, Markdown, JSON and the plot."""
    from harness.fault_table import format_markdown, run_table, write_table
    rows, thr = run_table(str(tmp_path), fmu_dir, channels=("rudder",), kinds=("additive", "loss_of_effectiveness"),
                          nominal=False, progress=False, log=None)
    assert [r["kind"] for r in rows] == ["additive", "loss_of_effectiveness"]
    assert all(r["detected"] and r["isolated"] for r in rows)
    files = write_table(rows, thr, str(tmp_path))
    assert all(os.path.getsize(f) > 0 for f in files)
    assert "| rudder | additive |" in format_markdown(rows, thr)
