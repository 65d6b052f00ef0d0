"""
Cost of the structural topics (issue 10): loads/<station>, sensor/<station>, body_markers, /tf.

Two figures per configuration, on the default vehicle (its basis, default parameters: four
load stations, 50 Hz loads, 20 Hz markers, 250 Hz publish):

* live: the extra work of one node publish (``StructuralTopics.encode_one``), averaged
  over the publish grid, so it includes the loads at one publish in five and the markers at
  one in 12.5; and the cost of one loads evaluation and one markers frame alone;
* replay: per output row of a replay window (1024 rows, as ``hydroelastic_replay``), and what
  that adds to a 600 s replay at 250 Hz (150,000 rows).

``--quick`` runs a few repetitions only (a sanity call, not a measurement).
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def _rows(st, n, rng):
    k = st.n_modes
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)) + rng.normal(0, 1e-3, (n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    return (np.arange(n, dtype=np.int64) * st.config.steps_per_publish,
            np.arange(n, dtype=np.int64) * 4_000_000, rng.normal(0, 1, (n, 3)), q,
            rng.normal(0, 0.5, (n, 6)), rng.normal(0, 1e-5, (n, k)),
            rng.normal(0, 1e-3, (n, k)), rng.normal(0, 100, (n, 6)))


def _best(fn, reps):
    best = float('inf')
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--quick', action='store_true')
    args = ap.parse_args(argv)
    from hydroelastic_ros.core.dynamics.config import validate
    from hydroelastic_ros.core.dynamics.stepper import Stepper
    from hydroelastic_ros.io.encoding.structural_topics import StructuralTopics
    from hydroelastic_ros.io.files.basis import load_basis
    from hydroelastic_ros.io.files.paths import default_basis_path
    reps = 3 if args.quick else 20
    rng = np.random.default_rng(0)
    st = Stepper(load_basis(default_basis_path()), validate({}))
    topics = StructuralTopics(st, world='world', body='base_link')
    o = topics.outputs
    n_live = 250                      # one second of publishes
    steps, t, p, q, nu, eta, eta_dot, w = _rows(st, n_live, rng)

    def live():
        for i in range(n_live):
            topics.encode_one(int(steps[i]), int(t[i]), p[i], q[i], nu[i], eta[i], eta_dot[i],
                              w[i])
    per_publish = _best(live, max(1, reps // 4)) / n_live
    one = slice(0, 1)
    loads = _best(lambda: o.evaluate(q[one], nu[one], eta[one], eta_dot[one], w[one]), reps * 5)
    mark = _best(lambda: o.marker_geometry(q[one], nu[one], eta[one], eta_dot[one], w[one]),
                 reps * 5)
    n = 1024
    steps, t, p, q, nu, eta, eta_dot, w = _rows(st, n, rng)
    window = _best(lambda: topics.encode(steps, t, p, q, nu, eta, eta_dot, w), reps)
    rate = st.config.publish_rate_hz
    print(f'structural topics, default vehicle ({len(o.load_names)} load stations, '
          f'{st.config.structural_rate_hz:g} Hz loads, {st.config.marker_rate_hz:g} Hz markers, '
          f'{rate:g} Hz publish)')
    print(f'  live, per publish (averaged over the grid): {per_publish * 1e6:.1f} us '
          f'= {per_publish * rate * 100:.2f} % of a core')
    print(f'  one loads+sensors evaluation: {loads * 1e6:.1f} us; one markers frame: '
          f'{mark * 1e6:.1f} us')
    print(f'  replay, per output row (window of {n}): {window / n * 1e6:.2f} us; '
          f'600 s at {rate:g} Hz: +{window / n * 600 * rate:.2f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
