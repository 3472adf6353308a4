#!/usr/bin/env bash
# Reproduces the shipped models in weights/reactive/: demonstrations of the reactive
# demonstrator (every command follows from the scan) in eight generated worlds and the three
# simple corridors, then fine-tuning of the paper-recipe models in weights/ on them.
#
#   weights/train-reactive.sh [DATA_DIR] [OUT_DIR]     (defaults: data/reactive, trained/reactive)
#
# Recording takes about a minute; fine-tuning about 25 min on two idle cores. Re-running
# resumes from the checkpoints in OUT_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-data/reactive}
out=${2:-trained/reactive}
cargo build --release --bin mmae
mmae=target/release/mmae
mkdir -p "$data" "$out"

sets=()
record() { # name, then the arguments of mmae record
    local name=$1; shift
    [ -f "$data/$name.mmds" ] || "$mmae" record --demonstrator reactive --out "$data/$name.mmds" "$@"
    sets+=(--finetune-data "$data/$name.mmds")
}

for seed in 21 22 23 24 25 26 27 28; do
    world="$data/worlds/g$seed"
    [ -f "$world/world.yaml" ] || "$mmae" worlds generate --seed "$seed" --out "$world"
    k=0
    while IFS= read -r pose; do
        k=$((k + 1))
        record "g$seed-$k" --world "$world/world.yaml" --duration 400 --seed $((seed * 10 + k)) --start="$pose"
    done < <(grep -v '^#' "$world/world.poses" | head -3)
done
record short --world short --duration 1200 --seed 1
record long --world long --duration 1200 --seed 1
record curved --world curved --duration 600 --seed 3

for model in smae mmae smae-frame-dropout; do
    "$mmae" train --init "weights/$model.mmae" "${sets[@]}" --out "$out/$model" --seed 1 \
        --config weights/config/finetune-reactive.toml
done
"$mmae" eval-offline --weights "$out/mmae/mmae.mmae" --weights "$out/smae/smae.mmae" \
    --weights "$out/smae-frame-dropout/smae-frame-dropout.mmae" --data "$data/short.mmds"
