"""The variables of an FMU, read from its pythonfmu slave (the one description of each FMU's interface).

:func:`slave_description` stages the slave's resources exactly as the
pythonfmu backend does (:func:`fmus.pythonfmu.build.stage_resources`),
instantiates the slave class in this process and returns it with its FMI 2.0
model description (:meth:`fmus.pythonfmu.slave_base.ProjectSlave.to_xml`):
the native FMU takes its variables (names, value references, units,
causality, variability, start values, output dependencies and initial
unknowns) from there, and its numbers from the objects the slave built from
the same artifacts and aircraft data.
"""
import importlib.util
import os
import sys
import tempfile
from dataclasses import dataclass

from fmus.components import FmuBuildError
from fmus.pythonfmu.build import SLAVES_DIR, stage_resources

TYPES = {"Real": 0, "Integer": 1, "Boolean": 2}
CAUSALITIES = {"parameter": 0, "input": 1, "output": 2, "local": 3}


@dataclass
class Variable:
    """One FMU variable (from the slave's description).

    Attributes
    ----------
    name : str; value_reference : int; type : "Real" | "Integer" | "Boolean"
    causality, variability : str; start : float or None (Boolean: 0/1); unit : str or None
    description : str
    """
    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    start: float
    unit: str
    description: str
    initial: str


@dataclass
class SlaveDescription:
    """A slave instance, its FMI 2.0 description root and its variables (ordered by value reference)."""
    slave: object
    xml: object
    variables: list

    def vr(self, name):
        """Value reference of the variable ``name``; FmuBuildError if the FMU has none."""
        for v in self.variables:
            if v.name == name:
                return v.value_reference
        raise FmuBuildError(f"variable {name}: not a variable of {self.xml.get('modelName')}")

    def by_causality(self, causality):
        return [v for v in self.variables if v.causality == causality]


def slave_description(spec, artifact_paths, aircraft="faser", substeps=1):
    """Instantiate the pythonfmu slave of ``spec`` on its staged resources; returns a SlaveDescription."""
    with tempfile.TemporaryDirectory(prefix=f"native_{spec.key}_") as stage:
        stage_resources(spec, stage, artifact_paths, aircraft, substeps)
        script = os.path.join(SLAVES_DIR, spec.script)
        module_name = os.path.splitext(spec.script)[0]
        sys.path.insert(0, SLAVES_DIR)
        try:
            loader_spec = importlib.util.spec_from_file_location(module_name, script)
            module = importlib.util.module_from_spec(loader_spec)
            loader_spec.loader.exec_module(module)
            slave = getattr(module, spec.model_identifier)(instance_name="native_build", resources=stage)
            root = slave.to_xml()
        except Exception as err:
            raise FmuBuildError(f"{spec.key}: the slave's description failed: {type(err).__name__}: {err}") from None
        finally:
            sys.path.remove(SLAVES_DIR)
    return SlaveDescription(slave, root, _variables(root, spec))


def _variables(root, spec):
    out = []
    for sv in root.find("ModelVariables"):
        typed = next(iter(sv))
        start = typed.get("start")
        if typed.tag == "Boolean" and start is not None:
            start = 1.0 if start == "true" else 0.0
        elif start is not None:
            start = float(start)
        out.append(Variable(sv.get("name"), int(sv.get("valueReference")), typed.tag, sv.get("causality", "local"),
                            sv.get("variability", "continuous"), start, typed.get("unit"),
                            sv.get("description", ""), sv.get("initial")))
    vrs = [v.value_reference for v in out]
    if sorted(vrs) != list(range(len(vrs))):
        raise FmuBuildError(f"{spec.key}: value references are not 0..{len(vrs) - 1}; the native runtime "
                            f"indexes its value array by them")
    if any(v.type not in TYPES for v in out):
        raise FmuBuildError(f"{spec.key}: a variable type other than Real, Integer, Boolean")
    return sorted(out, key=lambda v: v.value_reference)
