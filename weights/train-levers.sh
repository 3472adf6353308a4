#!/usr/bin/env bash
# Trains the lever models that `mmae eval paper --sections levers` compares with the paper's
# recipe, into trained/levers/ (or OUT_DIR):
#   smae-general.mmae   the paper's SMAE fine-tuned on the goal-driven general demonstrator in
#                       the generated worlds (richer demonstrations, same demonstrator kind);
#   smae-dynamics.mmae  the paper's SMAE fine-tuned on the reactive demonstrator driving a robot
#                       with actuator dynamics (P3-DX accelerations, one tick of latency).
#
#   weights/train-levers.sh [DATA_DIR] [OUT_DIR]     (defaults: data, trained/levers)
#
# About 8 min of fine-tuning on two idle cores (2 epochs each); reruns resume from the
# checkpoints.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-data}
out=${2:-trained/levers}
cargo build --release --bin mmae
mmae=target/release/mmae
mkdir -p "$out"

train() { # name, then the --finetune-data arguments
    local name=$1
    shift
    "$mmae" train --init weights/smae.mmae "$@" --out "$out/$name" --seed 1 \
        --config weights/config/finetune-levers.toml
    cp "$out/$name/smae.mmae" "$out/$name.mmae"
}

# shellcheck disable=SC2046 # the recording script prints one argument a word
train smae-general $(weights/record-demonstrations.sh general "$data/general")
# shellcheck disable=SC2046
train smae-dynamics $(weights/record-demonstrations.sh reactive "$data/reactive-dynamics" --dynamics)
