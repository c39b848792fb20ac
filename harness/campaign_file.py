"""Campaign files (TOML): distributions over the scenarios of a Monte Carlo fault-detection campaign.

Format (SI units; every key is checked, an unknown one is an error naming it)::

    name = "example"                 # optional, default: the file name
    aircraft = "faser"
    runs = 40                        # number of runs (the command's --runs overrides it)
    base_seed = 2026                 # integer >= 0: run i uses the seeds derived from [base_seed, i]
    stop_time = 60.0                 # s, every run
    step_size = 0.01                 # s
    controller = "hinf"              # optional, as in a scenario
    [[command]]                      # optional, as in a scenario (every run flies them)
    [fdi]
    thresholds = {elevator = 0.02, thrust = 2.0}    # optional: the alarm thresholds of the runs
    grace = 5.0                      # s, as in a scenario
    bank = "projection"              # optional, as in a scenario (the FDI bank the runs fly)
    target_false_alarms_per_hour = 1.0              # for the threshold choice of the statistics
    roc_points = 60                  # thresholds per residual kept for the ROC (log-spaced)
    roc_range = {elevator = [1e-4, 1.0]}            # optional per residual; default run threshold x [1e-2, 1e2]
    threshold_rule = "max"           # python -m harness thresholds: "max" (the largest fault-free rms of the
                                     # design) or "tail" (its exceedance tail extrapolated to a rate)
    design_false_alarms_per_hour = 1.0              # "tail": the rate the thresholds are designed for (all
                                     # residuals together; default the target)
    design_rate_shares = {rudder = 2.0}             # "tail", optional: each residual's share of that rate, as
                                     # weights > 0 (a residual not named: 1; default: equal shares)
    [sample]                         # a distribution (below) or a constant for each entry
    fault_channel = {choices = ["elevator", "thrust", "none"], weights = [2, 2, 1]}   # "none": fault-free run
    fault_kind = {choices = ["loss_of_effectiveness", "bias", "stuck"]}
    onset = {uniform = [15.0, 30.0]}                 # s
    duration = 1e9                   # s, optional (default: to the end of the run)
    speed = {uniform = [22.0, 28.0]}                 # m/s, trim
    altitude = {uniform = [50.0, 300.0]}             # m, trim
    gamma = 0.0                      # rad, trim, optional
    turbulence = {choices = ["none", "light", "moderate"]}
    noise = {uniform = [0.5, 1.5]}   # sensor noise level (scale of models.sensors.NOMINAL_NOISE_STD)
    wind_north = 0.0                 # m/s, steady wind (also wind_east, wind_down), optional
    mass_scale = {uniform = [0.95, 1.05]}            # model error of the plant (default 1; the filter
    aero_scale = {uniform = [0.95, 1.05]}            # stays nominal), > 0: see the scenario keys
    [sample.magnitude]               # per fault kind: one distribution, or one per channel
    loss_of_effectiveness = {uniform = [0.3, 0.8]}
    bias = {elevator = {uniform = [0.01, 0.03]}, thrust = {uniform = [1.0, 3.0]}}

Distributions: a number or string (constant), ``{value = x}``,
``{uniform = [a, b]}``, ``{loguniform = [a, b]}`` (0 < a <= b),
``{normal = [mean, std]}`` (truncated to mean +- 3 std, by rejection: the
range the bounds are checked over), ``{choices = [...], weights = [...]}`` (weights
optional, >= 0). Run ``i`` draws its parameters with numpy's PCG64 seeded
with ``[base_seed, i]`` in the fixed order of :data:`SAMPLED` (so a
parameter's draw does not depend on the other entries of the file), and its
scenario ``seed`` (turbulence, sensor noise) is the first 31 bits of that
stream's seed sequence: a run is the same whether it runs first, last,
alone or on another worker.
"""
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from harness.scenario import ScenarioError, parse_scenario
from harness.table_keys import check_known_keys
from models.faults import CHANNELS, FAULT_KINDS

SAMPLED = ("fault_channel", "fault_kind", "onset", "duration", "magnitude", "speed", "altitude", "gamma",
           "turbulence", "noise", "wind_north", "wind_east", "wind_down", "mass_scale", "aero_scale")
TOP_KEYS = {"name", "description", "aircraft", "runs", "base_seed", "stop_time", "step_size", "controller",
            "command", "fdi", "sample", "substeps"}
