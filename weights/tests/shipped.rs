//! The default-weights resolver: its search order and its error.
#![cfg(feature = "std")]

use std::path::{Path, PathBuf};

use mmae_weights::ModelKind;
use mmae_weights::shipped::{self, INSTALL_DIR, NotFound, Shipped, find_in, search_dirs};

#[test]
fn search_order_is_working_directory_then_workspace_then_install() {
    let dirs = search_dirs();
    assert_eq!(
        dirs,
        [
            PathBuf::from("weights/shipped"),
            Path::new(env!("CARGO_MANIFEST_DIR")).join("shipped"),
            PathBuf::from("/usr/local/share/mmae/weights"),
        ]
    );
    assert_eq!(dirs[2], Path::new(INSTALL_DIR));
}

#[test]
fn the_first_folder_holding_the_file_wins() {
    let root = tempfile::tempdir().unwrap();
    let dirs: Vec<PathBuf> = ["first", "second", "third"].iter().map(|d| root.path().join(d)).collect();
    for d in &dirs {
        std::fs::create_dir(d).unwrap();
    }
    // Only in the last: found there.
    std::fs::write(dirs[2].join("smae.mmae"), b"x").unwrap();
    assert_eq!(find_in(Shipped::Smae, &dirs).unwrap(), dirs[2].join("smae.mmae"));
    // Also in the second: the second wins.
    std::fs::write(dirs[1].join("smae.mmae"), b"x").unwrap();
    assert_eq!(find_in(Shipped::Smae, &dirs).unwrap(), dirs[1].join("smae.mmae"));
    // A folder of that name is not a model.
    std::fs::create_dir(dirs[0].join("smae.mmae")).unwrap();
    assert_eq!(find_in(Shipped::Smae, &dirs).unwrap(), dirs[1].join("smae.mmae"));
    // Another model is looked up by its own name.
    std::fs::write(dirs[2].join("mmae.mmae"), b"x").unwrap();
    assert_eq!(find_in(Shipped::Mmae, &dirs).unwrap(), dirs[2].join("mmae.mmae"));
}

#[test]
fn the_error_lists_every_place_looked_in_order() {
    let root = tempfile::tempdir().unwrap();
    let dirs = [root.path().join("a"), root.path().join("b")];
    let err = find_in(Shipped::SmaeFrameDropout, &dirs).unwrap_err();
    assert_eq!(
        err,
        NotFound {
            file: "smae-frame-dropout.mmae",
            looked: vec![dirs[0].join("smae-frame-dropout.mmae"), dirs[1].join("smae-frame-dropout.mmae")],
        }
    );
    let text = err.to_string();
    let a = text.find(&dirs[0].join("smae-frame-dropout.mmae").display().to_string()).expect(&text);
    let b = text.find(&dirs[1].join("smae-frame-dropout.mmae").display().to_string()).expect(&text);
    assert!(a < b, "{text}");
    assert!(text.starts_with("the shipped model smae-frame-dropout.mmae is not in any of "), "{text}");
    assert!(text.contains("--weights FILE") && text.contains("/usr/local/share/mmae/weights/"), "{text}");
}

#[test]
fn names_and_kinds() {
    assert_eq!(Shipped::of_kind(ModelKind::Mmae), Shipped::Mmae);
    assert_eq!(Shipped::of_kind(ModelKind::Smae), Shipped::Smae);
    let names: Vec<_> = Shipped::ALL.iter().map(|s| s.file_name()).collect();
    assert_eq!(names, ["mmae.mmae", "smae.mmae", "smae-frame-dropout.mmae"]);
    assert_eq!(Shipped::SmaeFrameDropout.kind(), (ModelKind::Smae, true));
    // In a checkout the workspace's copy is found from any working directory.
    for s in Shipped::ALL {
        assert_eq!(
            shipped::workspace_path(s),
            Path::new(env!("CARGO_MANIFEST_DIR")).join("shipped").join(s.file_name())
        );
    }
}
