"""JSON report (``hydroelastic_report/1``) and the console tables in the paper's form."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .basis import atomic_write
from ...core.modal.added_mass import FluidProblem
from ...core.modal.dofs import RIGID_DOFS

SCHEMA = 'hydroelastic_report/1'
# paper's Table 1 order numbers count the x–z elastic modes plus the axial modes
ORDERED_KINDS = ('bending_z', 'axial')


def displaced_pitch_inertia(problem: FluidProblem, origin_x: float, n: int = 4000) -> float:
    """
    Return the pitch moment of inertia of the wetted displaced fluid about origin_x.

    ∫ ρπr² [(x − x0)² + r²/4] dx about (origin_x, 0, 0) (a stack of solid discs).
    """
    mer = problem.wetted
    x = np.linspace(mer.x_tail, mer.x_nose, n + 1)
    xm = 0.5 * (x[1:] + x[:-1])
    r = mer.radius(xm)
    dx = np.diff(x)
    return float(problem.rho * np.pi * np.sum(r ** 2 * ((xm - origin_x) ** 2 + r ** 2 / 4) * dx))


def order_numbers(modes) -> dict[str, int]:
    """Order number of each mode among the x–z bending and axial modes, by frequency."""
    sel = sorted((m for m in modes if m.kind in ORDERED_KINDS), key=lambda m: m.freq_hz)
    return {m.name: i + 1 for i, m in enumerate(sel)}


def build_report(body, problem: FluidProblem, *, rigid: np.ndarray, origin: str,
                 origin_x: float, result=None) -> dict:
    """Return the report dictionary; ``result`` is the ModalResult (None without a structure)."""
    rho = problem.rho
    vol = float(problem.meridian.volume())
    wvol = problem.wetted_volume
    disp = rho * wvol
    ipitch = displaced_pitch_inertia(problem, origin_x)
    report = {
        'schema': SCHEMA,
        'body': {
            'name': body.name,
            'length_m': float(problem.meridian.length),
            'volume_m3': vol,
            'displaced_mass_kg': rho * vol,
            'wetted_volume_m3': wvol,
            'wetted_displaced_mass_kg': disp,
            'structural_mass_kg': None if result is None else float(result.mass),
            'wetted_fraction': body.wetted_fraction,
            'free_surface': body.free_surface,
        },
        'added_mass': {
            'origin': origin,
            'origin_x_m': origin_x,
            'dofs': list(RIGID_DOFS),
            'matrix': np.round(rigid, 9).tolist(),
            'Ca_axial': float(rigid[0, 0] / disp),
            'Ca_transverse': float(rigid[1, 1] / disp),
            'Ca_pitch': float(rigid[4, 4] / ipitch),
            'displaced_pitch_inertia_kgm2': ipitch,
        },
        'modes': [],
    }
    if result is None:
        return report
    report['added_mass']['panels'] = result.added.n_panels
    report['added_mass']['relative_change_from_half_panels'] = result.added_mass_convergence
    report['beam'] = {'model': result.model, 'elements': int(result.nodes_x.size - 1)}
    mrb = float(result.mass)
    iyy = float(result.inertia[1, 1])
    rigid_rows = [('rigid_surge', 0, mrb, disp), ('rigid_sway', 1, mrb, disp),
                  ('rigid_heave', 2, mrb, disp), ('rigid_roll', 3, float(result.inertia[0, 0]),
                                                  None),
                  ('rigid_pitch', 4, iyy, ipitch), ('rigid_yaw', 5, iyy, ipitch)]
    for name, j, mdry, ref in rigid_rows:
        report['modes'].append({
            'name': name, 'kind': 'rigid', 'number': j + 1, 'f_dry_hz': 0.0, 'f_wet_hz': 0.0,
            'ratio': 1.0, 'order_dry': None, 'order_wet': None,
            'generalized_mass_dry_kg': mdry, 'generalized_mass_wet_kg': mdry + float(rigid[j, j]),
            'generalized_added_mass_kg': float(rigid[j, j]),
            'Ca': None if ref is None else float(rigid[j, j] / ref)})
    od, ow = order_numbers(result.dry), order_numbers(result.wet)
    for iw, idry, mac in result.pairs:
        w, d = result.wet[iw], result.dry[idry]
        entry = {
            'name': w.name, 'kind': w.kind, 'number': w.number,
            'f_dry_hz': d.freq_hz, 'f_wet_hz': w.freq_hz, 'ratio': w.freq_hz / d.freq_hz,
            'order_dry': od.get(d.name), 'order_wet': ow.get(w.name),
            'dry_mode': d.name, 'mac_dry_wet': mac,
            'generalized_mass_dry_kg': d.gen_mass, 'generalized_mass_wet_kg': w.gen_mass
            + w.gen_added_mass, 'generalized_added_mass_kg': w.gen_added_mass, 'Ca': w.ca,
        }
        if w.name in result.ca_distribution:
            xb, ca = result.ca_distribution[w.name]
            entry['Ca_distribution'] = {'x_m': np.round(xb, 6).tolist(),
                                        'Ca': [None if not np.isfinite(c) else round(float(c), 6)
                                               for c in ca]}
        report['modes'].append(entry)
    report['modes'].sort(key=lambda e: (e['kind'] != 'rigid', e['kind'], e['number']))
    report['body']['centre_of_gravity_m'] = np.round(result.centre_of_gravity, 12).tolist()
    if getattr(body, 'hydrodynamics', None) is not None:
        from .build import resolve_hydrodynamics
        report['hydrodynamics'] = hydrodynamics_report(
            resolve_hydrodynamics(body, result.nodes_x + result.x_origin, result.x_origin))
    return report


def hydrodynamics_report(h) -> dict:
    """
    Return the report section of a resolved :class:`...core.loads.hydrodynamics.HullHydrodynamics`.

    Besides the values and their provenance it gives the equivalent Fossen coefficients,
    X_uu = ½ ρ C_d A (kg/m) and Y_vv = ½ ρ Σ C_dc,i d_i l_i (kg/m, the hull strips), to
    compare with published ones.
    """
    rho = h.density_kg_m3
    return {
        'axial_cd': h.axial_cd, 'axial_area_m2': h.axial_area_m2,
        'hull_lift_coefficient': h.hull_lift_coefficient,
        'hull_lift_area_m2': h.hull_lift_area_m2, 'hull_lift_x_m': h.hull_lift_x_m,
        'X_uu_kg_m': -0.5 * rho * h.axial_cd * h.axial_area_m2,
        'Y_vv_hull_kg_m': -0.5 * rho * float(np.sum(h.strip_cdc * h.strip_diameter_m
                                                    * h.strip_length_m)),
        'strips': {'x_m': np.round(h.strip_x_m, 9).tolist(),
                   'length_m': np.round(h.strip_length_m, 9).tolist(),
                   'diameter_m': np.round(h.strip_diameter_m, 9).tolist(),
                   'cdc': np.round(h.strip_cdc, 9).tolist()},
        'fins': [{'name': f.name, 'x_m': f.x_m, 'roll_deg': f.roll_deg, 'area_m2': f.area_m2,
                  'span_m': f.span_m, 'lift_slope_per_rad': f.lift_slope_per_rad,
                  'stall_deg': f.stall_deg, 'cd0': f.cd0, 'efficiency': f.efficiency}
                 for f in h.fins],
        'provenance': dict(h.provenance),
    }


def write_report(path: str | Path, report: dict) -> None:
    """Write ``report`` as JSON to ``path``, atomically, with the umask's mode."""
    text = (json.dumps(report, indent=1, allow_nan=False) + '\n').encode()
    atomic_write(path, lambda fh: fh.write(text))


