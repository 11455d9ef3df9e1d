"""Errors that describe bad input (a file, a folder, a setting), as opposed to bugs.

Command-line entry points print these as one line and exit with status 2; `debug=true` shows
the traceback. Library code raises `ValueError` subclasses, so callers can catch them either way.
"""


class InputError(ValueError):
    """Bad or missing input; the message names the file or setting and the fix."""


class DataNotFoundError(InputError):
    """A dataset folder that does not exist."""
