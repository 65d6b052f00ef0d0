"""
Typed errors for everything a user can hand us.

Every error carries a one-line message naming the quantity, the value and what was
expected; command-line programs print ``str(err)`` and exit with status 2.
"""
from __future__ import annotations


class HydroelasticError(Exception):
    """Base class: a problem with user input, reported as one line."""


class BodyError(HydroelasticError, ValueError):
    """Invalid body description (YAML)."""


class BasisError(HydroelasticError, ValueError):
    """Missing, corrupt or inconsistent basis file."""


class ParameterError(HydroelasticError, ValueError):
    """Invalid or out-of-range parameter."""


class RecordingError(HydroelasticError, ValueError):
    """Missing, truncated or malformed MCAP recording, or a refused overwrite."""
