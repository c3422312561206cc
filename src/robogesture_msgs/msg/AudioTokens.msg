# Discrete audio codes of the streaming tokenizer for one or more tokenizer frames.
std_msgs/Header header     # header.stamp: audio time of the first frame's first sample
uint64 seq                 # token message counter (matches the AudioChunk seq that completed the frames)
string utterance_id
string tokenizer           # backend name, e.g. "rvq_mel" or "mimi"
float32 frame_rate         # tokenizer frames per second (Hz), e.g. 50.0 or 12.5
uint32 num_codebooks       # codebooks per frame (first coarse, the rest residual)
uint32 frames              # number of frames in codes[]
int32[] codes              # frames x num_codebooks, row-major; each in [0, codebook_size)
builtin_interfaces/Time first_frame_stamp  # audio time of frame 0 (same as header.stamp)
bool end_of_utterance
