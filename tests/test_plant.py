"""Assembled plant: state layout, RK4 against solve_ivp, outputs, input checks."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from models.aircraft_data import load_aircraft
from models.atmosphere import density
from models.plant import (COMMAND_NAMES, IDX, N_STATES, OUTPUT_NAMES, STATE_NAMES, AircraftPlant,
                          PlantInputError)


@pytest.fixture(scope="module")
def plant():
    return AircraftPlant(load_aircraft("faser"))


@pytest.fixture(scope="module")
def trim_state(plant):
    """Level trim at 23 m/s, 300 m found inline (alpha = theta; V, alpha, q rates zero)."""
    V, h = 23.0, 300.0

    def residual(z):
        alpha, elevator, thrust = z
        x = plant.initial_state({"V": V, "h": h, "alpha": alpha, "theta": alpha,
                                 "elevator": elevator, "thrust": thrust})
        d = plant.derivatives(x, plant.hold_commands(x), max_thrust=100.0)
        return [d[IDX["V"]], d[IDX["alpha"]], d[IDX["q"]]]

    z, info, ok, msg = fsolve(residual, [0.06, -0.03, 8.0], xtol=1e-13, full_output=True)
    assert ok == 1, msg
    return plant.initial_state({"V": V, "h": h, "alpha": z[0], "theta": z[0],
                                "elevator": z[1], "thrust": z[2]})


def test_names_and_sizes(plant):
    assert len(STATE_NAMES) == N_STATES == 19
    assert STATE_NAMES[:12] == ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "h", "north", "east")
    assert STATE_NAMES[12] == "delta_elevator" and STATE_NAMES[18] == "thrust"
    assert COMMAND_NAMES == ("thrust_cmd", "elevator_cmd", "right_aileron_cmd", "left_aileron_cmd",
                             "right_flap_cmd", "left_flap_cmd", "rudder_cmd")
    x = plant.initial_state({"V": 20.0, "h": 10.0})
    assert tuple(plant.outputs(x)) == OUTPUT_NAMES


def test_initial_state_maps_names(plant):
    x = plant.initial_state({"V": 25.0, "alpha": 0.05, "theta": 0.07, "h": 120.0,
                             "thrust": 7.5, "elevator": -0.03, "rudder": 0.01})
    assert x[IDX["V"]] == 25.0 and x[IDX["alpha"]] == 0.05 and x[IDX["theta"]] == 0.07
    assert x[IDX["h"]] == 120.0 and x[IDX["thrust"]] == 7.5
    assert x[IDX["delta_elevator"]] == -0.03 and x[IDX["delta_rudder"]] == 0.01
    assert np.count_nonzero(x) == 7


@pytest.mark.parametrize("trim, field", [({"V": 20.0}, "trim.h"), ({"V": 20.0, "h": 0.0, "aileron": 0.1}, "trim.aileron"),
                                         ({"V": 20.0, "h": 0.0, "elevator": 0.6}, "trim.elevator"),
                                         ({"V": 20.0, "h": 0.0, "alpha": math.nan}, "trim.alpha"),
                                         ({"V": -1.0, "h": 0.0}, "trim.V")])
def test_initial_state_rejects_bad_trim(plant, trim, field):
    with pytest.raises(PlantInputError, match=f"^{field}:"):
        plant.initial_state(trim)


def test_trim_is_an_equilibrium_with_hold_commands(plant, trim_state):
    d = plant.derivatives(trim_state, plant.hold_commands(trim_state))
    assert np.max(np.abs(d[:9])) < 1e-9
    assert np.all(d[12:] == 0.0)                       # actuators held


def test_rk4_matches_solve_ivp_fault_free(plant, trim_state):
    x0 = trim_state
    cmd = plant.hold_commands(x0)
    cmd[0] += 3.0                                       # thrust command +3 N
    cmd[1] += 2 * math.pi / 180                         # elevator +2 deg (rate limit inactive)
    cmd[2] += 1 * math.pi / 180                         # right aileron +1 deg
    cmd[6] -= 1 * math.pi / 180                         # rudder -1 deg
    t_end = 1.0
    T_max = plant.max_thrust(x0)
    x_rk4 = plant.step_rk4(x0, cmd, None, t_end, 2000)   # one call: max_thrust held at T_max
    sol = solve_ivp(lambda t, x: plant.derivatives(x, cmd, None, T_max), (0.0, t_end), x0,
                    method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    x_ref = sol.y[:, -1]
    scale = np.maximum(np.abs(x_ref), 1.0)
    assert np.max(np.abs(x_rk4 - x_ref) / scale) < 1e-8
    # The run is not trivial: the commands moved the aircraft.
    assert abs(x_rk4[IDX["q"]]) > 1e-3 and abs(x_rk4[IDX["p"]]) > 1e-3


def test_rk4_with_rate_limit_active_matches_solve_ivp(plant, trim_state):
    x0 = trim_state
    cmd = plant.hold_commands(x0)
    cmd[1] -= 10 * math.pi / 180                        # elevator -10 deg: rate limited
    T_max = plant.max_thrust(x0)
    x_rk4 = plant.step_rk4(x0, cmd, None, 0.3, 3000)
    sol = solve_ivp(lambda t, x: plant.derivatives(x, cmd, None, T_max), (0.0, 0.3), x0,
                    method="DOP853", rtol=1e-12, atol=1e-12)
    scale = np.maximum(np.abs(sol.y[:, -1]), 1.0)
    assert np.max(np.abs(x_rk4 - sol.y[:, -1]) / scale) < 1e-7


def test_max_thrust_held_and_thrust_saturates(plant, trim_state):
    x = trim_state.copy()
    cmd = plant.hold_commands(x)
    cmd[0] = 500.0
    T_max = plant.max_thrust(x)
    assert T_max == pytest.approx(plant.propulsion.max_thrust(x[0], density(x[9])))
    x1 = plant.step_rk4(x, cmd, None, 0.05, 10)
    tau = plant.engine.time_constant
    expected = T_max + (x[IDX["thrust"]] - T_max) * math.exp(-0.05 / tau)
    assert x1[IDX["thrust"]] == pytest.approx(expected, rel=1e-8)


def test_surfaces_stay_inside_limits_in_plant_run(plant, trim_state):
    x = trim_state.copy()
    lim = plant.actuators.position_limit[0]
    for k in range(120):
        cmd = plant.hold_commands(x)
        cmd[1:] = 0.8 * (-1) ** (k // 40)              # +-46 deg commands, reversing every 0.4 s
        x = plant.step_rk4(x, cmd, None, 0.01, 2)
        assert np.all(np.abs(x[12:18]) <= lim)
    assert np.allclose(np.abs(x[12:18]), lim, atol=1e-3)    # settled on the limit, not at 0.8 rad


def test_outputs(plant, trim_state):
    x = trim_state.copy()
    out = plant.outputs(x)
    assert out["gamma"] == pytest.approx(0.0, abs=1e-12)
    assert out["nz"] == pytest.approx(math.cos(x[IDX["theta"]]), rel=1e-6)
    assert out["elevator_eff"] == out["delta_elevator"] == x[IDX["delta_elevator"]]
    # gamma = theta - alpha wings level; general formula with bank and sideslip.
    x[IDX["theta"]] = 0.2
    assert plant.outputs(x)["gamma"] == pytest.approx(0.2 - x[IDX["alpha"]], abs=1e-12)
    x[IDX["phi"]], x[IDX["beta"]] = 0.3, 0.05
    V, a, b, phi, th = x[0], x[1], x[2], x[6], x[7]
    u, v, w = V * math.cos(a) * math.cos(b), V * math.sin(b), V * math.sin(a) * math.cos(b)
    down = -u * math.sin(th) + v * math.sin(phi) * math.cos(th) + w * math.cos(phi) * math.cos(th)
    assert plant.outputs(x)["gamma"] == pytest.approx(math.asin(-down / V), abs=1e-12)


def test_throttle_output_inverts_thrust(plant, trim_state):
    x = trim_state.copy()
    rho = density(x[IDX["h"]])
    x[IDX["thrust"]] = plant.propulsion.thrust(0.6, x[0], rho)
    assert plant.outputs(x)["throttle"] == pytest.approx(0.6, abs=1e-9)
    x[IDX["thrust"]] = 1e3                              # beyond full throttle: clipped
    assert plant.outputs(x)["throttle"] == 1.0


@pytest.mark.parametrize("k", [0, 1, 6])
def test_nan_command_rejected_naming_it(plant, trim_state, k):
    cmd = plant.hold_commands(trim_state)
    cmd[k] = math.nan
    for call in (lambda: plant.derivatives(trim_state, cmd), lambda: plant.step_rk4(trim_state, cmd, None, 0.01)):
        with pytest.raises(ValueError) as err:
            call()
        assert str(err.value).startswith(f"commands[{COMMAND_NAMES[k]}]:")


@pytest.mark.parametrize("name", ["alpha", "delta_rudder", "thrust"])
def test_inf_state_rejected_naming_it(plant, trim_state, name):
    x = trim_state.copy()
    x[IDX[name]] = math.inf
    cmd = plant.hold_commands(trim_state)
    for call in (lambda: plant.derivatives(x, cmd), lambda: plant.step_rk4(x, cmd, None, 0.01),
                 lambda: plant.outputs(x)):
        with pytest.raises(PlantInputError, match=rf"^state\[{name}\]:"):
            call()


def test_bad_step_arguments_rejected(plant, trim_state):
    cmd = plant.hold_commands(trim_state)
    with pytest.raises(PlantInputError, match="^dt:"):
        plant.step_rk4(trim_state, cmd, None, 0.0)
    with pytest.raises(PlantInputError, match="^substeps:"):
        plant.step_rk4(trim_state, cmd, None, 0.01, 0)
    with pytest.raises(PlantInputError, match="^commands: shape"):
        plant.derivatives(trim_state, cmd[:6])
    with pytest.raises(PlantInputError, match="^max_thrust:"):
        plant.derivatives(trim_state, cmd, None, math.nan)
