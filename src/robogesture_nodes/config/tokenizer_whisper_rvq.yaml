# whisper_rvq alone: the tokenizer of the next models (robogesture train --tokenizer-config
# config/tokenizer_whisper_rvq.yaml; TOKENIZER_CONFIG=config/tokenizer_whisper_rvq.yaml
# ./scripts/train_models.sh). The default selector is config/tokenizer.yaml.
backend: whisper_rvq
whisper_rvq:
  model_dir: models/tokenizer_whisper_rvq
  threads: 1
