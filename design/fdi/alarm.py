"""The alarm decision of the FDI filter banks: an exponentially windowed RMS test on each residual.

Per residual r (one per fault channel or group of the bank), at each communication point t_k::

    s_k = s_{k-1} + a_k (r_k^2 - s_{k-1}),     a_k = 1 - exp(-h_k / T)   (s_{-1} = 0, a_0 = 0; T = 0: a_k = 1)
    rms_k = sqrt(s_k)
    alarm_k = rms_k > tau

with h_k the step that led to t_k, T the window (s, the time constant of the exponential weighting,
``window.<ch>``) and tau the threshold (unit of the residual, ``threshold.<ch>``). s_k is the exact
exponentially weighted mean of r^2 over the past (r held over each step, the residual taken as 0 before
the start: the window starts empty, so a noisy first sample cannot raise an alarm by itself): it is the
mean square of the residual over about the last T seconds. ``first_time`` is the time of the
first communication point with the alarm on (-1: none yet), the latched record of the alarm.

Why a windowed RMS, and not a CUSUM or GLR test:

* the faults the banks see (loss of effectiveness, bias, stuck surface) move a residual for as long as
  they act; the RMS over a window integrates that, while white sensor noise averages down by about
  sqrt(h / (2 T)) (h the step): the window buys sensitivity to small sustained faults at the cost of a
  delay of the order of T;
* after a fault ends the statistic forgets it with the time constant T (an alarm switches off by
  itself); a CUSUM's statistic keeps growing while the fault acts and needs a reset rule, and its
  drift parameter is tied to one fault size; a GLR test searches over onset times (a window of past
  samples per step);
* with T = 0 it is exactly the instantaneous test |r| > tau, so every threshold measured for that test
  (the scenario files') keeps its meaning;
* one state per residual, the same arithmetic in Python and C (exp, sqrt: the same bits).

The test reads the residuals as produced by the bank: it scales them (tau per channel, chosen by
``python -m harness thresholds`` from the residuals' distribution) but does not whiten their spectrum;
turbulence-induced residuals are coloured and average down less than white noise does.

This module is the Python implementation (the pythonfmu banks and the threshold design use it);
``fmus/native/c/alarm.c`` is its C twin, operation for operation.
"""
import math

#: The longest window (s) an FMU accepts (longer makes no sense for a flight: hours of memory).
MAX_WINDOW_S = 3600.0
NO_ALARM_TIME = -1.0


class AlarmParameterError(ValueError):
    """A bad threshold or window; the message names the parameter."""


def check_parameters(names, thresholds, windows):
    """Raise AlarmParameterError naming ``threshold.<name>`` or ``window.<name>`` unless every threshold is
    finite and > 0 and every window finite in [0, MAX_WINDOW_S]."""
    for name, tau in zip(names, thresholds):
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not (math.isfinite(tau) and tau > 0.0):
            raise AlarmParameterError(f"threshold.{name}: must be positive and finite, got {tau!r}")
    for name, T in zip(names, windows):
        if isinstance(T, bool) or not isinstance(T, (int, float)) or not (math.isfinite(T) and 0.0 <= T <= MAX_WINDOW_S):
            raise AlarmParameterError(f"window.{name}: must be a finite number in [0, {MAX_WINDOW_S:g}] s, got {T!r}")


class WindowedRmsTest:
    """The alarm test of one bank: one windowed RMS per residual.

    Parameters
    ----------
    names : sequence of str, the residuals (``elevator``, ``thrust``, ``right_aileron+left_aileron``, ...)
    thresholds : sequence of float, tau per residual (its unit), > 0
    windows : sequence of float, s, T per residual, >= 0

    The lists ``thresholds`` and ``windows`` are used as given (an FMU's parameter setters write into them).
    """

    def __init__(self, names, thresholds, windows):
        self.names = list(names)
        self.thresholds = thresholds
        self.windows = windows
        self.reset(0.0)

    def reset(self, start_time):
        """No sample seen, clock at ``start_time`` (s)."""
        n = len(self.names)
        self.mean_square = [0.0] * n
        self.weight = [1.0 if T == 0.0 else 0.0 for T in self.windows]    # a of the next sample (the first: 0)
        self.first_time = [NO_ALARM_TIME] * n
        self.time = float(start_time)

    def statistics(self, residuals):
        """(mean squares, list of n) at the current point with the residuals ``residuals`` (read only)."""
        return [s + a * (r * r - s) for s, a, r in zip(self.mean_square, self.weight, residuals)]

    def outputs(self, residuals):
        """[alarm flags (bool)..., rms..., first alarm times (s, -1 none)...] at the current point (3 n values)."""
        rms = [math.sqrt(s) for s in self.statistics(residuals)]
        alarms = [x > tau for x, tau in zip(rms, self.thresholds)]
        first = [t if t >= 0.0 else (self.time if on else NO_ALARM_TIME) for t, on in zip(self.first_time, alarms)]
        return alarms + rms + first

    def advance(self, residuals, current_time, step_size):
        """The host leaves the current point (its residuals ``residuals``, at ``current_time`` s) with a step
        of ``step_size`` s: the clock moves to current_time + step_size."""
        self.time = current_time
        stats = self.statistics(residuals)
        for k, s in enumerate(stats):
            if self.first_time[k] < 0.0 and math.sqrt(s) > self.thresholds[k]:
                self.first_time[k] = self.time
        self.mean_square = stats
        self.weight = [1.0 if T == 0.0 else -math.expm1(-step_size / T) for T in self.windows]
        self.time = current_time + step_size


