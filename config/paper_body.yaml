# The seed paper's example body (§3), reconstructed by scripts/calibrate_paper_body.py
# (second pass); see doc/paper_body.md for the reasoning and the achieved numbers.
# Given by the paper: R = 0.25 m, L = 3.3 m, 0.2 m cone nose, flat tail, rho = 1000 kg/m3,
# E = 9.8e9 Pa (the paper's "EI = 9.8e9 N/m2" read as Young's modulus), nu = 0.3,
# total structural mass 612.5 kg (Table 2), station masses <= 54.7 kg (Fig. 5), mostly aft.
# Reconstructed (not in the paper): wall thickness t(x), the mass distribution, beam model.
# Station-mass reading used here: FE stations -- a light shell plus 28 lumped station masses at x = 0, 0.1, ..., 3.3 m (every 2nd beam node); station = lump + shell of its +-0.05 m, <= 54.7 kg.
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
  # Cowper thin-ring shear coefficient (package default). Shell own mass at 1600 kg/m3
  # (chopped-glass GRP, consistent with E ~ 10 GPa): 66.4 kg of the total.
  wall_thickness_m: [[0, 0.001553], [1.65, 0.011622], [3.3, 0.008988]]
  # distributed mass = the shell's own mass only (tabulated, linear between points; it
  # carries its rotary inertia on the wall radius, which is exact for a shell).
  mass_per_length_kg_m: [[0, 3.8920], [0.1, 5.4142], [0.2, 6.9327], [0.3, 8.4474], [0.4, 9.9584], [0.5, 11.4656], [0.6, 12.9691], [0.7, 14.4689], [0.8, 15.9649], [0.9, 17.4572], [1, 18.9457], [1.1, 20.4305], [1.2, 21.9116], [1.3, 23.3889], [1.4, 24.8624], [1.5, 26.3322], [1.6, 27.7983], [1.7, 28.3386], [1.8, 27.9559], [1.9, 27.5728], [2, 27.1895], [2.1, 26.8060], [2.2, 26.4222], [2.3, 26.0381], [2.4, 25.6538], [2.5, 25.2692], [2.6, 24.8844], [2.7, 24.4993], [2.8, 24.1140], [2.9, 23.7284], [3, 23.3425], [3.1, 22.9564], [3.15, 16.9655], [3.2, 11.0747], [3.25, 5.2842], [3.3, 0.0100]]
  # station masses (frames + equipment) as point masses on beam nodes (no own rotary
  # inertia); each plus the shell of its +-0.05 m is <= 54.7 kg.
  lumped_masses:
    - {x_m: 0.00, mass_kg: 39.0593}
    - {x_m: 0.10, mass_kg: 41.0355}
    - {x_m: 0.20, mass_kg: 43.0117}
    - {x_m: 0.30, mass_kg: 44.9880}
    - {x_m: 0.40, mass_kg: 46.9642}
    - {x_m: 0.50, mass_kg: 45.5303}
    - {x_m: 0.60, mass_kg: 35.5712}
    - {x_m: 0.70, mass_kg: 25.6121}
    - {x_m: 0.80, mass_kg: 15.6530}
    - {x_m: 0.90, mass_kg: 5.6939}
    - {x_m: 1.00, mass_kg: 1.5491}
    - {x_m: 1.10, mass_kg: 1.7651}
    - {x_m: 1.20, mass_kg: 1.9810}
    - {x_m: 1.30, mass_kg: 2.1969}
    - {x_m: 1.40, mass_kg: 2.4128}
    - {x_m: 1.50, mass_kg: 1.9993}
    - {x_m: 1.60, mass_kg: 1.4810}
    - {x_m: 1.70, mass_kg: 0.9626}
    - {x_m: 1.80, mass_kg: 0.4443}
    - {x_m: 2.40, mass_kg: 3.6416}
    - {x_m: 2.50, mass_kg: 12.1387}
    - {x_m: 2.60, mass_kg: 20.6357}
    - {x_m: 2.70, mass_kg: 29.1328}
    - {x_m: 2.80, mass_kg: 37.6299}
    - {x_m: 2.90, mass_kg: 33.9883}
    - {x_m: 3.00, mass_kg: 25.4912}
    - {x_m: 3.10, mass_kg: 16.9941}
    - {x_m: 3.20, mass_kg: 8.4971}
# total 612.50 kg; heaviest station 47.96 kg at
# x = 0.40 m; back half (x < 1.65 m) carries 62.6 % of the mass;
# densest 0.1 m section 4000 kg/m3 (limit 4000).
# Case A = this file; Case B = --wetted-fraction 0.5 --free-surface none (the paper's
# assumption; phi_zero is reported too).
immersion: {wetted_fraction: 1.0, free_surface: none}
# converged: see doc/paper_body.md (elements 66 -> 132 and panels 320 -> 640 change the
# frequencies by < 0.1 % and the added mass by < 0.2 %).
mesh: {elements: 66, panels: 320}
# Viscous manoeuvring loads (doc/design.md §4.1). The paper's body is finless and gives no
# coefficients, so every value is the package's geometry default (the basis records each
# one's formula and source); the mode arrays of the basis do not depend on this section.
hydrodynamics:
  # Fresh water at 20 C, 1.0e-6 m2/s (the paper's 1000 kg/m3), at 2 m/s, a typical cruise
  # of a 3.3 m vehicle: Re = 6.6e6 on the length, turbulent, for the ITTC-1957 friction.
  reference_speed_m_s: 2.0
  kinematic_viscosity_m2_s: 1.0e-6
  # Left to their defaults, with the values they resolve to:
  # axial_cd 0.188 on the frontal area 0.196 m2: Hoerner (1965) friction with the form
  #   factor of l/d = 6.6 (0.094) plus the base drag of the flat tail (0.095); a blunt base
  #   doubles the drag of a streamlined body.
  # crossflow_cdc 0.759 = eta(6.6) 0.633 x 1.2: Allen & Perkins (1951) finite-length factor
  #   on Hoerner's subcritical cylinder; the same on every strip (the 0.2 m cone is short).
  # hull_lift_coefficient 2.0 per rad on the frontal area, at the tail face: Jorgensen's
  #   (1977) base term 2 A_base/A_ref, the lift that the separated flow behind the flat tail
  #   leaves on the body (potential flow gives only the Munk moment).
  # fins: none (the paper's body has none).
