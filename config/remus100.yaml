# REMUS 100 AUV (Hydroid / WHOI), after T. Prestero (2001), "Verification of a six-degree
# of freedom simulation model for the REMUS autonomous underwater vehicle", MSc thesis,
# MIT/WHOI (cited below as P2001). Copy this file for your own torpedo-shaped vehicle: change
# the Myring numbers, the masses and the published coefficients, run
# `python scripts/trim_ballast.py your.yaml` and paste the solved trim ballast.
#
# Body x runs from the tail face (x = 0) to the nose face (x = 1.3327 m); P2001 measures
# from the nose and puts his origin at the centre of buoyancy, which is here at body
# x_B = 0.7268 m (so P2001's x_fin = -0.638 m is body x = 0.0888 m).
name: remus100
fluid: {density_kg_m3: 1030.0}          # sea water, as P2001
geometry:
  # Myring (1976) hull in P2001's notation and values (his Table of hull parameters):
  # nose a = 0.191 m, mid-body b = 0.654 m, tail c = 0.541 m, n = 2, tail half-angle
  # theta = 0.436 rad (25 deg), diameter d = 0.191 m, nose and tail truncated by
  # a_offset = 0.0165 m and c_offset = 0.0368 m: length 1.3327 m (P2001: 1.33 m). The
  # closed form is tabulated by the geometry (core.modal.geometry.MyringProfile): the panels of a
  # smooth tabulated run follow its arc length, so a dedicated curved segment would add
  # code, not accuracy. Displaced volume 0.031659 m3 (32.609 kg at 1030 kg/m3).
  myring: {nose_length_m: 0.191, midbody_length_m: 0.654, tail_length_m: 0.541,
           diameter_m: 0.191, nose_exponent: 2, tail_angle_deg: 25,
           nose_offset_m: 0.0165, tail_offset_m: 0.0368}
structure:
  # Assumed (P2001 gives no structure): the hull as one aluminium 6061-T6 tube (E = 68.9 GPa,
  # nu = 0.33) with a 3 mm wall; the GRP nose and tail cone are stiffer in bending than the
  # thin aluminium would be at their small radius, so the modes (hundreds of Hz) are a lower
  # bound and matter little for this short, stiff vehicle.
  model: timoshenko
  youngs_modulus_pa: 68.9e9
  poisson_ratio: 0.33
  wall_thickness_m: 0.003
  # Mass: P2001's 30.48 kg (W = 299 N). Of it, 19.83 kg (shell, electronics, sensors) is
  # spread in proportion to the hull section r(x)^2 (equipment fills the hull), so it has
  # its centre at the centre of buoyancy; the battery pack (10.65 kg) sits at x_B, 5 cm
  # below the axis.
  mass_per_length_kg_m: [[0.0000, 0.5150], [0.0333, 1.6755], [0.0666, 3.2610], [0.1000, 5.0879], [0.1333, 7.0104], [0.1666, 8.9152], [0.1999, 10.7178], [0.2332, 12.3584], [0.2665, 13.7981], [0.2999, 15.0157], [0.3332, 16.0043], [0.3665, 16.7689], [0.3998, 17.3236], [0.4331, 17.6894], [0.4664, 17.8923], [0.4998, 17.9619], [0.5331, 17.9628], [0.5664, 17.9628], [0.5997, 17.9628], [0.6330, 17.9628], [0.6663, 17.9628], [0.6997, 17.9628], [0.7330, 17.9628], [0.7663, 17.9628], [0.7996, 17.9628], [0.8329, 17.9628], [0.8663, 17.9628], [0.8996, 17.9628], [0.9329, 17.9628], [0.9662, 17.9628], [0.9995, 17.9628], [1.0328, 17.9628], [1.0662, 17.9628], [1.0995, 17.9628], [1.1328, 17.9628], [1.1661, 17.9320], [1.1994, 17.1258], [1.2327, 15.2264], [1.2661, 12.2339], [1.2994, 8.1483], [1.3327, 2.9695]]
  lumped_masses:
    - {x_m: 0.7268, mass_kg: 10.65, z_m: -0.05}           # battery pack, low in the hull
    # Trim ballast, solved by scripts/trim_ballast.py: W = B and x_G = x_B. Sources
    # disagree on the buoyancy: this Myring hull displaces 32.61 kg at 1030 kg/m3, while
    # P2001 weighs the vehicle at 30.48 kg and lists it near neutral (W = B = 306 N in some
    # copies, W = 299 N from his mass); the model is made neutral, as a trimmed AUV is, by
    # 2.13 kg of lead, 5 cm below the axis like the battery. Together they give
    # z_G = -0.0196 m below the centre of buoyancy, P2001's z_G (GM = 19.6 mm, 10 % of d).
    - {x_m: 0.730605, mass_kg: 2.128645, z_m: -0.05}
