"""
Stepper throughput and accuracy: compiled vs pure Python, and against scipy's DOP853.

    .venv/bin/python bench/bench_stepper.py [--quick] [--seconds S]

(a) Throughput at 1 kHz with the shipped Case A basis and the default run configuration:
    the stepper alone, the bare Runner (no output I/O) and ``hydroelastic_replay`` on a
    generated command MCAP, each with the compiled block stepper and the pure-Python loop
    (``HYDROELASTIC_PURE_PYTHON=1``), in multiples of real time.

(c) Cost per step with the distributed vehicle loads (core/loads/vehicle_loads.py: 66 strips, four
    fins, hull lift, a current), compiled and pure Python, side by side with the loads off.

(b) The same coupled equations integrated by ``scipy.integrate.solve_ivp(method='DOP853')``,
    segment by segment between command changes (the wrench is piecewise constant; each
    segment is a smooth initial-value problem, so neither method straddles a jump). The
    right-hand side reuses :func:`rigid.kinematics` / :func:`rigid.accelerations` and the
    modal equations η̈ + 2ζω η̇ + ω² η = ψᵀf(q(t), wrench) with the gravity/buoyancy load
    evaluated at the *current* attitude (continuous time).

    Reference: DOP853 at rtol 1e-13 (checked against rtol 1e-12). That is the fair
    reference because it solves the continuous problem that both methods approximate. The
    stepper at dt/8 is not: the ZOH is exact for the held wrench, but the stepper holds the
    body-frame gravity load at its start-of-step value, a first-order (dt/2 lag) hold
    whose error is only divided by 8 at dt/8; using it as the reference would hide that
    error of the stepper and charge it to DOP853. The dt/8 stepper is printed too, to show
    that the stepper's error is this hold (it falls ~8x, i.e. O(dt)).

    Errors are max over segment ends of |x - x_ref| / max|x_ref| per group (p, q, ν, η,
    η̇). Speed ratios are printed against DOP853 at rtol 1e-9 and against the cheapest
    DOP853 of an rtol sweep whose errors are all equal to or below the stepper's.
"""
from __future__ import annotations

import argparse
from contextlib import contextmanager
import dataclasses
import os
from pathlib import Path
import sys
import tempfile
import time

from hydroelastic_ros.core.dynamics import fast, rigid
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.stepper import rotation_matrix, Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import default_basis_path
import numpy as np
from scipy.integrate import solve_ivp

GROUPS = ('p', 'q', 'nu', 'eta', 'eta_dot')
# bench (b): the manoeuvre's vehicle has hydrodynamic damping (the default configuration
# has none, so a 10 s thrust manoeuvre would just keep accelerating)
ODE_PARAMS = {'linear_damping': [60.0, 200.0, 200.0, 40.0, 300.0, 300.0],
              'quadratic_damping': [40.0, 400.0, 400.0, 20.0, 200.0, 200.0],
              'initial_rpy_deg': [0.0, 5.0, 0.0]}


@contextmanager
def pure_python(on: bool):
    old = os.environ.get(fast.ENV_DISABLE)
    if on:
        os.environ[fast.ENV_DISABLE] = '1'
    else:
        os.environ.pop(fast.ENV_DISABLE, None)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(fast.ENV_DISABLE, None)
        else:
            os.environ[fast.ENV_DISABLE] = old


def make_stepper(basis, params, python: bool) -> Stepper:
    with pure_python(python):
        st = Stepper(basis, validate(params))
    assert (st.compiled is None) == python, 'compiled stepper unavailable' if not python else ''
    return st


def manoeuvre(seconds: float, rate_hz: float = 20.0):
    """
    Return the commands [(t_s, wrench)] of a weaving, pitching run at ``rate_hz``.

    Surge thrust with a slow pulse, sway, heave, pitch and yaw moments.
    """
    out = []
    for i in range(int(round(seconds * rate_hz))):
        t = i / rate_hz
        out.append((t, np.array([900.0 + 500.0 * np.sin(2 * np.pi * t / 5.0),
                                 80.0 * np.sin(2 * np.pi * t / 3.0), -60.0,
                                 10.0 * np.sin(2 * np.pi * t / 2.0),
                                 150.0 * np.sin(2 * np.pi * t / 4.0),
                                 120.0 * np.cos(2 * np.pi * t / 6.0)])))
    return out


