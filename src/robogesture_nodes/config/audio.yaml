# Audio front end (robogesture.audio): chunker checks, sources and optional speaker playback.
chunker:
  clip_level: 0.999         # |x| at or above counts as clipped
  silence_dbfs: -60.0       # blocks quieter than this count as silence
  long_silence_s: 5.0       # report a silent stretch longer than this (once per stretch)
  max_gap_fill_s: 1.0       # stamp gaps up to this are filled with silence; larger restart the timeline
  gap_tolerance_s: 0.005
  fill_rejected: true       # a NaN/Inf block becomes silence of its length (keeps the timeline)

source:
  kind: file                # file | microphone | tts | topic
  block_s: 0.02             # block length for file and tts sources
  realtime: true            # pace file/tts sources at real time (the live graph)
  microphone:
    device: null            # sounddevice name or index; null = default input ("pulse" with PulseAudio)
    sample_rate: 16000
    channels: 1
    block_size: 320
  tts:
    engine: piper           # piper | espeak
    voice: null             # espeak: en-us, en-gb+f3 ...; piper: path to a .onnx voice (default joe)

playback:
  enabled: false            # play the audio delayed by the playout delay (speech in sync with motion)
  device: null              # sounddevice output; missing device -> reported and disabled
  sample_rate: 16000
