"""The full-model FDI bank of the seven channels: Proposition 4 decides the groups (checked against
the input Jacobian itself and against constructed directions), the scheduling reproduces the rigid
body and its input Jacobian (complex step), the scheduled projections are blind to the other groups'
directions at off-reference states, the bank reproduces the filtered fault signal on a simulated
manoeuvring trajectory, and the FMU bank detects and isolates faults on every axis without setting off
the residuals of the other axis in co-simulation."""
import math
import os

import numpy as np
import pytest

from fmu_test_support import ARTIFACTS, built_native_fmus


@pytest.fixture(scope="module")
def fmu_dir():
    """The native FMUs (FMI 2.0): the co-simulations below check the bank's design in the loop; the pythonfmu
    full bank gives the same states and residuals within 1e-9 on this loop (tests/test_native_fmus.py
    test_native_full_model_bank_loop_equals_pythonfmu_loop, tests/test_alarm.py) at about ten times the cost."""
    return built_native_fmus(2)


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


def _off_reference_states(point, n=12, seed=3):
    """(x (12,), u (7,)) around the reference trim: manoeuvre-sized offsets of every state and input."""
    from design.fdi.full_scheduling import STATES
    from models.rigid_body import IDX
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = np.array(point.x, float)
        x[[IDX[s] for s in STATES]] += rng.uniform(-1, 1, 8) * [6, .1, .15, 1.5, .8, .8, .7, .3]
        x[IDX["h"]] = rng.uniform(0.0, 3000.0)
        u = np.array(point.u, float) + rng.uniform(-1, 1, 7) * ([15] + [.3] * 6)
        out.append((x, u))
    return out


def test_directions_are_the_input_jacobian_by_complex_step(reference):
    """rates_and_directions (real difference quotients) against design.flight.linearize.jacobians
    (complex step through cmath) at off-reference states: f and every column df/du_c agree."""
    from design.fdi.full_scheduling import STATES, FullScheduling
    from design.flight.linearize import jacobians
    from models.rigid_body import IDX
    rb, point, A, _ = reference
    sched = FullScheduling({"kind": "rigid-body-remainder", "aircraft": "faser", "A_ref": A.tolist()}, rb)
    rows = [IDX[s] for s in STATES]
    for x, u in _off_reference_states(point):
        f, dirs = sched.rates_and_directions(x[rows].tolist(), x[IDX["h"]], u.tolist())
        _, B = jacobians(rb, x, u)
        assert np.allclose(f, rb.derivatives(x, u)[rows], rtol=1e-13, atol=1e-12)
        L = np.array(dirs).T
        assert np.allclose(L, B[rows], rtol=1e-7, atol=1e-9 * np.abs(B[rows]).max())


def test_projection_rows_of_constructed_directions():
    """Directions e1, e2, e1 + e3 (n = 3), groups {0}, {1}, {2}: the least-norm rows are known by hand:
    h0 = e1 - e3 (h0.e1 = 1, h0.e2 = 0, h0.(e1 + e3) = 0), h1 = e2, h2 = e3; sines 1/sqrt(2), 1, 1/sqrt(2)."""
    from design.fdi.scheduled_projection import projection_rows
    L = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    H, sines = projection_rows(L, [[0], [1], [2]])
    assert np.allclose(H, [[1, 0, -1], [0, 1, 0], [0, 0, 1]], atol=1e-14)
    assert np.allclose(sines, [2 ** -0.5, 1.0, 2 ** -0.5])
    H, _ = projection_rows(L, [[0, 2], [1]])        # a group of two: blind only to e2
    assert np.allclose(H[0], [1, 0, 0]) and np.allclose(H[1], [0, 1, 0])


