# speaker node parameters (robogesture_nodes/speaker_node.py; docs/DIALOGUE.md).
# Start: install/robogesture_nodes/lib/robogesture_nodes/speaker --ros-args --params-file config/speaker.yaml
# The audio goes to the tokenizer (source: topic); the tokenizer plays it on the speaker (playback)
# delayed by the same playout_delay as mpc_filter's motion.
speaker:
  ros__parameters:
    tts_engine: piper         # piper (bundled joe voice) | espeak
    tts_voice: ""             # espeak: en-us, en-gb+f3 ...; piper: path of a .onnx voice; "" = default
    tempo_to_rate: true       # speak at the reply tag's tempo (responder.yaml style_tempo)
    output_topic: /audio/input  # the tokenizer's input_topic
    block_s: 0.02             # s of audio per AudioChunk
    lead_s: 0.1               # s: a block is released this long before its audio time
    fill_lead_s: 0.1          # s: a next sentence still missing this long before its audio time starts
                              # the silence fill (kept apart from lead_s: a large lead_s releases known
                              # audio early without padding the reply with silence)
    sentence_gap: 0.15        # s of silence between sentences
    playout_delay: 3.0        # s; keep equal to mpc_filter's and the tokenizer's (speaking_until)
    max_queue: 2              # replies waiting while one is spoken (oldest dropped)
    interrupt: false          # true: a new reply cuts the one being spoken
    seed: 0                   # Piper noise seed
    ahead_delay: 0.0          # s; > 0: each reply's audio goes out ahead of real time (its whole known
                              # audio, not paced) and is played with this delay of its own, carried in
                              # its utterance id (<id>~ahead<ms>): what the first chunk's compute needs
                              # plus a margin (the converse profile sets it; docs/DIALOGUE.md).
                              # 0: real-time pace, with mpc_filter's adaptive playout delay
    ahead_min_audio_s: 2.1    # s of audio made before an ahead reply starts: what its first chunk needs (1 s
                              # + the aligner's 0.5 s lookahead, which whisper_rvq's 1-s blocks round up to 2 s)
    ahead_max_s: 20.0         # s a block goes out at most ahead of its audio time (< mpc_filter max_lead)
    ahead_first_pause_max_s: 1.0  # s: a shorter first sentence ("Hmm, let me think.") starts the reply alone
                              # when a pause this long at most after it covers ahead_min_audio_s (0: off)
    diagnostics_period: 1.0   # s
