# One chunk of mono audio on the audio timeline (published per tokenizer frame).
# header.stamp: audio time of the first sample (the utterance's audio clock, ROS time base).
std_msgs/Header header
uint64 seq                 # chunk counter, strictly increasing within a stream (0, 1, 2, ...)
string utterance_id        # which utterance the chunk belongs to; a new id resets streaming state
uint32 sample_rate         # Hz of samples[] (e.g. 16000 or 24000)
float32[] samples          # mono PCM in [-1, 1], length = tokenizer frame size (last chunk may be shorter)
bool end_of_utterance      # true on the last chunk of an utterance
