//! The `.mmae` file format of trained multimodal (MMAE) and single-modal (SMAE) deep
//! autoencoders that drive the robot along corridors.
//!
//! Networks are trained offline and shipped as `.mmae` files; the inference engine on the robot
//! loads them. A file holds one [`Model`]: its [`ModelKind`], whether it was fine-tuned with
//! whole laser frames dropped ([`Model::frame_dropout`]), the input sizes, the
//! [`Normalisation`] of inputs and outputs, the [`Layer`]s and [`TrainingMetadata`]. The byte
//! layout is described in [`format`].
//!
//! # Inputs
//!
//! A network sees the last [`Model::sequence_length`] frames (5), oldest first:
//!
//! - laser, frame-major: `[frame 0: beams 0..181, frame 1: beams 0..181, ..., frame 4]`;
//! - commands, interleaved per frame: `[v0, w0, v1, w1, ..., v4, w4]` with `v` the linear (m/s)
//!   and `w` the angular (rad/s) velocity.
//!
//! Each value is standardised as `(x - mean) / std` with the [`Normalisation`]; laser ranges
//! share one mean and std, each command column has its own.
//!
//! # Topology
//!
//! Every layer computes `y = act(W x + b)` with `W` of `outputs × inputs`, row-major. Decoders
//! may be *tied*: they use the transpose of an encoder's `W` and store no weights of their own.
//! [`Model::weight`] resolves ties. Layer names and order are fixed per kind
//! ([`ModelKind::topology`]); the hidden sizes `H1` (laser), `C1` (command) and `J` (joint) are
//! free.
//!
//! MMAE, six layers:
//!
//! | # | Name              | Input → output                       | Activation | Tied to |
//! |---|-------------------|--------------------------------------|------------|---------|
//! | 0 | `laser_encoder`   | `beams·seq` laser → `H1`             | sigmoid    |         |
//! | 1 | `command_encoder` | `2·seq` commands → `C1`              | sigmoid    |         |
//! | 2 | `joint_encoder`   | `[out 0, out 1]` (`H1 + C1`) → `J`   | sigmoid    |         |
//! | 3 | `joint_decoder`   | out 2 (`J`) → `H1 + C1`              | sigmoid    | 2       |
//! | 4 | `laser_decoder`   | first `H1` of out 3 → `beams·seq`    | linear     | 0       |
//! | 5 | `command_decoder` | last `C1` of out 3 → `2·seq`         | linear     | 1       |
//!
//! SMAE, five layers; the laser is the only input and commands are predicted:
//!
//! | # | Name              | Input → output                       | Activation | Tied to |
//! |---|-------------------|--------------------------------------|------------|---------|
//! | 0 | `laser_encoder`   | `beams·seq` laser → `H1`             | sigmoid    |         |
//! | 1 | `joint_encoder`   | out 0 (`H1`) → `J`                   | sigmoid    |         |
//! | 2 | `joint_decoder`   | out 1 (`J`) → `H1 + C1`              | sigmoid    |         |
//! | 3 | `laser_decoder`   | first `H1` of out 2 → `beams·seq`    | linear     | 0       |
//! | 4 | `command_decoder` | last `C1` of out 2 → `2·seq`         | linear     |         |
//!
//! [`from_bytes`] and [`to_bytes`] both run [`Model::validate`], so a file that loads is
//! always consistent, and an inconsistent model is never written. Every error names the field
//! at fault.
//!
//! # Features
//!
//! The crate is `no_std` with `alloc`. The default feature `std` adds `load_path`,
//! `save_path` and [`shipped`], the one place that finds the shipped models
//! (`shipped::path(Shipped::Smae)`). The error types implement [`core::error::Error`], which is
//! `std::error::Error`, in every build.
//!
//! # Example
//!
//! ```
//! use mmae_weights::{JOINT_DECODER, Model, ModelKind, from_bytes, to_bytes};
//!
//! // A tiny MMAE: 3 beams, 2 frames, H1 = 4, C1 = 2, J = 3.
//! let model = Model::random_sized(ModelKind::Mmae, false, 3, 2, (4, 2, 3), 7);
//! model.validate()?;
//!
//! let bytes = to_bytes(&model)?;
//! assert_eq!(&bytes[..8], b"MMAEWTS\n");
//! let loaded = from_bytes(&bytes)?;
//! assert_eq!(loaded, model);
//! assert_eq!(to_bytes(&loaded)?, bytes);
//!
//! // The joint decoder is tied: it multiplies by the joint encoder's weights, transposed.
//! let index = loaded.layer_index(JOINT_DECODER).unwrap();
//! let w = loaded.weight(index).unwrap();
//! assert!(w.transposed);
//! assert_eq!((w.rows, w.cols), (6, 3));
//! assert_eq!(w.get(5, 2), Some(loaded.layers[2].weights[2 * 6 + 5]));
//!
//! // Damage is caught.
//! let mut damaged = bytes.clone();
//! damaged[30] ^= 0x01;
//! assert!(from_bytes(&damaged).is_err());
//! println!("{}", loaded.summary());
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

#![no_std]
#![deny(missing_docs)]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod format;
pub mod half;
mod model;
mod random;
#[cfg(feature = "std")]
pub mod shipped;
mod summary;
mod validate;
mod wire;

pub use format::{FORMAT_VERSION, FORMAT_VERSION_F32_ONLY, LoadError, MAGIC, SaveError, from_bytes, to_bytes};
#[cfg(feature = "std")]
pub use format::{load_path, save_path};
pub use model::{
    Activation, BEAMS, COMMAND_DECODER, COMMAND_ENCODER, COMMANDS_PER_FRAME, Dim, JOINT_DECODER, JOINT_ENCODER,
    LASER_DECODER, LASER_ENCODER, Layer, LayerRole, MAX_RANGE_M, Model, ModelKind, Normalisation, SEQUENCE_LENGTH,
    TrainingMetadata, WeightView,
};
pub use validate::ModelError;
pub use wire::ElementType;
