"""
Station loads of a body crossing the free surface (core/exit/exit_structural.py, doc/exit.md §6).

Closed forms first: out of the water a free body in free fall carries no internal load
(1e-9 of m g L), and under a steady end force the free–free beam's shear F(1−ξ)(1−3ξ) and
moment F L ξ(1−ξ)² (0.5 %, a family of the uniform beam of test_structural.py); fully
wetted, the family's loads are the single basis's (Case A) within the family's coordinate
truncation (measured); through a crossing the cut at the tail carries nothing (global
equilibrium, both force models, hull loads and gravity on); one row gives the same bits
alone or in a window.
"""
from __future__ import annotations

from dataclasses import replace

from hydroelastic_ros.core.dynamics.config import RunConfig, validate
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.exit.exit_stepper import ExitStepper
from hydroelastic_ros.core.exit.exit_structural import FamilyStructuralModel
from hydroelastic_ros.core.loads.structural import Station, StructuralModel
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.family import load_family
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest

G = 9.80665
UNIFORM_BEAM = """
name: uniform_beam
fluid: {density_kg_m3: 1025.0}
geometry:
  segments:
    - {type: flat_end, radius_m: 0.1}
    - {type: cylinder, length_m: 2.0, radius_m: 0.1}
    - {type: flat_end, radius_m: 0.1}
structure:
  model: euler
  youngs_modulus_pa: 7.0e10
  poisson_ratio: 0.3
  wall_thickness_m: 0.005
  mass_per_length_kg_m: 400.0
mesh: {elements: 40, panels: 96}
"""


@pytest.fixture(scope='module')
def beam_family(tmp_path_factory):
    """Build a family of the uniform free–free beam of test_structural.py (3 fractions)."""
    from hydroelastic_ros.cli.modes import main
    d = tmp_path_factory.mktemp('beam_family')
    (d / 'beam.yaml').write_text(UNIFORM_BEAM)
    assert main([str(d / 'beam.yaml'), '-o', str(d / 'family.npz'),
                 '--wetted-fractions', '0:1:3', '-q']) == 0
    return load_family(d / 'family.npz')


def _stations(fam, fractions):
    L = fam.length_m
    return [Station(f's{i}', float(fam.x_tail_m + v * L)) for i, v in enumerate(fractions)]


def _quasi_static(ex, state, wrench):
    """``state`` with the elastic coordinates in equilibrium under ``wrench`` (η̈ = 0)."""
    s = ex.immersion(state.p, state.q).s
    B = ex.mass_matrix(s)
    F = ex.G_cmd @ wrench
    a = np.linalg.solve(B[:6, :6], F[:6])
    return replace(state, eta=np.linalg.solve(ex.Kq[6:, 6:], F[6:] - B[6:, :6] @ a))


def _loads(model, st, w):
    return model.evaluate(st.p, st.q, st.nu, st.eta, st.eta_dot, w)['loads'][0]


def test_free_fall_out_of_the_water_carries_no_internal_load(paper_family):
    f = paper_family
    ex = ExitStepper(f, RunConfig(initial_position=(0, 0, 50.0), initial_rpy_deg=(0, -60, 0),
                                  initial_velocity=(3.0, 0.5, 0.2, 0.0, 0.0, 0.0)))
    model = FamilyStructuralModel(ex, _stations(f, [0.1, 0.25, 0.5, 0.75, 0.9]))
    st = ex.advance(ex.initial_state(), np.zeros(6), 100)
    assert ex.last_path == 'dry' and ex.immersion(st.p, st.q).s == 0.0
    R = _loads(model, st, np.zeros(6))
    assert np.abs(R).max() <= 1e-9 * f.mass_kg * G * f.length_m      # measured 2e-17


def test_end_force_in_vacuum_matches_the_free_free_beam(beam_family):
    """Out of the water (A = 0): the closed forms of test_structural.py, within 0.5 %."""
    f = beam_family
    L = f.length_m
    ex = ExitStepper(f, RunConfig(initial_position=(0, 0, 50.0), gravity_mps2=0.0,
                                  modal_damping_ratio=0.7))
    assert ex.immersion(ex.initial_state().p, ex.initial_state().q).s == 0.0
    xi = np.array([1 / 3, 0.5, 0.25, 0.75, 0.1])
    model = FamilyStructuralModel(ex, _stations(f, xi))
    F = 1000.0
    for fi, mi, sgn in ((2, 4, 1.0), (1, 5, -1.0)):
        w = np.zeros(6)
        w[fi] = F
        shear = F * (1 - xi) * (1 - 3 * xi)
        moment = F * L * xi * (1 - xi) ** 2
        static = _quasi_static(ex, ex.initial_state(), w)
        run = ex.advance(ex.initial_state(), w, 2000)              # 2 s at ζ = 0.7
        assert ex.last_path == 'dry'
        for st in (static, run):
            R = _loads(model, st, w)
            assert R[:, fi] == pytest.approx(shear, rel=5e-3, abs=5e-3 * F)   # 6e-4 F
            assert sgn * R[:, mi] == pytest.approx(moment, rel=5e-3)          # 0.22 %
            assert np.abs(np.delete(R, [fi, mi], axis=1)).max() <= 1e-9 * F * L


