# Unitree Go2 model figures (read by rtl_sim_bridge.go2_model.load_robot_config).
#
# Units: m, kg, kg m^2, rad, N m, rad/s, N m s/rad.
# Frames: the trunk frame `base` is REP-103 (x forward, y left, z up); leg figures are given for
# the front-left leg and mirrored per leg (y for right legs, x of hip figures for rear legs).
# Figures are taken from Unitree's published robot description (numbers only); entries marked
# "estimate" are ours (link centres of mass and collision shapes are not in the figures).

trunk:
  mass: 6.921                                    # kg
  com: [0.0211, 0.0, -0.0054]                    # m, trunk frame
  principal_inertia: [0.1070, 0.0981, 0.0245]    # kg m^2, about the CoM
  inertia_quat: [0.70710678, 0.0, 0.70710678, 0.0]  # (w, x, y, z): principal axes = trunk axes rotated +90 deg about y
  box_half_size: [0.1881, 0.04675, 0.057]        # m, collision box centred at the trunk origin
  imu_pos: [-0.0256, 0.0, 0.0423]                # m, IMU site (axes = trunk axes)

depth_camera:
  pos: [0.29, 0.0, 0.03]     # m, trunk frame, front of the trunk
  pitch_down: 0.349066       # rad (20 deg) below horizontal
  fovy: 73.74                # deg, vertical field of view (90 deg horizontal at 4:3)

hip:
  offset: [0.1934, 0.0465, 0.0]      # m, hip (abduction) joint in the trunk frame, front-left
  mass: 0.678                        # kg
  inertia: [0.00088, 0.00060, 0.00048]  # kg m^2, diagonal about the link CoM
  com: [0.0, 0.0, 0.0]               # m, hip frame (estimate)
  range: [-1.0472, 1.0472]           # rad, axis x
  cylinder_radius: 0.046             # m, collision cylinder along y (estimate)
  cylinder_span: [0.055, 0.105]      # m, outward (|y|) extent of the cylinder from the hip joint (estimate)

thigh:
  offset: 0.0955                     # m, thigh joint outward (|y|) from the hip joint
  length: 0.213                      # m, thigh joint to calf joint, straight down at q = 0
  mass: 1.152                        # kg
  inertia: [0.00595, 0.00584, 0.00088]  # kg m^2, diagonal about the link CoM
  com: [0.0, 0.0, -0.03]             # m, thigh frame, left leg (estimate)
  range_front: [-1.5708, 3.4907]     # rad, axis y, front legs
  range_rear: [-0.5236, 4.5379]      # rad, axis y, rear legs
  capsule_radius: 0.022              # m (estimate)
  capsule_span: [0.03, 0.19]         # m below the thigh joint (estimate)

calf:
  length: 0.213                      # m, calf joint to foot centre
  mass: 0.2414                       # kg, including the foot
  inertia: [0.00149, 0.00146, 0.000053]  # kg m^2, diagonal about the link CoM
  com: [0.0, 0.0, -0.12]             # m, calf frame (estimate)
  range: [-2.7227, -0.8378]          # rad, axis y
  capsule_radius: 0.012              # m, thinner than the foot so the foot touches first (estimate)
  capsule_span: [0.02, 0.19]         # m below the calf joint (estimate)

foot:
  radius: 0.022                      # m, sphere at the calf's end
  friction: 0.7                      # sliding friction (the reference's value)
  condim: 3                          # contact dimensionality: normal + 2 tangential
  solref: [0.005, 1.0]               # (time constant s, damping ratio): stiff, needed on height fields

joint:
  damping: 0.1                       # N m s/rad
  armature: 0.01                     # kg m^2 (reflected rotor inertia)
  frictionloss: 0.2                  # N m

motor:
  # N m, (hip, thigh, calf). Calf 35.55 is the paper's reference value; Unitree's description
  # lists 45.43 N m for the knee.
  torque_limit: [23.7, 23.7, 35.55]
  max_speed: [30.0, 30.0, 20.0]      # rad/s, (hip, thigh, calf); used by the motor model

poses:
  home: [0.0, 0.9, -1.8]             # rad, (hip, thigh, calf) per leg: crouched, base ~0.29 m
  stand: [0.0, 0.6088, -1.2176]      # rad, Unitree's stand-up target (hip +-0.0057 ignored), base ~0.37 m

sim:
  timestep: 0.002                    # s (500 Hz physics)
  # implicitfast: joint damping and actuator velocity terms integrated implicitly (stable with
  # small link inertias and stiff foot contacts), at about the cost of Euler.
  integrator: implicitfast
