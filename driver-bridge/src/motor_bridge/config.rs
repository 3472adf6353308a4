//! The motor bridge's configuration: every parameter with its unit, default and meaning.
//!
//! Read from TOML (`--config`, by default `/etc/mmae/motor-bridge.toml` if it exists); a key
//! left out keeps its default, an unknown key is an error. `mmae-motor-bridge --print-config`
//! prints the defaults with their meanings.

use serde::{Deserialize, Serialize};

use crate::arcos::ModelSetting;
use crate::link::Endpoint;

/// Everything the motor bridge can be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Serial device of the robot, or `host:port` of MobileSim/AMRISim (`127.0.0.1:8101`).
    pub port: String,
    /// Robot model: `auto` (the subclass the robot reports), `p3dx` or `p3dx-sh` (they differ in
    /// DistConvFactor); a robot that reports another model than a fixed one is refused.
    pub model: ModelSetting,
    /// Serial line rate to connect at, baud (ignored on TCP). ARIA connects at 9600.
    pub baud: u32,
    /// Prefix of the iceoryx2 service names ("" for the standard names).
    pub service_prefix: String,
    /// Period of the output cycle, seconds: velocity commands go out at least this often.
    pub period_s: f64,
    /// Battery voltage below which odometry carries LOW_BATTERY, volts.
    pub low_battery_v: f32,
    /// The robot is a simulator's (MobileSim, AMRISim, the emulator's ARCOS port): ask it for
    /// its laser (181 readings, -90..+90 degrees at 1 degree) and its true pose when the
    /// connection opens, and publish them on `mmae/scan` (flagged SIMULATED) and
    /// `mmae/ground_truth`, so no laser driver is needed.
    pub sim_laser: bool,
    /// Velocity and acceleration limits.
    pub limits: LimitsConfig,
    /// The command watchdog.
    pub watchdog: WatchdogConfig,
    /// Connecting to the robot and keeping the connection.
    pub connection: ConnectionConfig,
}

/// Limits applied to every command before it goes to the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Largest forward or backward velocity sent, m/s (ARIA's absolute maximum for a P3-DX is
    /// 2.2; 0.75 is a safe indoor speed).
    pub max_linear_mps: f64,
    /// Largest rotational velocity sent either way, rad/s (1.745 = 100 deg/s; the P3-DX
    /// maximum is 500 deg/s).
    pub max_angular_rps: f64,
    /// Largest increase of the linear velocity, m/s²; slowing down is never delayed.
    pub max_linear_accel_mps2: f64,
    /// Largest increase of the rotational velocity, rad/s²; slowing down is never delayed.
    pub max_angular_accel_rps2: f64,
}

/// When the bridge stops the robot on its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// A command older than this (by its stamp or by its arrival) stops the robot, seconds.
    pub command_timeout_s: f64,
    /// iceoryx2 node name of the controller; a dead node of this name stops the robot.
    pub controller_node: String,
    /// How often the iceoryx2 node list is checked for a dead controller, seconds.
    pub node_check_period_s: f64,
}

