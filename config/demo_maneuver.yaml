# Demo manoeuvre of the default vehicle (config/demo_vehicle.yaml: 622 kg, 3.3 m, cruciform
# tail fins): body-frame wrenches at the thrust point (the tail by default), played by
# `python -m hydroelastic_ros.ros.play`. Body frame FLU: +Fy at the tail yaws the nose to
# starboard, +Fz at the tail pitches it down.
#
#    0 -  2 s  thrust ramp 0 -> 140 N, then constant to the end
#    2 - 28 s  straight run toward terminal speed: about 2.5 m/s, where the thrust balances
#              the axial drag of the hull and the zero-lift drag of the four fins
#   28 - 38 s  turn to starboard: a lateral force of 80 N at the tail, as a rudder would give
#   38 - 42 s  straight on the new heading
#   42 - 46 s  dive: 80 N up at the tail (nose down, as a stern plane would give)
#   46 - 50 s  level off: 80 N down at the tail, then the fins and the keel hold the attitude
#   50 - 56 s  straight at the new depth
rate_hz: 100.0            # command publishing rate
duration_s: 56.0
frame_id: base_link
# thrust (surge force, N) piecewise linear through [t_s, Fx_N]
thrust: [[0.0, 0.0], [2.0, 140.0], [56.0, 140.0]]
# control forces (N) and torques (N m) added over [t_s, t_s + duration_s)
pulses:
  - {t_s: 28.0, duration_s: 10.0, force_n: [0.0, 80.0, 0.0], torque_nm: [0.0, 0.0, 0.0]}
  - {t_s: 42.0, duration_s: 4.0, force_n: [0.0, 0.0, 80.0], torque_nm: [0.0, 0.0, 0.0]}
  - {t_s: 46.0, duration_s: 4.0, force_n: [0.0, 0.0, -80.0], torque_nm: [0.0, 0.0, 0.0]}
