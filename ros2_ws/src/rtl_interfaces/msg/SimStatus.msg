# Simulator bridge status, published once per control tick.
std_msgs/Header header
# "realtime" or "lockstep".
string mode
bool paused
# Simulated seconds per wall-clock second over the last window.
float64 real_time_factor
uint64 physics_steps
# Commands rejected (bad values, names or sizes) since start.
uint64 rejected_commands
# True while no valid command arrived within the timeout (motors damped).
bool damping
string last_reject_reason
# Lockstep only: ticks advanced without a command, after lockstep_timeout_s of wall time, since
# start. Nonzero means the run's pace was set by the wall clock on those ticks (not repeatable).
uint64 lockstep_timeouts
