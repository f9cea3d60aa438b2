# HA-Teacher, the 'wild' profile, for a student that cannot be trusted: the default profile (teacher.yaml,
# whose header explains chi/theta, alpha, gamma, kappa and zoh) plus roll/pitch rows in S, guard rows on
# the roll/pitch rates, decoupled gains only, probation (longer teaching after quick re-triggers) and
# the student authority (after quick re-triggers the student's action box shrinks, and grows back).
# docs/teacher.md ("Second/Third/Eighth/Ninth/Fourteenth integration") has the measurements.
# Load with rtl_locomotion.teacher_model.load_teacher_config("wild").
# Measured (`rtl teacher coverage wild --grid 3 --samples 1`: 1040 states of S \ L): certified 53.8 % at
# zero attitude, 89.0 % over random roll/pitch/yaw in +-0.2 rad; all failures are containment.
# `rtl teacher stress --profile wild` (60 s, no pushes, seeds 0-79, 160 runs, session 14): 152 up (the
# random student in A 78 of 80, the one at A's forward limit 74 of 80), against 137 with model.rotate: true.
# Earlier (session 9, seeds 0-7 and 1000-1003): 11 of 12 each; without the student authority 12 of 12 and
# 3 of 12; the default profile falls with both bad students.
# In runtime learning on the wild course an earlier version (guards, coupled gains) made the
# physics-prior student fall where the default profile did not: not a default.
profile: wild
model:
  period: 0.02              # T, s: the control period (50 Hz)
  rotate: false             # rpy <- rpy + T w: the state's w is in the heading frame, whose map to the
                            # Euler rates is the identity to first order at any yaw. true: the paper's
                            # R(roll, pitch, yaw), which turns that map by the heading (docs/teacher.md)
  discretization: zoh       # euler: the paper's B; zoh: + T^2/2 on h and rpy
sets:
  C:                        # safety rows over e = [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]
    - [1, 0, 0, 0, 0, 0, 0, 0, 0, 0]      # |e_h|  <= 0.15 m
    - [0, 0, 0, 0, 1, 0, 0, 0, 0, 0]      # |e_vx| <= 0.4 m/s
    - [0, 1, 0, 0, 0, 0, 0, 0, 0, 0]      # |roll| <= 0.3 rad
    - [0, 0, 1, 0, 0, 0, 0, 0, 0, 0]      # |pitch| <= 0.3 rad
  c: [0.15, 0.4, 0.3, 0.3]
  guard_C:                  # early warning: a patch also starts when an angular rate exceeds its bound
    - [0, 0, 0, 0, 0, 0, 0, 1, 0, 0]      # |wx| > 1.0 rad/s
    - [0, 0, 0, 0, 0, 0, 0, 0, 1, 0]      # |wy| > 1.0 rad/s
  guard_c: [1.0, 1.0]
  D:                        # action rows over a = [a_v (m/s^2), a_w (rad/s^2)]
    - [1, 0, 0, 0, 0, 0]
    - [0, 1, 0, 0, 0, 0]
    - [0, 0, 1, 0, 0, 0]
    - [0, 0, 0, 1, 0, 0]
    - [0, 0, 0, 0, 1, 0]
    - [0, 0, 0, 0, 0, 1]
  d: [10, 10, 10, 20, 20, 20]
  eta: 0.7                  # L = {|C e| <= eta c}
patch:
  chi: 0.65
  theta: 0.54               # < 1 - chi eta = 0.545
  alpha: 0.92
  kappa: 0.01
  gamma: 0.1164             # argmax of (alpha - (1 + 1/gamma) kappa) / (1 + gamma)
  tau: 43                   # >= tau_min = 42.45 (Theorem 2 at epsilon 0.7324)
  epsilon: 0.7324           # the epsilon that minimises tau_min
  centre: rest              # e* = chi e(k) with vz and angular rates 0: a rest point of A (see docs)
lmi:
  containment: schur        # LMI 4 as [[1, e^'], [e^, Q]] >= 0 (exact); 'paper': Q - n diag^2(e^) > 0
  certify: robust           # certified = five LMIs at A(s(k)) + Definition 2 for every mismatch allowed
  mismatch: actuated        # ... by Assumption 1 with kappa, the mismatch being an acceleration error (range of B)
  definition2_rows: false
  margin: 1.0e-6
  containment_margin: 1.0e-3
  void_on_exit: flag        # a certified patch whose state leaves its ellipsoid or S: uncertified from
                            # there, the same gain acting (resolve: also re-solve; off: the old report)
  regularization: 1.0e-3
  state_scale: [0.15, 0.35, 0.35, 0.35, 0.4, 0.4, 0.4, 1.0, 1.0, 1.0]
  check_tolerance: 1.0e-12
solver:
  max_iter: 60
  tol_gap: 1.0e-6
  tol_feas: 1.0e-7
  time_limit_s: 0.1         # background solves
  trigger_budget_s: 0.008   # the solve at the trigger tick itself (age 0) must finish within this
  couple_cascade: [100.0]   # decoupled gains only: every channel its own block. The coupled stages
                            # certify more states (67.7 % / 97.9 % in the sweep above) but their cross
                            # terms brought the robot down more often (docs/teacher.md, eighth integration)
  decay_cascade: [1.0, 0.6, 0.35]  # then firmer gains (alpha x this) if Definition 2 fails
  rank_tolerance: 0.01      # uncertified gains ranking the same within 1 % are tied: the freshest acts
  iterative_refinement: false
worker:
  mode: thread              # thread | process | inline | off
  predict: true
  ahead: true               # solve ahead while no patch is active (the fast loop: false)
early_handback:
  enabled: false            # event-triggered early hand-back (documented option, off)
  min_ticks: 5
  level: 0.8
probation:                  # longer teaching after quick re-triggers (coordinator.PatchSchedule)
  enabled: true
  quick_ticks: 25           # a trigger within this many ticks of a hand-back is quick
  max_windows: 8            # windows in a row owed after quick re-triggers: 1, 2, 4, ... up to this
student_authority:          # less authority after quick re-triggers (coordinator; on)
  enabled: true
  cut: 0.5                  # authority x this per quick re-trigger (quick: probation.quick_ticks)
  min_fraction: 0.03125     # lowest authority: the student's box is this fraction of A's bounds
  recovery_s: 10.0          # student time from min_fraction back to full authority, s
standstill:
  kp_h: 50.0
  kd_v: 5.0
  kp_rp: 50.0
  kd_w: 10.0
