"""
Benchmark of ``hydroelastic_node`` at 1 kHz integration / 250 Hz publishing (doc/realtime.md).

    .venv/bin/python bench/bench_node.py [--duration 60] [--configs on,off] [--loads idle,busy]

For each load (``idle``; ``busy``: one CPU-burning process, started and stopped by this bench
by its PID, keeps another core busy) the floors and the node are measured side by side:

* the floors: a plain Python loop sleeping to absolute deadlines at 250 Hz, an empty
  rclpy node with a 250 Hz timer on the EventsExecutor (``--floor`` runs that node), and
  the latency floor, an rclpy node that answers each command in its callback (``--echo``),
  measured with the same client as the node;
* the node, once per configuration (``on``/``off``: ``--publish-on-command``; the native
  loop by default; ``python:on`` for ``--native-publish off``, ``executor:on`` for the
  native loop with the commands taken by the executor, its fallback), as a separate
  process on its own ROS domain, gravity off so that the generalized force changes only with
  the command. A client (an rclpy node on the EventsExecutor, as the node's; ``@single``: a
  SingleThreadedExecutor) sends a command every 50 ms, alternating two levels, waits on its
  subscription callback (not by polling) and measures

  * CPU of the node process (% of one core, from /proc/<pid>/stat utime+stime),
  * late publishes: outputs published more than one publish period after their stamp (the
    node's own count, from /diagnostics), against the sleep loop's late slots,
  * command-to-state latency: from the client's publish to the first modal_state it receives
    whose effort differs from the one before (end to end over DDS), p50/p99/max, and the
    node's own receipt-to-publish p99,
  * the real-time factor: stamp span / receipt span of modal_state over the run,
  * the VM's steal time over the same span (/proc/stat, % of all CPUs' time): the share the
    hypervisor gave to others, which neither the node nor the floors can help.

Targets (issue 8): CPU <= 10 % of one core, late publishes <= the sleep loop + 0.1 pp,
latency p99 <= 2 ms, real-time factor 1.000 +/- 0.001 over 60 s, under both loads. The last
lines are the table for the README, in Markdown.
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


def steal_ticks() -> tuple[int, int]:
    """Return (steal, total) of the machine's CPU time in clock ticks (/proc/stat, all CPUs)."""
    f = [int(x) for x in Path('/proc/stat').read_text().split('\n', 1)[0].split()[1:]]
    return f[7] if len(f) > 7 else 0, sum(f[:8])


def steal_pct(before: tuple[int, int]) -> float:
    """Return the share of the CPU time the hypervisor stole since ``before`` (%)."""
    s, t = steal_ticks()
    return 100.0 * (s - before[0]) / max(t - before[1], 1)


def spin_until_stopped(node, ex, stop: list) -> None:
    """Spin ``node`` on ``ex`` in 0.1 s slices until ``stop`` fills (a signal), then shut down."""
    import rclpy
    ex.add_node(node)
    while rclpy.ok() and not stop:
        ex.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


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
    spin_until_stopped(node, ex, stop)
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
    st = steal_ticks()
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
            'late_p99_ms': 1e3 * float(np.percentile(late, 99)),   # same definition, no skips
            'steal_pct': steal_pct(st)}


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


def command_latencies(node, duration: float) -> list[float]:
    """
    Send a command every 50 ms for ``duration`` s; the latency of each to its effect.

    From the client's publish to the first modal_state it receives whose effort changed
    (the command's generalized force), in seconds.
    """
    lat = []
    level = 0
    t_end = time.monotonic() + duration
    while time.monotonic() < t_end:
        seen = node.count('modal_state')
        last, _ = node.message_range('modal_state', max(seen - 1, 0))
        eff0 = list(last[-1].effort) if last else None
        level ^= 1
        sent = node.send([0.0, 0.0, 1000.0 * level, 0.0, 0.0, 0.0])
        deadline = time.monotonic() + 0.05
        found = False
        while not found:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            # woken by the client's subscription callback (no polling of the GIL)
            n = node.wait_beyond('modal_state', seen, left)
            msgs, recv = node.message_range('modal_state', seen)
            for m, r in zip(msgs, recv):
                if eff0 is not None and list(m.effort) != eff0:
                    lat.append((r - sent) * 1e-9)
                    found = True
                    break
                eff0 = list(m.effort)
            seen = n
        time.sleep(max(0.0, deadline - time.monotonic()))
    return lat


def echo_main() -> int:
    """
    Run the latency floor: a minimal rclpy node that answers each command at once.

    Its cmd_wrench callback (raw bytes, EventsExecutor) publishes a JointState whose effort
    is the command's force; a 250 Hz timer republishes the last one. Python and rclpy
    only: what a command costs from the client's publish to its effect with no work at all.
    """
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from hydroelastic_ros.io.encoding.cdr_fast import decode_wrench
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    node = rclpy.create_node('hydroelastic_node')
    pub = node.create_publisher(JointState, 'modal_state', 10)
    msg = JointState(name=['m'], position=[0.0], velocity=[0.0], effort=[0.0])

    def publish():
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)

    def on_command(raw):
        got = decode_wrench(raw)
        if got is not None:
            msg.effort = [float(got[1][2])]
            publish()
    node.create_subscription(WrenchStamped, 'cmd_wrench', on_command, 100, raw=True)
    node.create_timer(0.004, publish)
    ex = EventsExecutor()
    spin_until_stopped(node, ex, stop)
    return 0