/// Handshake and link timings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConnectionConfig {
    /// Wait for each sync reply, seconds.
    pub sync_timeout_s: f64,
    /// Sync attempts (each from SYNC0) before the link is reopened.
    pub max_sync_attempts: u32,
    /// After closing a robot left open, wait this long without SIPs before syncing, seconds.
    pub close_settle_s: f64,
    /// Wait for the first SIP after OPEN, seconds (OPEN is sent three times at most).
    pub open_timeout_s: f64,
    /// The connection counts as lost after this long without a SIP, seconds.
    pub sip_timeout_s: f64,
    /// First delay before reopening a lost link, seconds; doubles on each failure.
    pub reconnect_initial_s: f64,
    /// Longest delay between attempts to reopen the link, seconds.
    pub reconnect_max_s: f64,
    /// With the robot at rest and nothing to say, a PULSE goes out this often, seconds.
    pub pulse_period_s: f64,
    /// Ask for the CONFIGpac after opening (logged; the subclass is checked against `model`).
    pub request_config: bool,
    /// Enable the motors after opening (off: the bridge only reports odometry).
    pub enable_motors: bool,
    /// Switch a serial line to this rate with HOSTBAUD when the robot's CONFIGpac offers it
    /// (AUTOBAUD), as ARIA's SwitchToBaudRate does: 9600, 19200, 38400, 57600 or 115200; 0 never.
    pub switch_to_baud: u32,
    /// After HOSTBAUD, go back to the old rate if no packet arrives at the new one within this
    /// long, seconds.
    pub switch_baud_timeout_s: f64,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            port: "/dev/ttyS0".into(),
            model: ModelSetting::Auto,
            baud: 9600,
            service_prefix: String::new(),
            period_s: 0.1,
            low_battery_v: 11.5,
            sim_laser: false,
            limits: LimitsConfig::default(),
            watchdog: WatchdogConfig::default(),
            connection: ConnectionConfig::default(),
        }
    }
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            max_linear_mps: 0.75,
            max_angular_rps: 100f64.to_radians(),
            max_linear_accel_mps2: 0.5,
            max_angular_accel_rps2: 2.0,
        }
    }
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.25,
            controller_node: mmae_ipc::node_names::CONTROLLER.into(),
            node_check_period_s: 0.5,
        }
    }
}

impl Default for ConnectionConfig {
    fn default() -> Self {
        Self {
            sync_timeout_s: 0.5,
            max_sync_attempts: 8,
            close_settle_s: 0.3,
            open_timeout_s: 1.0,
            sip_timeout_s: 1.0,
            reconnect_initial_s: 0.2,
            reconnect_max_s: 5.0,
            pulse_period_s: 1.0,
            request_config: true,
            enable_motors: true,
            switch_to_baud: 38400,
            switch_baud_timeout_s: 0.9,
        }
    }
}

/// Errors reading the configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML, an unknown key or a wrong type.
    #[error("motor bridge config: {0}")]
    Parse(String),
    /// A value out of range.
    #[error("motor bridge config: {key} = {value}: {requirement}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
}

impl BridgeConfig {
    /// Parses TOML; keys left out keep their defaults.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// The port as an endpoint.
    pub fn endpoint(&self) -> Result<Endpoint, ConfigError> {
        self.port.parse().map_err(|_| ConfigError::Invalid {
            key: "port",
            value: format!("{:?}", self.port),
            requirement: "must be a serial device path or host:port",
        })
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn check(
            ok: bool,
            key: &'static str,
            value: &dyn std::fmt::Display,
            requirement: &'static str,
        ) -> Result<(), ConfigError> {
            if ok { Ok(()) } else { Err(ConfigError::Invalid { key, value: value.to_string(), requirement }) }
        }
        let positive = |x: f64| x > 0.0 && x.is_finite();
        self.endpoint()?;
        check(self.baud > 0, "baud", &self.baud, "must be positive")?;
        check(
            positive(self.period_s) && self.period_s <= 1.0,
            "period_s",
            &self.period_s,
            "must be in (0, 1] seconds",
        )?;
        check(self.low_battery_v.is_finite(), "low_battery_v", &self.low_battery_v, "must be finite")?;
        let l = &self.limits;
        check(
            positive(l.max_linear_mps) && l.max_linear_mps <= 2.2,
            "limits.max_linear_mps",
            &l.max_linear_mps,
            "must be in (0, 2.2] m/s (the P3-DX maximum)",
        )?;
        check(
            positive(l.max_angular_rps) && l.max_angular_rps <= 500f64.to_radians(),
            "limits.max_angular_rps",
            &l.max_angular_rps,
            "must be in (0, 8.73] rad/s (500 deg/s, the P3-DX maximum)",
        )?;
        check(
            positive(l.max_linear_accel_mps2),
            "limits.max_linear_accel_mps2",
            &l.max_linear_accel_mps2,
            "must be positive",
        )?;
        check(
            positive(l.max_angular_accel_rps2),
            "limits.max_angular_accel_rps2",
            &l.max_angular_accel_rps2,
            "must be positive",
        )?;
        let w = &self.watchdog;
        check(
            positive(w.command_timeout_s) && w.command_timeout_s <= 2.0,
            "watchdog.command_timeout_s",
            &w.command_timeout_s,
            "must be in (0, 2] seconds (the firmware's own watchdog is 2 s)",
        )?;
        check(
            positive(w.node_check_period_s),
            "watchdog.node_check_period_s",
            &w.node_check_period_s,
            "must be positive",
        )?;
        let c = &self.connection;
        for (key, value) in [
            ("connection.sync_timeout_s", c.sync_timeout_s),
            ("connection.close_settle_s", c.close_settle_s),
            ("connection.open_timeout_s", c.open_timeout_s),
            ("connection.sip_timeout_s", c.sip_timeout_s),
            ("connection.reconnect_initial_s", c.reconnect_initial_s),
            ("connection.reconnect_max_s", c.reconnect_max_s),
            ("connection.pulse_period_s", c.pulse_period_s),
            ("connection.switch_baud_timeout_s", c.switch_baud_timeout_s),
        ] {
            check(positive(value), key, &value, "must be a positive number of seconds")?;
        }
        check(c.max_sync_attempts > 0, "connection.max_sync_attempts", &c.max_sync_attempts, "must be at least 1")?;
        check(
            c.switch_to_baud == 0 || crate::arcos::command::id::HOST_BAUD_RATES.contains(&c.switch_to_baud),
            "connection.switch_to_baud",
            &c.switch_to_baud,
            "must be 0 (never) or 9600, 19200, 38400, 57600 or 115200",
        )?;
        check(
            c.pulse_period_s < 2.0,
            "connection.pulse_period_s",
            &c.pulse_period_s,
            "must be below 2 s, or the firmware watchdog stops the robot",
        )?;
        Ok(())
    }

