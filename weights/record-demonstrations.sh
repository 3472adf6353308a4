#!/usr/bin/env bash
# Records the demonstration set the models in weights/ are trained on: eight generated worlds
# (seeds 21-28, three start poses each, 400 s from each) and the short, long and curved
# corridors, driven by one demonstrator. Prints the --finetune-data arguments for mmae train.
#
#   weights/record-demonstrations.sh DEMONSTRATOR DATA_DIR [MMAE RECORD FLAGS...]
#
# DEMONSTRATOR is reactive or general (general drives the corridors with the short
# demonstrator, as the paper's data set was). Existing recordings are kept, so a rerun only
# fills in what is missing. Takes about a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
demonstrator=$1
data=$2
shift 2
mmae=target/release/mmae
mkdir -p "$data"

record() { # name, demonstrator, then the arguments of mmae record
    local name=$1 who=$2
    shift 2
    [ -f "$data/$name.mmds" ] || "$mmae" record --demonstrator "$who" --out "$data/$name.mmds" "$@" >&2
    printf -- '--finetune-data %s ' "$data/$name.mmds"
}

corridor=$demonstrator
[ "$demonstrator" = general ] && corridor=short
for seed in 21 22 23 24 25 26 27 28; do
    world="$data/worlds/g$seed"
    [ -f "$world/world.yaml" ] || "$mmae" worlds generate --seed "$seed" --out "$world" >&2
    k=0
    while IFS= read -r pose; do
        k=$((k + 1))
        record "g$seed-$k" "$demonstrator" --world "$world/world.yaml" --duration 400 \
            --seed $((seed * 10 + k)) --start="$pose" "$@"
    done < <(grep -v '^#' "$world/world.poses" | head -3)
done
record short "$corridor" --world short --duration 1200 --seed 1 "$@"
[ "$corridor" = short ] || record long "$corridor" --world long --duration 1200 --seed 1 "$@"
[ "$corridor" = short ] || record curved "$corridor" --world curved --duration 600 --seed 3 "$@"
echo
