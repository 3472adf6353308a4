//! The controller's configuration: every parameter with its unit, default and meaning.
//!
//! The daemon reads it from a TOML file (`--config`, by default
//! `/etc/mmae/controller.toml` if it exists); any key left out keeps its default, an unknown key
//! is an error. `mmae-controller --print-config` prints the defaults with their meanings.

use crate::policy::DropoutConfig;
use crate::safety::SafetyConfig;
use serde::{Deserialize, Serialize};

/// Everything the controller can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The network's frame period in seconds (it was trained at 10 Hz): a missing frame stands
    /// for this long, so missing frames are entered this far apart.
    pub period_s: f64,
    /// A fresh scan steps the network as soon as it arrives once its stamp is at least this
    /// long after the stamp of the scan used at the previous step, in seconds.
    pub min_frame_spacing_s: f64,
    /// A frame is missing when no scan arrived this long after the previous frame, in seconds;
    /// the network then steps with the missing frame.
    pub frame_deadline_s: f64,
    /// A scan stamped further than this in the future is refused, in seconds.
    pub max_future_stamp_s: f64,
    /// A scan older than this when the network steps with it counts as missing, in seconds.
    /// A scan's stamp is when the LMS200 measured it; at 38400 baud its telegram takes 97 ms
    /// on the line, and a scan that came too soon after the previous frame waits for the frame
    /// deadline.
    pub stale_after_s: f64,
    /// A scan with more than this fraction of beams with no measurement (NaN, out of range; a
    /// beam with no return, +inf, is free space and does not count) counts as missing (0..1).
    /// A scan with a negative range is refused outright.
    pub max_invalid_fraction: f32,
    /// Frame-dropout thresholds.
    pub dropout: DropoutConfig,
    /// The safety governor (on by default; the paper's experiments ran without it).
    pub safety: SafetyConfig,
    /// Slowest linear velocity sent, m/s (the P3-DX data sets never reverse).
    pub min_linear_mps: f32,
    /// Fastest linear velocity sent, m/s.
    pub max_linear_mps: f32,
    /// Largest angular velocity sent either way, rad/s.
    pub max_angular_rps: f32,
    /// Laser reconstruction error above which the linear velocity is scaled down (normalised
    /// units squared; 0 turns the confidence measure off).
    pub confidence_threshold: f32,
    /// Lowest factor the linear velocity is scaled by at low confidence (0..1).
    pub confidence_min_linear_scale: f32,
    /// Prefix of the iceoryx2 service names ("" for the standard names).
    pub service_prefix: String,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            period_s: 0.1,
            min_frame_spacing_s: 0.09,
            frame_deadline_s: 0.15,
            max_future_stamp_s: 0.05,
            stale_after_s: 0.25,
            max_invalid_fraction: 0.2,
            dropout: DropoutConfig::default(),
            safety: SafetyConfig::default(),
            min_linear_mps: 0.0,
            max_linear_mps: 0.45,
            max_angular_rps: 1.0,
            confidence_threshold: 0.0,
            confidence_min_linear_scale: 0.3,
            service_prefix: String::new(),
        }
    }
}

/// The least period or duration the configuration accepts, seconds (1 ms).
pub const MIN_DURATION_S: f64 = 0.001;

/// Errors reading the configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML, an unknown key or a wrong type.
    #[error("controller config: {0}")]
    Parse(String),
    /// A value out of range.
    #[error("controller config: {key} = {value}: {requirement}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
}

impl ControllerConfig {
    /// Parses TOML; keys left out keep their defaults.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// The engine configuration this controller configuration runs `mode` at `precision` with:
    /// its velocity limits, and the confidence measure when `confidence_threshold` is above 0.
    /// The daemon and the evaluation (`mmae eval`) both build their engines through it, so the
    /// evaluation measures what the robot runs.
    pub fn engine_config(
        &self,
        mode: mmae_engine::Mode,
        precision: mmae_engine::Precision,
    ) -> mmae_engine::EngineConfig {
        let config = mmae_engine::EngineConfig::new(mode).with_precision(precision).with_limits(mmae_engine::Limits {
            linear_min_mps: self.min_linear_mps,
            linear_max_mps: self.max_linear_mps,
            angular_max_rps: self.max_angular_rps,
            ..mmae_engine::Limits::default()
        });
        if self.confidence_threshold > 0.0 {
            config.with_confidence(mmae_engine::Confidence {
                threshold: self.confidence_threshold,
                min_linear_scale: self.confidence_min_linear_scale,
            })
        } else {
            config
        }
    }

