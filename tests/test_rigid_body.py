"""The wind-axis 6-DOF equations against an independent body-axis formulation (Shin, Eqs. 23-32)."""
import math

import numpy as np
import pytest

from models.atmosphere import G0
from models.rigid_body import IDX

RNG = np.random.default_rng(20261213)


def random_state_input(n):
    for _ in range(n):
        x = np.array([
            RNG.uniform(15, 61), math.radians(RNG.uniform(-3, 12)), math.radians(RNG.uniform(-10, 10)),
            *RNG.uniform(-1, 1, 3), math.radians(RNG.uniform(-60, 60)), math.radians(RNG.uniform(-45, 45)),
            RNG.uniform(-math.pi, math.pi), RNG.uniform(0, 3000), 0.0, 0.0])
        u = np.array([RNG.uniform(0, 40), *np.radians(RNG.uniform(-25, 25, 6))])
        yield x, u


def body_axis_reference(model, x, u):
    """Eqs. 23-25 in body axes, Eq. 29 with numpy cross products, and the NED rotation matrix."""
    V, a, b, p, q, r, phi, th, psi = x[:9]
    C, qbar = model.forces_and_moments(x, u)
    F = qbar * model.S * C[:3] + np.array([u[0], 0, 0])
    Mom = qbar * model.S * C[3:] * np.array([model.b, model.cbar, model.b])
    vel = V * np.array([math.cos(a) * math.cos(b), math.sin(b), math.sin(a) * math.cos(b)])
    w = np.array([p, q, r])
    grav = G0 * np.array([-math.sin(th), math.cos(th) * math.sin(phi), math.cos(th) * math.cos(phi)])
    vdot = -np.cross(w, vel) + grav + F / model.mass
    wdot = np.linalg.solve(model.J, Mom - np.cross(w, model.J @ w))
    uu, vv, ww = vel
    Vdot = vel @ vdot / V
    adot = (uu * vdot[2] - ww * vdot[0]) / (uu ** 2 + ww ** 2)
    bdot = (vdot[1] * V - vv * Vdot) / (V ** 2 * math.cos(b))

    def rot(axis, ang):
        c, s = math.cos(ang), math.sin(ang)
        m = {"x": [[1, 0, 0], [0, c, s], [0, -s, c]], "y": [[c, 0, -s], [0, 1, 0], [s, 0, c]],
             "z": [[c, s, 0], [-s, c, 0], [0, 0, 1]]}[axis]
        return np.array(m)
    ned_to_body = rot("x", phi) @ rot("y", th) @ rot("z", psi)
    ned = ned_to_body.T @ vel
    return Vdot, adot, bdot, wdot, ned


def test_wind_axis_equations_match_body_axis_equations(faser):
    for x, u in random_state_input(300):
        f = faser.derivatives(x, u)
        Vdot, adot, bdot, wdot, ned = body_axis_reference(faser, x, u)
        assert f[IDX["V"]] == pytest.approx(Vdot, rel=1e-11, abs=1e-11)
        assert f[IDX["alpha"]] == pytest.approx(adot, rel=1e-11, abs=1e-11)
        assert f[IDX["beta"]] == pytest.approx(bdot, rel=1e-11, abs=1e-11)
        assert np.allclose(f[3:6], wdot, rtol=1e-11, atol=1e-11)
        assert np.allclose([f[IDX["north"]], f[IDX["east"]], -f[IDX["h"]]], ned, rtol=1e-11, atol=1e-9)


def test_printed_eq35_gravity_term_is_a_misprint(faser):
    """Eq. 35 as printed (sin(beta) cos(theta) cos(alpha)) disagrees with Eqs. 23-25; our form agrees."""
    x = np.array([30.0, 0.05, 0.1, 0, 0, 0, 0.0, 0.3, 0, 0, 0, 0])
    u = np.zeros(7)
    _, _, bdot_ref, _, _ = body_axis_reference(faser, x, u)
    V, a, b, th, phi = x[0], x[1], x[2], x[7], x[6]
    printed = G0 / V * (math.cos(th) * math.sin(phi) * math.cos(b) + math.sin(b) * math.cos(th) * math.cos(a)
                        - math.cos(th) * math.cos(phi) * math.sin(a) * math.sin(b))
    corrected = G0 / V * (math.cos(th) * math.sin(phi) * math.cos(b) + math.sin(b) * math.sin(th) * math.cos(a)
                          - math.cos(th) * math.cos(phi) * math.sin(a) * math.sin(b))
    non_gravity = faser.derivatives(x, u)[IDX["beta"]] - corrected
    assert non_gravity + corrected == pytest.approx(bdot_ref, abs=1e-12)
    assert abs(non_gravity + printed - bdot_ref) > 1e-2


def test_real_and_complex_paths_agree(faser):
    for x, u in random_state_input(20):
        assert np.allclose(faser.derivatives(x, u), faser.derivatives(x.astype(complex), u).real, rtol=1e-14, atol=1e-14)