def table1(report: dict) -> str:
    """Return the paper's Table 1 form: dry/wet frequency, order number and ratio."""
    rows = [m for m in report['modes'] if m['kind'] in ('bending_z', 'axial', 'torsion')]
    rows.sort(key=lambda m: (m['kind'] != 'bending_z', m['kind'], m['number']))
    out = [f"{'mode':<12}{'f_dry Hz':>10}{'order':>7}{'f_wet Hz':>10}{'order':>7}{'ratio':>8}"]
    for m in rows:
        o_d = '' if m['order_dry'] is None else str(m['order_dry'])
        o_w = '' if m['order_wet'] is None else str(m['order_wet'])
        out.append(f"{m['name']:<12}{m['f_dry_hz']:>10.1f}{o_d:>7}{m['f_wet_hz']:>10.1f}"
                   f"{o_w:>7}{m['ratio']:>8.2f}")
    return '\n'.join(out)


def table2(report: dict) -> str:
    """Return the paper's Table 2 form: generalized masses and added-mass coefficients."""
    out = [f"{'mode':<13}{'M_dry kg':>11}{'M_wet kg':>11}{'M_a kg':>10}{'C_a':>7}"]
    for m in report['modes']:
        if m['kind'] == 'torsion' or m['name'] == 'rigid_roll':
            continue
        if m['kind'] not in ('rigid', 'bending_z', 'axial'):
            continue
        ca = '' if m['Ca'] is None else f"{m['Ca']:.3f}"
        out.append(f"{m['name']:<13}{m['generalized_mass_dry_kg']:>11.1f}"
                   f"{m['generalized_mass_wet_kg']:>11.1f}"
                   f"{m['generalized_added_mass_kg']:>10.1f}{ca:>7}")
    am = report['added_mass']
    out.append(f"rigid added mass about the {am['origin']}: C_a axial {am['Ca_axial']:.3f}, "
               f"transverse {am['Ca_transverse']:.3f}, pitch {am['Ca_pitch']:.3f}")
    return '\n'.join(out)


