"""
Benchmark of the axisymmetric ring-source BEM on the seed paper's body (plain script).

Body: flat tail disk at x = 0 (r 0 -> 0.25), cylinder r = 0.25 to x = 3.1, cone to a point at
x = 3.3; rho = 1000.  Prints the solve time at 320 panels (assembly + both LU factorisations +
rigid right-hand sides, median of several runs), the 6x6 rigid added mass about the centre
of volume, C_a sway = A22/(rho V), convergence with N and Richardson extrapolation, and, when
capytaine is importable (optional ``bench`` extra), the same matrix from a 3-D panel mesh.

Run:  python bench/bench_bem.py [--runs 7] [--no-capytaine]
"""
from __future__ import annotations

import argparse
import time

from hydroelastic_ros.core.modal.bem import _rigid_from_bem, AxisymmetricBEM, richardson
from hydroelastic_ros.core.modal.dofs import RIGID_DOFS
from hydroelastic_ros.core.modal.geometry import Meridian
import numpy as np

RHO = 1000.0
PAPER = [[0.0, 0.0], [0.0, 0.25], [3.1, 0.25], [3.3, 0.0]]


def solve(meridian, n, origin_x):
    bem = AxisymmetricBEM(meridian.panelize(n))
    return _rigid_from_bem(bem, RHO, origin_x)


def timed(meridian, n, origin_x, runs):
    panels = meridian.panelize(n)
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        bem = AxisymmetricBEM(panels)
        A, _ = _rigid_from_bem(bem, RHO, origin_x)
        ts.append(time.perf_counter() - t0)
    return A, float(np.median(ts)), ts


def print_matrix(A, title):
    print(title)
    print('          ' + ''.join(f'{d:>12s}' for d in RIGID_DOFS))
    for i, d in enumerate(RIGID_DOFS):
        print(f'{d:>10s}' + ''.join(f'{v:12.4f}' for v in A[i]))


