"""
The structural topics: CDR against mcap_ros2, standard schemas, and the replay's recording.

The encoders of io/encoding/structural_msgs.py give the bytes of mcap_ros2's encoder of the plain
dicts (exact lengths); a replay writes every structural topic with the standard schemas
(geometry_msgs, visualization_msgs, tf2_msgs), readable by mcap_ros2's decoder, and its
body_markers, loads and sensor poses are the numbers of core.loads.structural.
"""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.loads.structural import decimated, MARKER_POINTS
from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS, TYPE_HASHES
from hydroelastic_ros.io.encoding.structural_msgs import (marker_message, MarkerEncoder,
                                                          pose_message, PoseEncoder, tf_message,
                                                          TfEncoder)
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.params import load_params
from hydroelastic_ros.io.recording.mcap_io import read_messages
import numpy as np
import pytest

mcap_ros2 = pytest.importorskip('mcap_ros2')
DATA = Path(__file__).resolve().parent.parent.parent / 'data'
GOLDEN = ['--basis', str(DATA / 'golden_basis.npz'), '--params', str(DATA / 'golden_params.yaml')]


def _encoder(msg_type):
    serialize_dynamic = pytest.importorskip('mcap_ros2._dynamic').serialize_dynamic
    return serialize_dynamic(msg_type, SCHEMAS[msg_type])[msg_type]


