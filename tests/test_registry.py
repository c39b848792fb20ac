"""The one registry of components (fmus.components.FMU_SPECS): every place a component is declared in agrees
with it, and the harness's maps and the tests' lists are derived from it.

Truth: the files on disk (the slave modules and their classes, read with ast; the C files of fmus/native/c/;
the scenarios), the native generator's table, the scenario parser's controller names and the alarm banks of
design.fdi.alarm, all declared independently of the specs. :func:`registry_problems` is also run on
registries broken on purpose (a spec without a slave, a C file without a generator, a C file no spec uses, a
controller no spec names, ...), each of which it must report.
"""
import ast
import dataclasses
import os

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLAVES_DIR = os.path.join(REPO, "fmus", "pythonfmu", "slaves")
C_DIR = os.path.join(REPO, "fmus", "native", "c")


def _slave_classes():
    """{slave module file name: names of the classes it defines} of fmus/pythonfmu/slaves/ (read, not imported)."""
    out = {}
    for name in sorted(os.listdir(SLAVES_DIR)):
        if name.endswith(".py") and name != "__init__.py":
            with open(os.path.join(SLAVES_DIR, name)) as fh:
                tree = ast.parse(fh.read())
            out[name] = {n.name for n in tree.body if isinstance(n, ast.ClassDef)}
    return out


def _c_files():
    return sorted(n for n in os.listdir(C_DIR) if n.endswith((".c", ".h")))


def _controllers():
    """The scenario's longitudinal controllers that are FMUs (harness.scenario.CONTROLLERS but "open_loop")."""
    from harness.scenario import CONTROLLERS
    return [c for c in CONTROLLERS if c != "open_loop"]


