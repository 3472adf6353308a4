//! The robot daemons link neither the simulator nor its file readers: the normal dependency
//! tree of this crate (what `mmae-laser-driver` and `mmae-motor-bridge` are built from) has no
//! `mmae-sim`, image decoding, YAML or numpy reader. Asked of cargo itself, so a dependency
//! added anywhere below shows up here.

use std::process::Command;

/// Packages the daemons must not link, and why each would come in.
const FORBIDDEN: &[(&str, &str)] = &[
    ("mmae-sim", "the simulator"),
    ("mmae-emulator", "the device emulators"),
    ("image", "image decoding (map_server maps)"),
    ("png", "image decoding (map_server maps)"),
    ("serde_yaml", "YAML (map_server and world files)"),
    ("serde_norway", "YAML (map_server and world files)"),
    ("npyz", "numpy files"),
];

/// The names of the packages in this crate's normal dependency tree, itself included.
fn normal_dependencies() -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
    let out = Command::new(&cargo)
        .args(["tree", "--offline", "-e", "normal", "--prefix", "none", "--format", "{p}", "--manifest-path", manifest])
        .args(["-p", env!("CARGO_PKG_NAME")])
        .output()
        .unwrap_or_else(|e| panic!("running {cargo} tree: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{cargo} tree failed: {stderr}");
    let text = String::from_utf8(out.stdout).expect("cargo tree prints UTF-8");
    // Lines are "name vX.Y.Z (path)" or "name vX.Y.Z (*)" for one seen before.
    text.lines().filter_map(|l| l.split_whitespace().next()).map(str::to_string).collect()
}

#[test]
fn the_daemons_do_not_link_the_simulator() {
    let names = normal_dependencies();
    assert!(names.iter().any(|n| n == "mmae-driver-bridge"), "cargo tree did not list the crate itself: {names:?}");
    assert!(names.iter().any(|n| n == "mmae-dataset"), "the replay's data set reader is missing: {names:?}");
    assert!(names.iter().any(|n| n == "iceoryx2"), "the tree looks incomplete: {names:?}");
    for (name, what) in FORBIDDEN {
        assert!(!names.iter().any(|n| n == name), "mmae-driver-bridge links {name} ({what}); the daemons must not");
    }
}
