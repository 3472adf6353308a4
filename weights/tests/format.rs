//! The `.mmae` file format: round trips, layout and every kind of damage the loader refuses.

use mmae_weights::{
    ElementType, FORMAT_VERSION, FORMAT_VERSION_F32_ONLY, LoadError, MAGIC, Model, ModelError, ModelKind, SaveError,
    from_bytes, to_bytes,
};

/// Frames a version 1 payload (the `Model`'s own postcard layout, every matrix f32) the way
/// the format does, with a correct CRC.
fn frame(payload: &[u8]) -> Vec<u8> {
    frame_as(FORMAT_VERSION_F32_ONLY, payload)
}

/// Frames a payload under any version number, with a correct CRC.
fn frame_as(version: u16, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out
}

/// Encodes a model as version 1 without validating it, so damaged models reach the loader's
/// checks.
fn encode_unchecked(model: &Model) -> Vec<u8> {
    frame(&postcard::to_allocvec(model).expect("encodes"))
}

fn mmae() -> Model {
    Model::random(ModelKind::Mmae, false, (8, 4, 3), 1)
}

fn smae() -> Model {
    Model::random(ModelKind::Smae, false, (8, 4, 3), 2)
}

fn tiny(kind: ModelKind) -> Model {
    Model::random_sized(kind, false, 2, 2, (2, 1, 2), 3)
}

#[test]
fn round_trip_reproduces_bytes() {
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        for frame_dropout in [false, true] {
            let mut model = Model::random(kind, frame_dropout, (8, 4, 3), 11);
            model.metadata.dataset_digests = vec!["fnv1a64:0123456789abcdef".into()];
            model.metadata.validation_errors = vec![("command_zci".into(), 0.012)];
            model.metadata.created_unix_s = 1_700_000_000;
            let bytes = to_bytes(&model).expect("saves");
            let loaded = from_bytes(&bytes).expect("loads");
            assert_eq!(loaded, model);
            assert_eq!(to_bytes(&loaded).expect("saves again"), bytes);
        }
    }
}

#[test]
fn layout_matches_the_documented_table() {
    let model = mmae();
    let bytes = to_bytes(&model).unwrap();
    let payload = &bytes[18..bytes.len() - 4];
    assert_eq!(&bytes[0..8], &[0x4D, 0x4D, 0x41, 0x45, 0x57, 0x54, 0x53, 0x0A]);
    assert_eq!(&bytes[8..10], &[0x02, 0x00]);
    assert_eq!(u64::from_le_bytes(bytes[10..18].try_into().unwrap()), payload.len() as u64);
    assert_eq!(&bytes[bytes.len() - 4..], &crc32fast::hash(payload).to_le_bytes());
    // kind MMAE, no frame dropout, beams 181 as a varint, sequence length 5.
    assert_eq!(&payload[..5], &[0x00, 0x00, 0xB5, 0x01, 0x05]);
    let smae = to_bytes(&Model::random(ModelKind::Smae, true, (2, 2, 2), 0)).unwrap();
    assert_eq!(&smae[18..20], &[0x01, 0x01]);
}

/// The bytes of layer 0 of `model` in a version 2 file, by the documented table: after kind,
/// frame dropout, beams, sequence length (all one-byte varints here), max range and the
/// normalisation come the layer count and the first layer.
fn first_layer(bytes: &[u8]) -> &[u8] {
    let payload = &bytes[18..bytes.len() - 4];
    let layers = &payload[4 + 4 + 24..];
    assert_eq!(layers[0], 6, "layer count");
    assert_eq!(layers[1] as usize, "laser_encoder".len());
    assert_eq!(&layers[2..15], b"laser_encoder");
    &layers[15..]
}