FAMILY_SCHEMA = 'hydroelastic_family_report/1'


def build_family_report(family) -> dict:
    """
    Return the report of a basis family (:class:`~.family.Family`): one table per fraction.

    Each fraction gives the waterline, wetted volume, displaced mass, centre of buoyancy, the
    6×6 rigid added mass with C_a of surge, heave and pitch, the added-mass convergence, and
    per wet mode its dry and wet frequency, their ratio, ψᵀAψ and C_a. Every C_a is None
    where the fraction displaces no fluid (s = 0: a ratio to zero).
    """
    dry = dict(zip(family.coordinate_names[6:], family.dry_freq_hz))
    out = {
        'schema': FAMILY_SCHEMA,
        'body': {'name': family.provenance.get('body_name', 'body'),
                 'length_m': family.x_nose_m - family.x_tail_m,
                 'structural_mass_kg': family.mass_kg,
                 'free_surface': family.free_surface,
                 'crossing': family.provenance.get('crossing', '')},
        'coordinates': {'count': family.n_coordinates,
                        'names': [str(n) for n in family.coordinate_names]},
        'fractions': [],
    }
    for i, s in enumerate(family.wetted_fraction):
        ra = family.rigid_added_mass[i]
        disp = float(family.displaced_mass_kg[i])
        modes = []
        for j, name in enumerate(family.wet_names):
            fd = dry.get(str(name))
            fw = float(family.wet_freq_hz[i, j])
            ca = family.wet_ca[i, j]
            modes.append({'name': str(name), 'kind': str(family.wet_kind[j]),
                          'f_dry_hz': None if fd is None else float(fd), 'f_wet_hz': fw,
                          'ratio': None if fd is None else fw / float(fd),
                          'generalized_added_mass_kg': float(family.wet_added_mass_kg[i, j]),
                          'Ca': float(ca) if disp > 0 else None})
        out['fractions'].append({
            'wetted_fraction': float(s), 'x_waterline_m': float(family.x_waterline_m[i]),
            'wetted_volume_m3': float(family.wetted_volume_m3[i]),
            'displaced_mass_kg': disp,
            'centre_of_buoyancy_m': [float(v) for v in family.centre_of_buoyancy_m[i]],
            'rigid_added_mass': {'dofs': list(RIGID_DOFS), 'matrix': np.round(ra, 9).tolist(),
                                 'Ca_axial': ra[0, 0] / disp if disp > 0 else None,
                                 'Ca_transverse': ra[2, 2] / disp if disp > 0 else None},
            'added_mass_convergence': float(family.added_mass_convergence[i]),
            'modes': modes})
    return out


#: Modes shown in the console table of a family, when present.
FAMILY_TABLE_MODES = ('bend_z_1', 'bend_z_2', 'bend_z_3', 'axial_1', 'torsion_1')


def family_table(report: dict) -> str:
    """Return the family's console table: one row per wetted fraction."""
    names = [n for n in FAMILY_TABLE_MODES
             if any(m['name'] == n for m in report['fractions'][0]['modes'])]
    head = (f"{'s':>6}{'V_wet m3':>10}{'x_B m':>8}{'A_surge':>9}{'A_heave':>9}"
            f"{'A_pitch':>9}{'Ca_heave':>9}" + ''.join(f'{n:>10}' for n in names))
    out = [head + '   (A in kg, kg m2; frequencies in Hz)']
    for fr in report['fractions']:
        a = fr['rigid_added_mass']['matrix']
        ca = fr['rigid_added_mass']['Ca_transverse']
        f = {m['name']: m['f_wet_hz'] for m in fr['modes']}
        out.append(f"{fr['wetted_fraction']:>6.3f}{fr['wetted_volume_m3']:>10.4f}"
                   f"{fr['centre_of_buoyancy_m'][0]:>8.3f}{a[0][0]:>9.1f}{a[2][2]:>9.1f}"
                   f"{a[4][4]:>9.1f}{'' if ca is None else f'{ca:.3f}':>9}"
                   + ''.join(f'{f[n]:>10.1f}' for n in names))
    return '\n'.join(out)
