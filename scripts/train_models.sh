#!/usr/bin/env bash
# Reproduce the shipped gesture models on this 2-core CPU budget:
#   tokenizers (when missing) -> corpora (10 h semantic-centric, 3 h beat-centric) -> stage 1 (aligner) -> stage 2 (aligner +
#   generator) -> evaluation models (motion classifier, FGD encoder) -> robogesture eval -> models/
#   with model cards (robogesture ship, which refuses a pair that fails the shipping bars) + reports/eval.*
#
#   ./scripts/train_models.sh            # every step; each one skips what is already done
#   STAGE2_STEPS=6000 ./scripts/train_models.sh
#
# Resumable: training runs continue from their latest checkpoint (--resume), corpora and the
# evaluation models are made only when missing, so re-running after an interruption picks up where
# it stopped. Logs: $RUNS/*.log. Data and runs live outside the repository (not committed):
#   ROBOGESTURE_DATA (default ~/.cache/robogesture): corpus/<name>, cache/
#   RUNS (default $ROBOGESTURE_DATA/train): stage1/, stage2/
#   TOKENIZER_CONFIG (default config/tokenizer.yaml): the tokenizer the models are trained on, e.g.
#   TOKENIZER_CONFIG=config/tokenizer_whisper_rvq.yaml RUNS=~/.cache/robogesture/train_v2 (then set
#   config/tokenizer.yaml's backend to match the shipped models)
#   MODEL_SET (default empty): config/model.yaml values for both stages, space-separated, e.g.
#   MODEL_SET="model.aligner.lookahead_s=0.5" (a 0.5 s lookahead aligner: docs/MODELS.md)
#   STAGE2_SET (default empty): train.* values for stage 2 only, e.g. STAGE2_SET="train.losses.lambda_limit=10"
#   (the joint-limit hinge: docs/MODELS.md)
#   RECIPE (default v1): v3 = the shipped v3g pair (reports/models_notebook.md, last section; its generator the v3f one of reports/models_v3.md): whisper_rvq
#   codes; stage 1 a 0.5 s lookahead aligner with code-span masking (6000 steps, WSD, EMA 0.999 of the
#   weights from step 3000) on the semantic corpus and a second one of other train-split sentences
#   (STAGE1_CORPUS=semantic_b); stage 2 a frozen
#   aligner and the v3 generator (gesture templates, class input with a 50 % ground-truth teacher, the
#   aligner's beat prediction as input, the bounded output coordinate, 3 / 6 Hz smoothing at inference,
#   weight per degree of freedom, history noise 0.1 and 30 % masking, audio dropout 0.1, joint-limit
#   hinge 30, the semantic corpus only; 3000 steps, WSD; at inference the hands follow the running
#   template, config/model.yaml's inference.template_blend). RECIPE's values come first; MODEL_SET /
#   STAGE2_SET / *_STEPS given explicitly override them. The shipped pair: RECIPE=v3 SHIP_FORCE=1.
#   STAGE1_CORPUS (default empty; RECIPE=v3: semantic_b): stage 1 also learns from this corpus ($DATA/corpus/<name>, made
#   when missing: other sentences of the train split, seed 3, the standard corpus' index range, ~9 h),
#   e.g. STAGE1_CORPUS=semantic_b
#   SHIP_FORCE (default 0): 1 = ship even when the pair misses a shipping bar (its cards say which)
#   THREADS (default 2): torch threads per training run (1 beside tests or CI on a 2-core machine)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$PWD
./scripts/setup.sh >/dev/null
# shellcheck source=scripts/env.sh
. scripts/env.sh

DATA=${ROBOGESTURE_DATA:-$HOME/.cache/robogesture}
# shellcheck source=scripts/recipe.sh
. scripts/recipe.sh
RUNS=${RUNS:-$DATA/train}
TOKENIZER_CONFIG=${TOKENIZER_CONFIG:-config/tokenizer.yaml}  # the codes the models learn (config/tokenizer_*.yaml)
STAGE1_STEPS=${STAGE1_STEPS:-3000}
STAGE2_STEPS=${STAGE2_STEPS:-4000}
BATCH=${BATCH:-32}
THREADS=${THREADS:-2}
mkdir -p "$RUNS"

