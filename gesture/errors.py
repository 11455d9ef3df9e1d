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


def require_positive(name: str, value: object, optional: bool = False, zero: bool = False) -> None:
    """InputError `name=value: ...` unless `value` is a real number (not a bool) above 0 (or 0 with
    `zero`; or None with `optional`): a setting a user may mistype (`gltf.metres_per_unit=abc`)."""
    if value is None and optional:
        return
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not number or not (value >= 0 if zero else value > 0) or value != value or value == float("inf"):
        wanted = "a number of 0 or more" if zero else "a positive number"
        raise InputError(f"{name}={value}: {wanted}{' or null' if optional else ''}")
