"""
`make demo`: the main job on the shipped default.

1. The paper body's wet modal bases (Case A, Case B with both free-surface conditions),
   with our Tables 1 and 2 printed beside the paper's.
2. The node on the default vehicle's basis, driven by a separate command process playing
   config/demo_maneuver.yaml (under a minute: a straight run to terminal speed, a turn by a
   lateral force at the tail, a dive and level-off by a vertical force at the tail) over
   real DDS, recording MCAP; then a summary (terminal speed against the closed form, peak
   tip deflection, dominant frequencies against the basis), a bit-for-bit replay check of
   the recording, and a plot of the track, attitude, tip deflection and modal amplitudes.

Outputs go to out/ (override with --out).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'scripts'))


def ros_env() -> dict:
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(120, 200)))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('OPENBLAS_NUM_THREADS', '1')
    return env


def run_node_demo(out: Path, maneuver: Path, basis: Path | None) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    rec = out / f'demo_{time.strftime("%Y%m%d_%H%M%S")}.mcap'
    env = ros_env()
    args = [sys.executable, '-m', 'hydroelastic_ros.ros.node', '--ros-args',
            '-p', f'record_path:={rec}']
    if basis is not None:
        args += ['-p', f'basis_file:={basis}']
    print(f'\n== node (ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}), recording {rec}', flush=True)
    node = subprocess.Popen(args, env=env)
    try:
        play = subprocess.run([sys.executable, '-m', 'hydroelastic_ros.ros.play', str(maneuver),
                               '--wait-for-subscriber', '20'], env=env, timeout=120)
        if play.returncode != 0:
            raise SystemExit(f'demo: the command process failed ({play.returncode})')
        time.sleep(0.5)
    finally:
        node.send_signal(signal.SIGINT)
        try:
            node.wait(timeout=20)
        except subprocess.TimeoutExpired:
            node.kill()
            raise SystemExit('demo: the node did not stop on SIGINT')
    if node.returncode != 0:
        raise SystemExit(f'demo: the node exited with {node.returncode}')
    return rec


def read_run(path: Path) -> dict:
    """Return the output arrays of a recording and its commands (time, wrench)."""
    import numpy as np

    from hydroelastic_ros.io.encoding.messages import output_arrays, wrench_from_decoded
    from hydroelastic_ros.io.recording.mcap_io import read_messages

    by, cmd_t, cmd_w = {}, [], []
    for r in read_messages(path):
        name = r.topic.rsplit('/', 1)[-1]
        if name in ('odom', 'modal_state', 'tip_deflection'):
            by.setdefault(name, []).append(r.decode())
        elif name == 'cmd_wrench':
            cmd_t.append(r.log_time_ns)                 # when the command takes effect
            cmd_w.append(wrench_from_decoded(r.decode())[1])
    run = output_arrays(by)
    run['names'] = list(by['modal_state'][0].name) if by.get('modal_state') else []
    run['cmd_t_ns'] = np.array(cmd_t, dtype=np.int64)
    run['cmd'] = np.array(cmd_w).reshape(-1, 6)
    return run


def attitude_deg(q):
    """Roll, pitch, yaw (deg, REP-103 Z-Y-X) of quaternions [x, y, z, w]; yaw unwrapped."""
    import numpy as np

    x, y, z, w = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    return np.degrees(np.column_stack([roll, pitch, yaw]))


def phases(man) -> list[tuple[float, float, str]]:
    """Return the control intervals of the manoeuvre: (start s, end s, 'turn' or 'depth')."""
    out = []
    for t0, dur, wr in man.pulses:
        kind = 'turn' if abs(wr[1]) + abs(wr[5]) >= abs(wr[2]) + abs(wr[4]) else 'depth'
        if out and out[-1][2] == kind and abs(out[-1][1] - t0) < 1e-9:
            out[-1] = (out[-1][0], t0 + dur, kind)      # dive and level-off: one interval
        else:
            out.append((t0, t0 + dur, kind))
    return out


def terminal_speed(run, man, basis, t, window_s: float = 4.0) -> None:
    """Print the body-x speed at the end of the straight runs beside the closed forms."""
    import numpy as np

    h = basis.hydrodynamics
    u = run['twist'][:, 0]
    t_straight = min([p[0] for p in phases(man)] + [man.duration_s])
    thrust = float(np.interp(t_straight, man.thrust[:, 0], man.thrust[:, 1]))
    if h is None or thrust <= 0:
        print('terminal speed: no hydrodynamics in the basis or no thrust')
        return
    k_hull = 0.5 * h.density_kg_m3 * h.axial_cd * h.axial_area_m2
    k_fins = 0.5 * h.density_kg_m3 * sum(f.cd0 * f.area_m2 for f in h.fins)
    u_hull = np.sqrt(thrust / k_hull)                   # √(2T / (ρ C_d A_ref))
    u_all = np.sqrt(thrust / (k_hull + k_fins))
    for a, b, what in ((t_straight - window_s, t_straight, 'end of the straight run'),
                       (man.duration_s - window_s, man.duration_s, 'end of the manoeuvre')):
        sel = (t >= a) & (t < b)
        if np.any(sel):
            um = float(np.mean(u[sel]))
            print(f'body-x speed, {what} ({a:.0f}-{b:.0f} s, T = {thrust:g} N): '
                  f'{um:.3f} m/s = {um / u_hull:.3f} x sqrt(2T/(rho C_d A_ref)) = '
                  f'{u_hull:.3f} m/s, {um / u_all:.3f} x {u_all:.3f} m/s with the fin '
                  f'zero-lift drag')
    print(f'  (basis: rho {h.density_kg_m3:g} kg/m3, C_d {h.axial_cd:.4f} on A_ref '
          f'{h.axial_area_m2:.4f} m2; {len(h.fins)} fins, sum cd0 A '
          f'{sum(f.cd0 * f.area_m2 for f in h.fins):.4f} m2)')


def dominant_frequencies(t, tip, basis) -> None:
    """Print the strongest tip-deflection frequencies above 10 Hz beside the basis's."""
    import numpy as np

    # the spectrum needs a uniform sampling: keep the publish grid, drop the extra outputs
    # published at command steps (publish_on_command)
    t = np.asarray(t, dtype=float)
    steps, counts = np.unique(np.round(np.diff(t), 6), return_counts=True)
    dt = float(steps[np.argmax(counts)])         # the publish period: the commonest spacing
    on_grid = np.abs((t - t[0]) / dt - np.round((t - t[0]) / dt)) < 1e-6
    t, tip = t[on_grid], np.asarray(tip)[on_grid]
    for comp, kind in ((2, 'bending_z'), (1, 'bending_y')):
        sig = tip[:, comp] - np.mean(tip[:, comp])
        spec = np.abs(np.fft.rfft(sig * np.hanning(sig.size)))
        freq = np.fft.rfftfreq(sig.size, dt)
        band = freq > 10.0                      # structural modes, not the slow rigid motion
        top = spec[band].max() if np.any(band) else 0.0
        peaks = [i for i in range(1, spec.size - 1) if band[i] and spec[i] > spec[i - 1]
                 and spec[i] >= spec[i + 1] and spec[i] > 0.2 * top]
        chosen = []                             # strongest first, at least 3 Hz apart
        for i in sorted(peaks, key=lambda i: -spec[i]):
            if all(abs(freq[i] - freq[j]) > 3.0 for j in chosen):
                chosen.append(i)
        peaks = chosen[:3]
        wet = sorted(float(f) for f, k in zip(basis.wet_freq_hz, basis.wet_kind) if k == kind)
        found = ', '.join(f'{freq[i]:.1f}' for i in sorted(peaks))
        print(f'dominant frequencies (> 10 Hz) of the tip {"wv"[comp == 1]}: {found} Hz; '
              f'basis {kind} '
              f'wet modes in still water: {", ".join(f"{f:.1f}" for f in wet[:3])} Hz '
              f'(resolution {1 / (sig.size * dt):.2f} Hz, Nyquist {0.5 / dt:.0f} Hz)')


