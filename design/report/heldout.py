"""Fault detection judged on held-out FMU campaigns: the campaign results the report reads, and runs.

A thresholds profile (``fmus/thresholds/calm/<aircraft>_longitudinal.json``) designed on its design campaign is
judged on campaigns that designed nothing (:data:`B747_HELD_OUT`, :data:`FASER_HELD_OUT`). The report looks
for a **current** result of each, first in its own build directory, then in the one it reuses from
(``--build-dir``); at the full size it runs a missing or stale one itself into its own build directory
(:func:`make_held_out`, the command below in a subprocess, with its progress bar), at the quick size it
does not (the claim is "not attempted" with the command that makes it; never a stale number). A result is
current when

* ``WORK/evaluation/statistics.json`` and ``campaign.json`` exist and every run of the campaign completed;
* the campaign recorded in ``campaign.json`` is the committed campaign file (the parsed TOML, key by key);
* the FMUs it ran (``WORK/fmus/build_manifest.json``) carried the committed thresholds file as their alarm
  defaults (its sha256).

What this does not see: a change of the FMUs' code since the campaign ran (rerun the command after one).

The command (``python -m harness``, the layer above ``design``: run as a subprocess, never imported)::

    python -m harness thresholds --evaluate-only PROFILE --evaluation CAMPAIGN --work build/WORK

(:func:`harness.thresholds.evaluate_file`: the campaign's seeds are checked disjoint from the design seeds
the thresholds file records). The report adds ``--artifacts OUTPUT/build/heldout/design`` (the FMU build's
design artifacts, so that nothing is written outside the report's folder) and ``--progress``.
"""
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass

from design.report.workspace import ROOT

CALM_PROFILE = os.path.join("fmus", "thresholds", "calm", "b747_longitudinal.json")
FASER_CALM_PROFILE = os.path.join("fmus", "thresholds", "calm", "faser_longitudinal.json")
#: The FMU build's design artifacts of the held-out campaigns the report runs, under its build directory.
ARTIFACTS_WORK = os.path.join("heldout", "design")


@dataclass(frozen=True)
class HeldOut:
    """One held-out campaign of a thresholds profile.

    Attributes
    ----------
    label : str, the case's name in the report
    profile : str, the thresholds file (relative to the repository)
    campaign : str, the campaign file (relative to the repository)
    work : str, the work folder of the command, relative to the build directory
    """
    label: str
    profile: str
    campaign: str
    work: str

    def command(self):
        """The command a user runs (relative paths, from the repository root)."""
        return (f"python -m harness thresholds --evaluate-only {self.profile} --evaluation {self.campaign} "
                f"--work {os.path.join('build', self.work)}")

    def argv(self, build_dir, root=ROOT, workers=2):
        """``python -m harness`` arguments that write the result under ``build_dir`` only (absolute paths)."""
        return ["thresholds", "--evaluate-only", os.path.join(root, self.profile),
                "--evaluation", os.path.join(root, self.campaign), "--work", os.path.join(build_dir, self.work),
                "--artifacts", os.path.join(build_dir, ARTIFACTS_WORK), "--workers", str(workers), "--progress"]


#: The 747's calm profile: its held-out evaluation campaign and the paper's manoeuvre.
B747_HELD_OUT = (
    HeldOut("calm profile, held-out evaluation campaign (the design campaign's manoeuvre, other seeds)",
            CALM_PROFILE, os.path.join("harness", "campaigns", "thresholds_b747_calm_evaluation.toml"),
            os.path.join("thresholds", "b747_calm")),
    HeldOut("calm profile, the paper's manoeuvre (no threshold came from it)",
            CALM_PROFILE, os.path.join("harness", "campaigns", "heldout_b747_paper_manoeuvre.toml"),
            os.path.join("heldout", "b747_calm_paper")),
)
#: FASER's calm profile: its held-out evaluation campaign and the paper's manoeuvre flown by FASER.
FASER_HELD_OUT = (
    HeldOut("calm profile, held-out evaluation campaign (the design campaign's manoeuvre, other seeds)",
            FASER_CALM_PROFILE, os.path.join("harness", "campaigns", "thresholds_faser_calm_evaluation.toml"),
            os.path.join("thresholds", "faser_calm_committed")),
    HeldOut("calm profile, the paper's manoeuvre (no threshold came from it)",
            FASER_CALM_PROFILE, os.path.join("harness", "campaigns", "heldout_faser_paper_manoeuvre.toml"),
            os.path.join("heldout", "faser_calm_paper")),
)


