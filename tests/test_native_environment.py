"""The native environment (Dryden turbulence) and sensors FMUs: the same numbers as the pythonfmu FMUs, the
Dryden statistics of their output, their error reporting, FMI 3.0 through fmpy.

Truth: the pythonfmu FMUs (models/turbulence.py and models/sensors.py through pythonfmu), the closed-form
MIL-F-8785C spectra (models.turbulence.dryden_psd, integrated with scipy's quad: variances and
autocovariances), and the sensors' configured noise.
"""
import math
import os

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import quad

from fmu_test_support import SingleFmu, built_fmus, built_native_fmus

GUSTS = ["wind.u", "wind.v", "wind.w", "wind.p", "wind.q", "wind.r"]
WIND = GUSTS + ["wind.north", "wind.east", "wind.down"]
FASER = {"turbulence.airspeed": 25.0, "turbulence.span": 1.9}


def _fmu(folder, name, instance="instance"):
    return SingleFmu(os.path.join(folder, name + ".fmu"), instance)


def _start(f, params, start_time=0.0):
    f.fmu.setupExperiment(startTime=start_time)
    f.fmu.enterInitializationMode()
    f.set(**params)
    f.fmu.exitInitializationMode()


def _environment_run(folder, params, steps):
    """Outputs after initialisation and after each step: 0.01 s steps, then 0.02 s steps from the middle on
    (a second discretisation), (steps + 1, 9)."""
    f = _fmu(folder, "EnvironmentFmu")
    try:
        _start(f, params)
        rows, t = [f.get(WIND)], 0.0
        for k in range(steps):
            h = 0.01 if k < steps // 2 else 0.02
            f.fmu.doStep(t, h)
            t += h
            rows.append(f.get(WIND))
    finally:
        f.close()
    return np.array(rows)


@pytest.mark.parametrize("params", [
    dict(FASER, seed=7, **{"turbulence.level": 2, "turbulence.altitude": 100.0, "steady.north": 3.0,
                           "steady.down": -0.5}),
    dict(FASER, seed=0, **{"turbulence.level": 1, "turbulence.altitude": 1500 * 0.3048}),    # the 1000-2000 ft band
    {"seed": 2 ** 31 - 1, "turbulence.level": 3, "turbulence.airspeed": 240.0, "turbulence.altitude": 3000.0,
     "turbulence.span": 59.6},                                                              # chart, the 747's span
], ids=["moderate_low", "light_band", "severe_high_747"])
def test_native_turbulence_equals_the_pythonfmu_turbulence_bit_for_bit(params):
    py = _environment_run(built_fmus(), params, 1000)
    c = _environment_run(built_native_fmus(2), params, 1000)
    assert np.array_equal(c, py), np.abs(c - py).max()
    assert np.all(np.abs(py[:, :6]).max(axis=0) > 0.0) and np.all(np.ptp(py[:, :6], axis=0) > 0.0)
    assert np.all(py[:, 6] == params.get("steady.north", 0.0))


def test_native_calm_air_is_zero_and_the_steady_wind_passes_through():
    run = _environment_run(built_native_fmus(2), dict(FASER, **{"turbulence.level": 0, "steady.east": -2.5}), 20)
    assert not run[:, :6].any() and np.all(run[:, 7] == -2.5)


def _analytic(tau, params, V, b):
    """Autocovariance R(tau) = int_0^inf Phi(w) cos(w tau) dw of each gust component (closed-form spectra)."""
    from models.turbulence import COMPONENTS, dryden_psd
    out = []
    for c in COMPONENTS:
        def psd(w, c=c):
            return float(dryden_psd(c, w, V, params, b))
        if tau == 0.0:
            out.append(quad(psd, 0.0, np.inf, limit=400)[0])
        else:
            out.append(quad(psd, 0.0, np.inf, weight="cos", wvar=tau, limlst=200)[0])
    return np.array(out)


