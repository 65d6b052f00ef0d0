"""
A family run far from the surface: the end path at the cost of a near one (issue 20, 9.2).

With the body 1e7 m below the surface (``free_surface_z`` = 1e7 or ``initial_position`` at
−1e7) every step takes the exact fully wetted path, as at 10 m depth; 1e7 m above it, the dry
one. The number of steps the body surely stays on an end (the margin) is the largest k with
the bound 2 v t + a t² below the axis's clearance at t = dt ... k dt, the same number as
counting the steps one by one; and a step costs the same (counted in executed lines, not
timed) whatever the clearance. Results: bit for bit those of the same run near the surface
(the hydrostatics of a fully wetted or fully dry body do not depend on the depth), and the
fully wetted basis's own stepper to 1e-9 (as test_exit_stepper.py).
"""
from __future__ import annotations

from dataclasses import replace
import sys

from hydroelastic_ros.core.dynamics.config import RunConfig
from hydroelastic_ros.core.dynamics.state import State
from hydroelastic_ros.core.dynamics.stepper import quaternion_from_rpy, rotation_matrix, Stepper
from hydroelastic_ros.core.exit import exit_stepper
from hydroelastic_ros.core.exit.exit_stepper import ExitStepper
import numpy as np
import pytest

FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')
W = np.array([150.0, 0.0, 30.0, 0.0, 10.0, 2.0])


def _stepper(fam, **cfg):
    return ExitStepper(fam, RunConfig(**cfg))


def _margin_by_counting(ex, st, j, limit):
    """Return the margin as its definition reads: steps while the bound stays below d."""
    R = rotation_matrix(st.q / np.linalg.norm(st.q))
    z = [st.p[2] + R[2, 0] * x - ex.free_surface_z for x in (ex.x_tail, ex.x_nose)]
    d = -max(z) if j == 1 else min(z)
    arm = max(abs(ex.x_tail), abs(ex.x_nose))
    v = np.linalg.norm(st.nu[:3]) + np.linalg.norm(st.nu[3:]) * arm
    a = 6.0 * 9.80665 + 4.0 * ex.config.max_force_n / ex.mass
    k = 0
    while k < limit:
        t = (k + 1) * ex.dt
        if 2.0 * v * t + a * t * t >= d:
            break
        k += 1
    return k


@pytest.mark.parametrize('pitch_deg', [0.0, 10.0, -90.0])
def test_margin_is_the_step_by_step_count(paper_family, pitch_deg):
    # pitch 0 (a horizontal axis) has the clearance of its depth, not 0
    ex = _stepper(paper_family)
    q = quaternion_from_rpy(0.0, np.radians(pitch_deg), 0.0)
    rng = np.random.default_rng(7)
    for j, sign in ((1, -1.0), (0, 1.0)):
        for clearance in (0.0, 1e-4, 0.01, 0.3, 2.0, 25.0, 400.0):
            for speed in (0.0, 0.5, 15.0):
                nu = np.concatenate([rng.normal(size=3), 0.1 * rng.normal(size=3)])
                nu *= speed / max(np.linalg.norm(nu), 1e-300)
                R = rotation_matrix(q)
                # the end of the axis nearer the surface at ``clearance`` from it
                near = max(R[2, 0] * ex.x_tail, R[2, 0] * ex.x_nose) if j == 1 else \
                    min(R[2, 0] * ex.x_tail, R[2, 0] * ex.x_nose)
                p = np.array([0.0, 0.0, sign * clearance - near])
                st = State(step=0, p=p, q=q, nu=nu, eta=np.zeros(ex.n_modes),
                           eta_dot=np.zeros(ex.n_modes))
                if clearance > 0.0:
                    assert ex._end_of(ex.immersion(p, q)) == j
                for limit in (1, 4, 10**5):
                    got = ex._margin_steps(st, j, limit)
                    assert got == _margin_by_counting(ex, st, j, limit), \
                        (j, clearance, speed, limit)
    # a state that is not finite has no margin (its steps are checked one by one)
    st = State(step=0, p=np.array([0.0, 0.0, -10.0]), q=q, nu=np.full(6, np.nan),
               eta=np.zeros(ex.n_modes), eta_dot=np.zeros(ex.n_modes))
    assert ex._margin_steps(st, 1, 100) == 0


