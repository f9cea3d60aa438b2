# The sim bridge with the robot standing under a joint PD hold (no walking): a quick check.
world: wild
seed: 0
mode: lockstep
duration_s: 5
stop_when_done: false
arm: false
record: true
output_dir: runs
health:
  timeout_s: 60
  window_s: 1.0
  tolerance: 0.2
  topics:
    /clock: 50
    /joint_states: 50
    /joint_commands: 50
nodes:
  - name: sim_bridge
    module: rtl_sim_bridge.bridge_node
    takes: [world, seed, mode]
  - name: joint_hold
    module: rtl_locomotion.joint_hold_node
