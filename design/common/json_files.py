"""Reading the design package's JSON files with one-line errors that name the file."""
import json


def read_json(path, error, label=None):
    """The parsed contents of the JSON file ``path``.

    Parameters
    ----------
    path : str
    error : type, a ValueError subclass raised when the file cannot be read or parsed
    label : str, optional, what the file is (put before the path in the message)

    Raises
    ------
    error
        One line: ``[label ]path: cannot read: <reason>`` or
        ``[label ]path: not valid JSON: <first line of the parser's message>``.
    """
    where = f"{label} {path}" if label else str(path)
    try:
        with open(path) as fh:
            return json.load(fh)
    except OSError as err:
        raise error(f"{where}: cannot read: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise error(f"{where}: not valid JSON: {str(err).splitlines()[0]}") from None