def measure_commands(node, duration: float) -> tuple[np.ndarray, float, float]:
    """
    Run :func:`command_latencies` on a started node: (latencies s, CPU %, VM steal %).

    After its first outputs; CPU of the node process and the machine's steal time over the
    same span.
    """
    node.wait_for_outputs(250, timeout=10)
    node.clear()
    a, t0, st = cpu_s(node.proc.pid), time.monotonic(), steal_ticks()
    lat = command_latencies(node, duration)
    cpu = 100 * (cpu_s(node.proc.pid) - a) / (time.monotonic() - t0)
    return (np.array(lat) if lat else np.array([np.nan])), cpu, steal_pct(st)


def measure_echo(duration: float) -> dict:
    """Latency and CPU of the echo floor (:func:`echo_main`), with the node bench's client."""
    from hydroelastic_ros.ros.testing import running_node
    with running_node({}, topics=('modal_state',), executor='events',
                      command=[sys.executable, __file__, '--echo']) as node:
        lat, cpu, steal = measure_commands(node, duration)
    return {'cpu_pct': cpu, 'latency_p50_ms': 1e3 * np.percentile(lat, 50),
            'latency_p99_ms': 1e3 * np.percentile(lat, 99), 'late_pct': float('nan'),
            'steal_pct': steal}


def measure_node(loop: str, poc: str, duration: float,
                 subscribe_all: bool = False, client: str = 'events') -> dict:
    from hydroelastic_ros.ros.testing import OUTPUTS, running_node
    params = {'gravity_mps2': 0.0, 'integration_rate_hz': 1000.0, 'publish_rate_hz': 250.0,
              'command_timeout_s': 1.0}
    # python: --native-publish off; executor: --command-intake executor
    args = ['--publish-on-command', poc] + \
        (['--native-publish', 'off'] if loop == 'python' else []) + \
        (['--command-intake', 'executor'] if loop == 'executor' else [])
    # the client takes modal_state only (the node encodes and publishes no topic that nobody
    # takes), or every output topic (+all)
    topics = tuple(OUTPUTS) if subscribe_all else ('modal_state',)
    with running_node(params, node_args=args, topics=topics, executor=client) as node:
        lat, cpu, steal = measure_commands(node, duration)
        out = node.outputs()
        diag = node.diagnostics(timeout=3.0)
    stamps, recv = out['t_ns'], out['recv_ns']
    span_s = (stamps[-1] - stamps[0]) * 1e-9
    rtf = span_s / ((recv[-1] - recv[0]) * 1e-9)
    pubs = int(diag['publishes'])
    return {'cpu_pct': cpu, 'rtf': rtf, 'latency_p50_ms': 1e3 * np.percentile(lat, 50),
            'latency_p99_ms': 1e3 * np.percentile(lat, 99), 'latency_max_ms': 1e3 * lat.max(),
            'latency_n': int(np.isfinite(lat).sum()),
            'node_latency_p99_ms': float(diag['latency_p99_ms']),
            'late_pct': 100 * int(diag['deadline_misses']) / max(pubs, 1),
            'publishes_per_s': pubs / max(float(diag['step_time_s']) - stamps[0] * 1e-9, 1e-9),
            'tick_work_max_ms': float(diag['tick_work_max_ms']),
            'tick_overruns': int(diag['tick_overruns']),
            'step_overruns': int(diag['step_overruns']), 'ticks': int(diag['ticks']),
            'steal_pct': steal}


class Burner:
    """One CPU-burning process, started and stopped by its PID (a context manager)."""

    def __init__(self):
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> 'Burner':
        self.proc = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
        return self

    def __exit__(self, *exc) -> None:
        p = self.proc
        if p is not None and p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()


def verdicts(r: dict, sleep_late_pct: float) -> dict:
    """Each target of issue 8: True when met."""
    return {'cpu': r['cpu_pct'] <= 10.0,
            'late': r['late_pct'] <= sleep_late_pct + 0.1,
            'latency': r['latency_p99_ms'] <= 2.0,
            'rtf': abs(r['rtf'] - 1.0) <= 0.001}


