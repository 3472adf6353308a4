//! From recorded frames to training windows: normalisation, 5-frame windows and the
//! validation split.
//!
//! A window holds the laser and the command of `SEQUENCE_LENGTH` consecutive frames, oldest
//! first, frame-major: laser `[frame 0: 181 ranges, ..., frame 4]` (905 values) and command
//! `[v0, w0, v1, w1, ..., v4, w4]` (10 values). Windows overlap with stride 1. They never span a
//! gap in the time stamps (a lost frame in a robot recording) nor the boundary between the
//! training part and the validation block, so no validation frame leaks into training.

use crate::matrix::Mat;
use mmae_sim::dataset::Frame;
use mmae_sim::laser::BEAMS;

/// Frames in a window.
pub const SEQUENCE_LENGTH: usize = 5;
/// Laser values in a window.
pub const LASER_DIM: usize = BEAMS * SEQUENCE_LENGTH;
/// Command values in a window.
pub const COMMAND_DIM: usize = 2 * SEQUENCE_LENGTH;

pub use mmae_weights::Normalisation;

/// Fits normalisation statistics over every frame of the given parts: the laser by one scalar
/// mean and standard deviation over all ranges, each command column by its own (a standard
/// deviation of zero becomes 1, so that a constant column passes through unscaled).
pub fn fit_normalisation<'a>(parts: impl IntoIterator<Item = &'a [Frame]>) -> Normalisation {
    let (mut n, mut nl) = (0f64, 0f64);
    let (mut sl, mut sl2) = (0f64, 0f64);
    let (mut sv, mut sv2, mut sw, mut sw2) = (0f64, 0f64, 0f64, 0f64);
    for part in parts {
        for f in part {
            for &r in &f.ranges_m {
                sl += r as f64;
                sl2 += (r as f64) * (r as f64);
            }
            nl += BEAMS as f64;
            let (v, w) = (f.linear_mps as f64, f.angular_rps as f64);
            (sv, sv2, sw, sw2) = (sv + v, sv2 + v * v, sw + w, sw2 + w * w);
            n += 1.0;
        }
    }
    let stats = |s: f64, s2: f64, n: f64| {
        if n == 0.0 {
            return (0.0, 1.0);
        }
        let mean = s / n;
        let std = (s2 / n - mean * mean).max(0.0).sqrt();
        (mean as f32, if std > 1e-6 { std as f32 } else { 1.0 })
    };
    let (laser_mean, laser_std) = stats(sl, sl2, nl);
    let (linear_mean, linear_std) = stats(sv, sv2, n);
    let (angular_mean, angular_std) = stats(sw, sw2, n);
    Normalisation { laser_mean, laser_std, linear_mean, linear_std, angular_mean, angular_std }
}

/// Applying normalisation statistics.
pub trait Normalise {
    /// Normalised laser range.
    fn laser(&self, r: f32) -> f32;
    /// Normalised (linear, angular) command.
    fn command(&self, v: f32, w: f32) -> (f32, f32);
    /// De-normalised (linear, angular) command.
    fn command_inverse(&self, v: f32, w: f32) -> (f32, f32);
}

impl Normalise for Normalisation {
    #[inline]
    fn laser(&self, r: f32) -> f32 {
        (r - self.laser_mean) / self.laser_std
    }

    #[inline]
    fn command(&self, v: f32, w: f32) -> (f32, f32) {
        ((v - self.linear_mean) / self.linear_std, (w - self.angular_mean) / self.angular_std)
    }

    #[inline]
    fn command_inverse(&self, v: f32, w: f32) -> (f32, f32) {
        (v * self.linear_std + self.linear_mean, w * self.angular_std + self.angular_mean)
    }
}

/// Normalised windows: one row per window.
#[derive(Debug, Clone, PartialEq)]
pub struct Windows {
    /// N x 905 laser values.
    pub laser: Mat,
    /// N x 10 command values.
    pub command: Mat,
}

impl Windows {
    /// No windows.
    pub fn empty() -> Self {
        Self { laser: Mat::zeros(0, LASER_DIM), command: Mat::zeros(0, COMMAND_DIM) }
    }