def test_scheduled_projections_are_blind_to_the_other_groups_off_reference(reference):
    """At off-reference states, with the directions by complex step (not the bank's code): h_g^T L_j = 0
    for every channel j outside group g (to 1e-9 of |h_g| |L_j|), h_g^T L_g1 = 1, and h_g least-norm (in
    the span of the constraint directions). The projections frozen at the reference trim, the bank of the
    first round, are not blind there: the flap group row leaks the elevator direction."""
    import json
    from design.fdi.full_scheduling import CHANNEL_INPUTS, STATES
    from design.fdi.scheduled_projection import projection_rows
    from design.flight.linearize import jacobians
    from models.rigid_body import IDX
    rb, point, _, B_ref = reference
    bank = json.load(open(os.path.join(ARTIFACTS, "fdi_full_bank.json")))
    groups = [[CHANNEL_INPUTS.index(c) for c in g["channels"]] for g in bank["groups"]]
    rows = [IDX[s] for s in STATES]
    H_ref, _ = projection_rows(B_ref, groups)
    flap = [g["name"] for g in bank["groups"]].index("right_flap+left_flap")
    elevator = CHANNEL_INPUTS.index("elevator")
    frozen_leak = []
    for x, u in _off_reference_states(point):
        L = jacobians(rb, x, u)[1][rows]
        H, sines = projection_rows(L, groups)      # the FMU computes these from its own difference quotients
        for g, members in enumerate(groups):
            assert H[g] @ L[:, members[0]] == pytest.approx(1.0, rel=1e-9)
            for j in range(L.shape[1]):
                if j not in members:
                    assert abs(H[g] @ L[:, j]) <= 1e-9 * np.linalg.norm(H[g]) * np.linalg.norm(L[:, j])
            K = L[:, [j for j in range(L.shape[1]) if j not in members] + [members[0]]]
            coef = np.linalg.lstsq(K, H[g], rcond=None)[0]
            assert np.allclose(K @ coef, H[g], atol=1e-9 * np.linalg.norm(H[g]))
        frozen_leak.append(abs(H_ref[flap] @ L[:, elevator]))
    assert max(frozen_leak) > 0.05       # rad of flap residual per rad of elevator fault


def _simulate_manoeuvre(rb, point, fault_channel, fault, t_end=15.0, dt=0.01, sub=10):
    """Open-loop FASER from the trim with sinusoidal inputs on every axis (RK4, dt / sub) and a fault
    signal v(t) added to one channel: samples (t, y (k, 8), h (k,), u_nominal (k, 7))."""
    from design.fdi.full_scheduling import STATES
    from models.rigid_body import IDX
    rows = [IDX[s] for s in STATES]
    amp = np.array([4.0, 0.02, 0.03, -0.03, 0.0, 0.0, 0.03])
    omega = np.array([0.7, 1.3, 0.9, 0.9, 0.0, 0.0, 1.1])

    def u_nom(t):
        return np.array(point.u, float) + amp * np.sin(omega * t)

    def u_true(t):
        u = u_nom(t)
        u[fault_channel] += fault(t)
        return u
    x = np.array(point.x, float)
    ts, ys, hs, us = [], [], [], []
    h = dt / sub
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        ts.append(t), ys.append(x[rows].copy()), hs.append(x[IDX["h"]]), us.append(u_nom(t))
        for i in range(sub):
            s = t + i * h
            k1 = rb.derivatives(x, u_true(s))
            k2 = rb.derivatives(x + h / 2 * k1, u_true(s + h / 2))
            k3 = rb.derivatives(x + h / 2 * k2, u_true(s + h / 2))
            k4 = rb.derivatives(x + h * k3, u_true(s + h))
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(ts), np.array(ys), np.array(hs), np.array(us)


#: {(id of the rigid body, channel, size, dt, what): result} of the manoeuvres with a step fault from 3 s and
#: of the bank flown on them: three tests read the elevator one at dt = 0.01 s (the same flight each time).
_FLOWN = {}


def _step_fault_manoeuvre(rb, point, channel, size, dt=0.01):
    """:func:`_simulate_manoeuvre` with a fault of ``size`` on ``channel`` (a name) from 3 s and dt / sub = 1 ms,
    flown once per module run (the arrays are read, never written, by the tests)."""
    from design.fdi.full_scheduling import CHANNEL_INPUTS
    key = (id(rb), channel, size, dt, "manoeuvre")
    if key not in _FLOWN:
        _FLOWN[key] = _simulate_manoeuvre(rb, point, CHANNEL_INPUTS.index(channel), lambda s: size * (s >= 3.0),
                                          dt=dt, sub=int(round(0.1 / dt)))
    return _FLOWN[key]


def _bank_on_trajectory(rb, point, channel, size, dt=0.01):
    """(the bank after the flight, t, y, residuals (k, groups)) of the bank of the build's artifacts on
    :func:`_step_fault_manoeuvre`, computed once per module run."""
    import json
    from design.fdi.full_scheduling import FullScheduling
    from design.fdi.scheduled_projection import ScheduledProjectionBank
    key = (id(rb), channel, size, dt, "bank")
    if key in _FLOWN:
        return _FLOWN[key]
    bank_file = json.load(open(os.path.join(ARTIFACTS, "fdi_full_bank.json")))
    bank = ScheduledProjectionBank(bank_file, FullScheduling(bank_file["scheduling"], rb))
    t, y, h, u = _step_fault_manoeuvre(rb, point, channel, size, dt)
    r = []
    for k in range(len(t)):
        air = calm_air_data(bank_file, y[k])
        r.append(bank.residuals(y[k], h[k], u[k], air))
        bank.advance(y[k], h[k], u[k], dt, r[-1], air)
    _FLOWN[key] = bank, t, y, np.array(r)
    return _FLOWN[key]


