"""Where shipped files live, found from the package itself (no AMENT_PREFIX_PATH needed)."""
from __future__ import annotations

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent.parent / 'data'
CASE_A = 'paper_case_a.npz'
CASE_B = 'paper_case_b.npz'


def default_basis_path() -> Path:
    """Return the shipped Case A basis of the paper body (fully submerged)."""
    return DATA_DIR / CASE_A


def shipped(name: str) -> Path:
    return DATA_DIR / name
