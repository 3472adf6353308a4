//! Between the training representation ([`Autoencoder`], weights input x output) and the
//! weights file's [`Model`] (layers with `W` output x input, ties explicit).

use crate::autoencoder::{Autoencoder, Decoder, Dense, Kind};
use crate::data::{Normalisation, SEQUENCE_LENGTH};
use crate::matrix::Mat;
use mmae_sim::laser::{BEAMS, RANGE_MAX_M};
use mmae_weights::{Activation, Layer, Model, ModelKind, TrainingMetadata};

/// Errors converting a weights file into a trainable model.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file's input sizes are not the simulator's LMS200 (181 beams, 5 frames).
    #[error("the model takes {beams} beams x {sequence_length} frames; training handles {BEAMS} x {SEQUENCE_LENGTH}")]
    Sizes {
        /// Beams of the file.
        beams: u32,
        /// Frames of the file.
        sequence_length: u32,
    },
}

fn encoder_layer(name: &str, d: &Dense) -> Layer {
    Layer {
        name: name.to_string(),
        inputs: d.w.rows as u32,
        outputs: d.w.cols as u32,
        activation: Activation::Sigmoid,
        tied_to: None,
        weights: d.w.transposed().data,
        bias: d.b.clone(),
    }
}

fn tied_layer(name: &str, inputs: usize, outputs: usize, activation: Activation, tied_to: u32, bias: &[f32]) -> Layer {
    Layer {
        name: name.to_string(),
        inputs: inputs as u32,
        outputs: outputs as u32,
        activation,
        tied_to: Some(tied_to),
        weights: Vec::new(),
        bias: bias.to_vec(),
    }
}

fn own_layer(name: &str, activation: Activation, d: &Dense) -> Layer {
    Layer { activation, ..encoder_layer(name, d) }
}

/// The weights-file model of a trained autoencoder.
pub fn to_model(
    ae: &Autoencoder,
    frame_dropout: bool,
    normalisation: Normalisation,
    metadata: TrainingMetadata,
) -> Model {
    let h1 = ae.laser_hidden();
    let c1 = ae.command_hidden();
    let laser_dim = ae.laser_encoder.w.rows;
    let (kind, layers) = match ae.kind {
        Kind::Mmae => {
            let enc = ae.command_encoder.as_ref().expect("an MMAE has a command encoder");
            let j = ae.joint_encoder.w.cols;
            let layers = vec![
                encoder_layer(mmae_weights::LASER_ENCODER, &ae.laser_encoder),
                encoder_layer(mmae_weights::COMMAND_ENCODER, enc),
                encoder_layer(mmae_weights::JOINT_ENCODER, &ae.joint_encoder),
                tied_layer(
                    mmae_weights::JOINT_DECODER,
                    j,
                    h1 + c1,
                    Activation::Sigmoid,
                    2,
                    decoder_bias(&ae.joint_decoder),
                ),
                tied_layer(mmae_weights::LASER_DECODER, h1, laser_dim, Activation::Linear, 0, &ae.laser_decoder_bias),
                tied_layer(
                    mmae_weights::COMMAND_DECODER,
                    c1,
                    enc.w.rows,
                    Activation::Linear,
                    1,
                    decoder_bias(&ae.command_decoder),
                ),
            ];
            (ModelKind::Mmae, layers)
        }
        Kind::Smae => {
            let (Decoder::Own(jd), Decoder::Own(cd)) = (&ae.joint_decoder, &ae.command_decoder) else {
                unreachable!("an SMAE's joint and command decoders have their own weights")
            };
            let layers = vec![
                encoder_layer(mmae_weights::LASER_ENCODER, &ae.laser_encoder),
                encoder_layer(mmae_weights::JOINT_ENCODER, &ae.joint_encoder),
                own_layer(mmae_weights::JOINT_DECODER, Activation::Sigmoid, jd),
                tied_layer(mmae_weights::LASER_DECODER, h1, laser_dim, Activation::Linear, 0, &ae.laser_decoder_bias),
                own_layer(mmae_weights::COMMAND_DECODER, Activation::Linear, cd),
            ];
            (ModelKind::Smae, layers)
        }
    };
    Model {
        kind,
        frame_dropout,
        beams: BEAMS as u32,
        sequence_length: SEQUENCE_LENGTH as u32,
        max_range_m: RANGE_MAX_M as f32,
        normalisation,
        layers,
        metadata,
    }
}

