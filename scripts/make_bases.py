"""
Regenerate the shipped bases of the paper body and the demo vehicle (``make basis``).

    python scripts/make_bases.py [--body config/paper_body.yaml] [--check] [-v]

The shipped files are made exactly as their provenance says: ``hydroelastic_modes`` on
``config/paper_body.yaml`` at the file's own mesh (66 elements, 320 panels), Case A fully
submerged and Case B with ``--wetted-fraction 0.5 --free-surface none`` (the paper's Case B
assumption, as in ``scripts/paper_tables.py``), and on ``config/demo_vehicle.yaml`` its
Case A.

Each case is computed into a temporary directory and compared array by array with the
shipped file. A file whose arrays all agree (to ``--rtol``, default 1e-12, relative to each
array's largest magnitude) is left untouched, so the command is idempotent and the files'
bytes and hashes stay as they are; a file that differs is replaced (atomically), unless
``--check`` is given, in which case the command only reports and exits with status 1.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import sys
import tempfile

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hydroelastic_ros.cli.modes import main as modes_main  # noqa: E402, I100
from hydroelastic_ros.io.files.basis import load_basis  # noqa: E402
from hydroelastic_ros.io.files.paths import CASE_A, CASE_B, shipped  # noqa: E402

DEMO = 'demo_vehicle.npz'
#: Shipped file -> (body file, or None for --body; the hydroelastic_modes options).
CASES = {
    CASE_A: (None, ['--wetted-fraction', '1.0', '--free-surface', 'none']),
    CASE_B: (None, ['--wetted-fraction', '0.5', '--free-surface', 'none']),
    DEMO: (ROOT / 'config' / 'demo_vehicle.yaml',
           ['--wetted-fraction', '1.0', '--free-surface', 'none']),
}


def compare(new: Path, old: Path, rtol: float) -> tuple[bool, list[str]]:
    """
    Compare two basis files array by array.

    Returns
    -------
    (bool, list of str)
        Whether all arrays agree, and one line per array (its largest relative difference).

    """
    lines, same = [], True
    with np.load(new, allow_pickle=False) as a, np.load(old, allow_pickle=False) as b:
        for key in sorted(set(a.files) ^ set(b.files)):
            lines.append(f'  {key:<26} {"added" if key in a.files else "removed"}')
            same = False
        for key in sorted(set(a.files) & set(b.files)):
            x, y = a[key], b[key]
            if x.dtype.kind in 'fiu' and y.dtype.kind in 'fiu' and x.shape == y.shape:
                scale = max(float(np.max(np.abs(y))) if y.size else 0.0, 1e-300)
                diff = float(np.max(np.abs(x - y))) / scale if x.size else 0.0
                ok = diff <= rtol
                lines.append(f'  {key:<26} max |new - shipped| / max |shipped| = {diff:.1e}')
            else:
                ok = x.shape == y.shape and bool(np.all(x == y))
                lines.append(f'  {key:<26} {"identical" if ok else "DIFFERENT"}')
            same = same and ok
    return same, lines


def merge(new: Path, old: Path, rtol: float) -> dict[str, np.ndarray]:
    """Return the arrays of ``new``, with those numeric ones that agree taken from ``old``."""
    out = {}
    with np.load(new, allow_pickle=False) as a, np.load(old, allow_pickle=False) as b:
        for key in a.files:
            x = a[key]
            y = b[key] if key in b.files else None
            if y is not None and x.dtype.kind in 'fiu' and y.dtype == x.dtype and \
                    x.shape == y.shape and x.size:
                scale = max(float(np.max(np.abs(y))), 1e-300)
                if float(np.max(np.abs(x - y))) / scale <= rtol:
                    x = y
            out[key] = x
    return out


def main(argv: list[str] | None = None) -> int:
    """Regenerate (or with --check, verify) the shipped bases; return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--body', default=str(ROOT / 'config' / 'paper_body.yaml'))
    ap.add_argument('--check', action='store_true',
                    help='only compare with the shipped files; exit 1 if any differs')
    ap.add_argument('--rtol', type=float, default=1e-12)
    ap.add_argument('-v', '--verbose', action='store_true', help='one line per array')
    args = ap.parse_args(argv)
    status = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, (body, extra) in CASES.items():
            new = Path(tmp) / name
            rc = modes_main([str(body or args.body), '-o', str(new), '-q', *extra])
            if rc:
                return rc
            target = shipped(name)
            if not target.exists():
                same, lines = False, ['  (no shipped file)']
            else:
                same, lines = compare(new, target, args.rtol)
            print(f'{name}: {"unchanged" if same else "differs"} (rtol {args.rtol:g})')
            if args.verbose or not same:
                print('\n'.join(lines))
            if same:
                continue
            if args.check:
                status = 1
                continue
            part = target.with_name(f'.{name}.part')
            if target.exists():
                merged = merge(new, target, args.rtol)
                with open(part, 'wb') as fh:
                    np.savez_compressed(fh, **merged)
                load_basis(part)
            else:
                shutil.copyfile(new, part)
            os.replace(part, target)
            print(f'{name}: wrote {target}')
    return status


if __name__ == '__main__':
    sys.exit(main())
