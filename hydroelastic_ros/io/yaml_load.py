"""``yaml.safe_load`` with YAML 1.2 floats.

PyYAML follows YAML 1.1, where ``9.8e9`` (no dot, no exponent sign) is a *string*; users
write it as a number. This safe loader adds the YAML 1.2 float pattern and nothing else.
"""
from __future__ import annotations

import re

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
