//! Every hyperparameter of training, with the paper's values as defaults.
//!
//! A config file is TOML; any key left out keeps its default, and an unknown key is an error.
//! `mmae train --print-config` prints the whole default config.

use crate::rbm::PcdConfig;
use serde::{Deserialize, Serialize};

/// The whole training configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of every random choice (initial weights, chains, shuffles, dropout masks).
    pub seed: u64,
    /// Threads for matrix products (0: all cores).
    pub threads: usize,
    /// Fraction of each data set held out, as one contiguous block at its end, for validation.
    pub validation_fraction: f64,
    /// Gaussian-Bernoulli RBM on laser windows (905 visible).
    pub laser_rbm: RbmStage,
    /// Gaussian-Bernoulli RBM on command windows (10 visible).
    pub command_rbm: RbmStage,
    /// Binary RBM on the concatenated posteriors of the two.
    pub joint_rbm: RbmStage,
    /// Fine-tuning of the autoencoders.
    pub finetune: Finetune,
}

/// One RBM's size, PCD settings and stopping rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbmStage {
    /// Hidden units.
    pub hidden: usize,
    /// PCD settings.
    pub pcd: PcdConfig,
    /// Most epochs.
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation reconstruction error.
    pub patience: usize,
}

/// Fine-tuning settings, shared by the MMAE, the SMAE and the frame-dropout model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Finetune {
    /// Learning rate of the first epoch.
    pub learning_rate: f32,
    /// Learning rate of the last epoch (decayed geometrically in between).
    pub learning_rate_end: f32,
    /// Momentum of SGD.
    pub momentum: f32,
    /// Minibatch size.
    pub batch_size: usize,
    /// Probability of keeping each input feature (kept features are scaled by its inverse).
    pub keep_probability: f32,
    /// Train the MMAE on the data three times: complete, laser zeroed, command zeroed.
    pub mode_dropout: bool,
    /// Probability of zeroing each whole laser frame of the input, for the frame-dropout model.
    pub frame_dropout_probability: f32,
    /// Probability that a training window's laser input gets Gaussian range noise; its target
    /// stays the clean window, so the model learns to see through noise (0: never).
    pub laser_noise_probability: f32,
    /// Largest standard deviation of that noise in metres; each noisy window draws its own
    /// uniformly from 0 to this.
    pub laser_noise_sigma_m: f32,
    /// Weight of the command error against the laser error in the loss.
    pub command_weight: f32,
    /// Most epochs.
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation command error.
    pub patience: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        let stage = |hidden, lr| RbmStage { hidden, pcd: PcdConfig::paper(lr), max_epochs: 30, patience: 4 };
        Self {
            seed: 1,
            threads: 0,
            validation_fraction: 0.17,
            laser_rbm: stage(1358, 1e-3),
            command_rbm: stage(30, 1e-2),
            joint_rbm: stage(2082, 1e-3),
            finetune: Finetune {
                learning_rate: 1e-3,
                learning_rate_end: 1e-4,
                momentum: 0.9,
                batch_size: 100,
                keep_probability: 0.5,
                mode_dropout: true,
                frame_dropout_probability: 0.2,
                laser_noise_probability: 0.0,
                laser_noise_sigma_m: 0.0,
                command_weight: 10.0,
                max_epochs: 30,
                patience: 5,
            },
        }
    }
}

/// Errors reading a config.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not valid TOML, an unknown key or a value of the wrong type.
    #[error("training config: {0}")]
    Parse(String),
    /// A value out of its range.
    #[error("training config: {key} = {value}: {requirement}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// The value given.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
}