#[test]
fn matrices_are_tagged_with_their_element_type() {
    // 2 beams x 2 frames = 4 laser values, H1 = 2: layer 0 is 2 x 4.
    let mut model = Model::random_sized(ModelKind::Mmae, false, 2, 2, (2, 1, 2), 3);
    let f32_layer = first_layer(&to_bytes(&model).unwrap()).to_vec();
    // inputs 4, outputs 2, sigmoid, not tied, then tag 00 (f32), 8 values, 32 bytes of f32s.
    assert_eq!(&f32_layer[..6], &[0x04, 0x02, 0x00, 0x00, 0x00, 0x08]);
    assert_eq!(&f32_layer[6..10], &model.layers[0].weights[0].to_le_bytes());
    assert_eq!(model.layers[0].element_type(), Some(ElementType::F32));

    model.layers[0].weights = vec![1.0, -2.0, 0.5, 0.0, -0.0, 65504.0, 0.333_251_95, 5.960_464_5e-8];
    assert_eq!(model.layers[0].element_type(), Some(ElementType::F16));
    let bytes = to_bytes(&model).unwrap();
    let f16_layer = first_layer(&bytes);
    // Tag 01 (f16), 16 bytes, the halves little-endian.
    assert_eq!(&f16_layer[..6], &[0x04, 0x02, 0x00, 0x00, 0x01, 0x10]);
    let halves: Vec<u16> = f16_layer[6..22].chunks(2).map(|p| u16::from_le_bytes([p[0], p[1]])).collect();
    assert_eq!(halves, [0x3c00, 0xc000, 0x3800, 0x0000, 0x8000, 0x7bff, 0x3555, 0x0001]);
    // Ties store nothing and have no element type.
    assert_eq!(model.layers[4].element_type(), None);
}

#[test]
fn f16_and_f32_matrices_round_trip_exactly() {
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        let original = Model::random(kind, true, (24, 6, 10), 21);
        let mut compact = original.clone();
        // Halve every other stored matrix; the rest stay f32.
        let own: Vec<usize> = (0..compact.layers.len()).filter(|&i| !compact.layers[i].is_tied()).collect();
        for &i in own.iter().step_by(2) {
            compact.layers[i].round_weights_to_f16();
        }
        let bytes = to_bytes(&compact).unwrap();
        let loaded = from_bytes(&bytes).unwrap();
        assert_eq!(loaded, compact, "halves widen to the very same f32s");
        assert_eq!(to_bytes(&loaded).unwrap(), bytes, "and write back byte for byte");
        for (k, &i) in own.iter().enumerate() {
            let expected = if k % 2 == 0 { ElementType::F16 } else { ElementType::F32 };
            assert_eq!(loaded.layers[i].element_type(), Some(expected), "layer {i}");
            // A half is within 2^-11 relative (plus the subnormal step) of the f32 it replaced.
            for (a, b) in loaded.layers[i].weights.iter().zip(&original.layers[i].weights) {
                assert!((a - b).abs() <= b.abs() / 2048.0 + 3e-8, "{a} vs {b}");
            }
        }
        // Each half saves two bytes a weight.
        let halved: usize = own.iter().step_by(2).map(|&i| compact.layers[i].weights.len()).sum();
        // (Less a byte or so a matrix where the byte count's varint is longer than the count's.)
        let saved = to_bytes(&original).unwrap().len() - bytes.len();
        assert!(saved.abs_diff(2 * halved) <= own.len(), "saved {saved}, halved {halved}");
        assert_eq!(original.stored_weight_bytes() - compact.stored_weight_bytes(), 2 * halved);
    }
}

#[test]
fn version_1_files_still_load() {
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        let model = Model::random(kind, false, (8, 4, 3), 4);
        // Version 1 is the model's own postcard layout: every matrix an untagged list of f32s.
        let v1 = frame(&postcard::to_allocvec(&model).unwrap());
        assert_eq!(&v1[8..10], &[0x01, 0x00]);
        let loaded = from_bytes(&v1).expect("a version 1 file loads");
        assert_eq!(loaded, model);
        // Saving it writes version 2 with the same numbers.
        let v2 = to_bytes(&loaded).unwrap();
        assert_eq!(&v2[8..10], &[0x02, 0x00]);
        assert_eq!(from_bytes(&v2).unwrap(), model);
        // A version 1 payload is not a version 2 one, and the other way round.
        assert!(from_bytes(&frame_as(FORMAT_VERSION, &v1[18..v1.len() - 4])).is_err());
        assert!(from_bytes(&frame_as(FORMAT_VERSION_F32_ONLY, &v2[18..v2.len() - 4])).is_err());
    }
}

