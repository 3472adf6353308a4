#!/usr/bin/env bash
# The whole shipped training pipeline from nothing, each stage timed: the paper's recipe
# (record the endless and short corridors, pretrain the three RBMs, fine-tune the three
# autoencoders), then the reactive fine-tuning of weights/train-reactive.sh from those fresh
# models instead of the committed paper-recipe ones, then the f16 compaction.
#
#   weights/train-from-scratch.sh [DATA_DIR] [OUT_DIR]    (defaults: data/scratch, trained/scratch)
#
# OUT_DIR/paper/*.mmae are the paper-recipe models, OUT_DIR/*.mmae the ones to compare with
# weights/shipped/. Every stage prints "stage NAME: S s" and the last line the total. Re-running
# resumes from the checkpoints in OUT_DIR (the times then count only what was left).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-data/scratch}
out=${2:-trained/scratch}
cargo build --release --bin mmae
mmae=target/release/mmae
# shellcheck source=weights/reactive-config.sh
source weights/reactive-config.sh
mkdir -p "$data" "$out"

started=$(date +%s.%N)
mark=$started
stage() { # name: prints the seconds since the previous stage
    local now
    now=$(date +%s.%N)
    awk -v name="$1" -v a="$mark" -v b="$now" 'BEGIN { printf "stage %s: %.0f s\n", name, b - a }'
    mark=$now
}

[ -f "$data/endless.mmds" ] || "$mmae" record --world endless --duration 3600 --seed 1 --out "$data/endless.mmds"
[ -f "$data/short.mmds" ] || "$mmae" record --world short --duration 3600 --seed 7 --out "$data/short.mmds"
stage "record the paper's corridors"
"$mmae" train --stage pretrain --pretrain-data "$data/endless.mmds" --out "$out/paper" --seed 1
stage pretrain
"$mmae" train --stage finetune --finetune-data "$data/short.mmds" --out "$out/paper" --seed 1 \
    --config weights/config/finetune.toml --models smae,smae-frame-dropout,mmae
stage "fine-tune the paper's recipe"

# shellcheck disable=SC2207 # the recording script prints one argument a word
sets=($(weights/record-demonstrations.sh reactive "$data/reactive"))
stage "record the reactive demonstrations"
for model in smae mmae smae-frame-dropout; do
    "$mmae" train --init "$out/paper/$model.mmae" "${sets[@]}" --out "$out/$model" --seed 1 \
        --config "$(reactive_config "$model")"
    stage "fine-tune $model on the reactive demonstrations"
done
for model in smae mmae smae-frame-dropout; do
    "$mmae" weights compact "$out/$model/$model.mmae" --out "$out/$model.mmae"
done
stage compact
awk -v a="$started" -v b="$(date +%s.%N)" 'BEGIN { printf "total: %.0f s (%.1f min)\n", b - a, (b - a) / 60 }'
