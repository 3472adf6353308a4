//! Robot models and their conversion factors between ARCOS units and SI.
//!
//! The factors are those of ARIA's parameter files `p3dx.p` and `p3dx-sh.p` and the matching
//! built-in classes `ArRobotP3DX` and `ArRobotP3DXSH` (`ArRobotTypes.cpp`), with the defaults of
//! `ArRobotParams` for the ones they do not set. The two models differ in DistConvFactor: a
//! controller that reports itself as `p3dx` counts positions in 0.485 mm units, one that reports
//! `p3dx-sh` in millimetres.

use core::fmt;
use core::str::FromStr;

use serde::{Deserialize, Serialize};

/// A Pioneer model the bridge can drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RobotModel {
    /// Pioneer 3-DX with the original controller (`p3dx`).
    #[serde(rename = "p3dx")]
    P3dx,
    /// Pioneer 3-DX with the SH controller (`p3dx-sh`).
    #[serde(rename = "p3dx-sh")]
    P3dxSh,
}

/// Conversion factors of one model, named as in ARIA's parameter files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConversionFactors {
    /// Radians per angle unit (2π/4096).
    pub angle_conv_factor: f64,
    /// Millimetres per position unit.
    pub dist_conv_factor: f64,
    /// mm/s per wheel velocity unit.
    pub vel_conv_factor: f64,
    /// Millimetres per sonar range unit.
    pub range_conv_factor: f64,
    /// Ratio of angular velocity to wheel velocity difference: ω [rad/s] = (R − L) [mm/s] ×
    /// DiffConvFactor / 2 (ARIA computes the rotational velocity so when a SIP has none).
    pub diff_conv_factor: f64,
    /// mm/s per VEL2 unit.
    pub vel2_divisor: f64,
    /// Absolute maximum translational velocity, mm/s (`MaxVelocity`).
    pub max_velocity_mmps: f64,
    /// Absolute maximum rotational velocity, deg/s (`MaxRVelocity`).
    pub max_rot_velocity_dps: f64,
}

impl RobotModel {
    /// Every model.
    pub const ALL: [RobotModel; 2] = [RobotModel::P3dx, RobotModel::P3dxSh];

    /// The subclass name ARCOS reports in its SYNC2 reply and ARIA's parameter file name.
    pub const fn name(self) -> &'static str {
        match self {
            RobotModel::P3dx => "p3dx",
            RobotModel::P3dxSh => "p3dx-sh",
        }
    }

    /// The robot class ARCOS reports.
    pub const fn class(self) -> &'static str {
        "Pioneer"
    }

    /// The model's conversion factors.
    pub const fn factors(self) -> ConversionFactors {
        let dist_conv_factor = match self {
            RobotModel::P3dx => 0.485,
            RobotModel::P3dxSh => 1.0,
        };
        ConversionFactors {
            angle_conv_factor: 0.001534,
            dist_conv_factor,
            vel_conv_factor: 1.0,
            range_conv_factor: 1.0,
            diff_conv_factor: 0.0056,
            vel2_divisor: 20.0,
            max_velocity_mmps: 2200.0,
            max_rot_velocity_dps: 500.0,
        }
    }

    /// The model of a subclass name as ARCOS reports it (case-insensitive, as ARIA compares).
    pub fn from_subclass(subclass: &str) -> Option<Self> {
        RobotModel::ALL.into_iter().find(|m| m.name().eq_ignore_ascii_case(subclass))
    }
}

impl fmt::Display for RobotModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RobotModel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RobotModel::from_subclass(s).ok_or_else(|| format!("unknown robot model {s:?}: expected p3dx or p3dx-sh"))
    }
}

/// The model a client drives: one given, or the robot's own (`auto`), as its SYNC2 reply and
/// CONFIGpac name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ModelSetting {
    /// Whatever subclass the robot reports.
    #[default]
    Auto,
    /// This model; a robot that reports another is refused.
    Fixed(RobotModel),
}

impl ModelSetting {
    /// The model to drive a robot that reports `subclass` with, or why not.
    pub fn resolve(self, subclass: &str) -> Result<RobotModel, String> {
        let reported = RobotModel::from_subclass(subclass);
        match (self, reported) {
            (ModelSetting::Fixed(model), Some(r)) if r == model => Ok(model),
            (ModelSetting::Fixed(model), _) => Err(format!(
                "the robot reports subclass {subclass:?}, the bridge is configured for {model}: positions would be \
                 scaled wrongly (a p3dx-sh read as a p3dx is 2.06 times short); set the model to auto or to the robot's"
            )),
            (ModelSetting::Auto, Some(model)) => Ok(model),
            (ModelSetting::Auto, None) => Err(format!(
                "the robot reports subclass {subclass:?}, a model this bridge has no conversion factors for \
                 (p3dx, p3dx-sh); set the model explicitly"
            )),
        }
    }
}

