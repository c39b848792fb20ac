"""Argument types shared by the subcommands of ``python -m design``."""
import argparse
import math


def finite_number(text):
    """argparse type: a finite float (argparse names the option in its error)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


class OneLineErrorParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr (exit status 2), naming the option.

    The full usage stays available with ``--help``.
    """

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see --help)\n")
