# listener node parameters (robogesture_nodes/listener_node.py; docs/DIALOGUE.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/listener --ros-args --params-file config/listener.yaml
# scripts/graph.sh up --profile converse --listen FILE.wav sets source:=file audio_path:=FILE.
listener:
  ros__parameters:
    source: mic               # mic | file | topic
    audio_path: ""            # source file: a wav/flac/ogg of the user speaking (several utterances are fine)
    input_topic: /audio/mic   # source topic: robogesture_msgs/AudioChunk of the user's microphone
    mic_device: ""            # source mic: sounddevice name or index; "" = default input
    mic_sample_rate: 16000
    mic_block_size: 320
    realtime: true            # file: release each block when the ROS clock reaches its last sample (like a mic)
    block_s: 0.02             # file: s per block
    start_delay: 0.5          # file: s after start-up before listening to the file
    wait_for_subscribers: 1   # file: then wait for this many /dialogue/utterance subscribers (the responder)
    wait_timeout: 10.0        # s: listen anyway after this (warns)
    ignore_own_speech: true   # mic/topic: do not listen while the robot's reply plays (/dialogue/speech)
    max_chunk_s: 2.0          # topic: longest AudioChunk accepted (s); longer ones and sample rates outside
                              # 8-96 kHz are dropped before any copy (rejected_too_long / _sample_rate)
    # endpointing (robogesture.dialogue.endpoint): energy VAD on the audio timeline
    idle_s: 0.5               # T_idle: silence that ends an utterance (the paper: 0.5 s)
    onset_s: 0.06             # voiced audio that starts an utterance
    min_speech_s: 0.25        # utterances with less voiced audio are dropped (clicks, coughs)
    max_utterance_s: 15.0     # an utterance is cut here
    preroll_s: 0.2            # audio kept before the onset
    speculate_s: 0.15         # after this much silence the utterance so far is recognized at once, during
                              # T_idle; used if no voice follows before idle_s (0 = recognize after idle_s)
    margin_db: 12.0           # voiced: this far above the tracked noise floor ...
    min_dbfs: -45.0           # ... and above this level
    # speech recognition (robogesture.dialogue.asr): faster-whisper, whisper-base from PyPI
    model_dir: ""             # "" = whisper-base assembled once under $ROBOGESTURE_DATA (~/.cache/robogesture)
    compute_type: int8
    cpu_threads: 2
    language: en              # "" = detect
    beam_size: 1
    vad_filter: true          # faster-whisper's bundled Silero VAD inside the utterance (rejects noise)
    vad_threshold: 0.35       # Silero VAD speech threshold inside the utterance (0.5 missed short 8 kHz words)
    min_avg_logprob: -1.0     # mean log probability of the words below this: "unintelligible" (asks again)
    short_words: 3            # utterances of at most this many words are judged word by word:
    min_word_prob: 0.35       # each word's probability at least this ("Hello" alone is not judged
                              # by its punctuation and end tokens; docs/DIALOGUE.md has the rates)
    max_no_speech_prob: 0.6   # above this with a low confidence: no speech (no reply)
    audio_context_s: 10.0     # encode utterances shorter than 29 s in a window of max(this, length + 1 s)
                              # instead of Whisper's 30 s (same words here, 4-5x faster); 0 = always 30 s
    diagnostics_period: 1.0   # s
