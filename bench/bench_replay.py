"""``hydroelastic_replay`` throughput: multiples of real time, and where the time goes.

    .venv/bin/python bench/bench_replay.py [--seconds S] [--repeat N]

A command MCAP of S seconds (default 10) of geometry_msgs/WrenchStamped at 50 Hz is
generated; it is replayed at 1 kHz integration / 250 Hz publish with the default basis
(hydroelastic_ros/data/paper_case_a.npz) and the default parameters, with the compiled block
stepper and with the pure-Python loop (HYDROELASTIC_PURE_PYTHON=1). Printed:

* replay: wall time, µs per integration step, multiple of real time (best of N);
* the split of the batched path: stepping + outputs (Runner.advance_states /
  collect_outputs), CDR encoding
  (cdr_fast.OutputEncoder.encode_many) and writing (McapWriter.write_raw_rows), each timed
  alone on the same data;
* per message: the dict path (io.messages.output_messages + mcap_ros2's encoder + McapWriter
  .write), McapWriter.write_raw of pre-encoded bytes, and the batched encode / write.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from argparse import Namespace
from pathlib import Path

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hydroelastic_ros.cli.replay import replay  # noqa: E402
from hydroelastic_ros.core.runner import Collected, Runner  # noqa: E402
from hydroelastic_ros.core.stepper import Stepper  # noqa: E402
from hydroelastic_ros.io.basis import load_basis  # noqa: E402
from hydroelastic_ros.io.cdr_fast import encode_wrench, output_encoder  # noqa: E402
from hydroelastic_ros.io.mcap_io import McapWriter  # noqa: E402
from hydroelastic_ros.io.messages import COMMAND_TYPE, OUTPUT_TYPES, output_messages  # noqa: E402
from hydroelastic_ros.io.params import load_params  # noqa: E402
from hydroelastic_ros.io.paths import default_basis_path  # noqa: E402

T0 = 1_700_000_000_000_000_000


def make_commands(path: Path, seconds: float, frame: str) -> list:
    rng = np.random.default_rng(7)
    n = int(round(seconds * 50))
    cmds = []
    with McapWriter(path, overwrite=True) as w:
        w.add_topic('/cmd_wrench', COMMAND_TYPE)
        for i in range(n):
            t = T0 + i * 20_000_000
            wr = np.array([40.0 + 10 * np.sin(0.5 * i / 50), 2 * rng.normal(), 2 * rng.normal(),
                           0.1 * rng.normal(), 0.5 * rng.normal(), 0.5 * rng.normal()])
            w.write_raw('/cmd_wrench', encode_wrench(t, wr, frame), t)
            cmds.append((t, frame, wr))
    return cmds


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def run_replay(src: Path, dst: Path) -> dict:
    args = Namespace(input=str(src), output=str(dst), basis=None, params=None,
                     topic='cmd_wrench', duration=None, force=True, quiet=True)
    return replay(args)


def split(cmds, cfg, basis, tmp: Path, repeat: int) -> dict:
    stepper = Stepper(basis, cfg)
    holder = {}

    def step():
        r = Runner(stepper, t0_ns=cmds[0][0])
        k_end = r.steps_due(cmds[-1][0])
        parts, stretches = [], []
        for t, frame, wr in cmds:
            stretches += r.advance_states(r.step_at_or_after(t))
            r.submit(frame, wr, t)
            if len(stretches) >= 256:       # as the replay: outputs a window at a time
                parts.append(r.collect_outputs(stretches))
                stretches = []
        stretches += r.advance_states(k_end)
        parts.append(r.collect_outputs(stretches))
        holder['c'] = Collected.concatenate([p for p in parts if len(p)], stepper.n_modes)
        holder['steps'] = r.state.step

    t_step = best(step, repeat)
    c = holder['c']
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)

    def encode():
        holder['e'] = enc.encode_many(c.t_ns, c.p, c.q, c.nu, c.eta, c.eta_dot,
                                      c.generalized_force, c.tip_deflection)

    t_enc = best(encode, repeat)
    e = holder['e']
    topics = ['/' + n for n in OUTPUT_TYPES]

    def write():
        with McapWriter(tmp / 'split.mcap', overwrite=True, max_chunk_age_s=None) as w:
            for name, typ in OUTPUT_TYPES.items():
                w.add_topic('/' + name, typ)
            for a in range(0, len(c), 1024):
                w.write_raw_rows(topics, [e[n][a:a + 1024] for n in OUTPUT_TYPES],
                                 c.t_ns[a:a + 1024])

    t_write = best(write, repeat)
    return {'steps': holder['steps'], 'rows': len(c), 'step': t_step, 'encode': t_enc,
            'write': t_write}


def per_message(cfg, basis, tmp: Path, n: int = 400) -> dict:
    stepper = Stepper(basis, cfg)
    r = Runner(stepper)
    outs = []
    r.submit(cfg.body_frame, np.array([40.0, 1, 2, 0.1, 0.2, 0.3]), 0)
    for _ in range(n):
        r.advance_to(r.state.step + cfg.steps_per_publish, lambda k, t, o: outs.append((t, o)))
    names = stepper.mode_names
    res = {}
    with McapWriter(tmp / 'pm.mcap', overwrite=True, max_chunk_age_s=None) as w:
        for name, typ in OUTPUT_TYPES.items():
            w.add_topic('/' + name, typ)
        t = time.perf_counter()
        dicts = [output_messages(tn, o, names, world=cfg.world_frame, body=cfg.body_frame)
                 for tn, o in outs]
        res['output_messages (dicts) per publish step'] = (time.perf_counter() - t) / n
        encs = {name: w._topics['/' + name].encoder for name in OUTPUT_TYPES}
        t = time.perf_counter()
        raw = [{k: encs[k](v) for k, v in d.items()} for d in dicts]
        res['mcap_ros2 encode per message'] = (time.perf_counter() - t) / (4 * n)
        t = time.perf_counter()
        for (tn, _), d in zip(outs, dicts):
            for k, v in d.items():
                w.write('/' + k, v, tn)
        res['McapWriter.write (dict: encode + record) per message'] = (time.perf_counter() - t) / (4 * n)
        t = time.perf_counter()
        for (tn, _), d in zip(outs, raw):
            for k, v in d.items():
                w.write_raw('/' + k, v, tn)
        res['McapWriter.write_raw per message'] = (time.perf_counter() - t) / (4 * n)
        enc = output_encoder(names, world=cfg.world_frame, body=cfg.body_frame)
        t = time.perf_counter()
        for tn, o in outs:
            enc.encode(tn, o)
        res['cdr_fast encode (one at a time) per message'] = (time.perf_counter() - t) / (4 * n)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--repeat', type=int, default=3)
    a = ap.parse_args(argv)
    cfg = load_params(None)
    basis = load_basis(str(default_basis_path()))
    print(f'basis {default_basis_path().name}: {Stepper(basis, cfg).n_modes} modes; '
          f'{cfg.integration_rate_hz:g} Hz integration, {cfg.steps_per_publish} steps per publish')
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        src = tmp / 'cmds.mcap'
        cmds = make_commands(src, a.seconds, cfg.body_frame)
        for label, pure in (('compiled', False), ('pure Python', True)):
            if pure:
                os.environ['HYDROELASTIC_PURE_PYTHON'] = '1'
            else:
                os.environ.pop('HYDROELASTIC_PURE_PYTHON', None)
            rep = 1 if pure else a.repeat
            summ = {}
            wall = best(lambda: summ.update(run_replay(src, tmp / 'out.mcap')), rep)
            steps = summ['steps']
            print(f'replay [{label}]: {summ["duration_s"]:.2f} s simulated, {steps} steps, '
                  f'{wall * 1e3:.1f} ms wall (incl. reading the input) -> '
                  f"{wall / steps * 1e6:.2f} us/step, {summ['duration_s'] / wall:.0f}x real time; "
                  f"the CLI's own figure (stepping + output, after setup and reading): "
                  f"{summ['real_time_factor']:.0f}x")
            sp = split(cmds, cfg, basis, tmp, rep)
            tot = sp['step'] + sp['encode'] + sp['write']
            print(f'  split: stepping+outputs {sp["step"] * 1e3:.2f} ms '
                  f'({sp["step"] / sp["steps"] * 1e6:.3f} us/step), encode {sp["encode"] * 1e3:.2f} ms '
                  f'({sp["encode"] / (4 * sp["rows"]) * 1e6:.3f} us/msg), write '
                  f'{sp["write"] * 1e3:.2f} ms ({sp["write"] / (4 * sp["rows"]) * 1e6:.3f} us/msg); '
                  f'sum {tot * 1e3:.2f} ms = {sp["steps"] * cfg.dt / tot:.0f}x real time')
        os.environ.pop('HYDROELASTIC_PURE_PYTHON', None)
        print('per message (before: the dict path):')
        for k, v in per_message(cfg, basis, tmp).items():
            print(f'  {k}: {v * 1e6:.2f} us')
    return 0


if __name__ == '__main__':
    sys.exit(main())
