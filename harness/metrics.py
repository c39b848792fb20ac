"""Detection and isolation metrics from a logged run.

Inputs are the time vector, the injected faults (channel, start, stop) and,
per residual, the alarm flag series (``alarm.<name>`` of the FDI filter bank
FMU, 0/1). A residual's name is a channel, or a group of channels joined by
``+`` (``right_aileron+left_aileron``: channels the bank can only isolate
together); a channel's residual is the one whose name contains it, and a
group residual is excused while any of its channels is.

Definitions (``grace`` g, s, from the scenario's ``[fdi]`` table):

* a channel is *excused* at time t when a fault acts on it
  (start <= t < stop) or ended less than g ago (the residual decays after the
  fault is removed);
* an alarm *onset* is a rising edge of ``alarm.c`` (or an alarm already on
  at the first logged point);
* fault ``f`` on channel c is **detected** when ``alarm.c`` has an onset at
  some logged t with start <= t < stop + g; ``detection_time_s`` is the
  first such t and ``detection_delay_s`` = detection_time_s - start. Only an
  onset at or after the fault's own start counts: an alarm still on from an
  earlier fault on the same channel is not credited to a second one (two
  faults on one channel are separable only when the alarm drops between
  them);
* it is **isolated** when it is detected and, over start <= t < stop + g,
  no alarm of a channel that is not excused is on;
* a channel is *monitored* when it has an alarm (a residual of the filter
  bank); a fault on an unmonitored channel is reported with
  ``monitored = False`` and never detected;
* an alarm onset on c at a time when c is not excused is an
  **alarm during unmonitored faults** (``alarms_during_unmonitored_faults``)
  when at that time every excused channel is unmonitored and there is at
  least one (an unmonitored fault can move any residual: such an alarm is
  neither a miss nor a false alarm), and a **false alarm** otherwise.
"""
import numpy as np


GROUP_SEPARATOR = "+"


def residual_of(channel, residuals):
    """The residual name among ``residuals`` that monitors ``channel`` (itself or a group holding it), or None."""
    for name in residuals:
        if channel in name.split(GROUP_SEPARATOR):
            return name
    return None


def excused_mask(time, faults, channel, grace):
    """Boolean (n,) mask of the times where ``channel`` (or any channel of a group name) is faulted or within
    ``grace`` after a fault."""
    members = channel.split(GROUP_SEPARATOR)
    mask = np.zeros(time.shape, dtype=bool)
    for f in faults:
        if f.channel in members:
            mask |= (time >= f.start) & (time < f.stop + grace)
    return mask


