"""Complex-step Jacobians against central finite differences, and the modes at 100 ft/s."""
import numpy as np
import pytest

from design.flight.linearize import jacobians, lateral, longitudinal
from design.flight.locus import default_speeds
from design.flight.modes import lateral_modes, longitudinal_modes
from design.flight.trim import trim


def central_differences(model, x, u):
    A = np.empty((x.size, x.size))
    B = np.empty((x.size, u.size))
    for j in range(x.size):
        h = 1e-6 * max(1.0, abs(x[j]))
        e = np.zeros(x.size)
        e[j] = h
        A[:, j] = (model.derivatives(x + e, u) - model.derivatives(x - e, u)) / (2 * h)
    for j in range(u.size):
        h = 1e-6 * max(1.0, abs(u[j]))
        e = np.zeros(u.size)
        e[j] = h
        B[:, j] = (model.derivatives(x, u + e) - model.derivatives(x, u - e)) / (2 * h)
    return A, B


@pytest.mark.parametrize("speed", list(default_speeds(6)))
def test_jacobians_match_central_differences_on_locus(faser, speed):
    p = trim(faser, speed, 0.0, thrust_limit="none")
    A, B = jacobians(faser, p.x, p.u)
    Afd, Bfd = central_differences(faser, p.x, p.u)
    scale = max(np.abs(A).max(), 1.0)
    assert np.abs(A - Afd).max() <= 1e-6 * scale
    assert np.abs(B - Bfd).max() <= 1e-6 * max(np.abs(B).max(), 1.0)


def test_jacobians_off_trim(faser):
    rng = np.random.default_rng(7)
    for _ in range(5):
        x = np.array([rng.uniform(15, 60), rng.uniform(-0.05, 0.2), rng.uniform(-0.1, 0.1),
                      *rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3),
                      rng.uniform(-3, 3), rng.uniform(0, 2000), 10.0, -5.0])
        u = np.array([rng.uniform(0, 30), *rng.uniform(-0.3, 0.3, 6)])
        A, B = jacobians(faser, x, u)
        Afd, Bfd = central_differences(faser, x, u)
        assert np.abs(A - Afd).max() <= 1e-6 * max(np.abs(A).max(), 1.0)
        assert np.abs(B - Bfd).max() <= 1e-6 * max(np.abs(B).max(), 1.0)


def test_lon_lat_subsets_and_input_combinations(faser):
    p = trim(faser, 30.48, 0.0)
    A, B = jacobians(faser, p.x, p.u)
    A_lon, B_lon = longitudinal(A, B)
    A_lat, B_lat = lateral(A, B)
    assert A_lon.shape == (4, 4) and B_lon.shape == (4, 4) and A_lat.shape == (4, 4) and B_lat.shape == (4, 3)
    # Symmetric aileron deflection of both ailerons = sum of their columns.
    assert np.allclose(B_lon[:, 2], B[[0, 1, 4, 7], 2] + B[[0, 1, 4, 7], 3])
    # Longitudinal and lateral motions decouple at a wings-level trim.
    assert np.abs(A[np.ix_([0, 1, 4, 7], [2, 3, 5, 6])]).max() < 1e-12


def test_faser_modes_at_100_ft_s(faser):
    p = trim(faser, 30.48, 0.0)
    A, B = jacobians(faser, p.x, p.u)
    lon = longitudinal_modes(longitudinal(A, B)[0])
    lat = lateral_modes(lateral(A, B)[0])
    sp, ph = lon["short_period"], lon["phugoid"]
    assert sp["stable"] and ph["stable"]
    assert sp["natural_frequency_rad_s"] > 5 * ph["natural_frequency_rad_s"]
    assert 0.3 < sp["damping"] < 1.0 and 0.0 < ph["damping"] < 0.5
    # Phugoid frequency against the slow subsystem (V, theta) with alpha, q residualised
    # (singular perturbation: the short period is much faster).
    A_lon = longitudinal(A, B)[0]
    s, f = [0, 3], [1, 2]
    A_slow = A_lon[np.ix_(s, s)] - A_lon[np.ix_(s, f)] @ np.linalg.solve(A_lon[np.ix_(f, f)], A_lon[np.ix_(f, s)])
    assert ph["natural_frequency_rad_s"] == pytest.approx(abs(np.linalg.eigvals(A_slow)[0]), rel=0.05)
    assert lat["dutch_roll"]["stable"] and lat["roll"]["stable"]
