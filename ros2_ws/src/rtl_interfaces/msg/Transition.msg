# One learning transition (o, a, r, o', done) with the source of the action.
uint8 SOURCE_STUDENT=0
uint8 SOURCE_TEACHER=1
std_msgs/Header header
float64[] obs
# Action in physical units: [a_v (m/s^2), a_w (rad/s^2)], body frame.
float64[6] action
float64 reward
float64[] next_obs
bool done
uint8 source