def check_replay(rec: Path, out: Path, live: dict) -> None:
    """Replay the recording without DDS and require the live outputs bit for bit."""
    import numpy as np

    from hydroelastic_ros.cli.replay import main as replay_main

    rep = out / (rec.stem + '_replay.mcap')
    rc = replay_main([str(rec), '-o', str(rep), '--force', '-q'])
    if rc != 0:
        raise SystemExit(f'demo: the replay of {rec.name} failed ({rc})')
    again = read_run(rep)
    common, i_live, i_rep = np.intersect1d(live['t_ns'], again['t_ns'], return_indices=True)
    if common.size < 0.9 * live['t_ns'].size:
        raise SystemExit(f'demo: the replay has {common.size} of the {live["t_ns"].size} '
                         f'live output times')
    keys = ('position', 'orientation', 'twist', 'eta', 'eta_dot', 'generalized_force', 'tip')
    bad = [k for k in keys if k in live
           and not np.array_equal(live[k][i_live], again[k][i_rep])]
    scale = np.max(np.abs(live['eta'][i_live])) or 1.0
    diff = np.max(np.abs(again['eta'][i_rep] - live['eta'][i_live])) / scale
    print(f'replay of the recording: {common.size} samples, max |Δη| / max |η| = {diff:.2e}; '
          f'{"bit for bit equal" if not bad else "DIFFERS in " + ", ".join(bad)}')
    if bad:
        raise SystemExit('demo: the replay differs from the live run')


