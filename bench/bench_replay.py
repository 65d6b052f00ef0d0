"""
``hydroelastic_replay`` throughput: multiples of real time, and where the time goes.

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
* per message: the dict path (io.encoding.messages.output_messages + mcap_ros2's encoder +
  McapWriter .write), McapWriter.write_raw of pre-encoded bytes, and the batched encode / write;
* own framing against the ``mcap`` library (``--compare-seconds``, default 120 s of input):
  the whole ``hydroelastic_replay`` call with McapWriter and with a writer that hands every
  message to ``mcap.writer.Writer.add_message`` (same chunk size, no compression, all
  indexes, CRCs), interleaved and min of ``--compare-repeat``; then the writing part alone
  on the same rows, also through ``mcap_ros2.writer.Writer.write_message`` (dicts encoded by
  mcap_ros2). This is the figure behind keeping the own framing (doc/design.md §5).
"""
from __future__ import annotations

import argparse
from argparse import Namespace
import os
from pathlib import Path
import sys
import tempfile
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hydroelastic_ros.cli.replay import replay  # noqa: E402
from hydroelastic_ros.core.dynamics.runner import Collected, Runner  # noqa: E402
from hydroelastic_ros.core.dynamics.stepper import Stepper  # noqa: E402
from hydroelastic_ros.io.encoding.cdr_fast import encode_wrench, output_encoder  # noqa: E402
from hydroelastic_ros.io.encoding.messages import (COMMAND_TYPE, output_messages,  # noqa: E402
                                                   OUTPUT_TYPES)
from hydroelastic_ros.io.files.basis import load_basis  # noqa: E402
from hydroelastic_ros.io.files.params import load_params  # noqa: E402
from hydroelastic_ros.io.files.paths import default_basis_path  # noqa: E402
from hydroelastic_ros.io.recording.mcap_io import McapWriter  # noqa: E402
import numpy as np  # noqa: E402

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

    t_write = best(lambda: write_rows(McapWriter, tmp / 'split.mcap', c, e), repeat)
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
        res['McapWriter.write (dict: encode + record) per message'] = (
            (time.perf_counter() - t) / (4 * n))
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


def write_rows(writer_cls, path, c, e, window: int = 1024) -> None:
    """Write the encoded output rows ``e`` of collected outputs ``c`` as the replay does."""
    topics = ['/' + n for n in OUTPUT_TYPES]
    with writer_cls(path, overwrite=True, max_chunk_age_s=None) as w:
        for name, typ in OUTPUT_TYPES.items():
            w.add_topic('/' + name, typ)
        for a in range(0, len(c), window):
            w.write_raw_rows(topics, [e[n][a:a + window] for n in OUTPUT_TYPES],
                             c.t_ns[a:a + window])


