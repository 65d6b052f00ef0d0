"""Start-up errors: one line on stderr, non-zero exit, no traceback."""
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros


def run_node(tmp_path, params_yaml=None, args=(), timeout=120):
    cmd = [sys.executable, '-m', 'hydroelastic_ros.ros.node']
    ros = []
    if params_yaml is not None:
        f = tmp_path / 'p.yaml'
        f.write_text(params_yaml)
        ros += ['--params-file', str(f)]
    ros += list(args)
    env = dict(os.environ, ROS_DOMAIN_ID=str(os.getpid() % 90 + 5))
    return subprocess.run(cmd + ['--ros-args'] + ros, capture_output=True, text=True,
                          timeout=timeout, env=env)


def check_one_line(res, *needles):
    assert res.returncode != 0
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(err) == 1, res.stderr
    assert 'Traceback' not in res.stderr + res.stdout
    for n in needles:
        assert n in err[0], err[0]


def test_unknown_parameter_in_params_file(tmp_path):
    res = run_node(tmp_path, 'hydroelastic_node:\n  ros__parameters:\n    no_such_param: 1.0\n')
    check_one_line(res, 'no_such_param', 'unknown parameter')


def test_out_of_range_parameter_in_params_file(tmp_path):
    res = run_node(tmp_path, '/**:\n  ros__parameters:\n    integration_rate_hz: 5\n')
    check_one_line(res, 'integration_rate_hz', 'out of range')


def test_publish_rate_must_divide(tmp_path):
    res = run_node(tmp_path, args=['-p', 'publish_rate_hz:=300.0'])
    check_one_line(res, 'publish_rate_hz')


def test_bad_basis_file(tmp_path):
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a basis')
    res = run_node(tmp_path, args=['-p', f'basis_file:={bad}'])
    check_one_line(res, 'bad.npz')


def test_refuses_to_overwrite_recording(tmp_path):
    rec = tmp_path / 'exists.mcap'
    rec.write_bytes(b'keep me')
    res = run_node(tmp_path, args=['-p', f'record_path:={rec}'])
    check_one_line(res, 'exists.mcap', 'refusing to overwrite')
    assert rec.read_bytes() == b'keep me'


def test_node_yaml_documents_every_parameter_and_starts(tmp_path):
    """config/node.yaml lists every parameter of core/dynamics/config.SPECS, and the node accepts it."""  # noqa: E501
    from pathlib import Path

    import yaml

    from hydroelastic_ros.core.dynamics.config import SPECS
    path = Path(__file__).resolve().parents[2] / 'config' / 'node.yaml'
    text = path.read_text()
    doc = yaml.safe_load(text)
    params = doc['hydroelastic_node']['ros__parameters']
    for spec in SPECS:
        assert spec.name in params or f'# {spec.name}:' in text, spec.name
        assert f'{spec.name}' in text
    from hydroelastic_ros.io.files.params import load_params
    load_params(path)   # raises on anything the node would refuse


def test_warns_when_the_body_is_above_the_free_surface(domain_id):
    """
    Warn when the body is above the free surface.

    The shipped basis is fully submerged; a body whose origin is above z = 0 runs, with a
    WARN on /diagnostics saying the basis no longer applies.
    """
    from hydroelastic_ros.ros.testing import running_node
    with running_node({'initial_position': [0.0, 0.0, 2.0], 'gravity_mps2': 0.0},
                      domain_id=domain_id, namespace='/surfaced') as node:
        d = node.diagnostics()
        assert d['level'] == 1 and 'free surface' in d['message'], d['message']


@pytest.mark.parametrize('args', [['--publish-on-command', 'bad'], ['--native-publish', 'x'],
                                  ['--nope'], ['--tick', 'ahead']])
def test_bad_node_arguments_are_one_line_and_status_2(capsys, args):
    from hydroelastic_ros.ros.node import main
    with pytest.raises(SystemExit) as exc:
        main(['hydroelastic_node'] + args)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count('\n') == 1 and 'hydroelastic_node:' in err