    /// The defaults as commented TOML, one line of meaning per key.
    pub fn documented_defaults() -> String {
        let d = Self::default();
        let (l, w, c) = (d.limits, &d.watchdog, d.connection);
        format!(
            "# mmae-motor-bridge configuration; every key is optional.\n\
             # Serial device of the robot, or host:port of MobileSim/AMRISim (127.0.0.1:8101).\n\
             port = \"{}\"\n\
             # Robot model: auto (the subclass the robot reports), p3dx or p3dx-sh (they differ in\n\
             # DistConvFactor); a robot that reports another model than a fixed one is refused.\n\
             model = \"{}\"\n\
             # Serial line rate to connect at, baud (ignored on TCP).\n\
             baud = {}\n\
             # Prefix of the iceoryx2 service names (empty: the standard names).\n\
             service_prefix = \"{}\"\n\
             # Output cycle, seconds: velocity commands go out at least this often.\n\
             period_s = {}\n\
             # Battery voltage below which odometry carries LOW_BATTERY, volts.\n\
             low_battery_v = {}\n\
             # A simulator's robot (MobileSim, AMRISim): publish its laser on mmae/scan (flagged\n\
             # SIMULATED, 181 beams from -90 to +90 degrees) and its true pose on mmae/ground_truth.\n\
             sim_laser = {}\n\
             \n\
             [limits]\n\
             # Largest linear velocity sent either way, m/s (P3-DX maximum 2.2).\n\
             max_linear_mps = {}\n\
             # Largest rotational velocity sent either way, rad/s (100 deg/s; P3-DX maximum 500 deg/s).\n\
             max_angular_rps = {}\n\
             # Largest increase of the linear velocity, m/s^2; slowing down is never delayed.\n\
             max_linear_accel_mps2 = {}\n\
             # Largest increase of the rotational velocity, rad/s^2; slowing down is never delayed.\n\
             max_angular_accel_rps2 = {}\n\
             \n\
             [watchdog]\n\
             # A command older than this (by stamp or by arrival) stops the robot, seconds.\n\
             command_timeout_s = {}\n\
             # iceoryx2 node name of the controller; a dead node of this name stops the robot.\n\
             controller_node = \"{}\"\n\
             # How often the node list is checked for a dead controller, seconds.\n\
             node_check_period_s = {}\n\
             \n\
             [connection]\n\
             # Wait for each sync reply, seconds.\n\
             sync_timeout_s = {}\n\
             # Sync attempts before the link is reopened.\n\
             max_sync_attempts = {}\n\
             # After closing a robot left open, wait this long without SIPs before syncing, seconds.\n\
             close_settle_s = {}\n\
             # Wait for the first SIP after OPEN, seconds.\n\
             open_timeout_s = {}\n\
             # The connection counts as lost after this long without a SIP, seconds.\n\
             sip_timeout_s = {}\n\
             # First and longest delay before reopening a lost link, seconds (doubling between).\n\
             reconnect_initial_s = {}\n\
             reconnect_max_s = {}\n\
             # With the robot at rest, a PULSE goes out this often, seconds (below 2).\n\
             pulse_period_s = {}\n\
             # Ask for the robot's CONFIGpac after opening.\n\
             request_config = {}\n\
             # Enable the motors after opening (false: odometry only).\n\
             enable_motors = {}\n\
             # Switch a serial line to this rate with HOSTBAUD when the robot offers it (AUTOBAUD):\n\
             # 9600, 19200, 38400, 57600 or 115200; 0 never.\n\
             switch_to_baud = {}\n\
             # Go back to the old rate if no packet comes at the new one within this long, seconds.\n\
             switch_baud_timeout_s = {}\n",
            d.port,
            d.model,
            d.baud,
            d.service_prefix,
            d.period_s,
            d.low_battery_v,
            d.sim_laser,
            l.max_linear_mps,
            l.max_angular_rps,
            l.max_linear_accel_mps2,
            l.max_angular_accel_rps2,
            w.command_timeout_s,
            w.controller_node,
            w.node_check_period_s,
            c.sync_timeout_s,
            c.max_sync_attempts,
            c.close_settle_s,
            c.open_timeout_s,
            c.sip_timeout_s,
            c.reconnect_initial_s,
            c.reconnect_max_s,
            c.pulse_period_s,
            c.request_config,
            c.enable_motors,
            c.switch_to_baud,
            c.switch_baud_timeout_s,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_defaults_name_every_key_and_no_other() {
        let keys = crate::config_keys::assert_documents_every_key(
            &BridgeConfig::default(),
            &BridgeConfig::documented_defaults(),
        );
        // Nested keys are named by their path.
        assert!(keys.contains("sim_laser") && keys.contains("connection.switch_baud_timeout_s"), "{keys:?}");
    }

    #[test]
    fn documented_defaults_parse_to_the_defaults() {
        assert_eq!(BridgeConfig::from_toml(&BridgeConfig::documented_defaults()).unwrap(), BridgeConfig::default());
        let c =
            BridgeConfig::from_toml("model = \"p3dx-sh\"\nport = \"127.0.0.1:8101\"\n[limits]\nmax_linear_mps = 0.4\n")
                .unwrap();
        assert_eq!(c.model, ModelSetting::Fixed(crate::arcos::RobotModel::P3dxSh));
        assert_eq!(BridgeConfig::default().model, ModelSetting::Auto);
        assert_eq!(c.endpoint().unwrap(), Endpoint::Tcp("127.0.0.1:8101".into()));
        assert_eq!(c.limits.max_linear_mps, 0.4);
        assert_eq!(c.limits.max_angular_rps, LimitsConfig::default().max_angular_rps);
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("speed = 1\n", "speed"),
            ("model = \"p3at\"\n", "p3at"),
            ("[limits]\nmax_linear_mps = 3.0\n", "limits.max_linear_mps"),
            ("[watchdog]\ncommand_timeout_s = 0\n", "watchdog.command_timeout_s"),
            ("[connection]\npulse_period_s = 2.5\n", "connection.pulse_period_s"),
            ("[connection]\nswitch_to_baud = 500000\n", "connection.switch_to_baud"),
            ("port = \"\"\n", "port"),
        ] {
            let err = BridgeConfig::from_toml(text).unwrap_err().to_string();
            assert!(err.contains(key), "{text:?}: {err}");
        }
    }
}