def registry_problems(specs, generators=None, c_files=None, slave_classes=None, controllers=None):
    """Every disagreement between the specs and the other places a component is declared in, one line each.

    ``generators`` ({C file: function}, default fmus.native.codegen.GENERATORS), ``c_files`` (names in
    fmus/native/c/), ``slave_classes`` ({slave file: class names}) and ``controllers`` (the scenario's
    controller names that need an FMU) default to the repository's."""
    from design.fdi.alarm import BANKS
    from fmus.native.build import COMMON_SOURCES, FMI_HEADERS, WINDOWS_SHIM
    from fmus.native.codegen import GENERATORS
    generators = GENERATORS if generators is None else generators
    c_files = _c_files() if c_files is None else c_files
    slave_classes = _slave_classes() if slave_classes is None else slave_classes
    controllers = _controllers() if controllers is None else controllers
    problems = []
    for attr in ("key", "script", "model_identifier", "harness_key"):
        values = [getattr(s, attr) for s in specs]
        problems += [f"{attr} {v!r}: named by {values.count(v)} specs"
                     for v in sorted(set(values)) if values.count(v) > 1]
    used_c = set(COMMON_SOURCES) | {f"fmi{v}_api.c" for v in FMI_HEADERS} | set(FMI_HEADERS[2])
    used_c.add(os.path.basename(WINDOWS_SHIM))       # linked into the Windows DLLs by the build, not staged
    steps = [step.artifact for s in specs for step in s.design_steps]
    for spec in specs:
        where = f"spec {spec.key}"
        if not spec.harness_key or not spec.instance:
            problems.append(f"{where}: no harness_key or instance (the harness's name and closed-loop instance)")
        if spec.script not in slave_classes:
            problems.append(f"{where}: slave module fmus/pythonfmu/slaves/{spec.script} does not exist")
        elif spec.model_identifier not in slave_classes[spec.script]:
            problems.append(f"{where}: {spec.script} defines no class {spec.model_identifier}")
        if not spec.native_c:
            problems.append(f"{where}: no native C file (native_c)")
        elif spec.native_c not in c_files:
            problems.append(f"{where}: C file fmus/native/c/{spec.native_c} does not exist")
        elif spec.native_c not in generators:
            problems.append(f"{where}: no model_data.h generator for {spec.native_c} in fmus.native.codegen.GENERATORS")
        for name in spec.native_sources:
            if name not in c_files:
                problems.append(f"{where}: C source fmus/native/c/{name} does not exist")
        used_c |= {spec.native_c, *spec.native_sources}
        artifacts = [a for _, a in spec.artifacts]
        own = {step.artifact: step for step in spec.design_steps}
        for artifact in artifacts:
            if artifact not in own:
                problems.append(f"{where}: artifact {artifact} has no design step in the spec")
        for step in spec.design_steps:
            if step.artifact not in artifacts:
                problems.append(f"{where}: design step writes {step.artifact}, which the spec does not ship")
            problems += [f"{where}: design step of {step.artifact} needs {need}, which no step of the spec writes"
                         for need in step.needs if need not in own]
        if spec.design_point is not None and spec.design_point.artifact not in ("", *artifacts):
            problems.append(f"{where}: design point read from {spec.design_point.artifact}, not one of its artifacts")
        if spec.alarm_bank and spec.alarm_bank not in BANKS:
            problems.append(f"{where}: alarm bank {spec.alarm_bank!r} is none of design.fdi.alarm BANKS {BANKS}")
        if bool(spec.alarm_bank) != bool(spec.residual_names):
            problems.append(f"{where}: an alarm bank needs residual_names (where its residuals are named) and back")
        elif spec.residual_names and spec.residual_names[0] not in artifacts:
            problems.append(f"{where}: residual names read from {spec.residual_names[0]}, not one of its artifacts")
        if not os.path.isfile(os.path.join(REPO, "harness", "scenarios", spec.default_scenario)):
            problems.append(f"{where}: default scenario harness/scenarios/{spec.default_scenario} does not exist")
    problems += [f"artifact {a}: written by the design steps of {steps.count(a)} specs"
                 for a in sorted(set(steps)) if steps.count(a) > 1]
    problems += [f"slave module fmus/pythonfmu/slaves/{name}: no spec names it"
                 for name in slave_classes if name not in {s.script for s in specs}]
    problems += [f"C file fmus/native/c/{name}: no spec (native_c, native_sources) nor the common sources (nor the "
                 "Windows link) use it"
                 for name in c_files if name not in used_c]
    problems += [f"generator of {name} (fmus.native.codegen.GENERATORS): no spec's native_c"
                 for name in generators if name not in {s.native_c for s in specs}]
    by_key = {s.harness_key: s for s in specs}
    for name in controllers:
        if name not in by_key or by_key[name].instance != "controller":
            problems.append(f"controller {name!r} (harness.scenario.CONTROLLERS): no spec with this harness_key "
                            "and instance controller")
    for name in ("fdi", "fdi_full"):             # harness.closed_loop.fdi_key's two banks
        if name not in by_key or by_key[name].instance != "fdi":
            problems.append(f"FDI bank {name!r} (harness.closed_loop.fdi_key): no spec with this harness_key and "
                            "instance fdi")
    return problems


def test_the_registry_agrees_with_every_other_place_a_component_is_declared_in():
    from fmus.components import FMU_SPECS
    assert registry_problems(FMU_SPECS) == []


def _spec(key, **changes):
    from fmus.components import spec_by_key
    return dataclasses.replace(spec_by_key(key), **changes)


def _others(key):
    from fmus.components import FMU_SPECS
    return [s for s in FMU_SPECS if s.key != key]


