# The training recipes, sourced by scripts/train_models.sh and scripts/ablations.sh (after DATA is set).
# RECIPE (default v1): v1 leaves everything to the caller's defaults; v3 sets, unless given already,
# TOKENIZER_CONFIG, MODEL_SET, STAGE1_STEPS, STAGE2_STEPS, STAGE1_SET, STAGE2_SET, STAGE1_CORPUS and RUNS
# ($DATA/train_v3). See train_models.sh for what the v3 recipe is.
RECIPE=${RECIPE:-v1}
case $RECIPE in
  v1) ;;
  v3)
    TOKENIZER_CONFIG=${TOKENIZER_CONFIG:-config/tokenizer_whisper_rvq.yaml}
    MODEL_SET=${MODEL_SET:-"model.aligner.lookahead_s=0.5 model.generator.class_input=true
      model.generator.template_input=true model.generator.beat_input=true model.generator.limit_margin=0.03
      model.inference.smooth_hz=3.0 model.inference.smooth_hz_hands=6.0"}
    STAGE1_STEPS=${STAGE1_STEPS:-6000}
    STAGE2_STEPS=${STAGE2_STEPS:-3000}
    STAGE1_SET=${STAGE1_SET:-"train.schedule=wsd train.best_metric=ce train.val_batches=58 train.code_mask_p=0.15
      train.code_mask_span=5 train.ema_decay=0.999 train.ema_start=3000"}
    STAGE1_CORPUS=${STAGE1_CORPUS-semantic_b}
    STAGE2_SET=${STAGE2_SET:-"train.schedule=wsd train.freeze_aligner=true train.p_class_teacher=0.5
      train.losses.hand_weight=1.0 train.losses.coupled_weight=0 train.history_noise=0.1 train.p_history_drop=0.3
      train.p_audio_drop=0.1 train.losses.lambda_limit=30 train.p_template_drop=0.1 train.sources.semantic=1.0
      train.sources.beat=0 train.ema_decay=0.995"}
    RUNS=${RUNS:-$DATA/train_v3}
    ;;
  *) echo "RECIPE: v1 or v3, got '$RECIPE'" >&2; exit 2 ;;
esac

# add_sets ARRAY PREFIX VALUES: append `--set KV` to ARRAY for each PREFIX.<key>=<value> item of the
# space-separated VALUES (MODEL_SET, STAGE1_SET, STAGE2_SET); anything else is an error
add_sets() {
    local -n _sets=$1
    local kv
    for kv in $3; do
        [[ $kv == "$2".*=* ]] || { echo "expected $2.<key>=<value> items, got '$kv'" >&2; exit 2; }
        _sets+=(--set "$kv")
    done
}
