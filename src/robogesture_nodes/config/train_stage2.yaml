# Stage 2: joint generative training with Anti-Inertia CFG masking.
#   robogesture train --stage 2 [--resume] [--set train.ablations.no_film=true ...]
stage: 2
model_config: model.yaml
out_dir: out/train/stage2

data:
  kind: loader
  loader: robogesture.data.training:gesture_data
  options:                  # see src/robogesture_nodes/robogesture/data/training_options.py
    # corpus folder per source; null = $ROBOGESTURE_DATA/corpus/<source> (ROBOGESTURE_DATA defaults
    # to ~/.cache/robogesture); relative paths are taken from the repository root
    corpora: {semantic: null, beat: null}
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
  max_steps: 40000
  batch_size: 64
  lr: 3.0e-4
  init_aligner: out/train/stage1/aligner   # the stage-1 result (relative to the repository root)
  freeze_aligner: false
  aligner_lr_scale: 0.1                    # aligner LR = 0.1 x lr
  weight_decay: 0.01
  warmup_steps: 1000
  min_lr_ratio: 0.05
  grad_clip: 1.0
  ema_decay: 0.999
  ema_start: 0
  p_history_drop: 0.15                     # Anti-Inertia masking
  p_audio_drop: 0.0                        # > 0 enables guidance: history_audio
  val_every: 1000
  val_batches: 20
  ckpt_every: 1000
  keep_checkpoints: 3
  log_every: 20
  num_threads: 2
  # semantic-centric corpus + beat-centric corpus upsampled 3x (weights per source, per batch drawn)
  sources: {semantic: 1.0, beat: 3.0}
  losses:
    lambda_kin: 1.0
    lambda_sem: 0.5
    stage2_lambda_beat: 0.0
    lambda_keyword: 0.5                    # auxiliary per-token keyword spotting (docs/MODELS.md)
    hand_weight: 4.0                       # W_s on the 24 hand joints
    semantic_frame_weight: 5.0             # W_t inside semantic intervals (paper: 5 or 10)
    kin_tau_min: 0.0                       # 0.3: kinetic loss only at low-to-moderate noise
    lambda_limit: 0.0                      # hinge on M1_hat beyond the joint limits (not in the paper)
    limit_tau_min: 0.5                     # ... only where tau >= this
    tau_sampling: uniform
  ablations:
    only_dit: false
    no_film: false
    no_semantic_cls: false
    no_history_mask: false
    reversed_history_injection: false
    no_kinetic_loss: false
