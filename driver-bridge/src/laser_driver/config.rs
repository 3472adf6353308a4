//! The laser driver's configuration: every parameter with its unit, default and meaning.
//!
//! The daemon reads it from a TOML file (`--config`, by default
//! `/etc/mmae/laser-driver.toml` if it exists); a key left out keeps its default, an unknown key
//! is an error. Command-line options override the file. `mmae-laser-driver --print-config`
//! prints the defaults with their meanings.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::lms200::{BaudRate, Units};

/// Everything the laser driver can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaserDriverConfig {
    /// Serial device of the scanner (or `host:port` of a serial server).
    pub port: String,
    /// Line rate to run at, baud: 9600, 19200, 38400 or 500000 (RS-422 only).
    pub baud: u32,
    /// Unit of the scanner's values: "mm" (to 8.18 m, 1 mm steps) or "cm" (to 81.8 m).
    pub units: Units,
    /// How long to wait for the reply to a request, seconds.
    pub reply_timeout_s: f64,
    /// How long to wait for the reply to an operating-mode change, seconds.
    pub mode_switch_timeout_s: f64,
    /// How long to wait for the reply to a configuration write, seconds.
    pub config_timeout_s: f64,
    /// Times a request is sent before the scanner counts as not answering.
    pub attempts: u32,
    /// Pause after a rate change before the next request, seconds.
    pub baud_settle_s: f64,
    /// No scan for this long while streaming counts as a lost scanner, seconds.
    pub scan_timeout_s: f64,
    /// First wait before reopening a lost scanner, seconds; doubles per failure.
    pub reconnect_initial_s: f64,
    /// Longest wait before reopening a lost scanner, seconds.
    pub reconnect_max_s: f64,
    /// How long one read of the serial line waits, seconds.
    pub read_timeout_s: f64,
    /// Period of the status report, seconds.
    pub status_period_s: f64,
    /// On shutdown, stop continuous output and return the scanner to 9600 baud.
    pub restore_on_exit: bool,
    /// Prefix of the iceoryx2 service names ("" for the standard names).
    pub service_prefix: String,
}

impl Default for LaserDriverConfig {
    fn default() -> Self {
        Self {
            port: "/dev/ttyUSB0".into(),
            baud: 38400,
            units: Units::Mm,
            reply_timeout_s: 1.0,
            mode_switch_timeout_s: 3.0,
            config_timeout_s: 15.0,
            attempts: 3,
            baud_settle_s: 0.25,
            scan_timeout_s: 1.0,
            reconnect_initial_s: 0.25,
            reconnect_max_s: 4.0,
            read_timeout_s: 0.02,
            status_period_s: 1.0,
            restore_on_exit: true,
            service_prefix: String::new(),
        }
    }
}

/// Errors reading the configuration, naming the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML, an unknown key or a wrong type.
    #[error("laser driver config: {0}")]
    Parse(String),
    /// A value out of range.
    #[error("laser driver config: {key} = {value}: {requirement}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
}

