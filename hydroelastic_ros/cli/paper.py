"""
The seed paper's reference numbers (Tables 1 and 2, Fig. 8 text) and side-by-side tables.

Source: "Hydroelastic dynamic characteristics of a slender axis-symmetric body", §3
(cylinder R = 0.25 m with a 0.2 m cone cap, L = 3.3 m, structural mass 612.5 kg).
"""
from __future__ import annotations

# Table 1: (dry Hz, dry order, Case A Hz, order, ratio, Case B Hz, order, ratio)
TABLE1 = {
    'bend_z_1': (52.5, 1, 35.0, 1, 0.67, 47.3, 1, 0.90),
    'bend_z_2': (114.6, 3, 84.6, 2, 0.74, 100.8, 3, 0.88),
    'bend_z_3': (168.7, 5, 124.8, 4, 0.74, 162.0, 5, 0.96),
    'axial_1': (98.0, 2, 97.9, 3, 1.00, 98.0, 2, 1.00),
}
LABEL = {'bend_z_1': '1st bending', 'bend_z_2': '2nd bending', 'bend_z_3': '3rd bending',
         'axial_1': 'longitudinal'}
# Table 2: transverse translation
TABLE2 = {'M_dry_kg': 612.5, 'A': {'M_wet_kg': 1164.0, 'Ca': 0.89},
          'B': {'M_wet_kg': 868.8, 'Ca': 0.83}, 'experiment_Ca': 0.90}
# Fig. 8 text: mid-body plateau over x/L = 0.20-0.79
FIG8_PLATEAU = {'bend_z_1': 0.98, 'bend_z_2': 0.95}


def _modes(report: dict) -> dict:
    return {m['name']: m for m in report['modes']}


def plateau(mode: dict, lo: float = 0.3, hi: float = 0.7) -> float | None:
    """Mean of C_a(x) over lo < x/L < hi (None without a distribution)."""
    d = mode.get('Ca_distribution')
    if not d:
        return None
    x = [v for v in d['x_m']]
    x0, x1 = min(x), max(x)
    vals = [c for xv, c in zip(x, d['Ca']) if c is not None and lo < (xv - x0) / (x1 - x0) < hi]
    return sum(vals) / len(vals) if vals else None


def side_by_side(case_a: dict, case_b: dict, case_b_alt: dict | None = None) -> str:
    """
    Return our Table 1 and Table 2 beside the paper's.

    Case B is under its free-surface condition; ``case_b_alt`` is the other condition,
    shown in an extra column.
    """
    A, B = _modes(case_a), _modes(case_b)
    Bx = _modes(case_b_alt) if case_b_alt else None
    fsb = case_b['body']['free_surface']
    lines = ['Table 1: frequencies (Hz), order numbers and wet/dry ratios — ours | paper',
             f"{'mode':<13}{'dry':>15}{'ord':>8}{'Case A':>15}{'ord':>8}{'ratio':>13}"
             f"{'Case B':>15}{'ord':>8}{'ratio':>13}" + (f"{'B other':>10}" if Bx else '')]
    for name, ref in TABLE1.items():
        a, b = A.get(name), B.get(name)
        if a is None or b is None:
            continue
        row = (f"{LABEL[name]:<13}{a['f_dry_hz']:>7.1f}|{ref[0]:<7.1f}"
               f"{a['order_dry']:>4}|{ref[1]:<3}"
               f"{a['f_wet_hz']:>7.1f}|{ref[2]:<7.1f}{a['order_wet']:>4}|{ref[3]:<3}"
               f"{a['ratio']:>6.2f}|{ref[4]:<6.2f}"
               f"{b['f_wet_hz']:>7.1f}|{ref[5]:<7.1f}{b['order_wet']:>4}|{ref[6]:<3}"
               f"{b['ratio']:>6.2f}|{ref[7]:<6.2f}")
        if Bx and name in Bx:
            row += f"{Bx[name]['ratio']:>10.2f}"
        lines.append(row)
    ta, tb = case_a['added_mass'], case_b['added_mass']
    ma = A.get('rigid_heave', {})
    mb = B.get('rigid_heave', {})
    lines += ['', 'Table 2: transverse translation — ours | paper',
              f"{'':<13}{'M_dry kg':>17}{'M_wet kg':>19}{'C_a':>15}",
              f"{'Case A':<13}{ma.get('generalized_mass_dry_kg', 0):>9.1f}|{TABLE2['M_dry_kg']:<7}"
              f"{ma.get('generalized_mass_wet_kg', 0):>11.1f}|{TABLE2['A']['M_wet_kg']:<7}"
              f"{ta['Ca_transverse']:>8.3f}|{TABLE2['A']['Ca']:<6}",
              f"{'Case B ' + fsb:<13}{mb.get('generalized_mass_dry_kg', 0):>9.1f}|"
              f"{TABLE2['M_dry_kg']:<7}{mb.get('generalized_mass_wet_kg', 0):>11.1f}|"
              f"{TABLE2['B']['M_wet_kg']:<7}{tb['Ca_transverse']:>8.3f}|{TABLE2['B']['Ca']:<6}"]
    if case_b_alt:
        tx = case_b_alt['added_mass']
        mx = _modes(case_b_alt).get('rigid_heave', {})
        lines.append(f"{'Case B ' + case_b_alt['body']['free_surface']:<13}"
                     f"{mx.get('generalized_mass_dry_kg', 0):>9.1f}|{TABLE2['M_dry_kg']:<7}"
                     f"{mx.get('generalized_mass_wet_kg', 0):>11.1f}|{TABLE2['B']['M_wet_kg']:<7}"
                     f"{tx['Ca_transverse']:>8.3f}|{TABLE2['B']['Ca']:<6}")
    lines += ['', 'Fig. 8: mid-body C_a(x) plateau (x/L 0.3-0.7), Case A — ours | paper']
    for name, ref in FIG8_PLATEAU.items():
        p = plateau(A.get(name, {}))
        if p is not None:
            lines.append(f'{LABEL[name]:<13}{p:>8.3f}|{ref}')
    return '\n'.join(lines)