def _ok(b: bool) -> str:
    return 'ok' if b else 'MISS'


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    p.add_argument('--duration', type=float, default=60.0,
                   help='seconds per node configuration (targets: 60)')
    p.add_argument('--floor-duration', type=float, default=20.0,
                   help='seconds per floor measurement (the sleep loop: --duration)')
    p.add_argument('--configs', default='on,off',
                   help='comma-separated [native:|executor:|python:]on|off[+all][@single] '
                   '(publish_on_command; +all: the client subscribes to every output topic, '
                   'not modal_state only; @single: the client spins a SingleThreadedExecutor, '
                   'not the EventsExecutor)')
    p.add_argument('--loads', default='idle,busy', help='idle, busy (one CPU burner) or both')
    p.add_argument('--floor', nargs=2, metavar=('EXECUTOR', 'RATE'), help=argparse.SUPPRESS)
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['--echo']:          # the latency floor (running_node adds --ros-args)
        return echo_main()
    a = p.parse_args(argv)
    if a.floor:
        return floor_main(a.floor[0], float(a.floor[1]))
    print(f'hydroelastic_node bench: 1000 Hz integration, 250 Hz publish, commands every 50 ms, '
          f'{a.duration:g} s per configuration, {os.cpu_count()} cores', flush=True)
    rows = []
    for load in a.loads.split(','):
        burner = Burner() if load == 'busy' else None
        if burner is not None:
            burner.__enter__()
            print(f'  [{load}] CPU burner started, pid {burner.proc.pid}', flush=True)
        try:
            # as long as a node run: a VM stall of tens of ms (its steal time) comes about
            # once a minute here, and a shorter floor would miss it more often than the node
            sl = sleep_floor(250.0, a.duration)
            fcpu, fstats = measure_floor('events', 250.0, a.floor_duration)
            print(f'  [{load}] floors: sleep loop {sl["late_pct"]:.3f} % late (p99 lateness '
                  f'{sl["late_p99_ms"]:.2f} ms, steal {sl["steal_pct"]:.2f} %); empty rclpy '
                  f'node, 250 Hz timer: cpu '
                  f'{fcpu:.1f} %, {fstats["late_pct"]:.3f} % late (p99 '
                  f'{fstats["late_p99_ms"]:.2f} ms)', flush=True)
            rows.append((load, 'sleep loop 250 Hz', sl, None))
            rows.append((load, 'empty rclpy node, 250 Hz timer',
                         {'cpu_pct': fcpu, 'late_pct': fstats['late_pct']}, None))
            echo = measure_echo(a.floor_duration)
            print(f'  [{load}] latency floor: an rclpy node answering each command in its '
                  f'callback: p50/p99 {echo["latency_p50_ms"]:.2f}/'
                  f'{echo["latency_p99_ms"]:.2f} ms (steal {echo["steal_pct"]:.2f} %)',
                  flush=True)
            rows.append((load, 'echo node (rclpy callback answers the command)', echo, None))
            for cfg in a.configs.split(','):
                cfg, _, client = cfg.partition('@')
                client = client or 'events'
                every = cfg.endswith('+all')
                loop, _, poc = cfg.removesuffix('+all').rpartition(':')
                loop = loop or 'native'
                r = measure_node(loop, poc, a.duration, every, client)
                poc = poc + (', every output subscribed' if every else '') + \
                    (f', {client} client' if client != 'events' else '')
                v = verdicts(r, sl['late_pct'])
                print(f'  [{load}] node {loop} loop, publish_on_command={poc}: cpu '
                      f'{r["cpu_pct"]:.1f} % [{_ok(v["cpu"])}]  late {r["late_pct"]:.3f} % '
                      f'[{_ok(v["late"])}]  latency p50/p99/max {r["latency_p50_ms"]:.2f}/'
                      f'{r["latency_p99_ms"]:.2f}/{r["latency_max_ms"]:.2f} ms '
                      f'[{_ok(v["latency"])}] (n={r["latency_n"]}, node-side p99 '
                      f'{r["node_latency_p99_ms"]:.2f} ms)  RTF {r["rtf"]:.5f} '
                      f'[{_ok(v["rtf"])}]  tick work max {r["tick_work_max_ms"]:.2f} ms, '
                      f'overruns tick/step {r["tick_overruns"]}/{r["step_overruns"]} of '
                      f'{r["ticks"]} ticks; steal {r["steal_pct"]:.2f} %', flush=True)
                mode = {'native': '', 'python': ', --native-publish off',
                        'executor': ', commands taken by the executor'}[loop]
                rows.append((load, f'hydroelastic_node{mode}, publish_on_command {poc}', r, v))
        finally:
            if burner is not None:
                burner.__exit__(None, None, None)
    print('\n| load | loop | CPU (% of a core) | late publishes | latency p50 / p99 (ms) '
          '| RTF | VM steal | targets |')
    print('|---|---|---|---|---|---|---|---|')
    for load, name, r, v in rows:
        cpu = f'{r["cpu_pct"]:.1f}' if 'cpu_pct' in r else '–'
        lat = (f'{r["latency_p50_ms"]:.2f} / {r["latency_p99_ms"]:.2f}'
               if 'latency_p99_ms' in r else '–')
        rtf = f'{r["rtf"]:.4f}' if 'rtf' in r else '–'
        tv = '–' if v is None else ('all met' if all(v.values()) else
                                    'missed: ' + ', '.join(k for k, ok in v.items() if not ok))
        steal = f'{r["steal_pct"]:.2f} %' if 'steal_pct' in r else '–'
        print(f'| {load} | {name} | {cpu} | {r["late_pct"]:.3f} % | {lat} | {rtf} | {steal} '
              f'| {tv} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