def calm_air_data(bank_file, y):
    """The air data (air.V, air.alpha, air.beta) at measured state y (8,) in calm air: V, alpha, beta themselves
    (the aircraft FMU's outputs without a gust), for a bank with an ``air_data`` block (fmus build's); else None."""
    return [float(v) for v in y[:3]] if "air_data" in bank_file else None


@pytest.mark.parametrize("channel, group", [("elevator", "elevator"), ("thrust", "thrust"),
                                            ("left_flap", "right_flap+left_flap"), ("rudder", "rudder")])
def test_bank_gives_the_filtered_fault_signal_on_a_manoeuvring_trajectory(reference, channel, group):
    """A simulated open-loop manoeuvre on every axis (speed, bank and sideslip changing) with a fault of
    0.02 rad (2 N for thrust) from 3 s on one channel: the group residual follows the analytic response
    v (1 - exp(-lambda (t - 3))) to 1 % of v, every other residual stays below 5 % of its FMU's default
    threshold - the directions vary along the trajectory and the projections follow them."""
    from fmus.pythonfmu.slaves.fdi_full_bank_fmu import DEFAULT_THRESHOLD
    rb, point, _, _ = reference
    size = 2.0 if channel == "thrust" else 0.02
    bank, t, y, r = _bank_on_trajectory(rb, point, channel, size)
    assert np.ptp(y[:, 0]) > 1.0 and np.ptp(y[:, 6]) > 0.1 and np.ptp(y[:, 2]) > 0.01   # it manoeuvres
    g = bank.faults.index(group)
    expected = size * (1 - np.exp(-bank.decay_rate * np.clip(t - 3.0, 0, None)))
    after = t > 3.02             # the step enters in the step where it happens: compare from the next point on
    assert np.max(np.abs(r[after, g] - expected[after])) < 0.01 * size
    assert np.max(np.abs(r[t < 3.0, g])) < 0.01 * size
    for j, name in enumerate(bank.faults):
        if j != g:
            assert np.max(np.abs(r[:, j])) < 0.05 * DEFAULT_THRESHOLD[name], name


def test_what_leaks_is_the_second_order_discretisation(reference):
    """The leak of an elevator fault into the thrust and flap residuals on that trajectory comes from the
    midpoint rule over a step (module docstring of design.fdi.scheduled_projection): halving the step
    divides it by about 4 (at least 3)."""
    rb, point, _, _ = reference
    leaks = []
    for dt in (0.01, 0.005):
        bank, t, _, r = _bank_on_trajectory(rb, point, "elevator", 0.02, dt=dt)
        leaks.append(np.max(np.abs(r[:, [bank.faults.index("thrust"), bank.faults.index("right_flap+left_flap")]]),
                            axis=0))
    assert np.all(leaks[0] > 3.0 * leaks[1]), leaks


def test_projecting_before_the_filter_removes_the_memory_error(reference):
    """The same elevator-fault trajectory (0.02 rad, a violent open-loop manoeuvre: the speed changes by
    about 20 m/s), three ways to read the flap-group residual: the projection frozen at the reference
    trim applied to the observer error (the first round's bank: about 20 x the threshold), the current
    projection applied to the observer error e (e' = -lambda e + innovation: the past directions stay in
    e, about 0.7 x), and the bank's form, the current projection applied to the innovation before the
    filter (below 5 %)."""
    import math as m
    from design.fdi.full_scheduling import CHANNEL_INPUTS, FullScheduling
    from design.fdi.scheduled_projection import projection_rows
    import json
    rb, point, _, B_ref = reference
    bank_file = json.load(open(os.path.join(ARTIFACTS, "fdi_full_bank.json")))
    groups = [[CHANNEL_INPUTS.index(c) for c in g["channels"]] for g in bank_file["groups"]]
    flap = [g["name"] for g in bank_file["groups"]].index("right_flap+left_flap")
    sched = FullScheduling(bank_file["scheduling"], rb)
    H_ref, _ = projection_rows(B_ref, groups)
    dt = 0.01
    t, y, h, u = _step_fault_manoeuvre(rb, point, "elevator", 0.02, dt)      # sub 10, as the default
    a = m.exp(-bank_file["decay_rate_1_s"] * dt)
    e, r_bank = np.zeros(8), 0.0
    peak = {"frozen": 0.0, "observer": 0.0, "bank": 0.0}
    for k in range(1, len(t)):
        f, dirs = sched.rates_and_directions(0.5 * (y[k] + y[k - 1]), 0.5 * (h[k] + h[k - 1]), 0.5 * (u[k] + u[k - 1]))
        H, _ = projection_rows(np.array(dirs).T, groups)
        d = (y[k] - y[k - 1]) / dt - np.array(f)
        e = a * e + (1 - a) * d
        r_bank = a * r_bank + (1 - a) * (H[flap] @ d)
        for key, v in (("frozen", H_ref[flap] @ e), ("observer", H[flap] @ e), ("bank", r_bank)):
            peak[key] = max(peak[key], abs(v) / 2e-3)
    assert peak["frozen"] > 5.0 and 0.2 < peak["observer"] < 2.0 and peak["bank"] < 0.05, peak
    assert peak["observer"] > 10 * peak["bank"]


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
                                           ("right_flap", "bias"), ("thrust", "bias"), ("elevator", "stuck"),
                                           ("thrust", "loss_of_effectiveness"), ("rudder", "stuck")])
