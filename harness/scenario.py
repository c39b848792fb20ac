"""Scenario files (TOML): what to fly, which commands to give, which faults to inject.

Format (SI units; every key is checked, an unknown one is an error)::

    name = "elevator_loe"          # optional, default: the file name
    description = "..."            # optional
    aircraft = "faser"
    stop_time = 120.0              # s, > 0
    step_size = 0.01               # s, communication step, > 0, <= stop_time
    controller = "hinf"            # optional: "hinf" (default), "gain_scheduled", "envelope", "open_loop"
    lateral_controller = true      # optional: the scheduled lateral controller FMU (roll/heading hold,
                                   # yaw damping); default: true when a heading or roll command is given
    substeps = 1                   # optional: RK4 steps of the aircraft per communication step
    mass_scale = 1.0               # optional, > 0: model error of the plant, mass x mass_scale (inertia kept)
    aero_scale = 1.0               # optional, > 0: every aerodynamic coefficient of the plant x aero_scale
                                   # (the FDI filter bank stays nominal)
    [trim]
    speed = 25.0                   # m/s
    altitude = 100.0               # m
    gamma = 0.0                    # rad, optional
    [[command]]                    # zero or more; added to the trim value of the signal
    signal = "gamma"               # "gamma" (rad), "speed" (m/s), "heading" or "roll" (rad; lateral controller)
    shape = "square"               # "step": amplitude for start <= t < stop;
                                   # "square": +amplitude / -amplitude alternating every period / 2
    start = 25.0                   # s
    stop = 100.0                   # s, > start (optional: never, the command holds to the end)
    amplitude = 0.05               # rad or m/s
    period = 20.0                  # s, square only (default 20)
    [[fault]]                      # zero to four (the fault injector's slots)
    channel = "elevator"           # thrust or one of the aircraft's surfaces (its data file)
    kind = "loss_of_effectiveness" # or "stuck", "bias", "additive" (constant)
    start = 40.0                   # s
    stop = 70.0                    # s, > start (optional: never)
    magnitude = 0.5                # LOE: fraction lost in [0, 1]; bias/additive: rad or N; not for stuck
    [fdi]                          # optional
    bank = "longitudinal"          # optional: "longitudinal" (the observer bank of elevator and thrust) or
                                   # "projection" (the longitudinal projection bank with air data) -- without
                                   # heading or roll commands the default is the aircraft's
                                   # (fmus.components.DEFAULT_LON_BANK: FASER longitudinal, the 747 projection)
                                   # -- or "full" (all seven channels in the groups Proposition 4 can isolate;
                                   # the default, and the only choice, with a heading or roll command)
    thresholds = {elevator = 0.01} # per-residual alarm thresholds overriding the filter file's, or the name
                                   # of a thresholds profile ("calm": fmus/thresholds/calm/) or a thresholds
                                   # file's path (python -m harness thresholds), thresholds and windows
    windows = {elevator = 1.0}     # s, per-residual RMS windows of the alarm test (design.fdi.alarm)
                                   # overriding the FMU's (0: the instantaneous test |residual| > threshold)
    grace = 5.0                    # s after a fault stops during which its residual's alarm is not false
    seed = 0                       # optional, integer >= 0: the random streams of turbulence and sensors
    [wind]                         # optional: adds the environment FMU (Dryden turbulence, steady wind)
    turbulence = "moderate"        # "none" (default), "light", "moderate", "severe" (MIL-F-8785C)
    north = 0.0                    # m/s, steady wind towards north (also east, down), default 0
    [sensors]                      # optional: adds the sensors FMU between the aircraft and its users
    noise = 1.0                    # scale of models.sensors.NOMINAL_NOISE_STD (0: no noise), default 1
    [sensors.q]                    # optional, per measured signal (models.sensors.sensed_signals):
    noise = 0.002                  # 1-sigma white noise (overrides noise scale x nominal)
    bias = 0.001                   # constant bias; quantum = resolution; period = sample period (s)
    [expect]                       # optional: what the run must show (harness.expectations, docs/scenario-tests.md)

:func:`load_scenario` returns a :class:`design.closed_loop.scenario.Scenario` (the type the Python
closed loop of :mod:`design.closed_loop.simulation` runs too); a bad file raises
:class:`ScenarioError` with one line naming the key (``fault[1].magnitude:
...``).
"""
import math
import os
import tomllib

