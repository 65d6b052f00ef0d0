"""Session fixtures shared by the core, cli and ros tests."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

# One BLAS thread in this process and in every process it starts, before numpy is imported:
# the live-node tests compare a node process with a replay in this process bit for bit, and
# BLAS sums in another order with another thread count. ``hydroelastic_modes`` sets the same
# variable at import (so a fixture that imports it used to give the node processes one thread
# while this process, numpy already loaded, kept two: the live/replay checks then failed
# whenever no earlier test had imported it first).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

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
    from hydroelastic_ros.io.family import load_family
    return load_family(paper_family_file)
