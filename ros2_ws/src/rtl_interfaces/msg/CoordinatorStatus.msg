# The coordinator's decision for one control tick.
std_msgs/Header header
# "student", "teacher" or "stand".
string mode
# Why this mode: e.g. "nominal", "trigger_margin", "trigger_outside_safe", "student_missing",
# "student_stale", "student_nonfinite", "student_out_of_set", "teacher_window", "repatch".
string reason
float64[10] e
# Lyapunov value e' P e.
float64 etpe
geometry_msgs/Accel student_action
geometry_msgs/Accel teacher_action
geometry_msgs/Accel applied_action
# Ticks since the teacher's gain was solved (0: solved for this very state).
uint32 patch_age_ticks
# True when the acting gain holds a full certificate at the current state.
bool certified
uint32 teacher_steps_left
uint64 tick
uint64 teacher_activations
uint64 uncertified_ticks
uint64 rejected_student_actions
