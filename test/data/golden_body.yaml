# Small body for the replay regression (fast to recompute; independent of the shipped bases).
# It carries every load of the vehicle model, so that the regression covers them: default
# hydrodynamics from the geometry, cruciform tail fins, and a ballast below the axis.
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
  lumped_masses: [{x_m: 0.3, mass_kg: 4.0, z_m: -0.05}]
mesh: {elements: 16, panels: 128}
hydrodynamics:
  fins:
    - {name: port, x_m: 0.12, roll_deg: 0, area_m2: 0.006, aspect_ratio: 1.5}
    - {name: top, x_m: 0.12, roll_deg: 90, area_m2: 0.006, aspect_ratio: 1.5}
    - {name: starboard, x_m: 0.12, roll_deg: 180, area_m2: 0.006, aspect_ratio: 1.5}
    - {name: bottom, x_m: 0.12, roll_deg: 270, area_m2: 0.006, aspect_ratio: 1.5}
