# Demo manoeuvre: a thrust ramp and lateral fin pulses, as body-frame wrenches at the thrust
# point (the tail by default). Played by `python -m hydroelastic_ros.ros.play`.
rate_hz: 100.0            # command publishing rate
duration_s: 10.0
frame_id: base_link
# thrust (surge force, N) piecewise linear through [t_s, Fx_N]
thrust: [[0.0, 0.0], [2.0, 1500.0], [8.0, 1500.0], [9.0, 0.0]]
# lateral fin pulses: force (N) and torque (N m) added over [t_s, t_s + duration_s)
pulses:
  - {t_s: 3.0, duration_s: 0.02, force_n: [0.0, 0.0, 800.0], torque_nm: [0.0, 0.0, 0.0]}
  - {t_s: 5.0, duration_s: 0.02, force_n: [0.0, 800.0, 0.0], torque_nm: [0.0, 0.0, 0.0]}
  - {t_s: 7.0, duration_s: 0.05, force_n: [0.0, 0.0, -600.0], torque_nm: [0.0, 50.0, 0.0]}