FDI_KEYS = {"thresholds", "grace", "bank", "target_false_alarms_per_hour", "roc_points", "roc_range", "threshold_rule",
            "design_false_alarms_per_hour", "design_rate_shares"}
DEFAULTS = {"fault_channel": "none", "fault_kind": "loss_of_effectiveness", "onset": 0.0, "duration": math.inf,
            "speed": 25.0, "altitude": 100.0, "gamma": 0.0, "turbulence": "none", "noise": 0.0,
            "wind_north": 0.0, "wind_east": 0.0, "wind_down": 0.0, "mass_scale": 1.0, "aero_scale": 1.0}
MAX_RUNS = 1_000_000
#: A normal distribution draws within mean +- this many standard deviations (truncated, by rejection:
#: :func:`truncated_normal`), and that range is what is checked against the bounds of harness.bounds.
NORMAL_SUPPORT_SIGMAS = 3.0
#: The bound (harness.bounds.BOUNDS) of each sampled number.
SAMPLED_BOUNDS = {"speed": "trim.speed", "altitude": "trim.altitude", "gamma": "trim.gamma",
                  "noise": "sensors.noise", "wind_north": "wind.north", "wind_east": "wind.east",
                  "wind_down": "wind.down", "onset": "fault.start", "duration": "campaign.duration",
                  "mass_scale": "mass_scale", "aero_scale": "aero_scale"}


def truncated_normal(rng, mean, std, sigmas=NORMAL_SUPPORT_SIGMAS):
    """A normal draw of ``mean`` and ``std`` truncated to [mean - sigmas std, mean + sigmas std].

    By rejection: ``rng.normal(mean, std)`` is drawn again until it falls in
    the range (a draw outside it has probability 0.27 % at 3 sd), so a first
    draw inside the range is the value the untruncated sampler gave, and only
    a run whose draw fell outside draws more numbers from its stream. The
    result is the normal conditioned on the range, whose bounds are checked
    against the models' (:func:`check_sample_bounds`). ``std`` 0: ``mean``.
    """
    low, high = mean - sigmas * std, mean + sigmas * std
    while True:
        x = float(rng.normal(mean, std))
        if low <= x <= high:
            return x


class CampaignError(ValueError):
    """A campaign file that cannot be run; one line naming the key."""


class Distribution:
    """One sampled quantity: ``draw(rng)`` gives a value."""

    def __init__(self, spec, where):
        self.where = where
        if isinstance(spec, (bool,)) or not isinstance(spec, (int, float, str, dict)):
            raise CampaignError(f"{where}: must be a number, a string or a distribution table, got {spec!r}")
        if not isinstance(spec, dict):
            self.kind, self.args = "value", spec
            return
        if len(spec) == 2 and set(spec) == {"choices", "weights"}:
            pass
        elif len(spec) != 1:
            raise CampaignError(f"{where}: a distribution table has one of value, uniform, loguniform, normal, "
                                f"choices (with optional weights); got {', '.join(sorted(spec))}")
        kind = "choices" if "choices" in spec else next(iter(spec))
        if kind not in ("value", "uniform", "loguniform", "normal", "choices"):
            raise CampaignError(f"{where}.{kind}: unknown distribution; known: value, uniform, loguniform, "
                                "normal, choices")
        args = spec[kind]
        if kind in ("uniform", "loguniform", "normal"):
            if not (isinstance(args, list) and len(args) == 2 and all(
                    isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args)):
                raise CampaignError(f"{where}.{kind}: must be two finite numbers, got {args!r}")
            a, b = float(args[0]), float(args[1])
            if kind == "uniform" and not a <= b:
                raise CampaignError(f"{where}.uniform: [{a:g}, {b:g}] must have low <= high")
            if kind == "loguniform" and not 0.0 < a <= b:
                raise CampaignError(f"{where}.loguniform: [{a:g}, {b:g}] must have 0 < low <= high")
            if kind == "normal" and not b >= 0.0:
                raise CampaignError(f"{where}.normal: standard deviation {b:g} must be >= 0")
            args = (a, b)
        elif kind == "choices":
            if not (isinstance(args, list) and args):
                raise CampaignError(f"{where}.choices: must be a non-empty list")
            weights = spec.get("weights", [1.0] * len(args))
            if not (isinstance(weights, list) and len(weights) == len(args) and all(
                    isinstance(w, (int, float)) and not isinstance(w, bool) and w >= 0 for w in weights)
                    and sum(weights) > 0):
                raise CampaignError(f"{where}.weights: must be {len(args)} numbers >= 0, not all 0")
            p = np.asarray(weights, dtype=float)
            args = (list(args), p / p.sum())
        self.kind, self.args = kind, args

    def values(self):
        """Every value the distribution can give (choices and constants), for checks."""
        if self.kind == "choices":
            return list(self.args[0])
        if self.kind == "value":
            return [self.args]
        return []

    def support(self):
        """(low, high) of the numbers it draws; a normal's mean +- NORMAL_SUPPORT_SIGMAS std (it is truncated there)."""
        k, a = self.kind, self.args
        if k in ("uniform", "loguniform"):
            return a
        if k == "normal":
            return a[0] - NORMAL_SUPPORT_SIGMAS * a[1], a[0] + NORMAL_SUPPORT_SIGMAS * a[1]
        numbers = [float(v) for v in self.values() if isinstance(v, (int, float)) and not isinstance(v, bool)]
        return (min(numbers), max(numbers)) if numbers else None

    def draw(self, rng):
        k, a = self.kind, self.args
        if k == "value":
            return a
        if k == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if k == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        if k == "normal":
            return truncated_normal(rng, a[0], a[1])
        choices, p = a
        return choices[int(rng.choice(len(choices), p=p))]


