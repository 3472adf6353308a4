//! Half-precision weights: the de-normalised commands stay within 1e-3 of the f32 engine's on
//! 1000 windows of a paper-sized model in every mode and of the shipped trained models
//! (`weights/shipped/`), and the two kernels agree on f16.

mod common;

use common::{drive, kernels, models, push};
use mmae_engine::{Confidence, Engine, EngineConfig, KernelChoice, Mode, Precision};

#[test]
fn f16_commands_stay_within_1e_3_of_f32() {
    let frames = drive(1000, 0.1, 6);
    for (mode, (source, model)) in Mode::ALL.into_iter().flat_map(|mode| {
        models(mode.model_kind(), if mode == Mode::Smae { 32 } else { 31 }).into_iter().map(move |m| (mode, m))
    }) {
        let model = &model;
        let config = EngineConfig::new(mode).with_confidence(Confidence::measure_only());
        let mut full = Engine::from_model(model, config).unwrap();
        let mut halves: Vec<(KernelChoice, Engine)> = kernels()
            .into_iter()
            .map(|k| (k, Engine::from_model(model, config.with_precision(Precision::F16).with_kernel(k)).unwrap()))
            .collect();
        let (mut worst, mut worst_kernels, mut worst_error) = (0.0f32, 0.0f32, 0.0f32);
        for (t, f) in frames.iter().enumerate() {
            push(&mut full, f);
            let a = full.step();
            let mut first: Option<mmae_engine::Output> = None;
            for (k, e) in &mut halves {
                push(e, f);
                let b = e.step();
                let d = (a.generated_linear_mps - b.generated_linear_mps)
                    .abs()
                    .max((a.generated_angular_rps - b.generated_angular_rps).abs());
                worst = worst.max(d);
                assert!(d <= 1e-3, "{mode} ({source}) {k:?} window {t}: {a:?} vs {b:?}");
                if let (Some(x), Some(y)) = (a.confidence, b.confidence) {
                    worst_error = worst_error.max((x - y).abs() / x.max(1.0));
                }
                match first {
                    None => first = Some(b),
                    Some(p) => {
                        let d = (p.generated_linear_mps - b.generated_linear_mps)
                            .abs()
                            .max((p.generated_angular_rps - b.generated_angular_rps).abs());
                        worst_kernels = worst_kernels.max(d);
                        assert!(d <= 1e-5, "{mode} window {t}: kernels disagree on f16");
                    }
                }
            }
        }
        eprintln!(
            "{mode} ({source}): worst |f16 - f32| {worst:.2e} (m/s, rad/s), kernels {worst_kernels:.2e}, error rel. {worst_error:.2e}"
        );
    }
}
