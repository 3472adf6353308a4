//! # mmae-train
//!
//! Trains the multimodal deep autoencoders of Sergeant et al. (ACRA 2015) from recorded data
//! sets: normalised 5-frame windows ([`data`]), Gaussian-Bernoulli and binary RBMs pretrained
//! by persistent contrastive divergence ([`rbm`]), and the MMAE and SMAE autoencoders
//! fine-tuned with dropout ([`autoencoder`]).
#![deny(missing_docs)]

pub mod autoencoder;
pub mod config;
pub mod data;
pub mod export;
pub mod finetune;
pub mod matrix;
pub mod offline;
pub mod pipeline;
pub mod plot;
pub mod pretrain;
pub mod rbm;
