"""Manoeuvre files: the shipped demo samples as specified; bad files are one-line errors."""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.io.errors import ParameterError
from hydroelastic_ros.io.files.maneuver import load_maneuver, parse_maneuver
import numpy as np
import pytest

DEMO = Path(__file__).resolve().parents[3] / 'config' / 'demo_maneuver.yaml'


def test_demo_maneuver_samples_ramp_turn_and_depth_change():
    m = load_maneuver(DEMO)
    t, w = m.sample()
    assert t[0] == 0.0 and t[-1] == pytest.approx(m.duration_s)
    assert np.allclose(np.diff(t), 1.0 / m.rate_hz)
    assert w[np.argmin(np.abs(t - 1.0)), 0] == pytest.approx(70.0)       # half-way up the ramp
    assert np.all(w[t >= 2.0, 0] == pytest.approx(140.0))                # then constant
    assert np.count_nonzero(w[:, 1]) == 1000                              # 10 s turn at 100 Hz
    assert np.all(w[(t >= 28.0 - 1e-9) & (t < 38.0 - 1e-9), 1] == 80.0)
    assert np.all(w[(t >= 42.0 - 1e-9) & (t < 46.0 - 1e-9), 2] == 80.0)   # dive
    assert np.all(w[(t >= 46.0 - 1e-9) & (t < 50.0 - 1e-9), 2] == -80.0)  # level off
    assert np.count_nonzero(w[:, 2]) == 800 and np.all(w[:, 3:] == 0.0)


def test_short_pulses_widen_to_one_sample_and_torques_add():
    m = parse_maneuver('rate_hz: 100.0\nduration_s: 1.0\nthrust: [[0, 0], [1, 100]]\npulses:\n'
                       '  - {t_s: 0.3, duration_s: 0.001, force_n: [0, 0, 800]}\n'
                       '  - {t_s: 0.5, duration_s: 0.05, torque_nm: [0, 50, 0]}\n')
    t, w = m.sample()
    assert w[np.argmin(np.abs(t - 0.5)), 0] == pytest.approx(50.0)
    assert np.count_nonzero(w[:, 2]) == 1 and w[np.argmin(np.abs(t - 0.3)), 2] == 800.0
    assert np.count_nonzero(w[:, 4]) == 5 and np.all(w[:, 3] == 0.0)


@pytest.mark.parametrize('text,needle', [
    ('rate_hz: -1\n', 'rate_hz'),
    ('thrust: [[0, 0], [0, 1]]\n', 'thrust'),
    ('pulses: [{t_s: 1.0, duration_s: 0.1, force_n: [1, 2]}]\n', 'force_n'),
    ('speed: 3\n', 'speed'),
    ('thrust: [[0, .nan]]\n', 'thrust[0][1]'),
])
def test_bad_maneuvers(text, needle):
    with pytest.raises(ParameterError) as err:
        parse_maneuver(text)
    assert needle in str(err.value) and '\n' not in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ParameterError, match='no such manoeuvre file'):
        load_maneuver(tmp_path / 'nope.yaml')