def test_native_turbulence_has_the_dryden_variances_and_autocovariances():
    """Over 3000 seeds (independent draws of the stationary state, one FMU instance reset each time), the
    gusts at the start time and one 0.5 s step later: each component's variance E[y(0)^2] and lagged
    covariance E[y(0.5) y(0)] within 4.5 sampling standard deviations (sqrt(2/N) R(0), sqrt((R(0)^2 +
    R(0.5)^2) / N)) of the integrals of the MIL-F-8785C spectra."""
    from models.turbulence import dryden_parameters
    n, tau, V, b, h = 3000, 0.5, 25.0, 1.9, 100.0
    f = _fmu(built_native_fmus(2), "EnvironmentFmu", "statistics")
    y0, y1 = [], []
    try:
        for seed in range(n):
            f.fmu.reset()
            _start(f, {"seed": seed, "turbulence.level": 2, "turbulence.airspeed": V, "turbulence.altitude": h,
                       "turbulence.span": b})
            y0.append(f.get(GUSTS))
            f.fmu.doStep(0.0, tau)
            y1.append(f.get(GUSTS))
    finally:
        f.close()
    y0, y1 = np.array(y0), np.array(y1)
    p = dryden_parameters(h, "moderate")
    R0, R1 = _analytic(0.0, p, V, b), _analytic(tau, p, V, b)
    assert R0[0] == pytest.approx(p["sigma_u"] ** 2, rel=1e-6) and R0[2] == pytest.approx(p["sigma_w"] ** 2, rel=1e-6)
    var, lag = (y0 ** 2).mean(axis=0), (y0 * y1).mean(axis=0)
    assert np.all(np.abs(var - R0) < 4.5 * math.sqrt(2.0 / n) * R0), (var / R0)
    assert np.all(np.abs(lag - R1) < 4.5 * np.sqrt((R0 ** 2 + R1 ** 2) / n)), (lag, R1)
    assert np.all(R1[:3] > 0.2 * R0[:3])         # u, v, w are still well correlated after 0.5 s: a real test of the lag


# ---------------------------------------------------------------------- sensors
def _sensor_settings():
    from models.sensors import NOMINAL_NOISE_STD, SENSED
    params = {"seed": 11}
    params.update({f"{n}.noise": NOMINAL_NOISE_STD[n] for n in SENSED})
    params.update({"h.quantum": 0.1, "h.period": 0.1, "q.bias": 0.01, "V.quantum": 0.05, "theta.period": 0.02,
                   "thrust.noise": 0.0, "thrust.bias": -0.5})
    return params


def _sensors_run(folder, params, steps=1500):
    """Measurements: in initialisation mode, then at every point of 0.01 s steps from t0 = 2 s with the
    inputs moving, and again after every 7th point's q input is set anew at the same instant."""
    from models.sensors import SENSED
    f = _fmu(folder, "SensorsFmu")
    try:
        f.fmu.setupExperiment(startTime=2.0)
        f.fmu.enterInitializationMode()
        f.set(**params)
        f.set(**{f"true.{n}": 1.0 + i for i, n in enumerate(SENSED)})
        rows = [f.get(list(SENSED))]
        f.fmu.exitInitializationMode()
        true = []
        for k in range(steps):
            values = {f"true.{n}": math.sin(0.01 * k + i) * (i + 1) for i, n in enumerate(SENSED)}
            f.set(**values)
            rows.append(f.get(list(SENSED)))
            true.append([values[f"true.{n}"] for n in SENSED])
            if k % 7 == 0:
                f.set(**{"true.q": 0.3})
                rows.append(f.get(list(SENSED)))
                true.append([values[f"true.{n}"] if n != "q" else 0.3 for n in SENSED])
            f.fmu.doStep(2.0 + 0.01 * k, 0.01)
    finally:
        f.close()
    return np.array(rows), np.array(true)


