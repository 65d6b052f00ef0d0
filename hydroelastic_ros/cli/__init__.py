"""Command-line programs."""
from __future__ import annotations

import argparse
import sys
from typing import Any, Callable

#: Longest error line a program prints (characters, the program name included).
MAX_ERROR_LINE = 200


def one_line(text: str, limit: int = MAX_ERROR_LINE) -> str:
    """
    Return ``text`` as a single line of at most ``limit`` characters.

    Line breaks and tabs become spaces; a longer text is cut and ends in an ellipsis.
    """
    flat = ' '.join(str(text)[:8 * limit].split())
    return flat if len(flat) <= limit else flat[:limit - 3] + '...'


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


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and status 2, as every input error."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse hook
        self.exit(2, one_line(f'{self.prog}: {message} (see --help)') + '\n')
