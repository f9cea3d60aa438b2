# Simulator bridge parameters (rtl_sim_bridge.sim_config.SimConfig). Units in the comments.
world: wild                 # world name in config/worlds/ or a path to a world YAML
seed: 0                     # world generation and sensor noise seed
mode: realtime              # realtime (wall-clock paced) | lockstep (advance when the command arrives)
lockstep_timeout_s: 1.0     # lockstep: wall s to wait for a command before advancing anyway
start_paused: false         # start paused; resume with the /sim/pause service (std_srvs/SetBool false)
contact_force_threshold_n: 5.0   # foot counts as in contact above this normal force, N
fall_height_m: 0.15         # base height above ground below this = fall, m
fall_tilt_rad: 1.0          # |roll| or |pitch| above this = fall, rad
camera_enabled: true
pushes: true                # apply the world's push schedule (false: none, as in the paper's experiments)

rates:                      # Hz; each must divide the 500 Hz physics rate into whole steps
  control_hz: 50.0          # control tick: /clock, lockstep period
  imu_hz: 100.0
  joint_states_hz: 50.0
  foot_contacts_hz: 50.0
  ground_truth_hz: 50.0
  status_hz: 10.0

imu:                        # white noise per sample + constant bias per episode
  gyro_noise_std: 0.005     # rad/s
  gyro_bias_std: 0.001      # rad/s
  acc_noise_std: 0.05       # m/s^2
  acc_bias_std: 0.02        # m/s^2
  orientation_noise_std: 0.002  # rad per axis

motor:
  delay_s: 0.0              # actuator delay, s (REFERENCE.md §5 uses 0.01)
  command_timeout_s: 0.1    # no valid command for this long (sim time) -> damping mode, s
  damping_kd: 2.0           # damping mode gain, N m s/rad
  max_kp: 500.0             # largest accepted kp, N m/rad
  max_kd: 50.0              # largest accepted kd, N m s/rad
  position_tolerance: 0.05  # q_des may exceed the joint range by this, rad

camera:                     # onboard ray-cast depth camera on site depth_camera
  width: 64                 # rays per row
  height: 48                # rays per column
  fov_deg: 90.0             # horizontal field of view, deg
  min_range: 0.1            # m
  max_range: 10.0           # m
  noise_std: 0.005          # depth noise, m
  rate_hz: 10.0             # frames per second
  hfield_interp: triangles  # triangles (as MuJoCo collides) | bilinear
