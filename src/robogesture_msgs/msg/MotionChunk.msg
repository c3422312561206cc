# A chunk of joint-space motion in the robot config's joint order.
std_msgs/Header header     # header.stamp: audio time of frame 0 (playout adds the playout delay)
uint64 seq                 # chunk counter within the stream
string utterance_id
float32 fps                # frames per second (default 30)
string[] joint_names       # D names, config order (17 upper body + 24 hand)
uint32 frames              # number of frames
float32[] positions        # frames x D, row-major, radians
bool end_of_utterance