from design.closed_loop.scenario import (DEFAULT_GRACE, DEFAULT_SQUARE_PERIOD, CommandSpec,  # noqa: F401 (re-exported)
                                         FaultSpec, Scenario, TrimSpec, WindSpec)
from harness.bounds import BoundError, check_bound, check_scenario_bounds
from harness.expectations import ExpectationError, parse_expectations
from harness.table_keys import check_known_keys
from models.faults import FAULT_KINDS, FaultError
from models.sensors import FASER_SURFACES, FIELDS as SENSOR_FIELDS, nominal_noise_std, sensed_signals
from models.turbulence import LEVELS as TURBULENCE_LEVELS

CONTROLLERS = ("hinf", "gain_scheduled", "envelope", "open_loop")
COMMAND_SIGNALS = ("gamma", "speed", "heading", "roll")
LATERAL_SIGNALS = ("heading", "roll")
COMMAND_SHAPES = ("step", "square")
MAX_FAULTS = 4
#: Most communication steps a scenario may ask for (checked before anything runs; the memory a run's
#: time series needs is checked against harness.run.MEMORY_BUDGET once the logged signals are known).
MAX_STEPS = 10 ** 9
FDI_BANKS = ("longitudinal", "full", "projection")


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message is one line naming the key."""


TOP_KEYS = {"name", "description", "aircraft", "stop_time", "step_size", "controller", "lateral_controller", "substeps",
            "trim", "command", "fault", "fdi", "seed", "wind", "sensors", "mass_scale", "aero_scale",
            "expect"}
TRIM_KEYS = {"speed", "altitude", "gamma"}
COMMAND_KEYS = {"signal", "shape", "start", "stop", "amplitude", "period"}
FAULT_KEYS = {"channel", "kind", "start", "stop", "magnitude"}
FDI_KEYS = {"thresholds", "windows", "grace", "bank"}
WIND_KEYS = {"turbulence", "north", "east", "down"}
SENSOR_KEYS = set(SENSOR_FIELDS)


def load_scenario(path):
    """Read and check a scenario TOML file -> Scenario (ScenarioError naming the key)."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read: {err.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{path}: not a TOML text file: byte 0x{data[err.start]:02x} at offset {err.start} "
                            f"is not UTF-8") from None
    if "\x00" in text:
        raise ScenarioError(f"{path}: not a TOML text file: NUL byte at offset {text.index(chr(0))}")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from None
    default_name = os.path.splitext(os.path.basename(str(path)))[0]
    return parse_scenario(raw, default_name)


def _number(d, key, where, positive=False, default=None, minimum=None):
    if key not in d:
        if default is not None:
            return default
        raise ScenarioError(f"{where}{key}: missing")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{where}{key}: must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ScenarioError(f"{where}{key}: must be finite, got {v!r}")
    if positive and not v > 0.0:
        raise ScenarioError(f"{where}{key}: must be positive, got {v!r}")
    if minimum is not None and v < minimum:
        raise ScenarioError(f"{where}{key}: must be >= {minimum:g}, got {v!r}")
    return v


def _choice(d, key, choices, where, default=None):
    if key not in d:
        if default is not None:
            return default
        raise ScenarioError(f"{where}{key}: missing")
    v = d[key]
    if v not in choices:
        raise ScenarioError(f"{where}{key}: {v!r} is not one of {', '.join(choices)}")
    return v


def _unknown_keys(d, allowed, where):
    check_known_keys(d, allowed, where, ScenarioError)


def _table_list(raw, key):
    v = raw.get(key, [])
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise ScenarioError(f"{key}: must be an array of tables ([[{key}]])")
    return v


_CHANNELS = {}      # (aircraft, its file's mtime or None) -> channels: a campaign parses thousands of scenarios


def aircraft_channels(aircraft):
    """The fault channels of an aircraft (thrust, then its surfaces from its data file); ScenarioError if unknown."""
    from models.aircraft_data import load_aircraft
    try:
        stamp = os.stat(aircraft).st_mtime_ns if os.path.isfile(str(aircraft)) else None
        key = (str(aircraft), stamp)
        if key not in _CHANNELS:
            _CHANNELS[key] = ("thrust",) + tuple(load_aircraft(aircraft).surfaces)
        return _CHANNELS[key]
    except ValueError as err:           # 'aircraft: unknown ...', 'aircraft file: ...' or '<field>: ...'
        text = str(err)
        if text.startswith("aircraft: "):
            text = text[len("aircraft: "):]
        raise ScenarioError(f"aircraft: {text}") from None


