"""Wiring of FMU instances, declared as data and checked before anything runs.

A :class:`Wiring` names the FMU instances and says where every input comes
from: another instance's output (:class:`Connection`), a signal the master
computes (``sources``: the reference commands), or a constant. It also
lists parameters to set and the signals to log. :func:`check_wiring`
checks it against the FMUs' model descriptions and returns a
:class:`Plan`; every problem is a :class:`WiringError` naming the port
(``aircraft.rudder_cmd: input is not connected ...``):

* unknown instance or variable; wrong causality (an input used as a
  source, an output driven); type mismatch (Real to Boolean); unit mismatch;
* an input driven twice, or not driven at all;
* a parameter that is not a parameter;
* an algebraic loop (a cycle of direct-feedthrough dependencies, read from
  ``ModelStructure/Outputs``), named by its ports.

The plan orders the instances so that every instance comes after those
feeding its direct-feedthrough inputs (a topological order); the master
evaluates outputs in that order at each communication point (see
:mod:`harness.master`).
"""
from dataclasses import dataclass, field


class WiringError(ValueError):
    """A wiring problem; the message names the port (instance.variable)."""


@dataclass(frozen=True)
class Port:
    instance: str
    variable: str

    def __str__(self):
        return f"{self.instance}.{self.variable}"

    @classmethod
    def parse(cls, text):
        if not isinstance(text, str) or "." not in text:
            raise WiringError(f"{text!r}: a port is written instance.variable")
        inst, var = text.split(".", 1)
        return cls(inst, var)


@dataclass(frozen=True)
class Connection:
    """Output ``src`` drives input ``dst``."""
    src: Port
    dst: Port


@dataclass
class Wiring:
    """The declared co-simulation.

    Attributes
    ----------
    fmus : dict, instance name -> FMU file path
    connections : list of Connection
    sources : dict, Port -> name of a master-computed signal (e.g. "gamma_ref")
    constants : dict, Port -> value held constant
    parameters : dict, Port -> value set before initialisation
    logs : list of (column name, Port), the signals written to the time series
    """
    fmus: dict
    connections: list = field(default_factory=list)
    sources: dict = field(default_factory=dict)
    constants: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    logs: list = field(default_factory=list)


@dataclass
class Plan:
    """What the master needs, all names resolved.

    Attributes
    ----------
    order : list of str, instances in evaluation order
    variables : dict, instance -> {name: ScalarVariable}
    drivers : dict, Port (input) -> ("connection", Port) | ("source", name) | ("constant", value)
    """
    order: list
    variables: dict
    drivers: dict


def _variable(variables, port, wiring):
    if port.instance not in wiring.fmus:
        raise WiringError(f"{port}: unknown instance {port.instance!r}; instances: {', '.join(wiring.fmus)}")
    v = variables[port.instance].get(port.variable)
    if v is None:
        raise WiringError(f"{port}: {port.instance} has no variable {port.variable!r}")
    return v


def check_wiring(wiring, model_descriptions):
    """Check ``wiring`` against the model descriptions (instance -> fmpy ModelDescription) -> Plan."""
    variables = {}
    for inst in wiring.fmus:
        if inst not in model_descriptions:
            raise WiringError(f"{inst}: no model description for this instance")
        variables[inst] = {v.name: v for v in model_descriptions[inst].modelVariables}
    drivers = {}

    def drive(port, how):
        v = _variable(variables, port, wiring)
        if v.causality != "input":
            raise WiringError(f"{port}: is a {v.causality}, not an input; it cannot be driven")
        if port in drivers:
            raise WiringError(f"{port}: input driven twice ({_describe(drivers[port])} and {_describe(how)})")
        drivers[port] = how
        return v

    for c in wiring.connections:
        s = _variable(variables, c.src, wiring)
        if s.causality != "output":
            raise WiringError(f"{c.src}: is a {s.causality}, not an output; it cannot drive {c.dst}")
        d = drive(c.dst, ("connection", c.src))
        if s.type != d.type:
            raise WiringError(f"{c.dst}: type {d.type} does not match its source {c.src} ({s.type})")
        su, du = getattr(s, "unit", None), getattr(d, "unit", None)
        if su and du and su != du:
            raise WiringError(f"{c.dst}: unit {du!r} does not match its source {c.src} ({su!r})")
    for port, name in wiring.sources.items():
        drive(port, ("source", name))
    for port, value in wiring.constants.items():
        drive(port, ("constant", value))
    for inst, vs in variables.items():
        for name, v in vs.items():
            if v.causality == "input" and Port(inst, name) not in drivers:
                raise WiringError(f"{inst}.{name}: input is not connected (connect it, or give it a constant)")
    for port in wiring.parameters:
        v = _variable(variables, port, wiring)
        if v.causality != "parameter":
            raise WiringError(f"{port}: is a {v.causality}, not a parameter")
    for column, port in wiring.logs:
        v = _variable(variables, port, wiring)
        if v.causality not in ("output", "input", "parameter", "local"):
            raise WiringError(f"{port}: cannot be logged (causality {v.causality})")
    order = _evaluation_order(wiring, model_descriptions, variables)
    return Plan(order=order, variables=variables, drivers=drivers)


def _describe(how):
    kind, what = how
    return f"{kind} {what}"


def _feedthrough(model_description):
    """{output name: set of input names it depends on directly}; no ``dependencies`` attribute = all inputs."""
    inputs = {v.name for v in model_description.modelVariables if v.causality == "input"}
    result = {}
    for unknown in model_description.outputs:
        deps = unknown.dependencies
        if deps is None:
            result[unknown.variable.name] = set(inputs)
        else:
            result[unknown.variable.name] = {d.name for d in deps if d.causality == "input"}
    return result


def _evaluation_order(wiring, model_descriptions, variables):
    """Instances in an order where each comes after the sources of its feedthrough inputs.

    Raises WiringError naming the ports of a cycle of direct-feedthrough connections.
    """
    feed = {inst: _feedthrough(model_descriptions[inst]) for inst in wiring.fmus}
    feed_inputs = {inst: set().union(*f.values()) if f else set() for inst, f in feed.items()}
    edges = {inst: set() for inst in wiring.fmus}      # src instance -> dst instances that must follow
    via = {}
    for c in wiring.connections:
        if c.dst.variable in feed_inputs[c.dst.instance]:
            if c.src.instance == c.dst.instance:
                raise WiringError(f"{c.dst}: algebraic loop: {c.src} -> {c.dst} feeds through {c.dst.instance}")
            edges[c.src.instance].add(c.dst.instance)
            via[(c.src.instance, c.dst.instance)] = c
    order, state = [], {}

    def visit(inst, path):
        if state.get(inst) == "done":
            return
        if state.get(inst) == "active":
            cycle = path[path.index(inst):] + [inst]
            ports = ", ".join(f"{via[(a, b)].src} -> {via[(a, b)].dst}" for a, b in zip(cycle, cycle[1:]))
            raise WiringError(f"{via[(cycle[0], cycle[1])].dst}: algebraic loop of direct-feedthrough "
                              f"connections: {ports}")
        state[inst] = "active"
        for nxt in sorted(edges[inst]):
            visit(nxt, path + [inst])
        state[inst] = "done"
        order.append(inst)

    for inst in wiring.fmus:
        visit(inst, [])
    return order[::-1]