class LibraryRowsWriter:
    """
    The replay's writer calls, each message handed to ``mcap.writer.Writer`` (baseline).

    Same chunk size as McapWriter, no compression, all indexes, CRCs on, the same schema and
    channel records and sequence numbers: only the framing differs.
    """

    def __init__(self, path, *, overwrite: bool = False, max_chunk_age_s=None,
                 chunk_size: int = 768 * 1024, atomic: bool = False,
                 compression: str = '') -> None:
        # atomic is accepted for the replay's call and ignored: the bench writes fresh files;
        # the replay's default, no compression, is what this writer does
        if compression:
            raise ValueError('LibraryRowsWriter writes uncompressed chunks only')
        from mcap.writer import CompressionType, IndexType, Writer

        from hydroelastic_ros.io.recording.mcap_io import DEFAULT_QOS, qos_yaml
        self._file = open(path, 'wb' if overwrite else 'xb')
        self._w = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE,
                         index_types=IndexType.ALL, enable_crcs=True)
        self._w.start(profile='ros2', library=McapWriter.library())
        self._qos = qos_yaml([dict(DEFAULT_QOS)])
        self._schemas: dict = {}
        self._channels: dict = {}
        self._seq: dict = {}

    def __enter__(self) -> 'LibraryRowsWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.finish()

    def add_topic(self, topic: str, msg_type: str) -> None:
        from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS, TYPE_HASHES
        if msg_type not in self._schemas:
            self._schemas[msg_type] = self._w.register_schema(msg_type, 'ros2msg',
                                                              SCHEMAS[msg_type].encode())
        self._channels[topic] = self._w.register_channel(
            topic, 'cdr', self._schemas[msg_type],
            {'offered_qos_profiles': self._qos, 'topic_type_hash': TYPE_HASHES[msg_type]})
        self._seq[topic] = 0

    def add_metadata(self, name: str, data: dict) -> None:
        self._w.flush()
        self._w.add_metadata(name, data)

    def write_raw_rows(self, topics, datas, log_times_ns, publish_times_ns=None, *,
                       interleave=()) -> None:
        add = self._w.add_message
        seq = self._seq
        logs = [int(t) for t in log_times_ns]
        cols = []
        for d in datas:
            if isinstance(d, np.ndarray):
                flat, size = memoryview(d.tobytes()), d.shape[1]
                cols.append([flat[i * size:(i + 1) * size] for i in range(d.shape[0])])
            else:
                cols.append(list(d))
        cids = [self._channels[t] for t in topics]
        ins, k, n = list(interleave or ()), 0, len(logs)
        for i in range(n + 1):
            while k < len(ins) and ins[k][0] == i:
                _, topic, data, lt, pt = ins[k]
                seq[topic] += 1
                add(self._channels[topic], lt, data, lt if pt is None else pt, seq[topic])
                k += 1
            if i == n:
                break
            li = logs[i]
            for j, topic in enumerate(topics):
                seq[topic] += 1
                add(cids[j], li, cols[j][i], li, seq[topic])

    def finish(self) -> None:
        if not self._file.closed:
            self._w.finish()
            self._file.close()

    # the replay's writer process (McapWriter's contract): flush before the fork, then the
    # parent closes its copy without writing and the child finishes (or aborts) the file
    def flush_file(self) -> None:
        self._file.flush()

    def hand_over(self) -> None:
        self._file.close()

    def abort(self) -> None:
        self._file.close()


def compare_writers(seconds: float, repeat: int, tmp: Path) -> dict:
    """Own framing vs the mcap library: whole replay call and writing alone, min of N."""
    import hydroelastic_ros.io.recording.mcap_io as mcap_io
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer as Ros2Writer

    cfg = load_params(None)
    src = tmp / f'cmds_{seconds:g}.mcap'
    make_commands(src, seconds, cfg.body_frame)
    own = mcap_io.McapWriter
    whole = {'own': [], 'mcap': []}
    steps = 0
    try:
        for _ in range(repeat):           # interleaved, so both see the same machine load
            for label, cls in (('own', own), ('mcap', LibraryRowsWriter)):
                mcap_io.McapWriter = cls
                t = time.perf_counter()
                steps = run_replay(src, tmp / f'cmp_{label}.mcap')['steps']
                whole[label].append(time.perf_counter() - t)
    finally:
        mcap_io.McapWriter = own
    same = (tmp / 'cmp_own.mcap').stat().st_size == (tmp / 'cmp_mcap.mcap').stat().st_size
    # the writing part alone, on the rows of that replay
    basis = load_basis(str(default_basis_path()))
    stepper = Stepper(basis, cfg)
    r = Runner(stepper, t0_ns=T0)
    c = r.collect_outputs(r.advance_states(r.steps_due(T0 + int(seconds * 1e9))))
    enc = output_encoder(stepper.mode_names, world=cfg.world_frame, body=cfg.body_frame)
    e = enc.encode_many(c.t_ns, c.p, c.q, c.nu, c.eta, c.eta_dot, c.generalized_force,
                        c.tip_deflection)
    writing = {'own': [], 'mcap': []}
    for _ in range(repeat):
        for label, cls in (('own', own), ('mcap', LibraryRowsWriter)):
            t = time.perf_counter()
            write_rows(cls, tmp / 'wr.mcap', c, e)
            writing[label].append(time.perf_counter() - t)
    # mcap_ros2's writer encodes dicts itself: the per-message path, on a slice of the rows
    n_dict = min(len(c), 2000)
    names = stepper.mode_names
    dicts = [output_messages(int(c.t_ns[i]), _row_outputs(c, i), names, world=cfg.world_frame,
                             body=cfg.body_frame) for i in range(n_dict)]
    per = {'mcap_ros2.writer.Writer.write_message': [], 'McapWriter.write': []}
    for _ in range(repeat):
        t = time.perf_counter()
        with open(tmp / 'r2.mcap', 'wb') as f, Ros2Writer(
                f, chunk_size=768 * 1024, compression=CompressionType.NONE) as w2:
            from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS
            schemas = {k: w2.register_msgdef(typ, SCHEMAS[typ]) for k, typ in OUTPUT_TYPES.items()}
            for i, d in enumerate(dicts):
                tn = int(c.t_ns[i])
                for k, msg in d.items():
                    w2.write_message('/' + k, schemas[k], msg, tn, tn)
        per['mcap_ros2.writer.Writer.write_message'].append(time.perf_counter() - t)
        t = time.perf_counter()
        with own(tmp / 'ow.mcap', overwrite=True, max_chunk_age_s=None) as w:
            for name, typ in OUTPUT_TYPES.items():
                w.add_topic('/' + name, typ)
            for i, d in enumerate(dicts):
                tn = int(c.t_ns[i])
                for k, msg in d.items():
                    w.write('/' + k, msg, tn)
        per['McapWriter.write'].append(time.perf_counter() - t)
    return {'steps': steps, 'rows': len(c), 'same_size': same,
            'whole': {k: min(v) for k, v in whole.items()},
            'writing': {k: min(v) for k, v in writing.items()},
            'per_message_us': {k: min(v) / (4 * n_dict) * 1e6 for k, v in per.items()}}


