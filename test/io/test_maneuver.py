"""Manoeuvre files: the shipped demo samples as specified; bad files are one-line errors."""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.io.errors import ParameterError
from hydroelastic_ros.io.maneuver import load_maneuver, parse_maneuver
import numpy as np
import pytest

DEMO = Path(__file__).resolve().parents[2] / 'config' / 'demo_maneuver.yaml'


def test_demo_maneuver_samples_ramp_and_pulses():
    m = load_maneuver(DEMO)
    t, w = m.sample()
    assert t[0] == 0.0 and t[-1] == pytest.approx(m.duration_s)
    assert np.allclose(np.diff(t), 1.0 / m.rate_hz)
    assert w[np.argmin(np.abs(t - 1.0)), 0] == pytest.approx(750.0)      # half-way up the ramp
    assert w[np.argmin(np.abs(t - 5.0)), 0] == pytest.approx(1500.0)
    i = np.argmin(np.abs(t - 3.0))
    assert w[i, 2] == pytest.approx(800.0) and w[i + 2, 2] == 0.0        # 20 ms pulse at 100 Hz
    assert np.count_nonzero(w[:, 1]) == 2
    assert np.all(w[:, 3] == 0.0) and np.count_nonzero(w[:, 4]) == 5      # 50 ms torque pulse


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
