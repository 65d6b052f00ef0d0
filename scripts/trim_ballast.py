"""
Trim a vehicle: solve its last lumped mass (the trim ballast) for neutral, level trim.

    python scripts/trim_ballast.py config/demo_vehicle.yaml

Keeps the ballast's ``z_m`` and solves its ``mass_kg`` and ``x_m`` so that, for the
finite-element mass matrix the pipeline builds (not the nominal numbers of the file),
the structural mass equals the displaced mass ρV (W = B) and the centre of mass lies at the
x of the centre of buoyancy (no trim moment). Prints the solved ballast, the resulting
W − B, x_G − x_B and the metacentric height GM = z_B − z_G (fully submerged), and the line
to put in the file. The beam nodes follow the ballast's station, so the solve iterates.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hydroelastic_ros.core.modal.beam import assemble, mass_properties  # noqa: E402, I100
from hydroelastic_ros.io.files.body import load_body  # noqa: E402
from hydroelastic_ros.io.files.build import beam_model, fluid_problem  # noqa: E402


def trim_state(body):
    """Return (mass, x_g, z_g, displaced mass, x_b) of ``body`` from its FE mass matrix."""
    beam = beam_model(body)
    _, M = assemble(beam.nodes_x, beam.props, beam.model, beam.lumped)
    m, r_g, _ = mass_properties(M, beam.nodes_x, 0.0)
    prob = fluid_problem(body)
    return m, float(r_g[0]), float(r_g[2]), prob.rho * prob.wetted_volume, \
        prob.wetted_centroid_x


def solve(body, iterations: int = 30):
    """Return the body with its last lumped mass solved for W = B and x_G = x_B."""
    s = body.structure
    if s is None or not s.lumped_masses:
        raise SystemExit('trim_ballast: the body needs a structure with lumped masses')
    for _ in range(iterations):
        lm = s.lumped_masses[-1]
        m, xg, _, disp, xb = trim_state(body)
        mass = lm.mass_kg + (disp - m)
        x = lm.x_m + (xb - xg) * disp / mass
        s = dataclasses.replace(s, lumped_masses=s.lumped_masses[:-1] + (
            dataclasses.replace(lm, mass_kg=mass, x_m=x),))
        body = dataclasses.replace(body, structure=s)
    return body


def main(argv=None) -> int:
    """Solve and print the trim ballast of a body file."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('body')
    args = ap.parse_args(argv)
    body = solve(load_body(args.body))
    lm = body.structure.lumped_masses[-1]
    m, xg, zg, disp, xb = trim_state(body)
    print(f'ballast: mass {lm.mass_kg:.6f} kg at x {lm.x_m:.6f} m, z {lm.z_m:g} m')
    print(f'mass {m:.6f} kg, displaced {disp:.6f} kg (W - B = {(m - disp) * 9.80665:.2e} N)')
    print(f'x_G - x_B = {xg - xb:.2e} m, z_G = {zg:.6f} m, GM = {-zg * 1000:.3f} mm')
    print(f'    - {{x_m: {lm.x_m:.6f}, mass_kg: {lm.mass_kg:.6f}, z_m: {lm.z_m:g}}}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
