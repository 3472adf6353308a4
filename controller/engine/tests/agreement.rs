//! The engine agrees with the training crate's forward pass (run as `offline::evaluate` runs
//! each mode) within 1e-5 on 1000 windows of a paper-sized model, in every mode, with both
//! kernels, and computing the confidence does not change the command.

// Index loops read more clearly than zips where several arrays share an index.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{RefOut, Reference, drive, kernels, normalised, paper_model, push, shipped_model};
use mmae_engine::{Confidence, Engine, EngineConfig, Mode};
use mmae_weights::Model;

const WINDOWS: usize = 1000;
const TOLERANCE: f32 = 1e-5;

fn check(mode: Mode, model: &Model, reference: &[RefOut], frames: &[Option<[f32; 181]>]) {
    for kernel in kernels() {
        let config = EngineConfig::new(mode).with_kernel(kernel);
        let mut plain = Engine::from_model(model, config).unwrap();
        let mut measured = Engine::from_model(model, config.with_confidence(Confidence::measure_only())).unwrap();
        let (mut worst_command, mut worst_error) = (0.0f32, 0.0f32);
        for (t, (frame, expected)) in frames.iter().zip(reference).enumerate() {
            push(&mut plain, frame);
            push(&mut measured, frame);
            let a = plain.step();
            let b = measured.step();
            assert_eq!(a.generated_linear_mps, b.generated_linear_mps, "{mode} {kernel:?} window {t}");
            assert_eq!(a.generated_angular_rps, b.generated_angular_rps, "{mode} {kernel:?} window {t}");
            assert_eq!(a.confidence, None);
            let got = normalised(&a, &model.normalisation);
            for i in 0..2 {
                let d = (got[i] - expected.command[i]).abs();
                worst_command = worst_command.max(d);
                assert!(
                    d <= TOLERANCE,
                    "{mode} {kernel:?} window {t} output {i}: {} vs {}",
                    got[i],
                    expected.command[i]
                );
            }
            match (b.confidence, expected.error) {
                (Some(e), Some(r)) => {
                    let d = (e - r).abs() / r.max(1.0);
                    worst_error = worst_error.max(d);
                    assert!(d <= TOLERANCE, "{mode} {kernel:?} window {t} error {e} vs {r}");
                }
                (None, None) => {}
                other => panic!("{mode} {kernel:?} window {t}: confidence {other:?}"),
            }
        }
        eprintln!("{mode} {kernel:?}: worst |command diff| {worst_command:.2e}, worst error diff {worst_error:.2e}");
    }
}

#[test]
fn mmae_zci_and_pgci_agree_with_the_training_forward_pass() {
    let model = paper_model(mmae_weights::ModelKind::Mmae, 11);
    let frames = drive(WINDOWS, 0.1, 3);
    let reference = Reference::new(&model);
    check(Mode::Zci, &model, &reference.run_batch(&frames), &frames);
    check(Mode::Pgci, &model, &reference.run_pgci(&frames), &frames);
}

#[test]
fn smae_agrees_with_the_training_forward_pass() {
    let model = paper_model(mmae_weights::ModelKind::Smae, 12);
    let frames = drive(WINDOWS, 0.1, 4);
    let reference = Reference::new(&model);
    check(Mode::Smae, &model, &reference.run_batch(&frames), &frames);
}

#[test]
fn pgci_differs_from_zci_once_commands_are_fed_back() {
    // Guards against a PGCI that silently ignores its feedback.
    let model = paper_model(mmae_weights::ModelKind::Mmae, 11);
    let frames = drive(20, 0.0, 5);
    let mut zci = Engine::from_model(&model, EngineConfig::new(Mode::Zci)).unwrap();
    let mut pgci = Engine::from_model(&model, EngineConfig::new(Mode::Pgci)).unwrap();
    let mut differs = false;
    for (t, f) in frames.iter().enumerate() {
        push(&mut zci, f);
        push(&mut pgci, f);
        let (a, b) = (zci.step(), pgci.step());
        if t == 0 {
            assert!((a.generated_linear_mps - b.generated_linear_mps).abs() < 1e-6);
        }
        differs |= (a.generated_linear_mps - b.generated_linear_mps).abs() > 1e-5;
    }
    assert!(differs);
}

#[test]
fn the_shipped_models_agree_with_the_training_forward_pass() {
    let frames = drive(300, 0.1, 8);
    for kind in [mmae_weights::ModelKind::Mmae, mmae_weights::ModelKind::Smae] {
        let (path, model) = shipped_model(kind);
        eprintln!("checking {path}");
        let reference = Reference::new(&model);
        match kind {
            mmae_weights::ModelKind::Mmae => {
                check(Mode::Zci, &model, &reference.run_batch(&frames), &frames);
                check(Mode::Pgci, &model, &reference.run_pgci(&frames), &frames);
            }
            mmae_weights::ModelKind::Smae => check(Mode::Smae, &model, &reference.run_batch(&frames), &frames),
        }
    }
}