def test_the_schemas_are_the_standard_ones():
    # the RIHS01 of Jazzy's tf2_msgs/msg/TFMessage (as `ros2 topic info -v /tf` prints it)
    assert TYPE_HASHES['tf2_msgs/msg/TFMessage'] == (
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087')
    assert SCHEMAS['tf2_msgs/msg/TFMessage'].startswith(
        'geometry_msgs/TransformStamped[] transforms\n')
    assert 'MSG: visualization_msgs/Marker\n' in SCHEMAS['visualization_msgs/msg/MarkerArray']


def test_encoders_give_mcap_ros2_bytes():
    rng = np.random.default_rng(5)
    t = np.array([0, 1_500_000_001, 2 ** 31 * 10 ** 9 - 1], dtype=np.int64)
    poses = rng.normal(size=(3, 7))
    enc = PoseEncoder('base_link')
    ref = _encoder('geometry_msgs/msg/PoseStamped')
    raw = enc.encode_many(t, poses)
    for i in range(3):
        assert bytes(raw[i]) == ref(pose_message(int(t[i]), poses[i], 'base_link'))
    outline = rng.normal(size=(7, 3))
    me = MarkerEncoder('base_link', 5, outline, line_width=0.033)
    pts, cols = rng.normal(size=(3, 5, 3)), rng.uniform(size=(3, 5, 4))
    ref = _encoder('visualization_msgs/msg/MarkerArray')
    raw = me.encode_many(t, pts, cols)
    for i in range(3):
        want = ref(marker_message(int(t[i]), me, pts[i], cols[i]))
        assert len(want) == me.size
        assert bytes(raw[i]) == want
    te = TfEncoder('world', 'base_link')
    p, q = rng.normal(size=(3, 3)), rng.normal(size=(3, 4))
    ref = _encoder('tf2_msgs/msg/TFMessage')
    raw = te.encode_many(t, p, q)
    for i in range(3):
        assert bytes(raw[i]) == ref(tf_message(int(t[i]), p[i], q[i], world='world',
                                               body='base_link'))


def test_decimation_picks_the_first_publish_step_of_each_period():
    spp = 4
    steps = np.arange(0, 4 * 250 * 2, dtype=np.int64)              # 2 s at 250 Hz publish
    on = decimated(steps, spp, 20.0 / 250.0)
    assert on.sum() == 40 and on[0]
    assert np.all(steps[on] % spp == 0)
    gaps = np.diff(steps[on]) // spp
    assert set(gaps.tolist()) == {12, 13}
    assert decimated(steps, spp, 1.0).sum() == 500


@pytest.fixture(scope='module')
def replayed(tmp_path_factory):
    out = tmp_path_factory.mktemp('structural') / 'out.mcap'
    assert replay_main([str(DATA / 'golden_input.mcap'), '-o', str(out), '-q', *GOLDEN]) == 0
    by = {}
    for rec in read_messages(out):
        by.setdefault(rec.topic, []).append(rec)
    return by


def test_replay_writes_the_structural_topics_decodable_by_mcap_ros2(replayed):
    by = replayed
    cfg = load_params(DATA / 'golden_params.yaml')
    n_out = len(by['/odom'])
    assert len(by['/tf']) == n_out
    ratio = cfg.structural_rate_hz / cfg.publish_rate_hz
    steps = np.arange(n_out) * cfg.steps_per_publish
    n_struct = int(decimated(steps, cfg.steps_per_publish, ratio).sum())
    for name in ('midship', 'quarter_aft', 'quarter_fwd', 'fin_root'):
        msgs = [r.decode() for r in by[f'/loads/{name}']]
        assert abs(len(msgs) - n_struct) <= 1
        assert all(m.header.frame_id == 'base_link' for m in msgs)
    mid = np.array([[m.wrench.force.z, m.wrench.torque.y]
                    for m in (r.decode() for r in by['/loads/midship'])])
    assert np.all(np.isfinite(mid)) and np.abs(mid).max() > 0
    tf = [r.decode() for r in by['/tf']]
    assert tf[0].transforms[0].header.frame_id == 'world'
    assert tf[0].transforms[0].child_frame_id == 'base_link'
    odom = [r.decode() for r in by['/odom']]
    assert tf[-1].transforms[0].transform.translation.x == odom[-1].pose.pose.position.x
    assert tf[-1].transforms[0].header.stamp.nanosec == odom[-1].header.stamp.nanosec
    mk = [r.decode() for r in by['/body_markers']]
    assert len(mk) >= 1
    axis, outline = mk[-1].markers
    assert axis.type == 4 and len(axis.points) == MARKER_POINTS == len(axis.colors)
    assert outline.ns == 'undeformed_outline' and len(outline.points) > 2


def test_marker_geometry_equals_the_tip_deflection_at_the_tip(replayed):
    """The last point of the deformed axis is the nose + deflection_scale × tip deflection."""
    by = replayed
    cfg = load_params(DATA / 'golden_params.yaml')
    b = load_basis(DATA / 'golden_basis.npz')
    st = Stepper(b, cfg)
    assert st.tip_x == b.x_nose_m
    tips = {r.log_time_ns: r.decode().vector for r in by['/tip_deflection']}
    mk = by['/body_markers'][-1]
    tip = tips[mk.log_time_ns]
    last = mk.decode().markers[0].points[-1]
    s = cfg.deflection_scale
    assert abs(tip.z) > 1e-9
    assert last.x == pytest.approx(b.x_nose_m + s * tip.x, abs=1e-12)
    assert last.y == pytest.approx(s * tip.y, rel=1e-9, abs=1e-15)
    assert last.z == pytest.approx(s * tip.z, rel=1e-9, abs=1e-15)


def test_a_sensor_station_in_the_replay(tmp_path):
    """sensor/<name> is the displaced, rotated section; custom load stations replace defaults."""
    params = tmp_path / 'p.yaml'
    text = (DATA / 'golden_params.yaml').read_text()
    params.write_text(text.rstrip('\n') + '\n    sensor_station_names: [imu, nose]\n'
                      '    sensor_station_x: [0.1, 0.7]\n'
                      '    load_station_names: [joint]\n    load_station_x: [0.2]\n')
    assert load_params(params).sensor_station_names == ('imu', 'nose')
    out = tmp_path / 'out.mcap'
    args = ['--basis', str(DATA / 'golden_basis.npz'), '--params', str(params)]
    assert replay_main([str(DATA / 'golden_input.mcap'), '-o', str(out), '-q', *args]) == 0
    by = {}
    for rec in read_messages(out):
        by.setdefault(rec.topic, []).append(rec)
    assert set(t for t in by if t.startswith('/loads/')) == {'/loads/joint'}
    poses = [r.decode() for r in by['/sensor/imu']]
    assert poses[0].header.frame_id == 'base_link'
    assert poses[-1].pose.position.x == pytest.approx(0.1, abs=1e-3)
    q = poses[-1].pose.orientation
    assert q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0, abs=1e-12)
    assert len(by['/sensor/nose']) == len(poses)
