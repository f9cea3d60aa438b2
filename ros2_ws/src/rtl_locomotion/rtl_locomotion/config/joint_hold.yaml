# Joint PD hold: the trivial controller that keeps the Go2 standing (used by the demo,
# the bridge tests and the lockstep benchmark until the walking controller exists).
pose: stand        # "stand" or "home" (from the robot description, rtl_sim_bridge/config/go2.yaml)
kp: 50.0           # N m / rad
kd: 3.5            # N m s / rad
