"""Errors that describe bad input (a file, a folder, a setting), as opposed to bugs.

Command-line entry points print these as one line and exit with status 2 (`debug=true` shows the
traceback); any other exception keeps its traceback. Checks of user input (a file, a setting, data
content) raise `InputError`, a `ValueError` subclass, so callers that catch `ValueError` still catch
it; checks of the contracts between the project's own functions raise plain `ValueError`.
"""


class InputError(ValueError):
    """Bad or missing input; the message names the file or setting and the fix."""


class DataNotFoundError(InputError):
    """A dataset folder that does not exist."""
