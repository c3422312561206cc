# Semantic-acoustic aligner output for one motion chunk (T motion frames, 1 message per chunk).
std_msgs/Header header     # header.stamp: audio time of motion frame 0 of this chunk
uint64 chunk_seq           # motion chunk counter within the stream
string utterance_id
uint32 frames              # T: motion frames of the chunk (default 30 at 30 fps)
# Shallow (prosodic) features over the aligner's window: shallow_shape = [frames, dims], row-major.
uint32[2] shallow_shape
float32[] shallow
# Deep (semantic) features: deep_shape = [frames, dims], row-major.
uint32[2] deep_shape
float32[] deep
# First-layer audio features (injected into the generator's first block): first_shape = [frames, dims].
uint32[2] first_shape
float32[] first
float32[] beat             # T x 2 row-major: [normalized joint speed, normalized onset strength], unitless [0, 1]
int32 semantic_class       # argmax class id of the semantic head (0 = "none")
string semantic_label      # its name in the gesture library
float32 semantic_confidence  # softmax probability of semantic_class
int32[] topk_ids           # top-k class ids, best first
float32[] topk_probs       # their probabilities
float32[] global_semantic  # compressed global semantic vector (FiLM input), length = its dims
bool end_of_utterance
