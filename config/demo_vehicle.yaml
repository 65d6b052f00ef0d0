# Demo vehicle: the paper body's hull and shell (config/paper_body.yaml), its equipment
# trimmed for free running, a keel ballast that gives a metacentric height, and cruciform
# tail fins that make it statically stable in pitch and yaw. Copy it for your own vehicle:
# every value says why it is what it is. Regenerate the shipped basis with
# `python scripts/make_bases.py`; re-solve the ballast after a change of mass with
# `python scripts/trim_ballast.py config/demo_vehicle.yaml`.
name: demo_vehicle
fluid: {density_kg_m3: 1000.0}          # fresh water, as the paper
geometry:                                # the paper hull: R = 0.25 m, L = 3.3 m, 0.2 m cone nose
  segments:
    - {type: flat_end, radius_m: 0.25}
    - {type: cylinder, length_m: 3.1, radius_m: 0.25}
    - {type: cone, length_m: 0.2, radius_end_m: 0.0}
structure:
  # the paper's shell unchanged (doc/paper_body.md): Timoshenko, E = 9.8 GPa GRP, nu = 0.3
  model: timoshenko
  youngs_modulus_pa: 9.8e9
  poisson_ratio: 0.3
  wall_thickness_m: [[0, 0.001553], [1.65, 0.011622], [3.3, 0.008988]]
  mass_per_length_kg_m: [[0, 3.8920], [0.1, 5.4142], [0.2, 6.9327], [0.3, 8.4474], [0.4, 9.9584], [0.5, 11.4656], [0.6, 12.9691], [0.7, 14.4689], [0.8, 15.9649], [0.9, 17.4572], [1, 18.9457], [1.1, 20.4305], [1.2, 21.9116], [1.3, 23.3889], [1.4, 24.8624], [1.5, 26.3322], [1.6, 27.7983], [1.7, 28.3386], [1.8, 27.9559], [1.9, 27.5728], [2, 27.1895], [2.1, 26.8060], [2.2, 26.4222], [2.3, 26.0381], [2.4, 25.6538], [2.5, 25.2692], [2.6, 24.8844], [2.7, 24.4993], [2.8, 24.1140], [2.9, 23.7284], [3, 23.3425], [3.1, 22.9564], [3.15, 16.9655], [3.2, 11.0747], [3.25, 5.2842], [3.3, 0.0100]]
  lumped_masses:
    # Trim. The paper's station masses put the centre of mass 0.28 m aft of the centre of
    # buoyancy (62.6 % of the mass aft); a free-running vehicle must have it under the
    # centre of buoyancy, or it stands on its tail (the buoyancy couple, about 1.7 kN m, is
    # 80 times what the ballast below can right). So the aft equipment bay (the paper's
    # stations 0.0..0.9 m, 343 kg) sits 0.5 m further forward, on the floor of the hull
    # (z = -0.01 m: batteries and heavy equipment low, as in any AUV).
    - {x_m: 0.50, mass_kg: 39.0593, z_m: -0.01}
    - {x_m: 0.60, mass_kg: 41.0355, z_m: -0.01}
    - {x_m: 0.70, mass_kg: 43.0117, z_m: -0.01}
    - {x_m: 0.80, mass_kg: 44.9880, z_m: -0.01}
    - {x_m: 0.90, mass_kg: 46.9642, z_m: -0.01}
    - {x_m: 1.00, mass_kg: 45.5303, z_m: -0.01}
    - {x_m: 1.10, mass_kg: 35.5712, z_m: -0.01}
    - {x_m: 1.20, mass_kg: 25.6121, z_m: -0.01}
    - {x_m: 1.30, mass_kg: 15.6530, z_m: -0.01}
    - {x_m: 1.40, mass_kg: 5.6939, z_m: -0.01}
    # the rest of the paper's station masses, unchanged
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
    # Trim ballast (last entry, solved by scripts/trim_ballast.py for the FE mass matrix):
    # its mass makes the vehicle neutral (W = B: structure 612.50 kg, displacement
    # 621.77 kg), its station puts the centre of mass at the x of the centre of buoyancy,
    # and it is lead on the keel (z = -0.2 m, inside the 0.25 m radius). With the bay on
    # the floor, GM = z_B - z_G = 8.5 mm = 1.7 % of the diameter: AUVs carry 1-2 %, enough
    # to right roll and hold a level attitude at rest (W GM = 52 N m/rad), small enough
    # that the fins, not the hydrostatics, set the dynamics under way.
    - {x_m: 1.548765, mass_kg: 9.273776, z_m: -0.2}
immersion: {wetted_fraction: 1.0, free_surface: none}   # Case A: fully submerged
mesh: {elements: 66, panels: 320}      # the paper body's converged mesh
hydrodynamics:
  # Fresh water at 20 C (kinematic viscosity 1.0e-6 m2/s, the default) at the default 2 m/s
  # reference speed: Re = 6.6e6 on the length for the skin friction of the defaults.
  # axial_cd: default 0.188 on the frontal area 0.196 m2 (Hoerner 1965: friction with the
  #   form factor of l/d = 6.6, 0.094, plus the base drag of the flat tail, 0.095).
  # crossflow_cdc: default 0.759 = eta(6.6) 0.633 x 1.2 (Allen & Perkins 1951; Hoerner).
  # hull_lift_coefficient: default 2.0 per rad on the frontal area at the tail face: the
  #   linear term of Jorgensen (1977) for a blunt base (the lift the separated base leaves).
  fins:
    # Cruciform tail fins, fin centre of pressure 0.15 m ahead of the tail face, i.e.
    # 1.43 m aft of the centre of gravity. Static stability in pitch (and yaw, the same by
    # symmetry), per unit u^2 alpha at small angle of attack, about the centre of gravity:
    #   Munk moment (A33 - A11) u w, destabilising:      (560.0 - 54.4) = 506 N m
    #   hull lift, 1/2 rho 2.0 A_f x 1.58 m, restoring:  0.5*1000*2.0*0.196*1.58 = 311 N m
    #   two fins 1/2 rho A a x 1.43 m, restoring:        2*0.5*1000*0.15*3.36*1.43 = 723 N m
    # so the fins alone beat the Munk moment by 1.43x, and with the hull lift the restoring
    # moment is 2.04x the destabilising one (the finless hull is unstable: 311 < 506).
    # area 0.15 m2 and aspect ratio 1.5 (span 0.474 m, chord 0.316 m): a = 3.36 per rad by
    # Helmbold at the effective aspect ratio 3 (the hull as a reflection plane); the
    # default stall angle 15 deg and zero-lift drag are kept.
    - {name: port, x_m: 0.15, roll_deg: 0, area_m2: 0.15, aspect_ratio: 1.5}
    - {name: top, x_m: 0.15, roll_deg: 90, area_m2: 0.15, aspect_ratio: 1.5}
    - {name: starboard, x_m: 0.15, roll_deg: 180, area_m2: 0.15, aspect_ratio: 1.5}
    - {name: bottom, x_m: 0.15, roll_deg: 270, area_m2: 0.15, aspect_ratio: 1.5}
