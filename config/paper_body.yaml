# The seed paper's example body (§3), reconstructed by scripts/calibrate_paper_body.py;
# see doc/paper_body.md for the reasoning and the achieved numbers.
# Given by the paper: R = 0.25 m, L = 3.3 m, 0.2 m cone nose, flat tail, rho = 1000 kg/m3,
# E = 9.8e9 Pa (the paper's "EI = 9.8e9 N/m2" read as Young's modulus), nu = 0.3,
# total structural mass 612.5 kg (Table 2), station masses <= 54.7 kg (Fig. 5), mostly aft.
# Reconstructed (not in the paper): wall thickness t(x), the mass distribution, beam model.
name: paper_body
fluid: {density_kg_m3: 1000.0}
geometry:
  segments:
    - {type: flat_end, radius_m: 0.25}
    - {type: cylinder, length_m: 3.1, radius_m: 0.25}
    - {type: cone, length_m: 0.2, radius_end_m: 0.0}
structure:
  # timoshenko: a thin shell with L/D = 6.6 has strong shear deformation and rotary
  # inertia in its higher bending modes; that is what compresses the paper's dry
  # f2/f1 = 2.18 and f3/f1 = 3.21 (Euler-Bernoulli free-free: 2.76 and 5.40).
  model: timoshenko
  youngs_modulus_pa: 9.8e9
  poisson_ratio: 0.3
  # shell wall, linear between tail, mid-body and nose stations (x from the tail, m);
  # Cowper's thin-ring shear coefficient (default). Shell own mass at 1600 kg/m3
  # (chopped-glass GRP, consistent with E ~ 10 GPa): 86.6 kg of the total.
  wall_thickness_m: [[0, 0.002397], [1.65, 0.011933], [3.3, 0.018956]]
  # distributed mass (shell + frames + distributed equipment), kg/m, linear between
  # stations; it carries its rotary inertia on the wall radius (package convention).
  mass_per_length_kg_m: [[0, 575.8159], [0.8, 117.2149], [1.6, 28.6009], [2.4, 36.7096], [3.3, 419.0233]]
  # equipment units as point masses (no own rotary inertia), each well under the
  # 54.7 kg station cap together with the distributed mass of its 0.1 m strip.
  lumped_masses:
    - {x_m: 0.20, mass_kg: 0.1040}
    - {x_m: 1.20, mass_kg: 22.2304}
    - {x_m: 3.05, mass_kg: 23.4229}
# total 612.50 kg; largest 0.1 m station 54.72 kg at
# x = 0.05 m; back half (x < 1.65 m) carries
# 58.4 % of the mass.
# Case A = this file; Case B = --wetted-fraction 0.5 --free-surface none (the paper's
# assumption; phi_zero is reported too).
immersion: {wetted_fraction: 1.0, free_surface: none}
# converged: see doc/paper_body.md (elements 66 -> 132 and panels 320 -> 640 change the
# frequencies by < 0.1 % and the added mass by < 0.2 %).
mesh: {elements: 66, panels: 320}