impl TrainConfig {
    /// Parses TOML text; keys left out keep their defaults.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let user: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let mut merged = toml::Table::try_from(Self::default()).map_err(|e| ConfigError::Parse(e.to_string()))?;
        merge(&mut merged, user);
        let config: Self =
            toml::Value::Table(merged).try_into().map_err(|e: toml::de::Error| ConfigError::Parse(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// The config as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the config serialises")
    }

    /// Checks the ranges of the values.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, value: &dyn std::fmt::Display, requirement| {
            Err(ConfigError::Invalid { key, value: value.to_string(), requirement })
        };
        if !(0.0..0.9).contains(&self.validation_fraction) {
            return bad("validation_fraction", &self.validation_fraction, "must be in 0..0.9");
        }
        for (key, s) in
            [("laser_rbm", &self.laser_rbm), ("command_rbm", &self.command_rbm), ("joint_rbm", &self.joint_rbm)]
        {
            if s.hidden == 0 || s.pcd.batch_size == 0 || s.pcd.chains == 0 {
                return bad(key, &"hidden/batch_size/chains", "hidden, pcd.batch_size and pcd.chains must be positive");
            }
            if !(s.pcd.learning_rate > 0.0 && s.pcd.learning_rate.is_finite()) {
                return bad(key, &s.pcd.learning_rate, "pcd.learning_rate must be positive");
            }
        }
        let f = &self.finetune;
        if !(f.keep_probability > 0.0 && f.keep_probability <= 1.0) {
            return bad("finetune.keep_probability", &f.keep_probability, "must be in (0, 1]");
        }
        if !(0.0..1.0).contains(&f.frame_dropout_probability) {
            return bad("finetune.frame_dropout_probability", &f.frame_dropout_probability, "must be in [0, 1)");
        }
        if !(0.0..=1.0).contains(&f.laser_noise_probability) {
            return bad("finetune.laser_noise_probability", &f.laser_noise_probability, "must be in [0, 1]");
        }
        if !(f.laser_noise_sigma_m >= 0.0 && f.laser_noise_sigma_m.is_finite()) {
            return bad("finetune.laser_noise_sigma_m", &f.laser_noise_sigma_m, "must be finite and non-negative");
        }
        if f.batch_size == 0 || !(f.learning_rate > 0.0) || !(f.learning_rate_end > 0.0) {
            return bad("finetune", &"batch_size/learning_rate", "batch_size and the learning rates must be positive");
        }
        Ok(())
    }

    /// The config as (key, value) text pairs, for the weights file's metadata.
    pub fn as_pairs(&self) -> Vec<(String, String)> {
        fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<(String, String)>) {
            for (k, v) in table {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                match v {
                    toml::Value::Table(t) => walk(&key, t, out),
                    other => out.push((key, other.to_string())),
                }
            }
        }
        let table = toml::Table::try_from(self).expect("the config serialises");
        let mut out = Vec::new();
        walk("", &table, &mut out);
        out
    }
}

/// Overlays `user` onto `base`, table by table.
fn merge(base: &mut toml::Table, user: toml::Table) {
    for (k, v) in user {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => merge(b, u),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_config_keeps_defaults_and_unknown_keys_fail() {
        let c = TrainConfig::from_toml("seed = 9\n[laser_rbm]\nhidden = 64\n[laser_rbm.pcd]\nchains = 10\n").unwrap();
        assert_eq!(c.seed, 9);
        assert_eq!(c.laser_rbm.hidden, 64);
        assert_eq!(c.laser_rbm.pcd.chains, 10);
        assert_eq!(c.laser_rbm.pcd.learning_rate, 1e-3);
        assert_eq!(c.command_rbm.pcd.learning_rate, 1e-2);
        let err = TrainConfig::from_toml("[finetune]\nlearning_rat = 1\n").unwrap_err().to_string();
        assert!(err.contains("learning_rat"), "{err}");
        let err = TrainConfig::from_toml("[finetune]\nkeep_probability = 0\n").unwrap_err().to_string();
        assert!(err.contains("keep_probability"), "{err}");
        let err = TrainConfig::from_toml("[finetune]\nlaser_noise_sigma_m = -1\n").unwrap_err().to_string();
        assert!(err.contains("laser_noise_sigma_m"), "{err}");
        assert_eq!(TrainConfig::from_toml(&TrainConfig::default().to_toml()).unwrap(), TrainConfig::default());
        assert!(TrainConfig::default().as_pairs().iter().any(|(k, v)| k == "joint_rbm.hidden" && v == "2082"));
    }
}
