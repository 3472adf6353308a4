//! Pose lists: one pose a line as `x,y,theta_degrees` (metres in the map's frame).
//! Blank lines and lines starting with `#` are ignored.

use crate::geometry::Pose;
use std::path::{Path, PathBuf};

/// The paper's ten start poses in its complex world (Table 2), as `(x m, y m, heading
/// degrees)` in the frame of `../shared/worlds/complex.yaml`. Pose 3 is (16, -14.8), the nearest
/// point with 0.6 m clearance to the paper's (16, -14), which lies inside a wall of the bitmap.
pub const PAPER_COMPLEX_POSES: [(f64, f64, f64); 10] = [
    (0.0, 0.0, 45.0),
    (-18.5, 0.0, 0.0),
    (16.0, -14.8, 180.0),
    (-3.0, 13.0, 180.0),
    (15.0, 11.0, 135.0),
    (-18.5, 0.0, -45.0),
    (9.0, 2.0, 0.0),
    (3.0, 18.0, -90.0),
    (-11.0, 13.5, 0.0),
    (-3.5, 7.5, 90.0),
];

/// [`PAPER_COMPLEX_POSES`] as poses.
pub fn paper_complex_poses() -> Vec<Pose> {
    PAPER_COMPLEX_POSES.iter().map(|&(x, y, deg)| Pose::from_degrees(x, y, deg)).collect()
}

/// Up to `count` of `candidates` spread out by farthest-point sampling from `candidates[first]`:
/// each next pose is the candidate farthest from all chosen so far (positions only).
pub fn spread(candidates: &[Pose], first: usize, count: usize) -> Vec<Pose> {
    let Some(&start) = candidates.get(first) else { return Vec::new() };
    if count == 0 {
        return Vec::new();
    }
    let mut chosen = vec![start];
    let mut nearest: Vec<f64> = candidates.iter().map(|c| c.distance_to(&start)).collect();
    while chosen.len() < count {
        let (best, dist) =
            nearest.iter().enumerate().fold((0, -1.0), |acc, (k, &d)| if d > acc.1 { (k, d) } else { acc });
        if dist <= 0.0 {
            break;
        }
        let pick = candidates[best];
        chosen.push(pick);
        for (n, c) in nearest.iter_mut().zip(candidates) {
            *n = n.min(c.distance_to(&pick));
        }
    }
    chosen
}

/// Errors reading a pose list.
#[derive(Debug, thiserror::Error)]
pub enum PosesError {
    /// The file could not be read.
    #[error("cannot read poses file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line is not three finite numbers separated by commas.
    #[error("{path}:{line}: expected 'x,y,theta_degrees', got '{text}'")]
    BadLine {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The offending text.
        text: String,
    },
}

/// Parses pose-list text; `path` only names the source in errors.
pub fn parse(text: &str, path: &Path) -> Result<Vec<Pose>, PosesError> {
    let mut poses = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = || PosesError::BadLine { path: path.to_path_buf(), line: n + 1, text: line.to_string() };
        let values: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(bad)?;
        let [x, y, deg] = values[..] else { return Err(bad()) };
        poses.push(Pose::from_degrees(x, y, deg));
    }
    Ok(poses)
}

/// Reads a pose list from a file.
pub fn read(path: &Path) -> Result<Vec<Pose>, PosesError> {
    let text = std::fs::read_to_string(path).map_err(|source| PosesError::Io { path: path.to_path_buf(), source })?;
    parse(&text, path)
}

/// Formats poses as pose-list text.
pub fn format(poses: &[Pose]) -> String {
    let mut out = String::from("# x_m,y_m,theta_deg\n");
    for p in poses {
        out.push_str(&format!("{:.3},{:.3},{:.1}\n", p.x, p.y, p.theta.to_degrees()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_round_trips() {
        let text = "# the paper's first two\n0,0,45\n\n-18.5, 0, 0\n";
        let poses = parse(text, Path::new("t.poses")).unwrap();
        assert_eq!(poses.len(), 2);
        assert!((poses[0].theta - 45f64.to_radians()).abs() < 1e-12);
        let again = parse(&format(&poses), Path::new("t.poses")).unwrap();
        assert_eq!(again.len(), 2);
        assert!((again[1].x + 18.5).abs() < 1e-9);
    }

    #[test]
    fn bad_line_is_named() {
        let err = parse("1,2,3\n1,2\n", Path::new("p.txt")).unwrap_err().to_string();
        assert!(err.contains("p.txt:2"), "{err}");
        assert!(parse("1,2,nan\n", Path::new("p")).is_err());
    }
}