fn decoder_bias(d: &Decoder) -> &[f32] {
    match d {
        Decoder::Tied { b } => b,
        Decoder::Own(d) => &d.b,
    }
}

/// A dense layer (input x output) from a file layer (output x input).
fn dense(layer: &Layer) -> Dense {
    let w = Mat::from_vec(layer.outputs as usize, layer.inputs as usize, layer.weights.clone()).transposed();
    Dense { w, b: layer.bias.clone() }
}

/// The trainable autoencoder of a (validated) weights-file model.
pub fn from_model(model: &Model) -> Result<Autoencoder, ImportError> {
    if model.beams as usize != BEAMS || model.sequence_length as usize != SEQUENCE_LENGTH {
        return Err(ImportError::Sizes { beams: model.beams, sequence_length: model.sequence_length });
    }
    let l = &model.layers;
    Ok(match model.kind {
        ModelKind::Mmae => Autoencoder {
            kind: Kind::Mmae,
            laser_encoder: dense(&l[0]),
            command_encoder: Some(dense(&l[1])),
            joint_encoder: dense(&l[2]),
            joint_decoder: Decoder::Tied { b: l[3].bias.clone() },
            laser_decoder_bias: l[4].bias.clone(),
            command_decoder: Decoder::Tied { b: l[5].bias.clone() },
        },
        ModelKind::Smae => Autoencoder {
            kind: Kind::Smae,
            laser_encoder: dense(&l[0]),
            command_encoder: None,
            joint_encoder: dense(&l[1]),
            joint_decoder: Decoder::Own(dense(&l[2])),
            laser_decoder_bias: l[3].bias.clone(),
            command_decoder: Decoder::Own(dense(&l[4])),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autoencoder::Activations;
    use crate::rbm::{PcdConfig, Rbm, Visible};
    use rand::SeedableRng;

    #[test]
    fn both_kinds_survive_a_weights_file_round_trip() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let cfg = PcdConfig::paper(0.01);
        let laser = Rbm::new(Visible::Gaussian, BEAMS * SEQUENCE_LENGTH, 12, &cfg, &mut rng);
        let command = Rbm::new(Visible::Gaussian, 10, 4, &cfg, &mut rng);
        let joint = Rbm::new(Visible::Binary, 16, 6, &cfg, &mut rng);
        let norm = Normalisation {
            laser_mean: 2.0,
            laser_std: 1.5,
            linear_mean: 0.3,
            linear_std: 0.1,
            angular_mean: 0.0,
            angular_std: 0.4,
        };
        for ae in [
            Autoencoder::mmae_from_rbms(&laser, &command, &joint),
            Autoencoder::smae_from_rbms(&laser, &command, &joint),
        ] {
            let model = to_model(&ae, false, norm, TrainingMetadata::default());
            let bytes = mmae_weights::to_bytes(&model).unwrap();
            let back = from_model(&mmae_weights::from_bytes(&bytes).unwrap()).unwrap();
            assert_eq!(back, ae);
            // And the file's own description of the forward pass agrees.
            let x = Mat::from_vec(1, BEAMS * SEQUENCE_LENGTH, (0..905).map(|k| (k % 13) as f32 / 13.0).collect());
            let mut act = Activations::default();
            ae.forward(&x, &Mat::zeros(1, 10), &mut act, 1);
            let view = model.weight(0).unwrap();
            let mut h0 = model.layers[0].bias[0];
            for i in 0..905 {
                h0 += view.get(0, i as u32).unwrap() * x.data[i];
            }
            assert!((crate::matrix::sigmoid(h0) - act.h_laser.data[0]).abs() < 1e-5);
        }
    }
}
