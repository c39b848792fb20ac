"""Memory of repeated runs in one process: the master and the harness keep nothing of a finished run
(no instance, block, time series or callback left alive), and 40 scenario runs in one process stay
within 50 MB of resident memory of the first."""
import gc
import os
import tomllib

import pytest

from fmu_test_support import REPO, built_fmus


@pytest.fixture(scope="module")
def fmu_dir():
    return built_fmus()


def _short_nominal(stop_time):
    with open(os.path.join(REPO, "harness", "scenarios", "nominal.toml"), "rb") as fh:
        raw = tomllib.load(fh)
    raw["stop_time"] = stop_time
    raw.pop("command")
    return raw


def _alive(types):
    gc.collect()
    return [o for o in gc.get_objects() if isinstance(o, types)]


def test_a_finished_run_leaves_no_master_object_alive(fmu_dir, tmp_path):
    from harness import master
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    types = (master.Master, master._Instance, master._SourceInputs, master._OutputBuffer, master.Result)
    before = len(_alive(types))
    for k in range(3):
        run_scenario(parse_scenario(_short_nominal(2.0), f"leak{k}"), str(tmp_path / str(k)), fmu_dir=fmu_dir,
                     progress=False)
    assert len(_alive(types)) == before


def _rss_mb():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def test_forty_runs_in_one_process_stay_within_50_mb_of_the_first(fmu_dir, tmp_path):
    from harness.run import run_scenario
    from harness.scenario import parse_scenario
    sc = parse_scenario(_short_nominal(4.0), "forty")
    run_scenario(sc, str(tmp_path / "first"), fmu_dir=fmu_dir, progress=False)
    gc.collect()
    first = _rss_mb()
    seen = []
    for k in range(39):
        run_scenario(sc, str(tmp_path / "again"), fmu_dir=fmu_dir, progress=False)
        seen.append(round(_rss_mb() - first, 1))
    gc.collect()
    grown = _rss_mb() - first
    assert grown < 50.0, f"{grown:.1f} MB after 40 runs; after each: {seen}"
