# Walking layer below the action (rtl_locomotion.locomotion_config.LocomotionConfig).
# Units: m, s, kg, N, N m, rad, Hz. Sources: REFERENCE.md §1 and §5, ENGINEERING.md "Walking in MuJoCo".
control_period: 0.02          # s, one tick (50 Hz)

body:                         # single rigid body of the force distribution (REFERENCE §5)
  mass: 15.0                  # kg
  inertia: [0.1585, 0.0001, -0.0155,
            0.0001, 0.4686, 0.0,
            -0.0155, 0.0, 0.5245]   # kg m^2, body frame, row-major
  gravity: 9.81               # m/s^2
  com_from_model: true        # CoM offset from the kinematic copy (false: base origin)

desired:
  height: 0.30                # m, desired base height above ground (REFERENCE §1)

model_accel:                  # PD model acceleration (REFERENCE §5)
  kp_pos: [0.0, 0.0, 50.0]    # 1/s^2, only height
  kd_vel: [10.0, 10.0, 10.0]  # 1/s
  kp_rpy: [50.0, 50.0, 0.0]   # 1/s^2, yaw not regulated
  kd_omega: [10.0, 10.0, 10.0]  # 1/s

action_set:                   # A = {|a_v| <= max_lin, |a_w| <= max_ang}, elementwise
  max_lin: 10.0               # m/s^2
  max_ang: 20.0               # rad/s^2

gait:                         # trot (REFERENCE §5) + contact-state correction (gait.py)
  frequency: 2.0              # Hz
  duty: 0.5                   # stance fraction
  phase_offsets: [0.0, 0.5, 0.5, 0.0]   # FR, FL, RR, RL
  early_touchdown_progress: 0.55        # contact after this swing fraction ends the swing
  liftoff_min_support: 2      # delay a lift-off while fewer other feet stand (0: never delay)
  liftoff_max_delay: 0.3      # ... by at most this fraction of the swing
  late_touchdown: true        # stance foot without contact: unloaded, keeps reaching down (false: pure schedule)

swing:
  apex_height: 0.08           # m (0.05-0.10 walked in the prototype; reference 0.13)
  xy_fraction: 0.8            # swing progress at which xy reaches the foothold (then straight down)
  raibert_gain: 1.0           # x v T_stance / 2
  velocity_feedback: 0.03     # s, k in + k (v - v_d)
  clip_x: 0.15                # m, foothold offset limit along x
  clip_y: 0.08                # m, along y
  foot_offset_y: 0.0          # m, outward shift of the nominal foothold (under the thigh joint)
  ground_from_feet: true      # foothold z from a plane through the feet's contact points (false: base z - h)
  touchdown_depth: 0.01       # m, aim this far below the estimated ground
  late_reach_speed: 0.3       # m/s, late touchdown / lost contact: reach down this fast
  late_reach_max: 0.06        # m, ... at most this far below the plan / last contact
  lookahead: 0.5              # PD target at t + lookahead * control_period
  kp: 30.0                    # N m/rad
  kd: 1.0                     # N m s/rad (kd 3 fell in the prototype)
  gravity_compensation: true
  min_leg_length: 0.12        # m, IK clamp
  max_leg_length_ratio: 0.995 # IK clamp, fraction of thigh + calf
  jacobian_damping: 1.0e-4    # m^2, damped least squares for dq targets

stance:
  solver: qp                  # qp (OSQP) | lsq (closed form + clipping, the reference's way)
  action_frame: body          # frame the action's accelerations are read in: body | heading
  mu: 0.7                     # friction pyramid coefficient
  fz_min: 10.0                # N
  fz_max: 130.0               # N
  wrench_weights: [1.0, 1.0, 1.0, 50.0, 50.0, 50.0]   # diagonal of W (fx fy fz tx ty tz); angular >= 50
  regularization: 1.0e-2      # reg ||f||^2 (also conditions the QP: A'W'WA has rank 6)
  kd: 0.0                     # N m s/rad on stance joints
  gravity_compensation: true  # add leg gravity torques (legs are 8.3 of 15.2 kg)
  joint_damping_compensation: 1.0   # add this share of joint damping x dq (go2.yaml joint.damping)
  joint_friction_compensation: 1.0  # add this share of the joint friction loss (go2.yaml joint.frictionloss)
  friction_velocity: 0.2      # rad/s, friction compensation = loss tanh(dq / this)
  eps_abs: 1.0e-4             # OSQP
  eps_rel: 1.0e-4
  max_iter: 400
  rho: 0.1
  polish: false
