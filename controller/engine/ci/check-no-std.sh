#!/bin/sh
# Proves that mmae-engine builds without std: its dependency tree without default features
# enables no std feature, it builds that way on the host, and then either
#
# - on a bare-metal target, which has no std at all, when that target is installed
#   (`rustup target add thumbv7em-none-eabihf`; .ci/run tries to add it), or
# - offline, when the target is not installed and cannot be downloaded: a `#![no_std]` probe
#   crate with its own `#[panic_handler]` is built for the host against the engine without
#   default features. If the engine or any of its dependencies linked std, std's panic handler
#   would clash with the probe's (error E0152, duplicate lang item `panic_impl`), so the probe
#   builds only if nothing in the engine's tree links std.
#
#   controller/engine/ci/check-no-std.sh            (from anywhere in the workspace)
#   NO_STD_TARGET=none controller/engine/ci/check-no-std.sh   (the offline check only)
set -eu
cd "$(dirname "$0")/../../.."
root=$(pwd)

# One line per package with its enabled features in brackets, e.g. `serde v1.0.230 [alloc,derive]`.
if cargo tree -p mmae-engine -e normal,build --no-default-features -f '{p} [{f}]' | grep -E '\[[^]]*std'; then
    echo "error: a dependency of mmae-engine enables std without default features" >&2
    exit 1
fi
echo "ok: mmae-engine's dependency tree without default features has no std feature"
cargo build -p mmae-engine --no-default-features

target=${NO_STD_TARGET:-thumbv7em-none-eabihf}
if rustup target list --installed 2>/dev/null | grep -qx "$target"; then
    cargo build -p mmae-engine --no-default-features --target "$target"
    echo "ok: mmae-engine builds for $target (no std)"
else
    echo "note: $target is not installed (rustup target add $target); checking offline on the host instead"
    probe="$root/target/no-std-probe"
    mkdir -p "$probe/src"
    cat >"$probe/Cargo.toml" <<TOML
[package]
name = "mmae-engine-no-std-probe"
version = "0.0.0"
edition = "2024"
publish = false

[dependencies]
mmae-engine = { path = "$root/controller/engine", default-features = false }

# Not a member of the mmae workspace.
[workspace]
TOML
    cat >"$probe/src/lib.rs" <<'RUST'
//! Builds only if nothing below links std: std brings its own panic handler.
#![no_std]
pub use mmae_engine;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
RUST
    # The workspace's versions of every dependency (cargo drops the entries the probe does not use).
    cp "$root/Cargo.lock" "$probe/Cargo.lock"
    cargo build --manifest-path "$probe/Cargo.toml" --target-dir "$probe/target"
    echo "ok: a no_std crate with its own panic handler links mmae-engine without default features (std is not linked)"
fi
