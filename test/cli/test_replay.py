"""hydroelastic_replay: golden regression, summary, and bad input (one line, exit 2)."""
from __future__ import annotations

from pathlib import Path
import subprocess
import sys

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.io.encoding.messages import output_arrays, wrench_message
from hydroelastic_ros.io.recording.mcap_io import McapWriter, read_messages
import numpy as np
import pytest

DATA = Path(__file__).resolve().parent.parent / 'data'
GOLDEN = ['--basis', str(DATA / 'golden_basis.npz'), '--params', str(DATA / 'golden_params.yaml')]


def arrays(path):
    by = {}
    for rec in read_messages(path):
        by.setdefault(rec.topic.lstrip('/'), []).append(rec.decode())
    return output_arrays(by)


def cli(*args):
    return subprocess.run([sys.executable, '-m', 'hydroelastic_ros.cli.replay', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_golden_regression(tmp_path, capsys):
    out = tmp_path / 'out.mcap'
    assert replay_main([str(DATA / 'golden_input.mcap'), '-o', str(out), *GOLDEN]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert 'steps' in line and 'peak tip deflection' in line and 'steps/s' in line
    assert '2 rejected' in line and '1 clamped' in line and '1 timeouts' in line
    got, exp = arrays(out), np.load(DATA / 'golden_expected.npz', allow_pickle=False)
    assert set(exp.files) <= set(got)
    for key in exp.files:
        e, g = exp[key], got[key]
        assert g.shape == e.shape, key
        scale = np.max(np.abs(e)) or 1.0
        assert np.max(np.abs(g - e)) <= 1e-12 * scale, key


def test_output_topics_types_and_commands(tmp_path):
    out = tmp_path / 'out.mcap'
    assert replay_main([str(DATA / 'golden_input.mcap'), '-o', str(out), '-q', *GOLDEN]) == 0
    from hydroelastic_ros.io.recording.mcap_io import list_topics
    topics = list_topics(out)
    # the outputs and the command, plus the structural topics (issue 10)
    structural = {t: topics[t] for t in topics
                  if t.startswith(('/loads/', '/sensor/')) or t in ('/body_markers', '/tf')}
    assert {t: v for t, v in topics.items() if t not in structural} == {
        '/cmd_wrench': 'geometry_msgs/msg/WrenchStamped',
        '/odom': 'nav_msgs/msg/Odometry', '/pose': 'geometry_msgs/msg/PoseStamped',
        '/modal_state': 'sensor_msgs/msg/JointState',
        '/tip_deflection': 'geometry_msgs/msg/Vector3Stamped'}
    assert structural == {'/loads/midship': 'geometry_msgs/msg/WrenchStamped',
                          '/loads/quarter_aft': 'geometry_msgs/msg/WrenchStamped',
                          '/loads/quarter_fwd': 'geometry_msgs/msg/WrenchStamped',
                          '/loads/fin_root': 'geometry_msgs/msg/WrenchStamped',
                          '/body_markers': 'visualization_msgs/msg/MarkerArray',
                          '/tf': 'tf2_msgs/msg/TFMessage'}
    n_cmd = sum(1 for r in read_messages(out, topics=['/cmd_wrench']))
    n_in = sum(1 for r in read_messages(DATA / 'golden_input.mcap'))
    assert n_cmd == n_in
    a = arrays(out)
    assert np.all(np.isfinite(a['eta'])) and np.all(np.isfinite(a['position']))
    assert np.all(np.diff(a['t_ns']) == 10_000_000)          # publish rate 100 Hz


def test_refuses_to_overwrite(tmp_path):
    out = tmp_path / 'out.mcap'
    out.write_bytes(b'keep me')
    r = cli(DATA / 'golden_input.mcap', '-o', out, *GOLDEN)
    assert r.returncode == 2 and 'exists' in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert out.read_bytes() == b'keep me'
    assert cli(DATA / 'golden_input.mcap', '-o', out, '--force', '-q', *GOLDEN).returncode == 0


@pytest.mark.parametrize('make,needle', [
    (lambda p: None, 'no such'),
    (lambda p: p.write_bytes(b'this is not an mcap file at all' * 10), 'mcap'),
    (lambda p: p.write_bytes(b''), ''),
])
def test_bad_files_one_line_exit_2(tmp_path, make, needle):
    src = tmp_path / 'in.mcap'
    make(src)
    r = cli(src, '-o', tmp_path / 'out.mcap', *GOLDEN)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and 'Traceback' not in r.stderr
    assert needle.lower() in r.stderr.lower()
    assert not (tmp_path / 'out.mcap').exists()


def _write(path, topic='/cmd_wrench', typ='geometry_msgs/msg/WrenchStamped', times=None):
    times = times or [i * 10_000_000 for i in range(50)]
    with McapWriter(path) as w:
        w.add_topic(topic, typ)
        for t in times:
            if typ.endswith('WrenchStamped'):
                w.write(topic, wrench_message(t, [10.0, 0, 0, 0, 0, 0], 'base_link'), t)
            else:
                w.write(topic, {'clock': {'sec': 0, 'nanosec': t}}, t)


def test_no_matching_topic_and_wrong_type(tmp_path):
    a = tmp_path / 'a.mcap'
    _write(a, topic='/other')
    r = cli(a, '-o', tmp_path / 'o1.mcap', *GOLDEN)
    assert r.returncode == 2 and 'no topic matching' in r.stderr
    b = tmp_path / 'b.mcap'
    _write(b, topic='/cmd_wrench', typ='rosgraph_msgs/msg/Clock')
    r = cli(b, '-o', tmp_path / 'o2.mcap', *GOLDEN)
    assert r.returncode == 2 and 'expected geometry_msgs/msg/WrenchStamped' in r.stderr


def test_time_going_backwards(tmp_path):
    a = tmp_path / 'a.mcap'
    _write(a, times=[0, 10_000_000, 30_000_000, 20_000_000, 40_000_000])
    r = cli(a, '-o', tmp_path / 'o.mcap', *GOLDEN)
    assert r.returncode == 2 and 'backwards' in r.stderr


def test_namespaced_topic_matches(tmp_path):
    a = tmp_path / 'a.mcap'
    _write(a, topic='/veh1/cmd_wrench')
    r = cli(a, '-o', tmp_path / 'o.mcap', '-q', *GOLDEN)
    assert r.returncode == 0, r.stderr


def test_truncated_input_replays_prefix_with_warning(tmp_path):
    src = tmp_path / 'full.mcap'
    times = [i * 5_000_000 for i in range(4000)]           # 20 s of commands at 200 Hz
    with McapWriter(src, chunk_size=4096) as w:
        w.add_topic('/cmd_wrench', 'geometry_msgs/msg/WrenchStamped')
        for t in times:
            w.write('/cmd_wrench', wrench_message(t, [50.0, 0, 5.0, 0, 0, 0], 'base_link'), t)
    cut = tmp_path / 'cut.mcap'
    raw = src.read_bytes()
    cut.write_bytes(raw[: len(raw) // 2])
    out = tmp_path / 'o.mcap'
    r = cli(cut, '-o', out, *GOLDEN)
    assert r.returncode == 0, r.stderr
    assert 'truncated' in r.stderr.lower() and '[input truncated]' in r.stdout
    n = sum(1 for _ in read_messages(out, topics=['/cmd_wrench']))
    assert 0.3 * len(times) < n < 0.6 * len(times)


@pytest.mark.parametrize('args', [['--compression', 'foo'], ['--duration', 'abc'], []])
def test_bad_arguments_give_one_line_and_status_2(tmp_path, args):
    out = tmp_path / 'o.mcap'
    r = cli(DATA / 'golden_input.mcap', *(['-o', out] if args else []), *args)
    assert r.returncode == 2 and not out.exists()
    assert len(r.stderr.strip().splitlines()) == 1 and '(see --help)' in r.stderr, r.stderr


def test_a_diverging_roll_writes_no_huge_outputs(tmp_path, capsys, monkeypatch):
    """
    Issue 20 (9.5): 1e5 N m of roll (clamped to the demo vehicle's 80.5 kN m) for 0.5 s.

    The body spins up until the rigid update diverges, twice (the command is given again at
    0.2 s). The run used to write a tip deflection of 3.2e21 m, finite, before each
    non-finite reset; the states beyond the divergence bounds are reset now, batched or not.
    """
    from hydroelastic_ros.cli import replay as replay_cli
    from hydroelastic_ros.io.files.paths import default_basis_path
    src = tmp_path / 'roll.mcap'
    times = [i * 100_000_000 for i in range(6)]
    with McapWriter(src) as w:
        w.add_topic('/cmd_wrench', 'geometry_msgs/msg/WrenchStamped')
        for t in times:
            w.write('/cmd_wrench', wrench_message(t, [0, 0, 0, 1e5, 0, 0], 'base_link'), t)
    outs = []
    for batch in (True, False):
        monkeypatch.setattr(replay_cli, '_BATCH', batch)
        out = tmp_path / f'out_{batch}.mcap'
        assert replay_main([str(src), '-o', str(out), '--basis', str(default_basis_path())]) == 0
        line = capsys.readouterr().out.strip().splitlines()[-1]
        assert '6 clamped' in line and '2 non-finite resets' in line, line
        peak = float(line.split('peak tip deflection ')[1].split(' m')[0])
        assert 0 < peak < 0.01, line
        a = arrays(out)
        assert np.abs(a['tip']).max() == pytest.approx(peak, rel=1e-4)
        outs.append(a)
    for key in outs[0]:
        np.testing.assert_array_equal(outs[0][key], outs[1][key], err_msg=key)
