"""
hydroelastic_replay on a basis family: bad families and parameters are refused with one line.

A family whose fractions do not increase, or do not start at 0 and end at 1, and an unknown
``exit_force_model``, each give status 2 and one line on stderr; a good family replays.
"""
from __future__ import annotations

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.io.encoding.messages import COMMAND_TYPE, wrench_message
from hydroelastic_ros.io.recording.mcap_io import McapWriter
import numpy as np
import pytest


@pytest.fixture(scope='module')
def commands(tmp_path_factory):
    p = tmp_path_factory.mktemp('exit_cmd') / 'cmd.mcap'
    with McapWriter(p) as w:
        w.add_topic('/cmd_wrench', COMMAND_TYPE)
        w.write('/cmd_wrench', wrench_message(0, [0.0] * 6, 'base_link'), 0)
    return p


def _doctored(src, dst, fractions):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays['wetted_fraction'] = np.asarray(fractions, dtype=float)
    np.savez(dst, **arrays)
    return dst


def _params(tmp_path, **kw):
    p = tmp_path / 'params.yaml'
    lines = ['hydroelastic_node:', '  ros__parameters:']
    lines += [f'    {k}: {v!r}' if not isinstance(v, str) else f"    {k}: '{v}'"
              for k, v in kw.items()]
    p.write_text('\n'.join(lines) + '\n')
    return p


def _run(capsys, commands, tmp_path, **params):
    code = replay_main([str(commands), '-o', str(tmp_path / 'out.mcap'), '--params',
                        str(_params(tmp_path, **params)), '--duration', '0.05', '-q'])
    err = capsys.readouterr().err.strip()
    return code, err


@pytest.mark.parametrize('bad,what', [
    (lambda s: np.concatenate([[0.0, 0.3, 0.2], s[3:]]), 'increase strictly'),
    (lambda s: s * 0.9, 'end at 1'),
    (lambda s: np.concatenate([[0.05], s[1:]]), 'start at 0 and end at 1'),
])
def test_bad_family_fractions_refused_one_line(capsys, commands, tmp_path,
                                               paper_family_file, bad, what):
    with np.load(paper_family_file, allow_pickle=False) as z:
        s = z['wetted_fraction']
    fam = _doctored(paper_family_file, tmp_path / 'bad.npz', bad(s))
    code, err = _run(capsys, commands, tmp_path, basis_file=str(fam))
    assert code == 2
    assert len(err.splitlines()) == 1 and what in err and 'Traceback' not in err, err
    assert not (tmp_path / 'out.mcap').exists()


def test_bad_force_model_refused_one_line(capsys, commands, tmp_path, paper_family_file):
    code, err = _run(capsys, commands, tmp_path, basis_file=str(paper_family_file),
                     exit_force_model='splash')
    assert code == 2 and len(err.splitlines()) == 1 and 'exit_force_model' in err, err


def test_good_family_replays(capsys, commands, tmp_path, paper_family_file):
    code, err = _run(capsys, commands, tmp_path, basis_file=str(paper_family_file),
                     exit_force_model='momentum', free_surface_z=-9.0,
                     initial_position=[0.0, 0.0, -10.0], initial_rpy_deg=[0.0, -90.0, 0.0])
    assert code == 0, err
