"""
hydroelastic_replay of a family far from the surface: the end path, the near-surface bytes.

``free_surface_z`` = 1e7 (the body 1e7 m below it) replays every step on the exact fully
wetted path, none on the crossing's midpoint scheme, and writes on every topic the same
messages, byte for byte, as the default surface 10 m above the body; ``free_surface_z`` =
−1e7 likewise on the dry path, against a surface 10 m below the body. The steps on each path
are counted where the replay's stepper takes them (not timed).
"""
from __future__ import annotations

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.core.exit import exit_stepper
from hydroelastic_ros.io.encoding.messages import COMMAND_TYPE, wrench_message
from hydroelastic_ros.io.recording.mcap_io import McapWriter, read_messages
import pytest

DURATION_S = 0.2
STEPS = 200                       # DURATION_S at the default 1000 Hz
MAKE_RUNNER = exit_stepper.make_runner       # the replay imports it when it runs


@pytest.fixture(scope='module')
def commands(tmp_path_factory):
    p = tmp_path_factory.mktemp('far_cmd') / 'cmd.mcap'
    with McapWriter(p) as w:
        w.add_topic('/cmd_wrench', COMMAND_TYPE)
        w.write('/cmd_wrench', wrench_message(0, [0.0] * 6, 'base_link'), 0)
        w.write('/cmd_wrench', wrench_message(50_000_000, [150.0, 0.0, 30.0, 0.0, 10.0, 2.0],
                                              'base_link'), 50_000_000)
    return p


def _count_paths(ex, monkeypatch, steps):
    """Count into ``steps`` the steps ``ex`` takes on each path."""
    inside = [False]

    def spy(obj, attr, name, count):
        real = getattr(obj, attr)

        def counted(*a):
            if inside[0]:                    # Stepper.advance stepping by its own step
                return real(*a)
            steps[name] += count(a)
            inside[0] = True
            try:
                return real(*a)
            finally:
                inside[0] = False
        monkeypatch.setattr(obj, attr, counted)

    for j, end in enumerate(ex.ends):
        spy(end.stepper, 'step', ('dry', 'wet')[j], lambda a: 1)
        spy(end.stepper, 'advance', ('dry', 'wet')[j], lambda a: int(a[2]))
    spy(ex, '_midpoint', 'midpoint', lambda a: 1)


def _replay(tmp_path, commands, monkeypatch, name, family, **params):
    steps = {'dry': 0, 'wet': 0, 'midpoint': 0}

    def make_runner(stepper, **kw):
        _count_paths(stepper, monkeypatch, steps)
        return MAKE_RUNNER(stepper, **kw)
    monkeypatch.setattr(exit_stepper, 'make_runner', make_runner)
    p = tmp_path / f'{name}.yaml'
    lines = ['hydroelastic_node:', '  ros__parameters:', f"    basis_file: '{family}'"]
    lines += [f'    {k}: {v!r}' for k, v in params.items()]
    p.write_text('\n'.join(lines) + '\n')
    out = tmp_path / f'{name}.mcap'
    assert replay_main([str(commands), '-o', str(out), '--params', str(p),
                        '--duration', str(DURATION_S), '-q']) == 0
    msgs = {}
    for rec in read_messages(out):
        msgs.setdefault(rec.topic, []).append((rec.log_time_ns, bytes(rec.data)))
    return msgs, steps


@pytest.mark.parametrize('path,near,far', [
    ('wet', dict(free_surface_z=0.0), dict(free_surface_z=1e7)),
    ('dry', dict(free_surface_z=-20.0), dict(free_surface_z=-1e7)),
])
def test_far_surface_replays_the_end_path_and_the_near_bytes(tmp_path, commands, monkeypatch,
                                                             paper_family_file, path, near,
                                                             far):
    launch = dict(initial_position=[0.0, 0.0, -10.0], initial_rpy_deg=[0.0, 10.0, 0.0])
    m_near, s_near = _replay(tmp_path, commands, monkeypatch, 'near', paper_family_file,
                             **launch, **near)
    m_far, s_far = _replay(tmp_path, commands, monkeypatch, 'far', paper_family_file,
                           **launch, **far)
    expected = {'dry': 0, 'wet': 0, 'midpoint': 0}
    expected[path] = STEPS
    assert s_near == s_far == expected
    assert '/odom' in m_far and len(m_far['/odom']) == STEPS // 4 + 1
    assert m_far.keys() == m_near.keys()
    for topic in m_near:
        assert m_far[topic] == m_near[topic], topic
