"""
`make bench`: every benchmark, one after another, in one run (about 10 minutes).

The node bench runs the shipped design (EventsExecutor, timer at the publish rate) for 60 s;
``python bench/bench_node.py --configs events:publish,events:step,single:publish`` compares
the alternatives.
"""
from __future__ import annotations

from pathlib import Path
import subprocess
import sys

HERE = Path(__file__).resolve().parent
BENCHES = [('bench_bem.py', []), ('bench_modes.py', []), ('bench_replay.py', []),
           ('bench_stepper.py', []), ('bench_node.py', ['--configs', 'events:publish'])]


def main() -> int:
    rc = 0
    for name, args in BENCHES:
        print(f'\n== {name} {" ".join(args)}', flush=True)
        r = subprocess.run([sys.executable, str(HERE / name), *args])
        rc = rc or r.returncode
    return rc


if __name__ == '__main__':
    sys.exit(main())