def best_of(fn, repeat: int) -> float:
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def vehicle_basis(basis):
    """
    Return the shipped basis with manoeuvring loads.

    One strip per element (66) of its own radius, hull lift and four tail fins (the tables of
    core/loads/vehicle_loads.py).
    """
    import copy

    from hydroelastic_ros.core.loads.hydrodynamics import Fin, HullHydrodynamics
    x = np.asarray(basis.nodes_x, dtype=float)
    D = 2 * np.sqrt(np.asarray(basis.displaced_line_density) / (np.pi * basis.density_kg_m3))
    hyd = HullHydrodynamics(
        density_kg_m3=float(basis.density_kg_m3), axial_cd=0.25,
        axial_area_m2=float(np.pi * D.max() ** 2 / 4), strip_x_m=0.5 * (x[1:] + x[:-1]),
        strip_length_m=np.diff(x), strip_diameter_m=D, strip_cdc=np.full(x.size - 1, 1.1),
        hull_lift_coefficient=0.4, hull_lift_area_m2=0.3, hull_lift_x_m=-0.5,
        fins=tuple(Fin(f'f{i}', float(x[2]), roll, 0.08, 3.0, 18.0, 0.4, cd0=0.01)
                   for i, roll in enumerate((0.0, 90.0, 180.0, 270.0))))
    b = copy.copy(basis)
    object.__setattr__(b, 'hydrodynamics', hyd)
    object.__setattr__(b, 'centre_of_gravity_m', np.array([0.0, 0.0, -0.02]))
    return b