impl LaserDriverConfig {
    /// Parses TOML; keys left out keep their defaults.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// The configured rate.
    pub fn baud_rate(&self) -> Result<BaudRate, ConfigError> {
        BaudRate::from_bits_per_second(self.baud).ok_or(ConfigError::Invalid {
            key: "baud",
            value: self.baud.to_string(),
            requirement: "must be 9600, 19200, 38400 or 500000",
        })
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.baud_rate()?;
        let positive = [
            ("reply_timeout_s", self.reply_timeout_s),
            ("mode_switch_timeout_s", self.mode_switch_timeout_s),
            ("config_timeout_s", self.config_timeout_s),
            ("scan_timeout_s", self.scan_timeout_s),
            ("reconnect_initial_s", self.reconnect_initial_s),
            ("reconnect_max_s", self.reconnect_max_s),
            ("read_timeout_s", self.read_timeout_s),
            ("status_period_s", self.status_period_s),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0 && value <= 3600.0) {
                return Err(ConfigError::Invalid {
                    key,
                    value: value.to_string(),
                    requirement: "must be a positive number of seconds, at most 3600",
                });
            }
        }
        if !(self.baud_settle_s.is_finite() && (0.0..=10.0).contains(&self.baud_settle_s)) {
            return Err(ConfigError::Invalid {
                key: "baud_settle_s",
                value: self.baud_settle_s.to_string(),
                requirement: "must be 0 to 10 seconds",
            });
        }
        if self.reconnect_max_s < self.reconnect_initial_s {
            return Err(ConfigError::Invalid {
                key: "reconnect_max_s",
                value: self.reconnect_max_s.to_string(),
                requirement: "must be at least reconnect_initial_s",
            });
        }
        if !(1..=10).contains(&self.attempts) {
            return Err(ConfigError::Invalid {
                key: "attempts",
                value: self.attempts.to_string(),
                requirement: "must be 1 to 10",
            });
        }
        if self.port.is_empty() {
            return Err(ConfigError::Invalid { key: "port", value: "\"\"".into(), requirement: "must name a device" });
        }
        Ok(())
    }

    /// A duration from seconds already validated.
    pub(crate) fn duration(seconds: f64) -> Duration {
        Duration::from_secs_f64(seconds.max(0.0))
    }

    /// The defaults as commented TOML, one line of meaning per key.
    pub fn documented_defaults() -> String {
        let d = Self::default();
        format!(
            "# mmae-laser-driver configuration; every key is optional.\n\
             # Serial device of the SICK LMS200 (or host:port of a serial server).\n\
             port = \"{}\"\n\
             # Line rate to run at, baud: 9600, 19200, 38400 (181 values at about 10 Hz) or 500000 (RS-422).\n\
             baud = {}\n\
             # Unit of the scanner's values: \"mm\" (to 8.18 m) or \"cm\" (to 81.8 m).\n\
             units = \"{}\"\n\
             # How long to wait for the reply to a request, seconds.\n\
             reply_timeout_s = {}\n\
             # How long to wait for the reply to an operating-mode change, seconds.\n\
             mode_switch_timeout_s = {}\n\
             # How long to wait for the reply to a configuration write, seconds.\n\
             config_timeout_s = {}\n\
             # Times a request is sent before the scanner counts as not answering.\n\
             attempts = {}\n\
             # Pause after a rate change before the next request, seconds.\n\
             baud_settle_s = {}\n\
             # No scan for this long while streaming counts as a lost scanner, seconds.\n\
             scan_timeout_s = {}\n\
             # First and longest wait before reopening a lost scanner, seconds (doubling in between).\n\
             reconnect_initial_s = {}\n\
             reconnect_max_s = {}\n\
             # How long one read of the serial line waits, seconds.\n\
             read_timeout_s = {}\n\
             # Period of the status report, seconds.\n\
             status_period_s = {}\n\
             # On shutdown, stop continuous output and return the scanner to 9600 baud.\n\
             restore_on_exit = {}\n\
             # Prefix of the iceoryx2 service names (empty: the standard names).\n\
             service_prefix = \"{}\"\n",
            d.port,
            d.baud,
            d.units,
            d.reply_timeout_s,
            d.mode_switch_timeout_s,
            d.config_timeout_s,
            d.attempts,
            d.baud_settle_s,
            d.scan_timeout_s,
            d.reconnect_initial_s,
            d.reconnect_max_s,
            d.read_timeout_s,
            d.status_period_s,
            d.restore_on_exit,
            d.service_prefix,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_defaults_name_every_key_and_no_other() {
        let keys = crate::config_keys::assert_documents_every_key(
            &LaserDriverConfig::default(),
            &LaserDriverConfig::documented_defaults(),
        );
        assert!(keys.contains("port") && keys.contains("service_prefix"), "{keys:?}");
    }

    #[test]
    fn documented_defaults_parse_to_the_defaults() {
        assert_eq!(
            LaserDriverConfig::from_toml(&LaserDriverConfig::documented_defaults()).unwrap(),
            LaserDriverConfig::default()
        );
        let c = LaserDriverConfig::from_toml("baud = 500000\nunits = \"cm\"\n").unwrap();
        assert_eq!(c.baud_rate().unwrap(), BaudRate::B500k);
        assert_eq!(c.units, Units::Cm);
        assert!(LaserDriverConfig::from_toml("baud = 57600\n").unwrap_err().to_string().contains("baud"));
        assert!(LaserDriverConfig::from_toml("units = \"m\"\n").is_err());
        assert!(LaserDriverConfig::from_toml("speed = 1\n").unwrap_err().to_string().contains("speed"));
        assert!(
            LaserDriverConfig::from_toml("scan_timeout_s = 0\n").unwrap_err().to_string().contains("scan_timeout_s")
        );
        assert!(
            LaserDriverConfig::from_toml("reconnect_max_s = 0.1\n")
                .unwrap_err()
                .to_string()
                .contains("reconnect_max_s")
        );
    }
}
