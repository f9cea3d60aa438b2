# HP-Student for runtime learning from the physics prior (`rtl train`): student.yaml with four changes, marked.
# Bounds and docs of every key: rtl_locomotion/student/config.py.
observation:              # o = [d_wp, psi_wp, e(10)] -> clip(o / scale, -clip, clip)
  d_wp_scale: 5.0         # m
  psi_wp_scale: 3.141592653589793   # rad; psi_wp is wrapped to (-pi, pi] first
  #        h     roll  pitch yaw  vx   vy   vz   wx   wy   wz
  e_scale: [0.15, 0.35, 0.35, 1.0, 0.4, 0.4, 0.4, 1.0, 1.0, 1.0]   # safety-set half-widths where S has a row
  clip: 5.0
action:                   # A = {|a_v| <= max_lin, |a_w| <= max_ang}; actor works in u in [-1, 1]^6, a = scale * u
  max_lin: 10.0           # m/s^2
  max_ang: 20.0           # rad/s^2
reward:                   # magnitudes; signs are fixed in reward.py (see there)
  lyapunov: 100.0         # x (e'Pe - e1'Pe1), positive when the Lyapunov value decreases
  progress: 50.0          # x (d_prev - d), positive when getting closer
  waypoint: 100.0
  waypoint_decay: 0.0     # paper's lambda in exp(-lambda T_reach); 0 keeps the reference's constant bonus
  goal: 500.0
  collision: 100.0        # x -1
  fall: 10000.0           # x -1
  energy: 0.05            # x -p_motor
  copper_loss: 1.3
  track_lin_vel: 5.0      # x exp(-|e_v|^2 / track_sigma2)
  track_ang_vel: 5.0      # x exp(-|e_w|^2 / track_sigma2)
  track_sigma2: 0.2
  lin_vel_index: [4, 5, 6]
  ang_vel_index: [7, 8, 9]
  orientation: 80.0       # x -|e_rpy|^2
  height: 50.0            # x -|e_h|
  P:                      # the reference's Lyapunov matrix
    - [140.6434, 0, 0, 0, 0, 0, 5.3276, 0, 0, 0]
    - [0, 134.7596, 0, 0, 0, 0, 0, 6.6219, 0, 0]
    - [0, 0, 134.7596, 0, 0, 0, 0, 0, 6.622, 0]
    - [0, 0, 0, 49.641, 0, 0, 0, 0, 0, 6.8662]
    - [0, 0, 0, 0, 11.1111, 0, 0, 0, 0, 0]
    - [0, 0, 0, 0, 0, 3.3058, 0, 0, 0, 0]
    - [5.3276, 0, 0, 0, 0, 0, 3.6008, 0, 0, 0]
    - [0, 6.6219, 0, 0, 0, 0, 0, 3.6394, 0, 0]
    - [0, 0, 6.622, 0, 0, 0, 0, 0, 3.6394, 0]
    - [0, 0, 0, 6.8662, 0, 0, 0, 0, 0, 4.3232]
agent:
  algorithm: ddpg         # ddpg (the reference) | td3
  actor_hidden: [512, 256, 128]
  critic_hidden: [512, 256, 128]
  activation: elu
  final_init: 0.003       # output layers start small: the untrained student asks for ~0 acceleration
  actor_lr: 0.0001         # reference 1e-3 (trained from scratch); from the physics prior a smaller step keeps it
  critic_lr: 0.001
  gamma: 0.99
  polyak: 0.995
  batch_size: 256
  exploration_std: 0.02   # unit action space, symmetric, then clipped to [-1, 1]
  grad_clip: 0.0
  actor_delay_updates: 2000   # critic-only warm-up: an untrained critic must not pull the prior policy away
  prior_weight: 0.0       # physics-prior term of the actor loss; 2.5 and 10 were tried on wild (README): falls still
  trust_region: 0.03      # (student.yaml: 0) each unit action within 0.03 of the prior's (0.3 m/s^2, 0.6 rad/s^2),
                          # about 1.5 x the exploration std, where the critic has data. 12 episodes from the shipped prior
                          # (wild, no pushes, seeds 1000-1011): 0 falls with 0.03, 2 with 0.1, 8 of 8 after the warm-up with 0
  td3:
    target_noise: 0.2
    target_noise_clip: 0.5
    policy_delay: 2
  seed: 0
  torch_threads: 1        # one thread per process (ENGINEERING: processes share 2 cores)
buffer:
  capacity: 100000
  teacher_fraction: null  # null: uniform over student and teacher tuples
learner:
  mode: thread            # thread | inline (deterministic, for tests and reproducible runs)
  update_ratio: 0.25      # updates per robot step (student.yaml: 1.0; an update costs ~50 ms on 1 core here)
  learning_starts: 1000
  sync_every: 10          # updates between copies of the actor to the acting policy
  max_backlog: 100.0
  frozen: false
  idle_sleep_s: 0.002
  worker_nice: 10          # the learner thread yields the CPU to acting (measured: p99 4 ms -> 0.1 ms)
