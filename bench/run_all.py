"""
`make bench`: every benchmark, one after another, in one run (about 17 minutes).

The node bench runs the shipped design (native stepping between commands, the commands taken
by the C thread, EventsExecutor) for 60 s per configuration, with publish_on_command on and
off, on with every output topic subscribed, on with the commands taken by the executor
(the native loop's fallback), and on with the Python loop (``--native-publish off``), idle
and with one CPU burner, beside the floors
(``python bench/bench_node.py --help``).
"""
from __future__ import annotations

from pathlib import Path
import subprocess
import sys

HERE = Path(__file__).resolve().parent
BENCHES = [('bench_bem.py', []), ('bench_modes.py', []), ('bench_replay.py', []),
           ('bench_stepper.py', []), ('bench_structural.py', []), ('bench_exit.py', []),
           ('bench_node.py', ['--duration', '60', '--configs',
                              'on,off,on+all,executor:on,python:on',
                              '--loads', 'idle,busy'])]


def main() -> int:
    rc = 0
    for name, args in BENCHES:
        print(f'\n== {name} {" ".join(args)}', flush=True)
        r = subprocess.run([sys.executable, str(HERE / name), *args])
        rc = rc or r.returncode
    return rc


if __name__ == '__main__':
    sys.exit(main())