def test_fully_wetted_loads_are_the_single_basis_ones(paper_family):
    """
    Fully wetted, at rest, gravity off, a steady command: the inertia relief of Case A.

    The family distributes its added mass over its coordinates' span (10 shapes per kind in
    the test family): measured, of each component's largest value over the stations, the
    bending moment within 0.26 %, the axial force 0.6 %, the shear 3.2 % (with 30 shapes per
    kind, the default: 0.2 %, 2e-7, 1.4 %); the shear is the most local of the three.
    """
    f = paper_family
    w = np.array([300.0, 0.0, 1000.0, 0.0, 0.0, 0.0])
    ex = ExitStepper(f, RunConfig(initial_position=(0, 0, -50.0), gravity_mps2=0.0))
    st = _quasi_static(ex, ex.initial_state(), w)
    assert ex.immersion(st.p, st.q).s == 1.0
    stations = _stations(f, [0.1, 0.25, 0.5, 0.75, 0.9])
    Rf = _loads(FamilyStructuralModel(ex, stations), st, w)
    one = Stepper(load_basis(shipped(CASE_A)), validate({'gravity_mps2': 0.0,
                                                         'initial_position': [0, 0, -50.0]}))
    s1 = one.initial_state()
    s1 = replace(s1, eta=one.generalized_force(s1.q, w) / one.omega ** 2)
    Rb = StructuralModel(one, stations).evaluate(s1.q[None], s1.nu[None], s1.eta[None],
                                                 s1.eta_dot[None], w[None],
                                                 gravity_mps2=0.0)['loads'][0]
    top = np.abs(Rb).max(axis=0)
    err = np.abs(Rf - Rb).max(axis=0) / np.where(top > 0, top, 1.0)
    assert err[4] <= 5e-3 and err[0] <= 1e-2 and err[2] <= 5e-2, err
    assert np.abs(Rf[:, [1, 3, 5]]).max() <= 1e-9 * 1000.0 * f.length_m


@pytest.mark.parametrize('model_name', ['lagrange', 'momentum'])
def test_the_tail_cut_carries_nothing_through_a_crossing(paper_family, model_name):
    """Global equilibrium: command, weight, buoyancy, hull loads, rate terms, Λ, inertia."""
    f = paper_family
    ex = ExitStepper(f, RunConfig(initial_position=(0, 0, -3.0), initial_rpy_deg=(0, -80, 0),
                                  initial_velocity=(12.0, 0.5, 0.3, 0.0, 0.2, 0.0)),
                     force_model=model_name)
    model = FamilyStructuralModel(ex, [Station('tail', float(f.x_tail_m)),
                                       Station('mid', float(f.x_tail_m + 0.5 * f.length_m))])
    w = np.array([100.0, 0.0, 50.0, 0.0, 0.0, 0.0])
    st = ex.initial_state()
    seen, worst, peak = set(), 0.0, 0.0
    for _ in range(400):
        st = ex.step(st, w)
        s = ex.immersion(st.p, st.q).s
        seen.add(0.0 if s == 0.0 else 1.0 if s == 1.0 else 0.5)
        R = _loads(model, st, w)
        worst = max(worst, float(np.abs(R[0]).max()))
        peak = max(peak, float(np.abs(R[1]).max()))
    assert seen == {0.0, 0.5, 1.0}
    assert peak > 1e3 and worst <= 1e-9 * peak                  # measured 1e-15 of the peak


def test_a_row_gives_the_same_bits_alone_or_in_a_window(paper_family):
    f = paper_family
    ex = ExitStepper(f, RunConfig(initial_position=(0, 0, -2.0), initial_rpy_deg=(0, -90, 0),
                                  initial_velocity=(10.0, 0.0, 0.2, 0.0, 0.1, 0.0)))
    model = FamilyStructuralModel(ex, _stations(f, [0.3, 0.6]), _stations(f, [0.8]))
    st, rows = ex.initial_state(), []
    for _ in range(30):
        st = ex.advance(st, np.zeros(6), 10)
        rows.append(st)
    cols = [np.array([getattr(r, k) for r in rows]) for k in ('p', 'q', 'nu', 'eta', 'eta_dot')]
    W = np.zeros((len(rows), 6))
    many = model.evaluate(*cols, W)
    for i, r in enumerate(rows):
        one = model.evaluate(r.p, r.q, r.nu, r.eta, r.eta_dot, W[i])
        for k in ('loads', 'sensor'):
            assert np.array_equal(one[k][0], many[k][i]), k
