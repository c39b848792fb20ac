"""Dryden turbulence against the analytic MIL-F-8785C spectra, wind in the plant, sensor models."""
import math

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import quad
from scipy.signal import welch

from models.random_stream import RandomStream
from models.sensors import SensorError, SensorModel
from models.turbulence import (COMPONENTS, FT, KNOT, DrydenGenerator, TurbulenceError, dryden_parameters,
                               dryden_psd, dryden_state_space, stationary_covariance)

SPAN = 1.9


def test_low_altitude_parameters_follow_the_specification_formulas():
    # 100 m = 328.08 ft, moderate: W20 = 30 kt
    h = 100.0 / FT
    p = dryden_parameters(100.0, "moderate")
    assert p["sigma_w"] == pytest.approx(0.1 * 30 * KNOT, rel=1e-12)
    assert p["L_w"] == pytest.approx(100.0, rel=1e-12)
    k = 0.177 + 0.000823 * h
    assert p["L_u"] == pytest.approx(h / k ** 1.2 * FT, rel=1e-12)
    assert p["sigma_u"] / p["sigma_w"] == pytest.approx(1.0 / k ** 0.4, rel=1e-12)
    # severe is three times light at low altitude (45 kt against 15 kt)
    assert dryden_parameters(50.0, "severe")["sigma_w"] == pytest.approx(3 * dryden_parameters(50.0, "light")["sigma_w"])
    # high altitude: the chart value, L = 1750 ft
    hi = dryden_parameters(3750 * FT, "moderate")
    assert hi["sigma_u"] == pytest.approx(10.6 * FT) and hi["L_w"] == pytest.approx(1750 * FT)
    # continuous across 1000 and 2000 ft (the interpolation band)
    for edge in (1000 * FT, 2000 * FT):
        a, b = dryden_parameters(edge - 1e-6, "light"), dryden_parameters(edge + 1e-6, "light")
        assert all(a[k] == pytest.approx(b[k], rel=1e-6) for k in a)
    with pytest.raises(TurbulenceError, match="level"):
        dryden_parameters(100.0, "gale")


@pytest.mark.parametrize("level,altitude", [("light", 30.0), ("severe", 2000.0)])
def test_filter_variances_equal_the_integrals_of_the_analytic_spectra(level, altitude):
    """The shaping filters' stationary variance (Lyapunov) = integral of the closed-form PSD, per component."""
    p = dryden_parameters(altitude, level)
    A, B, C = dryden_state_space(25.0, p, SPAN)
    var = np.diag(C @ stationary_covariance(A, B) @ C.T)
    for i, c in enumerate(COMPONENTS):
        integral = quad(lambda w: dryden_psd(c, w, 25.0, p, SPAN), 0, np.inf, limit=400)[0]
        assert var[i] == pytest.approx(integral, rel=1e-8), c
    assert var[0] == pytest.approx(p["sigma_u"] ** 2, rel=1e-10)
    assert var[2] == pytest.approx(p["sigma_w"] ** 2, rel=1e-10)


def test_welch_spectra_match_the_analytic_dryden_psds():
    """Welch estimates of a long sampled record against the analytic PSDs (aliasing included).

    Welch with K averaged independent segments has a relative standard
    deviation of about 1/sqrt(K) per bin; averaging the ratio estimate /
    analytic over the n_b bins of a band divides it by sqrt(n_b) more (the
    bins of a Hann window are correlated with their neighbours: counted as
    n_b / 2). With K = 2 T / nperseg - 1 (50 % overlap) the band means must
    be within 4 of those standard deviations of 1 (plus 2 % for the
    remaining bias of the window's leakage).
    """
    # 87 min of flight, segments of 82 s (sampled at 25 Hz: the highest band, to 50 rad/s, stays below the
    # Nyquist frequency of 78.5 rad/s; half the samples of 50 Hz for the same record, segments and K)
    dt, n, nperseg = 0.04, 2 ** 17, 2 ** 11
    p = dryden_parameters(60.0, "moderate")
    V = 25.0
    gen = DrydenGenerator(V, 60.0, "moderate", SPAN, RandomStream(12345, 1, 0))
    x = gen.series(n, dt)
    fs = 1.0 / dt
    k_segments = 2 * n // nperseg - 1
    for i, c in enumerate(COMPONENTS):
        f, pxx = welch(x[:, i], fs=fs, nperseg=nperseg, detrend=False)   # one-sided, per Hz
        omega = 2 * np.pi * f
        est = pxx / (2 * np.pi)                 # per rad/s
        # the sampled process's spectrum: the analytic one folded about the Nyquist frequency
        ws = 2 * np.pi * fs
        analytic = sum(dryden_psd(c, np.abs(omega + m * ws), V, p, SPAN) for m in range(-40, 41))
        for lo, hi in ((0.05, 0.5), (0.5, 5.0), (5.0, 50.0)):        # rad/s bands
            band = (omega >= lo) & (omega < hi)
            ratio = est[band] / analytic[band]
            sd = 1.0 / math.sqrt(k_segments) / math.sqrt(max(band.sum() / 2.0, 1.0))
            assert abs(ratio.mean() - 1.0) < 4 * sd + 0.02, (c, lo, hi, ratio.mean(), sd)


