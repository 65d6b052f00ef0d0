"""
The replay's batched stepping (Runner.defer: a window in one C call) writes the same file.

Byte for byte against the unbatched loop (``replay._BATCH = False``): on the golden input
(rejected, clamped and timed-out commands), with publish-on-command steps off the publish
grid, across window boundaries, and on a run that diverges, where a batched window goes
back to its start and is stepped the exact way so that the non-finite policy resets at the
same steps.
"""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.cli import replay as replay_cli
from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.io.encoding.messages import wrench_message
from hydroelastic_ros.io.recording.mcap_io import McapWriter
from hydroelastic_ros.io.recording.metadata import METADATA_NAME, run_metadata
import pytest

DATA = Path(__file__).resolve().parent.parent / 'data'
GOLDEN = ['--basis', str(DATA / 'golden_basis.npz'), '--params', str(DATA / 'golden_params.yaml')]
WRENCH = 'geometry_msgs/msg/WrenchStamped'

pytestmark = pytest.mark.skipif(not fast.available(), reason='needs the compiled stepper')


def both(monkeypatch, tmp_path, src, *args):
    """Replay ``src`` batched and unbatched; return (summaries, output bytes)."""
    outs, sums = [], []
    for batch in (True, False):
        monkeypatch.setattr(replay_cli, '_BATCH', batch)
        (tmp_path / str(batch)).mkdir()
        out = tmp_path / str(batch) / 'out.mcap'     # the name is in the rosbag2 metadata
        ns = replay_cli._parser().parse_args([str(src), '-o', str(out), '-q', *args])
        sums.append(replay_cli.replay(ns))
        outs.append(out.read_bytes())
    return sums, outs


def commands(path, cmds, meta=None):
    with McapWriter(path) as w:
        w.add_topic('/cmd_wrench', WRENCH)
        if meta is not None:
            w.add_metadata(METADATA_NAME, meta)
        for t, wrench in cmds:
            w.write('/cmd_wrench', wrench_message(t, wrench, 'base_link'), t)
    return path


def test_golden_input_is_written_byte_for_byte_the_same(monkeypatch, tmp_path):
    sums, outs = both(monkeypatch, tmp_path, DATA / 'golden_input.mcap', *GOLDEN)
    assert sums[0]['rejected'] == 2 and sums[0]['clamped'] == 1 and sums[0]['timeouts'] == 1
    assert sums[0] == {**sums[1], 'steps_per_s': sums[0]['steps_per_s'],
                       'real_time_factor': sums[0]['real_time_factor']}
    assert outs[0] == outs[1]


def test_command_steps_off_the_grid_and_many_windows(monkeypatch, tmp_path):
    # publish_on_command from the metadata: every command step is an output step; commands
    # at odd steps, some two in one step, gaps past the timeout, 27 s (three windows)
    cmds, t = [], 0
    for i in range(900):
        t += 7_000_000 + (i % 5) * 3_000_000 + (1_500_000_000 if i % 97 == 0 else 0)
        cmds.append((t, [200.0 * ((i % 3) - 1), 30.0 * (i % 2), -40.0, 0.0, 5.0, -3.0]))
        if i % 50 == 0:
            cmds.append((t + 200_000, [0.0, 0.0, 100.0, 0.0, 0.0, 0.0]))
    meta = run_metadata(t0_ns=0, source='test', basis_file='', basis_sha256='',
                        parameters={}, publish_on_command=True)
    src = commands(tmp_path / 'in.mcap', cmds, meta)
    sums, outs = both(monkeypatch, tmp_path, src, *GOLDEN)
    assert sums[0]['steps'] > 25_000 and sums[0]['timeouts'] >= 5
    assert outs[0] == outs[1]