#[test]
fn a_damaged_f16_matrix_is_refused() {
    let mut model = Model::random_sized(ModelKind::Mmae, false, 2, 2, (2, 1, 2), 3);
    model.layers[0].round_weights_to_f16();
    let bytes = to_bytes(&model).unwrap();
    let start = bytes.len() - 4 - first_layer(&bytes).len() + 6;
    // Any flipped bit of the halves fails the CRC.
    let mut flipped = bytes.clone();
    flipped[start] ^= 0x04;
    assert!(matches!(from_bytes(&flipped), Err(LoadError::Checksum { .. })));
    // An infinite half with a correct CRC is refused by validation, named by layer and index.
    let mut payload = bytes[18..bytes.len() - 4].to_vec();
    let at = start - 18 + 2 * 3;
    payload[at..at + 2].copy_from_slice(&0x7c00u16.to_le_bytes());
    let err = from_bytes(&frame_as(FORMAT_VERSION, &payload)).unwrap_err();
    assert!(err.to_string().contains("layer 0 'laser_encoder': weights[3] is inf"), "{err}");
    // An odd number of bytes of halves is not a matrix.
    let mut odd = bytes[18..bytes.len() - 4].to_vec();
    odd[start - 18 - 1] = 0x0f;
    assert!(matches!(from_bytes(&frame_as(FORMAT_VERSION, &odd)), Err(LoadError::Decode { .. })));
}

#[test]
fn random_models_are_valid_and_deterministic() {
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        for hidden in [(1, 1, 1), (8, 4, 3), (30, 6, 12)] {
            let a = Model::random(kind, false, hidden, 5);
            a.validate().expect("valid");
            assert_eq!(a.layers.len(), kind.topology().len());
            assert_eq!(a.hidden_sizes(), Some(hidden));
            assert_eq!(a, Model::random(kind, false, hidden, 5));
            assert_ne!(a, Model::random(kind, false, hidden, 6));
        }
        let tiny = tiny(kind);
        tiny.validate().expect("valid");
        assert_eq!((tiny.laser_len(), tiny.command_len()), (4, 4));
        // Zero sizes are raised to 1 rather than producing an invalid model.
        let raised = Model::random_sized(kind, true, 0, 0, (0, 0, 0), 0);
        raised.validate().expect("valid");
        assert_eq!(raised.hidden_sizes(), Some((1, 1, 1)));
    }
}

#[test]
fn random_weights_are_small_and_varied() {
    let model = Model::random(ModelKind::Mmae, false, (16, 8, 4), 9);
    let w = &model.layers[0].weights;
    assert!(w.iter().all(|v| v.abs() < 0.2));
    let mean = w.iter().sum::<f32>() / w.len() as f32;
    assert!(mean.abs() < 0.01, "mean {mean}");
    assert!(w.windows(2).filter(|p| p[0] == p[1]).count() < 3);
}

#[test]
fn flipped_payload_byte_fails_the_checksum() {
    let bytes = to_bytes(&mmae()).unwrap();
    let payload_len = bytes.len() - 22;
    for offset in [18, 19, 18 + payload_len / 2, 18 + payload_len - 1] {
        let mut damaged = bytes.clone();
        damaged[offset] ^= 0x40;
        let err = from_bytes(&damaged).unwrap_err();
        let LoadError::Checksum { stored, computed } = err else {
            panic!("offset {offset}: {err:?}");
        };
        assert_ne!(stored, computed);
        assert_eq!(stored.to_le_bytes(), bytes[bytes.len() - 4..]);
        let message = err_text(&damaged);
        assert!(message.contains("checksum"), "{message}");
        assert!(message.contains(&format!("{stored:08x}")), "{message}");
    }
    let mut crc_damaged = bytes.clone();
    *crc_damaged.last_mut().unwrap() ^= 1;
    assert!(matches!(from_bytes(&crc_damaged), Err(LoadError::Checksum { .. })));
}