def bench_loads(basis, repeat: int) -> None:
    """Cost per step with the distributed vehicle loads, side by side with the loads off."""
    vb = vehicle_basis(basis)
    params = {'current_velocity': [0.3, 0.1, 0.0]}
    n_c, n_p = 20_000, 500
    w = np.array([800.0, 20.0, -10.0, 0.0, 5.0, -5.0])
    print(f'\n== (c) vehicle loads: {vb.hydrodynamics.strip_x_m.size} strips, '
          f'{len(vb.hydrodynamics.fins)} fins, hull lift, current; default configuration, '
          f'1 kHz (best of {repeat}) ==')
    print(f'{"us per step":28s} {"loads off":>12s} {"loads on":>12s} {"ratio":>7s}')
    for label, python, n, block in (('compiled, 1000-step blocks', False, n_c, 1000),
                                    ('compiled, 4-step blocks', False, n_c, 4),
                                    ('python', True, n_p, 1)):
        cost = []
        for b in (basis, vb):
            st = make_stepper(b, params, python)

            def run(st=st, n=n, block=block):
                s = st.initial_state()
                for _ in range(n // block):
                    s = st.advance(s, w, block)
            cost.append(best_of(run, repeat if not python else 2) / n * 1e6)
        print(f'{label:28s} {cost[0]:12.2f} {cost[1]:12.2f} {cost[1] / cost[0]:6.1f}x')
    st = make_stepper(vb, params, False)
    print(f'(k = {st.n_modes} modes; 1 kHz live: the compiled step with loads is '
          f'{cost_share(st, w):.2f} % of one core)')


def cost_share(st, w) -> float:
    n = 20_000
    s = st.initial_state()
    t0 = time.perf_counter()
    for _ in range(n // 4):
        s = st.advance(s, w, 4)
    return (time.perf_counter() - t0) / n * 1000 * 100


# --------------------------------------------------------------------------- (a)
def bench_throughput(basis, seconds: float, repeat: int) -> None:
    print(f'== (a) throughput, shipped basis, default configuration, 1 kHz, {seconds:g} s '
          f'manoeuvre (best of {repeat}) ==')
    cmds = manoeuvre(seconds)
    n_steps = int(round(seconds * 1000))
    rows = {}
    for label, python in (('compiled', False), ('python', True)):
        st = make_stepper(basis, {}, python)
        k = st.n_modes
        w = cmds[0][1]

        def blocks(n_block, st=st, w=w):
            s = st.initial_state()
            for _ in range(n_steps // n_block):
                s = st.advance(s, w, n_block)

        def bare_runner(st=st):
            r = Runner(st)
            for t, wr in cmds:
                kc = r.step_at_or_after(int(round(t * 1e9)))
                r.advance_to(kc)
                r.submit('base_link', wr, int(round(t * 1e9)))
            r.advance_to(n_steps)

        rep = repeat if not python else 1
        t_blk = best_of(lambda: blocks(1000), rep)
        t_spp = best_of(lambda: blocks(st.config.steps_per_publish), rep)
        t_run = best_of(bare_runner, rep)
        rows[label] = (k, t_blk, t_spp, t_run)
    print(f'{"":28s} {"compiled":>14s} {"python":>14s} {"speed-up":>9s}')
    for i, name in ((1, 'stepper, 1000-step blocks'), (2, 'stepper, 4-step blocks'),
                    (3, 'bare Runner (no output)')):
        c, p = rows['compiled'][i], rows['python'][i]
        print(f'{name:28s} {c / n_steps * 1e6:9.2f} us/st {p / n_steps * 1e6:9.2f} us/st '
              f'{p / c:8.1f}x')
        print(f'{"  = real-time factor":28s} {seconds / c:12.0f}x  {seconds / p:12.1f}x')
    bench_replay(seconds, cmds, repeat)


def bench_replay(seconds: float, cmds, repeat: int) -> None:
    import argparse as ap

    from hydroelastic_ros.cli.replay import replay
    from hydroelastic_ros.io.encoding.messages import COMMAND_TYPE, wrench_message
    from hydroelastic_ros.io.recording.mcap_io import McapWriter

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / 'cmd.mcap'
        with McapWriter(src) as w:
            w.add_topic('/cmd_wrench', COMMAND_TYPE)
            t_end = int(round(seconds * 1e9))
            for t, wr in cmds:
                tn = int(round(t * 1e9))
                w.write('/cmd_wrench', wrench_message(tn, wr, 'base_link'), tn)
            # a last (zero) command at t_end so that the replay runs the full duration
            w.write('/cmd_wrench', wrench_message(t_end, np.zeros(6), 'base_link'), t_end)
        res = {}
        for label, python in (('compiled', False), ('python', True)):
            args = ap.Namespace(input=str(src), output=str(Path(tmp) / f'out_{label}.mcap'),
                                basis=None, params=None, topic='cmd_wrench', duration=None,
                                force=True, quiet=True)
            best = (float('inf'), None)
            for _ in range(repeat if not python else 1):
                with pure_python(python):
                    t0 = time.perf_counter()
                    summary = replay(args, warn=lambda m: None)
                    wall = time.perf_counter() - t0
                best = min(best, (wall, summary), key=lambda x: x[0])
            res[label] = best
        print(f'hydroelastic_replay, {len(cmds) + 1} commands at 20 Hz, outputs at 250 Hz '
              f'to MCAP:')
        for label in ('compiled', 'python'):
            wall, s = res[label]
            print(f'  {label:9s} {s["steps"]} steps: loop {s["real_time_factor"]:7.1f}x real '
                  f'time ({1e6 / s["steps_per_s"]:6.2f} us/step incl. output messages + MCAP '
                  f'writes); whole call incl. reading/setup {s["duration_s"] / wall:7.1f}x '
                  f'({wall * 1e3:.0f} ms)')


# --------------------------------------------------------------------------- (b)
def segments(cmds, seconds: float, dt: float):
    """[(wrench, n_steps)] with every command change on a step boundary."""
    n_total = int(round(seconds / dt))
    ks = [int(round(t / dt)) for t, _ in cmds] + [n_total]
    return [(w, ks[i + 1] - ks[i]) for i, (_, w) in enumerate(cmds)]


def stepper_run(st: Stepper, segs):
    s = st.initial_state()
    out = []
    for w, n in segs:
        s = st.advance(s, w, n)
        out.append(np.concatenate([s.p, s.q, s.nu, s.eta, s.eta_dot]))
    return np.array(out)


def ode_rhs(st: Stepper):
    model = st.rigid
    k = st.n_modes
    om2 = st.omega ** 2
    c1 = 2.0 * st.zeta * st.omega
    g = st.config.gravity_mps2
    pg = st.psi_gravity

    def rhs(t, y, tau, gen_wrench):
        q, nu = y[3:7], y[7:13]
        pd, qd = rigid.kinematics(q, nu)
        nud = rigid.accelerations(model, q, nu, tau)
        gen = gen_wrench
        if g > 0:
            gen = gen + pg @ (rotation_matrix(q / np.sqrt(q @ q))[2, :] * (-g))
        etadd = gen - c1 * y[13 + k:] - om2 * y[13:13 + k]
        return np.concatenate([pd, qd, nud, y[13 + k:], etadd])
    return rhs


def ode_run(st: Stepper, segs, rtol: float, scales: np.ndarray):
    rhs = ode_rhs(st)
    s0 = st.initial_state()
    y = np.concatenate([s0.p, s0.q, s0.nu, s0.eta, s0.eta_dot])
    atol = rtol * 1e-3 * scales
    t, out, nfev = 0.0, [], 0
    for w, n in segs:
        t1 = t + n * st.dt
        sol = solve_ivp(rhs, (t, t1), y, method='DOP853', rtol=rtol, atol=atol,
                        args=(st.body_wrench(w), st.psi_thrust @ w))
        if not sol.success:
            raise RuntimeError(sol.message)
        nfev += sol.nfev
        y = sol.y[:, -1]
        out.append(y.copy())
        t = t1
    return np.array(out), nfev


def group_slices(k: int):
    return {'p': slice(0, 3), 'q': slice(3, 7), 'nu': slice(7, 13), 'eta': slice(13, 13 + k),
            'eta_dot': slice(13 + k, 13 + 2 * k)}


def errors(traj: np.ndarray, ref: np.ndarray, k: int) -> dict:
    sl = group_slices(k)
    a, b = traj.copy(), ref.copy()
    for x in (a, b):            # compare attitudes as unit quaternions
        x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    return {g: float(np.max(np.abs(a[:, s] - b[:, s])) / np.max(np.abs(b[:, s])))
            for g, s in sl.items()}


def fmt(e: dict) -> str:
    return '  '.join(f'{g}={e[g]:.1e}' for g in GROUPS)


def bench_ode(basis, seconds: float, repeat: int, sweep) -> None:
    print(f'\n== (b) stepper vs solve_ivp(DOP853), {seconds:g} s manoeuvre, commands at 20 Hz '
          f'(piecewise constant), gravity + buoyancy, damping, all wet modes ==')
    cmds = manoeuvre(seconds)
    st = make_stepper(basis, ODE_PARAMS, python=False)
    stp = make_stepper(basis, ODE_PARAMS, python=True)
    st8 = make_stepper(basis, {**ODE_PARAMS, 'integration_rate_hz': 8000.0}, python=False)
    k = st.n_modes
    segs = segments(cmds, seconds, st.dt)
    trj = stepper_run(st, segs)
    t_c = best_of(lambda: stepper_run(st, segs), repeat)
    t_p = best_of(lambda: stepper_run(stp, segs), 1)
    trj_p = stepper_run(stp, segs)
    trj8 = stepper_run(st8, segments(cmds, seconds, st8.dt))
    sl = group_slices(k)
    scales = np.empty(trj.shape[1])
    for g, s in sl.items():
        scales[s] = np.max(np.abs(trj[:, s]))
    print(f'final state: p = {np.array2string(trj[-1, 0:3], precision=2)} m, '
          f'|nu| = {np.linalg.norm(trj[-1, 7:13]):.2f}, max|eta| over segment ends = '
          f'{scales[sl["eta"]][0]:.2e}; {len(segs)} segments, {k} modes')
    t0 = time.perf_counter()
    ref, nf_ref = ode_run(st, segs, 1e-13, scales)
    t_ref = time.perf_counter() - t0
    ref12, _ = ode_run(st, segs, 1e-12, scales)
    e_ref = errors(ref12, ref, k)
    # errors below 10x the reference's own uncertainty are round-off: count them as equal
    floor = {g: max(10.0 * e_ref[g], 1e-13) for g in GROUPS}
    print(f'reference DOP853 rtol 1e-13: {t_ref:.1f} s, {nf_ref} f-evals; '
          f'its distance to rtol 1e-12: {fmt(e_ref)}')
    print(f'round-off floor (10x that, >= 1e-13; errors below it count as equal): {fmt(floor)}')
    e_c = errors(trj, ref, k)
    print('\nerrors vs reference (max over segment ends, relative to max |x_ref|):')
    print(f'  stepper dt=1 ms (compiled)   {fmt(e_c)}')
    print(f'  stepper dt=1 ms (python)     {fmt(errors(trj_p, ref, k))}')
    print(f'  stepper dt=1/8 ms            {fmt(errors(trj8, ref, k))}')
    print(f'  compiled vs python stepper   {fmt(errors(trj, trj_p, k))}')
    print(f'  [alt. reference = stepper dt/8] stepper dt=1 ms {fmt(errors(trj, trj8, k))}')
    print(f'\n{"method":30s} {"time":>10s} {"f-evals":>8s}  errors')
    print(f'{"stepper compiled dt=1 ms":30s} {t_c * 1e3:8.2f}ms {"":>8s}  {fmt(e_c)}')
    print(f'{"stepper python dt=1 ms":30s} {t_p * 1e3:8.1f}ms {"":>8s}')
    results = []
    for rtol in sweep:
        t0 = time.perf_counter()
        trj_d, nf = ode_run(st, segs, rtol, scales)
        t_d = time.perf_counter() - t0
        e_d = errors(trj_d, ref, k)
        results.append((rtol, t_d, nf, e_d))
        print(f'{"DOP853 rtol %.0e" % rtol:30s} {t_d * 1e3:8.0f}ms {nf:8d}  {fmt(e_d)}')
    print()
    for rtol, t_d, nf, e_d in results:
        if rtol == 1e-9:
            worse = [g for g in GROUPS if max(e_c[g], floor[g]) > max(e_d[g], floor[g])]
            better = not worse
            print(f'speed ratio DOP853(rtol 1e-9) / compiled stepper: {t_d / t_c:9.0f}x '
                  f'(python stepper: {t_d / t_p:.1f}x); stepper accuracy '
                  + ('equal or better in every group' if better else
                     f'WORSE in {", ".join(worse)} (see the equal-accuracy ratio)'))
    ok = [r for r in results
          if all(max(r[3][g], floor[g]) <= max(e_c[g], floor[g]) for g in GROUPS)]
    if ok:
        rtol, t_d, nf, e_d = min(ok, key=lambda r: r[1])
        print(f'speed ratio at equal or better accuracy (cheapest DOP853 with every error '
              f"<= the stepper's: rtol {rtol:.0e}): {t_d / t_c:9.0f}x compiled, "
              f'{t_d / t_p:.1f}x python')
    else:
        print('no DOP853 run of the sweep was as inaccurate as the stepper in every group '
              '(the ratios above are then lower bounds at equal accuracy)')
    print("note: the stepper's eta/eta_dot error is its hold of the body-frame gravity/"
          'buoyancy load at the mean of its start- and end-of-step values (O(dt^2): compare the '
          'dt/8 row; with gravity 0 the ZOH is exact and it vanishes to round-off); the rigid '
          'part is RKMK4 (4th-order Lie-group RK) at round-off level')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--quick', action='store_true', help='fewer repeats, shorter rtol sweep')
    ap.add_argument('--skip-ode', action='store_true')
    args = ap.parse_args(argv)
    if not fast.available():
        print(f'compiled stepper unavailable ({fast.unavailable_reason()})', file=sys.stderr)
        return 1
    basis = load_basis(default_basis_path())
    repeat = 2 if args.quick else 5
    print(f'library: {fast.library_path()}')
    # the shipped default vehicle carries the distributed loads; the loads-off figures and
    # the ODE reference (whose right-hand side has no vehicle loads) use its bare hull
    bare = dataclasses.replace(basis, hydrodynamics=None)
    bench_throughput(basis, args.seconds, repeat)
    bench_loads(bare, repeat)
    if not args.skip_ode:
        sweep = (1e-5, 1e-7, 1e-9) if args.quick else (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8,
                                                       1e-9)
        bench_ode(bare, args.seconds, repeat, sweep)
    return 0


if __name__ == '__main__':
    sys.exit(main())
