"""
Compute the paper body's bases and print our Tables 1 and 2 beside the paper's.

The bases are Case A and Case B with both free-surface conditions.

    python scripts/paper_tables.py [--body config/paper_body.yaml] [--out out/paper]
                                   [--ship]    # also refresh the shipped bases

Used by ``make demo``; ``--ship`` rewrites hydroelastic_ros/data/paper_case_{a,b}.npz.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hydroelastic_ros.cli.modes import main as modes_main  # noqa: E402
from hydroelastic_ros.cli.paper import side_by_side  # noqa: E402
from hydroelastic_ros.io.files.paths import shipped  # noqa: E402

# Case B's documented free-surface assumption (see doc/paper_body.md)
CASE_B_SURFACE = 'none'


def compute(body: Path, out: Path, *, ship: bool = False, plots: bool = True) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    cases = {'A': ['--wetted-fraction', '1.0', '--free-surface', 'none'],
             'B_none': ['--wetted-fraction', '0.5', '--free-surface', 'none'],
             'B_phi_zero': ['--wetted-fraction', '0.5', '--free-surface', 'phi_zero']}
    reports = {}
    for name, extra in cases.items():
        args = [str(body), '-o', str(out / f'case_{name}.npz'), '--json',
                str(out / f'case_{name}.json'), '--force', '-q', *extra]
        if plots and name in ('A', f'B_{CASE_B_SURFACE}'):
            args += ['--plots', str(out / f'plots_{name}')]
        t = time.perf_counter()
        rc = modes_main(args)
        if rc:
            raise SystemExit(rc)
        reports[name] = json.loads((out / f'case_{name}.json').read_text())
        reports[name]['_wall_s'] = time.perf_counter() - t
    if ship:
        import shutil
        shutil.copyfile(out / 'case_A.npz', shipped('paper_case_a.npz'))
        shutil.copyfile(out / f'case_B_{CASE_B_SURFACE}.npz', shipped('paper_case_b.npz'))
    return reports


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--body', default=str(ROOT / 'config' / 'paper_body.yaml'))
    ap.add_argument('--out', default=str(ROOT / 'out' / 'paper'))
    ap.add_argument('--ship', action='store_true')
    args = ap.parse_args(argv)
    reps = compute(Path(args.body), Path(args.out), ship=args.ship)
    alt = 'B_phi_zero' if CASE_B_SURFACE == 'none' else 'B_none'
    print(side_by_side(reps['A'], reps[f'B_{CASE_B_SURFACE}'], reps[alt]))
    wall = {case: reps[case]['_wall_s'] for case in ('A', 'B_none', 'B_phi_zero')}
    print(f"\nwall time: Case A {wall['A']:.2f} s, Case B (none) "
          f"{wall['B_none']:.2f} s, Case B (phi_zero) {wall['B_phi_zero']:.2f} s"
          f' (with plots); outputs in {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
