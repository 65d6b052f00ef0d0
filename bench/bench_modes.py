"""
Full modal pipeline for the shipped paper body, both cases, converged.

    python bench/bench_modes.py [--body config/paper_body.yaml] [--repeat 3]

Converged means the rigid added mass lies within 0.2 % of its Richardson extrapolation
from N and N/2 panels (O(1/N) panels); the pipeline computes both resolutions every time.
Prints the wall time in-process (imports done) and as a fresh process, per case and total.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hydroelastic_ros.core.modal.wet_modes import solve_modes  # noqa: E402
from hydroelastic_ros.io.files.basis import basis_from_result, save_basis  # noqa: E402
from hydroelastic_ros.io.files.body import load_body  # noqa: E402
from hydroelastic_ros.io.files.build import beam_model, fluid_problem  # noqa: E402

CASES = {'A (submerged)': (1.0, 'none'), 'B (half, none)': (0.5, 'none')}


def one(body, tmp: Path):
    t = time.perf_counter()
    res = solve_modes(beam_model(body), fluid_problem(body), n_panels=body.panels)
    save_basis(tmp, basis_from_result(res, body=body))
    return time.perf_counter() - t, res


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--body', default=str(ROOT / 'config' / 'paper_body.yaml'))
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    base = load_body(args.body)
    tmp = Path(os.environ.get('TMPDIR', '/tmp')) / f'bench_modes_{os.getpid()}.npz'
    total = 0.0
    print(f'modal pipeline, {base.panels} panels (+{base.panels // 2} for Richardson), '
          f'{base.elements} elements, {base.structure.model}')
    for name, (frac, fs) in CASES.items():
        body = base.with_immersion(wetted_fraction=frac, free_surface=fs)
        times, res = [], None
        for _ in range(args.repeat):
            dt, res = one(body, tmp)
            times.append(dt)
        best = min(times)
        total += best
        conv = res.added_mass_convergence
        verdict = 'converged' if conv <= 2e-3 else 'NOT converged'
        print(f'  case {name:<16} {best:6.3f} s (min of {args.repeat}); added mass within '
              f'{100 * conv:.3f} % of Richardson  -> {verdict}')
    print(f'  both cases in-process: {total:.3f} s   (goal <= 2 s)')
    t = time.perf_counter()
    for frac, fs in CASES.values():
        subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.modes', args.body, '-o',
                        str(tmp), '--force', '-q', '--wetted-fraction', str(frac),
                        '--free-surface', fs], check=True)
    print(f'  both cases as two fresh hydroelastic_modes processes: '
          f'{time.perf_counter() - t:.3f} s')
    tmp.unlink(missing_ok=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
