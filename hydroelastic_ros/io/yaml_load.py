"""``yaml.safe_load`` with YAML 1.2 floats.

PyYAML follows YAML 1.1, where ``9.8e9`` (no dot, no exponent sign) is a *string*; users
write it as a number. This safe loader adds the YAML 1.2 float pattern and nothing else.
"""
from __future__ import annotations

import re
from pathlib import Path

import yaml


class SafeLoader12(yaml.SafeLoader):
    """SafeLoader that also resolves YAML 1.2 floats such as ``1e3`` and ``9.8e9``."""


SafeLoader12.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                 |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                 |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                 |[-+]?\.(?:inf|Inf|INF)
                 |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


def safe_load(text: str):
    """Parse YAML text safely (no arbitrary objects), with YAML 1.2 floats."""
    return yaml.load(text, Loader=SafeLoader12)  # noqa: S506 - SafeLoader subclass


def read_text(path: str | Path, what: str, error: type[Exception]) -> str:
    """The UTF-8 text of a user's file, or ``error`` with one line naming it."""
    p = Path(path)
    try:
        return p.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise error(f'{p}: no such {what} file') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f'{p}: cannot read {what} file: {exc}') from None
