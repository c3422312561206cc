# Audio tokenizer backend (robogesture.audio.tokenizer.make_tokenizer). Switching backend is this
# one value; the aligner sizes itself from robogesture.audio.tokenizer.tokenizer_spec().
backend: whisper_rvq            # rvq_mel | whisper_rvq (embedded, trained by the project) | mimi (moshi's Mimi)

rvq_mel:
  # 16 kHz, 20 ms frames (50 Hz), 8 codebooks x 256; see models/tokenizer_rvq/MODEL_CARD.md
  model_dir: models/tokenizer_rvq   # relative to the repository root, or absolute

whisper_rvq:
  # 16 kHz, 20 ms frames (50 Hz), 8 codebooks x 256: 3 semantic (whisper-base encoder states, residual
  # k-means) + the first 5 of rvq_mel's; codes in 1 s blocks. See models/tokenizer_whisper_rvq/MODEL_CARD.md
  model_dir: models/tokenizer_whisper_rvq
  threads: 1                # CTranslate2 threads for the encoder (~20 ms per 1 s block)

mimi:
  # 24 kHz, 80 ms frames (12.5 Hz), codebooks of 2048. A LOCAL file, loaded with
  # moshi.models.loaders.get_mimi(path): e.g. a Hugging Face cache copy of
  # kyutai/moshiko-pytorch-bf16/tokenizer-e351c8d8-checkpoint125.safetensors (docs/AUDIO.md).
  weights: null
  num_codebooks: 8
  device: cpu
  # torch threads. On 2 cores shared with the aligner and generator nodes one thread avoids
  # oversubscription (measured on a busy 2-core machine: ~60 ms per frame with 1, ~450 ms with 2)
  threads: 1
