"""``python -m design report -o build/report``: the reproduction report (index + one page per paper).

Options: ``--build-dir`` (a build directory whose up-to-date design
artifacts are reused, default ``build``; it is only read: the artifacts the
report makes go under ``OUTPUT/build``), ``--size full|quick`` (the papers' grids, or small grids
and the short FDI scenario), ``--force`` (remake every artifact),
``--errata-markdown`` (print the errata section of docs/papers.md made
from the registry and exit), ``--quiet``.

Writes ``OUTPUT/index.html``, ``OUTPUT/<paper>.html``, ``OUTPUT/figures/*.png``,
``OUTPUT/claims.json`` (every claim: the typed-in fields and the computed
outcome), ``OUTPUT/logs/*.log`` (stdout of the commands that were run) and
``OUTPUT/build/`` (the artifacts and plots it made or reused); nothing outside
``OUTPUT``.
"""
import json
import os
import sys
import time

from design.common.output_paths import output_dir
from design.common.progress import ProgressBar
from design.report.registry import PAPERS, all_claims, run_check
from design.report.workspace import SIZES, Workspace


def make_report(output, build_dir="build", size="full", force=False, progress=True):
    """Run every check and write the report into ``output`` only; returns {paper: [(Claim, Outcome)]}.

    ``build_dir``: a build directory whose up-to-date artifacts are reused (copied into ``output/build``)."""
    start = time.perf_counter()
    claims = all_claims()
    ws = Workspace(build_dir, output, size=size, force=force, progress=progress)
    from design.report.heldout import B747_HELD_OUT, FASER_HELD_OUT, start_held_out
    held_out = start_held_out(ws, FASER_HELD_OUT + B747_HELD_OUT)    # beside the design commands (full size)
    ws.ensure(sorted({n for c in claims for n in c.needs}))
    if held_out is not None:
        from design.report.heldout import wait_held_out
        wait_held_out(held_out, os.path.join(output, "logs"), sys.stderr if progress else None)
    rows = {p: [] for p in PAPERS}
    with ProgressBar(len(claims), "report checks", stream=sys.stderr if progress else None) as bar:
        for c in claims:
            rows[c.paper].append((c, run_check(c, ws)))
            bar.update()
    from design.report.html import index_page, page_name, paper_page
    for paper, r in rows.items():
        with open(os.path.join(output, page_name(paper)), "w", encoding="utf-8") as fh:
            fh.write(paper_page(paper, r, size))
    with open(os.path.join(output, "index.html"), "w", encoding="utf-8") as fh:
        fh.write(index_page(rows, ws.log, size, time.perf_counter() - start))
    record = {"size": size, "build_dir": ws.build_dir, "reused_from": ws.reuse_dir, "artifacts": ws.log,
              "claims": [{"paper": c.paper, "key": c.key, "where": c.where, "claim": c.text,
                          "paper_value": c.paper_value, "erratum": c.erratum, "status": o.status, "value": o.value,
                          "rule": o.rule, "note": o.note, "figures": [f for f in o.figures if f],
                          "numbers": o.numbers, "details": o.details}
                         for r in rows.values() for c, o in r]}
    with open(os.path.join(output, "claims.json"), "w") as fh:
        json.dump(record, fh, indent=1, default=_json_default)
    return rows


def _json_default(obj):
    import numpy as np
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def add_report_parser(sub):
    """Register ``python -m design report``."""
    p = sub.add_parser("report", help="static HTML report of every checkable claim of the three papers")
    p.add_argument("-o", "--output", type=output_dir, default=None, help="report directory (e.g. build/report)")
    p.add_argument("--build-dir", type=output_dir, default="build",
                   help="design artifacts reused from here when up to date (only read: the report makes the "
                        "others under OUTPUT/build)")
    p.add_argument("--size", choices=tuple(SIZES), default="full",
                   help="full: the papers' grids (default, a few minutes); quick: small grids, short FDI scenario")
    p.add_argument("--force", action="store_true", help="remake every artifact")
    p.add_argument("--errata-markdown", action="store_true",
                   help="print the errata section of docs/papers.md generated from the claim registry and exit")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run_report_command)
    return p


def run_report_command(args):
    if args.errata_markdown:
        from design.report.errata import errata_markdown
        print(errata_markdown(all_claims()))
        return
    if not args.output:
        raise ValueError("output: -o/--output is required (the report directory)")
    if os.path.exists(args.output) and not os.path.isdir(args.output):
        raise ValueError(f"output: {args.output!r} exists and is not a directory")
    rows = make_report(args.output, args.build_dir, args.size, args.force, progress=not args.quiet)
    for paper, r in rows.items():
        counts = {}
        for _, o in r:
            counts[o.status] = counts.get(o.status, 0) + 1
        print(f"{paper}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(f"wrote {os.path.join(args.output, 'index.html')}")
