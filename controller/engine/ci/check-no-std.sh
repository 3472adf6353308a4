#!/bin/sh
# Proves that mmae-engine builds without std: its dependency tree without default features
# enables no std feature, it builds that way on the host, and on a bare-metal target (which
# has no std at all) when that target is installed.
#
#   controller/engine/ci/check-no-std.sh            (from anywhere in the workspace)
set -eu
cd "$(dirname "$0")/.."

# One line per package with its enabled features in brackets, e.g. `serde v1.0.230 [alloc,derive]`.
if cargo tree -p mmae-engine -e normal,build --no-default-features -f '{p} [{f}]' | grep -E '\[[^]]*std'; then
    echo "error: a dependency of mmae-engine enables std without default features" >&2
    exit 1
fi
cargo build -p mmae-engine --no-default-features

target=thumbv7em-none-eabihf
if rustup target list --installed 2>/dev/null | grep -qx "$target"; then
    cargo build -p mmae-engine --no-default-features --target "$target"
    echo "ok: mmae-engine builds for $target (no std)"
else
    echo "note: $target is not installed (rustup target add $target); built for the host only"
fi
echo "ok: mmae-engine's dependency tree without default features has no std feature"
