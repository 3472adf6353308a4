//! `mmae weights compact` and `mmae weights check` as a user runs them.

use std::path::Path;
use std::process::{Command, Output};

use mmae_weights::shipped::{Shipped, paper_recipe_path, workspace_path};
use mmae_weights::{ElementType, Model, ModelKind};

fn mmae(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mmae")).args(args).current_dir(dir).output().expect("mmae runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

#[test]
fn compact_halves_a_model_and_check_confirms_the_agreement() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.mmae");
    let model = Model::random(ModelKind::Smae, false, (64, 8, 32), 3);
    mmae_weights::save_path(&input, &model).unwrap();
    let before = std::fs::metadata(&input).unwrap().len();

    let o = mmae(&["weights", "compact", "in.mmae", "--out", "out.mmae", "--json"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["bytes_before"], before);
    assert_eq!(v["modes"], serde_json::json!(["smae"]));
    assert_eq!(v["windows"], 1200);
    let after = std::fs::metadata(dir.path().join("out.mmae")).unwrap().len();
    assert_eq!(v["bytes_after"], after);
    assert!(after < before, "{after} vs {before}");
    let diff = v["linear_diff_mps"].as_f64().unwrap().max(v["angular_diff_rps"].as_f64().unwrap());
    assert!(diff <= 1e-4, "{v}");
    // What the table says is what the file holds.
    let out = mmae_weights::load_path(dir.path().join("out.mmae")).unwrap();
    for m in v["matrices"].as_array().unwrap() {
        let layer = out.layer(m["layer"].as_str().unwrap()).unwrap();
        let stored = if layer.element_type() == Some(ElementType::F16) { "f16" } else { "f32" };
        assert_eq!(m["stored"], stored, "{m}");
    }

    let o = mmae(&["weights", "check", "in.mmae", "out.mmae"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("agree within 1e-4"), "{}", text(&o));
    // The same two at a tolerance the halves cannot meet.
    let o = mmae(&["weights", "check", "in.mmae", "out.mmae", "--tolerance", "0"], dir.path());
    assert!(!o.status.success() && text(&o).contains("disagree"), "{}", text(&o));
    // The input is never overwritten.
    let o = mmae(&["weights", "compact", "in.mmae", "--out", "in.mmae"], dir.path());
    assert!(!o.status.success() && text(&o).contains("is the input"), "{}", text(&o));
}

#[test]
fn the_shipped_smae_agrees_with_itself_and_not_with_the_paper_recipe() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = workspace_path(Shipped::Smae);
    let paper = paper_recipe_path(Shipped::Smae);
    let (shipped, paper) = (shipped.to_str().unwrap(), paper.to_str().unwrap());
    let o = mmae(&["weights", "check", shipped, shipped, "--json"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["linear_diff_mps"].as_f64(), v["agree"].as_bool()), (Some(0.0), Some(true)), "{v}");
    let o = mmae(&["weights", "check", shipped, paper], dir.path());
    assert!(!o.status.success() && text(&o).contains("disagree"), "{}", text(&o));
    // Models of two kinds are refused with both names.
    let mmae_path = workspace_path(Shipped::Mmae);
    let o = mmae(&["weights", "check", shipped, mmae_path.to_str().unwrap()], dir.path());
    assert!(!o.status.success() && text(&o).contains("only models of one kind"), "{}", text(&o));
}
