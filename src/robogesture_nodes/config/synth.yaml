# Semi-synthetic audio-motion data pipeline (robogesture synth; docs/DATA.md).
# scripts -> gesture tagging -> TTS with word times (+ augmentation) -> prosody beat motion ->
# temporal blending (gesture onset 0.4 s before its keyword, quintic in/out) -> safety filter.

sample_rate: 16000          # corpus audio rate (Hz); motion uses robot.yaml motion.fps (30)
shard_size: 100             # utterances per shard
workers: 2                  # processes (both cores); results do not depend on this

scripts:
  backend: template         # template | llm (OpenAI-compatible endpoint, off by default)
  max_gestures: 2           # semantic gestures per utterance (at most)
  llm:                      # only used with backend: llm
    base_url: ""            # e.g. http://localhost:8000/v1 ; empty = disabled
    model: ""
    api_key_env: OPENAI_API_KEY
    timeout_s: 30

blending:
  lead_s: 0.4               # paper: a semantic gesture starts 0.4 s before its keyword
  min_gap_s: 0.1            # gestures closer than this are not both kept (reported)
  lead_in_s: [0.55, 0.9]    # leading silence before the speech (so early keywords fit the lead)
  tail_s: [0.3, 0.7]        # trailing silence before rounding the clip up to whole chunks

safety:
  use_filter: true          # clean with robogesture.safety.filter when it exists
  max_collision_frames_after: 0   # a sample with more colliding frames after cleaning is rejected

gestures:
  samples_per_variant: 6    # IK parameter samples per class and handedness variant (cached)

# Splits: the sentence decides the split (hash of the normalized text), and each split draws its
# voice/prosody setting only from its own cells, so val/test settings never appear in train.
# The standard corpora (scripts/train_models.sh makes them; the shipped models are trained and scored
# on them). indices = the full corpus' index range (its meta.json 'indices'): `robogesture eval` with
# no --corpus makes exactly the test + val utterances of the semantic one from it (data/eval_corpus.py).
standard_corpora:
  semantic: {hours: 10, seed: 1, indices: 6351}
  beat: {hours: 3, seed: 2}

splits:
  ratios: {train: 0.9, val: 0.05, test: 0.05}
  salt: robogesture-v1

tts:
  piper_fraction: 0.35      # share of utterances spoken by Piper (the rest by espeak-ng)
  espeak:
    languages: [en-us, en-gb, en-gb-scotland, en-gb-x-rp, en-gb-x-gbclan, en-gb-x-gbcwmd, en-029, en-us-nyc]
    variants: ["", m1, m2, m3, m4, m5, m6, m7, f1, f2, f3, f4, f5]
    rate: [135, 215]        # words per minute (uniform)
    pitch: [25, 78]
    pitch_range: [20, 90]
    word_gap: [0, 0, 0, 1, 2]
  piper:
    # prosody cells: length_scale bin x noise bin (values uniform inside a bin)
    length_scale_bins: [[0.82, 0.94], [0.94, 1.06], [1.06, 1.18], [1.18, 1.3]]
    noise_scale_bins: [[0.35, 0.55], [0.55, 0.75], [0.75, 0.95]]
    noise_w: [0.5, 1.0]
    sentence_silence: [0.1, 0.3]
  held_out:
    # a setting is (engine, voice, prosody cell); listed ones belong to that split only
    test:
      espeak_languages: [en-gb-x-gbcwmd]   # every variant of this accent
      espeak_variants: [f5]                # this variant with every accent
      piper_length_bins: [3]               # slowest Piper cell (all noise bins)
    val:
      espeak_languages: [en-029]
      espeak_variants: [m7]
      piper_cells: [[0, 2]]                # fastest length bin with the noisiest noise bin

augment:
  speed: [0.9, 1.1]         # resampling speed factor (word times follow), probability below
  speed_p: 0.6
  reverb_rt60: [0.15, 0.6]
  reverb_p: 0.35
  noise_snr_db: [18, 40]
  noise_p: 0.5
  gain_db: [-6, 3]