#[test]
fn truncated_files_say_how_many_bytes_are_needed() {
    let bytes = to_bytes(&mmae()).unwrap();
    let total = bytes.len() as u64;
    for cut in [0usize, 5, 8, 10, 17] {
        match from_bytes(&bytes[..cut]) {
            Err(LoadError::Truncated { part: "header", needed: 18, found }) => {
                assert_eq!(found, cut as u64)
            }
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
    for cut in [18usize, 19, 100, bytes.len() - 4, bytes.len() - 1] {
        let err = from_bytes(&bytes[..cut]).unwrap_err();
        match err {
            LoadError::Truncated { part: "payload and checksum", needed, found } => {
                assert_eq!((needed, found), (total, cut as u64));
            }
            other => panic!("cut at {cut}: {other:?}"),
        }
        let message = err_text(&bytes[..cut]);
        assert!(message.contains(&format!("needs {total} bytes, the file has {cut}")), "{message}");
    }
}

#[test]
fn absurd_payload_length_is_truncation_not_a_crash() {
    let mut bytes = to_bytes(&mmae()).unwrap();
    bytes[10..18].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(from_bytes(&bytes), Err(LoadError::Truncated { needed: u64::MAX, .. })));
}

#[test]
fn bad_magic_shows_the_bytes() {
    let mut bytes = to_bytes(&mmae()).unwrap();
    bytes[..8].copy_from_slice(&[0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1A, b'\n']);
    match from_bytes(&bytes) {
        Err(LoadError::BadMagic { found }) => assert_eq!(found, &bytes[..8]),
        other => panic!("{other:?}"),
    }
    let message = err_text(&bytes);
    assert!(message.contains("89 50 4e 47 0d 0a 1a 0a"), "{message}");
    assert!(message.contains(r#""\x89PNG\r\n\x1a\n""#), "{message}");
    assert!(message.contains(r#""MMAEWTS\n""#), "{message}");
    // A short file that is not even the start of the magic is not mistaken for truncation.
    assert!(matches!(from_bytes(b"abc"), Err(LoadError::BadMagic { found }) if found == b"abc"));
}

#[test]
fn unsupported_version_is_named() {
    let mut bytes = to_bytes(&mmae()).unwrap();
    bytes[8..10].copy_from_slice(&99u16.to_le_bytes());
    assert!(matches!(from_bytes(&bytes), Err(LoadError::UnsupportedVersion { found: 99 })));
    assert!(err_text(&bytes).contains("format version 99"));
    // The version is reported even when the rest of the header is missing.
    assert!(matches!(from_bytes(&bytes[..10]), Err(LoadError::UnsupportedVersion { found: 99 })));
}

#[test]
fn bytes_after_the_checksum_are_refused() {
    let mut bytes = to_bytes(&mmae()).unwrap();
    bytes.extend_from_slice(b"xyz");
    assert!(matches!(from_bytes(&bytes), Err(LoadError::TrailingBytes { count: 3 })));
}

#[test]
fn undecodable_payload_is_a_decode_error() {
    let bytes = frame_as(FORMAT_VERSION, &[0x07, 0xFF, 0xFF]);
    assert!(matches!(from_bytes(&bytes), Err(LoadError::Decode { .. })), "{:?}", from_bytes(&bytes));
    assert!(err_text(&bytes).contains("payload does not decode as a model"));
    // A payload cut short inside a layer, with a CRC that matches what is there.
    let payload = postcard::to_allocvec(&mmae()).unwrap();
    let cut = frame(&payload[..payload.len() / 2]);
    assert!(matches!(from_bytes(&cut), Err(LoadError::Decode { .. })));
}

#[test]
fn bytes_after_the_model_inside_the_payload_are_refused() {
    let mut payload = postcard::to_allocvec(&mmae()).unwrap();
    payload.extend_from_slice(&[0, 0]);
    let bytes = frame(&payload);
    assert!(matches!(from_bytes(&bytes), Err(LoadError::PayloadTrailingBytes { count: 2 })));
}

#[test]
fn no_damage_makes_the_loader_panic() {
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        let bytes = to_bytes(&tiny(kind)).unwrap();
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut damaged = bytes.clone();
                damaged[i] ^= 1 << bit;
                assert!(from_bytes(&damaged).is_err(), "byte {i} bit {bit}");
            }
            assert!(from_bytes(&bytes[..i]).is_err(), "cut at {i}");
        }
        assert!(from_bytes(&bytes).is_ok());
    }
}

/// Damages a model, then checks that validation, loading and saving all refuse it with the
/// expected error and a message containing `needle`.
fn refused(model: &Model, expected: impl Fn(&ModelError) -> bool, needle: &str) {
    let err = model.validate().expect_err("invalid");
    assert!(expected(&err), "unexpected error {err:?}");
    let message = err.to_string();
    assert!(message.contains(needle), "{message:?} does not contain {needle:?}");
    match from_bytes(&encode_unchecked(model)) {
        // Compared as text: errors holding NaN are never equal to themselves.
        Err(LoadError::Invalid(e)) => assert_eq!(e.to_string(), message),
        other => panic!("loader: {other:?}"),
    }
    match to_bytes(model) {
        Err(SaveError::Invalid(e)) => assert_eq!(e.to_string(), message),
        other => panic!("saver: {other:?}"),
    }
}

#[test]
fn non_finite_weights_are_named_with_layer_and_index() {
    let mut model = mmae();
    model.layers[2].weights[17] = f32::NAN;
    refused(
        &model,
        |e| matches!(e, ModelError::NonFinite { index: 2, layer: "joint_encoder", field: "weights", position: 17, value } if value.is_nan()),
        "layer 2 'joint_encoder': weights[17] is NaN",
    );
    let mut model = smae();
    model.layers[4].bias[1] = f32::INFINITY;
    refused(
        &model,
        |e| matches!(e, ModelError::NonFinite { index: 4, field: "bias", position: 1, .. }),
        "layer 4 'command_decoder': bias[1] is inf",
    );
    let mut model = mmae();
    model.layers[0].weights[0] = f32::NEG_INFINITY;
    refused(&model, |e| matches!(e, ModelError::NonFinite { index: 0, position: 0, .. }), "weights[0] is -inf");
}

#[test]
fn shapes_that_do_not_fit_are_explained() {
    // The example from the format's documentation: H1 = 1000, C1 = 390.
    let mut model = Model::random_sized(ModelKind::Mmae, false, 1, 1, (1000, 390, 1), 0);
    model.layers[2].inputs = 1388;
    model.layers[2].weights.truncate(1388);
    refused(
        &model,
        |e| matches!(e, ModelError::Shape { index: 2, field: "inputs", found: 1388, expected: 1390, .. }),
        "layer 2 'joint_encoder': inputs 1388 but laser_encoder.outputs + command_encoder.outputs = 1390",
    );

    let mut model = mmae();
    model.layers[0].inputs = 900;
    refused(
        &model,
        |e| matches!(e, ModelError::Shape { index: 0, field: "inputs", .. }),
        "layer 0 'laser_encoder': inputs 900 but beams * sequence_length = 905",
    );

    let mut model = mmae();
    model.layers[5].outputs = 8;
    refused(
        &model,
        |e| matches!(e, ModelError::Shape { index: 5, field: "outputs", .. }),
        "layer 5 'command_decoder': outputs 8 but 2 * sequence_length = 10",
    );

    let mut model = smae();
    model.layers[2].outputs = 11;
    refused(
        &model,
        |e| matches!(e, ModelError::Shape { index: 2, field: "outputs", .. }),
        "layer 2 'joint_decoder': outputs 11 but laser_encoder.outputs + command_decoder.inputs = 12",
    );

    let mut model = smae();
    model.layers[1].inputs = 7;
    refused(
        &model,
        |e| matches!(e, ModelError::Shape { index: 1, .. }),
        "layer 1 'joint_encoder': inputs 7 but laser_encoder.outputs = 8",
    );

    let mut model = mmae();
    model.layers[0].outputs = 0;
    refused(
        &model,
        |e| matches!(e, ModelError::EmptyLayer { index: 0, field: "outputs", .. }),
        "layer 0 'laser_encoder': outputs is 0",
    );
}

#[test]
fn vector_lengths_must_match_the_shape() {
    let mut model = mmae();
    model.layers[1].weights.pop();
    refused(
        &model,
        |e| matches!(e, ModelError::WeightsLength { index: 1, expected: 40, found: 39, .. }),
        "layer 1 'command_encoder': weights has 39 values but outputs x inputs = 40",
    );
    let mut model = smae();
    model.layers[3].bias.push(0.0);
    refused(
        &model,
        |e| matches!(e, ModelError::BiasLength { index: 3, expected: 905, found: 906, .. }),
        "layer 3 'laser_decoder': bias has 906 values but outputs = 905",
    );
}

#[test]
fn ties_must_follow_the_topology() {
    let mut model = mmae();
    model.layers[3].tied_to = Some(17);
    refused(
        &model,
        |e| matches!(e, ModelError::TieOutOfRange { index: 3, tied_to: 17, layers: 6, .. }),
        "layer 3 'joint_decoder': tied_to 17 is out of range",
    );

    let mut model = mmae();
    model.layers[4].tied_to = Some(1);
    refused(
        &model,
        |e| matches!(e, ModelError::Tie { index: 4, expected: Some(0), found: Some(1), .. }),
        "layer 4 'laser_decoder': tied_to is layer 1 but a MMAE model has layer 0 there",
    );

    // Untying a decoder: the topology requires the tie even if weights are supplied.
    let mut model = mmae();
    model.layers[5].tied_to = None;
    model.layers[5].weights = vec![0.0; 40];
    refused(
        &model,
        |e| matches!(e, ModelError::Tie { index: 5, expected: Some(1), found: None, .. }),
        "tied_to is none but a MMAE model has layer 1 there",
    );

    // SMAE's command decoder has no encoder to be tied to.
    let mut model = smae();
    model.layers[4].tied_to = Some(0);
    model.layers[4].weights.clear();
    refused(
        &model,
        |e| matches!(e, ModelError::Tie { index: 4, expected: None, found: Some(0), .. }),
        "tied_to is layer 0 but a SMAE model has none there",
    );

    let mut model = mmae();
    model.layers[3].weights = vec![0.5; 36];
    refused(
        &model,
        |e| matches!(e, ModelError::TiedWithWeights { index: 3, tied_to: 2, found: 36, .. }),
        "layer 3 'joint_decoder': tied to layer 2 but weights has 36 values (must be empty)",
    );
}

#[test]
fn topology_is_checked_by_count_name_and_activation() {
    let mut model = mmae();
    model.layers.pop();
    refused(
        &model,
        |e| matches!(e, ModelError::LayerCount { expected: 6, found: 5, .. }),
        "layers: a MMAE model has 6 layers, found 5",
    );

    // An SMAE's layers labelled as an MMAE.
    let mut model = smae();
    model.kind = ModelKind::Mmae;
    refused(&model, |e| matches!(e, ModelError::LayerCount { .. }), "has 6 layers, found 5");

    let mut model = mmae();
    model.layers.swap(4, 5);
    refused(
        &model,
        |e| matches!(e, ModelError::LayerName { index: 4, expected: "laser_decoder", .. }),
        "layer 4: name 'command_decoder' but a MMAE model has 'laser_decoder' there",
    );

    let mut model = smae();
    model.layers[3].activation = mmae_weights::Activation::Sigmoid;
    refused(
        &model,
        |e| matches!(e, ModelError::Activation { index: 3, .. }),
        "layer 3 'laser_decoder': activation sigmoid but the topology requires linear",
    );
}

#[test]
fn normalisation_must_be_usable() {
    let mut model = mmae();
    model.normalisation.laser_std = 0.0;
    refused(
        &model,
        |e| matches!(e, ModelError::NormalisationStd { field: "laser_std", .. }),
        "normalisation.laser_std is 0 (must be finite and positive)",
    );
    let mut model = mmae();
    model.normalisation.linear_std = -0.1;
    refused(
        &model,
        |e| matches!(e, ModelError::NormalisationStd { field: "linear_std", .. }),
        "normalisation.linear_std is -0.1",
    );
    let mut model = smae();
    model.normalisation.angular_std = f32::NAN;
    refused(
        &model,
        |e| matches!(e, ModelError::NormalisationStd { field: "angular_std", .. }),
        "normalisation.angular_std is NaN",
    );
    let mut model = smae();
    model.normalisation.angular_mean = f32::INFINITY;
    refused(
        &model,
        |e| matches!(e, ModelError::NormalisationMean { field: "angular_mean", .. }),
        "normalisation.angular_mean is inf (must be finite)",
    );
}

#[test]
fn input_description_must_be_usable() {
    let mut model = mmae();
    model.beams = 0;
    refused(&model, |e| matches!(e, ModelError::Zero { field: "beams" }), "beams is 0");
    let mut model = mmae();
    model.sequence_length = 0;
    refused(&model, |e| matches!(e, ModelError::Zero { field: "sequence_length" }), "sequence_length is 0");
    let mut model = mmae();
    model.beams = u32::MAX;
    refused(
        &model,
        |e| matches!(e, ModelError::InputTooLarge { field: "beams * sequence_length", .. }),
        "does not fit",
    );
    for bad in [0.0, -10.0, f32::NAN, f32::INFINITY] {
        let mut model = smae();
        model.max_range_m = bad;
        refused(&model, |e| matches!(e, ModelError::MaxRange { .. }), "max_range_m is");
    }
}

#[test]
fn weight_views_resolve_ties() {
    let model = mmae();
    let (h1, c1, j) = model.hidden_sizes().unwrap();
    let encoder = model.weight(0).unwrap();
    assert!(!encoder.transposed);
    assert_eq!((encoder.rows, encoder.cols), (h1, 905));
    assert_eq!(encoder.get(3, 100), Some(model.layers[0].weights[3 * 905 + 100]));
    for (decoder, encoder) in [(3usize, 2usize), (4, 0), (5, 1)] {
        let d = model.weight(decoder).unwrap();
        let e = model.weight(encoder).unwrap();
        assert!(d.transposed);
        assert_eq!((d.rows, d.cols), (e.cols, e.rows));
        assert_eq!((d.rows, d.cols), (model.layers[decoder].outputs, model.layers[decoder].inputs));
        for r in 0..d.rows {
            for c in 0..d.cols {
                assert_eq!(d.get(r, c), e.get(c, r));
            }
        }
        assert_eq!(d.get(d.rows, 0), None);
        assert_eq!(d.get(0, d.cols), None);
    }
    assert_eq!(model.weight(3).unwrap().rows, h1 + c1);
    assert_eq!(model.weight(3).unwrap().cols, j);
    assert_eq!(model.weight(6), None);

    let model = smae();
    assert!(!model.weight(2).unwrap().transposed);
    assert!(model.weight(3).unwrap().transposed);
    assert!(!model.weight(4).unwrap().transposed);

    // An unvalidated model with a dangling tie gives no view instead of panicking.
    let mut broken = mmae();
    broken.layers[3].tied_to = Some(40);
    assert_eq!(broken.weight(3), None);
    broken.layers[0].weights.pop();
    assert_eq!(broken.weight(0), None);
}

#[test]
fn lookups_and_counts() {
    let model = mmae();
    assert_eq!(model.layer("command_encoder").unwrap().inputs, 10);
    assert_eq!(model.layer_index(mmae_weights::LASER_DECODER), Some(4));
    assert!(model.layer("nope").is_none());
    let stored: usize = model.layers.iter().map(|l| l.weights.len() + l.bias.len()).sum();
    assert_eq!(model.parameter_count(), stored);
    // Tied layers store only their bias.
    assert_eq!(model.layers[4].parameter_count(), 905);
    assert_eq!(smae().hidden_sizes(), Some((8, 4, 3)));
    for kind in [ModelKind::Mmae, ModelKind::Smae] {
        let names: Vec<_> = kind.topology().iter().map(|r| r.name).collect();
        assert_eq!(names.first(), Some(&"laser_encoder"));
        assert_eq!(names.last(), Some(&"command_decoder"));
    }
}

#[test]
fn summary_describes_the_model() {
    let mut model = Model::random(ModelKind::Mmae, true, (8, 4, 3), 1);
    model.metadata.validation_errors = vec![("command_zci".into(), 0.012)];
    model.metadata.dataset_digests = vec!["digest-a".into()];
    model.metadata.epochs = 40;
    let s = model.summary();
    for needle in [
        "MMAE model (frame dropout)",
        "5 frames x 181 beams",
        "laser_encoder",
        "905 -> 8",
        "weights tied to 2 (joint_encoder, transposed)",
        &format!("parameters: {}", model.parameter_count()),
        "laser mean 2.5 std 1.5",
        "40 epochs, seed 1",
        "digest-a",
        "init = random",
        "command_zci = 0.012",
    ] {
        assert!(s.contains(needle), "{needle:?} missing from\n{s}");
    }
    assert!(smae().summary().starts_with("SMAE model (standard)\n"));
    // An invalid model still gets a summary.
    let mut broken = mmae();
    broken.layers[3].tied_to = Some(99);
    assert!(broken.summary().contains("tied to 99 (?"));
}

fn err_text(bytes: &[u8]) -> String {
    from_bytes(bytes).unwrap_err().to_string()
}
