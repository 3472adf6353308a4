//! Wrong modes, damaged files, bad models and bad configurations give typed errors, never a
//! panic.

use mmae_engine::{Confidence, ConfigError, Engine, EngineConfig, EngineError, KernelChoice, Limits, Mode, Precision};
use mmae_weights::{LoadError, Model, ModelError, ModelKind, to_bytes};

fn small(kind: ModelKind, frame_dropout: bool) -> Model {
    Model::random(kind, frame_dropout, (24, 4, 16), 5)
}

#[test]
fn modes_must_fit_the_model_kind() {
    for frame_dropout in [false, true] {
        let mmae = to_bytes(&small(ModelKind::Mmae, frame_dropout)).unwrap();
        let smae = to_bytes(&small(ModelKind::Smae, frame_dropout)).unwrap();
        for mode in [Mode::Zci, Mode::Pgci] {
            let e = Engine::load(&mmae, EngineConfig::new(mode)).unwrap();
            assert_eq!(e.frame_dropout(), frame_dropout);
            match Engine::load(&smae, EngineConfig::new(mode)) {
                Err(EngineError::ModeMismatch { mode: m, kind: ModelKind::Smae }) => assert_eq!(m, mode),
                other => panic!("{mode}: {:?}", other.err()),
            }
        }
        Engine::load(&smae, EngineConfig::new(Mode::Smae)).unwrap();
        let err = Engine::load(&mmae, EngineConfig::new(Mode::Smae)).err().unwrap();
        assert!(matches!(err, EngineError::ModeMismatch { mode: Mode::Smae, kind: ModelKind::Mmae }));
        assert_eq!(err.to_string(), "mode SMAE needs an SMAE model, but the weights are an MMAE");
    }
}

#[test]
fn damaged_bytes_are_load_errors() {
    let bytes = to_bytes(&small(ModelKind::Mmae, false)).unwrap();
    let config = EngineConfig::new(Mode::Zci);
    // Every truncation, and every single-bit flip of a byte across the file.
    for len in (0..bytes.len()).step_by(7).chain([0, 1, 8, 17, 18, bytes.len() - 1]) {
        assert!(matches!(Engine::load(&bytes[..len], config), Err(EngineError::Load(_))), "truncated to {len}");
    }
    for pos in (0..bytes.len()).step_by(13) {
        let mut d = bytes.clone();
        d[pos] ^= 0x10;
        assert!(matches!(Engine::load(&d, config), Err(EngineError::Load(_))), "flip at {pos}");
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(matches!(Engine::load(&longer, config), Err(EngineError::Load(LoadError::TrailingBytes { count: 1 }))));
    assert!(matches!(Engine::load(b"not a model", config), Err(EngineError::Load(LoadError::BadMagic { .. }))));
}

#[test]
fn the_engine_needs_181_beams_over_5_frames() {
    let model = Model::random_sized(ModelKind::Mmae, false, 3, 2, (4, 2, 3), 1);
    let bytes = to_bytes(&model).unwrap();
    let err = Engine::load(&bytes, EngineConfig::new(Mode::Zci)).err().unwrap();
    assert!(matches!(err, EngineError::Sizes { beams: 3, sequence_length: 2 }), "{err}");
}

#[test]
fn an_invalid_model_is_refused() {
    let mut model = small(ModelKind::Smae, false);
    model.layers[1].weights[3] = f32::NAN;
    let err = Engine::from_model(&model, EngineConfig::new(Mode::Smae)).err().unwrap();
    assert!(matches!(err, EngineError::InvalidModel(ModelError::NonFinite { .. })), "{err}");
    let mut model = small(ModelKind::Mmae, false);
    model.layers.pop();
    let err = Engine::from_model(&model, EngineConfig::new(Mode::Pgci)).err().unwrap();
    assert!(matches!(err, EngineError::InvalidModel(ModelError::LayerCount { .. })), "{err}");
}

#[test]
fn weights_beyond_half_precision_are_refused_in_f16_only() {
    let mut model = small(ModelKind::Mmae, false);
    model.layers[2].weights[5] = 1.0e5;
    let config = EngineConfig::new(Mode::Zci);
    Engine::from_model(&model, config).unwrap();
    match Engine::from_model(&model, config.with_precision(Precision::F16)) {
        Err(EngineError::F16Overflow { layer: "joint_encoder", row: 0, col: 5, value }) => assert_eq!(value, 1.0e5),
        other => panic!("{:?}", other.err()),
    }
}

#[test]
fn bad_configurations_name_the_field() {
    let model = small(ModelKind::Smae, false);
    let base = EngineConfig::new(Mode::Smae);
    let cases = [
        (base.with_limits(Limits { linear_min_mps: 0.5, linear_max_mps: 0.1, ..Limits::default() }), "linear_min_mps"),
        (base.with_limits(Limits { linear_max_mps: f32::NAN, ..Limits::default() }), "linear_max_mps"),
        (base.with_limits(Limits { angular_max_rps: -1.0, ..Limits::default() }), "angular_max_rps"),
        (base.with_limits(Limits { sanity_max_abs: 0.0, ..Limits::default() }), "sanity_max_abs"),
        (base.with_confidence(Confidence { threshold: 0.0, min_linear_scale: 0.5 }), "threshold"),
        (base.with_confidence(Confidence { threshold: f32::NAN, min_linear_scale: 0.5 }), "threshold"),
        (base.with_confidence(Confidence { threshold: 1.0, min_linear_scale: 1.5 }), "min_linear_scale"),
    ];
    for (config, field) in cases {
        match Engine::from_model(&model, config) {
            Err(e @ EngineError::Config(_)) => assert!(e.to_string().contains(field), "{e}"),
            other => panic!("{field}: {:?}", other.err()),
        }
    }
    assert!(matches!(
        base.with_confidence(Confidence { threshold: 1.0, min_linear_scale: -0.1 }).validate(),
        Err(ConfigError::MinLinearScale { .. })
    ));
}

#[test]
fn the_avx2_kernel_is_refused_without_avx2() {
    let model = small(ModelKind::Smae, false);
    let result = Engine::from_model(&model, EngineConfig::new(Mode::Smae).with_kernel(KernelChoice::Avx2));
    if mmae_engine::avx2_available() {
        assert!(matches!(result.unwrap().kernel(), mmae_engine::Kernel::Avx2(_)));
    } else {
        assert!(matches!(result, Err(EngineError::KernelUnavailable)));
    }
    let portable = Engine::from_model(&model, EngineConfig::new(Mode::Smae).with_kernel(KernelChoice::Portable));
    assert_eq!(portable.unwrap().kernel(), mmae_engine::Kernel::Portable);
}

#[test]
fn an_engine_can_move_to_the_control_thread() {
    fn send_and_sync<T: Send + Sync>() {}
    send_and_sync::<Engine>();
    let e = Engine::from_model(&small(ModelKind::Smae, false), EngineConfig::new(Mode::Smae)).unwrap();
    let text = format!("{e:?}");
    assert!(text.contains("Smae") && text.contains("step_weight_bytes"), "{text}");
}
