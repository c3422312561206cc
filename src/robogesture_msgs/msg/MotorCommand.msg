# Per-joint PD command at the bridge's control rate: tau_applied = kp (q - q_meas) + kd (dq - dq_meas) + tau.
std_msgs/Header header     # header.stamp: time the command applies
string[] joint_names       # joint names, config order
float32[] q                # target position, rad
float32[] dq               # target velocity, rad/s
float32[] kp               # position gain, Nm/rad
float32[] kd               # velocity gain, Nm s/rad
float32[] tau              # feed-forward torque, Nm
bool hold                  # true while the bridge is holding (watchdog or e-stop)