def test_same_seed_same_turbulence_other_seed_other():
    a = DrydenGenerator(25.0, 100.0, "light", SPAN, RandomStream(5, 1, 0)).series(500, 0.01)
    b = DrydenGenerator(25.0, 100.0, "light", SPAN, RandomStream(5, 1, 0)).series(500, 0.01)
    c = DrydenGenerator(25.0, 100.0, "light", SPAN, RandomStream(6, 1, 0)).series(500, 0.01)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert not DrydenGenerator(25.0, 100.0, "none", SPAN, RandomStream(0, 1, 0)).series(10, 0.01).any()


# ---------------------------------------------------------------------- wind in the plant
@pytest.fixture(scope="module")
def plant_and_trim():
    from design.flight.trim import trim
    from fmus.components import initial_state_from_trim
    from models.aircraft_data import load_aircraft
    from models.plant import AircraftPlant
    from models.rigid_body import RigidBodyModel
    data = load_aircraft("faser")
    plant = AircraftPlant(data)
    x0 = initial_state_from_trim(plant, trim(RigidBodyModel(data), 25.0, 100.0, 0.0))
    return plant, x0.tolist(), plant.hold_commands(x0).tolist()


def test_steady_wind_only_moves_the_aircraft_with_the_air(plant_and_trim):
    plant, x, u = plant_and_trim
    wind = [0.0] * 6 + [3.0, -2.0, 0.0]
    a, b, c = list(x), list(x), list(x)
    for _ in range(200):
        a = plant.step_rk4_values(a, u, None, 0.01, 1)
        b = plant.step_rk4_values(b, u, None, 0.01, 1, wind)
        c = plant.step_rk4_values(c, u, None, 0.01, 1, [0.0] * 8 + [-0.5])
    for i in range(19):
        if i not in (10, 11):
            assert a[i] == b[i]                     # air-relative motion untouched, bit for bit
    assert b[10] - a[10] == pytest.approx(3.0 * 2.0, abs=1e-9)
    assert b[11] - a[11] == pytest.approx(-2.0 * 2.0, abs=1e-9)
    assert c[9] - a[9] == pytest.approx(0.5 * 2.0, rel=1e-3)    # an updraft lifts it (density changes a little)


def test_gust_forces_are_those_of_the_relative_air_velocity(plant_and_trim):
    """A body gust (ug, vg, wg, pg, qg, rg) gives the coefficients of the no-wind model at the
    velocity relative to the air (computed here with vectors) and the body rates minus the gust rates."""
    plant, x, u = plant_and_trim
    rb = plant.rigid_body
    gust = [1.2, -0.8, 0.9, 0.05, -0.03, 0.02, 0.0, 0.0, 0.0]
    V, al, be = x[0], x[1], x[2]
    body = V * np.array([math.cos(al) * math.cos(be), math.sin(be), math.sin(al) * math.cos(be)])
    rel = body - np.array(gust[:3])
    Va = np.linalg.norm(rel)
    xr = list(x)
    xr[0], xr[1], xr[2] = Va, math.atan2(rel[2], rel[0]), math.asin(rel[1] / Va)
    xr[3], xr[4], xr[5] = x[3] - gust[3], x[4] - gust[4], x[5] - gust[5]
    act = [x[18]] + x[12:18]
    expected, qbar = rb.coefficients(xr, act)
    got, qbar_g = rb.gust_coefficients(x, act, gust)
    assert np.allclose(got, expected, rtol=1e-13, atol=1e-15)
    assert qbar_g == pytest.approx(qbar, rel=1e-14)
    # a head gust raises the dynamic pressure, an updraft (wg < 0) the angle of attack
    up = rb.gust_coefficients(x, act, [0.0, 0.0, -1.0] + [0.0] * 6)
    d0 = np.array(plant.derivatives(x, u))
    d1 = np.array(plant.derivatives(x, u, wind=[0.0, 0.0, -1.0] + [0.0] * 6))
    assert up[0][2] < rb.coefficients(x, act)[0][2]          # more negative CZ: more lift
    assert d1[1] > d0[1] - 1e-12 or d1[0] != d0[0]
    with pytest.raises(ValueError, match="wind"):
        plant.step_rk4_values(x, u, None, 0.01, 1, [float("nan")] + [0.0] * 8)