def capytaine_added_mass(meridian, origin_x, n_merid, n_theta):
    """Rigid added mass from capytaine: infinite fluid (no free surface, no bottom)."""
    import capytaine as cpt

    p = meridian.panelize(n_merid)
    xs = np.concatenate([p.x1, p.x2[-1:]])
    rs = np.concatenate([p.r1, p.r2[-1:]])
    th = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    verts = np.column_stack([np.repeat(xs, n_theta), np.outer(rs, np.cos(th)).ravel(),
                             np.outer(rs, np.sin(th)).ravel()])
    faces = []
    for i in range(xs.size - 1):
        for j in range(n_theta):
            a, b = i * n_theta + j, i * n_theta + (j + 1) % n_theta
            c, d = b + n_theta, a + n_theta
            faces.append([a, b, c, d])        # outward normal for tail -> nose travel
    mesh = cpt.Mesh(verts, np.array(faces), name='paper_body')
    body = cpt.FloatingBody(mesh=mesh, dofs=cpt.rigid_body_dofs(rotation_center=(origin_x, 0, 0)),
                            center_of_mass=(origin_x, 0, 0))
    solver = cpt.BEMSolver()
    names = ['Surge', 'Sway', 'Heave', 'Roll', 'Pitch', 'Yaw']
    t0 = time.perf_counter()
    probs = [cpt.RadiationProblem(body=body, radiating_dof=d, omega=np.inf, free_surface=np.inf,
                                  water_depth=np.inf, rho=RHO) for d in names]
    res = solver.solve_all(probs)
    dt = time.perf_counter() - t0
    A = np.zeros((6, 6))
    for r in res:
        i = names.index(r.radiating_dof)
        for j, d in enumerate(names):
            A[j, i] = r.added_masses[d]
    return A, dt, mesh.nb_faces


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=7)
    ap.add_argument('--no-capytaine', action='store_true')
    args = ap.parse_args(argv)

    m = Meridian.from_points(PAPER)
    V, xb = m.volume(), m.centroid_x()
    print(f'paper body: V = {V:.6f} m^3, x_B = {xb:.6f} m, rho = {RHO:g}')
    solve(m, 320, xb)                                           # warm-up
    A, t_med, ts = timed(m, 320, xb, args.runs)
    print(f'BEM solve at 320 panels (assembly + 2 LU + rigid RHS): median {t_med * 1e3:.1f} ms '
          f'over {args.runs} runs (min {min(ts) * 1e3:.1f}, max {max(ts) * 1e3:.1f}); '
          f'goal <= 300 ms')
    print_matrix(A, '6x6 rigid added mass about the centre of volume, 320 panels '
                 '[kg, kg m, kg m^2]:')
    print(f'C_a sway = A22/(rho V) = {A[1, 1] / (RHO * V):.5f}   '
          f'C_a surge = A11/(rho V) = {A[0, 0] / (RHO * V):.5f}')

    print('\nconvergence (normalised by rho V; yaw by rho V L^2 / 12) with Richardson '
          '2A_N - A_N/2:')
    print(f'{"N":>6s} {"surge":>10s} {"sway":>10s} {"yaw":>10s} {"sway-yaw":>10s} '
          f'{"asym":>8s} | {"R surge":>10s} {"R sway":>10s} {"R yaw":>10s} {"ms":>7s}')
    L = m.length
    norm = np.array([RHO * V, RHO * V, RHO * V * L * L / 12, RHO * V * L])
    prev = None
    results = {}
    for n in (40, 80, 160, 320, 640, 1280):
        t0 = time.perf_counter()
        An, asym = solve(m, n, xb)
        dt = time.perf_counter() - t0
        v = np.array([An[0, 0], An[1, 1], An[5, 5], An[1, 5]]) / norm
        results[n] = An
        s = f'{n:6d} ' + ' '.join(f'{x:10.6f}' for x in v) + f' {asym:8.1e} |'
        if prev is not None:
            rv = richardson(v, prev)
            s += ' '.join(f'{x:10.6f}' for x in rv[:3])
        else:
            s += ' ' * 32
        prev = v
        print(s + f' {dt * 1e3:7.1f}')
    A_best = richardson(results[1280], results[640])

    if args.no_capytaine:
        return
    try:
        import capytaine  # noqa: F401
    except Exception as exc:                                   # pragma: no cover
        print(f'\ncapytaine not importable ({type(exc).__name__}); comparison skipped')
        return
    import logging
    logging.getLogger('capytaine').setLevel(logging.WARNING)
    print(f'\ncapytaine {capytaine.__version__}: infinite fluid (free_surface = inf, '
          'omega = inf), 3-D constant panels')
    idx = [(0, 0), (1, 1), (5, 5), (1, 5)]
    print(f'{"faces":>7s} {"surge":>10s} {"sway":>10s} {"yaw":>10s} {"sway-yaw":>10s} '
          f'{"s":>8s}   rel. diff. to ring BEM (Richardson 640/1280)')
    for n_merid, n_theta in ((40, 24), (80, 40), (120, 64)):
        Ac, dt, nf = capytaine_added_mass(m, xb, n_merid, n_theta)
        v = np.array([Ac[i, j] for i, j in idx]) / norm
        rel = np.array([Ac[i, j] / A_best[i, j] - 1 for i, j in idx])
        print(f'{nf:7d} ' + ' '.join(f'{x:10.6f}' for x in v) + f' {dt:8.2f}   '
              + ' '.join(f'{x:+.2e}' for x in rel))
    print_matrix(Ac, f'capytaine 6x6 at {nf} faces:')
    print_matrix(A_best, 'ring BEM 6x6, Richardson 640/1280:')
    print(f'time ratio capytaine ({nf} faces) / ring BEM (320 panels): {dt / t_med:.0f}x '
          f'({dt:.2f} s vs {t_med * 1e3:.1f} ms)')


if __name__ == '__main__':
    main()