    /// Number of windows.
    pub fn len(&self) -> usize {
        self.laser.rows
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends all windows of `other`.
    pub fn extend(&mut self, other: &Windows) {
        self.laser.data.extend_from_slice(&other.laser.data);
        self.laser.rows += other.laser.rows;
        self.command.data.extend_from_slice(&other.command.data);
        self.command.rows += other.command.rows;
    }

    /// The windows at the given rows, in that order.
    pub fn select(&self, rows: &[usize]) -> Windows {
        let mut out =
            Windows { laser: Mat::zeros(rows.len(), LASER_DIM), command: Mat::zeros(rows.len(), COMMAND_DIM) };
        for (k, &r) in rows.iter().enumerate() {
            out.laser.row_mut(k).copy_from_slice(self.laser.row(r));
            out.command.row_mut(k).copy_from_slice(self.command.row(r));
        }
        out
    }
}

/// Windows of `frames` with stride 1, never across a time gap of more than 1.5 periods.
pub fn windows(frames: &[Frame], period_s: f64, norm: &Normalisation) -> Windows {
    let mut laser = Vec::new();
    let mut command = Vec::new();
    let mut run_start = 0;
    for end in 0..frames.len() {
        if end > 0 && frames[end].stamp_s - frames[end - 1].stamp_s > 1.5 * period_s {
            run_start = end;
        }
        if end + 1 - run_start < SEQUENCE_LENGTH {
            continue;
        }
        for f in &frames[end + 1 - SEQUENCE_LENGTH..=end] {
            laser.extend(f.ranges_m.iter().map(|&r| norm.laser(r)));
            let (v, w) = norm.command(f.linear_mps, f.angular_rps);
            command.extend([v, w]);
        }
    }
    let n = laser.len() / LASER_DIM;
    Windows { laser: Mat::from_vec(n, LASER_DIM, laser), command: Mat::from_vec(n, COMMAND_DIM, command) }
}

/// Splits frames into a training part and a contiguous validation block at the end holding
/// `validation_fraction` of the frames. Returns the two frame slices.
pub fn split_frames(frames: &[Frame], validation_fraction: f64) -> (&[Frame], &[Frame]) {
    let n_val = ((frames.len() as f64) * validation_fraction.clamp(0.0, 1.0)).round() as usize;
    frames.split_at(frames.len() - n_val.min(frames.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(k: usize) -> Frame {
        let mut f = Frame::zeroed();
        f.stamp_s = k as f64 * 0.1;
        f.ranges_m = [k as f32; BEAMS];
        f.linear_mps = k as f32;
        f.angular_rps = -(k as f32);
        f
    }

    #[test]
    fn windows_are_oldest_first_with_stride_one() {
        let frames: Vec<Frame> = (0..8).map(frame).collect();
        let id = Normalisation {
            laser_mean: 0.0,
            laser_std: 1.0,
            linear_mean: 0.0,
            linear_std: 1.0,
            angular_mean: 0.0,
            angular_std: 1.0,
        };
        let w = windows(&frames, 0.1, &id);
        assert_eq!(w.len(), 4);
        // Window 1 holds frames 1..=5: laser frame-major, commands interleaved.
        assert_eq!(w.laser.row(1)[0], 1.0);
        assert_eq!(w.laser.row(1)[BEAMS], 2.0);
        assert_eq!(w.laser.row(1)[LASER_DIM - 1], 5.0);
        assert_eq!(&w.command.row(1)[..4], &[1.0, -1.0, 2.0, -2.0]);
    }

    #[test]
    fn windows_do_not_cross_gaps_or_the_split() {
        let mut frames: Vec<Frame> = (0..20).map(frame).collect();
        // Frame 10 lost: a gap between 9 and 11.
        frames.remove(10);
        let norm = fit_normalisation([frames.as_slice()]);
        let (train, val) = split_frames(&frames, 0.3);
        assert_eq!(train.len() + val.len(), 19);
        let wt = windows(train, 0.1, &norm);
        let wv = windows(val, 0.1, &norm);
        // Training frames 0..=12 without 10: runs 0..=9 (6 windows) and 11..=13 (none).
        assert_eq!(train.len(), 13);
        assert_eq!(wt.len(), 6);
        // Validation frames 14..=19 (6 frames): 2 windows, none including a training frame.
        assert_eq!(wv.len(), 2);
        let first_val_range = norm.laser(14.0);
        assert!((wv.laser.row(0)[0] - first_val_range).abs() < 1e-6);
    }

    #[test]
    fn normalisation_is_one_scalar_for_the_laser() {
        let frames: Vec<Frame> = (0..10).map(frame).collect();
        let n = fit_normalisation([frames.as_slice()]);
        assert!((n.laser_mean - 4.5).abs() < 1e-5);
        assert!((n.linear_mean - 4.5).abs() < 1e-5 && (n.angular_mean + 4.5).abs() < 1e-5);
        let (v, w) = n.command(7.0, -7.0);
        let (v2, w2) = n.command_inverse(v, w);
        assert!((v2 - 7.0).abs() < 1e-5 && (w2 + 7.0).abs() < 1e-5);
    }
}
