//! Collecting the reconstruction error over recorded scans, to choose a confidence threshold.

use alloc::vec::Vec;

use crate::engine::{BEAMS, Engine, FRAMES};
use crate::error::CalibrateError;

/// The reconstruction errors of every full window of a scan sequence, sorted ascending.
///
/// The engine is reset first, then every scan is pushed in order (`None` for a missing frame)
/// and a step runs once at least [`FRAMES`] frames are in the window, so PGCI feeds back as on
/// the robot. Windows with no frame present have no error and are left out. The engine must
/// have been loaded with a confidence measure ([`Confidence::measure_only`] will do).
///
/// [`Confidence::measure_only`]: crate::Confidence::measure_only
pub fn confidence_distribution<'a>(
    engine: &mut Engine,
    scans: impl IntoIterator<Item = Option<&'a [f32; BEAMS]>>,
) -> Result<Vec<f32>, CalibrateError> {
    if engine.config().confidence.is_none() {
        return Err(CalibrateError::ConfidenceOff);
    }
    engine.reset();
    let mut errors = Vec::new();
    for (index, scan) in scans.into_iter().enumerate() {
        match scan {
            Some(s) => engine.push_scan(s).map_err(|source| CalibrateError::Scan { index, source })?,
            None => engine.push_missing(),
        }
        if index + 1 >= FRAMES
            && let Some(e) = engine.step().confidence
        {
            errors.push(e);
        }
    }
    errors.sort_unstable_by(f32::total_cmp);
    Ok(errors)
}

/// The `q`-th percentile (0..=100) of ascending `sorted` values by the nearest-rank method,
/// e.g. `percentile(&errors, 99.0)` as a threshold; `None` if empty or `q` is outside 0..=100.
pub fn percentile(sorted: &[f32], q: f32) -> Option<f32> {
    if sorted.is_empty() || !(0.0..=100.0).contains(&q) {
        return None;
    }
    let exact = f64::from(q) / 100.0 * sorted.len() as f64;
    let mut rank = exact as usize;
    if (rank as f64) < exact {
        rank += 1;
    }
    sorted.get(rank.max(1) - 1).copied()
}

#[cfg(test)]
mod tests {
    use super::percentile;

    #[test]
    fn nearest_rank() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 10.0), Some(1.0));
        assert_eq!(percentile(&v, 11.0), Some(2.0));
        assert_eq!(percentile(&v, 99.0), Some(10.0));
        assert_eq!(percentile(&v, 100.0), Some(10.0));
        assert_eq!(percentile(&v, 101.0), None);
        assert_eq!(percentile(&[], 50.0), None);
    }
}