def parse_scenario(raw, default_name="scenario"):
    """Check a parsed TOML dict -> Scenario (see the module docstring for the keys), its numbers against
    what the models support (:mod:`harness.bounds`)."""
    scenario = _parse_keys(raw, default_name)
    check_scenario_bounds(scenario, ScenarioError)
    return scenario


def _parse_keys(raw, default_name):
    """The checks of each key of the file -> Scenario (the bounds are checked by parse_scenario)."""
    _unknown_keys(raw, TOP_KEYS, "")
    head, channels = _parse_head(raw, default_name)
    trim = _parse_trim(raw)
    commands = _parse_commands(raw)
    faults = _parse_faults(raw, head["stop_time"], channels)
    lateral, lateral_commands = _parse_lateral(raw, commands, head["controller"])
    fdi = _parse_fdi(raw, head["aircraft"], lateral_commands)
    environment = _parse_environment(raw, channels)
    try:
        expect = parse_expectations(raw.get("expect", {}), faults, head["stop_time"], head["step_size"])
    except ExpectationError as err:
        raise ScenarioError(str(err)) from None
    return Scenario(**head, trim=trim, commands=commands, faults=faults, lateral_controller=lateral, **fdi,
                    **environment, expect=expect)


def _parse_head(raw, default_name):
    """({name, description, aircraft, stop_time, step_size, controller, substeps}, the aircraft's fault channels)."""
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: must be a non-empty string, got {name!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description: must be a string")
    aircraft = raw.get("aircraft")
    if not isinstance(aircraft, str) or not aircraft:
        raise ScenarioError(f"aircraft: must be an aircraft name, got {aircraft!r}")
    channels = aircraft_channels(aircraft)
    stop_time = _number(raw, "stop_time", "", positive=True)
    step_size = _number(raw, "step_size", "", positive=True)
    if step_size > stop_time:
        raise ScenarioError(f"step_size: {step_size:g} s is longer than stop_time {stop_time:g} s")
    n = stop_time / step_size
    if not n <= MAX_STEPS:
        raise ScenarioError(f"stop_time: {stop_time:g} s is more than {MAX_STEPS:.0e} steps of {step_size:g} s, the "
                            f"most the harness runs (about {MAX_STEPS * 150e-6 / 3600:.0f} h at 150 us a step): "
                            f"shorten stop_time or lengthen step_size")
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ScenarioError(f"step_size: stop_time {stop_time:g} s is not a whole number of steps of {step_size:g} s")
    controller = _choice(raw, "controller", CONTROLLERS, "", default="hinf")
    substeps = raw.get("substeps", 1)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ScenarioError(f"substeps: must be an integer >= 1, got {substeps!r}")
    return {"name": name, "description": description, "aircraft": aircraft, "stop_time": stop_time,
            "step_size": step_size, "controller": controller, "substeps": substeps}, channels


def _parse_trim(raw):
    """The ``[trim]`` table -> TrimSpec."""
    if "trim" not in raw:
        raise ScenarioError("trim: missing ([trim] with speed and altitude)")
    t = raw["trim"]
    _unknown_keys(t, TRIM_KEYS, "trim.")
    return TrimSpec(_number(t, "speed", "trim.", positive=True), _number(t, "altitude", "trim."),
                    _number(t, "gamma", "trim.", default=0.0))


def _parse_commands(raw):
    """The ``[[command]]`` tables -> list of CommandSpec."""
    commands = []
    for i, c in enumerate(_table_list(raw, "command")):
        where = f"command[{i}]."
        _unknown_keys(c, COMMAND_KEYS, where)
        signal = _choice(c, "signal", COMMAND_SIGNALS, where)
        shape = _choice(c, "shape", COMMAND_SHAPES, where)
        start = _number(c, "start", where, minimum=0.0)
        stop = _number(c, "stop", where, default=math.inf)
        if not stop > start:
            raise ScenarioError(f"{where}stop: {stop:g} s must be after start {start:g} s")
        amplitude = _number(c, "amplitude", where)
        if shape == "step" and "period" in c:
            raise ScenarioError(f"{where}period: only a square command has a period")
        period = _number(c, "period", where, positive=True, default=DEFAULT_SQUARE_PERIOD)
        commands.append(CommandSpec(signal, shape, start, stop, amplitude, period))
    return commands


def _parse_faults(raw, stop_time, channels):
    """The ``[[fault]]`` tables -> list of FaultSpec on the aircraft's ``channels``."""
    faults = []
    fault_tables = _table_list(raw, "fault")
    if len(fault_tables) > MAX_FAULTS:
        raise ScenarioError(f"fault: at most {MAX_FAULTS} faults (the fault injector's slots), got {len(fault_tables)}")
    for i, f in enumerate(fault_tables):
        where = f"fault[{i}]."
        _unknown_keys(f, FAULT_KEYS, where)
        channel = _choice(f, "channel", channels, where)
        kind = _choice(f, "kind", FAULT_KINDS, where)
        start = _number(f, "start", where, minimum=0.0)
        if start >= stop_time:
            raise ScenarioError(f"{where}start: {start:g} s is at or after stop_time {stop_time:g} s (the fault "
                                f"would never act)")
        stop = _number(f, "stop", where, default=math.inf)
        if kind == "stuck":
            if "magnitude" in f:
                raise ScenarioError(f"{where}magnitude: a stuck actuator freezes where it is; give no magnitude")
            magnitude = None
        else:
            magnitude = _number(f, "magnitude", where)
        spec = FaultSpec(channel, kind, start, stop, magnitude, index=channels.index(channel))
        try:
            spec.timed_fault()
        except FaultError as err:
            field_name = str(err).split(":")[0].split(".")[-1]
            raise ScenarioError(f"{where}{field_name if field_name in FAULT_KEYS else 'kind'}: "
                                f"{str(err).split(': ', 1)[-1]}") from None
        faults.append(spec)
    return faults


def _parse_lateral(raw, commands, controller):
    """(lateral_controller, the lateral command signals): the lateral controller and the commands it needs
    checked against each other and the controller."""
    lateral_commands = sorted({c.signal for c in commands if c.signal in LATERAL_SIGNALS})
    lateral = raw.get("lateral_controller", bool(lateral_commands))
    if not isinstance(lateral, bool):
        raise ScenarioError(f"lateral_controller: must be true or false, got {lateral!r}")
    if lateral_commands and not lateral:
        raise ScenarioError(f"lateral_controller: a {lateral_commands[0]} command needs the lateral controller "
                            "(remove lateral_controller = false)")
    if len(lateral_commands) > 1:
        raise ScenarioError("command: heading and roll commands cannot be mixed (roll commands switch the "
                            "heading hold off)")
    if lateral and controller == "gain_scheduled":
        raise ScenarioError("lateral_controller: the gain-scheduled regulator drives the ailerons and the rudder "
                            "itself; use controller = \"hinf\" or \"open_loop\" with the lateral controller")
    if controller == "gain_scheduled" and commands:
        raise ScenarioError("command: the gain-scheduled state feedback regulates to the trim and follows no "
                            "reference; remove the [[command]] tables or use controller = \"hinf\"")
    return lateral, lateral_commands


def _parse_fdi(raw, aircraft, lateral_commands):
    """The ``[fdi]`` table -> {thresholds, windows, grace, fdi_bank, thresholds_file}."""
    fdi = raw.get("fdi", {})
    _unknown_keys(fdi, FDI_KEYS, "fdi.")
    # a heading or roll command: the full bank (the longitudinal bank's model is wings-level, so bank
    # angles and turn rates set off its residuals: it would false-alarm on every heading change)
    # without: the aircraft's default longitudinal bank (fmus.components.DEFAULT_LON_BANK)
    from fmus.components import default_lon_bank
    fdi_bank = _choice(fdi, "bank", FDI_BANKS, "fdi.", default="full" if lateral_commands else default_lon_bank(aircraft))
    if lateral_commands and fdi_bank == "longitudinal":
        raise ScenarioError(f"fdi.bank: \"longitudinal\" false-alarms on {lateral_commands[0]} changes (its model "
                            "is wings-level); use \"full\" (the default with a heading or roll command)")
    thresholds = fdi.get("thresholds", {})
    thresholds_file, file_windows = None, {}
    if isinstance(thresholds, str):
        thresholds_file, thresholds, file_windows = _thresholds_profile(thresholds, aircraft, fdi_bank)
    if not isinstance(thresholds, dict):
        raise ScenarioError("fdi.thresholds: must be a table of residual = threshold, or a thresholds profile "
                            "name or file")
    checked = {}
    for key in thresholds:
        checked[key] = _number(thresholds, key, "fdi.thresholds.", positive=True)
    windows = fdi.get("windows", {})
    if not isinstance(windows, dict):
        raise ScenarioError("fdi.windows: must be a table of residual = window (s)")
    windows = file_windows | {key: _number(windows, key, "fdi.windows.", minimum=0.0) for key in windows}
    grace = _number(fdi, "grace", "fdi.", default=DEFAULT_GRACE, minimum=0.0)
    return {"thresholds": checked, "windows": windows, "grace": grace, "fdi_bank": fdi_bank,
            "thresholds_file": thresholds_file}


def _parse_environment(raw, channels):
    """seed, ``[wind]``, ``[sensors]`` and the model error -> {seed, wind, sensors, mass_scale, aero_scale}."""
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 31:
        raise ScenarioError(f"seed: must be an integer in [0, 2^31), got {seed!r}")
    wind = None
    if "wind" in raw:
        w = raw["wind"]
        _unknown_keys(w, WIND_KEYS, "wind.")
        wind = WindSpec(_choice(w, "turbulence", TURBULENCE_LEVELS, "wind.", default="none"),
                        *(_number(w, k, "wind.", default=0.0) for k in ("north", "east", "down")))
    sensors = parse_sensors(raw["sensors"], channels[1:]) if "sensors" in raw else None
    model_error = {k: _number(raw, k, "", positive=True, default=1.0) for k in ("mass_scale", "aero_scale")}
    return {"seed": seed, "wind": wind, "sensors": sensors, **model_error}


def _thresholds_profile(value, aircraft, bank):
    """``[fdi] thresholds = "<profile or file>"`` -> (path, {residual: threshold}, {residual: window}), the file
    checked for the aircraft and bank (NaN, negative or malformed entries refused); ScenarioError naming it.
    A value with a ``/`` or ending in ``.json`` is a file path, else a profile name
    (:func:`fmus.components.threshold_profile_path`)."""
    from design.fdi.alarm import ThresholdsFileError, load_thresholds
    from fmus.components import threshold_profile_path, threshold_profiles
    if "/" in value or value.endswith(".json"):
        path = value
    else:
        path = threshold_profile_path(value, aircraft, bank)
        if not os.path.isfile(path):
            known = threshold_profiles(aircraft, bank)
            raise ScenarioError(f"fdi.thresholds: no thresholds profile {value!r} for the {bank} bank of {aircraft} "
                                f"(profiles: {', '.join(known) or 'none'})")
    try:
        doc = load_thresholds(path, aircraft=aircraft, bank=bank)
    except ThresholdsFileError as err:
        raise ScenarioError(f"fdi.thresholds: {err}") from None
    table = doc["channels"]
    return (os.path.abspath(path), {c: e["threshold"] for c, e in table.items()},
            {c: e.get("window", 0.0) for c, e in table.items()})


def parse_sensors(table, surfaces=FASER_SURFACES):
    """The ``[sensors]`` table -> {signal: {noise, bias, quantum, period}} for every signal the sensors FMU of
    an aircraft with ``surfaces`` measures (:func:`models.sensors.sensed_signals`)."""
    signals = sensed_signals(tuple(surfaces))
    if isinstance(table.get("air"), dict):       # [sensors.air.V] (TOML's nested tables) is [sensors."air.V"]
        table = dict(table)
        table.update({f"air.{k}": v for k, v in table.pop("air").items()})
    _unknown_keys(table, {"noise"} | set(signals), "sensors.")
    scale = _number(table, "noise", "sensors.", default=1.0, minimum=0.0)
    try:
        check_bound("sensors.noise", scale)
    except BoundError as err:
        raise ScenarioError(str(err)) from None
    out = {}
    for name in signals:
        entry = table.get(name, {})
        where = f"sensors.{name}."
        _unknown_keys(entry, SENSOR_KEYS, where)
        out[name] = {"noise": _number(entry, "noise", where, default=scale * nominal_noise_std(name), minimum=0.0),
                     "bias": _number(entry, "bias", where, default=0.0),
                     "quantum": _number(entry, "quantum", where, default=0.0, minimum=0.0),
                     "period": _number(entry, "period", where, default=0.0, minimum=0.0)}
    return out
