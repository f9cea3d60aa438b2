# HA-Teacher with the paper's literal numbers (Section IV-C, Theorems 1-2; REFERENCE §2).
# Measured coverage (`rtl teacher coverage paper`, the default profile's sweep: 320 states of S \ L at
# zero attitude, 1280 with roll/pitch/yaw in +-0.2 rad): 0 % and 0 % certified. Every state fails the
# containment LMI as the paper writes it, Q - n diag^2(e^) > 0 (its level beta is 5 to 3000, needs < 1).
# With the exact Schur form instead (override lmi.containment: schur): 5 % at zero attitude (only the
# states off in vx with |e_h| <= 6 mm) and 0 % over +-0.2 rad. See docs/teacher.md.
profile: paper
model:
  period: 0.02
  rotate: true              # the paper's R(roll, pitch, yaw) of s(k) (see teacher.yaml)
  discretization: euler
sets:
  C:
    - [1, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    - [0, 0, 0, 0, 1, 0, 0, 0, 0, 0]
  c: [0.15, 0.4]
  D:
    - [1, 0, 0, 0, 0, 0]
    - [0, 1, 0, 0, 0, 0]
    - [0, 0, 1, 0, 0, 0]
    - [0, 0, 0, 1, 0, 0]
    - [0, 0, 0, 0, 1, 0]
    - [0, 0, 0, 0, 0, 1]
  d: [10, 10, 10, 20, 20, 20]
  eta: 0.7
patch:
  chi: 0.15
  theta: 0.85
  alpha: 0.8
  kappa: 0.01
  gamma: 1.0
  tau: 10                   # Theorem 2: tau_min = 7.05 at epsilon 1
  epsilon: 1.0
  centre: paper             # e* = chi e(k), all components (eq. 11)
lmi:
  containment: paper        # Q - n diag^2(e^(k)) > 0, as written in Theorem 1
  certify: theorem1         # the paper's claim: the five LMIs
  mismatch: any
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
  time_limit_s: 0.2
  trigger_budget_s: 0.008
  couple_cascade: [0.2, 0.0]   # restricted fast stage first (channels < 0.2 decoupled), exact if needed
  decay_cascade: [1.0, 0.6, 0.35]  # then firmer gains (alpha x this) if Definition 2 fails
  rank_tolerance: 0.01      # uncertified gains ranking the same within 1 % are tied: the freshest acts
  iterative_refinement: false
worker:
  mode: thread
  predict: true
  ahead: true               # solve ahead while no patch is active (the fast loop: false)
early_handback:
  enabled: false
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