def _sha256(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def read_held_out(h, build_dir, root=ROOT):
    """(statistics dict, None) when the campaign result of ``h`` under ``build_dir`` is current, else
    (None, one-line reason). ``root``: where the committed campaign and thresholds files are."""
    folder = os.path.join(build_dir, h.work)
    paths = {k: os.path.join(folder, *p) for k, p in (("stats", ("evaluation", "statistics.json")),
                                                      ("meta", ("evaluation", "campaign.json")),
                                                      ("manifest", ("fmus", "build_manifest.json")))}
    missing = [p for p in paths.values() if not os.path.isfile(p)]
    if missing:
        return None, f"no campaign result ({os.path.relpath(missing[0], build_dir)} missing under {build_dir})"
    try:
        loaded = {}
        for k, p in paths.items():
            with open(p) as fh:
                loaded[k] = json.load(fh)
        with open(os.path.join(root, h.campaign), "rb") as fh:
            campaign = tomllib.load(fh)
    except (OSError, ValueError) as err:
        return None, f"cannot read the campaign result in {folder}: {err}"
    stats, meta, manifest = loaded["stats"], loaded["meta"], loaded["manifest"]
    if json.dumps(meta.get("campaign"), sort_keys=True) != json.dumps(campaign, sort_keys=True):
        return None, f"the result in {folder} was made from another version of {h.campaign}"
    shipped = [e["alarm_thresholds"]["sha256"] for e in manifest.get("fmus", {}).values()
               if isinstance(e, dict) and "alarm_thresholds" in e]
    if not shipped or any(s != _sha256(os.path.join(root, h.profile)) for s in shipped):
        return None, f"the result in {folder} was made with FMUs that do not carry {h.profile} as it is now"
    runs = campaign.get("runs")
    if stats.get("runs") != runs or stats.get("completed") != runs:
        return None, (f"the result in {folder} is incomplete: {stats.get('completed')} of {runs} runs "
                      "completed (run the command again to resume)")
    return stats, None


def find_held_out(h, build_dirs, root=ROOT):
    """(statistics, folder, None) of the first current result of ``h`` among ``build_dirs``, else
    (None, None, the first folder's reason)."""
    first = None
    for d in build_dirs:
        stats, reason = read_held_out(h, d, root)
        if stats is not None:
            return stats, os.path.join(d, h.work), None
        first = first or reason
    return None, None, first


def make_held_out(h, build_dir, log_path, progress=True, root=ROOT):
    """Run the held-out campaign ``h`` into ``build_dir/h.work`` (a subprocess, ``python -m harness``; its
    output in ``log_path``, its progress bar on stderr when ``progress`` is True, in the log too when it is
    "log"), after removing a result there that is not current and cannot be resumed. Returns (statistics or
    None, reason or None, seconds)."""
    folder = os.path.join(build_dir, h.work)
    stats, reason = read_held_out(h, build_dir, root)
    if stats is not None:
        return stats, None, 0.0
    if os.path.isdir(folder) and "incomplete" not in reason:      # another campaign or thresholds file
        shutil.rmtree(folder)
    argv = h.argv(build_dir, root)
    if progress:
        sys.stderr.write(f"\nreport: running the held-out campaign {os.path.basename(h.campaign)}"
                         + (f" (progress in {log_path})" if progress == "log" else "")
                         + f": python -m harness {' '.join(argv)}\n")
        sys.stderr.flush()
    env = dict(os.environ)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("MPLBACKEND", "Agg")
    os.makedirs(os.path.dirname(log_path), exist_ok=True)
    start = time.perf_counter()
    with open(log_path, "w") as log:
        proc = subprocess.run([sys.executable, "-m", "harness"] + argv, cwd=build_dir, env=env, stdout=log,
                              stderr=log if progress == "log" else None if progress else subprocess.PIPE, text=True)
    seconds = time.perf_counter() - start
    if progress:
        sys.stderr.write(f"\nreport: held-out campaign {os.path.basename(h.campaign)} "
                         f"{'done' if proc.returncode == 0 else 'failed'} in {seconds:.0f} s\n")
        sys.stderr.flush()
    if proc.returncode != 0 and progress == "log":
        with open(log_path) as fh:
            proc.stderr = fh.read()
    stats, reason = read_held_out(h, build_dir, root)
    if stats is None and proc.returncode != 0:
        err = (proc.stderr or "").strip().splitlines()
        reason = f"python -m harness thresholds exited {proc.returncode}" + (f": {err[-1]}" if err else "")
    return stats, reason, seconds


#: The report sizes that run a missing held-out campaign (the quick size only reads current results).
RUN_SIZES = ("full",)


def held_out_result(ws, h):
    """The held-out result of ``h`` for the report run ``ws`` (:class:`design.report.workspace.Workspace`),
    once per run: a current one in its build directory or in the reuse directory, else (at the sizes of
    :data:`RUN_SIZES`) the campaign run into its build directory, logged with the artifacts.

    Returns
    -------
    (statistics dict or None, folder read or None, reason or None)
    """
    def compute():
        stats, folder, reason = find_held_out(h, [ws.build_dir, ws.reuse_dir])
        if stats is not None or ws.size_name not in RUN_SIZES:
            if stats is None:
                reason += f"; the {ws.size_name} report size does not run the held-out campaigns (the full one does)"
            return stats, folder, reason
        os.makedirs(ws.build_dir, exist_ok=True)
        name = "heldout_" + os.path.basename(h.work)
        stats, reason, seconds = make_held_out(h, ws.build_dir, os.path.join(ws.report_dir, "logs", name + ".log"),
                                               getattr(ws, "held_out_progress", ws.progress))
        entry = {"name": name, "path": os.path.join(ws.build_dir, h.work), "seconds": seconds,
                 "action": "made" if stats is not None else "failed",
                 "command": "python -m harness " + " ".join(h.argv(ws.build_dir))}
        if reason:
            entry["error"] = reason
        ws.log.append(entry)
        return stats, (os.path.join(ws.build_dir, h.work) if stats is not None else None), reason
    return ws.memo(("held_out", h.work), compute)


def start_held_out(ws, cases):
    """At the sizes of :data:`RUN_SIZES`, make the results of the held-out campaigns ``cases`` (and their
    stuck-fault tables) in a background thread, so that they run beside the report's design commands (which
    run one after another on one core); returns the thread (join it before the checks) or None. Their progress
    bars go to their logs (``OUTPUT/logs/heldout_*.log``), one line on stderr when each starts and ends."""
    if ws.size_name not in RUN_SIZES:
        return None
    import threading

    def work():
        ws.held_out_progress = "log" if ws.progress else False
        try:
            for h in cases:
                stats, folder, _ = held_out_result(ws, h)
                if stats is not None:
                    stuck_table(ws, h, folder)
        finally:
            ws.held_out_progress = ws.progress
    thread = threading.Thread(target=work, name="held-out campaigns", daemon=True)
    thread.start()
    return thread


def wait_held_out(thread, logs_dir, stream, every_s=15.0):
    """Join the thread of :func:`start_held_out`; meanwhile, every ``every_s`` s, the last progress line of
    the newest held-out log (the campaign's progress bar) on ``stream`` (None: silent)."""
    if stream is not None and thread.is_alive():
        stream.write(f"\nreport: waiting for the held-out campaigns (logs in {logs_dir})\n")
    while thread.is_alive():
        thread.join(every_s)
        if stream is None or not thread.is_alive():
            continue
        logs = [os.path.join(logs_dir, f) for f in os.listdir(logs_dir) if f.startswith(("heldout_", "stuck_"))]
        if logs:
            newest = max(logs, key=os.path.getmtime)
            with open(newest, errors="replace") as fh:
                lines = [x.strip() for x in fh.read().replace("\r", "\n").splitlines() if x.strip()]
            if lines:
                stream.write(f"report: {os.path.basename(newest)}: {lines[-1][:150]}\n")
                stream.flush()


STUCK_SCRIPT = os.path.join("scripts", "stuck_surfaces.py")


def stuck_table(ws, h, folder):
    """The stuck-fault runs of held-out campaign ``h`` replayed on the FMUs its result in ``folder`` ran
    (``scripts/stuck_surfaces.py``, a subprocess of the harness layer): max |stuck value - command| over the
    fault window against the threshold. Made once into ``BUILD/heldout/stuck/<work>.json`` at the sizes of
    :data:`RUN_SIZES` (read at any size when there and newer than the result); None otherwise.

    Returns
    -------
    {"rows": list of dict (run, channel, onset_s, duration_s, stuck, command_range, max_offset, threshold,
    offset_over_threshold, peak_statistic_over_threshold, detected, delay_s), "figure": the plot of
    (stuck value - command) / threshold copied beside the report (or None)}, or None
    """
    def compute():
        out = os.path.join(ws.build_dir, "heldout", "stuck", os.path.basename(h.work) + ".json")
        stats_path = os.path.join(folder, "evaluation", "statistics.json")
        fresh = os.path.isfile(out) and os.path.getmtime(out) >= os.path.getmtime(stats_path)
        if not fresh and ws.size_name in RUN_SIZES:
            env = dict(os.environ)
            env["PYTHONPATH"] = ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
            env.setdefault("MPLBACKEND", "Agg")
            os.makedirs(os.path.dirname(out), exist_ok=True)
            argv = [os.path.join(ROOT, STUCK_SCRIPT), os.path.join(ROOT, h.campaign), "--fmus",
                    os.path.join(folder, "fmus"), "--json", out, "--plot", out[:-len(".json")] + ".png"]
            start = time.perf_counter()
            with open(os.path.join(ws.report_dir, "logs", f"stuck_{os.path.basename(h.work)}.log"), "w") as log:
                quiet = not ws.progress or getattr(ws, "held_out_progress", None) == "log"
                proc = subprocess.run([sys.executable] + argv, cwd=ws.build_dir, env=env, stdout=log,
                                      stderr=log if quiet else None)
            ws.log.append({"name": f"stuck_{os.path.basename(h.work)}", "path": out,
                           "action": "made" if proc.returncode == 0 else "failed",
                           "seconds": time.perf_counter() - start, "command": "python " + " ".join(argv)})
            fresh = proc.returncode == 0 and os.path.isfile(out)
        if not fresh:
            return None
        with open(out) as fh:
            rows = json.load(fh)["rows"]
        return {"rows": rows, "figure": ws.figure(out[:-len(".json")] + ".png", prefix="stuck_")}
    return ws.memo(("stuck", h.work), compute)


def summarize(stats):
    """What the detection claim is judged on, from a campaign's statistics.

    Returns
    -------
    dict: runs, flight_hours, false_alarms (count), false_alarm_upper_95 (per flight hour), fault_runs,
    detected, isolated (of all fault runs), loss_runs, loss_detected (loss-of-effectiveness faults, the
    paper's kind), and by_fault {"channel kind": [runs, detected, isolated, median delay s]}
    """
    per = stats["per_fault"]
    loss = [p for p in per if p["kind"] == "loss_of_effectiveness"]
    fa = stats["false_alarms"]
    return {"runs": stats["runs"], "flight_hours": stats["flight_hours"], "false_alarms": fa["count"],
            "false_alarm_upper_95": fa.get("upper_bound_95_per_flight_hour"),
            "fault_runs": sum(p["runs"] for p in per), "detected": sum(p["detected"] for p in per),
            "isolated": sum(p["isolated"] for p in per), "loss_runs": sum(p["runs"] for p in loss),
            "loss_detected": sum(p["detected"] for p in loss),
            "by_fault": {f"{p['channel']} {p['kind']}": [p["runs"], p["detected"], p["isolated"],
                                                         p["delay"]["median_s"]] for p in per}}


def holds(s):
    """The claim in one campaign: no false alarm, every loss of effectiveness detected, every detected fault
    isolated (and at least one loss flown)."""
    return bool(s["false_alarms"] == 0 and s["loss_runs"] > 0 and s["loss_detected"] == s["loss_runs"]
                and s["isolated"] == s["detected"])