def test_a_component_registered_in_one_place_but_not_the_others_is_reported():
    """Each kind of half-registered component, made from the real registry, gives the problem that names it."""
    from fmus.components import FMU_SPECS, DesignStep
    from fmus.native.codegen import GENERATORS
    cases = [
        # a spec whose slave module, slave class, C file or generator is missing
        (_others("sensors") + [_spec("sensors", script="sonar_fmu.py")], {},
         "spec sensors: slave module fmus/pythonfmu/slaves/sonar_fmu.py does not exist"),
        (_others("sensors") + [_spec("sensors", model_identifier="SonarFmu")], {},
         "spec sensors: sensors_fmu.py defines no class SonarFmu"),
        (_others("sensors") + [_spec("sensors", native_c="sonar.c")], {},
         "spec sensors: C file fmus/native/c/sonar.c does not exist"),
        (FMU_SPECS, {"generators": {k: v for k, v in GENERATORS.items() if k != "sensors.c"}},
         "spec sensors: no model_data.h generator for sensors.c"),
        (_others("environment") + [_spec("environment", native_sources=("noise.c",))], {},
         "spec environment: C source fmus/native/c/noise.c does not exist"),
        # a slave, C file or generator no spec uses
        (_others("sensors"), {}, "slave module fmus/pythonfmu/slaves/sensors_fmu.py: no spec names it"),
        (_others("sensors"), {}, "C file fmus/native/c/sensors.c: no spec"),
        (FMU_SPECS, {"c_files": _c_files() + ["sonar.c"]}, "C file fmus/native/c/sonar.c: no spec"),
        (FMU_SPECS, {"generators": dict(GENERATORS, **{"sonar.c": GENERATORS["sensors.c"]})},
         "generator of sonar.c (fmus.native.codegen.GENERATORS): no spec's native_c"),
        # the harness: a controller or bank no spec names, a spec without its harness names
        (_others("envelope_controller"), {}, "controller 'envelope' (harness.scenario.CONTROLLERS): no spec"),
        (FMU_SPECS, {"controllers": _controllers() + ["mpc"]}, "controller 'mpc' (harness.scenario.CONTROLLERS)"),
        (_others("fdi_full_bank"), {}, "FDI bank 'fdi_full' (harness.closed_loop.fdi_key): no spec"),
        (_others("lateral_controller") + [_spec("lateral_controller", instance="")], {},
         "spec lateral_controller: no harness_key or instance"),
        (_others("lateral_controller") + [_spec("lateral_controller", harness_key="hinf")], {},
         "harness_key 'hinf': named by 2 specs"),
        # design steps and artifacts
        (_others("hinf_controller") + [_spec("hinf_controller", design_steps=())], {},
         "spec hinf_controller: artifact hinf_controller.json has no design step in the spec"),
        (_others("fdi_filter_bank") + [_spec("fdi_filter_bank", design_steps=(
            DesignStep("fdi_filters.json", ("fdi", "{fdi_model}"), needs=("fdi_model.json",)),))], {},
         "needs fdi_model.json, which no step of the spec writes"),
        (_others("lateral_controller") + [_spec("lateral_controller", alarm_bank="lateral")], {},
         "spec lateral_controller: alarm bank 'lateral' is none of design.fdi.alarm BANKS"),
        (_others("fdi_full_bank") + [_spec("fdi_full_bank", residual_names=())], {},
         "spec fdi_full_bank: an alarm bank needs residual_names"),
        (_others("sensors") + [_spec("sensors", default_scenario="sonar.toml")], {},
         "default scenario harness/scenarios/sonar.toml does not exist"),
    ]
    for specs, kwargs, expected in cases:
        problems = registry_problems(specs, **kwargs)
        assert any(expected in p for p in problems), (expected, problems)


def test_the_harness_maps_and_the_tests_lists_are_the_registrys():
    """FMU_FILES, INSTANCE_OF and the spec keys of the harness, and the FMU lists of the native and robustness
    tests, hold every spec once (the harness's maps also the optional specs, built only when named); the build's
    --only choices are the spec keys."""
    from fmus.components import FMU_SPECS, OPTIONAL_SPECS
    from harness.closed_loop import FMU_FILES
    from harness.run import INSTANCE_OF, SPEC_KEY
    import test_fmi_robustness
    import test_native_fmus
    every = FMU_SPECS + OPTIONAL_SPECS
    assert FMU_FILES == {s.harness_key: f"{s.model_identifier}.fmu" for s in every}
    assert INSTANCE_OF == {s.harness_key: s.instance for s in every}
    assert SPEC_KEY == {s.harness_key: s.key for s in every}
    for names in (test_native_fmus.FMU_NAMES, test_fmi_robustness.FMU_NAMES):
        assert sorted(names) == sorted(s.model_identifier for s in FMU_SPECS)


def test_the_other_hosts_container_names_the_registrys_instances():
    """harness.other_hosts builds its container of the closed loop from (instance, harness key) pairs of its
    own: each must be the registry's."""
    from harness.other_hosts import INSTANCES
    from harness.run import INSTANCE_OF
    assert INSTANCES and all(INSTANCE_OF.get(key) == inst for inst, key in INSTANCES), INSTANCES
