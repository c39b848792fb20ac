"""The same FMUs in other FMI hosts, compared with the harness on a fault case.

fmpy's container FMU is a project dependency and always runs. fmu-manipulation-toolbox
(``fmucontainer``) and the Rust ``fmi-sim`` are not: their tests run when the tools are on
PATH (or named by FMUCONTAINER / FMI_SIM) and are skipped otherwise.
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig

import numpy as np
import pytest

from harness.other_hosts import FMI_SIM_MISSING

from fmu_test_support import ARTIFACTS, built_fmus

STOP = 12.0     # covers the onset of the comparison case's elevator fault (10 s)


@pytest.fixture(scope="module")
def harness_case(tmp_path_factory):
    from harness.other_hosts import comparison_scenario
    from harness.report import read_timeseries
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    fmu_dir = built_fmus()
    out = tmp_path_factory.mktemp("hosts_harness")
    sc = parse_scenario(comparison_scenario(STOP))
    run_scenario(sc, str(out), fmu_dir=fmu_dir, progress=False)
    columns, data = read_timeseries(os.path.join(out, "timeseries.csv"))
    return fmu_dir, sc, columns, data


@pytest.fixture(scope="module")
def fmpy_container(harness_case, tmp_path_factory):
    from harness.closed_loop import fault_slot_parameters
    from harness.other_hosts import build_fmpy_container
    fmu_dir, sc, _, _ = harness_case
    path = str(tmp_path_factory.mktemp("container") / "AircraftFdiContainer.fmu")
    return build_fmpy_container(fmu_dir, path, fault_parameters=fault_slot_parameters(sc.faults))


def test_fmpy_container_fmu_is_valid_and_equals_the_harness(harness_case, fmpy_container):
    """fmpy's native container steps the four FMUs; every exposed signal equals the harness's."""
    from fmpy.validation import validate_fmu
    from harness.other_hosts import _compare, run_container_isolated
    _, _, columns, data = harness_case
    assert validate_fmu(fmpy_container) == []
    names, values = run_container_isolated(fmpy_container, STOP)
    diff = _compare(columns, data, names, values)
    assert max(diff.values()) == 0.0, diff
    assert values[:, names.index("faults.elevator.active")].any()     # the fault acted


def _tool(env_name, exe):
    return os.environ.get(env_name) or shutil.which(exe)


@pytest.mark.skipif(not _tool("FMUCONTAINER", "fmucontainer"), reason="fmu-manipulation-toolbox not installed")
def test_fmu_manipulation_toolbox_container(harness_case, tmp_path):
    """Renault's container runs its FMUs in parallel (Jacobi) and reads their outputs after the step,
    so an output with direct feedthrough lags one point: the filter bank's r = M w - H y shows
    r_container(t_k) = r_harness(t_k) + H (y_k - y_k-1). Everything else is identical."""
    from design.fdi.filter_bank import FilterBank
    from harness.closed_loop import fault_slot_parameters
    from harness.other_hosts import (_compare, feedthrough_lag_steps, fmu_manipulation_toolbox_container,
                                     run_container_isolated)
    fmu_dir, sc, columns, data = harness_case
    proc, path = fmu_manipulation_toolbox_container(_tool("FMUCONTAINER", "fmucontainer"), fmu_dir, str(tmp_path),
                                                    fault_slot_parameters(sc.faults))
    assert proc.returncode == 0, proc.stderr[-500:]
    names, values = run_container_isolated(path, STOP)
    diff = _compare(columns, data, names, values)
    assert max(v for k, v in diff.items() if not k.startswith("fdi.")) == 0.0, diff
    bank = FilterBank(json.load(open(os.path.join(ARTIFACTS, "fdi_filters.json"))))
    Y = np.column_stack([data[:, columns.index(n)] for n in ("V", "alpha", "q", "theta", "h")])
    for k, fault in enumerate(bank.faults):
        r_h = data[:, columns.index(f"residual.{fault}")]
        r_c = values[:, names.index(f"fdi.residual.{fault}")]
        lag = bank.H[k] @ (Y[1:] - Y[:-1]).T
        assert np.max(np.abs(r_c[1:] - (r_h[1:] + lag))) < 1e-10
    assert feedthrough_lag_steps(diff) == 1        # what harness hosts reports (and explains) for this host
    assert feedthrough_lag_steps(_compare(columns, data, names, np.vstack([values[:1], values[:-1]]))) == 0


def _fmi_sim():
    from harness.other_hosts import find_fmi_sim
    return find_fmi_sim()


@pytest.mark.skipif(not _fmi_sim(), reason=FMI_SIM_MISSING)
def test_fmi_sim_runs_the_container_with_libpython_preloaded(harness_case, fmpy_container, tmp_path):
    """A non-Python host: the Rust simulator loads the container, which loads the pythonfmu FMUs;
    libpython is preloaded and PYTHONPATH names the site-packages holding numpy and scipy."""
    from harness.other_hosts import _compare, _read_fmi_sim_csv, run_fmi_sim
    _, sc, columns, data = harness_case
    lib = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    env = dict(os.environ, LD_PRELOAD=lib,
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p.endswith("site-packages")))
    out = str(tmp_path / "fmi_sim.csv")
    proc = run_fmi_sim(_fmi_sim(), fmpy_container, STOP, sc.step_size, out, env=env)
    assert os.path.isfile(out), proc.stderr[-500:]
    names, values = _read_fmi_sim_csv(out)
    diff = _compare(columns, data, names, values)
    assert max(diff.values()) == 0.0, diff


# ---------------------------------------------------------------------- the SSP archive in libcosim and ecos
def _ssp_case(fmi_version, tmp_path):
    """The comparison case's SSP archive over the native FMUs and the harness's run of it."""
    from fmu_test_support import built_native_fmus
    from harness.other_hosts import comparison_scenario
    from harness.scenario import parse_scenario
    from harness.ssp import run_ssp, write_ssp
    from harness.ssp_hosts import harness_reference
    sc = parse_scenario(comparison_scenario(STOP))
    path = write_ssp(sc, built_native_fmus(fmi_version), str(tmp_path / "loop.ssp"))
    names, ref = harness_reference(run_ssp(path, sc.step_size, sc.stop_time, str(tmp_path / "harness")))
    return sc, path, names, ref


def _ecos_missing():
    try:
        import ecospy.EcosSimulation  # noqa: F401  (loads libecosc, which needs libtbb)
    except (ImportError, OSError) as err:
        return f"ecos (pip ecospy) cannot load: {err} (Debian: apt-get install libtbb12)"
    return None


@pytest.mark.skipif(_ecos_missing() is not None, reason=str(_ecos_missing()))
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_ecos_runs_the_ssp_archive_as_the_harness(fmi_version, tmp_path):
    """ecos reads the archive (components, connections, the one named parameter set, the references bound at
    trim) and gives the harness's states, residuals and alarms to the bit, FMI 2.0 and FMI 3.0."""
    from harness.ssp_hosts import alarm_onsets, run_ecos
    sc, path, names, ref = _ssp_case(fmi_version, tmp_path)
    columns, data = run_ecos(path, sc.step_size, sc.stop_time, sc.name)
    assert columns == names and data.shape == ref.shape
    assert np.abs(data - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.array_equal(data, ref)
    assert alarm_onsets(columns, data, sc.step_size) == alarm_onsets(names, ref, sc.step_size)
    assert alarm_onsets(names, ref, sc.step_size)["fdi.alarm.elevator"]        # the fault was detected


def test_libcosim_runs_the_fmi2_archive_with_the_one_step_lag_of_its_algorithm(tmp_path):
    """libcosim 0.0.6 (fixed step) reads the archive and steps it: the aircraft's states equal the harness's
    (its rows start at t = h); the residuals, which pass the filter bank's measured inputs y straight through
    (r = M w - H y), show its one-step lag exactly: r_libcosim(t_k) = r_harness(t_k) + H (y_k - y_k-1), and
    each alarm switches on at the harness's time or one step later."""
    from design.fdi.filter_bank import FilterBank
    from harness.ssp_hosts import alarm_onsets, run_libcosim
    sc, path, names, ref = _ssp_case(2, tmp_path)
    columns, data = run_libcosim(path, sc.step_size, sc.stop_time)
    ref = ref[1:]
    assert columns == names and data.shape == ref.shape
    states = [i for i, n in enumerate(names) if n.startswith("aircraft.")]
    assert np.abs(data[:, states] - ref[:, states]).max() <= 1e-9 * np.abs(ref[:, states]).max()
    bank = FilterBank(json.load(open(os.path.join(ARTIFACTS, "fdi_filters.json"))))
    y = np.column_stack([ref[:, names.index(f"aircraft.{n}")] for n in ("V", "alpha", "q", "theta", "h")])
    for k, fault in enumerate(bank.faults):
        r_h = ref[:, names.index(f"fdi.residual.{fault}")]
        r_c = data[:, names.index(f"fdi.residual.{fault}")]
        lag = bank.H[k] @ (y[1:] - y[:-1]).T
        assert np.max(np.abs(r_c[1:] - (r_h[1:] + lag))) < 1e-10
    host = alarm_onsets(columns, data, sc.step_size, first_time=sc.step_size)
    harness = alarm_onsets(names, ref, sc.step_size, first_time=sc.step_size)
    assert harness["fdi.alarm.elevator"]
    for name, times in harness.items():
        assert len(host[name]) == len(times) and all(0 <= a - b <= sc.step_size + 1e-9
                                                     for a, b in zip(host[name], times)), (name, host[name], times)


def test_libcosim_refuses_the_fmi3_archive_naming_the_fmi_version(tmp_path):
    """libcosim 0.0.6 reads FMI 1.0 and 2.0 only: the FMI 3.0 archive is refused with its message, no crash
    (the crash seen before is libcosimpy adding the null slave of a refused FMU to an execution)."""
    from harness.ssp_hosts import run_libcosim
    sc, path, _, _ = _ssp_case(3, tmp_path)
    with pytest.raises(RuntimeError, match="Unsupported FMI version"):
        run_libcosim(path, sc.step_size, sc.stop_time)


def test_hosts_command_on_an_fmi3_folder_reports_each_host_without_a_traceback(tmp_path):
    """``python -m harness hosts --fmus DIR`` on FMI 3.0 FMUs: the fmpy container refused with its reason, ecos
    equal to the harness, libcosim refused naming the FMI version; exit 0."""
    from fmu_test_support import built_native_fmus
    proc = subprocess.run([sys.executable, "-m", "harness", "hosts", "--fmus", built_native_fmus(3),
                           "-o", str(tmp_path / "hosts"), "--stop-time", "35"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert "container_fmu writes FMI 2.0 containers" in proc.stdout
    report = json.load(open(tmp_path / "hosts" / "hosts.json"))
    assert report["fmi_version"] == 3
    assert "Unsupported FMI version" in report["hosts"]["libcosim (SSP archive)"]["refused"]
    assert "libcosim (SSP archive)" in proc.stdout and "FAILED" not in proc.stdout, proc.stdout
    if _ecos_missing() is None:
        assert max(report["hosts"]["ecos (SSP archive)"]["max_abs_diff"].values()) == 0.0
    else:       # a host this machine cannot load is skipped, saying how to get it, not a failure
        assert "libtbb12" in report["hosts"]["ecos (SSP archive)"]["unavailable"]
        assert any(line.startswith("ecos (SSP archive)") and "not available (skipped;" in line
                   for line in proc.stdout.splitlines()), proc.stdout
    if _fmi_sim():      # no container for it: it is tried on the aircraft FMU alone and refused with its reason
        assert "refused" in report["hosts"]["fmi-sim (Rust) running the fmpy container"]
