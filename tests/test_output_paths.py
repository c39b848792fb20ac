"""Every output option of every CLI (design, fmus, harness) is checked for writability before any work:
a regular file where a folder is wanted, a path under a regular file, a folder that takes no new files
(``/proc``: refused to a super-user too) exit with status 2 and one line naming the option."""
import argparse
import os
import subprocess
import sys

import pytest

from design.common.output_paths import OutputPathError, check_output_path, output_dir, output_file

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUTPUT_OPTIONS = ("-o", "--output", "--output-dir", "--plot-dir", "--plots-dir", "--artifacts", "--build-dir")


def _parsers():
    from design.__main__ import build_parser as design_parser
    from fmus.__main__ import build_parser as fmus_parser
    from harness.__main__ import build_parser as harness_parser
    return {"design": design_parser(), "fmus": fmus_parser(), "harness": harness_parser()}


def _subcommands(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def test_every_output_option_of_every_cli_is_checked():
    unchecked, checked = [], 0
    for cli, parser in _parsers().items():
        for name, sub in _subcommands(parser):
            for action in sub._actions:
                if set(action.option_strings) & set(OUTPUT_OPTIONS):
                    if action.type not in (output_file, output_dir):
                        unchecked.append(f"{cli} {name} {'/'.join(action.option_strings)}")
                    checked += 1
    assert not unchecked, unchecked
    assert checked >= 15


@pytest.fixture()
def regular_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("x")
    return str(path)


def test_check_output_path_cases(tmp_path, regular_file):
    assert check_output_path(str(tmp_path / "new" / "deeper" / "x.json"), "file")
    assert check_output_path(str(tmp_path / "new_folder"), "folder")
    assert check_output_path(regular_file, "file")           # an existing writable file may be overwritten
    assert check_output_path(str(tmp_path), "folder")
    cases = [((os.path.join(regular_file, "x.json"), "file"), "not a folder"),
             ((os.path.join(regular_file, "sub"), "folder"), "not a folder"),
             ((regular_file, "folder"), "is a file"),
             ((str(tmp_path), "file"), "is a folder"),
             (("/proc/no_such_dir/x.json", "file"), "does not take new files"),
             (("/proc/x_folder", "folder"), "does not take new files")]
    for (path, kind), text in cases:
        with pytest.raises(OutputPathError, match=text):
            check_output_path(path, kind)


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=REPO)
    return subprocess.run([sys.executable, "-m", *args], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=120)


def _main(cli):
    import importlib
    return importlib.import_module(f"{cli}.__main__").main


CASES = [
    (("design", "qlpv", "--grid", "3x3", "-o", "{file}/x.json"), "-o/--output", "not a folder"),
    (("design", "locus", "-o", "{file}/x.json"), "-o/--output", "not a folder"),
    (("design", "hinf", "-o", "/proc/x.json"), "-o/--output", "does not take new files"),
    (("design", "fdi", "design/fdi/data/appendix_example.json", "-o", "{dir}"), "-o/--output", "is a folder"),
    (("design", "fdi-model", "-o", "{file}/m.json"), "-o/--output", "not a folder"),
    (("design", "polytopic", "-o", "{file}/p.json"), "-o/--output", "not a folder"),
    (("design", "polytopic", "-o", "{dir}/p.json", "--plots-dir", "{file}"), "--plots-dir", "is a file"),
    (("design", "stability", "-o", "s.json", "--plot-dir", "{file}"), "--plot-dir", "is a file"),
    (("design", "fdi-sim", "--output-dir", "{file}"), "--output-dir", "is a file"),
    (("design", "demo", "--output-dir", "/proc/demo"), "--output-dir", "does not take new files"),
    (("design", "report", "-o", "{file}"), "-o/--output", "is a file"),
    (("design", "report", "-o", "{dir}/r", "--build-dir", "{file}/b"), "--build-dir", "not a folder"),
    (("fmus", "build", "-o", "{file}"), "-o/--output", "is a file"),
    (("fmus", "build", "-o", "{dir}/f", "--artifacts", "{file}/d"), "--artifacts", "not a folder"),
    (("harness", "run", "harness/scenarios/nominal.toml", "-o", "{file}"), "-o/--output", "is a file"),
    (("harness", "hosts", "-o", "/proc/hosts"), "-o/--output", "does not take new files"),
]


@pytest.mark.parametrize("args, option, where", CASES)
def test_cli_refuses_an_unwritable_output_before_any_work(tmp_path, regular_file, capsys, args, option, where):
    args = [a.format(file=regular_file, dir=str(tmp_path)) for a in args]
    with pytest.raises(SystemExit) as exc:
        _main(args[0])(args[1:])
    err = capsys.readouterr()
    assert exc.value.code == 2, err.err
    lines = err.err.strip().splitlines()
    assert len(lines) == 1 and option in lines[0] and where in lines[0], err.err
    assert err.out == ""
    assert sorted(os.listdir(tmp_path)) == ["a_file"]        # nothing was made


@pytest.mark.parametrize("k", [0, 12, 14])     # one command of each CLI, as a user runs it
def test_cli_process_exits_2_with_one_line(tmp_path, regular_file, k):
    args, option, where = CASES[k]
    proc = _cli(*[a.format(file=regular_file, dir=str(tmp_path)) for a in args])
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and option in lines[0] and where in lines[0], proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["a_file"]
