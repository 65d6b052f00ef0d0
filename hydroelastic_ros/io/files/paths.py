"""Where shipped files live, found from the package itself (no AMENT_PREFIX_PATH needed)."""
from __future__ import annotations

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent.parent.parent / 'data'
CASE_A = 'paper_case_a.npz'
CASE_B = 'paper_case_b.npz'
DEMO_VEHICLE = 'demo_vehicle.npz'


def default_basis_path() -> Path:
    """Return the node's default basis: the demo vehicle (paper hull, ballast, fins)."""
    return DATA_DIR / DEMO_VEHICLE


def shipped(name: str) -> Path:
    return DATA_DIR / name