def test_full_bank_detects_and_isolates_without_cross_talk(tmp_path, fmu_dir, baseline, channel, kind):
    """A fault on one channel during heading changes and a flight-path square wave: its (group)
    residual alarms, no other does, no false alarm, and the residuals of the other axis stay below
    10 % of their thresholds (in total, the manoeuvres' part included). Before the projections were
    scheduled, a stuck elevator set off the flap-group residual (19 x its threshold), a thrust loss
    of effectiveness too, and a stuck rudder took the thrust residual to 54 % of its threshold."""
    summary, row, _ = _fault_run(tmp_path, fmu_dir, channel, kind, baseline)
    assert row["detected"] and row["isolated"], row
    assert row["delay_s"] < (0.5 if kind in ("bias", "additive") else 6.0)
    assert summary["false_alarms"] == []
    assert row["cross_axis_max_ratio"] < 0.1, row
    assert row["other_max_ratio"] < 0.5, row


def test_heading_changes_keep_the_longitudinal_residuals_below_10_percent(tmp_path, fmu_dir):
    """Heading square wave +-15 deg alone (bank angles, turn rates, sideslip): the thrust, elevator and
    flap-group residuals stay below 10 % of their thresholds."""
    from harness.fault_table import axis_of, base_scenario
    summary, (columns, data) = _run(base_scenario("heading", gamma=False, stop_time=35.0), tmp_path, fmu_dir)
    assert summary["false_alarms"] == []
    thr = summary["thresholds"]
    longitudinal = [c for c in columns if c.startswith("residual.") and axis_of(c) == "longitudinal"]
    assert len(longitudinal) == 3
    assert abs(data[:, columns.index("phi")]).max() > math.radians(10.0)      # it banks
    for c in longitudinal:
        assert np.max(np.abs(data[:, columns.index(c)])) < 0.1 * thr[c], c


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


def test_bank_refuses_a_grouping_proposition_4_rejects(reference):
    """Right and left aileron as separate groups (the same direction up to sign): the bank's first step
    fails with one line naming the group and Proposition 4."""
    import json
    from design.fdi.full_scheduling import FullScheduling, STATES
    from design.fdi.scheduled_projection import ScheduledProjectionBank, ScheduledProjectionError
    from models.rigid_body import IDX
    rb, point, _, _ = reference
    bank_file = json.load(open(os.path.join(ARTIFACTS, "fdi_full_bank.json")))
    bank_file["groups"] = [{"name": c, "channels": [c]} for c in ("thrust", "elevator", "right_aileron",
                                                                  "left_aileron", "rudder")]
    bank = ScheduledProjectionBank(bank_file, FullScheduling(bank_file["scheduling"], rb))
    y = [point.x[IDX[s]] for s in STATES]
    bank.advance(y, 100.0, point.u, 0.01, air=calm_air_data(bank_file, y))
    with pytest.raises(ScheduledProjectionError, match=r"isolation: the right_aileron direction .*Proposition 4"):
        bank.residuals(y, 100.0, point.u, calm_air_data(bank_file, y))


@pytest.mark.parametrize("args, message", [
    (["--decay-rate", "-1"], "decay-rate: must be a positive number"),
    (["--decay-rate", "nan"], "--decay-rate"),
])
def test_fdi_full_bank_command_errors(tmp_path, args, message):
    import subprocess
    import sys
    from fmu_test_support import REPO
    model = os.path.join(ARTIFACTS, "fdi_full_model.json")
    proc = subprocess.run([sys.executable, "-m", "design", "fdi-full-bank", model, *args, "-o",
                           str(tmp_path / "b.json")], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=REPO))
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2


def test_fdi_full_bank_command_refuses_another_model_file(tmp_path):
    import subprocess
    import sys
    from fmu_test_support import REPO
    proc = subprocess.run([sys.executable, "-m", "design", "fdi-full-bank", os.path.join(ARTIFACTS, "fdi_model.json"),
                           "-o", str(tmp_path / "b.json")], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=REPO))
    assert proc.returncode == 2 and "not an fdi-full-model file" in proc.stderr and "Traceback" not in proc.stderr, \
        proc.stderr
