"""
Benchmark of ``hydroelastic_node`` at 1 kHz integration / 250 Hz publishing.

    .venv/bin/python bench/bench_node.py [--duration 60] [--configs events:publish,...]

For each configuration (executor:tick) the node runs as a separate process on its own ROS
domain (gravity off, so that the generalized force changes only with the command); a client
sends a command every 50 ms, alternating two levels, and measures

* CPU of the node process (% of one core, from /proc/<pid>/stat utime+stime),
* deadline misses: publish steps published later than one publish period after their stamp
  (the node's own count, from /diagnostics),
* command-to-state latency: from the client's publish to the first modal_state it receives
  whose effort differs from the one before (end to end over DDS), p50/p99/max, and the node's
  own receipt-to-publish p99,
* output rate and the real-time factor (stamp span / receipt span of modal_state),

beside the rclpy floor measured in the same run: an empty node with one timer at the same rate
and the same executor and spin loop (``--floor`` runs that node).

Targets: CPU <= 20 % of one core, deadline misses < 0.1 %, latency p99 <= 5 ms,
real-time factor 1.000 +/- 0.002 over 60 s.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

TICKS = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float:
    f = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(f[11]) + int(f[12])) / TICKS


def floor_main(executor: str, rate_hz: float) -> int:
    """
    Run an empty node with one timer and print the lateness of its callbacks.

    Prints {late_pct, late_p99_ms}, late meaning more than one period after the timer's
    nominal schedule (the node's definition of a deadline miss).
    """
    import json

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    node = rclpy.create_node('bench_floor')
    period = 1.0 / rate_hz
    stamps = []
    node.create_timer(period, lambda: stamps.append(time.monotonic()))
    if executor == 'events':
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(node)
    while rclpy.ok() and not stop:
        ex.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    t = np.array(stamps[int(2 * rate_hz):])          # skip start-up
    print(json.dumps(slot_misses(t, period)), flush=True)
    return 0


def slot_misses(t: np.ndarray, period: float) -> dict:
    """
    Count the deadline misses of callbacks at times ``t`` on the grid t[0] + n·period.

    A slot is missed when no callback runs within one period after it (the node's
    definition: an output published more than a period after its stamp). Also the p99 of
    the delay from each slot to the first callback at or after it.
    """
    if t.size < 10:
        return {'late_pct': float('nan'), 'late_p99_ms': float('nan')}
    slots = t[0] + period * np.arange(int((t[-1] - t[0]) / period) + 1)
    first = np.searchsorted(t, slots - 1e-9)
    ok = first < t.size
    delay = np.full(slots.size, np.inf)
    delay[ok] = t[first[ok]] - slots[ok]
    return {'late_pct': 100 * float(np.mean(delay > period)),
            'late_p99_ms': 1e3 * float(np.percentile(delay[np.isfinite(delay)], 99))}


def sleep_floor(rate_hz: float, duration: float) -> dict:
    """
    Measure the scheduling jitter of this machine, with no ROS at all.

    A plain Python loop sleeps to a fixed schedule.
    """
    period = 1.0 / rate_hz
    late = []
    nxt = time.perf_counter()
    end = nxt + duration
    while nxt < end:
        nxt += period
        d = nxt - time.perf_counter()
        if d > 0:
            time.sleep(d)
        late.append(time.perf_counter() - nxt)
    late = np.array(late)
    return {'late_pct': 100 * float(np.mean(late > period)),
            'late_p99_ms': 1e3 * float(np.percentile(late, 99))}   # same definition, no skips


def measure_floor(executor: str, rate_hz: float, duration: float) -> tuple[float, dict]:
    import json
    env = dict(os.environ, ROS_DOMAIN_ID='99', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    p = subprocess.Popen([sys.executable, __file__, '--floor', executor, str(rate_hz)], env=env,
                         stdout=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)
        a, t = cpu_s(p.pid), time.monotonic()
        time.sleep(duration)
        cpu = 100 * (cpu_s(p.pid) - a) / (time.monotonic() - t)
    finally:
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=10)
    try:
        stats = json.loads(out.strip().splitlines()[-1])
    except (ValueError, IndexError):
        stats = {'late_pct': float('nan'), 'late_p99_ms': float('nan')}
    return cpu, stats


def measure_node(executor: str, tick: str, duration: float) -> dict:
    from hydroelastic_ros.ros.testing import running_node
    params = {'gravity_mps2': 0.0, 'integration_rate_hz': 1000.0, 'publish_rate_hz': 250.0,
              'command_timeout_s': 1.0}
    with running_node(params, node_args=['--executor', executor, '--tick', tick],
                      topics=('modal_state',)) as node:
        node.wait_for_outputs(250, timeout=10)
        node.clear()
        a, t0 = cpu_s(node.proc.pid), time.monotonic()
        lat = []
        level = 0
        t_end = t0 + duration
        while time.monotonic() < t_end:
            before = node.messages('modal_state')
            eff0 = list(before[-1].effort) if before else None
            n0 = len(before)
            level ^= 1
            sent = node.send([0.0, 0.0, 1000.0 * level, 0.0, 0.0, 0.0])
            deadline = time.monotonic() + 0.05
            found = False
            while time.monotonic() < deadline:
                msgs = node.messages('modal_state')
                if len(msgs) > n0:
                    recv = node.recv_ns['modal_state']
                    for i in range(n0, len(msgs)):
                        if eff0 is not None and list(msgs[i].effort) != eff0 and not found:
                            lat.append((recv[i] - sent) * 1e-9)
                            found = True
                            break
                        eff0 = list(msgs[i].effort)
                    n0 = len(msgs)
                if found:
                    time.sleep(max(0.0, deadline - time.monotonic()))
                    break
                time.sleep(0.0002)
        cpu = 100 * (cpu_s(node.proc.pid) - a) / (time.monotonic() - t0)
        out = node.outputs()
        diag = node.diagnostics(timeout=3.0)
    stamps, recv = out['t_ns'], out['recv_ns']
    span_s = (stamps[-1] - stamps[0]) * 1e-9
    rtf = span_s / ((recv[-1] - recv[0]) * 1e-9)
    lat = np.array(lat)
    pubs = int(diag['publishes'])
    return {'cpu_pct': cpu, 'rate_hz': (len(stamps) - 1) / ((recv[-1] - recv[0]) * 1e-9),
            'rtf': rtf, 'latency_p50_ms': 1e3 * np.percentile(lat, 50),
            'latency_p99_ms': 1e3 * np.percentile(lat, 99), 'latency_max_ms': 1e3 * lat.max(),
            'latency_n': lat.size, 'node_latency_p99_ms': float(diag['latency_p99_ms']),
            'deadline_miss_pct': 100 * int(diag['deadline_misses']) / max(pubs, 1),
            'tick_overruns': int(diag['tick_overruns']),
            'step_overruns': int(diag['step_overruns']), 'ticks': int(diag['ticks'])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--duration', type=float, default=60.0)
    p.add_argument('--configs', default='events:publish,events:step,single:publish')
    p.add_argument('--floor', nargs=2, metavar=('EXECUTOR', 'RATE'), help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.floor:
        return floor_main(a.floor[0], float(a.floor[1]))
    print(f'hydroelastic_node bench: 1000 Hz integration, 250 Hz publish, {a.duration:g} s per '
          f'configuration, {os.cpu_count()} cores')
    for cfg in a.configs.split(','):
        executor, tick = cfg.split(':')
        rate = 250.0 if tick == 'publish' else 1000.0
        floor, fstats = measure_floor(executor, rate, min(a.duration, 20.0))
        sl = sleep_floor(250.0, min(a.duration, 10.0))
        r = measure_node(executor, tick, a.duration)
        print(f'  floors: empty rclpy node, {rate:g} Hz timer: cpu {floor:4.1f} %, callbacks '
              f'more than a period late {fstats["late_pct"]:.3f} % (p99 lateness '
              f'{fstats["late_p99_ms"]:.2f} ms); plain Python sleep loop at 250 Hz: '
              f'{sl["late_pct"]:.3f} % late (p99 {sl["late_p99_ms"]:.2f} ms)', flush=True)
        print(f'{executor:>6}:{tick:<7} cpu {r["cpu_pct"]:5.1f} % (rclpy floor {floor:4.1f} % '
              f'for a {rate:g} Hz timer)  deadline misses {r["deadline_miss_pct"]:.3f} %  '
              f'latency p50/p99/max {r["latency_p50_ms"]:.2f}/{r["latency_p99_ms"]:.2f}/'
              f'{r["latency_max_ms"]:.2f} ms (n={r["latency_n"]}, node-side p99 '
              f'{r["node_latency_p99_ms"]:.2f} ms)  rate {r["rate_hz"]:.2f} Hz  '
              f'RTF {r["rtf"]:.5f}  tick/step overruns {r["tick_overruns"]}/'
              f'{r["step_overruns"]} of {r["ticks"]} ticks', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
