//! The speed/accuracy trade of the current epoch: estimated relative error against render time,
//! its fitted log-log slope, the time left to the target noise, and (with a reference image)
//! the true error beside the estimate.

use penumbra_core::image_io::RgbImage;
use penumbra_core::{Frame, metrics};

/// One full frame of the epoch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Render time of the epoch when the frame was published, seconds.
    pub seconds: f64,
    /// Samples per pixel (the fewest of any pixel).
    pub spp: u32,
    /// Samples of the whole frame.
    pub samples: u64,
    /// Estimated relative standard error (the frame's own).
    pub estimated: f64,
    /// Relative RMSE against the reference, when one is loaded and the sizes match.
    pub true_error: Option<f64>,
}

/// Frames with fewer samples are left out of the fit: their variance estimate is itself too
/// noisy, and the first passes pay the start-up (preview, photon maps) out of proportion.
pub const FIT_MIN_SPP: u32 = 4;

/// The points of the current epoch (cleared at each restart).
#[derive(Clone, Debug, Default)]
pub struct History {
    /// In the order published (time and spp increase).
    pub points: Vec<Point>,
}

impl History {
    /// Forgets the epoch.
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// Adds a full frame (previews, frames without a variance estimate and frames not newer
    /// than the last point are ignored).
    pub fn record(&mut self, frame: &Frame, reference: Option<&RgbImage>) {
        self.record_at(frame, frame.elapsed.as_secs_f64(), reference);
    }

    /// [`Self::record`] with the render time given (an equal-time side's own, which leaves
    /// out the time its renderer was paused). A frame is newer with more samples per pixel or,
    /// for adaptive rounds (whose fewest samples stay put), more samples in all.
    pub fn record_at(&mut self, frame: &Frame, seconds: f64, reference: Option<&RgbImage>) {
        if frame.preview || frame.spp < 2 || !frame.rel_error.is_finite() {
            return;
        }
        if self.points.last().is_some_and(|p| p.spp >= frame.spp && p.samples >= frame.stats.samples) {
            return;
        }
        let true_error = reference.and_then(|r| true_error(frame, r));
        self.points.push(Point {
            seconds,
            samples: frame.stats.samples,
            spp: frame.spp,
            estimated: frame.rel_error,
            true_error,
        });
    }

    /// Least-squares slope of log(estimated error) against log(time) (−0.5 for a Monte Carlo
    /// estimator at a fixed cost per sample).
    #[must_use]
    pub fn slope(&self) -> Option<f64> {
        let pts: Vec<(f64, f64)> =
            self.points.iter().filter(|p| p.spp >= FIT_MIN_SPP).map(|p| (p.seconds, p.estimated)).collect();
        metrics::log_log_slope(&pts)
    }

    /// Seconds of rendering left until the estimated error reaches `target`, following the
    /// fitted line from the last point: t·((target/e)^(1/slope) − 1). Zero once reached; `None`
    /// without a falling fit.
    #[must_use]
    pub fn time_left(&self, target: f64) -> Option<f64> {
        let last = self.points.last()?;
        if last.estimated <= target {
            return Some(0.0);
        }
        let b = self.slope().filter(|b| *b < 0.0)?;
        let t = last.seconds * ((target / last.estimated).powf(1.0 / b) - 1.0);
        t.is_finite().then_some(t)
    }
}

/// Relative RMSE of `frame` against `reference`, `None` when their sizes differ.
#[must_use]
pub fn true_error(frame: &Frame, reference: &RgbImage) -> Option<f64> {
    ((reference.width, reference.height) == (frame.width, frame.height) && reference.rgb.len() == frame.rgb.len())
        .then(|| metrics::compare(&frame.rgb, &reference.rgb, None).rel_rmse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use penumbra_core::Stats;
    use std::time::Duration;

    fn frame(spp: u32, seconds: f64, rel_error: f64, rgb: Vec<f32>) -> Frame {
        Frame {
            epoch: 1,
            spp,
            width: 1,
            height: 1,
            var: vec![0.0],
            count: vec![spp],
            rgb,
            preview: false,
            rel_error,
            stats: Stats::default(),
            elapsed: Duration::from_secs_f64(seconds),
        }
    }

    #[test]
    fn slope_and_time_left_follow_the_power_law() {
        let mut h = History::default();
        // error = 0.1 / sqrt(t): slope -1/2, 1 % at t = 100 s.
        for t in [1.0, 2.0, 4.0, 8.0, 16.0] {
            h.record(&frame((t * 4.0) as u32, t, 0.1 / f64::sqrt(t), vec![1.0; 3]), None);
        }
        assert!((h.slope().unwrap() + 0.5).abs() < 1e-9);
        assert!((h.time_left(0.01).unwrap() - 84.0).abs() < 1e-6);
        assert_eq!(h.time_left(0.5), Some(0.0));
        // Not newer: ignored.
        h.record(&frame(8, 20.0, 1e-6, vec![1.0; 3]), None);
        assert_eq!(h.points.len(), 5);
    }

    #[test]
    fn true_error_needs_a_reference_of_the_same_size() {
        let r = RgbImage { width: 1, height: 1, rgb: vec![2.0; 3] };
        let mut h = History::default();
        h.record(&frame(4, 1.0, 0.1, vec![1.0; 3]), Some(&r));
        assert_eq!(h.points[0].true_error, Some(0.5));
        let wrong = RgbImage { width: 2, height: 1, rgb: vec![2.0; 6] };
        assert_eq!(true_error(&frame(4, 1.0, 0.1, vec![1.0; 3]), &wrong), None);
        assert_eq!(h.time_left(0.01), None, "one point: no slope");
    }
}