def detection_metrics(time, faults, alarms, grace):
    """Per-fault detection/isolation and the false alarms.

    Parameters
    ----------
    time : ndarray (n,), s
    faults : list of FaultSpec (channel, kind, start, stop)
    alarms : dict, residual name (channel or group) -> ndarray (n,) of 0/1 (the alarm flags)
    grace : float, s

    Returns
    -------
    faults : list of dict (channel, kind, start_s, stop_s, detected, detection_time_s,
        detection_delay_s, isolated, monitored, residual: the residual that monitors the channel)
    false_alarms : list of dict (residual, time_s)
    unmonitored_alarms : list of dict (residual, time_s, faulted): alarm onsets while only
        unmonitored channels (``faulted``) were faulted or within grace
    """
    time = np.asarray(time, dtype=float)
    on = {ch: np.asarray(a) > 0.5 for ch, a in alarms.items()}
    onsets = {ch: a & ~np.concatenate(([False], a[:-1])) for ch, a in on.items()}
    excused = {ch: excused_mask(time, faults, ch, grace) for ch in on}
    unmonitored = sorted({f.channel for f in faults if residual_of(f.channel, on) is None})
    unmonitored_excused = {ch: excused_mask(time, faults, ch, grace) for ch in unmonitored}
    results = []
    for f in faults:
        own = residual_of(f.channel, on)
        entry = {"channel": f.channel, "kind": f.kind, "start_s": f.start,
                 "stop_s": None if not np.isfinite(f.stop) else f.stop, "magnitude": f.magnitude,
                 "monitored": own is not None, "residual": None if own is None else f"residual.{own}",
                 "detected": False, "detection_time_s": None, "detection_delay_s": None, "isolated": False}
        window = (time >= f.start) & (time < f.stop + grace)
        if own is not None:
            hits = np.flatnonzero(window & onsets[own])
            if hits.size:
                t_det = float(time[hits[0]])
                entry.update(detected=True, detection_time_s=t_det, detection_delay_s=t_det - f.start)
                wrong = [ch for ch in on if np.any(window & on[ch] & ~excused[ch])]
                entry["isolated"] = not wrong
                if wrong:
                    entry["wrong_alarms"] = wrong
        results.append(entry)
    false_alarms, unmonitored_alarms = [], []
    for ch in on:
        for i in np.flatnonzero(onsets[ch] & ~excused[ch]):
            entry = {"residual": f"residual.{ch}", "time_s": float(time[i])}
            monitored_faulted = any(excused[c][i] for c in on)
            faulted = [c for c in unmonitored if unmonitored_excused[c][i]]
            if faulted and not monitored_faulted:
                unmonitored_alarms.append(dict(entry, faulted=faulted))
            else:
                false_alarms.append(entry)
    false_alarms.sort(key=lambda e: (e["time_s"], e["residual"]))
    unmonitored_alarms.sort(key=lambda e: (e["time_s"], e["residual"]))
    return results, false_alarms, unmonitored_alarms


def residual_statistics(time, faults, residuals, grace, grids):
    """What a campaign keeps of one run's residuals to re-decide alarms at other thresholds.

    Parameters
    ----------
    time : ndarray (n,), s
    faults : list of FaultSpec (zero or more)
    residuals : dict, channel -> ndarray (n,), the residual ``residual.<channel>``
    grace : float, s
    grids : dict, channel -> ndarray (m,) of thresholds (increasing, > 0)

    Returns
    -------
    dict, channel -> dict with

    * ``nominal_max``: max |r| over the times the channel is not excused
      (an alarm there at threshold tau is false iff tau < nominal_max);
    * ``window_max``: max |r| over the windows [start, stop + grace) of the
      faults, outside the channel's own excused times for another channel's
      residual, over the whole window for the faulted channel's own (NaN
      without a fault);
    * ``nominal_s``: s, the time the channel is not excused;
    * ``false_alarms``: list (m,) of alarm onsets while not excused at each grid threshold
      (as :func:`detection_metrics` counts them);
    * ``first_alarm_s``: list (m,) the first time in the fault windows with |r| > tau
      (under the same exclusion as ``window_max``; NaN: none).
    """
    time = np.asarray(time, dtype=float)
    dt = float(time[1] - time[0]) if time.size > 1 else 0.0
    window = np.zeros(time.shape, dtype=bool)
    for f in faults:
        window |= (time >= f.start) & (time < f.stop + grace)
    faulted = {f.channel for f in faults}
    out = {}
    for ch, r in residuals.items():
        a = np.abs(np.asarray(r, dtype=float))
        excused = excused_mask(time, faults, ch, grace)
        nominal = ~excused
        grid = np.asarray(grids[ch], dtype=float)
        above = a[:, None] > grid[None, :]
        onset = above & ~np.vstack([np.zeros((1, grid.size), dtype=bool), above[:-1]])
        counts = (onset & nominal[:, None]).sum(axis=0)
        win = window if ch in faulted else window & nominal
        hits = above & win[:, None]
        first = np.where(hits.any(axis=0), time[np.argmax(hits, axis=0)], np.nan)
        out[ch] = {"nominal_max": float(a[nominal].max()) if nominal.any() else 0.0,
                   "window_max": float(a[win].max()) if win.any() else float("nan"),
                   "nominal_s": float(nominal.sum()) * dt,
                   "false_alarms": counts.astype(int).tolist(), "first_alarm_s": first.tolist()}
    return out
