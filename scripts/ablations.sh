#!/usr/bin/env bash
# Ablations and baselines of issue #8, trained with the full model's stage-2 budget and scored by the
# same harness; the comparison table goes to reports/ablations.md (+ reports/ablations.json), the
# per-run reports to reports/ablations/<name>.json (RECIPE=v3: reports/ablations_v3.md and
# reports/ablations_v3/; ABLATIONS_OUT, ABLATIONS_TABLE override them).
#
#   ./scripts/ablations.sh                      # every step; each one skips what is already done
#   TRAIN=0 ./scripts/ablations.sh              # no training: score and compare what exists
#   ABLATIONS="only_dit no_film" ./scripts/ablations.sh
#   EVAL_ARGS="--max-utterances 100" ./scripts/ablations.sh   # the same extra options for every eval
#   THREADS=1 ABLATIONS=no_film ./scripts/ablations.sh &      # two runs side by side on 2 cores
#   RECIPE=v3 ./scripts/ablations.sh            # the v3 recipe's stage 2 (scripts/recipe.sh)
#
# RECIPE (default v1): v1 = the study of the v1 stack (rvq_mel codes, no semantic bag, 4000 steps;
# reports/v1/ablations.md); v3 = train_models.sh's RECIPE=v3 stage-2 settings (its MODEL_SET,
# STAGE2_SET, STAGE2_STEPS and tokenizer) on $RUNS/stage1's aligner (RUNS default $DATA/train_v3).
# Needs what scripts/train_models.sh makes: $RUNS/stage1 (the aligner every stage-2 run starts from),
# $RUNS/stage2 (the full model), models/fgd_encoder and models/gesture_classifier. Every ablation
# runs `robogesture train --stage 2` with exactly the settings of the full model's stage-2 run in
# train_models.sh (same STAGE2_STEPS / BATCH defaults) plus --set train.ablations.<name>=true.
# Resumable: training continues from its latest checkpoint (--resume) and is skipped once the run
# has exported generator/ with train_log.json status "done"; an evaluation is skipped when its JSON
# is newer than the run's export. Runs: $RUNS/ablation_<name>; logs: $RUNS/ablation_<name>.log.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# shellcheck source=scripts/env.sh
. scripts/env.sh

DATA=${ROBOGESTURE_DATA:-$HOME/.cache/robogesture}
# shellcheck source=scripts/recipe.sh
. scripts/recipe.sh
RUNS=${RUNS:-$DATA/train}
STAGE2_STEPS=${STAGE2_STEPS:-4000}
BATCH=${BATCH:-32}
TRAIN=${TRAIN:-1}
THREADS=${THREADS:-2}  # torch threads per training run (two runs side by side: THREADS=1 each)
ABLATIONS=${ABLATIONS:-only_dit no_history_mask no_film reversed_history_injection no_kinetic_loss}
read -r -a EXTRA <<< "${EVAL_ARGS:-}"
CORPUS=$DATA/corpus/semantic
suffix=$([[ $RECIPE == v1 ]] || echo "_$RECIPE")
OUT=${ABLATIONS_OUT:-reports/ablations$suffix}  # the per-run reports
TABLE=${ABLATIONS_TABLE:-reports/ablations$suffix.md}
mkdir -p "$OUT"

step() { printf '\n== %s (%s)\n' "$1" "$(date '+%H:%M:%S')"; }

[[ -f $CORPUS/meta.json ]] || { echo "no corpus at $CORPUS: run scripts/train_models.sh first" >&2; exit 1; }
[[ -f models/fgd_encoder/config.json ]] || echo "warning: no models/fgd_encoder: FGD figures will be n/a" >&2

# the full model's stage-2 settings (scripts/train_models.sh: `common` + the stage-2 --set options);
# RECIPE=v1's full model is the v1 stack: trained on rvq_mel codes (config/tokenizer_rvq_mel.yaml),
# its aligner without the semantic bag (config/model.yaml has semantic_bag: 3 since)
common=(--no-progress --resume --set "train.batch_size=$BATCH" --set "train.num_threads=$THREADS"
        --set "data.options.cache_dir=$DATA/cache")
if [[ $RECIPE == v1 ]]; then
    common+=(--tokenizer-config config/tokenizer_rvq_mel.yaml --set model.aligner.semantic_bag=0)
else
    common+=(--tokenizer-config "$TOKENIZER_CONFIG" --set "data.options.corpora.semantic=$CORPUS")
    add_sets common model "$MODEL_SET"
fi
stage2=(--set "train.max_steps=$STAGE2_STEPS" --set "train.init_aligner=$RUNS/stage1/aligner"
        --set train.warmup_steps=200 --set train.ckpt_every=250 --set train.val_every=500
        --set train.ema_decay=0.995)
[[ $RECIPE == v1 ]] || add_sets stage2 train "$STAGE2_SET"

trained() {  # run dir: exported generator and a finished log
    [[ -f $1/generator/config.json && -f $1/train_log.json ]] &&
        python -c 'import json, sys; sys.exit(json.load(open(sys.argv[1])).get("status") != "done")' "$1/train_log.json"
}

fresh() {  # report json, export it depends on: the report exists and is newer
    [[ -f $1 && $1 -nt $2 ]]
}

score() {  # name, then the eval options
    local name=$1
    shift
    robogesture eval --corpus "$CORPUS" --out "$OUT/$name.json" --no-plots --no-progress "$@" "${EXTRA[@]}"
}

trained "$RUNS/stage2" || { echo "no finished full model in $RUNS/stage2: run scripts/train_models.sh first" >&2; exit 1; }
full_export=$RUNS/stage2/generator/config.json

for name in $ABLATIONS; do
    run=$RUNS/ablation_$name
    step "ablation $name"
    if trained "$run"; then
        echo "trained: $run"
    elif [[ $TRAIN == 1 ]]; then
        [[ -f $RUNS/stage1/aligner/config.json ]] || { echo "no stage-1 aligner in $RUNS/stage1" >&2; exit 1; }
        robogesture train --stage 2 --out "$run" "${common[@]}" "${stage2[@]}" --set "train.ablations.$name=true" \
            2>&1 | tee -a "$run.log"
    else
        echo "not trained (TRAIN=0): skipped"
        continue
    fi
    if fresh "$OUT/$name.json" "$run/generator/config.json"; then
        echo "scored: $OUT/$name.json"
    else
        score "$name" --models "$run"
    fi
done

step "full model"
if fresh "$OUT/full.json" "$full_export"; then
    echo "scored: $OUT/full.json"
elif [[ ${#EXTRA[@]} -eq 0 ]] && fresh reports/eval.json "$full_export"; then
    cp reports/eval.json "$OUT/full.json"  # the same command train_models.sh scores the full model with
    echo "copied reports/eval.json -> $OUT/full.json"
else
    score full --models "$RUNS/stage2"
fi

step "full model without the safety filter"
fresh "$OUT/full_no_filter.json" "$full_export" && echo "scored: $OUT/full_no_filter.json" ||
    score full_no_filter --models "$RUNS/stage2" --no-filter

step "retrieval baseline"
fresh "$OUT/retrieval.json" "$CORPUS/meta.json" && echo "scored: $OUT/retrieval.json" ||
    score retrieval --baseline retrieval

step "comparison"
reports=()
for name in full full_no_filter $ABLATIONS retrieval; do
    [[ -f $OUT/$name.json ]] && reports+=("$OUT/$name.json")
done
robogesture eval --compare "${reports[@]}" --out "$TABLE"
echo "done: $TABLE"
