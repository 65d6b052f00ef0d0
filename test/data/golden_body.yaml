# Small body for the replay regression (fast to recompute; independent of the shipped bases).
name: golden_body
fluid: {density_kg_m3: 1025.0}
geometry:
  segments:
    - {type: hemispherical_cap, radius_m: 0.1}
    - {type: cylinder, length_m: 1.2, radius_m: 0.1}
    - {type: ellipsoidal_cap, length_m: 0.25, radius_m: 0.1}
structure:
  model: euler
  youngs_modulus_pa: 7.0e10
  poisson_ratio: 0.33
  wall_thickness_m: 0.004
  mass_per_length_kg_m: 30.0
  lumped_masses: [{x_m: 0.3, mass_kg: 4.0}]
mesh: {elements: 16, panels: 128}