def summarise(rec: Path, out: Path, basis_path: Path, maneuver: Path) -> None:
    import numpy as np

    from hydroelastic_ros.io.files.basis import load_basis
    from hydroelastic_ros.io.files.maneuver import load_maneuver

    live = read_run(rec)
    basis = load_basis(basis_path)
    man = load_maneuver(maneuver)
    # time from the first command, which the player sends at the manoeuvre's t = 0
    t0_ns = int(live['cmd_t_ns'][0]) if live['cmd_t_ns'].size else int(live['t_ns'][0])
    t = (live['t_ns'] - t0_ns) * 1e-9
    tip = live['tip']
    print(f'\n== summary of {rec.name}: {t.size} output samples over '
          f'{(live["t_ns"][-1] - live["t_ns"][0]) * 1e-9:.2f} s, '
          f'{live["cmd_t_ns"].size} commands')
    terminal_speed(live, man, basis, t)
    lat = np.hypot(tip[:, 1], tip[:, 2])
    parts = []
    for name, a in (('|w| (z)', np.abs(tip[:, 2])), ('|v| (y)', np.abs(tip[:, 1])),
                    ('|u| (x)', np.abs(tip[:, 0])), ('sqrt(v2 + w2)', lat)):
        i = int(np.argmax(a))
        parts.append(f'{name} {a[i] * 1e6:.2f} um at t = {t[i]:.2f} s')
    print('peak tip deflection: ' + ', '.join(parts))
    for a, b, kind in phases(man):
        sel = (t >= a) & (t < b + 2.0)
        ref = (t >= a - 2.0) & (t < a)
        if np.any(sel) and np.any(ref):
            d = tip[sel, 1:] - np.mean(tip[ref, 1:], axis=0)
            i = int(np.argmax(np.hypot(d[:, 0], d[:, 1])))
            print(f'  {kind} {a:.0f}-{b:.0f} s: largest change of the tip deflection from '
                  f'before it, v {d[i, 0] * 1e6:+.2f} um, w {d[i, 1] * 1e6:+.2f} um '
                  f'at t = {t[sel][i]:.2f} s')
    dominant_frequencies(t, tip, basis)
    check_replay(rec, out, live)
    png = plot_run(live, t, man, out / (rec.stem + '.png'))
    print(f'plot: {png}')


