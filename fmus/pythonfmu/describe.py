"""A pythonfmu slave instantiated in this process on its staged resources, with its FMI 2.0 description.

:func:`describe_slave` stages the resources exactly as :mod:`fmus.pythonfmu.build`
does, instantiates the slave class and returns it with
:meth:`fmus.pythonfmu.slave_base.ProjectSlave.to_xml`: the one description of
an FMU's variables (names, value references, units, causality, variability,
start values, output dependencies, initial unknowns) that other backends
(:mod:`fmus.native`) reuse, so that they cannot drift from the slaves.
"""
import importlib
import tempfile

from fmus.components import FmuBuildError
from fmus.pythonfmu.build import slave_module, stage_resources


def describe_slave(spec, artifact_paths, aircraft="faser", substeps=1):
    """(slave instance, FMI 2.0 ``modelDescription`` root) of ``spec``'s slave on freshly staged resources."""
    with tempfile.TemporaryDirectory(prefix=f"describe_{spec.key}_") as stage:
        stage_resources(spec, stage, artifact_paths, aircraft, substeps)
        try:
            module = importlib.import_module("fmus." + slave_module(spec)[:-3].replace("/", "."))
            slave = getattr(module, spec.model_identifier)(instance_name="describe", resources=stage)
            root = slave.to_xml()
        except Exception as err:
            raise FmuBuildError(f"{spec.key}: the slave's description failed: {type(err).__name__}: {err}") from None
    return slave, root
