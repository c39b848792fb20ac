"""Surface actuators, engine lag, and actuator faults (alone and through the plant)."""
import math

import numpy as np
import pytest

from models.actuators import ActuatorBank, ActuatorError, Engine
from models.aircraft_data import load_aircraft
from models.faults import CHANNELS, ChannelFaults, FaultError, FaultSchedule, TimedFault
from models.plant import IDX, AircraftPlant

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def data():
    return load_aircraft("faser")


@pytest.fixture(scope="module")
def bank(data):
    return ActuatorBank(data)


@pytest.fixture(scope="module")
def plant(data):
    return AircraftPlant(data)


def simulate_bank(bank, delta0, command, t_end, dt):
    """RK4 of the actuator bank alone; returns times (N,) and states (N, 6)."""
    n = int(round(t_end / dt))
    x = np.array(delta0, dtype=float)
    out = [x.copy()]
    for _ in range(n):
        k1 = bank.derivatives(x, command)
        k2 = bank.derivatives(x + 0.5 * dt * k1, command)
        k3 = bank.derivatives(x + 0.5 * dt * k2, command)
        k4 = bank.derivatives(x + dt * k3, command)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.arange(n + 1) * dt, np.array(out)


def test_bank_names_and_limits(bank):
    assert bank.names == CHANNELS[1:]
    assert np.allclose(bank.position_limit, 25 * DEG)
    assert np.allclose(bank.rate_limit, 150 * DEG)
    assert np.allclose(bank.bandwidth, 2 * math.pi * 8)


def test_rate_limit_respected_in_step_response(bank):
    dt = 1e-4
    cmd = np.full(6, 20 * DEG)
    t, x = simulate_bank(bank, np.zeros(6), cmd, 0.4, dt)
    rate = np.diff(x, axis=0) / dt
    assert rate.max() <= bank.rate_limit[0] * (1 + 1e-9)
    # The limit is active: the first 0.1 s is a ramp at exactly the rate limit
    # (unlimited, the lag would start at bandwidth * 20 deg = 17.5 rad/s).
    ramp = t <= 0.1
    assert np.allclose(x[ramp, 0], bank.rate_limit[0] * t[ramp], atol=1e-12)
    assert x[-1, 0] == pytest.approx(20 * DEG, abs=1e-6)


def test_position_limit_respected(bank):
    cmd = np.array([40, -40, 30, -90, 25, 0]) * DEG
    t, x = simulate_bank(bank, np.zeros(6), cmd, 1.0, 1e-3)
    assert np.all(np.abs(x) <= bank.position_limit * (1 + 1e-12))
    assert np.allclose(x[-1], np.clip(cmd, -25 * DEG, 25 * DEG), atol=1e-9)


def test_small_step_matches_first_order_exponential(bank):
    # 2 deg < rate_limit / bandwidth (3 deg): the rate limit never acts.
    step = 2 * DEG
    delta0 = np.array([0.0, 1.0, -1.0, 0.0, 0.5, -0.5]) * DEG
    cmd = delta0 + np.array([step, -step, step, -step, step, -step])
    t, x = simulate_bank(bank, delta0, cmd, 0.2, 1e-4)
    w = bank.bandwidth[0]
    exact = cmd + (delta0 - cmd) * np.exp(-w * t)[:, None]
    assert np.max(np.abs(x - exact)) < 1e-10


def test_surface_starting_outside_limit_is_driven_back(bank):
    x = np.full(6, 30 * DEG)
    d = bank.derivatives(x, np.full(6, 30 * DEG))
    assert np.all(d < 0.0)


def test_engine_lag_and_saturation(data):
    eng = Engine(data)
    tau = data.engine_time_constant
    assert eng.derivative(5.0, 15.0, 40.0) == pytest.approx((15.0 - 5.0) / tau)
    assert eng.derivative(5.0, 60.0, 40.0) == pytest.approx((40.0 - 5.0) / tau)
    assert eng.derivative(5.0, -10.0, 40.0) == pytest.approx((0.0 - 5.0) / tau)
    # Analytic response to a step below saturation.
    T, dt, T_cmd = 2.0, 1e-3, 12.0
    for _ in range(500):
        k1 = eng.derivative(T, T_cmd, 40.0)
        k2 = eng.derivative(T + 0.5 * dt * k1, T_cmd, 40.0)
        k3 = eng.derivative(T + 0.5 * dt * k2, T_cmd, 40.0)
        k4 = eng.derivative(T + dt * k3, T_cmd, 40.0)
        T += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert T == pytest.approx(T_cmd + (2.0 - T_cmd) * math.exp(-0.5 / tau), abs=1e-9)
    with pytest.raises(ActuatorError, match="^max_thrust:"):
        eng.derivative(5.0, 10.0, -1.0)


