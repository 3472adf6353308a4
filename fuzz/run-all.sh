#!/usr/bin/env bash
# Runs every fuzz target for N inputs (default 10,000,000), one after another under nice, each
# from a fresh seed corpus, and prints one README table row per target:
#   | target | what it feeds | inputs | time | corpus | crashes |
#
# usage: fuzz/run-all.sh [N] [TARGET...]      (all targets when none are named)
#   KEEP_CORPUS=1   start from the corpus left by an earlier run instead of the seeds alone
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`). Logs: fuzz/logs/.
# The exit status is 1 when a target crashed (its input is in fuzz/artifacts/TARGET/).
set -euo pipefail
cd "$(dirname "$0")"

runs="${1:-10000000}"
shift || true
# Quickest first, so that a cut-short session still records most targets.
all=(poses_parse weights_load dataset_read arcos_parse lms200_parse ariamap_load mapserver_load)
targets=("${@:-${all[@]}}")

# What each target feeds, for the table.
feeds() {
    case "$1" in
        lms200_parse) echo 'LMS200 stream parsers, scan and reply decoders' ;;
        arcos_parse) echo 'ARCOS packet parser, command, SIP and CONFIGpac decoders' ;;
        weights_load) echo '`.mmae` loader, raw and with length and CRC fitted' ;;
        dataset_read) echo '`.mmds` reader, raw and with every CRC fitted' ;;
        mapserver_load) echo 'map_server YAML and its PNG/PGM image' ;;
        ariamap_load) echo 'ARIA `.map` parser, rasteriser, start poses' ;;
        poses_parse) echo '`.poses` reader and writer' ;;
        *) echo "unknown target $1" >&2; exit 2 ;;
    esac
}

# The longest input of each target: room for a few records beyond the seeds (an ARCOS packet is
# at most 207 bytes, a data set frame 750) or a scan telegram and more (372 bytes; the LMS200
# parsers take the input in pieces of 1 to 7 bytes, and longer inputs cost more than linearly).
# A map's YAML and PNG take 250 bytes; 1 KB of PNG already inflates to a megapixel.
max_len() {
    case "$1" in
        arcos_parse | lms200_parse) echo 512 ;;
        poses_parse | mapserver_load) echo 1024 ;;
        *) echo 2048 ;;
    esac
}

# Inputs libFuzzer saved as crashing, running out of memory or time, or leaking.
artifacts() {
    [ -d "artifacts/$1" ] || { echo 0; return; }
    find "artifacts/$1" -type f \( -name 'crash-*' -o -name 'oom-*' -o -name 'timeout-*' -o -name 'leak-*' \) \
        2>/dev/null | wc -l
}

# 10000000 -> 10,000,000
thousands() {
    echo "$1" | sed ':a;s/\B[0-9]\{3\}\>/,&/;ta'
}

if ! command -v cargo-fuzz >/dev/null; then
    echo "error: cargo-fuzz is not installed (cargo install cargo-fuzz)" >&2
    exit 2
fi
mkdir -p logs
for t in "${targets[@]}"; do feeds "$t" >/dev/null; done
if [ "${KEEP_CORPUS:-0}" != 1 ]; then
    for t in "${targets[@]}"; do rm -rf "corpus/$t"; done
fi
nice -n 19 cargo +nightly run --quiet --release --example seed_corpora -- corpus >&2

crashed=0
echo '| target | what it feeds | inputs | time | corpus | crashes |'
echo '|---|---|---:|---:|---:|---:|'
for t in "${targets[@]}"; do
    # -a: debug assertions and overflow checks, so the targets' consistency checks are active.
    nice -n 19 cargo +nightly fuzz build -a "$t" >&2
    before=$(artifacts "$t")
    start=$(date +%s.%N)
    status=0
    nice -n 19 cargo +nightly fuzz run -a "$t" -- \
        -runs="$runs" -max_len="$(max_len "$t")" -print_final_stats=1 >"logs/$t.log" 2>&1 || status=$?
    end=$(date +%s.%N)
    inputs=$(sed -n 's/^stat::number_of_executed_units: *//p' "logs/$t.log" | tail -n 1)
    units=$(find "corpus/$t" -type f | wc -l)
    bytes=$(find "corpus/$t" -type f -printf '%s\n' | awk '{ s += $1 } END { print s + 0 }')
    found=$(($(artifacts "$t") - before))
    if [ "$status" -ne 0 ] && [ "$found" -eq 0 ]; then found=1; fi
    [ "$found" -eq 0 ] || crashed=1
    # libFuzzer's own time, without a rebuild that `cargo fuzz run` may do first; else the wall.
    seconds=$(sed -n 's/^Done [0-9]* runs in \([0-9]*\) second.*/\1/p' "logs/$t.log" | tail -n 1)
    seconds=${seconds:-$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.0f", b - a }')}
    printf '| `%s` | %s | %s | %d min %02d s | %s files, %s bytes | %s |\n' \
        "$t" "$(feeds "$t")" "$(thousands "${inputs:-0}")" $((seconds / 60)) $((seconds % 60)) \
        "$units" "$(thousands "$bytes")" "$found"
done
exit "$crashed"
