"""The reproduction report (design.report): one quick report built for real, its pages, the errata of docs/papers.md.

The report is made once (``--size quick``: small grids, the short FDI
scenario; every design command really runs, into the report's own build
directory, except the three FASER artifacts the FMU build designs the same
way, which it reuses from a copy of the tests' shared design artifacts).
The checks here do not trust the report: links are resolved on disk, the
errata section of docs/papers.md is compared with the registry and with the statuses
computed in this run, and an artifact edited on purpose must change the status
its claim gets.
"""
import copy
import json
import os
import re
import subprocess
import sys
import time

import pytest

from design.report.errata import ERRATA_DOC, errata_markdown, readme_errata_block
from design.report.registry import PAPERS, STATUSES, all_claims, run_check
from design.report.workspace import ARTIFACTS, ROOT, Workspace


#: Artifacts the report and ``fmus build`` make with the same command (FASER): reused from the shared ones.
SHARED = ("fdi_model", "fdi_filters", "hinf")


def _snapshot(folder):
    """{relative path: (size, mtime)} of every file under ``folder``."""
    out = {}
    for dirpath, _, names in os.walk(folder):
        for n in names:
            st = os.stat(os.path.join(dirpath, n))
            out[os.path.relpath(os.path.join(dirpath, n), folder)] = (st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    import shutil
    from design.report.cli import make_report
    from fmu_test_support import design_artifacts
    shared = design_artifacts("faser")
    base = tmp_path_factory.mktemp("report")
    out, build = str(base / "report"), str(base / "build")
    os.makedirs(os.path.join(build, "design"))
    for name in SHARED:             # made from these very sources (the cache is keyed by their digest): newer
        dst = os.path.join(build, ARTIFACTS[name].path)    # than them even when a checkout touched their times
        shutil.copyfile(os.path.join(shared, os.path.basename(ARTIFACTS[name].path)), dst)
        os.utime(dst)
    before = _snapshot(build)
    rows = make_report(out, build, size="quick", progress=False)
    with open(os.path.join(out, "claims.json")) as fh:
        record = json.load(fh)
    return {"out": out, "build": build, "rows": rows, "record": record, "before": before,
            "after": _snapshot(build)}


def test_the_report_writes_only_into_its_folder(report):
    """The build directory it reuses from is only read; what it reused or made is under -o."""
    assert report["after"] == report["before"]
    out = os.path.realpath(report["out"])
    for entry in report["record"]["artifacts"]:
        assert os.path.realpath(entry["path"]).startswith(out + os.sep), entry
    actions = {e["name"]: e["action"] for e in report["record"]["artifacts"]}
    assert all(actions[n] == "reused" for n in SHARED), actions
    assert actions["locus"] == "made" and actions["qlpv"] == "made", actions


def test_every_registered_claim_is_reported_with_a_status(report):
    keys = [c["key"] for c in report["record"]["claims"]]
    assert keys == [c.key for p in PAPERS for c in all_claims() if c.paper == p]
    assert len(set(keys)) == len(keys)
    for c in report["record"]["claims"]:
        assert c["status"] in STATUSES, c["key"]
        assert c["rule"] and c["value"], c["key"]
    # every paper page lists each of its claims by key
    for paper, rows in report["rows"].items():
        with open(os.path.join(report["out"], f"{paper}.html"), encoding="utf-8") as fh:
            page = fh.read()
        for claim, _ in rows:
            assert f'id="{claim.key}"' in page


def test_pages_open_without_a_server(report):
    """Every href/src is relative and exists beside the pages; the figures are real PNGs."""
    pages = ["index.html", "shin.html", "fujimori.html", "szaszi.html"]
    n_images = 0
    for name in pages:
        with open(os.path.join(report["out"], name), encoding="utf-8") as fh:
            text = fh.read()
        for link in re.findall(r'(?:href|src)="([^"]+)"', text):
            assert not re.match(r"^[a-z]+:|^/", link), f"{name}: absolute link {link}"
            path = os.path.join(report["out"], link)
            assert os.path.exists(path), f"{name}: {link} is missing"
            if link.endswith(".png"):
                n_images += 1
                with open(path, "rb") as fh:
                    assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert n_images >= 20
    # the new error-against-time plots of Shin's Figs. 5-6
    for name in ("shin_error_thrust_doublet.png", "shin_error_elevator_up_down.png"):
        assert os.path.exists(os.path.join(report["out"], "figures", name))


def test_readme_errata_section_is_the_registry_and_every_listed_erratum_is_refuted(report):
    with open(ERRATA_DOC, encoding="utf-8") as fh:
        block = readme_errata_block(fh.read())
    assert block is not None, f"{ERRATA_DOC} has no generated errata section"
    assert block == errata_markdown(all_claims()), \
        f"the errata of {ERRATA_DOC} differ from the registry: paste `python -m design report --errata-markdown`"
    status = {c["key"]: c["status"] for c in report["record"]["claims"]}
    for c in all_claims():
        if c.erratum:
            assert status[c.key] == "refuted", f"{c.key} is listed in docs/papers.md as an erratum but is {status[c.key]}"


def test_issue_findings_are_computed(report):
    """The four findings of issue 17, from this run's numbers (quick grids)."""
    rec = {c["key"]: c for c in report["record"]["claims"]}
    ly = rec["shin.lemma1"]["numbers"]["shin"]
    assert rec["shin.lemma1"]["status"] == "refuted" and not ly["feasible"] and ly["max_eig_lyapunov"] > 0
    assert any(not p["feasible"] for p in rec["shin.lemma1"]["numbers"]["adjacent_pairs"])
    # GS-ss is robust on the whole grid in every case, so 'only near the four vertices' fails everywhere
    assert rec["fujimori.fig5"]["status"] == "refuted"
    assert all(f == 1.0 for f in rec["fujimori.fig5"]["numbers"]["fractions"].values())
    est = rec["szaszi.exact"]["numbers"]["lpv"]
    assert abs(est["elevator"]["relative_error"]) > 0.05 and abs(est["thrust"]["relative_error"]) < 0.05
    tracking = rec["shin.single-tracking"]["numbers"]
    assert all(v["single-reference"] < v["shin"] for v in tracking.values())


@pytest.mark.parametrize("key, profile, campaigns", [
    ("szaszi.detection-b747", "b747", (("thresholds_b747_calm_evaluation.toml", "thresholds/b747_calm"),
                                       ("heldout_b747_paper_manoeuvre.toml", "heldout/b747_calm_paper"))),
    ("szaszi.detection", "faser", (("thresholds_faser_calm_evaluation.toml", "thresholds/faser_calm_committed"),
                                   ("heldout_faser_paper_manoeuvre.toml", "heldout/faser_calm_paper")))])
def test_a_detection_row_without_its_campaigns_is_not_attempted_with_the_commands(report, key, profile, campaigns):
    """The quick report's build directories hold no held-out campaign and the quick size does not run them:
    no stale number, the commands that make them, the reason naming the size."""
    rec = {c["key"]: c for c in report["record"]["claims"]}[key]
    assert rec["status"] == "not attempted" and rec["value"] == "-"
    missing = rec["numbers"]["missing"]
    assert [m["command"] for m in missing] == [
        f"python -m harness thresholds --evaluate-only fmus/thresholds/calm/{profile}_longitudinal.json --evaluation "
        f"harness/campaigns/{c} --work build/{w}" for c, w in campaigns]
    assert all("quick report size does not run" in m["reason"] for m in missing)
    assert all(os.path.isfile(os.path.join(ROOT, m["command"].split()[i])) for m in missing
               for i in (5, 7))          # the thresholds file and the campaign file it names exist
    assert not os.path.exists(os.path.join(report["out"], "build", "heldout"))     # nothing run


def test_a_status_follows_the_artifact_not_the_text(report):
    """Edit the FDI summary in memory: an exact elevator estimate turns 'different setup' into 'reproduced'."""
    claim = next(c for c in all_claims() if c.key == "szaszi.exact")
    ws = Workspace(report["build"], report["out"], size="quick", progress=False)
    ws.ensure(claim.needs)
    assert run_check(claim, ws).status == "different setup"
    edited = copy.deepcopy(ws.artifact("fdi_sim"))
    for run in edited["runs"]:
        for est in run.get("estimation", {}).values():
            est["relative_error"] = 0.0
    ws._loaded["fdi_sim"] = edited
    assert run_check(claim, ws).status == "reproduced"


def test_up_to_date_artifacts_are_reused_and_stale_ones_remade(report):
    ws = Workspace(report["build"], report["out"], size="quick", progress=False)
    ws.ensure(sorted(ARTIFACTS))
    assert {e["action"] for e in ws.log if "quick" in ARTIFACTS[e["name"]].sizes} == {"reused"}
    assert {e["action"] for e in ws.log if "quick" not in ARTIFACTS[e["name"]].sizes} <= {"skipped"}
    # made before the sources: stale; an up-to-date one in the reuse directory is copied, else it is remade
    os.utime(ws.path("hinf"), (0, 0))
    ws = Workspace(report["build"], report["out"], size="quick", progress=False)
    ws.ensure(["hinf"])
    assert [e["action"] for e in ws.log] == ["reused"]
    assert os.path.getmtime(ws.path("hinf")) == os.path.getmtime(ws.path("hinf", report["build"]))
    os.utime(ws.path("hinf"), (0, 0))
    ws = Workspace(str(report["build"]) + "_empty", report["out"], size="quick", progress=False)
    ws.ensure(["hinf"])
    assert [e["action"] for e in ws.log] == ["made"]
    assert os.path.getmtime(ws.path("hinf")) > time.time() - 600
    # the quick artifacts do not pass for full ones: a full report would remake them
    full = Workspace(report["build"], report["out"], size="full", progress=False)
    assert not full._is_fresh(ARTIFACTS["qlpv"])[0]


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-m", "design", "report", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True)


def test_cli_errata_markdown_and_bad_options():
    p = _cli("--errata-markdown")
    assert p.returncode == 0 and p.stdout.strip() == errata_markdown(all_claims())
    p = _cli()
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "output" in p.stderr
    p = _cli("-o", "x", "--size", "huge")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "size" in p.stderr
