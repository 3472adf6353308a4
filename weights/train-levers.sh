#!/usr/bin/env bash
# Trains the lever models that `mmae eval paper --sections levers` compares with the paper's
# recipe, into trained/levers/ (or OUT_DIR):
#   smae-general.mmae   the paper's SMAE fine-tuned on the goal-driven general demonstrator in
#                       the generated worlds (richer demonstrations, same demonstrator kind);
#   smae-reactive.mmae  the paper's SMAE fine-tuned on the reactive demonstrator as the shipped
#                       SMAE is, but without laser noise in training (6 epochs);
#   smae-dynamics.mmae  the paper's SMAE fine-tuned on the reactive demonstrator driving a robot
#                       with actuator dynamics (P3-DX accelerations, one tick of latency).
#
#   weights/train-levers.sh [DATA_DIR] [OUT_DIR]     (defaults: data, trained/levers)
#
# About 18 min of fine-tuning on two idle cores (2, 6 and 2 epochs); reruns resume from the
# checkpoints.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${1:-data}
out=${2:-trained/levers}
cargo build --release --bin mmae
mmae=target/release/mmae
mkdir -p "$out"

train() { # name, config, then the --finetune-data arguments
    local name=$1 config=$2
    shift 2
    "$mmae" train --init weights/paper-recipe/smae.mmae "$@" --out "$out/$name" --seed 1 --config "$config"
    cp "$out/$name/smae.mmae" "$out/$name.mmae"
}

levers=weights/config/finetune-levers.toml
# shellcheck disable=SC2046 # the recording script prints one argument a word
train smae-general $levers $(weights/record-demonstrations.sh general "$data/general")
# shellcheck disable=SC2046
train smae-reactive weights/config/finetune-reactive.toml $(weights/record-demonstrations.sh reactive "$data/reactive")
# shellcheck disable=SC2046
train smae-dynamics $levers $(weights/record-demonstrations.sh reactive "$data/reactive-dynamics" --dynamics)
