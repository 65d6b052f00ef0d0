"""Command-line programs."""
from __future__ import annotations

import sys


def run_program(prog: str, fn, args) -> int:
    """Run ``fn(args)``; a problem with the user's input prints one line and gives status 2."""
    from ..io.errors import HydroelasticError
    try:
        fn(args)
    except HydroelasticError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0
