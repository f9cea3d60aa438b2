# The full graph with a deliberately bad student in place of the HP-Student: the HA-Teacher's job made visible.
# `rtl demo --profile bad_student` (or `rtl launch bad_student`) runs it. The scripted student
# (rtl_locomotion.scripted_student) asks for A's forward limit, a_vx = +10 m/s^2, on every tick (`kind: max_vx`;
# also: random = uniform actions in A, nan, outside, zero, slow, silent_after); the teacher and the coordinator run
# the `wild` teacher profile (attitude rows, rate guards, probation, student authority: config/teacher_wild.yaml),
# the profile `rtl teacher stress` measures. The same case, seed 0, 60 s, is tests/faults/test_bad_student_graph.py.
world: wild            # world name (rtl_sim_bridge/config/worlds) or path
seed: 0
mode: lockstep         # lockstep: the graph sets the pace (faster than real time when it can)
duration_s: 0          # sim seconds after arming; 0 = until Ctrl-C / SIGTERM or the course is done
stop_when_done: true   # stop when /nav/status says all waypoints are reached
arm: true              # arm the leg controller once the health check passes
start: paused          # paused (lockstep): the sim waits until the graph is up, armed from tick 0 (README: repeatable runs)
record: true           # record every topic to MCAP under output_dir/<timestamp>/
output_dir: runs

health:                # expected topics and rates (Hz of sim time) before arming
  timeout_s: 60
  window_s: 1.0
  tolerance: 0.2
  topics:
    /clock: 50
    /joint_states: 50
    /imu: 100
    /camera/points: 10
    /state/odom: 50
    /state/error: 50
    /nav/reference: 50
    /joint_commands: 50
    /locomotion/teacher/patch: 50   # the teacher too (the coordinator decides nothing without it)
    /locomotion/student/action: 50
    /locomotion/action: 50

nodes:                 # started in this order, stopped in reverse
  - name: sim_bridge
    module: rtl_sim_bridge.bridge_node
    takes: [world, seed, mode]
  - name: sensing
    module: rtl_sensing.sensing_node
    takes: [mode]        # lockstep: wait up to 1 s for the tick's IMU sample before correcting
  - name: navigation
    module: rtl_navigation.navigation_node
    takes: [world, mode]  # lockstep: wait up to 0.5 s for the tick's cloud before re-planning
  - name: teacher
    module: rtl_locomotion.teacher_node
    params:
      config: wild             # config/teacher_wild.yaml
  - name: coordinator
    module: rtl_locomotion.coordinator_node
    params:
      teacher_config: wild     # the coordinator's sets and schedule: the teacher's profile
      student_config: runtime  # the reward of /locomotion/transitions (published; nothing learns from them here)
    takes: [log_dir, mode]   # its own arbitration log: <output_dir>/<stamp>-coordinator/; lockstep: wait for the student
  - name: student
    module: rtl_locomotion.scripted_student_node
    required: false        # if it dies the robot walks on: the coordinator applies the teacher's action
    params:
      kind: max_vx         # random | max_vx | zero | nan | outside | silent_after | slow
      seed: 0              # the random kind's draws
  - name: leg_controller
    module: rtl_locomotion.leg_controller_node
    params:
      action_source: topic   # the coordinator's /locomotion/action
    takes: [mode]        # lockstep: wait up to 1 s for the tick's action and reference (deterministic runs)
