# Gesture model sizes and inference defaults (read by `robogesture train`, the aligner and generator
# nodes, `robogesture bench`). Sized for real time on 2 CPU cores; see docs/MODELS.md.

# The aligner reads num_codebooks, codebook_size and frame_rate from the configured tokenizer
# (config/tokenizer.yaml -> robogesture.audio.tokenizer.tokenizer_spec; path relative to the
# repository root). The values under `aligner:` are used only if that cannot be read.
tokenizer_config: config/tokenizer.yaml

aligner:
  num_codebooks: 8          # from tokenizer_config
  codebook_size: 256        # from tokenizer_config
  frame_rate: 50.0          # from tokenizer_config (Hz)
  num_classes: 138          # gesture classes of the library (config/gestures), without "none" (class id 0)
  d_model: 160
  num_layers: 4
  num_heads: 4
  ff_mult: 3.0
  dropout: 0.1
  first_layer: 1            # its output is injected into the generator's first block
  shallow_layer: 2          # -> beat head and the shallow cross-attention features
  semantic_dim: 64          # compressed global semantic vector (FiLM input)
  fps: 30.0
  chunk_frames: 30          # T (1 s)
  history_frames: 60        # 2T; the audio window is 3T
  conv_layers: 2            # convolutional front-end (kernel 5) over the summed code embeddings ...
  conv_kernel: 5
  conv_stride: 2            # ... whose first layer halves the token rate (50 -> 25 Hz; use 1 for Mimi's 12.5 Hz)
  semantic_bag: 3           # semantic head: + standardised histograms of the first 3 codebooks (whisper_rvq's semantic ones) over the window and the chunk; 0 = off
  lookahead_s: 0.0          # s of audio past the chunk's end in its window (trained; adds as much latency; docs/MODELS.md)

generator:
  num_joints: 41            # 17 upper body + 24 hand, config/robot.yaml order
  d_model: 192
  num_blocks: 6
  num_heads: 4
  mlp_mult: 3.0
  dropout: 0.0
  time_freq_dim: 128
  history_blocks: null      # null: the later half (blocks 3, 4, 5) see the past motion (delayed injection)

inference:
  steps: 4                  # ODE steps per chunk (6: +45 % time; see docs/MODELS.md)
  solver: euler             # euler | midpoint
  guidance: history         # none | history | history_audio (needs train.p_audio_drop > 0)
  history_scale: 0.8        # v = v_nohist + s (v_full - v_nohist); < 1 = anti-inertia; provisional (docs/MODELS.md)
  audio_scale: 1.0
  noise_scale: 1.0          # std of the initial noise
  blend_frames: 3           # first frames of a chunk cross-faded from the previous chunk's extrapolation
  seed: 0
  num_threads: 2
  runtime: onnx             # onnx (ONNX Runtime, ~2x faster per chunk: reports/benchmarks.md) | torch (eager)
  initial_history: rest     # rest | null
  topk: 5
  template_variant: random  # template_input generators: a begun gesture's handedness, even odds from the
                            # utterance's seed (the audio cannot tell it) | first: always slot 0
  template_onset_frames: 5  # frames into the first chunk naming a class at which its template begins
  template_blend: 1.0       # template_input generators: after the network the hands follow the running template
                            # by this share of its blend weight, as the corpus was made (0 = off; docs/MODELS.md)
  template_blend_joints: hands  # hands | owned (every joint the template owns)
