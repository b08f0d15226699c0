"""Exceptions that carry an actionable, one-line message for the user.

``PincodeError`` is what the CLI turns into ``error: <message>``, with exit status 1 for a
``DataError`` and 2 for the others (usage: ``ConfigError``, a bad option); anything else is a bug
and keeps its traceback.
"""


class PincodeError(Exception):
    """A user-facing error: bad option, bad input file, missing data. The message names the culprit."""


class ConfigError(PincodeError):
    """A configuration value or profile is invalid; the message names the field and the allowed range."""


class DataError(PincodeError):
    """Input data violates a contract (a file, row or field is named). Never retried."""
