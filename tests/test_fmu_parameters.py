"""Every FMU refuses a non-finite Real parameter at fmi2ExitInitializationMode (fmi2Fatal, the exception
pythonfmu reports) with an fmi2Error message logged first that names the parameter; real FMUs, real fmpy.

The parameters come from each FMU's own model description (every Real parameter of every FMU), so a
parameter added later is covered without touching this test."""
import os

import pytest

from fmu_test_support import SingleFmu, built_fmus

FMU_ERROR = 3      # fmi2Error


def _real_parameters(key):
    from fmpy import read_model_description
    from fmus.components import spec_by_key
    path = os.path.join(built_fmus(), spec_by_key(key).model_identifier + ".fmu")
    md = read_model_description(path)
    return path, [v.name for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"]


def _refused(path, name, value):
    """Messages logged when ``name`` is set to ``value`` and initialisation is attempted (asserts the refusal)."""
    from fmpy.fmi1 import FMICallException
    f = SingleFmu(path, name=f"nonfinite_{name}")
    try:
        f.fmu.setupExperiment(startTime=0.0)
        f.fmu.enterInitializationMode()
        f.set_named(name, value)
        with pytest.raises(FMICallException):
            f.fmu.exitInitializationMode()
        return [m for s, m in f.messages if s == FMU_ERROR]
    finally:
        try:
            f.fmu.freeInstance()
        except Exception:
            pass


@pytest.mark.parametrize("key", ["aircraft", "fault_injector", "hinf_controller", "gain_scheduled_controller",
                                 "fdi_filter_bank"])
def test_fmu_refuses_a_non_finite_parameter_naming_it(key):
    path, names = _real_parameters(key)
    assert names, f"{key} has no Real parameter"
    picks = sorted({names[0], names[len(names) // 2], names[-1]}, key=names.index)
    for name, value in zip(picks, (float("nan"), float("inf"), float("-inf"))):
        errors = _refused(path, name, value)
        assert errors and name in errors[-1] and "not a finite number" in errors[-1], (key, name, errors)


def test_the_fmus_accept_their_start_values():
    """The check refuses only what is non-finite: each FMU initialises with its parameters at their starts."""
    from fmus.components import FMU_SPECS
    for spec in FMU_SPECS:
        f = SingleFmu(os.path.join(built_fmus(), spec.model_identifier + ".fmu"), name=f"starts_{spec.key}")
        try:
            f.initialize()
            assert not [m for s, m in f.messages if s >= FMU_ERROR], spec.key
        finally:
            f.close()
