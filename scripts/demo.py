"""
`make demo`: the main job on the shipped default.

1. The paper body's wet modal bases (Case A, Case B with both free-surface conditions),
   with our Tables 1 and 2 printed beside the paper's.
2. The node on the shipped Case A basis, driven by a separate command process playing
   config/demo_maneuver.yaml (thrust ramp and lateral fin pulses) for about 10 s over real
   DDS, recording MCAP; then a summary (peak tip deflection, dominant frequencies against
   the basis), a replay check of the recording, and a plot of tip deflection and modal
   amplitudes against time.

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


def summarise(rec: Path, out: Path, basis_path: Path) -> None:
    import numpy as np

    from hydroelastic_ros.cli.replay import main as replay_main
    from hydroelastic_ros.io.basis import load_basis
    from hydroelastic_ros.io.mcap_io import read_messages
    from hydroelastic_ros.io.messages import output_arrays

    def arrays(path):
        by = {}
        for r in read_messages(path):
            name = r.topic.rsplit('/', 1)[-1]
            if name in ('odom', 'modal_state', 'tip_deflection'):
                by.setdefault(name, []).append(r.decode())
        out = output_arrays(by)
        out['names'] = list(by['modal_state'][0].name) if by.get('modal_state') else []
        return out

    live = arrays(rec)
    basis = load_basis(basis_path)
    t, tip = live['t'], live['tip']
    i_peak = int(np.argmax(np.abs(tip[:, 2]) + np.abs(tip[:, 1])))
    print(f'\n== summary of {rec.name}: {t.size} output samples over {t[-1]:.2f} s')
    print(f'peak tip deflection: |w| {np.max(np.abs(tip[:, 2])):.3e} m, |v| '
          f'{np.max(np.abs(tip[:, 1])):.3e} m, |u| {np.max(np.abs(tip[:, 0])):.3e} m '
          f'(at t = {t[i_peak]:.3f} s)')
    dt = float(np.median(np.diff(t)))
    for comp, kind in ((2, 'bending_z'), (1, 'bending_y')):
        sig = tip[:, comp] - np.mean(tip[:, comp])
        spec = np.abs(np.fft.rfft(sig * np.hanning(sig.size)))
        freq = np.fft.rfftfreq(sig.size, dt)
        band = freq > 5.0                       # structural modes, not the slow rigid motion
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
        print(f'dominant frequencies (> 5 Hz) of the tip {"wv"[comp == 1]}: {found} Hz; '
              f'basis {kind} '
              f'wet modes: {", ".join(f"{f:.1f}" for f in wet[:3])} Hz '
              f'(resolution {1 / (sig.size * dt):.2f} Hz, Nyquist {0.5 / dt:.0f} Hz)')
    # replay the recording: same stepper, no DDS
    rep = out / (rec.stem + '_replay.mcap')
    rc = replay_main([str(rec), '-o', str(rep), '--force', '-q'])
    if rc == 0:
        again = arrays(rep)
        n = min(again['eta'].size, live['eta'].size) // live['eta'].shape[1]
        scale = np.max(np.abs(live['eta'][:n])) or 1.0
        diff = np.max(np.abs(again['eta'][:n] - live['eta'][:n])) / scale
        print(f'replay of the recording: {n} samples, max |Δη| / max |η| = {diff:.2e}')
    # plot
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax[0].plot(t, tip[:, 2] * 1e3, label='w (z)')
    ax[0].plot(t, tip[:, 1] * 1e3, label='v (y)')
    ax[0].set_ylabel('tip deflection (mm)')
    ax[0].legend()
    names = live['names']                      # the retained modes, as published
    for j in range(min(live['eta'].shape[1], 6)):
        ax[1].plot(t, live['eta'][:, j], lw=0.8, label=str(names[j]))
    ax[1].set_ylabel('modal amplitude η')
    ax[1].set_xlabel('time (s)')
    ax[1].legend(fontsize=7, ncol=3)
    fig.tight_layout()
    png = out / (rec.stem + '.png')
    fig.savefig(png, dpi=110)
    print(f'plot: {png}')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default=str(ROOT / 'out'))
    ap.add_argument('--maneuver', default=str(ROOT / 'config' / 'demo_maneuver.yaml'))
    ap.add_argument('--skip-modes', action='store_true')
    args = ap.parse_args()
    out = Path(args.out)
    if not args.skip_modes:
        import paper_tables
        print('== wet modal bases of the paper body (config/paper_body.yaml)', flush=True)
        paper_tables.main(['--out', str(out / 'paper')])
    from hydroelastic_ros.io.paths import default_basis_path
    rec = run_node_demo(out / 'demo', Path(args.maneuver), None)
    summarise(rec, out / 'demo', default_basis_path())
    return 0


if __name__ == '__main__':
    sys.exit(main())