def test_native_sensors_equal_the_pythonfmu_sensors_bit_for_bit():
    """Noise, bias, quantisation, a 10 Hz and a 50 Hz sample and hold, an input set twice at one instant;
    and the noise is what the parameters say (q: bias 0.01, 1-sigma 1e-3, white)."""
    from models.sensors import NOMINAL_NOISE_STD, SENSED
    params = _sensor_settings()
    py, true = _sensors_run(built_fmus(), params)
    c, _ = _sensors_run(built_native_fmus(2), params)
    assert np.array_equal(c, py), np.abs(c - py).max()
    assert np.array_equal(py[0], [1.0 + i for i in range(len(SENSED))])        # ideal before initialisation ends
    q = SENSED.index("q")
    err = py[1:, q] - true[:, q]
    first = [r for k in range(1500) for r in ([True, False] if k % 7 == 0 else [True])]   # not the re-set rows
    fresh = err[np.array(first)]
    reset = np.flatnonzero(~np.array(first))
    assert np.allclose(err[reset], err[reset - 1], rtol=0.0, atol=1e-15)      # an input set again: the same draw
    assert fresh.mean() == pytest.approx(0.01, abs=4.5 * NOMINAL_NOISE_STD["q"] / math.sqrt(fresh.size))
    assert fresh.std() == pytest.approx(NOMINAL_NOISE_STD["q"], rel=4.5 / math.sqrt(2 * fresh.size))
    z = (fresh - 0.01) / NOMINAL_NOISE_STD["q"]
    assert stats.kstest(z, "norm").pvalue > 1e-3
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 4.5 / math.sqrt(z.size)         # white
    h = py[1:, SENSED.index("h")]
    assert np.allclose(h / 0.1, np.round(h / 0.1), atol=1e-9)          # on the 0.1 m grid
    assert 100 <= np.count_nonzero(np.diff(h)) <= 1500 // 10            # a new sample at most every 0.1 s
    assert np.all(py[1:, SENSED.index("thrust")] == true[:, SENSED.index("thrust")] - 0.5)


def _sensors_read_pattern(folder, params, read_every, steps=600):
    """Inputs set at every point of 0.01 s steps from t0 = 2 s, the outputs read at every ``read_every``-th
    point only, and between those reads a get of an input alone (``true.q``) and of a parameter alone
    (``q.noise``); the readings, a dict point -> outputs."""
    from models.sensors import SENSED
    f = _fmu(folder, "SensorsFmu")
    rows = {}
    try:
        f.fmu.setupExperiment(startTime=2.0)
        f.fmu.enterInitializationMode()
        f.set(**params)
        f.fmu.exitInitializationMode()
        for k in range(steps):
            f.set(**{f"true.{n}": math.sin(0.013 * k + i) * (i + 1) for i, n in enumerate(SENSED)})
            if k % read_every == 0:
                rows[k] = f.get(list(SENSED))
            else:
                f.get(["true.q"])
                f.get(["q.noise"])
            f.fmu.doStep(2.0 + 0.01 * k, 0.01)
    finally:
        f.close()
    return rows


def test_sensor_measurements_do_not_depend_on_when_the_host_reads_them():
    """Both backends: the outputs read at every point and read at every 10th point (with gets of only an
    input or a parameter in between) are identical at the common points, bit for bit, with noise, bias,
    quantum and 10 Hz / 50 Hz / 30 Hz sample and hold; and the native FMU equals the pythonfmu FMU in
    both read patterns."""
    params = dict(_sensor_settings(), **{"alpha.period": 1.0 / 30.0, "alpha.quantum": 1e-4})
    runs = {}
    for backend, folder in (("pythonfmu", built_fmus()), ("native", built_native_fmus(2))):
        every, tenth = (_sensors_read_pattern(folder, params, r) for r in (1, 10))
        assert sorted(tenth) == list(range(0, 600, 10))
        assert all(tenth[k] == every[k] for k in tenth), backend
        runs[backend] = (every, tenth)
    assert runs["native"] == runs["pythonfmu"]
    every = np.array([runs["native"][0][k] for k in sorted(runs["native"][0])])
    assert np.all(np.ptp(every, axis=0) > 0.0)          # every output moves (no trivially equal runs)


