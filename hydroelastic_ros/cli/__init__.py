"""Command-line programs."""
from __future__ import annotations

import sys
from typing import Any, Callable

from ..io.command_line import one_line


def run_program(prog: str, fn: Callable[[Any], Any], args: Any) -> int:
    """
    Run ``fn(args)``; a problem with the user's input prints one line and gives status 2.

    The line is ``prog: message``, cut to :data:`MAX_ERROR_LINE` characters.

    Returns
    -------
    int
        0 on success, 2 on a :class:`~..io.errors.HydroelasticError`, 130 on Ctrl-C.

    """
    from ..io.errors import HydroelasticError
    try:
        fn(args)
    except HydroelasticError as exc:
        print(one_line(f'{prog}: {exc}'), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0
