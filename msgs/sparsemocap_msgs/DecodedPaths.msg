# The best few clip paths from windowed Viterbi over the action graph.

std_msgs/Header header      # stamp = sensor time of the newest observation used
uint32 window               # observations per path (window length)
int32[] path_states         # clip index per step, n_paths x window, row-major
float64[] probabilities     # per-path log probability, n_paths
float64[] weights           # per-path blending weight (sum 1), n_paths
string category             # motion category of the best path, e.g. "walk"
bool stopped                # true when the decoder judged the subject to be still
float64[] sensed_dheading   # the observation's gyro-sensed heading changes, passed on to the blender, rad
float64[] end_offsets       # per path: where the observed window's end aligns, frames from the path's clip's last frame (tempo-adaptive playback, playback="aligned"); empty for clip playback