def _row_outputs(c, i: int) -> Namespace:
    return Namespace(p=c.p[i], q=c.q[i], nu=c.nu[i], eta=c.eta[i], eta_dot=c.eta_dot[i],
                     generalized_force=c.generalized_force[i],
                     tip_deflection=c.tip_deflection[i])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--compare-seconds', type=float, default=120.0,
                    help='input length for own framing vs the mcap library (0: skip)')
    ap.add_argument('--compare-repeat', type=int, default=5)
    ap.add_argument('--only-compare', action='store_true')
    a = ap.parse_args(argv)
    cfg = load_params(None)
    basis = load_basis(str(default_basis_path()))
    print(f'basis {default_basis_path().name}: {Stepper(basis, cfg).n_modes} modes; '
          f'{cfg.integration_rate_hz:g} Hz integration, {cfg.steps_per_publish} steps per publish')
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        src = tmp / 'cmds.mcap'
        if a.compare_seconds > 0:
            cw = compare_writers(a.compare_seconds, a.compare_repeat, tmp)
            wh, wr = cw['whole'], cw['writing']
            print(f'own framing vs mcap.writer.Writer, {a.compare_seconds:g} s input '
                  f'({cw["steps"]} steps, {cw["rows"]} publish rows x 4 messages; min of '
                  f'{a.compare_repeat}, interleaved; same file size: {cw["same_size"]}):')
            print(f'  whole hydroelastic_replay call: own {wh["own"] * 1e3:.1f} ms, mcap '
                  f'{wh["mcap"] * 1e3:.1f} ms -> own is {wh["mcap"] / wh["own"]:.2f}x faster')
            print(f'  writing alone: own {wr["own"] * 1e3:.1f} ms, mcap {wr["mcap"] * 1e3:.1f} ms'
                  f' -> {wr["mcap"] / wr["own"]:.1f}x')
            for k, v in cw['per_message_us'].items():
                print(f'  per message, dict encoded + written: {k} {v:.2f} us')
        if a.only_compare:
            return 0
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
                  f'({sp["step"] / sp["steps"] * 1e6:.3f} us/step), '
                  f'encode {sp["encode"] * 1e3:.2f} ms '
                  f'({sp["encode"] / (4 * sp["rows"]) * 1e6:.3f} us/msg), write '
                  f'{sp["write"] * 1e3:.2f} ms '
                  f'({sp["write"] / (4 * sp["rows"]) * 1e6:.3f} us/msg); '
                  f'sum {tot * 1e3:.2f} ms = {sp["steps"] * cfg.dt / tot:.0f}x real time')
        os.environ.pop('HYDROELASTIC_PURE_PYTHON', None)
        print('per message (before: the dict path):')
        for k, v in per_message(cfg, basis, tmp).items():
            print(f'  {k}: {v * 1e6:.2f} us')
    return 0


if __name__ == '__main__':
    sys.exit(main())
