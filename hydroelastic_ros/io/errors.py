"""
Typed errors for everything a user can hand us.

Every error carries a one-line message naming the quantity, the value and what was
expected; command-line programs print ``str(err)`` and exit with status 2.
"""
from __future__ import annotations


class HydroelasticError(Exception):
    r"""
    Base class: a problem with user input, reported as one line.

    Line breaks in the message (from a file's own text, e.g. a key with a newline in it) are
    shown as ``\n``, so the message stays one line however it was built.
    """

    def __init__(self, *args) -> None:
        super().__init__(*(a.replace('\r', '\\r').replace('\n', '\\n')
                           if isinstance(a, str) else a for a in args))


class BodyError(HydroelasticError, ValueError):
    """Invalid body description (YAML)."""


class BasisError(HydroelasticError, ValueError):
    """Missing, corrupt or inconsistent basis file."""


class ParameterError(HydroelasticError, ValueError):
    """Invalid or out-of-range parameter."""


class RecordingError(HydroelasticError, ValueError):
    """Missing, truncated or malformed MCAP recording, or a refused overwrite."""
