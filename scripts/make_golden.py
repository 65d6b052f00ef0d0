"""
Regenerate the replay regression data in test/data.

    python scripts/make_golden.py

Writes golden_basis.npz (from golden_body.yaml), golden_input.mcap (3 s of commands: a
thrust ramp, lateral pulses, one NaN command, one beyond the force limit, one in a foreign
frame, and a gap longer than the command timeout) and golden_expected.npz (the replay
output as arrays). ``--expected-only`` keeps the basis and the input and rewrites only
golden_expected.npz (a change of the stepper), printing the largest change of each output.
Only rerun this when a change of the numbers is intended, and say why in the commit.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

HERE = Path(__file__).resolve().parent.parent / 'test' / 'data'
sys.path.insert(0, str(HERE.parent.parent))

from hydroelastic_ros.cli.modes import main as modes_main  # noqa: E402
from hydroelastic_ros.io.encoding.messages import output_arrays, wrench_message  # noqa: E402
from hydroelastic_ros.io.recording.mcap_io import McapWriter, read_messages  # noqa: E402
import numpy as np  # noqa: E402

T0 = 1_700_000_000_000_000_000


def commands():
    """(log time ns, frame, wrench) of the golden manoeuvre."""
    out = []
    for i in range(150):                      # 50 Hz for 3 s
        t = T0 + 3_000_000 + i * 20_000_000   # off the step grid on purpose
        thrust = 400.0 * min(i / 50.0, 1.0)
        lateral = 150.0 if 40 <= i < 45 or 90 <= i < 93 else 0.0
        w = [thrust, 0.0, lateral, 0.0, 0.0, 20.0 * (i % 7 == 0)]
        frame = 'base_link'
        if i == 60:
            w[2] = float('nan')
        if i == 70:
            w[0] = 5.0e6                       # clamped to max_force_n
        if i == 80:
            frame = 'map'                      # rejected
        if 110 <= i < 140:
            continue                          # 0.6 s gap: timeout (0.5 s) → zero wrench
        out.append((t, frame, w))
    return out


def write_input(path: Path) -> None:
    with McapWriter(path, overwrite=True) as w:
        w.add_topic('/cmd_wrench', 'geometry_msgs/msg/WrenchStamped')
        for t, frame, wr in commands():
            w.write('/cmd_wrench', wrench_message(t, wr, frame), t)


def arrays(path: Path) -> dict:
    by = {}
    for rec in read_messages(path):
        by.setdefault(rec.topic.lstrip('/'), []).append(rec.decode())
    return output_arrays(by)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--basis-only', action='store_true')
    ap.add_argument('--expected-only', action='store_true',
                    help='keep golden_basis.npz and golden_input.mcap')
    args = ap.parse_args()
    if not args.expected_only:
        rc = modes_main([str(HERE / 'golden_body.yaml'), '-o', str(HERE / 'golden_basis.npz'),
                         '--force', '-q'])
        if rc or args.basis_only:
            return rc
        write_input(HERE / 'golden_input.mcap')
    old = HERE / 'golden_expected.npz'
    before = dict(np.load(old, allow_pickle=False)) if old.is_file() else {}
    from hydroelastic_ros.cli.replay import main as replay_main
    out = HERE / 'golden_output.tmp.mcap'
    rc = replay_main([str(HERE / 'golden_input.mcap'), '-o', str(out), '--basis',
                      str(HERE / 'golden_basis.npz'), '--params',
                      str(HERE / 'golden_params.yaml'), '--force'])
    if rc:
        return rc
    new = arrays(out)
    np.savez(HERE / 'golden_expected.npz', **new)
    out.unlink()
    for name in sorted(set(before) & set(new)):
        a, b = np.asarray(before[name]), np.asarray(new[name])
        if a.shape == b.shape and a.dtype.kind == 'f':
            print(f'{name}: max |new - old| = {np.max(np.abs(b - a), initial=0.0):.3e}')
        elif a.shape != b.shape or not np.array_equal(a, b):
            print(f'{name}: changed (shape {a.shape} -> {b.shape})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
