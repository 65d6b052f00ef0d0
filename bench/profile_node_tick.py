"""
Where the stepping thread's CPU goes, per call, in a live node (a dev tool, not in make bench).

    .venv/bin/python bench/profile_node_tick.py [--duration 15]

Starts ``hydroelastic_node`` (defaults, gravity off, 1 kHz / 250 Hz) through a wrapper that
times, in the stepping thread's own CPU time (``time.thread_time``), the tick and the calls
inside it: the compiled step, the outputs, the CDR encoding, the structural topics, each
``Publisher.publish``. A client sends a command every 50 ms. Prints the share of a core, the
calls per second and the CPU per call of each. Run it alone: other load inflates every figure.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

WRAPPER = r"""
import json, sys, time
from hydroelastic_ros.ros import node as N
from hydroelastic_ros.core import stepper as S, fast as F, runner as R
from hydroelastic_ros.io import cdr_fast as C, structural_topics as ST
import rclpy.publisher as P
out_path = sys.argv.pop(1)
acc = {}
def wrap(cls, name, key):
    orig = getattr(cls, name)
    def timed(*a, **k):
        t0, w0 = time.thread_time(), time.perf_counter()
        try:
            return orig(*a, **k)
        finally:
            d = acc.setdefault(key, [0.0, 0, 0.0])
            d[0] += time.thread_time() - t0; d[1] += 1; d[2] += time.perf_counter() - w0
    setattr(cls, name, timed)
from hydroelastic_ros.ros import loop as L, outputs as O
for cls, name, key in ((L.PythonLoop, '_tick', 'tick'),
                       (R.Runner, 'emit_current', 'Runner.emit_current'),
                       (O.OutputSink, 'emit', 'OutputSink.emit'),
                       (L.PythonLoop, 'take_command', 'PythonLoop.take_command'),
                       (F.BlockStepper, '__call__', 'compiled step'),
                       (S.Stepper, 'outputs', 'Stepper.outputs'),
                       (C.OutputEncoder, 'encode', 'OutputEncoder.encode'),
                       (ST.StructuralTopics, 'encode_one', 'StructuralTopics.encode_one'),
                       (P.Publisher, 'publish', 'Publisher.publish')):
    wrap(cls, name, key)
orig_run = L.PythonLoop._run
def run(self):
    c0, w0 = time.thread_time(), time.monotonic()
    try:
        orig_run(self)
    finally:
        acc['stepping thread'] = [time.thread_time() - c0, 0, 0.0]
        acc['wall'] = time.monotonic() - w0
        with open(out_path, 'w') as f:
            json.dump(acc, f)
L.PythonLoop._run = run
sys.exit(N.main())
"""


def main() -> int:
    from hydroelastic_ros.ros.testing import running_node
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--duration', type=float, default=15.0)
    ap.add_argument('--native-publish', default='off',
                    help="the node's --native-publish (off: every tick in Python, profiled)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        wrapper = Path(tmp) / 'wrapper.py'
        wrapper.write_text(WRAPPER)
        result = Path(tmp) / 'acc.json'
        params = {'gravity_mps2': 0.0, 'integration_rate_hz': 1000.0,
                  'publish_rate_hz': 250.0, 'command_timeout_s': 1.0}
        with running_node(params, topics=('modal_state',),
                          command=[sys.executable, str(wrapper), str(result)],
                          node_args=['--native-publish', args.native_publish]) as node:
            node.wait_for_outputs(250, timeout=10)
            level, t_end = 0, time.monotonic() + args.duration
            while time.monotonic() < t_end:
                level ^= 1
                node.send([0.0, 0.0, 1000.0 * level, 0.0, 0.0, 0.0])
                time.sleep(0.05)
        acc = json.loads(result.read_text())
    wall = acc.pop('wall')
    print(f'{"stepping thread, CPU time of":30s} {"% of a core":>11s} {"calls/s":>8s} '
          f'{"us per call":>11s} {"wall us/call":>12s}')
    for key, (t, n, w) in sorted(acc.items(), key=lambda kv: -kv[1][0]):
        per = f'{1e6 * t / n:11.1f} {1e6 * w / n:12.1f}' if n else ''
        print(f'{key:30s} {100 * t / wall:11.2f} {n / wall:8.0f} {per}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
