"""Detection and isolation metrics from a logged run.

Inputs are the time vector, the injected faults (channel, start, stop) and,
per monitored channel, the alarm flag series of its residual (``alarm.<ch>``
of the FDI filter bank FMU, 0/1).

Definitions (``grace`` g, s, from the scenario's ``[fdi]`` table):

* a channel is *excused* at time t when a fault acts on it
  (start <= t < stop) or ended less than g ago (the residual decays after the
  fault is removed);
* fault ``f`` on channel c is **detected** when ``alarm.c`` is on at some
  logged t with start <= t < stop + g; ``detection_time_s`` is the first
  such t and ``detection_delay_s`` = detection_time_s - start;
* it is **isolated** when it is detected and, over start <= t < stop + g,
  no alarm of a channel that is not excused is on;
* a **false alarm** is an alarm onset (a rising edge, or an alarm already on
  at the first point) of ``alarm.c`` at a time when c is not excused.
"""
import numpy as np


def excused_mask(time, faults, channel, grace):
    """Boolean (n,) mask of the times where ``channel`` is faulted or within ``grace`` after a fault."""
    mask = np.zeros(time.shape, dtype=bool)
    for f in faults:
        if f.channel == channel:
            mask |= (time >= f.start) & (time < f.stop + grace)
    return mask


def detection_metrics(time, faults, alarms, grace):
    """Per-fault detection/isolation and the false alarms.

    Parameters
    ----------
    time : ndarray (n,), s
    faults : list of FaultSpec (channel, kind, start, stop)
    alarms : dict, channel -> ndarray (n,) of 0/1 (the alarm flags)
    grace : float, s

    Returns
    -------
    faults : list of dict (channel, kind, start_s, stop_s, detected, detection_time_s,
        detection_delay_s, isolated, monitored)
    false_alarms : list of dict (residual, time_s)
    """
    time = np.asarray(time, dtype=float)
    on = {ch: np.asarray(a) > 0.5 for ch, a in alarms.items()}
    excused = {ch: excused_mask(time, faults, ch, grace) for ch in on}
    results = []
    for f in faults:
        entry = {"channel": f.channel, "kind": f.kind, "start_s": f.start,
                 "stop_s": None if not np.isfinite(f.stop) else f.stop, "magnitude": f.magnitude,
                 "monitored": f.channel in on, "detected": False, "detection_time_s": None,
                 "detection_delay_s": None, "isolated": False}
        window = (time >= f.start) & (time < f.stop + grace)
        if f.channel in on:
            hits = np.flatnonzero(window & on[f.channel])
            if hits.size:
                t_det = float(time[hits[0]])
                entry.update(detected=True, detection_time_s=t_det, detection_delay_s=t_det - f.start)
                wrong = [ch for ch in on if np.any(window & on[ch] & ~excused[ch])]
                entry["isolated"] = not wrong
                if wrong:
                    entry["wrong_alarms"] = wrong
        results.append(entry)
    false_alarms = []
    for ch, a in on.items():
        onset = a & ~np.concatenate(([False], a[:-1]))
        for i in np.flatnonzero(onset & ~excused[ch]):
            false_alarms.append({"residual": f"residual.{ch}", "time_s": float(time[i])})
    false_alarms.sort(key=lambda e: (e["time_s"], e["residual"]))
    return results, false_alarms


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
