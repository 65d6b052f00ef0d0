# hydroelastic_node parameters (every one, with its default). Use with
#   ros2 run hydroelastic_ros hydroelastic_node --ros-args --params-file node.yaml
# read-only parameters define the model and are fixed at start-up; the others can be set
# at run time (ros2 param set). Unknown names or out-of-range values stop the node with one
# line on stderr. use_sim_time (ROS) makes the node step on /clock.
hydroelastic_node:
  ros__parameters:

    # Wet modal basis (.npz) from hydroelastic_modes; empty = the shipped Case A basis of the
    # paper body. string, read-only.
    basis_file: ""

    # Fixed integration rate of the coupled rigid-elastic stepper (Hz). double [50, 20000],
    # read-only.
    integration_rate_hz: 1000.0

    # Rate of odom, pose, modal_state and tip_deflection (Hz); must divide into whole
    # integration steps. double [1, 20000], read-only.
    publish_rate_hz: 250.0

    # Gravity (m/s^2); 0 disables gravity and buoyancy. double [0, 30], read-only.
    gravity_mps2: 9.80665

    # Modal damping ratio of every retained wet mode (unless modal_damping_ratios is given).
    # double [0, 1], read-only.
    modal_damping_ratio: 0.02

    # Per-mode damping ratios, in basis order after truncation; empty = use modal_damping_ratio.
    # double_array [0, 1], read-only.
    # modal_damping_ratios: [0.02, 0.03]   (unset: see above)

    # Keep at most this many wet elastic modes (lowest frequencies first); 0 = all. int [0,
    # 1000], read-only.
    max_modes: 0

    # Drop wet modes above this frequency (Hz); the default keeps what the default 250 Hz
    # publish rate resolves (below its Nyquist frequency); 0 = no limit. double [0, 1e+06],
    # read-only.
    max_mode_frequency_hz: 120.0

    # Body-x station (m, from the centre of mass) where cmd_wrench acts; default the tail end.
    # double [-10000, 10000], read-only.
    # thrust_point_x: -2.5   (unset: see above)

    # Body-x station (m, from the centre of mass) of tip_deflection; default the nose. double
    # [-10000, 10000], writable.
    # tip_station_x: 2.5   (unset: see above)

    # Initial position of base_link in world (ENU, m); default 10 m below the free surface.
    # double_array [-1e+07, 1e+07], 3 values, writable.
    initial_position: [0.0, 0.0, -10.0]

    # Initial roll, pitch, yaw of base_link in world (deg, REP-103 intrinsic Z-Y-X).
    # double_array [-360, 360], 3 values, writable.
    initial_rpy_deg: [0.0, 0.0, 0.0]

    # Diagonal linear damping of the rigid body [surge, sway, heave, roll, pitch, yaw] (N s/m, N
    # m s/rad). double_array [0, 1e+09], 6 values, read-only.
    linear_damping: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    # Diagonal quadratic damping (N s^2/m^2, N m s^2/rad^2). double_array [0, 1e+09], 6 values,
    # read-only.
    quadratic_damping: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    # Ocean current in world (ENU, m/s), used in every relative-velocity term of the
    # manoeuvring loads; |v| <= 20 m/s. double_array [-20, 20], 3 values, writable.
    current_velocity: [0.0, 0.0, 0.0]

    # Publish the rigid resultant of each load term (buoyancy, gravity, drag, cross_flow,
    # hull_lift, fins, command) on ~/debug/<term> (WrenchStamped, body frame, about the
    # origin) at every output step, for tuning coefficients. bool, read-only.
    debug_wrenches: false

    # Names of the internal-load stations (topics loads/<name>: WrenchStamped in base_link,
    # the force and moment of the part aft of the station on the part forward of it); empty =
    # the defaults midship, quarter_aft, quarter_fwd and fin_root (when the body has fins).
    # string array, read-only.
    load_station_names: []

    # Body-x of each load station (m, from the origin), as many as load_station_names.
    # double array, each in [-1e4, 1e4], read-only.
    load_station_x: []

    # Names of the sensor sections (topics sensor/<name>: PoseStamped in base_link, the
    # displaced and rotated section with the static correction); none by default.
    # string array, read-only.
    sensor_station_names: []

    # Body-x of each sensor section (m, from the origin), as many as sensor_station_names.
    # double array, each in [-1e4, 1e4], read-only.
    sensor_station_x: []

    # Rate of loads/<station> and sensor/<station> (Hz), at most publish_rate_hz: the first
    # publish step of each period. Loads at this rate alias modes above its half.
    # double [0.1, 20000], read-only.
    structural_rate_hz: 50.0

    # Rate of body_markers (MarkerArray: deformed axis coloured by |bending moment|,
    # undeformed outline) (Hz), at most publish_rate_hz. double [0.1, 20000], read-only.
    marker_rate_hz: 20.0

    # Exaggeration of the deflection in body_markers (1 = true scale); the default shows the
    # default vehicle's trim sag (3e-5 m at the nose) as 0.1 m, 3 % of its length.
    # double [0, 1e+06], writable.
    deflection_scale: 3000.0

    # A command older than this falls back to zero wrench (s). double [0.001, 3600], writable.
    command_timeout_s: 0.5

    # Commanded force components are clamped to +/- this (N); 0 = derived from the body: 4 x
    # its structural weight m g (standard g), above any thruster or fin. double [0, 1e+09],
    # writable.
    max_force_n: 0.0

    # Commanded torque components are clamped to +/- this (N m); 0 = derived from the body:
    # the derived max_force_n times the body length. double [0, 1e+09], writable.
    max_torque_nm: 0.0

    # Frame id of the world (ENU). string, read-only.
    world_frame: "world"

    # Frame id of the body (FLU); cmd_wrench must carry it (or an empty frame_id). string, read-
    # only.
    body_frame: "base_link"

    # Record commands and outputs to this MCAP file (refuses an existing file); empty = no
    # recording. string, read-only.
    record_path: ""

    # Water exit and entry: with a basis family (hydroelastic_modes --wetted-fractions) as
    # basis_file the node computes the wetted fraction from the pose (doc/exit.md).
    # Initial body velocity of base_link [u, v, w, p, q, r] (body frame FLU, m/s and rad/s).
    # double[6] [-1e4, 1e4], read-only.
    initial_velocity: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    # World height of the free surface (m); a basis family computes the wetted fraction
    # against it. double [-1e7, 1e7], read-only.
    free_surface_z: 0.0

    # Added-mass rate force of a basis family run: lagrange (conserves energy, the default)
    # or momentum (von Karman, loses 1/2 v^T dA/dt v). string, read-only.
    exit_force_model: "lagrange"

    # ROS: step on /clock (rosgraph_msgs/Clock) instead of wall time. bool.
    use_sim_time: false
