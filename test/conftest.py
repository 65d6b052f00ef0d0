"""Session fixtures shared by the core, cli and ros tests."""
from __future__ import annotations

from pathlib import Path

import pytest

try:   # every property test draws the same examples on every run: CI never depends on a draw
    from hypothesis import settings as _hypothesis_settings
    _hypothesis_settings.register_profile('deterministic', derandomize=True, database=None)
    _hypothesis_settings.load_profile('deterministic')
except ImportError:     # pragma: no cover - hypothesis is a test dependency
    pass

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope='session')
def paper_family_file(tmp_path_factory) -> Path:
    """
    Write a basis family of the shipped paper body (``none``), 11 fractions, 10 modes per kind.

    Written once per session by the real CLI (about 3 s).
    """
    from hydroelastic_ros.cli.modes import main
    out = tmp_path_factory.mktemp('exit_family') / 'family.npz'
    assert main([str(ROOT / 'config' / 'paper_body.yaml'), '-o', str(out),
                 '--wetted-fractions', '0:1:11', '--coordinate-modes', '10', '-q']) == 0
    return out


@pytest.fixture(scope='session')
def paper_family(paper_family_file):
    """Load :func:`paper_family_file`."""
    from hydroelastic_ros.io.files.family import load_family
    return load_family(paper_family_file)
