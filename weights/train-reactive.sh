#!/usr/bin/env bash
# Reproduces the shipped models in weights/shipped/: demonstrations of the reactive
# demonstrator (every command follows from the scan) in eight generated worlds and the three
# simple corridors (weights/record-demonstrations.sh), then fine-tuning of the paper-recipe
# models in weights/paper-recipe/ on them, and compacts them (f16 matrices where the commands
# agree with f32 within 1e-4) into OUT_DIR/*.mmae, the files to copy to weights/shipped/. The SMAE also sees laser noise in training
# (config/finetune-reactive-smae.toml).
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
# shellcheck source=weights/reactive-config.sh
source weights/reactive-config.sh
mkdir -p "$out"

# shellcheck disable=SC2207 # the recording script prints one argument a word
sets=($(weights/record-demonstrations.sh reactive "$data"))

for model in smae mmae smae-frame-dropout; do
    "$mmae" train --init "weights/paper-recipe/$model.mmae" "${sets[@]}" --out "$out/$model" --seed 1 \
        --config "$(reactive_config "$model")"
done
"$mmae" eval-offline --weights "$out/mmae/mmae.mmae" --weights "$out/smae/smae.mmae" \
    --weights "$out/smae-frame-dropout/smae-frame-dropout.mmae" --data "$data/short.mmds"
for model in smae mmae smae-frame-dropout; do
    "$mmae" weights compact "$out/$model/$model.mmae" --out "$out/$model.mmae"
done
