# Stage 1: representation disentanglement pre-training (the aligner only).
#   robogesture train --stage 1 [--resume] [--set train.max_steps=...]
stage: 1
model_config: model.yaml    # relative to this folder
out_dir: out/train/stage1   # relative to the repository root

data:
  kind: loader              # loader | synthetic (smoke runs: or pass --synthetic)
  loader: robogesture.data.training:gesture_data   # function(options, model_cfg, train_cfg) -> DataBundle
  options:                  # see src/robogesture_nodes/robogesture/data/training_options.py
    # corpus folder per source; null = $ROBOGESTURE_DATA/corpus/<source> (ROBOGESTURE_DATA defaults
    # to ~/.cache/robogesture); relative paths are taken from the repository root
    corpora: {semantic: null}
    split_train: train
    split_val: val          # null: no validation
    cache_dir: null         # whole-utterance codes + beat targets; null = out/cache/training_data
    std_floor: 0.02         # rad: floor of the per-joint std of the motion normalisation
    beat_percentile: 95     # beat target: per utterance, x / max(p95(x), floor) clipped to [0, 1]
    speed_floor: 0.1        # rad/s, floor of the joint-speed scale
    onset_floor: 0.05       # floor of the onset-strength scale
  synthetic_options: {utterances: 64, val_utterances: 8, seconds: 6.0}

train:
  seed: 0
  max_steps: 20000
  batch_size: 64
  lr: 3.0e-4
  weight_decay: 0.01
  warmup_steps: 500
  min_lr_ratio: 0.05
  grad_clip: 1.0
  ema_decay: 0.0
  ema_start: 0                 # steps before which the EMA is the weights themselves (decay 0)
  val_every: 500
  val_batches: 20
  ckpt_every: 1000
  keep_checkpoints: 3
  log_every: 20
  num_threads: 2
  sources: {semantic: 1.0}  # stage 1: the semantic-annotated corpus
  losses:
    lambda_beat: 5.0
    lambda_cls: 1.0
    lambda_keyword: 1.0     # auxiliary per-token keyword spotting (not in the paper; docs/MODELS.md)
  ablations:
    no_semantic_cls: false
