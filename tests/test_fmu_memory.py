"""FMU memory: instantiate ... freeInstance cycles of every FMU, with real fmpy, leave (almost) nothing behind.

Resident memory is read from ``/proc/self/statm``. Each cycle is what a host
does with an FMU it runs many times: ``fmi2Instantiate``,
``fmi2SetupExperiment``, initialisation mode, one ``fmi2DoStep``,
``fmi2Terminate``, ``fmi2FreeInstance`` (the library stays loaded between
cycles, as in such a host). What pythonfmu 0.7.0's binary itself leaks at
each instantiation (about 1.1 KB: the class-hierarchy list and the repr
strings of ``findClass``, the resources path it inserts into ``sys.path``)
cannot be released from Python and is within the budget.
"""
import gc
import os
import sys

import pytest

from fmu_test_support import built_fmus

CYCLES = 1000
BUDGET_BYTES = 2 * 1024 * 1024     # per FMU, over CYCLES cycles


def resident_bytes():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.fixture(scope="module")
def loaded_fmus():
    """{key: fmpy FMU2Slave with its library loaded} for every FMU of FMU_SPECS."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmus.components import FMU_SPECS
    from harness.run import extract_once
    out = {}
    for spec in FMU_SPECS:
        path = os.path.join(built_fmus(), spec.model_identifier + ".fmu")
        md = read_model_description(path)
        out[spec.key] = FMU2Slave(guid=md.guid, unzipDirectory=extract_once(path),
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=spec.key)
    yield out
    for fmu in out.values():
        fmu.freeLibrary()


def cycle(fmu, n):
    for _ in range(n):
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        fmu.terminate()
        fmu.fmi2FreeInstance(fmu.component)


@pytest.mark.slow
def test_1000_instantiate_free_cycles_of_each_fmu_grow_resident_memory_by_less_than_2_mb(loaded_fmus):
    for fmu in loaded_fmus.values():      # first instantiations: imports, caches of the process
        cycle(fmu, 20)
    growth = {}
    path_length = len(sys.path)
    for key, fmu in loaded_fmus.items():
        gc.collect()
        before = resident_bytes()
        cycle(fmu, CYCLES)
        gc.collect()
        growth[key] = resident_bytes() - before
    report = ", ".join(f"{k} {v / 1024:.0f} KB" for k, v in growth.items())
    print(f"resident memory growth over {CYCLES} cycles: {report}")
    assert all(v < BUDGET_BYTES for v in growth.values()), report
    assert len(sys.path) == path_length, "pythonfmu's sys.path insertions were not taken back"


def test_a_freed_instance_is_released_at_free_instance_without_the_garbage_collector(loaded_fmus):
    """With the collector off, a cycle leaves one tracked object (the binary's class-hierarchy list) and no
    instance: each instance is freed by reference counting at fmi2FreeInstance."""
    for fmu in loaded_fmus.values():
        cycle(fmu, 3)
    gc.collect()
    gc.disable()
    try:
        before = len(gc.get_objects())
        for fmu in loaded_fmus.values():
            cycle(fmu, 20)
        left = len(gc.get_objects()) - before
    finally:
        gc.enable()
    n = 20 * len(loaded_fmus)
    assert left <= 2 * n, f"{left} objects left by {n} cycles"
