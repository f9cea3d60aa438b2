# The HA-Teacher's candidate for one control tick (a_HA = F_k (e - e*)) and its certificate.
std_msgs/Header header
# Body frame: linear m/s^2, angular rad/s^2.
geometry_msgs/Accel action
# True only while the acting gain passed the full certificate (all LMIs at A(s(k)), e(k) inside).
bool certified
bool patch_active
# Tick the current patch started at (-1: none).
int64 patch_start
# Current tick minus the tick of the state the gain was solved for.
uint32 age_ticks
# Where the gain came from: solve, presolved, last_verified, default, adopted,
# best_uncertified:<origin>, standstill.
string level
float64[10] e_star
string reason
