"""
Straight runs of the shipped vehicles at constant thrust (issue 9 points 3 and 4).

The default vehicle (the demo vehicle: paper hull, trim ballast, cruciform tail fins) must
reach a terminal speed and hold its heading, pitch and depth; REMUS 100 (Prestero 2001) must
run straight at the speed its published axial drag X_uu gives, sqrt(T / |X_uu|).
"""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.cli.modes import main as modes_main
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.runner import Runner
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import default_basis_path
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
X_UU_PRESTERO = 1.62            # kg/m, Prestero 2001 table 4.2 (REMUS 100)


def straight_run(basis, thrust_n: float, seconds: float):
    """Return the outputs (every publish step) of a run at constant thrust from rest."""
    st = Stepper(basis, validate({'command_timeout_s': 3600.0}))
    r = Runner(st)
    r.submit('', [thrust_n, 0.0, 0.0, 0.0, 0.0, 0.0], r.t_of(0))
    return r.collect_outputs(r.advance_states(int(round(seconds * 1000))))


def euler_deg(q: np.ndarray) -> np.ndarray:
    """Return roll, pitch, yaw (deg, REP-103 Z-Y-X) of quaternions [x, y, z, w] (rows)."""
    x, y, z, w = q.T
    return np.degrees(np.column_stack([
        np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)),
        np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))]))


def test_default_vehicle_cruises_straight_for_60_s():
    """At a cruise thrust of 100 N: terminal speed, heading and pitch within 1°, depth < 1 m."""
    c = straight_run(load_basis(default_basis_path()), 100.0, 60.0)
    u = c.nu[:, 0]
    i55 = int(np.searchsorted(c.t_ns - c.t_ns[0], 55_000_000_000))
    assert u[-1] > 1.0 and abs(u[-1] - u[i55]) / u[-1] < 1e-3        # terminal speed
    att = euler_deg(c.q)
    assert np.abs(att[:, 1]).max() < 1.0 and np.abs(att[:, 2]).max() < 1.0
    assert np.abs(att[:, 0]).max() < 1.0
    assert np.abs(c.p[:, 2] - c.p[0, 2]).max() < 1.0
    assert np.isfinite(c.tip_deflection).all()


@pytest.fixture(scope='module')
def remus(tmp_path_factory):
    out = tmp_path_factory.mktemp('remus') / 'remus100.npz'
    assert modes_main([str(ROOT / 'config' / 'remus100.yaml'), '-o', str(out)]) == 0
    return load_basis(out)


@pytest.mark.parametrize('thrust_n', [5.0, 10.0])
def test_remus_straight_run_speed_is_sqrt_thrust_over_x_uu(remus, thrust_n):
    """The converted axial coefficients give Prestero's X_uu: u = sqrt(T/|X_uu|) within 1 %."""
    h = remus.hydrodynamics
    x_uu = 0.5 * remus.density_kg_m3 * h.axial_cd * h.axial_area_m2
    assert x_uu == pytest.approx(X_UU_PRESTERO, rel=1e-3)
    c = straight_run(remus, thrust_n, 60.0)
    u = c.nu[-1, 0]
    assert u == pytest.approx(np.sqrt(thrust_n / X_UU_PRESTERO), rel=0.01)


@pytest.mark.parametrize('axis', ['pitch', 'yaw'])
def test_default_vehicle_is_statically_stable_and_its_bare_hull_is_not(axis):
    """
    Check the sign of the moment at a 2° angle of attack on the shipped default vehicle.

    Through the stepper's own loads and Munk moment: with its fins it restores; without them
    (the same hull, hull lift and cross-flow kept) the Munk moment wins.
    """
    import dataclasses
    import math

    from hydroelastic_ros.core.dynamics.rigid import munk_moment
    from hydroelastic_ros.core.dynamics.state import State
    basis = load_basis(default_basis_path())
    U, alpha = 2.0, math.radians(2.0)
    comp, idx, stable_sign = ((2, 4, -1.0) if axis == 'pitch' else (1, 5, +1.0))
    bare = dataclasses.replace(basis, hydrodynamics=dataclasses.replace(basis.hydrodynamics,
                                                                        fins=()))
    for b, expect_stable in ((basis, True), (bare, False)):
        st = Stepper(b, validate({'gravity_mps2': 0.0}))
        s0 = st.initial_state()
        nu = np.zeros(6)
        nu[0], nu[comp] = U * math.cos(alpha), U * math.sin(alpha)
        t = st.load_terms(State(0, s0.p, s0.q, nu, s0.eta, s0.eta_dot), np.zeros(6))
        moment = sum(t[k][idx] for k in ('cross_flow', 'hull_lift', 'fins', 'drag')) \
            + munk_moment(st.rigid, nu)[idx - 3]
        assert (moment * stable_sign > 0) == expect_stable, (axis, expect_stable, moment)