immersion: {wetted_fraction: 1.0, free_surface: none}
mesh: {elements: 40, panels: 240}
hydrodynamics:
  # P2001's published coefficients, converted into this package's form (rho = 1030):
  #
  # Axial drag: X_uu = -1/2 rho C_d A_f = -1.62 kg/m (P2001), with the frontal area
  #   A_f = pi d^2/4 = 0.028652 m2: C_d = 2 * 1.62 / (1030 * 0.028652) = 0.1098.
  #   Sources disagree by 4x: Fossen (2021, sec. 8.4) uses C_d = 0.42 after Allen et al.
  #   (2000) on the same frontal area (X_uu = -6.2 kg/m), and some copies of P2001 print
  #   X_uu = -162 (a slip of the exponent; C_d = 11 is no streamlined body). We keep
  #   P2001's -1.62 (C_d = 0.11, what Hoerner's friction plus form factor gives, 0.10).
  axial_cd: 0.1098
  axial_area_m2: 0.028652
  # Cross-flow drag: Y_vv = Z_ww = -131 kg/m (P2001) is his strip integral
  #   -1/2 rho C_dc int 2r dx - 2 (1/2 rho S_fin C_df), with C_dc = 1.1 (Hoerner) and the
  #   fins' cross-flow C_df = 0.56. Our fins carry their own loads, so the hull strips take
  #   the hull part, 131 - 1030 * 0.00665 * 0.56 = 127.16 kg/m; with int 2r dx = 0.22651 m2
  #   over this profile, C_dc = 2 * 127.16 / (1030 * 0.22651) = 1.090 (P2001's 1.1).
  crossflow_cdc: 1.090
  # Hull (body) lift, P2001's method after Hoerner: a normal force 1/2 rho d^2 C_yd u v
  #   with C_yd = 0.003 per degree = 0.1719 per rad (l/d = 7, Hoerner's 6.7..10 range), at
  #   the centre of pressure 0.65 l aft of the nose (body x = 0.35 * 1.3327 = 0.4664 m).
  #   Check P2001's tabulated Y_uvl before relying on it: we did not reproduce it.
  hull_lift_coefficient: 0.1719
  hull_lift_area_m2: 0.036481
  hull_lift_x_m: 0.4664
  # P2001's reference speed (1.5 m/s cruise) and sea water at 15 C, for the defaults that
  # remain (the fins' zero-lift drag).
  reference_speed_m_s: 1.5
  kinematic_viscosity_m2_s: 1.19e-6
  fins:
    # Four fins (two rudders, two stern planes) at P2001's x_fin = -0.638 m from the centre
    # of buoyancy (body x = 0.0888 m), planform S_fin = 0.00665 m2 each, span
    # b_fin = 0.0857 m; lift slope C_La = [1/(2 pi a) + 1/(pi ARe)]^-1 = 3.12 per rad with
    # a = 0.9 and ARe = 2 b^2/S = 2.21 (P2001 after Whicker & Fehlner 1958). Stall: the
    # default 15 deg (P2001's fins deflect at most 13.6 deg). Sources disagree on the lift
    # slope: Fossen's PythonVehicleSimulator remus100.py uses the same area 0.00665 m2 but
    # CL_delta 0.5 (rudder) and 0.7 (stern planes) per rad, four to six times less than
    # P2001's 3.12; we keep P2001's, whose hull coefficients this file uses throughout, and a
    # user with tank data should replace it. cd0: 0, because P2001's X_uu is
    # the axial drag of the whole vehicle, fins included: their parasitic drag is not added
    # on top (their induced drag, zero at zero incidence, still acts in a manoeuvre).
    - {name: port, x_m: 0.0888, roll_deg: 0, area_m2: 0.00665, span_m: 0.0857,
       lift_slope_per_rad: 3.12, cd0: 0.0}
    - {name: top, x_m: 0.0888, roll_deg: 90, area_m2: 0.00665, span_m: 0.0857,
       lift_slope_per_rad: 3.12, cd0: 0.0}
    - {name: starboard, x_m: 0.0888, roll_deg: 180, area_m2: 0.00665, span_m: 0.0857,
       lift_slope_per_rad: 3.12, cd0: 0.0}
    - {name: bottom, x_m: 0.0888, roll_deg: 270, area_m2: 0.00665, span_m: 0.0857,
       lift_slope_per_rad: 3.12, cd0: 0.0}
