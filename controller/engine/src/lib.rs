//! The realtime inference engine of the corridor-following robot: it runs a trained
//! multimodal (MMAE) or single-modal (SMAE) deep autoencoder on the last five laser scans and
//! returns the velocity command for the motors, allocating nothing after load.
//!
//! # Why no allocation
//!
//! The controller steps every 100 ms in a hard-realtime loop. A heap allocation can take a
//! lock another thread holds, page-fault, or fail; any of these turns a 0.3 ms step into a
//! missed deadline, and a missed deadline leaves the motors on a stale command. So every
//! buffer is allocated once in [`Engine::load`] / [`Engine::from_model`], and
//! [`Engine::push_scan`], [`Engine::push_missing`], [`Engine::step`],
//! [`Engine::step_masked`] and [`Engine::reset`] only write into them (a counting allocator in
//! the tests proves it). The crate is `no_std` with `alloc` for that one-time allocation, so it
//! could run on a microcontroller.
//!
//! # The method
//!
//! The window holds 5 frames, oldest first. A scan enters normalised,
//! `(r - laser_mean) / laser_std` with the model's statistics; a missing frame enters as
//! zeros, the value the network was trained with for missing data. Until five frames have been
//! pushed the older slots are zeros. Per [`Mode`]:
//!
//! - [`Mode::Zci`] (MMAE): all command inputs zero. The command encoder's output is then the
//!   constant `sigmoid(b_c)`, folded into the joint bias at load.
//! - [`Mode::Pgci`] (MMAE): the four commands the engine generated while the older frames
//!   were the newest are fed back (normalised, before any clamping); the newest slot is zero.
//! - [`Mode::Smae`]: laser only.
//!
//! The output is the newest command of the generated sequence (the last two of the ten
//! command outputs), de-normalised, checked for sanity (a non-finite or absurd command becomes
//! a stop and is flagged), and clamped to the [`Limits`].
//!
//! # Only the command path
//!
//! The robot needs one command, so a step computes the laser encoder, the joint encoder, the
//! `C1` rows of the joint decoder that feed the command decoder and the two outputs of the
//! newest command, and nothing else. The laser decoder runs only when the [`Confidence`]
//! measure is on: the mean squared laser reconstruction error over the frames present; above
//! its threshold the linear velocity is scaled down (see [`Confidence`]) and
//! [`Output::low_confidence`] is set. [`calibrate`] collects that error over recorded scans to
//! choose the threshold.
//!
//! # Kernels
//!
//! The step streams its weights once, so its time is the time to read them from memory. At
//! load the weights are rearranged into the layout the kernels read (rows padded to 16
//! columns, 64-byte aligned, the command path's rows contiguous) and optionally rounded to
//! half precision ([`Precision::F16`]), which halves the bytes. The matrix-vector kernels
//! work in 16-lane chunks; an AVX2 + FMA (+ F16C) version is chosen at load when `cpuid` says
//! the CPU has those (detected without `std`), otherwise a portable one that the compiler
//! vectorises for the target ([`KernelChoice`]). Both are tested against each other and
//! against the training crate's forward pass.
//!
//! # Example
//!
//! ```
//! use mmae_engine::{Confidence, Engine, EngineConfig, Mode, Precision};
//! use mmae_weights::{Model, ModelKind, to_bytes};
//!
//! // A small random MMAE stands in for a trained weights file.
//! let bytes = to_bytes(&Model::random(ModelKind::Mmae, false, (64, 8, 32), 1))?;
//! let config = EngineConfig::new(Mode::Pgci)
//!     .with_precision(Precision::F16)
//!     .with_confidence(Confidence { threshold: 1.5, min_linear_scale: 0.2 });
//! let mut engine = Engine::load(&bytes, config)?; // every allocation happens here
//!
//! let corridor = [1.2f32; mmae_engine::BEAMS];
//! for _ in 0..4 {
//!     engine.push_scan(&corridor)?;
//!     engine.step();
//! }
//! engine.push_missing(); // a lost scan enters as zeros
//! let out = engine.step();
//! assert!((0.0..=0.45).contains(&out.linear_mps));
//! assert!((-1.0..=1.0).contains(&out.angular_rps));
//! assert!(out.confidence.is_some());
//! println!("v = {:.3} m/s, w = {:.3} rad/s, {out:?}", out.linear_mps, out.angular_rps);
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
//!
//! # Features
//!
//! `std` (default) adds [`Engine::load_path`]. Without it the crate and its dependencies use
//! only `core` and `alloc`.
//!
//! `batch` adds `BatchEngine`, for evaluation: one network and a window per robot, stepping a
//! list of robots with one pass over the weights (a matrix-matrix product instead of one
//! matrix-vector product per robot), each robot's output bit for bit that of its own
//! [`Engine`]. It is off by default, so the realtime build holds only the one-window engine.

#![no_std]
#![deny(missing_docs)]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "batch")]
mod batch;
mod buf;
pub mod calibrate;
mod config;
mod cpu;
mod engine;
mod error;
pub mod f16;
mod kernels;
mod math;
mod window;

#[cfg(feature = "batch")]
pub use batch::{BatchEngine, OneThread, Parallel};
pub use config::{Avx2Cpu, Confidence, ConfigError, EngineConfig, Kernel, KernelChoice, Limits, Mode, Precision};
pub use engine::{BEAMS, COMMAND_LEN, Engine, FRAMES, LASER_LEN, Output};
pub use error::{CalibrateError, EngineError, ScanError};

/// Whether this CPU can run [`Kernel::Avx2`] (AVX2, FMA and F16C, with OS support); see
/// [`Avx2Cpu::detect`].
pub fn avx2_available() -> bool {
    cpu::avx2_fma_f16c()
}
