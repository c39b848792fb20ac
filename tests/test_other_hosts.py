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
    from harness.other_hosts import _compare, fmu_manipulation_toolbox_container, run_container_isolated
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


@pytest.mark.skipif(not _tool("FMI_SIM", "fmi-sim"), reason="fmi-sim not installed (scripts/install_fmi_sim.sh)")
def test_fmi_sim_runs_the_container_with_libpython_preloaded(harness_case, fmpy_container, tmp_path):
    """A non-Python host: the Rust simulator loads the container, which loads the pythonfmu FMUs;
    libpython is preloaded and PYTHONPATH names the site-packages holding numpy and scipy."""
    from harness.other_hosts import _compare, _read_fmi_sim_csv
    _, sc, columns, data = harness_case
    lib = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    env = dict(os.environ, LD_PRELOAD=lib,
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p.endswith("site-packages")))
    out = str(tmp_path / "fmi_sim.csv")
    proc = subprocess.run([_tool("FMI_SIM", "fmi-sim"), "--model", fmpy_container, "-o", out, "co-simulation",
                           "-f", str(STOP), "--step", "0.01", "--output-interval", "0.01"],
                          capture_output=True, text=True, env=env)
    assert os.path.isfile(out), proc.stderr[-500:]
    names, values = _read_fmi_sim_csv(out)
    diff = _compare(columns, data, names, values)
    assert max(diff.values()) == 0.0, diff