@dataclass
class Campaign:
    name: str
    raw: dict                       # the file's table (what a worker needs to rebuild it)
    runs: int
    base_seed: int
    stop_time: float
    step_size: float
    grace: float
    thresholds: dict                # residual channel -> run threshold (only those given)
    target_false_alarms_per_hour: float
    roc_points: int
    roc_range: dict                 # channel -> (low, high)
    sample: dict = field(default_factory=dict)      # name -> Distribution
    magnitude: dict = field(default_factory=dict)   # kind -> Distribution | {channel: Distribution}

    def _seed_sequence(self, run_id):
        """The SeedSequence of run ``run_id``: its scenario seed and the generator of its sampled values."""
        return np.random.SeedSequence([self.base_seed, int(run_id)])

    @staticmethod
    def _scenario_seed(seed_sequence):
        return int(seed_sequence.generate_state(1)[0] & 0x7FFFFFFF)

    def run_seed(self, run_id):
        """The scenario seed of run ``run_id`` (``parameters(run_id)["seed"]``, without drawing the rest)."""
        return self._scenario_seed(self._seed_sequence(run_id))

    def parameters(self, run_id):
        """The sampled parameters of run ``run_id``: dict (SAMPLED keys and ``seed``)."""
        ss = self._seed_sequence(run_id)
        rng = np.random.Generator(np.random.PCG64(ss))
        out = {"seed": self._scenario_seed(ss)}
        for name in SAMPLED:
            if name == "magnitude":
                continue
            dist = self.sample.get(name)
            out[name] = dist.draw(rng) if dist is not None else DEFAULTS[name]
        channel, kind = out["fault_channel"], out["fault_kind"]
        mag = None
        if channel != "none" and kind != "stuck":
            d = self.magnitude.get(kind)
            if isinstance(d, dict):
                d = d.get(channel)
            mag = float(d.draw(rng))
        out["magnitude"] = mag
        if channel == "none":
            out["fault_kind"] = "none"
            out["onset"] = out["duration"] = None
        return out

    def scenario(self, run_id):
        """(Scenario, parameters) of run ``run_id``; ScenarioError when the sampled values are unusable."""
        p = self.parameters(run_id)
        raw = {"name": f"{self.name}-{run_id:06d}", "aircraft": self.raw["aircraft"],
               "stop_time": self.stop_time, "step_size": self.step_size,
               "trim": {"speed": p["speed"], "altitude": p["altitude"], "gamma": p["gamma"]},
               "seed": p["seed"], "fdi": {"grace": self.grace, "thresholds": dict(self.thresholds),
                                          **{k: v for k, v in self.raw.get("fdi", {}).items() if k == "bank"}},
               "wind": {"turbulence": p["turbulence"], "north": p["wind_north"], "east": p["wind_east"],
                        "down": p["wind_down"]},
               "sensors": {"noise": p["noise"]}, "mass_scale": p["mass_scale"], "aero_scale": p["aero_scale"]}
        for key in ("controller", "substeps", "command"):
            if key in self.raw:
                raw[key] = self.raw[key]
        if p["fault_channel"] != "none":
            fault = {"channel": p["fault_channel"], "kind": p["fault_kind"], "start": p["onset"]}
            if math.isfinite(p["duration"]):
                fault["stop"] = p["onset"] + p["duration"]
            if p["magnitude"] is not None:
                fault["magnitude"] = p["magnitude"]
            raw["fault"] = [fault]
        return parse_scenario(raw, raw["name"]), p