# ---------------------------------------------------------------------- sensors
def _run(sensor, times, values, read=lambda k: True):
    """Drive a SensorModel as the FMUs do: at each point the value is given, read if ``read(k)``, then the
    point is left (advance); the readings, a dict k -> measurement."""
    out = {}
    for k, (t, v) in enumerate(zip(times, values)):
        if read(k):
            out[k] = sensor.measure(t, v)
        sensor.advance(t, v)
    return out


def test_sensor_noise_bias_quantisation_and_sample_and_hold():
    t = 0.01 * np.arange(20000)
    s = SensorModel("q", noise=0.01, bias=0.002, seed=3, index=0)
    m = np.array(list(_run(s, t, [0.5] * t.size).values())) - 0.5
    assert m.mean() == pytest.approx(0.002, abs=4 * 0.01 / math.sqrt(t.size))
    assert m.std() == pytest.approx(0.01, rel=4 / math.sqrt(2 * t.size))
    for lag in (1, 2, 10):
        assert abs(np.corrcoef(m[:-lag], m[lag:])[0, 1]) < 4 / math.sqrt(t.size)      # white
    assert stats.kstest((m - 0.002) / 0.01, "norm").pvalue > 1e-3
    # the same instant asked twice: the same noise draw; a new input at that instant: the same draw
    s2 = SensorModel("q", noise=0.01, seed=3, index=0)
    assert s2.measure(0.0, 1.0) == s2.measure(0.0, 1.0)
    assert s2.measure(0.0, 3.0) - 3.0 == pytest.approx(s2.measure(0.0, 1.0) - 1.0, abs=1e-15)
    q = SensorModel("h", quantum=0.25)
    assert list(_run(q, range(4), (0.1, 0.13, 0.38, -0.2)).values()) == [0.0, 0.25, 0.5, -0.25]
    held = SensorModel("h", period=0.1)
    vals = list(_run(held, [k * 0.01 for k in range(25)], [float(k) for k in range(25)]).values())
    assert vals == [0.0] * 10 + [10.0] * 10 + [20.0] * 5
    with pytest.raises(SensorError, match="q.noise"):
        SensorModel("q", noise=-1.0)


@pytest.mark.parametrize("period", [0.0, 0.1, 0.03])
def test_sensor_measurements_do_not_depend_on_when_they_are_read(period):
    """Read at every point, at every 10th, at every 7th, at 10 random ones or at the last only: equal
    measurements at every common point, bit for bit (noise, bias, quantum, hold of the value given at a
    sample instant whether or not it was read there); a point's value given twice, the last one counts.
    And the noise is a function of the sample, not of the model's history: a fresh model started at the
    same t0 and first read late measures as the one read all along."""
    n = 500
    t = [1.0 + k * 0.01 for k in range(n)]
    v = [math.sin(0.37 * k) for k in range(n)]
    settings = dict(noise=0.01, bias=0.002, quantum=1e-3, period=period, seed=2026, index=4)

    def model():
        m = SensorModel("q", **settings)
        m.reset(1.0)
        return m
    every = _run(model(), t, v)
    rng = np.random.default_rng(1)
    picks = set(rng.choice(n, 10, replace=False).tolist())
    for read in (lambda k: k % 10 == 0, lambda k: k % 7 == 3, picks.__contains__, lambda k: k == n - 1):
        got = _run(model(), t, v, read)
        assert got and all(got[k] == every[k] for k in got)
    # an input given twice at each point (a first value, then the real one): what counts is the last
    twice, m = {}, model()
    for k, (tk, vk) in enumerate(zip(t, v)):
        m.measure(tk, vk + 5.0)
        twice[k] = m.measure(tk, vk)
        m.advance(tk, vk)
    assert twice == every
    assert len(set(every.values())) > n // max(1, round(period / 0.01)) // 2     # noise: not a constant
