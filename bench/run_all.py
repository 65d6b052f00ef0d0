"""`make bench`: every benchmark, one after another, in one run."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHES = ['bench_bem.py', 'bench_modes.py', 'bench_stepper.py', 'bench_node.py']


def main() -> int:
    rc = 0
    for name in BENCHES:
        path = HERE / name
        if not path.exists():
            print(f'== {name}: missing', flush=True)
            rc = 1
            continue
        print(f'== {name}', flush=True)
        r = subprocess.run([sys.executable, str(path), *sys.argv[1:]])
        rc = rc or r.returncode
    return rc


if __name__ == '__main__':
    sys.exit(main())