def rms_series(residual, step_size, window):
    """The test's rms at every point of a residual sampled at a constant step: ndarray (n,).

    ``residual`` : array_like (n,); ``step_size`` : s; ``window`` : s. The same recursion as
    :class:`WindowedRmsTest` (the threshold design runs it on logged residuals; the FMUs give the same).
    """
    import numpy as np
    from scipy.signal import lfilter
    r2 = np.square(np.asarray(residual, dtype=float))
    if window == 0.0 or r2.size == 0:
        return np.sqrt(r2)
    a = -math.expm1(-step_size / window)
    # s_0 = 0, s_k = (1 - a) s_{k-1} + a r_k^2
    s = lfilter([a], [1.0, -(1.0 - a)], r2[1:])
    return np.sqrt(np.concatenate(([0.0], s)))


# ---------------------------------------------------------------------- thresholds files
THRESHOLDS_FORMAT = "fdi-alarm-thresholds"
#: The banks a thresholds file can be for: the observer bank of the longitudinal channels (FdiFilterBankFmu), the
#: full seven-channel projection bank (FdiFullBankFmu) and the longitudinal projection bank with air data
#: (FdiLonBankFmu, ``[fdi] bank = "projection"``).
BANKS = ("longitudinal", "full", "projection")


class ThresholdsFileError(ValueError):
    """A thresholds file that cannot be used; one line naming the file and the key."""


def check_thresholds(doc, where, aircraft=None, bank=None, channels=None):
    """Check a thresholds document (the dict of a thresholds file) -> it.

    Parameters
    ----------
    doc : dict, ``{"format": "fdi-alarm-thresholds", "version": 1, "aircraft", "bank", "channels":
        {residual: {"threshold": tau, "window": T}}, "provenance": {...}}``
    where : str, the file's name (for messages)
    aircraft, bank : str or None, what it must have been built for
    channels : sequence of str or None, the residuals the bank has (each must be there, none other)

    Raises ThresholdsFileError naming the file and the key: a wrong format, another aircraft or bank, a
    missing or unknown channel, a threshold that is not a finite number > 0 (NaN, negative), a window
    outside [0, MAX_WINDOW_S] s.
    """
    if not isinstance(doc, dict) or doc.get("format") != THRESHOLDS_FORMAT:
        raise ThresholdsFileError(f"{where}: format: not a thresholds file (want format {THRESHOLDS_FORMAT!r})")
    if doc.get("version") != 1:
        raise ThresholdsFileError(f"{where}: version: {doc.get('version')!r} is not 1")
    if not isinstance(doc.get("aircraft"), str):
        raise ThresholdsFileError(f"{where}: aircraft: missing")
    if aircraft is not None and doc["aircraft"] != aircraft:
        raise ThresholdsFileError(f"{where}: aircraft: built for {doc['aircraft']}, not {aircraft}")
    if doc.get("bank") not in BANKS:
        raise ThresholdsFileError(f"{where}: bank: {doc.get('bank')!r} is not one of {', '.join(BANKS)}")
    if bank is not None and doc["bank"] != bank:
        raise ThresholdsFileError(f"{where}: bank: built for the {doc['bank']} bank, not the {bank} bank")
    table = doc.get("channels")
    if not isinstance(table, dict) or not table:
        raise ThresholdsFileError(f"{where}: channels: missing")
    for name in channels or ():
        if name not in table:
            raise ThresholdsFileError(f"{where}: channels.{name}: missing")
    for name, entry in table.items():
        if channels is not None and name not in channels:
            raise ThresholdsFileError(f"{where}: channels.{name}: the {doc['bank']} bank of {doc['aircraft']} has "
                                      f"no such residual; it has {', '.join(channels)}")
        if not isinstance(entry, dict) or set(entry) - {"threshold", "window"} or "threshold" not in entry:
            raise ThresholdsFileError(f"{where}: channels.{name}: must be a table of threshold and window")
        for key, value in (("threshold", entry["threshold"]), ("window", entry.get("window", 0.0))):
            try:
                check_parameters([name], [value if key == "threshold" else 1.0], [value if key == "window" else 0.0])
            except AlarmParameterError as err:
                raise ThresholdsFileError(f"{where}: channels.{name}.{key}: {str(err).split(': ', 1)[1]}") from None
    if not isinstance(doc.get("provenance"), dict):
        raise ThresholdsFileError(f"{where}: provenance: missing (the design campaign, seeds and flight hours)")
    return doc


def load_thresholds(path, aircraft=None, bank=None, channels=None):
    """Read and check a thresholds file (JSON, NaN refused) -> dict; ThresholdsFileError naming the file."""
    import json
    import os
    where = os.path.basename(str(path))
    try:
        with open(path) as fh:
            doc = json.load(fh)          # NaN and Infinity load as floats: the checks name their key
    except OSError as err:
        raise ThresholdsFileError(f"{where}: cannot read: {err.strerror}") from None
    except ValueError as err:
        raise ThresholdsFileError(f"{where}: not valid JSON: {err}") from None
    return check_thresholds(doc, where, aircraft, bank, channels)
