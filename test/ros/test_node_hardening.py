"""
Regressions of the node found by fuzzing.

Run-time array parameters, and what follows a non-finite reset (latency bookkeeping keeps
working, errors are throttled).
"""
import time

from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_array_parameters_set_at_run_time_apply_at_the_next_reset(domain_id, node_params):
    with running_node(node_params(), domain_id=domain_id, namespace='/arrays') as node:
        res = node.set_parameters({'initial_position': [1.0, 2.0, -5.0],
                                   'initial_rpy_deg': [0.0, 0.0, 90.0]})
        assert all(r.successful for r in res), [r.reason for r in res]
        got = node.get_parameters(['initial_position', 'initial_rpy_deg'])
        assert list(got['initial_position']) == [1.0, 2.0, -5.0]
        assert node.reset().success
        first = node.wait_for_stamp(node.epoch_start_ns, topic='odom')[0]
        p, q = first.pose.pose.position, first.pose.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], [1.0, 2.0, -5.0], atol=1e-12)
        np.testing.assert_allclose([q.x, q.y, q.z, q.w], [0, 0, np.sqrt(0.5), np.sqrt(0.5)],
                                   atol=1e-12)
        bad = node.set_parameters({'initial_position': [0.0, float('nan'), 0.0]})[0]
        assert not bad.successful and 'initial_position' in bad.reason


def test_after_nonfinite_resets_latency_is_still_measured_and_errors_are_throttled(
        domain_id, node_params):
    p = node_params(quadratic_damping=[1e9] * 6, max_force_n=1e9, max_torque_nm=1e9,
                    command_timeout_s=600.0)
    with running_node(p, domain_id=domain_id, namespace='/again') as node:
        seen = 0
        t_first = time.monotonic()                   # before any command was sent
        for _ in range(3):                           # diverge, again and again
            node.send([1e9, 0.0, 1e9, 0.0, 0.0, 0.0])
            d = node.diagnostics_until(lambda d: int(d['nonfinite_resets']) > seen)
            seen = int(d['nonfinite_resets'])
            node.wait_for_stamp(int(d['epoch_start_ns']))
        d0 = node.diagnostics()
        for i in range(5):                           # gentle commands are timed again
            node.send([10.0 * (i + 1), 0.0, 0.0, 0.0, 0.0, 0.0])
            node.wait_for_outputs(3)
        want = int(d0['latency_samples']) + 5
        d1 = node.diagnostics_until(lambda d: int(d['latency_samples']) >= want)
        elapsed_ms = (time.monotonic() - t_first) * 1e3
        assert int(d1['nonfinite_resets']) == seen >= 3
        # every latency sample lies between a command's receipt and a publish, both within
        # this window, at any load (the latency goal is bench/bench_node.py's)
        assert 0.0 < float(d1['latency_p99_ms']) <= elapsed_ms, (d1['latency_p99_ms'],
                                                                 elapsed_ms)
        errors = [ln for ln in node.log().splitlines() if 'non-finite' in ln]
        # at most one line per second (throttled), never one per tick
        assert 1 <= len(errors) <= seen, len(errors)