def load_campaign(path):
    """Read and check a campaign TOML file -> Campaign (CampaignError naming the key)."""
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except OSError as err:
        raise CampaignError(f"{path}: cannot read: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise CampaignError(f"{path}: not valid TOML: {err}") from None
    return parse_campaign(raw, os.path.splitext(os.path.basename(str(path)))[0])


def _int(raw, key, default=None, minimum=0, maximum=None):
    v = raw.get(key, default)
    if v is None:
        raise CampaignError(f"{key}: missing")
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum or (maximum is not None and v > maximum):
        bound = f"in [{minimum}, {maximum}]" if maximum is not None else f">= {minimum}"
        raise CampaignError(f"{key}: must be an integer {bound}, got {v!r}")
    return v


def check_rate_shares(shares, rule):
    """CampaignError (one line naming the key) unless ``[fdi] design_rate_shares`` is absent (None) or a table of
    residual = weight: each name a channel of models.faults or channels joined by "+" (a group residual of the
    full bank, e.g. "right_aileron+left_aileron"), each weight a finite number > 0, and the rule "tail" (the
    shares divide the tail rule's design rate; the rule "max" has none). Whether each name is a residual of the
    bank the campaign flies is checked by ``python -m harness thresholds`` before any run."""
    if shares is None:
        return
    if not isinstance(shares, dict) or not shares:
        raise CampaignError("fdi.design_rate_shares: must be a table of residual = weight > 0")
    if rule != "tail":
        raise CampaignError("fdi.design_rate_shares: only with threshold_rule = \"tail\" (it divides the tail "
                            "rule's design rate)")
    for name, w in shares.items():
        if not all(part in CHANNELS for part in str(name).split("+")):
            raise CampaignError(f"fdi.design_rate_shares.{name}: not a residual; a channel ({', '.join(CHANNELS)}) "
                                "or channels joined by \"+\"")
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and w > 0):
            raise CampaignError(f"fdi.design_rate_shares.{name}: must be a number > 0, got {w!r}")


