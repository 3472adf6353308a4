//! The last stage: de-normalisation, clamping to the limits, the sanity check on non-finite
//! or absurd commands, and the confidence scaling.

mod common;

use common::{Rng, corridor_scan};
use mmae_engine::{Confidence, Engine, EngineConfig, Limits, Mode, Output};
use mmae_weights::{COMMAND_DECODER, Model, ModelKind};

/// An SMAE whose newest generated command is exactly `(v, w)` in normalised units.
fn fixed(v: f32, w: f32) -> Model {
    let mut m = Model::random(ModelKind::Smae, false, (32, 4, 24), 8);
    let i = m.layer_index(COMMAND_DECODER).unwrap();
    m.layers[i].weights.iter_mut().for_each(|x| *x = 0.0);
    m.layers[i].bias[8] = v;
    m.layers[i].bias[9] = w;
    m
}

fn run(model: &Model, config: EngineConfig) -> Output {
    let mut e = Engine::from_model(model, config).unwrap();
    let mut rng = Rng(1);
    for k in 0..5 {
        e.push_scan(&corridor_scan(0.0, 0.05 * k as f32, &mut rng)).unwrap();
    }
    e.step()
}

/// Normalised values for a de-normalised command with the random model's statistics.
fn norm(model: &Model, v: f32, w: f32) -> (f32, f32) {
    let n = model.normalisation;
    ((v - n.linear_mean) / n.linear_std, (w - n.angular_mean) / n.angular_std)
}

fn smae() -> EngineConfig {
    EngineConfig::new(Mode::Smae)
}

#[test]
fn commands_within_the_limits_pass_unchanged() {
    let probe = fixed(0.0, 0.0);
    let (v, w) = norm(&probe, 0.3, -0.4);
    let out = run(&fixed(v, w), smae());
    assert!((out.linear_mps - 0.3).abs() < 1e-6 && (out.angular_rps + 0.4).abs() < 1e-6, "{out:?}");
    assert_eq!((out.linear_mps, out.angular_rps), (out.generated_linear_mps, out.generated_angular_rps));
    assert!(!out.clamped && !out.rejected && !out.low_confidence);
    assert_eq!(out.confidence, None);
}

#[test]
fn commands_beyond_the_limits_are_clamped() {
    let probe = fixed(0.0, 0.0);
    for ((v, w), (ev, ew)) in [((0.9, 2.5), (0.45, 1.0)), ((-0.2, -3.0), (0.0, -1.0)), ((0.6, 0.0), (0.45, 0.0))] {
        let (nv, nw) = norm(&probe, v, w);
        let out = run(&fixed(nv, nw), smae());
        assert!((out.generated_linear_mps - v).abs() < 1e-5 && (out.generated_angular_rps - w).abs() < 1e-5);
        assert_eq!((out.linear_mps, out.angular_rps), (ev, ew), "{v} {w}");
        assert!(out.clamped && !out.rejected);
    }
    // Other limits.
    let (nv, nw) = norm(&probe, 0.3, 0.5);
    let limits = Limits { linear_min_mps: -0.1, linear_max_mps: 0.2, angular_max_rps: 0.25, sanity_max_abs: 10.0 };
    let out = run(&fixed(nv, nw), smae().with_limits(limits));
    assert_eq!((out.linear_mps, out.angular_rps), (0.2, 0.25));
}

#[test]
fn absurd_and_non_finite_commands_become_a_flagged_stop() {
    let probe = fixed(0.0, 0.0);
    let (nv, _) = norm(&probe, 50.0, 0.0);
    let out = run(&fixed(nv, 0.0), smae());
    assert!((out.generated_linear_mps - 50.0).abs() < 1e-3);
    assert_eq!((out.linear_mps, out.angular_rps), (0.0, 0.0));
    assert!(out.rejected && out.clamped);

    // A normalised output that overflows to infinity.
    let mut m = fixed(3.0e38, 0.0);
    let i = m.layer_index(COMMAND_DECODER).unwrap();
    let c1 = m.layers[i].inputs as usize;
    m.layers[i].weights[8 * c1..9 * c1].iter_mut().for_each(|x| *x = 3.0e38);
    let out = run(&m, smae());
    assert!(out.generated_linear_mps.is_infinite());
    assert_eq!((out.linear_mps, out.angular_rps), (0.0, 0.0));
    assert!(out.rejected && out.clamped);

    // A finite normalised output that de-normalises to infinity.
    let mut m = fixed(0.0, 10.0);
    m.normalisation.angular_std = 1.0e38;
    let out = run(&m, smae());
    assert!(out.generated_angular_rps.is_infinite());
    assert_eq!((out.linear_mps, out.angular_rps), (0.0, 0.0));
    assert!(out.rejected);
}

#[test]
fn the_linear_velocity_slows_above_the_confidence_threshold() {
    let probe = fixed(0.0, 0.0);
    let (nv, nw) = norm(&probe, 0.4, 0.2);
    let model = fixed(nv, nw);
    let e = run(&model, smae().with_confidence(Confidence::measure_only())).confidence.unwrap();
    assert!(e > 0.0);
    let min = 0.25;
    for (threshold, scale) in [(2.0 * e, 1.0), (e / 1.5, 1.0 - (1.0 - min) * 0.5), (e / 3.0, min), (e / 10.0, min)] {
        let out = run(&model, smae().with_confidence(Confidence { threshold, min_linear_scale: min }));
        assert_eq!(out.confidence, Some(e));
        assert_eq!(out.low_confidence, scale < 1.0, "threshold {threshold}");
        assert!((out.linear_mps - out.generated_linear_mps * scale).abs() < 1e-5, "{out:?} scale {scale}");
        assert!((out.angular_rps - out.generated_angular_rps).abs() < 1e-7, "steering is untouched");
    }
}

#[test]
fn a_window_without_any_frame_has_no_confidence() {
    let probe = fixed(0.0, 0.0);
    let (nv, nw) = norm(&probe, 0.4, 0.0);
    let model = fixed(nv, nw);
    let mut e =
        Engine::from_model(&model, smae().with_confidence(Confidence { threshold: 1.0, min_linear_scale: 0.5 }))
            .unwrap();
    for _ in 0..5 {
        e.push_missing();
    }
    let out = e.step();
    assert_eq!(out.confidence, None);
    assert!(out.low_confidence);
    assert!((out.linear_mps - 0.2).abs() < 1e-5, "{out:?}");
}

#[test]
fn calibration_collects_one_error_per_full_window() {
    let model = Model::random(ModelKind::Mmae, false, (32, 4, 24), 8);
    let frames = common::drive(40, 0.2, 2);
    let scans: Vec<Option<&[f32; 181]>> = frames.iter().map(Option::as_ref).collect();
    let mut plain = Engine::from_model(&model, EngineConfig::new(Mode::Pgci)).unwrap();
    assert!(matches!(
        mmae_engine::calibrate::confidence_distribution(&mut plain, scans.clone()),
        Err(mmae_engine::CalibrateError::ConfidenceOff)
    ));
    let mut e =
        Engine::from_model(&model, EngineConfig::new(Mode::Pgci).with_confidence(Confidence::measure_only())).unwrap();
    let errors = mmae_engine::calibrate::confidence_distribution(&mut e, scans).unwrap();
    assert_eq!(errors.len(), 36);
    assert!(errors.windows(2).all(|p| p[0] <= p[1]));
    let p99 = mmae_engine::calibrate::percentile(&errors, 99.0).unwrap();
    assert_eq!(p99, *errors.last().unwrap());
}