step() { printf '\n== %s (%s)\n' "$1" "$(date '+%H:%M:%S')"; }

corpus() {  # name, then the synth options that make it
    local dir=$DATA/corpus/$1
    if [[ -f $dir/meta.json && -f $dir/index.jsonl ]]; then
        echo "corpus $1: $dir exists (delete it to regenerate)"
    else
        robogesture synth --out "$dir" "${@:2}"
    fi
}

step "tokenizers"
[[ -f models/tokenizer_rvq/config.json ]] || robogesture train-tokenizer --tts 400 --seed 0 --out models/tokenizer_rvq
[[ -f models/tokenizer_whisper_rvq/config.json ]] ||
    robogesture train-tokenizer --backend whisper_rvq --tts 400 --seed 0 --out models/tokenizer_whisper_rvq

step "corpora"
corpus semantic --corpus semantic --hours 10 --seed 1
corpus beat --corpus beat --hours 3 --seed 2
# stage 1's second corpus: other train-split sentences, the standard corpus' index range (~9 h)
[[ -z ${STAGE1_CORPUS:-} ]] || corpus "$STAGE1_CORPUS" --corpus semantic --indices 6351 --splits train --seed 3

common=(--no-progress --resume --tokenizer-config "$TOKENIZER_CONFIG" --set "train.batch_size=$BATCH" --set "train.num_threads=$THREADS"
        --set "data.options.cache_dir=$DATA/cache")
add_sets common model "${MODEL_SET:-}"
stage1_set=()
add_sets stage1_set train "${STAGE1_SET:-}"
[[ -z ${STAGE1_CORPUS:-} ]] || stage1_set+=(--set "train.sources.$STAGE1_CORPUS=1.0")
stage2_set=()
add_sets stage2_set train "${STAGE2_SET:-}"

step "stage 1: the aligner ($STAGE1_STEPS steps)"
robogesture train --stage 1 --out "$RUNS/stage1" "${common[@]}" --set "train.max_steps=$STAGE1_STEPS" \
    --set train.lr=8e-4 --set train.warmup_steps=200 --set train.ckpt_every=250 --set train.val_every=250 \
    "${stage1_set[@]}" 2>&1 | tee -a "$RUNS/stage1.log"

step "stage 2: aligner + generator ($STAGE2_STEPS steps)"
robogesture train --stage 2 --out "$RUNS/stage2" "${common[@]}" --set "train.max_steps=$STAGE2_STEPS" \
    --set "train.init_aligner=$RUNS/stage1/aligner" --set train.warmup_steps=200 \
    --set train.ckpt_every=250 --set train.val_every=500 --set train.ema_decay=0.995 "${stage2_set[@]}" \
    2>&1 | tee -a "$RUNS/stage2.log"

step "evaluation models"
[[ -f models/gesture_classifier/config.json ]] || robogesture eval --train-classifier --out models/gesture_classifier
[[ -f models/fgd_encoder/config.json ]] || robogesture eval --train-fgd-encoder --corpus "$DATA/corpus/semantic" --out models/fgd_encoder

step "evaluation of the stage-2 export"
robogesture eval --corpus "$DATA/corpus/semantic" --models "$RUNS/stage2" --out "$RUNS/eval/eval.json" --no-progress

step "ship to models/"
# refused (and models/, reports/ left as they are) when the pair leaves the joint limits before the
# filter, collides after it or trails the ground truth's beat consistency: see $RUNS/eval/eval.md
# SHIP_FORCE=1 ships a pair that misses a bar anyway (the cards say which): the v3f pair's BC was
# 0.0008 below the ground truth's until its templates took per-gesture handedness and a mid-chunk
# onset (0.0038 above it), and 0.0002 above it with the hands' template blend (reports/models_v3.md
# sections 9-11), so a fresh run may land either side
force=()
[[ ${SHIP_FORCE:-0} == 1 ]] && force=(--force)
robogesture ship --stage1 "$RUNS/stage1" --stage2 "$RUNS/stage2" --eval "$RUNS/eval/eval.json" --out "$ROOT/models" \
    "${force[@]}"
cp "$RUNS"/eval/eval.json "$RUNS"/eval/eval.md "$RUNS"/eval/eval_*.png reports/
echo "done: models/aligner, models/generator (see their MODEL_CARD.md), reports/eval.md"
