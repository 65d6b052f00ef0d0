"""One-line reports of input errors, for the command-line programs and the node."""
from __future__ import annotations

import argparse

#: Longest error line a program prints (characters, the program name included).
MAX_ERROR_LINE = 200


def one_line(text: str, limit: int = MAX_ERROR_LINE) -> str:
    """
    Return ``text`` as a single line of at most ``limit`` characters.

    Line breaks and tabs become spaces; a longer text is cut and ends in an ellipsis.
    """
    flat = ' '.join(str(text)[:8 * limit].split())
    return flat if len(flat) <= limit else flat[:limit - 3] + '...'


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and status 2, as every input error."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse hook
        self.exit(2, one_line(f'{self.prog}: {message} (see --help)') + '\n')
