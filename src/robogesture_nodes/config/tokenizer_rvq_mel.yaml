# The rvq_mel tokenizer alone: the v1 models and their ablations were trained on its codes
# (robogesture train --tokenizer-config config/tokenizer_rvq_mel.yaml; scripts/ablations.sh).
# The default selector is config/tokenizer.yaml.
backend: rvq_mel
rvq_mel:
  model_dir: models/tokenizer_rvq
