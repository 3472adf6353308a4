//! Trajectories: where the robot was and what it was told, tick by tick.
//!
//! Stored as CSV with the header `time_s,x_m,y_m,theta_rad,linear_mps,angular_rps`, one row
//! per control tick, so that any plotting tool can read them.

use crate::geometry::Pose;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// The CSV header line.
pub const CSV_HEADER: &str = "time_s,x_m,y_m,theta_rad,linear_mps,angular_rps";

/// One tick of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryPoint {
    /// Simulated time in seconds.
    pub time_s: f64,
    /// Pose at that time.
    pub pose: Pose,
    /// Commanded linear velocity in m/s.
    pub linear_mps: f64,
    /// Commanded angular velocity in rad/s.
    pub angular_rps: f64,
}

/// Errors reading or writing a trajectory file.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A row is not six finite numbers.
    #[error("{path}:{line}: expected six numbers ({CSV_HEADER}), got '{text}'")]
    BadRow {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The offending text.
        text: String,
    },
}

/// Writes a trajectory as CSV.
pub fn write_csv(path: &Path, points: &[TrajectoryPoint]) -> Result<(), TrajectoryError> {
    let io = |source| TrajectoryError::Io { path: path.to_path_buf(), source };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut out = std::io::BufWriter::new(file);
    writeln!(out, "{CSV_HEADER}").map_err(io)?;
    for p in points {
        writeln!(
            out,
            "{:.3},{:.5},{:.5},{:.5},{:.5},{:.5}",
            p.time_s, p.pose.x, p.pose.y, p.pose.theta, p.linear_mps, p.angular_rps
        )
        .map_err(io)?;
    }
    out.flush().map_err(io)
}

/// Reads a trajectory CSV (the header line is optional).
pub fn read_csv(path: &Path) -> Result<Vec<TrajectoryPoint>, TrajectoryError> {
    let io = |source| TrajectoryError::Io { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut points = Vec::new();
    for (n, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(io)?;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') || (n == 0 && text.starts_with("time_s")) {
            continue;
        }
        let bad = || TrajectoryError::BadRow { path: path.to_path_buf(), line: n + 1, text: text.to_string() };
        let v: Vec<f64> = text
            .split(',')
            .map(|s| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(bad)?;
        let [time_s, x, y, theta, linear_mps, angular_rps] = v[..] else { return Err(bad()) };
        points.push(TrajectoryPoint { time_s, pose: Pose::new(x, y, theta), linear_mps, angular_rps });
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_bad_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let pts = vec![
            TrajectoryPoint { time_s: 0.0, pose: Pose::new(1.0, 2.0, 0.5), linear_mps: 0.3, angular_rps: -0.2 },
            TrajectoryPoint { time_s: 0.1, pose: Pose::new(1.03, 2.0, 0.48), linear_mps: 0.3, angular_rps: 0.0 },
        ];
        write_csv(&path, &pts).unwrap();
        let back = read_csv(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert!((back[1].pose.x - 1.03).abs() < 1e-9);
        std::fs::write(&path, "time_s,x_m\n1,2,3\n").unwrap();
        let err = read_csv(&path).unwrap_err().to_string();
        assert!(err.contains(":2:"), "{err}");
    }
}