    /// Checks every value's range; an error names the key. Every period and duration is finite
    /// and at least [`MIN_DURATION_S`] (the frame deadline above the period), except
    /// `max_future_stamp_s`, a tolerance that may be 0.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, value: &dyn std::fmt::Display, requirement| {
            Err(ConfigError::Invalid { key, value: value.to_string(), requirement })
        };
        if !(self.min_frame_spacing_s >= MIN_DURATION_S && self.min_frame_spacing_s <= 10.0) {
            return bad("min_frame_spacing_s", &self.min_frame_spacing_s, "must be in [0.001, 10] seconds");
        }
        if !(self.period_s >= self.min_frame_spacing_s && self.period_s <= 10.0) {
            return bad("period_s", &self.period_s, "must be in [min_frame_spacing_s, 10] seconds");
        }
        if !(self.frame_deadline_s > self.period_s && self.frame_deadline_s <= 10.0) {
            return bad("frame_deadline_s", &self.frame_deadline_s, "must be above period_s and at most 10 seconds");
        }
        if !(self.max_future_stamp_s >= 0.0 && self.max_future_stamp_s <= 10.0) {
            return bad("max_future_stamp_s", &self.max_future_stamp_s, "must be in [0, 10] seconds");
        }
        if !(self.stale_after_s >= MIN_DURATION_S && self.stale_after_s <= 60.0) {
            return bad("stale_after_s", &self.stale_after_s, "must be in [0.001, 60] seconds");
        }
        if !(0.0..=1.0).contains(&self.max_invalid_fraction) {
            return bad("max_invalid_fraction", &self.max_invalid_fraction, "must be in 0..1");
        }
        if self.dropout.max_missing_in_window >= crate::policy::WINDOW {
            return bad("dropout.max_missing_in_window", &self.dropout.max_missing_in_window, "must be below 5");
        }
        if !(self.min_linear_mps <= self.max_linear_mps && self.max_linear_mps.is_finite()) {
            return bad("max_linear_mps", &self.max_linear_mps, "must be finite and >= min_linear_mps");
        }
        if !(self.max_angular_rps >= 0.0 && self.max_angular_rps.is_finite()) {
            return bad("max_angular_rps", &self.max_angular_rps, "must be finite and >= 0");
        }
        if !(self.confidence_threshold >= 0.0) {
            return bad("confidence_threshold", &self.confidence_threshold, "must be >= 0");
        }
        if !(0.0..=1.0).contains(&self.confidence_min_linear_scale) {
            return bad("confidence_min_linear_scale", &self.confidence_min_linear_scale, "must be in 0..1");
        }
        if let Err((key, value, requirement)) = self.safety.validate() {
            return bad(key, &value, requirement);
        }
        Ok(())
    }

    /// The defaults as commented TOML, one line of meaning per key.
    pub fn documented_defaults() -> String {
        let d = Self::default();
        format!(
            "# mmae-controller configuration; every key is optional.\n\
             # The network's frame period, seconds (it was trained at 10 Hz); a missing frame\n\
             # stands for this long.\n\
             period_s = {}\n\
             # A fresh scan steps the network as soon as it arrives once its stamp is this long\n\
             # after the stamp of the scan used at the previous step, seconds.\n\
             min_frame_spacing_s = {}\n\
             # A frame is missing when no scan arrived this long after the previous frame,\n\
             # seconds; the network then steps with the missing frame.\n\
             frame_deadline_s = {}\n\
             # A scan stamped further than this in the future is refused, seconds.\n\
             max_future_stamp_s = {}\n\
             # A scan older than this when the network steps with it counts as missing, seconds\n\
             # (at 38400 baud a scan spends 97 ms on the line before it arrives).\n\
             stale_after_s = {}\n\
             # A scan with more than this fraction of beams with no measurement (NaN, out of\n\
             # range; a beam with no return, +inf, is free space) counts as missing (0..1).\n\
             max_invalid_fraction = {}\n\
             # Slowest and fastest linear velocity sent, m/s.\n\
             min_linear_mps = {}\n\
             max_linear_mps = {}\n\
             # Largest angular velocity sent either way, rad/s.\n\
             max_angular_rps = {}\n\
             # Laser reconstruction error above which the speed is scaled down (0 = off).\n\
             confidence_threshold = {}\n\
             # Lowest factor the linear velocity is scaled by at low confidence (0..1).\n\
             confidence_min_linear_scale = {}\n\
             # Prefix of the iceoryx2 service names (empty: the standard names).\n\
             service_prefix = \"{}\"\n\
             \n\
             [dropout]\n\
             # More missing frames than this in the 5-frame window stop the robot.\n\
             max_missing_in_window = {}\n\
             # The newest frame missing more often than this in a row stops the robot.\n\
             max_newest_missing_in_a_row = {}\n\
             \n\
             [safety]\n\
             # The safety governor: the linear velocity is lowered so that the robot could stop\n\
             # before the nearest laser return in its path, and a turn on the spot so that its\n\
             # tail clears the returns it passed (the command is flagged SAFETY_LIMITED).\n\
             enabled = {}\n\
             # The deceleration the robot brakes at, m/s^2, and a turn stops at, rad/s^2 (the\n\
             # P3-DX firmware's defaults, 300 mm/s^2 and 100 deg/s^2).\n\
             deceleration_mps2 = {}\n\
             angular_deceleration_rps2 = {}\n\
             # How long a command holds before braking starts, seconds.\n\
             reaction_s = {}\n\
             # Room kept ahead of the stopped robot, and beside and behind it on its path, metres.\n\
             margin_m = {}\n\
             side_margin_m = {}\n\
             # The footprint about the axle and the laser's place ahead of it, metres (ARIA's\n\
             # p3dx.p: RobotLengthFront, RobotLengthRear, RobotWidth, LaserX).\n\
             length_front_m = {}\n\
             length_rear_m = {}\n\
             width_m = {}\n\
             laser_ahead_m = {}\n",
            d.period_s,
            d.min_frame_spacing_s,
            d.frame_deadline_s,
            d.max_future_stamp_s,
            d.stale_after_s,
            d.max_invalid_fraction,
            d.min_linear_mps,
            d.max_linear_mps,
            d.max_angular_rps,
            d.confidence_threshold,
            d.confidence_min_linear_scale,
            d.service_prefix,
            d.dropout.max_missing_in_window,
            d.dropout.max_newest_missing_in_a_row,
            d.safety.enabled,
            d.safety.deceleration_mps2,
            d.safety.angular_deceleration_rps2,
            d.safety.reaction_s,
            d.safety.margin_m,
            d.safety.side_margin_m,
            d.safety.length_front_m,
            d.safety.length_rear_m,
            d.safety.width_m,
            d.safety.laser_ahead_m,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    /// Every key of `table` as a dotted path (`dropout.max_missing_in_window`); a table is no key.
    fn key_paths(table: &toml::Table) -> BTreeSet<String> {
        let mut keys = BTreeSet::new();
        for (key, value) in table {
            match value {
                toml::Value::Table(t) => keys.extend(key_paths(t).into_iter().map(|k| format!("{key}.{k}"))),
                _ => _ = keys.insert(key.clone()),
            }
        }
        keys
    }

    /// `serde(default)` fills in a key the documentation leaves out, so parsing the documented
    /// defaults back cannot tell; comparing the key sets can.
    #[test]
    fn the_documented_defaults_name_every_key_and_no_other() {
        let Ok(toml::Value::Table(config)) = toml::Value::try_from(ControllerConfig::default()) else {
            panic!("the configuration does not serialize to a TOML table");
        };
        let config = key_paths(&config);
        let documented = key_paths(&ControllerConfig::documented_defaults().parse::<toml::Table>().unwrap());
        let undocumented: Vec<_> = config.difference(&documented).collect();
        let unknown: Vec<_> = documented.difference(&config).collect();
        assert!(undocumented.is_empty() && unknown.is_empty(), "undocumented: {undocumented:?}, unknown: {unknown:?}");
        // Nested keys are named by their path.
        assert!(config.contains("period_s") && config.contains("dropout.max_newest_missing_in_a_row"), "{config:?}");
    }

    #[test]
    fn documented_defaults_parse_to_the_defaults() {
        assert_eq!(
            ControllerConfig::from_toml(&ControllerConfig::documented_defaults()).unwrap(),
            ControllerConfig::default()
        );
        let c = ControllerConfig::from_toml("max_linear_mps = 0.3\n[dropout]\nmax_missing_in_window = 1\n").unwrap();
        assert_eq!(c.max_linear_mps, 0.3);
        assert_eq!(c.dropout.max_missing_in_window, 1);
        assert_eq!(c.dropout.max_newest_missing_in_a_row, 1);
        assert!(ControllerConfig::from_toml("speed = 1\n").unwrap_err().to_string().contains("speed"));
        assert!(ControllerConfig::from_toml("period_s = -1\n").unwrap_err().to_string().contains("period_s"));
    }

    #[test]
    fn every_period_and_duration_is_range_checked_and_the_error_names_the_key() {
        let durations = ["period_s", "min_frame_spacing_s", "frame_deadline_s", "stale_after_s"];
        for key in durations {
            for value in ["1e-10", "0.0", "-1.0", "nan", "inf", "-inf", "1e9"] {
                let text = format!("{key} = {value}\n");
                let err = ControllerConfig::from_toml(&text).expect_err(&text).to_string();
                assert!(err.contains(&format!("{key} = ")), "{text}: {err}");
            }
        }
        for value in ["-1e-10", "nan", "inf", "1e9"] {
            let text = format!("max_future_stamp_s = {value}\n");
            let err = ControllerConfig::from_toml(&text).expect_err(&text).to_string();
            assert!(err.contains("max_future_stamp_s = "), "{text}: {err}");
        }
        // The least accepted: 1 ms everywhere (the deadline above the period), no future stamp.
        let least = "period_s = 0.001\nmin_frame_spacing_s = 0.001\nframe_deadline_s = 0.002\n\
                     stale_after_s = 0.001\nmax_future_stamp_s = 0.0\n";
        ControllerConfig::from_toml(least).unwrap();
    }
}
