"""Output paths checked before any work: every ``-o``/``--output``/``--output-dir``/``--plot-dir`` of the CLIs.

:func:`output_file` and :func:`output_dir` are argparse types: a path that
cannot be written (a folder where a file is wanted, a regular file where a
folder is wanted, a path under a regular file, a folder that does not take
new files) fails at parse time, so the command exits with status 2 and one
line naming the option (``argument -o/--output: ...``) before it starts.
Nothing is created by the check; the command makes the missing folders when
it writes. Writability is probed by creating (and at once deleting) a
temporary file in the nearest existing folder, which also catches read-only
file systems and holds for a super-user, for whom permission bits say little.
"""
import argparse
import os
import tempfile


class OutputPathError(ValueError):
    """An output path that cannot be written; the message says why (one line)."""


def _nearest_existing(path):
    """(nearest existing ancestor of ``path`` (itself included), the first missing component or None)."""
    current = os.path.abspath(path)
    missing = None
    while not os.path.lexists(current):
        parent = os.path.dirname(current)
        if parent == current:
            break
        missing, current = current, parent
    return current, missing


def _probe_writable(folder, path):
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise OutputPathError(f"{path}: the folder {folder} does not take new files ({err.strerror})") from None


def check_output_path(path, kind):
    """Raise OutputPathError unless ``path`` can be written as a ``kind`` ("file" or "folder").

    Parameters
    ----------
    path : str
    kind : {"file", "folder"}

    Returns
    -------
    str, ``path`` unchanged
    """
    if not path:
        raise OutputPathError("empty path")
    existing, missing = _nearest_existing(path)
    if missing is not None:                        # something on the way is missing: its parent must be a folder
        if not os.path.isdir(existing):
            raise OutputPathError(f"{path}: lies under {existing}, which is not a folder")
        _probe_writable(existing, path)
        return path
    if kind == "file":
        if os.path.isdir(existing):
            raise OutputPathError(f"{path}: is a folder, a file is wanted here")
        if os.path.exists(existing):
            try:
                with open(existing, "r+b"):
                    pass
            except OSError as err:
                raise OutputPathError(f"{path}: cannot be overwritten ({err.strerror})") from None
        else:
            _probe_writable(os.path.dirname(existing), path)
        return path
    if not os.path.isdir(existing):
        raise OutputPathError(f"{path}: is a file, a folder is wanted here")
    _probe_writable(existing, path)
    return path


def output_file(text):
    """argparse type: a file path that can be written (see module doc)."""
    try:
        return check_output_path(text, "file")
    except OutputPathError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def output_dir(text):
    """argparse type: a folder path that can be written into (see module doc)."""
    try:
        return check_output_path(text, "folder")
    except OutputPathError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
