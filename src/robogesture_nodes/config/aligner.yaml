# aligner node parameters (robogesture_nodes/aligner_node.py; docs/GRAPH.md, docs/MODELS.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/aligner --ros-args --params-file config/aligner.yaml
# Sizes, window and chunk length come from the checkpoint's config.json (written by `robogesture train`).
aligner:
  ros__parameters:
    checkpoint: models/aligner  # checkpoint directory (config.json + model.safetensors); relative paths are
                              # taken from the project root (the folder holding config/ and models/).
                              # Missing -> exit 2 with the path and the `robogesture train` commands
    threads: 0                # inference threads; 0 = 1 or 2, whichever is faster here (measured at start; /diagnostics threads_choice)
    runtime: ""               # onnx | torch; "" = config/model.yaml's inference.runtime (onnx: reports/benchmarks.md)
    lookahead_s: -1.0         # s of audio after a chunk's end heard before the chunk is emitted: the window
                              # (same length) ends that much later, so a gesture can anticipate a keyword
                              # near the next chunk's start; adds as much latency. < 0 = as the aligner was
                              # trained (its config.json aligner.lookahead_s, `--set model.aligner.lookahead_s`
                              # in `robogesture train`; the shipped models: 0.5). Another value: the node warns
    topk: 5                   # top classes per message
    tokenizer: ""             # expected AudioTokens.tokenizer; "" = the checkpoint's meta.tokenizer, else
                              # config/tokenizer.yaml's backend if its geometry fits the checkpoint
                              # (num_codebooks and frame_rate are always checked against the checkpoint)
    labels: ""                # class names by id: a corpus meta.json (classes.names) or a JSON/YAML list;
                              # "" = the checkpoint's meta.classes.names, else the gesture library
                              # (config/gestures, ids 1..N in sorted name order), else class_<id>
    max_gap_s: 1.0            # s: missing token frames within an utterance (a lost message, seen from the
                              # stamps) are bridged by holding the last code frame; a longer gap ends the
                              # utterance and starts a new one
    semantics: audio          # chunk classes from: audio (the semantic head) | text (the trigger phrases of
                              # the known words: the speaker's /dialogue/speech words, placed as the corpus
                              # places gestures) | fused (text_weight x text + the rest the head). Speech
                              # whose words are unknown (microphone, files) always uses the head.
                              # The converse profile sets fused (config/graph.yaml)
    text_weight: 0.8          # fused: weight of the text's class distribution
    text_lead_s: 0.4          # s a gesture starts before its keyword (the corpus' blending.lead_s)
    diagnostics_period: 1.0   # s
