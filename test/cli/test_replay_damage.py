"""hydroelastic_replay on damaged inputs: one line and exit 2 (or a prefix), output untouched."""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

from hydroelastic_ros.cli import replay as replay_cli
from hydroelastic_ros.io.encoding.messages import wrench_message
from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS
from hydroelastic_ros.io.recording.mcap_io import McapWriter, read_messages
from hydroelastic_ros.io.recording.metadata import METADATA_NAME
import numpy as np
import pytest

DATA = Path(__file__).resolve().parent.parent / 'data'
GOLDEN = ['--basis', str(DATA / 'golden_basis.npz'), '--params', str(DATA / 'golden_params.yaml')]
WRENCH = 'geometry_msgs/msg/WrenchStamped'


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.replay', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def one_line_exit_2(r) -> None:
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and 'Traceback' not in r.stderr, r.stderr


def commands(path, times, meta=None):
    with McapWriter(path) as w:
        w.add_topic('/cmd_wrench', WRENCH)
        if meta is not None:
            w.add_metadata(METADATA_NAME, meta)
        for t in times:
            w.write('/cmd_wrench', wrench_message(t, [10.0, 0, 0, 0, 0, 0], 'base_link'), t)
    return path


def compressed(path, compression, n=400):
    """Commands in small compressed chunks, written by the mcap library."""
    from mcap.writer import CompressionType, Writer
    enc = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}[compression]
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=2000, compression=enc)
        w.start(profile='ros2', library='test')
        sid = w.register_schema(WRENCH, 'ros2msg', SCHEMAS[WRENCH].encode())
        cid = w.register_channel('/cmd_wrench', 'cdr', sid)
        from hydroelastic_ros.io.encoding.cdr_fast import encode_wrench
        for i in range(n):
            t = i * 10_000_000
            w.add_message(cid, t, encode_wrench(t, np.array([10.0, 0, 0, 0, 0, 0]),
                                                'base_link'), t)
        w.finish()
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 4
    return chunks


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
@pytest.mark.parametrize('damage', ['bit flip', 'garbage'])
def test_damaged_compressed_chunk(tmp_path, compression, damage):
    src = tmp_path / 'in.mcap'
    chunks = compressed(src, compression)
    data = bytearray(src.read_bytes())
    c = chunks[2]
    start = c.chunk_start_offset + c.chunk_length - c.compressed_size   # the chunk's data
    if damage == 'bit flip':
        data[start + c.compressed_size // 2] ^= 0x10
    else:
        data[start:start + c.compressed_size] = os.urandom(c.compressed_size)
    src.write_bytes(bytes(data))
    got = []
    with pytest.raises(Exception) as info:
        for r in read_messages(src):
            got.append(r.log_time_ns)
    assert type(info.value).__name__ == 'RecordingError' and 'chunk' in str(info.value)
    assert got == [i * 10_000_000 for i in range(len(got))] and len(got) > 0   # the prefix
    r = cli(src, '-o', tmp_path / 'out.mcap', *GOLDEN)
    one_line_exit_2(r)
    assert not (tmp_path / 'out.mcap').exists() and os.listdir(tmp_path) == ['in.mcap']


@pytest.mark.parametrize('meta,needle', [
    ({'parameters': 'not json {'}, 'not JSON'),
    ({'parameters': '[1, 2]'}, 'JSON object'),
    ({'parameters': '{"integration_rate_hz": "fast"}'}, 'integration_rate_hz'),
    ({'t0_ns': 'soon'}, 't0_ns'),
    ({'t0_ns': '-5'}, 't0_ns'),
    ({'basis_sha256': 'xyz'}, 'basis_sha256'),
])
def test_malformed_run_metadata(tmp_path, meta, needle):
    src = commands(tmp_path / 'in.mcap', [i * 10_000_000 for i in range(20)], meta)
    r = cli(src, '-o', tmp_path / 'out.mcap', '--basis', DATA / 'golden_basis.npz')
    one_line_exit_2(r)
    assert needle in r.stderr


@pytest.mark.parametrize('topic', ['/cmd_wrench', '/other'])
def test_stray_log_time_is_refused_without_allocating(tmp_path, topic):
    src = tmp_path / 'in.mcap'
    with McapWriter(src) as w:
        w.add_topic('/cmd_wrench', WRENCH)
        w.add_topic('/other', WRENCH)
        for i in range(20):
            t = i * 10_000_000
            w.write('/cmd_wrench', wrench_message(t, [10.0, 0, 0, 0, 0, 0], 'base_link'), t)
        w.write(topic, wrench_message(0, [0.0] * 6, 'base_link'), 10 ** 18)
    r = cli(src, '-o', tmp_path / 'out.mcap', *GOLDEN)
    one_line_exit_2(r)
    assert 'stray log time' in r.stderr and '--duration' in r.stderr
    # with --duration the user states the span: a prefix is replayed
    r = cli(src, '-o', tmp_path / 'out.mcap', '--duration', '0.5', '-q', *GOLDEN)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize('value', ['nan', 'inf', '-1', '0'])
def test_bad_duration(tmp_path, value):
    src = commands(tmp_path / 'in.mcap', [i * 10_000_000 for i in range(5)])
    one_line_exit_2(cli(src, '-o', tmp_path / 'out.mcap', '--duration', value, *GOLDEN))


def _fail_on_second_window(monkeypatch):
    real = replay_cli._check_finite
    calls = []

    def check(c, src):
        calls.append(len(c))
        if len(calls) == 2:
            c.tip_deflection[0, 0] = np.nan      # as a run going non-finite mid-way
        real(c, src)

    monkeypatch.setattr(replay_cli, '_check_finite', check)
    return calls


def test_force_failing_run_leaves_existing_output(tmp_path, monkeypatch, capsys):
    src = commands(tmp_path / 'in.mcap', [i * 10_000_000 for i in range(3000)])
    out = tmp_path / 'out.mcap'
    out.write_bytes(b'keep me')
    calls = _fail_on_second_window(monkeypatch)
    assert replay_cli.main([str(src), '-o', str(out), '--force', *GOLDEN]) == 2
    err = capsys.readouterr().err
    assert len(calls) == 2 and 'non-finite (tip_deflection)' in err and len(err.splitlines()) == 1
    assert out.read_bytes() == b'keep me'
    assert sorted(os.listdir(tmp_path)) == ['in.mcap', 'out.mcap']     # no partial file left
    monkeypatch.undo()
    assert replay_cli.main([str(src), '-o', str(out), '--force', '-q', *GOLDEN]) == 0
    assert sum(1 for _ in read_messages(out, topics=['/cmd_wrench'])) == 3000


def test_summary_counts_nonfinite_resets(tmp_path, capsys):
    out = tmp_path / 'out.mcap'
    assert replay_cli.main([str(DATA / 'golden_input.mcap'), '-o', str(out), *GOLDEN]) == 0
    assert ' 0 non-finite resets' in capsys.readouterr().out


def test_import_has_no_environment_side_effect():
    code = ('import os, sys; os.environ.pop("OPENBLAS_NUM_THREADS", None); '
            'import hydroelastic_ros.cli.replay as r; '
            'from hydroelastic_ros.io.recording.metadata import METADATA_NAME; '
            'assert r.METADATA_NAME == METADATA_NAME == "hydroelastic_ros"; '
            'sys.exit(1 if "OPENBLAS_NUM_THREADS" in os.environ else 0)')
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_NUM_THREADS'}
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=60, env=env)
    assert r.returncode == 0, r.stderr
