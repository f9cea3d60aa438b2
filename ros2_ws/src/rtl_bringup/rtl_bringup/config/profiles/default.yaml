# The full graph on the default wild world (rtl_bringup.launch_profile.LaunchProfile).
# `rtl launch` (no argument) runs this; `rtl launch PATH.yaml` runs another profile.
world: wild            # world name (rtl_sim_bridge/config/worlds) or path
seed: 0
mode: lockstep         # lockstep: the graph sets the pace (faster than real time when it can)
duration_s: 0          # sim seconds after arming; 0 = until Ctrl-C / SIGTERM or the course is done
stop_when_done: true   # stop when /nav/status says all waypoints are reached
arm: true              # arm the leg controller once the health check passes
start: running         # paused (lockstep): the sim waits until the graph is up, armed from tick 0 (README: repeatable runs)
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
  - name: leg_controller
    module: rtl_locomotion.leg_controller_node
    takes: [mode]        # lockstep: wait up to 1 s for the tick's reference (deterministic runs)
