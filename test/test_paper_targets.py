"""
The seed paper's reference case (issue: Tables 1 and 2, Fig. 8) on config/paper_body.yaml.

Each target of the paper is pinned with its tolerance. Targets that our reconstruction does
not reach are marked ``xfail(strict=True)`` with the measured reason (see
doc/paper_body.md): they fail loudly if a change ever makes them pass, so the documentation
cannot drift from the numbers.
"""
from __future__ import annotations

from pathlib import Path

from hydroelastic_ros.cli.paper import FIG8_PLATEAU, plateau, TABLE1, TABLE2
from hydroelastic_ros.core.modal.wet_modes import solve_modes
from hydroelastic_ros.io.files.body import load_body
from hydroelastic_ros.io.files.build import beam_model, fluid_problem
from hydroelastic_ros.io.files.report import build_report
import pytest

BODY = Path(__file__).resolve().parent.parent / 'config' / 'paper_body.yaml'

# measured misses of the shipped reconstruction (values in doc/paper_body.md)
NOT_MET = {
    ('ratio', 'A', 'axial_1'): 'flat tail disk carries real axial added mass in potential flow',
    ('ratio', 'B', 'bend_z_1'): 'needs the wet back half near a node; limited by station masses',
    ('ratio', 'B', 'bend_z_3'): 'needs the wet back half near a node; limited by station masses',
    ('plateau', 'A', 'bend_z_1'): "potential flow: K1(kR)/(kR|K1'(kR)|) = 0.85 at kR = 0.36",
    ('plateau', 'A', 'bend_z_2'): "potential flow: K1(kR)/(kR|K1'(kR)|) = 0.74 at kR = 0.6",
}


def _report(frac, surface):
    body = load_body(BODY).with_immersion(wetted_fraction=frac, free_surface=surface)
    prob, beam = fluid_problem(body), beam_model(body)
    res = solve_modes(beam, prob, n_panels=body.panels)
    return build_report(body, prob, rigid=res.added.rigid, origin='structural_cg',
                        origin_x=res.x_origin, result=res)


@pytest.fixture(scope='module')
def reports():
    return {'A': _report(1.0, 'none'), 'B': _report(0.5, 'none'),
            'B_phi_zero': _report(0.5, 'phi_zero')}


def _modes(rep):
    return {m['name']: m for m in rep['modes']}


def _mark(key):
    reason = NOT_MET.get(key)
    return [pytest.mark.xfail(strict=True, reason=reason)] if reason else []


def _cases(kind):
    out = []
    for name, ref in TABLE1.items():
        if kind == 'dry':
            out.append(pytest.param(name, ref[0], marks=_mark(('dry', '-', name)), id=name))
        else:
            for case, idx in (('A', 4), ('B', 7)):
                out.append(pytest.param(case, name, ref[idx], marks=_mark(('ratio', case, name)),
                                        id=f'{case}-{name}'))
    return out


def test_table2_transverse_ca_case_a(reports):
    assert reports['A']['added_mass']['Ca_transverse'] == pytest.approx(TABLE2['A']['Ca'],
                                                                        abs=0.02)


def test_table2_transverse_ca_case_b_none(reports):
    """Case B under the documented assumption: no free-surface condition (paper §3.2)."""
    assert reports['B']['added_mass']['Ca_transverse'] == pytest.approx(TABLE2['B']['Ca'],
                                                                        abs=0.03)


def test_case_b_phi_zero_reported_and_lower(reports):
    """φ = 0 on the surface lowers the transverse added mass below the 'none' value."""
    assert (reports['B_phi_zero']['added_mass']['Ca_transverse']
            < reports['B']['added_mass']['Ca_transverse'])


@pytest.mark.parametrize('case,name,target', _cases('ratio'))
def test_table1_wet_dry_ratio(reports, case, name, target):
    assert _modes(reports[case])[name]['ratio'] == pytest.approx(target, abs=0.05)


@pytest.mark.parametrize('name,target', _cases('dry'))
def test_table1_dry_frequency(reports, name, target):
    assert _modes(reports['A'])[name]['f_dry_hz'] == pytest.approx(target, rel=0.10)


def test_order_switch_of_case_a(reports):
    m = _modes(reports['A'])
    assert m['bend_z_1']['order_dry'] < m['axial_1']['order_dry'] < m['bend_z_2']['order_dry']
    assert m['bend_z_2']['order_wet'] < m['axial_1']['order_wet']


@pytest.mark.parametrize('name', [pytest.param(n, marks=_mark(('plateau', 'A', n)), id=n)
                                  for n in FIG8_PLATEAU])
def test_fig8_mid_body_plateau(reports, name):
    mode = _modes(reports['A'])[name]
    assert plateau(mode, 0.2, 0.79) == pytest.approx(FIG8_PLATEAU[name], abs=0.03)


@pytest.mark.parametrize('name', list(FIG8_PLATEAU))
def test_fig8_falls_toward_both_ends(reports, name):
    d = _modes(reports['A'])[name]['Ca_distribution']
    ca = [c for c in d['Ca'] if c is not None]
    mid = plateau(_modes(reports['A'])[name], 0.3, 0.7)
    assert ca[0] < mid and ca[-1] < mid