# ---------------------------------------------------------------- faults alone
def test_channel_faults_apply():
    f = ChannelFaults(effectiveness=[1, 0.5, 1, 1, 1, 1, 0.25],
                      bias=[2.0, 0, 0.01, 0, 0, 0, 0], additive=[0, 0, 0, 0, 0, 0.02, 0])
    a = np.array([10.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    assert np.allclose(f.apply(a), [12.0, 0.05, 0.11, 0.1, 0.1, 0.12, 0.025])
    assert not f.is_healthy and ChannelFaults.healthy().is_healthy


@pytest.mark.parametrize("value, channel", [(1.5, "elevator"), (-0.1, "rudder"), (math.nan, "thrust"),
                                            (math.inf, "left_flap")])
def test_bad_effectiveness_rejected(value, channel):
    eff = np.ones(7)
    eff[CHANNELS.index(channel)] = value
    with pytest.raises(FaultError) as err:
        ChannelFaults(effectiveness=eff)
    msg = str(err.value)
    assert msg.startswith(f"{channel}.effectiveness:") and "\n" not in msg
    assert isinstance(err.value, ValueError)


def test_non_finite_bias_and_wrong_shape_rejected():
    with pytest.raises(FaultError, match="^right_aileron.bias:"):
        ChannelFaults(bias=[0, 0, math.nan, 0, 0, 0, 0])
    with pytest.raises(FaultError, match="^additive: shape"):
        ChannelFaults(additive=np.zeros(6))


def test_timed_fault_validation():
    with pytest.raises(FaultError, match="^channel:"):
        TimedFault("aileron", "bias", 1.0, magnitude=0.1)
    with pytest.raises(FaultError, match="^elevator.kind:"):
        TimedFault("elevator", "hardover", 1.0, magnitude=0.1)
    with pytest.raises(FaultError, match="^elevator.loss_of_effectiveness.magnitude:"):
        TimedFault("elevator", "loss_of_effectiveness", 1.0, magnitude=1.2)
    with pytest.raises(FaultError, match="^rudder.stuck.magnitude:"):
        TimedFault("rudder", "stuck", 1.0, magnitude=0.1)
    with pytest.raises(FaultError, match="^rudder.bias.stop:"):
        TimedFault("rudder", "bias", 2.0, 1.0, magnitude=0.1)
    with pytest.raises(FaultError, match="^thrust.bias.magnitude:"):
        TimedFault("thrust", "bias", 2.0, magnitude=math.nan)


def test_schedule_gives_faults_at_time():
    sched = FaultSchedule([
        TimedFault("elevator", "loss_of_effectiveness", 1.0, 3.0, 0.5),
        TimedFault("elevator", "loss_of_effectiveness", 2.0, magnitude=0.5),
        TimedFault("rudder", "stuck", 1.5),
        TimedFault("thrust", "bias", 0.5, 1.0, -3.0),
        TimedFault("left_aileron", "additive", 0.0, magnitude=lambda t: 0.01 * t),
    ])
    f = sched.at(0.0)
    assert f.is_healthy
    f = sched.at(0.75)
    assert f.bias[0] == -3.0 and f.effectiveness[1] == 1.0 and f.additive[3] == pytest.approx(0.0075)
    f = sched.at(1.0)                     # stop is exclusive, start inclusive
    assert f.bias[0] == 0.0 and f.effectiveness[1] == 0.5 and not f.stuck[6]
    f = sched.at(2.5)
    assert f.effectiveness[1] == pytest.approx(0.25) and f.stuck[6]
    assert f.stuck.sum() == 1 and np.count_nonzero(f.effectiveness != 1.0) == 1
    assert sched.at(3.0).effectiveness[1] == 0.5
    assert sched.change_times() == [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]


# ---------------------------------------------------------------- faults in the plant
def base_state(plant):
    return plant.initial_state({"V": 22.0, "alpha": 0.08, "theta": 0.08, "h": 200.0,
                                "elevator": -0.04, "right_aileron": 0.02, "left_aileron": -0.02,
                                "rudder": 0.01, "thrust": 9.0})


def test_loe_halves_delivered_deflection(plant):
    x = base_state(plant)
    cmd = plant.hold_commands(x)
    loe = FaultSchedule([TimedFault("elevator", "loss_of_effectiveness", 0.0, magnitude=0.5)]).at(0.0)
    out = plant.outputs(x, loe)
    assert out["elevator_eff"] == pytest.approx(0.5 * out["delta_elevator"])
    assert out["rudder_eff"] == out["delta_rudder"]
    # The airframe sees half the deflection: same as a healthy plant with the
    # elevator at half its position (rigid-body part of the derivative).
    x_half = x.copy()
    x_half[IDX["delta_elevator"]] *= 0.5
    d_loe = plant.derivatives(x, cmd, loe)
    d_half = plant.derivatives(x_half, cmd)
    assert np.allclose(d_loe[:12], d_half[:12], rtol=1e-13, atol=1e-13)
    assert not np.allclose(d_loe[:12], plant.derivatives(x, cmd)[:12])
    # The actuator itself is unaffected: still held at its position.
    assert d_loe[IDX["delta_elevator"]] == 0.0


def test_bias_shifts_by_the_bias(plant):
    x = base_state(plant)
    faults = ChannelFaults(bias=[-2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.03])
    out = plant.outputs(x, faults)
    assert out["rudder_eff"] == pytest.approx(out["delta_rudder"] + 0.03)
    assert out["thrust_eff"] == pytest.approx(out["thrust"] - 2.0)
    x_shift = x.copy()
    x_shift[IDX["delta_rudder"]] += 0.03
    x_shift[IDX["thrust"]] -= 2.0
    cmd = plant.hold_commands(x)
    assert np.allclose(plant.derivatives(x, cmd, faults)[:12], plant.derivatives(x_shift, cmd)[:12],
                       rtol=1e-13, atol=1e-13)


def test_stuck_freezes_actuator_while_command_moves(plant):
    x = base_state(plant)
    sched = FaultSchedule([TimedFault("elevator", "stuck", 0.2, 0.6), TimedFault("thrust", "stuck", 0.2, 0.6)])
    dt = 0.01
    log = []
    for k in range(100):
        t = k * dt
        cmd = plant.hold_commands(x)
        cmd[1] = -0.04 + 0.1 * math.sin(2 * math.pi * t)        # elevator command keeps moving
        cmd[2] = 0.05 * math.sin(2 * math.pi * t)               # an unfaulted surface
        cmd[0] = 9.0 + 5.0 * t
        x = plant.step_rk4(x, cmd, sched.at(t), dt, 4)
        log.append((t + dt, x[IDX["delta_elevator"]], x[IDX["thrust"]], x[IDX["delta_right_aileron"]]))
    log = np.array(log)
    frozen = (log[:, 0] > 0.2 + 1e-9) & (log[:, 0] < 0.6 + 1e-9)
    at_onset = log[np.argmin(np.abs(log[:, 0] - 0.2)), 1:]
    assert np.all(log[frozen, 1] == at_onset[0])
    assert np.all(log[frozen, 2] == at_onset[1])
    assert np.ptp(log[frozen, 3]) > 0.01                        # other surfaces still move
    after = log[:, 0] > 0.65
    assert np.ptp(log[after, 1]) > 0.01                         # released after stop


def test_additive_signal_through_schedule(plant):
    x = base_state(plant)
    sched = FaultSchedule([TimedFault("right_flap", "additive", 1.0, magnitude=lambda t: 0.01 * (t - 1.0))])
    assert plant.outputs(x, sched.at(0.5))["right_flap_eff"] == 0.0
    assert plant.outputs(x, sched.at(3.0))["right_flap_eff"] == pytest.approx(0.02)


def test_plant_rejects_non_faults_object(plant):
    x = base_state(plant)
    with pytest.raises(ValueError, match="^faults:"):
        plant.derivatives(x, plant.hold_commands(x), {"elevator": 0.5})