# ---------------------------------------------------------------------- errors
@pytest.mark.parametrize("fmu,params,text", [
    ("EnvironmentFmu", {"seed": -1}, "seed: must be >= 0, got -1"),
    ("EnvironmentFmu", {"turbulence.level": 7}, "turbulence.level: 7 is not one of 0 none, 1 light, 2 moderate"),
    ("EnvironmentFmu", {"turbulence.level": 1, "turbulence.airspeed": -3.0}, "turbulence.airspeed: must be positive"),
    ("EnvironmentFmu", {"turbulence.level": 1, "turbulence.span": 0.0}, "turbulence.span: must be positive"),
    ("EnvironmentFmu", {"turbulence.altitude": -1.0}, "turbulence.altitude: must be finite and >= 0"),
    ("EnvironmentFmu", {"steady.east": float("inf")}, "steady.east: inf is not a finite number"),
    ("SensorsFmu", {"seed": -2}, "seed: must be >= 0, got -2"),
    ("SensorsFmu", {"q.noise": -1.0}, "q.noise: must be finite and >= 0"),
    ("SensorsFmu", {"h.period": float("nan")}, "h.period: nan is not a finite number"),
])
def test_bad_parameter_fails_exit_initialization_naming_it_in_both_backends(fmu, params, text):
    from fmpy.fmi1 import FMICallException
    for folder in (built_native_fmus(2), built_fmus()):
        f = _fmu(folder, fmu)
        try:
            f.fmu.setupExperiment(startTime=0.0)
            f.fmu.enterInitializationMode()
            f.set(**params)
            with pytest.raises(FMICallException):
                f.fmu.exitInitializationMode()
            errors = [m for s, m in f.messages if s >= 3]
            assert any(text in m for m in errors), (folder, errors)       # (pythonfmu adds its own fatal line)
        finally:
            f.close()


def test_nan_sensor_input_discards_the_step_naming_it():
    from fmpy.fmi1 import FMICallException
    f = _fmu(built_native_fmus(2), "SensorsFmu")
    try:
        f.initialize()
        f.fmu.doStep(0.0, 0.01)
        f.set_named("true.alpha", float("nan"))
        with pytest.raises(FMICallException) as info:
            f.fmu.doStep(0.01, 0.01)
        assert "status 2" in str(info.value)
        errors = [m for s, m in f.messages if s == 3]
        assert errors and "input true.alpha: nan is not a finite number" in errors[-1], errors
    finally:
        f.close()


def test_fmi3_environment_simulated_by_fmpy_equals_the_fmi2_fmu():
    """fmpy's own FMI 3.0 co-simulation of the native environment FMU (moderate turbulence, 2 s at 100 Hz)
    gives the FMI 2.0 FMU's outputs bit for bit when that one takes the same steps (fmpy steps by
    differences of its time grid, 0.01 s to within rounding: each such step size is discretised exactly)."""
    from fmpy import simulate_fmu
    params = dict(FASER, seed=3, **{"turbulence.level": 2, "turbulence.altitude": 100.0})
    res = simulate_fmu(os.path.join(built_native_fmus(3), "EnvironmentFmu.fmu"), stop_time=2.0, output_interval=0.01,
                       step_size=0.01, fmi_type="CoSimulation", start_values=params, output=GUSTS)
    assert len(res) == 201 and abs(res["time"][-1] - 2.0) < 1e-12
    f = _fmu(built_native_fmus(2), "EnvironmentFmu")
    try:
        _start(f, params)
        rows = [f.get(GUSTS)]
        for t, t_next in zip(res["time"][:-1], res["time"][1:]):
            f.fmu.doStep(float(t), float(t_next - t))
            rows.append(f.get(GUSTS))
    finally:
        f.close()
    assert np.array_equal(np.column_stack([res[n] for n in GUSTS]), np.array(rows))