def parse_campaign(raw, default_name="campaign"):
    """Check a parsed campaign table -> Campaign (see the module docstring)."""
    check_known_keys(raw, TOP_KEYS, "", CampaignError, top="campaign")
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise CampaignError(f"name: must be a non-empty string, got {name!r}")
    if "aircraft" not in raw:
        raise CampaignError("aircraft: missing")
    runs = _int(raw, "runs", minimum=1, maximum=MAX_RUNS)
    base_seed = _int(raw, "base_seed", maximum=2 ** 63 - 1)
    fdi = raw.get("fdi", {})
    check_known_keys(fdi, FDI_KEYS, "fdi.", CampaignError)
    target = fdi.get("target_false_alarms_per_hour", 1.0)
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not (math.isfinite(target) and target >= 0):
        raise CampaignError(f"fdi.target_false_alarms_per_hour: must be a number >= 0, got {target!r}")
    rule = fdi.get("threshold_rule", "max")
    if rule not in ("max", "tail"):
        raise CampaignError(f"fdi.threshold_rule: must be \"max\" or \"tail\", got {rule!r}")
    design_rate = fdi.get("design_false_alarms_per_hour", target)
    if isinstance(design_rate, bool) or not isinstance(design_rate, (int, float)) or not (
            math.isfinite(design_rate) and design_rate > 0):
        raise CampaignError(f"fdi.design_false_alarms_per_hour: must be a number > 0, got {design_rate!r}")
    check_rate_shares(fdi.get("design_rate_shares"), rule)
    points = fdi.get("roc_points", 60)
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 1000:
        raise CampaignError(f"fdi.roc_points: must be an integer in [2, 1000], got {points!r}")
    roc_range = {}
    rr = fdi.get("roc_range", {})
    if not isinstance(rr, dict):
        raise CampaignError("fdi.roc_range: must be a table of residual = [low, high]")
    for ch, v in rr.items():
        if ch not in CHANNELS:
            raise CampaignError(f"fdi.roc_range.{ch}: not a channel; known: {', '.join(CHANNELS)}")
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(a, (int, float)) and not isinstance(a, bool)
                                                            for a in v) and 0 < v[0] < v[1] and math.isfinite(v[1])):
            raise CampaignError(f"fdi.roc_range.{ch}: must be [low, high] with 0 < low < high, got {v!r}")
        roc_range[ch] = (float(v[0]), float(v[1]))

    sample_raw = raw.get("sample", {})
    check_known_keys(sample_raw, SAMPLED, "sample.", CampaignError)
    sample = {k: Distribution(v, f"sample.{k}") for k, v in sample_raw.items() if k != "magnitude"}
    for key, allowed in (("fault_channel", CHANNELS + ("none",)), ("fault_kind", FAULT_KINDS),
                         ("turbulence", ("none", "light", "moderate", "severe"))):
        for v in (sample[key].values() if key in sample else []):
            if v not in allowed:
                raise CampaignError(f"sample.{key}: {v!r} is not one of {', '.join(allowed)}")
    for key in sample:
        if key not in ("fault_channel", "fault_kind", "turbulence"):
            for v in sample[key].values():
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise CampaignError(f"sample.{key}: must be numeric, got {v!r}")
    for key in ("mass_scale", "aero_scale"):         # model error: every value it can draw must be > 0
        d = sample.get(key)
        if d is None:
            continue
        lows = {"value": lambda a: a, "uniform": lambda a: a[0], "loguniform": lambda a: a[0],
                "choices": lambda a: min(a[0])}
        low = lows[d.kind](d.args) if d.kind in lows else None
        if d.kind == "normal":
            raise CampaignError(f"sample.{key}: a normal distribution can draw values <= 0; use uniform or "
                                "loguniform")
        if not (isinstance(low, (int, float)) and math.isfinite(low) and low > 0.0):
            raise CampaignError(f"sample.{key}: must draw finite values > 0, got a lowest value of {low!r}")
    magnitude = {}
    mraw = sample_raw.get("magnitude", {})
    if not isinstance(mraw, dict):
        raise CampaignError("sample.magnitude: must be a table of fault kind = distribution")
    for kind, spec in mraw.items():
        if kind not in FAULT_KINDS or kind == "stuck":
            raise CampaignError(f"sample.magnitude.{kind}: not a fault kind with a magnitude; known: "
                                f"{', '.join(k for k in FAULT_KINDS if k != 'stuck')}")
        if isinstance(spec, dict) and spec and set(spec) <= set(CHANNELS):
            magnitude[kind] = {ch: Distribution(s, f"sample.magnitude.{kind}.{ch}") for ch, s in spec.items()}
        else:
            magnitude[kind] = Distribution(spec, f"sample.magnitude.{kind}")
    # every (channel, kind) that can be drawn needs a magnitude
    channels = [c for c in (sample["fault_channel"].values() if "fault_channel" in sample else ["none"]) if c != "none"]
    kinds = sample["fault_kind"].values() if "fault_kind" in sample else [DEFAULTS["fault_kind"]]
    for kind in kinds:
        if kind == "stuck" or not channels:
            continue
        d = magnitude.get(kind)
        for ch in channels:
            if d is None or (isinstance(d, dict) and ch not in d):
                raise CampaignError(f"sample.magnitude.{kind}: missing" + (f" for channel {ch}" if d else ""))

    campaign = Campaign(name=name, raw=raw, runs=runs, base_seed=base_seed,
                        stop_time=0.0, step_size=0.0, grace=0.0, thresholds={},
                        target_false_alarms_per_hour=float(target), roc_points=points, roc_range=roc_range,
                        sample=sample, magnitude=magnitude)
    # the fixed part is a scenario: check it (and the thresholds) by parsing one
    base = {"name": name, "aircraft": raw["aircraft"], "stop_time": raw.get("stop_time"),
            "step_size": raw.get("step_size"), "trim": {"speed": _lowest(sample, "speed"), "altitude": 100.0},
            "fdi": {k: fdi[k] for k in ("thresholds", "grace", "bank") if k in fdi}}
    for key in ("controller", "substeps", "command"):
        if key in raw:
            base[key] = raw[key]
    base = {k: v for k, v in base.items() if v is not None}
    try:
        scenario = parse_scenario(base, name)
    except ScenarioError as err:
        raise CampaignError(str(err)) from None
    for ch in scenario.thresholds:
        if ch not in CHANNELS:
            raise CampaignError(f"fdi.thresholds.{ch}: not a channel; known: {', '.join(CHANNELS)}")
    campaign.stop_time, campaign.step_size = scenario.stop_time, scenario.step_size
    check_sample_bounds(campaign, raw["aircraft"])
    campaign.grace, campaign.thresholds = scenario.grace, dict(scenario.thresholds)
    for key in ("onset", "duration"):
        for v in (sample[key].values() if key in sample else []):
            if key == "onset" and not 0.0 <= v < campaign.stop_time:
                raise CampaignError(f"sample.onset: {v:g} s is not within the run [0, {campaign.stop_time:g}) s")
    if "onset" in sample and sample["onset"].kind == "uniform" and sample["onset"].args[1] >= campaign.stop_time:
        raise CampaignError(f"sample.onset: the range reaches past stop_time {campaign.stop_time:g} s")
    return campaign


