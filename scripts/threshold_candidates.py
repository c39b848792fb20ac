"""The candidate table of a committed thresholds file, as markdown: per residual and window, the threshold, the
design detection and median delay, and (tail rule) the fit of the exceedance tail.

    PYTHONPATH=. .venv/bin/python scripts/threshold_candidates.py fmus/thresholds/b747_projection.json

Reads only the file (``provenance.candidates``, written by ``python -m harness thresholds``); the chosen window of
each residual is marked with ``*``. Columns: window (s); threshold (the residual's unit: rad, N); design
detection (detected of fault runs on the residual's channel); median design delay (s); the largest fault-free
design peak at that window; for design runs with fault kinds, the detected and median design delay of each
kind (biases and losses are held to 2 s by the window choice, harness.thresholds.meets_delay); and for the
tail rule u (the 21st largest peak), beta (the exponential scale of the
excesses over u), m (alarm onsets per exceeding run) and H (fault-free hours of the residual).
"""
import argparse
import json
import sys


def table(doc):
    """Markdown lines of the candidate table of a thresholds document (dict)."""
    prov = doc["provenance"]
    rule = prov.get("threshold_rule", "max")
    head = "| residual | window (s) | threshold | design detection | median delay (s) | largest peak |"
    sep = "|---|---|---|---|---|---|"
    by_kind = any("median_delay_by_kind_s" in r for rows in prov["candidates"].values() for r in rows)
    if by_kind:         # the per-kind delays the window choice holds to 2 s (harness.thresholds.meets_delay)
        head += " bias: detected, median (s) | loss: detected, median (s) | stuck: detected, median (s) |"
        sep += "---|---|---|"
    if rule == "tail":
        head += " u | beta | m | H (h) |"
        sep += "---|---|---|---|"
    lines = [f"rule {rule}" + (f", design rate {prov['design_false_alarms_per_hour']:g} per hour (all residuals)"
                               if rule == "tail" else "") +
             f"; {prov['runs']} design runs, {prov['fault_free_hours']:.2f} fault-free hours", "", head, sep]
    for c, rows in prov["candidates"].items():
        chosen = doc["channels"][c]["window"]
        for r in rows:
            peak = max(r["fault_free_peak_by_turbulence"].values())
            med = "-" if r["median_delay_s"] is None else f"{r['median_delay_s']:.2f}"
            mark = "*" if r["window_s"] == chosen else ""
            line = (f"| {c} | {r['window_s']:g}{mark} | {r['threshold']:.4g} | {r['detected']} of {r['fault_runs']} | "
                    f"{med} | {peak:.4g} |")
            if by_kind:
                for kind in ("bias", "loss_of_effectiveness", "stuck"):
                    n = r.get("fault_runs_by_kind", {}).get(kind, 0)
                    d = r.get("median_delay_by_kind_s", {}).get(kind)
                    line += (" - |" if not n else
                             f" {r['detected_by_kind'][kind]} of {n}, {'-' if d is None else f'{d:.2f}'} |")
            if rule == "tail":
                t = r["tail"]
                line += f" {t['u']:.4g} | {t['beta']:.3g} | {t['multiplicity']:.1f} | {t['hours']:.2f} |"
            lines.append(line)
    return lines


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("thresholds", help="a thresholds file (JSON) written by python -m harness thresholds")
    args = p.parse_args(argv)
    try:
        with open(args.thresholds) as fh:
            doc = json.load(fh)
        lines = table(doc)
    except (OSError, ValueError, KeyError, TypeError) as err:
        sys.stderr.write(f"threshold_candidates: {args.thresholds}: {type(err).__name__}: {err}\n")
        return 2
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
