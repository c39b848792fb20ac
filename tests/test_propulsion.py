"""Propeller and motor model: power balance, thrust figures, inverse."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from models.aircraft_data import load_aircraft
from models.atmosphere import density
from models.propulsion import Propulsion, PropulsionError

RHO0 = density(0.0)


@pytest.fixture(scope="module")
def data():
    return load_aircraft("faser")


@pytest.fixture(scope="module")
def prop(data):
    return Propulsion(data)


def reference_thrust(data, throttle, V, rho):
    """Independent recomputation straight from the data polynomials with scipy's brentq."""
    D = 2.0 * data.prop_radius
    P = np.polyval(data.motor_power_poly, throttle)
    if P <= 0.0:
        return 0.0, None
    J1 = min(r.real for r in np.roots(data.cp_poly) if abs(r.imag) < 1e-12 and r.real > 0)
    balance = lambda n: rho * n ** 3 * D ** 5 * np.polyval(data.cp_poly, V / (n * D)) - P
    n_lo = V / (J1 * D) * (1 + 1e-12) + 1e-9
    n = brentq(balance, n_lo, 1e4, xtol=1e-13, rtol=1e-15)
    J = V / (n * D)
    return rho * n ** 2 * D ** 4 * np.polyval(data.ct_poly, J), J


def test_full_throttle_at_100_fps_matches_independent_brentq(data, prop):
    T = prop.thrust(1.0, 30.48, RHO0)
    T_ref, J = reference_thrust(data, 1.0, 30.48, RHO0)
    assert T == pytest.approx(25.8, abs=0.05)
    assert T == pytest.approx(T_ref, rel=1e-10)
    assert J < prop.j_max


@pytest.mark.parametrize("throttle, V, h", [(0.3, 10.0, 0.0), (0.6, 25.0, 1500.0), (0.9, 45.0, 0.0),
                                            (0.07, 30.0, 0.0), (1.0, 0.0, 0.0)])
def test_thrust_matches_independent_brentq_over_envelope(data, prop, throttle, V, h):
    rho = density(h)
    if V == 0.0:   # static: J = 0, n from P = rho n^3 D^5 CP(0)
        D = 2.0 * data.prop_radius
        n = (np.polyval(data.motor_power_poly, throttle) / (rho * D ** 5 * data.cp_poly[-1])) ** (1 / 3)
        T_ref = rho * n ** 2 * D ** 4 * data.ct_poly[-1]
    else:
        T_ref, _ = reference_thrust(data, throttle, V, rho)
    assert prop.thrust(throttle, V, rho) == pytest.approx(T_ref, rel=1e-9, abs=1e-9)


def test_cp_roots_and_branch(prop):
    assert prop.j_max == pytest.approx(0.574, abs=1e-3)
    assert prop.throttle_cut_in == pytest.approx(0.0551, abs=1e-3)


def test_max_thrust_falls_with_speed(prop):
    # CT(J) rises slightly for small J, so max thrust peaks (53.7 N) near 3.5 m/s
    # and falls strictly above that.
    V = np.linspace(4.0, 60.0, 57)
    T = np.array([prop.max_thrust(v, RHO0) for v in V])
    assert np.all(np.diff(T) < 0.0)
    assert max(prop.max_thrust(v, RHO0) for v in np.linspace(0.0, 4.0, 41)) < 53.8
    assert prop.max_thrust(15.0, RHO0) == pytest.approx(44.4, abs=0.1)
    assert prop.max_thrust(0.0, RHO0) == pytest.approx(52.2, abs=0.1)
    # "about 0 near 53 m/s": 2.2 N at 53 m/s, zero crossing at 55.1 m/s.
    assert 0.0 < prop.max_thrust(53.0, RHO0) < 3.0
    V0 = brentq(lambda v: prop.max_thrust(v, RHO0), 40.0, 60.0)
    assert V0 == pytest.approx(55.1, abs=0.1)


def test_max_thrust_falls_with_altitude(prop):
    assert prop.max_thrust(20.0, density(3000.0)) < prop.max_thrust(20.0, RHO0)


def test_motor_off_gives_zero_thrust(prop):
    for t in (0.0, 0.03, prop.throttle_cut_in):
        assert prop.motor_power(t) <= 1e-9
        assert prop.thrust(t, 20.0, RHO0) == 0.0


def test_negative_thrust_on_branch_at_low_power(data, prop):
    # CT(J) has a root near 0.494 < J1: just above cut-in at speed the
    # propeller drags. The value tends to min_thrust as power tends to zero.
    T = prop.thrust(prop.throttle_cut_in + 1e-6, 30.0, RHO0)
    assert T < 0.0
    assert T == pytest.approx(prop.min_thrust(30.0, RHO0), rel=1e-3)
    T_ref, J = reference_thrust(data, 0.07, 30.0, RHO0)
    assert prop.thrust(0.07, 30.0, RHO0) == pytest.approx(T_ref, rel=1e-9)
    assert J < prop.j_max


def test_thrust_rises_with_throttle(prop):
    for V in (0.0, 10.0, 30.0, 50.0):
        t = np.linspace(prop.throttle_cut_in + 1e-4, 1.0, 50)
        T = np.array([prop.thrust(v, V, RHO0) for v in t])
        assert np.all(np.diff(T) > 0.0)


@pytest.mark.parametrize("V", [0.0, 5.0, 20.0, 30.48, 45.0, 54.0])
def test_throttle_for_thrust_inverts_thrust(prop, V):
    for t in (prop.throttle_cut_in + 1e-3, 0.2, 0.5, 0.8, 0.99, 1.0):
        T = prop.thrust(t, V, RHO0)
        assert prop.throttle_for_thrust(T, V, RHO0) == pytest.approx(t, abs=1e-9)


def test_throttle_for_zero_thrust_at_rest_is_cut_in(prop):
    assert prop.throttle_for_thrust(0.0, 0.0, RHO0) == pytest.approx(prop.throttle_cut_in, abs=1e-12)


def test_thrust_beyond_max_rejected_with_both_numbers(prop):
    T_max = prop.max_thrust(30.48, RHO0)
    with pytest.raises(ValueError) as err:
        prop.throttle_for_thrust(30.0, 30.48, RHO0)
    msg = str(err.value)
    assert msg.startswith("thrust:") and "\n" not in msg
    assert "30 N" in msg and f"{T_max:.6g}" in msg


def test_thrust_below_min_rejected(prop):
    with pytest.raises(PropulsionError, match="^thrust:.*min_thrust"):
        prop.throttle_for_thrust(-50.0, 30.0, RHO0)


@pytest.mark.parametrize("args, field", [((1.2, 20.0, RHO0), "throttle"), ((math.nan, 20.0, RHO0), "throttle"),
                                         ((0.5, -1.0, RHO0), "V"), ((0.5, 20.0, 0.0), "rho"),
                                         ((0.5, math.inf, RHO0), "V")])
def test_bad_arguments_rejected(prop, args, field):
    with pytest.raises(PropulsionError, match=f"^{field}:"):
        prop.thrust(*args)


def test_bad_cp_polynomial_rejected(data):
    import dataclasses
    bad = dataclasses.replace(data, cp_poly=np.array([0.01, 0.02]))   # no positive root
    with pytest.raises(PropulsionError, match="^propeller.power_coefficient_poly:"):
        Propulsion(bad)