impl fmt::Display for ModelSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelSetting::Auto => f.write_str("auto"),
            ModelSetting::Fixed(model) => model.fmt(f),
        }
    }
}

impl FromStr for ModelSetting {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(ModelSetting::Auto);
        }
        RobotModel::from_subclass(s)
            .map(ModelSetting::Fixed)
            .ok_or_else(|| format!("unknown robot model {s:?}: expected auto, p3dx or p3dx-sh"))
    }
}

impl Serialize for ModelSetting {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ModelSetting {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = <std::borrow::Cow<'de, str>>::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

impl ConversionFactors {
    /// Position units to metres.
    pub fn position_m(&self, units: f64) -> f64 {
        units * self.dist_conv_factor * 1e-3
    }

    /// Metres to position units (not rounded).
    pub fn position_units(&self, metres: f64) -> f64 {
        metres * 1e3 / self.dist_conv_factor
    }

    /// Angle units to radians.
    pub fn angle_rad(&self, units: f64) -> f64 {
        units * self.angle_conv_factor
    }

    /// Radians to angle units (not rounded).
    pub fn angle_units(&self, radians: f64) -> f64 {
        radians / self.angle_conv_factor
    }

    /// Wheel velocity units to m/s.
    pub fn wheel_mps(&self, units: f64) -> f64 {
        units * self.vel_conv_factor * 1e-3
    }

    /// m/s to wheel velocity units (not rounded).
    pub fn wheel_units(&self, mps: f64) -> f64 {
        mps * 1e3 / self.vel_conv_factor
    }

    /// Angular velocity from the wheel velocities, rad/s (ARIA's fallback without ROTVEL).
    pub fn angular_from_wheels_rps(&self, left_mps: f64, right_mps: f64) -> f64 {
        (right_mps - left_mps) * 1e3 * self.diff_conv_factor / 2.0
    }

    /// The wheel velocity difference (right − left) in m/s that gives `angular_rps`.
    pub fn wheel_difference_mps(&self, angular_rps: f64) -> f64 {
        angular_rps * 2.0 / self.diff_conv_factor * 1e-3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_differ_in_dist_conv_factor_only() {
        let (a, b) = (RobotModel::P3dx.factors(), RobotModel::P3dxSh.factors());
        assert_eq!((a.dist_conv_factor, b.dist_conv_factor), (0.485, 1.0));
        assert_eq!(ConversionFactors { dist_conv_factor: 1.0, ..a }, b);
        // 4096 angle units are one turn.
        assert!((a.angle_rad(4096.0) - std::f64::consts::TAU).abs() < 1e-3);
        assert!((a.position_m(1000.0) - 0.485).abs() < 1e-12);
        assert!((a.position_units(a.position_m(123.0)) - 123.0).abs() < 1e-9);
    }

    #[test]
    fn names_parse() {
        assert_eq!("p3dx".parse(), Ok(RobotModel::P3dx));
        assert_eq!("P3DX-SH".parse(), Ok(RobotModel::P3dxSh));
        assert!("p3at".parse::<RobotModel>().unwrap_err().contains("p3dx or p3dx-sh"));
        assert_eq!(RobotModel::P3dxSh.to_string(), "p3dx-sh");
    }

    #[test]
    fn model_settings_resolve_or_name_both_models() {
        assert_eq!(ModelSetting::Auto.resolve("p3dx-sh"), Ok(RobotModel::P3dxSh));
        assert_eq!(ModelSetting::Fixed(RobotModel::P3dx).resolve("P3DX"), Ok(RobotModel::P3dx));
        let err = ModelSetting::Fixed(RobotModel::P3dx).resolve("p3dx-sh").unwrap_err();
        assert!(err.contains("\"p3dx-sh\"") && err.contains("configured for p3dx"), "{err}");
        assert!(ModelSetting::Auto.resolve("p3at").unwrap_err().contains("p3at"));
        assert_eq!("auto".parse(), Ok(ModelSetting::Auto));
        assert_eq!("p3dx-sh".parse(), Ok(ModelSetting::Fixed(RobotModel::P3dxSh)));
        assert_eq!(ModelSetting::Fixed(RobotModel::P3dxSh).to_string(), "p3dx-sh");
    }

    #[test]
    fn wheel_difference_inverts_angular() {
        let f = RobotModel::P3dx.factors();
        let d = f.wheel_difference_mps(0.5);
        assert!((f.angular_from_wheels_rps(-d / 2.0, d / 2.0) - 0.5).abs() < 1e-12);
    }
}
