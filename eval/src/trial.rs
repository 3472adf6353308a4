//! One trial's result and the success rule.

use mmae_sim::Pose;
use mmae_sim::trajectory::TrajectoryPoint;
use mmae_sim::trial::{TrialEnd, TrialOutcome};

/// The paper's bar: a success drives more than this long without a collision, in seconds.
pub const SUCCESS_AFTER_S: f64 = 60.0;
/// A success must also have kept moving, at least this mean speed in m/s (a controller that
/// stops itself would otherwise never collide).
pub const MIN_MEAN_SPEED_MPS: f64 = 0.1;

/// Whether a trial is a success: more than 60 s before its first collision (the paper counts
/// time to collision, so a collision after 60 s still passes) and a mean speed of at least
/// 0.1 m/s over the trial. `time_s` is the time the trial lasted, to its collision or its cap.
pub fn is_success(time_s: f64, mean_speed_mps: f64) -> bool {
    // Ticks of 0.1 s add up to 60.000000000000007 s; that is 60 s, not more.
    time_s > SUCCESS_AFTER_S + 1e-6 && mean_speed_mps >= MIN_MEAN_SPEED_MPS
}

/// What one trial found.
#[derive(Debug, Clone)]
pub struct TrialRecord {
    /// Where it started.
    pub pose: Pose,
    /// Time to collision, or the cap, in seconds.
    pub time_s: f64,
    /// Why it ended.
    pub end: TrialEnd,
    /// Distance driven in metres.
    pub distance_m: f64,
    /// Mean speed over the trial in m/s.
    pub mean_speed_mps: f64,
    /// By [`is_success`].
    pub success: bool,
    /// How often a minute the commanded turn changed direction (zig-zag).
    pub turn_reversals_per_min: f64,
    /// The path, thinned (empty when not kept).
    pub trajectory: Vec<TrajectoryPoint>,
    /// Control ticks whose command the safety governor lowered (0 when it was off).
    pub safety_limited_ticks: u64,
}

impl TrialRecord {
    /// The record of a simulator outcome.
    pub fn from_outcome(pose: Pose, outcome: TrialOutcome) -> Self {
        let mean_speed_mps = outcome.mean_speed_mps();
        Self {
            pose,
            time_s: outcome.time_s,
            end: outcome.end,
            distance_m: outcome.distance_m,
            mean_speed_mps,
            success: is_success(outcome.time_s, mean_speed_mps),
            turn_reversals_per_min: outcome.turn_reversals_per_min(),
            trajectory: outcome.trajectory,
            safety_limited_ticks: 0,
        }
    }

    /// Control ticks the trial lasted.
    pub fn ticks(&self) -> u64 {
        (self.time_s / mmae_sim::robot::CONTROL_PERIOD_S).round() as u64
    }

    /// Whether it ended touching a wall (at the start or later).
    pub fn collided(&self) -> bool {
        self.end != TrialEnd::Cap
    }

    /// The `trials` entry of the JSON output.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "pose": pose_json(&self.pose),
            "time_s": self.time_s,
            "collided": self.collided(),
            "end": end_name(self.end),
            "distance_m": self.distance_m,
            "mean_speed_mps": self.mean_speed_mps,
            "success": self.success,
            "turn_reversals_per_min": self.turn_reversals_per_min,
            "safety_limited_ticks": self.safety_limited_ticks,
        })
    }
}

impl TrialRecord {
    /// A record as [`TrialRecord::to_json`] wrote it (without its trajectory).
    pub fn from_json(v: &serde_json::Value) -> anyhow::Result<Self> {
        let number = |key: &str| v[key].as_f64().ok_or_else(|| anyhow::anyhow!("trial {v}: no number {key}"));
        let p = |k: usize| v["pose"][k].as_f64().ok_or_else(|| anyhow::anyhow!("trial {v}: pose [x, y, theta]"));
        let end = [TrialEnd::Collision, TrialEnd::Cap, TrialEnd::StartInCollision]
            .into_iter()
            .find(|e| Some(end_name(*e)) == v["end"].as_str())
            .ok_or_else(|| anyhow::anyhow!("trial {v}: unknown end"))?;
        Ok(Self {
            pose: Pose::from_degrees(p(0)?, p(1)?, p(2)?),
            time_s: number("time_s")?,
            end,
            distance_m: number("distance_m")?,
            mean_speed_mps: number("mean_speed_mps")?,
            success: v["success"].as_bool().ok_or_else(|| anyhow::anyhow!("trial {v}: no success"))?,
            turn_reversals_per_min: number("turn_reversals_per_min")?,
            trajectory: Vec::new(),
            // Absent from results written before the governor existed: it was off.
            safety_limited_ticks: v["safety_limited_ticks"].as_u64().unwrap_or(0),
        })
    }
}

/// `[x, y, theta_degrees]`, the heading rounded to 1e-9 degree so that 45 reads as 45.
pub fn pose_json(p: &Pose) -> serde_json::Value {
    let deg = (p.theta.to_degrees() * 1e9).round() / 1e9;
    serde_json::json!([p.x, p.y, deg])
}

/// `collision`, `cap` or `start_in_collision`.
pub fn end_name(end: TrialEnd) -> &'static str {
    match end {
        TrialEnd::Collision => "collision",
        TrialEnd::Cap => "cap",
        TrialEnd::StartInCollision => "start_in_collision",
    }
}

/// Ticks between kept trajectory points: every tick up to 20,000, fewer for longer trials.
pub fn trajectory_stride(cap_s: f64) -> usize {
    (crate::policy::ticks_of(cap_s) / 20_000).max(1) as usize
}

/// `(x, y, theta°)` with the numbers as short as they go.
pub fn pose_text(p: &Pose) -> String {
    let n = |v: f64| {
        let s = format!("{:.2}", v);
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".to_string() } else { s.to_string() }
    };
    format!("({}, {}, {}°)", n(p.x), n(p.y), n(p.theta.to_degrees()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_read_short() {
        assert_eq!(pose_text(&Pose::from_degrees(16.0, -14.8, 180.0)), "(16, -14.8, 180°)");
        assert_eq!(pose_text(&Pose::from_degrees(-0.001, 0.5, -45.0)), "(0, 0.5, -45°)");
    }

    #[test]
    fn the_success_rule() {
        assert!(is_success(600.0, 0.3), "the whole trial, moving");
        assert!(!is_success(600.0, 0.0), "standing still for 600 s is no success");
        assert!(!is_success(600.0, 0.099), "creeping is no success");
        assert!(is_success(600.0, 0.1));
        assert!(is_success(60.1, 0.3), "a collision after 60 s still passes");
        assert!(!is_success(60.0, 0.3), "60 s is not more than 60 s");
        assert!(!is_success(600.0 * 0.1, 0.3), "600 ticks of 0.1 s are 60 s");
        assert!(!is_success(20.0, 0.4), "a short cap never passes");
        assert!(!is_success(0.0, 0.0), "a start in a wall");
    }
}