def test_a_diverging_run_resets_at_the_same_steps(monkeypatch, tmp_path):
    # absurd damping and loads: the state goes non-finite, is reset, and goes again
    params = tmp_path / 'p.yaml'
    params.write_text((DATA / 'golden_params.yaml').read_text()
                      .replace('linear_damping: [50.0, 80.0, 80.0, 5.0, 40.0, 40.0]',
                               'linear_damping: [50.0, 80.0, 80.0, 5.0, 40.0, 40.0]\n'
                               '    quadratic_damping: [1.0e9, 1.0e9, 1.0e9, 1.0e9, 1.0e9, '
                               '1.0e9]')
                      .replace('max_force_n: 2000.0', 'max_force_n: 1.0e9')
                      .replace('max_torque_nm: 500.0', 'max_torque_nm: 1.0e9'))
    cmds = []
    for i in range(400):
        big = i % 40 == 10
        cmds.append((i * 25_000_000, [1e9 if big else 10.0, 0.0, 1e9 if big else 0.0,
                                      0.0, 0.0, 0.0]))
    src = commands(tmp_path / 'in.mcap', cmds)
    restores = []
    orig = Runner.restore

    def restore(self, snap):
        restores.append(1)
        orig(self, snap)

    monkeypatch.setattr(Runner, 'restore', restore)
    sums, outs = both(monkeypatch, tmp_path, src, '--basis', str(DATA / 'golden_basis.npz'),
                      '--params', str(params))
    assert sums[0]['nonfinite_resets'] >= 5
    assert len(restores) >= 1        # a batched window was stepped again the exact way
    assert sums[0]['nonfinite_resets'] == sums[1]['nonfinite_resets']
    assert outs[0] == outs[1]


@pytest.mark.parametrize('compression', ['lz4', 'zstd'])
def test_compressed_output_holds_the_same_messages(tmp_path, compression):
    from hydroelastic_ros.io.recording.mcap_io import read_messages
    outs = {}
    for c in ('none', compression):
        (tmp_path / c).mkdir()
        out = tmp_path / c / 'out.mcap'
        ns = replay_cli._parser().parse_args([str(DATA / 'golden_input.mcap'), '-o', str(out),
                                              '-q', '--compression', c, *GOLDEN])
        replay_cli.replay(ns)
        outs[c] = out
    msgs = [[(r.topic, r.log_time_ns, r.data) for r in read_messages(outs[c])]
            for c in ('none', compression)]
    assert msgs[0] == msgs[1] and len(msgs[0]) > 1000
    assert outs[compression].stat().st_size < 0.5 * outs['none'].stat().st_size
    from mcap.reader import make_reader        # the library reads the compressed chunks too
    with open(outs[compression], 'rb') as f:
        reader = make_reader(f)
        assert {c.compression for c in reader.get_summary().chunk_indexes} == {compression}
        assert sum(1 for _ in reader.iter_messages()) == len(msgs[0])


def test_the_writer_process_writes_what_the_writer_thread_writes(monkeypatch, tmp_path):
    # the pipeline's last stage in a forked process or in a thread: the same bytes; the
    # input spans several windows, so windows are planned while others step and are written
    cmds = [(i * 20_000_000 + 3_000_000 * (i % 4),
             [100.0 * (i % 3), 0.0, -20.0 * (i % 2), 0.0, 1.0, 0.0]) for i in range(1500)]
    src = commands(tmp_path / 'in.mcap', cmds)
    outs = []
    for proc in (True, False):
        monkeypatch.setattr(replay_cli, '_WRITER_PROCESS', proc)
        (tmp_path / str(proc)).mkdir()
        out = tmp_path / str(proc) / 'out.mcap'
        ns = replay_cli._parser().parse_args([str(src), '-o', str(out), '-q', *GOLDEN])
        assert replay_cli.replay(ns)['steps'] > 29_000
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert sorted(p.name for p in tmp_path.rglob('*') if p.is_file()) == \
        ['in.mcap', 'out.mcap', 'out.mcap']          # no temporary file left behind
