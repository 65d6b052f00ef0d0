"""
Cost per step of the water-exit stepper (core/exit/exit_stepper.py) against the fixed-basis path.

    .venv/bin/python bench/bench_exit.py [--family FILE] [--steps N]

On the paper body (a family of 21 fractions, ``none``, 30 coordinate modes per kind, built
into a temporary directory unless ``--family`` is given) at 1 kHz with the default run
configuration (coordinates up to 120 Hz: 6 rigid + 5 elastic), hull loads on:

* fixed basis: today's :class:`Stepper` on the shipped Case A basis, compiled block stepper
  and pure Python (``HYDROELASTIC_PURE_PYTHON`` is read at import, so only the loaded one);
* family, s held at 1 (deep) and at 0 (high above the surface): the exact end paths,
  ``advance`` in blocks of 4 (the publish stride) and ``step`` one at a time;
* family, s varying: a vertical crossing at 15 m/s (implicit midpoint in the fixed
  coordinates, fixed-point iterations counted).

Prints µs per step (median of 5 repeats) and the iterations per midpoint step.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import tempfile
import time

from hydroelastic_ros.core.dynamics.config import RunConfig
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.exit.exit_stepper import ExitStepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.family import load_family
from hydroelastic_ros.io.files.paths import default_basis_path
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
UP = (0.0, -90.0, 0.0)


def per_step(fn, n: int, repeats: int = 5) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        ts.append((time.perf_counter() - t0) / n)
    return float(np.median(ts)) * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--family', help='basis family file (default: build the paper body one)')
    ap.add_argument('--steps', type=int, default=400)
    args = ap.parse_args(argv)
    if args.family:
        fam = load_family(args.family)
    else:
        from hydroelastic_ros.cli.modes import main as modes_main
        tmp = Path(tempfile.mkdtemp(prefix='bench_exit_')) / 'family.npz'
        modes_main([str(ROOT / 'config' / 'paper_body.yaml'), '-o', str(tmp),
                    '--wetted-fractions', '0:1:21', '-q'])
        fam = load_family(tmp)
    n = args.steps
    w = np.zeros(6)
    rows = []
    st = Stepper(load_basis(default_basis_path()), RunConfig())
    s0 = st.initial_state()
    rows.append(('fixed basis (Case A), advance', per_step(lambda k: st.advance(s0, w, k), n),
                 ''))

    def run_steps(stepper, state, k):
        for _ in range(k):
            state = stepper.step(state, w)
        return state

    rows.append(('fixed basis (Case A), step', per_step(lambda k: run_steps(st, s0, k), n), ''))
    for label, z in (('family, s = 1 held (deep)', -50.0), ('family, s = 0 held (dry)', 50.0)):
        ex = ExitStepper(fam, RunConfig(initial_position=(0, 0, z), initial_rpy_deg=UP))
        e0 = ex.initial_state()
        rows.append((label + ', advance', per_step(lambda k: ex.advance(e0, w, k), n), ''))
        rows.append((label + ', step', per_step(lambda k: run_steps(ex, e0, k), n), ''))
    ex = ExitStepper(fam, RunConfig(initial_position=(0, 0, -1.0), initial_rpy_deg=UP,
                                    initial_velocity=(15.0, 0, 0, 0, 0, 0)))
    e0 = ex.initial_state()
    iters = []

    def crossing(k):
        s = e0
        for _ in range(k):
            s = ex.step(s, w)
            iters.append(ex.last_iterations)
        return s

    k_cross = 150                    # 15 m/s x 0.15 s = 2.25 m of the 3.3 m body
    us = per_step(crossing, k_cross)
    assert ex.last_path == 'midpoint'
    rows.append(('family, s varying (crossing), step', us,
                 f'{np.mean(iters):.2f} iterations/step'))
    base = rows[0][1]
    print(f'{"path":<42} {"us/step":>9} {"x fixed":>8}')
    for label, us, note in rows:
        print(f'{label:<42} {us:9.1f} {us / base:8.1f}  {note}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
