# HA-Teacher, our default profile (docs/teacher.md explains every choice and shows the measurements).
# Load with rtl_locomotion.teacher_model.load_teacher_config("default"); coverage: `rtl teacher coverage`.
#
# Why these numbers (paper Theorems 1-2; the coverage sweep decides, tau is the price):
#  * chi / theta: the patch centre e* = chi e(k) takes the state closer to its goal, so e^ = (1-chi) e
#    is small and fits the patch; theta is as large as Theorem 1 allows (theta + chi eta < 1, 0.005 spare).
#    Definition 2 (stay in S, end in L) is then checked directly for each patch, not inferred from
#    the patch box (theta + chi > 1 here, so the patch box alone does not keep e inside S).
#  * alpha: the slowest decay that certifies the band; smaller alpha shortens Theorem 2's tau_min.
#  * gamma: the value that makes LMI 5 least demanding for this alpha and kappa.
#  * kappa: the paper's mismatch bound, kept.
#  * model.discretization zoh: the exact sampled model of h (and of the attitude): an acceleration
#    held over the step also moves h by T^2/2 a_z. The paper's Euler model ignores it.
# Measured (`rtl teacher coverage`: 24x24 grid over S, 320 states of S \ L; x4 random attitudes): certified
# (robust level) 100 % at zero attitude and 100 % over random roll/pitch/yaw in +-0.2 rad (98.1 % at
# +-0.25 rad); tau_min = 42.45 -> tau = 43 ticks (0.86 s). The paper profile: 0 % and 0 %.
profile: default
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
  c: [0.15, 0.4]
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
  couple_cascade: [100.0, 0.2, 0.0]  # decoupled first (100: every channel its own block, so a_v answers e_v
                                     # and a_w the attitude only), then channels < 0.2 decoupled, exact last
  split_cascade: [0.2]      # the 0.2 stage first with translation (h, vx, vy) and attitude as two blocks:
                            # half its solve time, no cross terms; certifies 7 of the 10 bench states that
                            # the decoupled stage does not (docs/teacher.md, "Solver and speed")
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
probation:                  # longer teaching after quick re-triggers (coordinator.PatchSchedule; off)
  enabled: false
  quick_ticks: 25           # a trigger within this many ticks of a hand-back is quick
  max_windows: 8            # windows in a row owed after quick re-triggers: 1, 2, 4, ... up to this
student_authority:          # less authority after quick re-triggers (coordinator; off)
  enabled: false
  cut: 0.5                  # authority x this per quick re-trigger (quick: probation.quick_ticks)
  min_fraction: 0.03125     # lowest authority: the student's box is this fraction of A's bounds
  recovery_s: 10.0          # student time from min_fraction back to full authority, s
standstill:
  kp_h: 50.0
  kd_v: 5.0
  kp_rp: 50.0
  kd_w: 10.0