def plot_run(run: dict, t, man, png: Path) -> Path:
    """Plot the track, speed, commands, attitude, tip deflection and modal amplitudes."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    keep = (t >= -0.5) & (t <= man.duration_s)      # not the stop after the last command
    t = t[keep]
    pos, tip, eta = run['position'][keep], run['tip'][keep], run['eta'][keep]
    att = attitude_deg(run['orientation'][keep])
    u = run['twist'][keep, 0]
    shade = {'turn': ('tab:orange', 'turn'), 'depth': ('tab:cyan', 'depth change')}
    segments = phases(man)

    def mark(ax):
        seen = set()
        for a, b, kind in segments:
            color, label = shade[kind]
            ax.axvspan(a, b, color=color, alpha=0.15, lw=0,
                       label=None if kind in seen else label)
            seen.add(kind)
        ax.grid(alpha=0.3)

    fig, axs = plt.subplots(4, 2, figsize=(14, 14))
    ax = axs[0, 0]
    ax.plot(pos[:, 0], pos[:, 1], color='0.3', lw=1.2, label='track')
    for a, b, kind in segments:
        sel = (t >= a) & (t < b)
        ax.plot(pos[sel, 0], pos[sel, 1], color=shade[kind][0], lw=3.0,
                label=shade[kind][1])
    ax.plot(pos[0, 0], pos[0, 1], 'ko', ms=5, label='start')
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    ax.legend(uniq.values(), uniq.keys(), fontsize=8)
    ax.set_xlabel('x east (m)')
    ax.set_ylabel('y north (m)')
    ax.set_title('plan view (axes not to scale)')
    ax.grid(alpha=0.3)

    ax = axs[0, 1]
    ax.plot(t, -pos[:, 2], color='tab:blue')
    ax.invert_yaxis()
    mark(ax)
    ax.set_ylabel('depth (m)')
    ax.set_title('depth (world ENU: depth = -z)')
    ax.legend(fontsize=8)

    ax = axs[1, 0]
    tc = (run['cmd_t_ns'] - run['cmd_t_ns'][0]) * 1e-9 if run['cmd_t_ns'].size else t[:0]
    for j, lab in ((0, 'Fx (thrust)'), (1, 'Fy'), (2, 'Fz')):
        ax.plot(tc, run['cmd'][:, j], lw=1.2, label=lab)
    mark(ax)
    ax.set_ylabel('commanded force at the tail (N)')
    ax.set_title('cmd_wrench (body frame FLU)')
    ax.legend(fontsize=8)

    ax = axs[1, 1]
    ax.plot(t, u, color='tab:blue', label='body-x speed u')
    mark(ax)
    ax.set_ylabel('speed (m/s)')
    ax.set_title('body-x speed')
    ax.legend(fontsize=8, loc='lower right')

    ax = axs[2, 0]
    for j, lab in enumerate(('roll', 'pitch (+ nose down)', 'yaw')):
        ax.plot(t, att[:, j], lw=1.2, label=lab)
    mark(ax)
    ax.set_ylabel('attitude (deg)')
    ax.set_title('attitude (REP-103 roll, pitch, yaw)')
    ax.legend(fontsize=8)

    ax = axs[2, 1]
    ax.plot(t, tip[:, 1] * 1e6, lw=0.8, label='v (body y, lateral)')
    ax.plot(t, tip[:, 2] * 1e6, lw=0.8, label='w (body z, vertical)')
    mark(ax)
    ax.set_ylabel('tip deflection (µm)')
    ax.set_title('elastic deflection of the nose')
    ax.legend(fontsize=8)

    names = [str(n) for n in run['names']] or [f'mode {j + 1}' for j in range(eta.shape[1])]
    lateral = [j for j, n in enumerate(names) if 'y' in n.split('_')[1:2]]
    vertical = [j for j in range(len(names)) if j not in lateral]
    for ax, idx, title in ((axs[3, 0], vertical, 'vertical bending and axial modes'),
                           (axs[3, 1], lateral, 'lateral bending modes (the turn)')):
        for j in idx:
            ax.plot(t, eta[:, j] * 1e3, lw=0.8, label=names[j])
        mark(ax)
        ax.set_ylabel('modal amplitude η (10⁻³ √kg m)')
        ax.set_title(title)
        ax.legend(fontsize=8, ncol=2)
    for ax in axs[1:].ravel():
        ax.set_xlabel('time from the first command (s)')
    axs[0, 1].set_xlabel('time from the first command (s)')
    fig.suptitle('hydroelastic_ros demo: default vehicle, config/demo_maneuver.yaml')
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return png


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default=str(ROOT / 'out'))
    ap.add_argument('--maneuver', default=str(ROOT / 'config' / 'demo_maneuver.yaml'))
    ap.add_argument('--skip-modes', action='store_true')
    args = ap.parse_args()
    out = Path(args.out)
    wall0 = time.perf_counter()
    if not args.skip_modes:
        import paper_tables
        print('== wet modal bases of the paper body (config/paper_body.yaml)', flush=True)
        paper_tables.main(['--out', str(out / 'paper')])
    from hydroelastic_ros.io.files.paths import default_basis_path
    rec = run_node_demo(out / 'demo', Path(args.maneuver), None)
    summarise(rec, out / 'demo', default_basis_path(), Path(args.maneuver))
    print(f'demo wall time: {time.perf_counter() - wall0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
