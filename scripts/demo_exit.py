"""
`make demo-exit`: a vertical launch through the free surface, to apex and back in.

1. The paper body's basis family over the wetted fraction (``hydroelastic_modes
   --wetted-fractions 0:1:21``, ``none``, into out/exit/family.npz; reused when present).
2. ``hydroelastic_replay`` of one zero command with the family as ``basis_file`` and the
   launch as parameters: nose up from 10 m depth (``initial_position`` [0, 0, −10],
   ``initial_rpy_deg`` [0, −90, 0]) at 15 m/s along the axis (``initial_velocity``), for
   4 s, under ``exit_force_model`` lagrange (the default) and momentum.
3. A plot (out/exit/launch.png) of the wetted fraction, the vertical speed, the tip
   deflection and the instantaneous first wet bending frequency against time, read back
   from the replay's MCAP, and the peak tip deflection and when it occurs.

Outputs go to out/exit/ (override with --out).
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

LAUNCH = {'initial_position': [0.0, 0.0, -10.0], 'initial_rpy_deg': [0.0, -90.0, 0.0],
          'initial_velocity': [15.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
DURATION_S = 4.0


def _yaml(params: dict) -> str:
    lines = ['hydroelastic_node:', '  ros__parameters:']
    for k, v in params.items():
        lines.append(f'    {k}: {v!r}' if not isinstance(v, str) else f"    {k}: '{v}'")
    return '\n'.join(lines) + '\n'


def read_run(path: Path) -> dict:
    """Time series of one replay output (numpy arrays, t in s from the first output)."""
    import numpy as np

    from hydroelastic_ros.core.dynamics.stepper import rotation_matrix
    from hydroelastic_ros.io.recording.mcap_io import read_messages
    rows = {'odom': {}, 'tip': {}, 'imm': {}, 'freq': {}}
    label = ''
    for rec in read_messages(path):
        t = rec.log_time_ns
        if rec.topic == '/odom':
            m = rec.decode()
            q = m.pose.pose.orientation
            R = rotation_matrix(np.array([q.x, q.y, q.z, q.w]))
            v = m.twist.twist.linear
            rows['odom'][t] = (m.pose.pose.position.z, float((R @ [v.x, v.y, v.z])[2]))
        elif rec.topic == '/tip_deflection':
            m = rec.decode()
            rows['tip'][t] = (m.vector.x, m.vector.y, m.vector.z)
        elif rec.topic == '/immersion':
            rows['imm'][t] = rec.decode().data
        elif rec.topic == '/wet_frequencies':
            m = rec.decode()
            label = m.layout.dim[0].label
            rows['freq'][t] = list(m.data)
    ts = sorted(rows['odom'])
    names = label.split(':', 1)[1].split(',')
    out = {'t': (np.array(ts) - ts[0]) * 1e-9,
           'z': np.array([rows['odom'][t][0] for t in ts]),
           'vz': np.array([rows['odom'][t][1] for t in ts]),
           'tip': np.array([rows['tip'][t] for t in ts]),
           's': np.array([rows['imm'][t] for t in ts]),
           'f_bend1': np.array([rows['freq'][t][names.index('bend_z_1')] for t in ts])}
    return out


def main(argv=None) -> int:
    """Run the demo (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--out', default=str(ROOT / 'out' / 'exit'))
    args = ap.parse_args(argv)
    import numpy as np

    from hydroelastic_ros.cli.modes import main as modes_main
    from hydroelastic_ros.cli.replay import main as replay_main
    from hydroelastic_ros.io.encoding.messages import COMMAND_TYPE, wrench_message
    from hydroelastic_ros.io.recording.mcap_io import McapWriter

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fam = out / 'family.npz'
    if not fam.exists():
        print('1. basis family of the paper body, 21 fractions (hydroelastic_modes)')
        if modes_main([str(ROOT / 'config' / 'paper_body.yaml'), '-o', str(fam),
                       '--wetted-fractions', '0:1:21', '-q']) != 0:
            return 1
    else:
        print(f'1. basis family: reusing {fam}')
    cmd = out / 'launch_cmd.mcap'
    if cmd.exists():
        cmd.unlink()
    with McapWriter(cmd) as w:                 # one zero command: a free launch
        w.add_topic('/cmd_wrench', COMMAND_TYPE)
        w.write('/cmd_wrench', wrench_message(0, [0.0] * 6, 'base_link'), 0)
    runs = {}
    for model in ('lagrange', 'momentum'):
        par = out / f'launch_{model}.yaml'
        par.write_text(_yaml(dict(LAUNCH, basis_file=str(fam), exit_force_model=model)))
        res = out / f'launch_{model}.mcap'
        print(f'2. replay: vertical launch from 10 m at 15 m/s, {model}')
        if replay_main([str(cmd), '-o', str(res), '--params', str(par), '--duration',
                        str(DURATION_S), '--force']) != 0:
            return 1
        runs[model] = read_run(res)
    for model, r in runs.items():
        mag = np.abs(r['tip']).max(axis=1)
        k = int(np.argmax(mag))
        wet = np.flatnonzero(r['s'] < 1.0)
        back = np.flatnonzero((np.arange(r['s'].size) > wet[0]) & (r['s'] > 0.0) &
                              (r['vz'] < 0)) if wet.size else []
        print(f'{model:>9}: peak tip deflection {mag[k]:.3e} m at t = {r["t"][k]:.3f} s '
              f'(s = {r["s"][k]:.3f}, component {"uvw"[int(np.argmax(np.abs(r["tip"][k])))]}); '
              f'apex z = {r["z"].max():.2f} m at t = {r["t"][int(np.argmax(r["z"]))]:.3f} s; '
              f'leaves the water at t = {r["t"][np.flatnonzero(r["s"] == 0)[0]]:.3f} s'
              + (f', re-enters at t = {r["t"][back[0]]:.3f} s' if len(back) else ''))
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for model, r in runs.items():
        ls = '-' if model == 'lagrange' else '--'
        ax[0].plot(r['t'], r['s'], ls, label=model)
        ax[1].plot(r['t'], r['vz'], ls, label=model)
        ax[2].plot(r['t'], r['tip'][:, 0] * 1e3, ls, label=f'{model}: axial u')
        ax[3].plot(r['t'], r['f_bend1'], ls, label=model)
    ax[0].set_ylabel('wetted fraction s')
    ax[1].set_ylabel('vertical speed (m/s)')
    ax[2].set_ylabel('tip deflection (mm)')
    ax[3].set_ylabel('1st wet bending (Hz)')
    ax[3].set_xlabel('t (s)')
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_title('paper body: vertical launch from 10 m at 15 m/s (basis family, 21 fractions)')
    fig.tight_layout()
    fig.savefig(out / 'launch.png', dpi=110)
    print(f'3. plot: {out / "launch.png"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