class _Paths:
    """Count the steps an ExitStepper takes on each path, and the lines it executes."""

    def __init__(self, ex, monkeypatch):
        self.steps = {'dry': 0, 'wet': 0, 'midpoint': 0}
        self._inside = False
        for j, end in enumerate(ex.ends):
            name = ('dry', 'wet')[j]
            self._spy(monkeypatch, end.stepper, 'step', name, lambda a: 1)
            self._spy(monkeypatch, end.stepper, 'advance', name, lambda a: int(a[2]))
        self._spy(monkeypatch, ex, '_midpoint', 'midpoint', lambda a: 1)
        self.lines = 0

    def _spy(self, monkeypatch, obj, attr, name, count):
        real = getattr(obj, attr)

        def spy(*a):
            if self._inside:                 # Stepper.advance stepping by its own step
                return real(*a)
            self.steps[name] += count(a)
            self._inside = True
            try:
                return real(*a)
            finally:
                self._inside = False
        monkeypatch.setattr(obj, attr, spy)

    def _trace(self, frame, event, arg):
        if frame.f_code.co_filename == exit_stepper.__file__:
            if event == 'line':
                self.lines += 1
            return self._trace
        return None

    def advance(self, ex, st, n):
        """Advance ``ex`` by ``n`` steps of ``W``, counting the lines of exit_stepper.py."""
        old = sys.gettrace()
        sys.settrace(self._trace)
        try:
            return ex.advance(st, W, n)
        finally:
            sys.settrace(old)


def _run(ex, paths, n_calls, per_call):
    st = ex.initial_state()
    for _ in range(n_calls):               # as the runner calls it: a publish period a call
        st = paths.advance(ex, st, per_call)
    return st


@pytest.mark.parametrize('far', [dict(free_surface_z=1e7),
                                 dict(initial_position=(0.0, 0.0, -1e7))],
                         ids=['surface_far_above', 'body_far_below'])
def test_far_below_the_surface_is_the_wet_path_at_the_near_cost(paper_family,
                                                                monkeypatch, far):
    cfg = dict(initial_rpy_deg=(0.0, 10.0, 0.0),
               initial_velocity=(2.0, 0.0, 0.3, 0.0, 0.05, 0.0))
    n_calls, per_call = 50, 4
    near = _stepper(paper_family, initial_position=(0.0, 0.0, -10.0), **cfg)
    deep = _stepper(paper_family, **dict(cfg, **far))
    pn, pd = _Paths(near, monkeypatch), _Paths(deep, monkeypatch)
    sn = _run(near, pn, n_calls, per_call)
    sd = _run(deep, pd, n_calls, per_call)
    steps = n_calls * per_call
    assert pn.steps == pd.steps == {'dry': 0, 'wet': steps, 'midpoint': 0}
    assert deep.last_path == 'wet'
    # the same lines of exit_stepper.py executed (measured 4207 and 4207; before, with the
    # margin counted a step at a time, 4.4e4 near and 4.3e7 far: 4e5 trial steps a call)
    assert pd.lines == pn.lines
    offset = np.array([0.0, 0.0, -1e7 + 10.0 if 'initial_position' in far else 0.0])
    for k in FIELDS:
        a, b = getattr(sd, k), getattr(sn, k)
        if k == 'p':
            # the origin's position 1e7 m away carries its round-off: ulp(1e7) a step
            assert np.max(np.abs(a - (b + offset))) <= steps * np.spacing(1e7), k
        else:
            assert np.array_equal(a, b), k
    # and the fully wetted basis's own stepper (test_fully_wetted_is_todays_stepper)
    end = deep.ends[1]
    today = Stepper(end.basis, replace(deep.config, max_modes=0, max_mode_frequency_hz=0.0))
    back = end.from_end(today.advance(end.to_end(deep.initial_state()), W, steps))
    for k in FIELDS:
        a, b = getattr(sd, k), getattr(back, k)
        assert np.max(np.abs(a - b)) <= 1e-9 * (1 + np.max(np.abs(b))), k


def test_far_above_the_surface_is_the_dry_path_at_the_near_cost(paper_family, monkeypatch):
    cfg = dict(initial_rpy_deg=(0.0, -60.0, 0.0), initial_velocity=(3.0, 0.5, 0.2, 0, 0, 0))
    near = _stepper(paper_family, initial_position=(0.0, 0.0, 50.0), **cfg)
    high = _stepper(paper_family, initial_position=(0.0, 0.0, 50.0), free_surface_z=-1e7,
                    **cfg)
    pn, ph = _Paths(near, monkeypatch), _Paths(high, monkeypatch)
    sn, sh = _run(near, pn, 50, 4), _run(high, ph, 50, 4)
    assert pn.steps == ph.steps == {'dry': 200, 'wet': 0, 'midpoint': 0}
    assert ph.lines == pn.lines
    for k in FIELDS:
        assert np.array_equal(getattr(sh, k), getattr(sn, k)), k