def _lowest(sample, key):
    """The lowest value ``sample[key]`` draws (DEFAULTS when not sampled): the worst case of a scale."""
    support = sample[key].support() if key in sample else None
    return float(support[0]) if support else DEFAULTS[key]


def check_sample_bounds(campaign, aircraft):
    """CampaignError naming ``sample.<key>`` when a distribution reaches past what the models support."""
    from harness.bounds import BoundError, aircraft_scales, check_bound, max_thrust
    scales = dict(aircraft_scales(aircraft), stop_time=campaign.stop_time, step_size=campaign.step_size)
    scales["trim.speed"] = _lowest(campaign.sample, "speed")
    checks = [(SAMPLED_BOUNDS[k], d, f"sample.{k}", {}) for k, d in campaign.sample.items() if k in SAMPLED_BOUNDS]
    for kind, d in campaign.magnitude.items():
        for ch, dist in (d.items() if isinstance(d, dict) else [(None, d)]):
            channels = [ch] if ch else [c for c in (campaign.sample["fault_channel"].values()
                                                    if "fault_channel" in campaign.sample else []) if c != "none"]
            where = f"sample.magnitude.{kind}" + (f".{ch}" if ch else "")
            for c in channels:
                if kind == "loss_of_effectiveness":
                    checks.append(("fault.magnitude.loss_of_effectiveness", dist, where, {}))
                elif c == "thrust":
                    corners = [max_thrust(aircraft, v, h) for v in (_lowest(campaign.sample, "speed"),
                                                                  _highest(campaign.sample, "speed"))
                               for h in (_lowest(campaign.sample, "altitude"), _highest(campaign.sample, "altitude"))]
                    checks.append(("fault.magnitude.thrust", dist, where, {"max_thrust": min(corners)}))
                elif c in scales["surface_limit"]:
                    checks.append(("fault.magnitude.surface", dist, where,
                                   {"surface_limit": scales["surface_limit"][c]}))
    for key, dist, where, extra in checks:
        support = dist.support()
        for value in support or ():
            try:
                check_bound(key, value, where, dict(scales, **extra))
            except BoundError as err:
                what = {"normal": f"normal (mean +- {NORMAL_SUPPORT_SIGMAS:g} sd)"}.get(dist.kind, dist.kind)
                raise CampaignError(f"{where}: the {what} reaches {str(err).split(': ', 1)[1]}") from None


def _highest(sample, key):
    support = sample[key].support() if key in sample else None
    return float(support[1]) if support else DEFAULTS[key]


def threshold_grid(campaign, residual_thresholds):
    """{channel: ndarray (roc_points,)} log-spaced thresholds kept per run for the ROC.

    ``residual_thresholds``: {channel: threshold used by the runs}; the
    default range is threshold x [1e-2, 1e2].
    """
    grid = {}
    for ch, tau in residual_thresholds.items():
        lo, hi = campaign.roc_range.get(ch, (tau * 1e-2, tau * 1e2))
        grid[ch] = np.geomspace(lo, hi, campaign.roc_points)
    return grid
