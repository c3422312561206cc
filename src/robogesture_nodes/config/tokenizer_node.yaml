# tokenizer node parameters (robogesture_nodes/tokenizer_node.py; docs/GRAPH.md, docs/AUDIO.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/tokenizer --ros-args --params-file config/tokenizer_node.yaml
# The tokenizer backend is chosen in config/tokenizer.yaml, the chunker's checks in config/audio.yaml.
# scripts/graph.sh --audio FILE sets source:=file audio_path:=FILE; --text "..." sets source:=tts text:=...
tokenizer:
  ros__parameters:
    source: topic             # file | tts | mic | topic (topic: idle until audio arrives on input_topic)
    audio_path: ""            # source file: a wav/flac/ogg path, or a list of paths (one utterance each)
    text: ""                  # source tts: a text, or a list of texts (one utterance each)
    tts_engine: piper         # piper (bundled joe voice) | espeak
    tts_voice: ""             # espeak: en-us, en-gb+f3 ...; piper: path of a .onnx voice; "" = default
    input_topic: /audio/input # source topic: robogesture_msgs/AudioChunk to tokenize (their stamps are kept)
    mic_device: ""            # source mic: sounddevice name or index; "" = default input
    mic_sample_rate: 16000
    mic_channels: 1
    mic_block_size: 320
    realtime: true            # file/tts: release each block when the ROS clock reaches its last sample's
                              # audio time (like a microphone); false = as fast as possible (tests; a
                              # consumer slower than that may miss chunks beyond the topics' 50-deep history)
    block_s: 0.02             # s per block read from a file / TTS buffer
    start_delay: 1.0          # s after start-up before the first utterance streams
    wait_for_subscribers: 1   # then also wait for this many /audio/tokens subscribers (0 = do not wait)
    wait_timeout: 10.0        # s: stream anyway after this (warns)
    utterance_gap: 0.5        # s of audio timeline between consecutive utterances
    playback: false           # play the audio to a speaker delayed by playout_delay (in sync with motion);
                              # no output device -> reported on /diagnostics, the node carries on
    playback_device: ""       # sounddevice output name or index; "" = default
    playout_delay: 3.0        # s; keep equal to mpc_filter's playout_delay
    max_chunk_s: 2.0          # source topic: longest AudioChunk accepted (s); longer ones and sample rates
                              # outside 8-96 kHz are dropped before any copy (rejected_too_long / _sample_rate)
    tokenizer_config: ""      # path of tokenizer.yaml; "" = the project's config/tokenizer.yaml
    audio_config: ""          # path of audio.yaml (chunker section); "" = the project's config/audio.yaml
    diagnostics_period: 1.0   # s
