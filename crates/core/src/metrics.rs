//! Image error against a reference, as defined by the peers kit (`shared/peers/tools/metrics.py`),
//! and the small statistics the convergence benchmark needs.
//!
//! All images are linear RGB, 3 floats per pixel, averaged over pixels and channels.

/// Error of a test image against a reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorMetrics {
    /// sqrt(mean((t − r)²)).
    pub rmse: f64,
    /// rmse / mean(r).
    pub rel_rmse: f64,
    /// mean((t − r)² / (r² + 0.01)).
    pub relmse: f64,
    /// Noise-corrected RMSE: sqrt(max(MSE − mean(reference variance), 0)); equals `rmse`
    /// without a reference variance.
    pub rmse_c: f64,
    /// rmse_c / mean(r).
    pub rel_rmse_c: f64,
    /// MSE − mean(reference variance) (may be negative when the error is below the reference's).
    pub mse_c: f64,
    /// mean(t).
    pub mean_test: f64,
    /// mean(r).
    pub mean_ref: f64,
}

/// Compares `test` with `reference` (same length); `ref_var` is the per-pixel variance of the
/// reference's mean (its own expected squared error), which is subtracted from the MSE.
///
/// # Panics
/// If the lengths differ.
#[must_use]
pub fn compare(test: &[f32], reference: &[f32], ref_var: Option<&[f32]>) -> ErrorMetrics {
    assert_eq!(test.len(), reference.len(), "image sizes differ");
    let (mut se, mut rel, mut mt, mut mr) = (0f64, 0f64, 0f64, 0f64);
    for (t, r) in test.iter().zip(reference) {
        let (t, r) = (f64::from(*t), f64::from(*r));
        se += (t - r) * (t - r);
        rel += (t - r) * (t - r) / (r * r + 0.01);
        mt += t;
        mr += r;
    }
    let n = test.len().max(1) as f64;
    let mse = se / n;
    let mean_ref = mr / n;
    let var = ref_var.map_or(0.0, |v| v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64);
    let mse_c = mse - var;
    let rmse_c = mse_c.max(0.0).sqrt();
    ErrorMetrics {
        rmse: mse.sqrt(),
        rel_rmse: mse.sqrt() / mean_ref,
        relmse: rel / n,
        rmse_c,
        rel_rmse_c: rmse_c / mean_ref,
        mse_c,
        mean_test: mt / n,
        mean_ref,
    }
}

/// Bias probe of the peers kit: relative differences of `block × block` pixel block means
/// (noise averages out in a block, a convention error does not).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockBias {
    /// mean(test) / mean(reference) over the whole image.
    pub image_mean_ratio: f64,
    /// Blocks compared (those whose reference mean exceeds 1 % of the image mean).
    pub blocks: usize,
    /// RMS of the blocks' relative differences.
    pub rel_diff_rms: f64,
    /// Largest absolute relative difference of a block.
    pub rel_diff_max_abs: f64,
}

/// Computes [`BlockBias`] for `w × h` images.
#[must_use]
pub fn block_bias(test: &[f32], reference: &[f32], w: u32, h: u32, block: u32) -> BlockBias {
    let (w, h, b) = (w as usize, h as usize, block.max(1) as usize);
    let mean = |img: &[f32]| img.iter().map(|&x| f64::from(x)).sum::<f64>() / img.len().max(1) as f64;
    let (mt, mr) = (mean(test), mean(reference));
    let (mut n, mut sq, mut max) = (0usize, 0f64, 0f64);
    for by in 0..h / b {
        for bx in 0..w / b {
            let (mut st, mut sr) = (0f64, 0f64);
            for y in by * b..(by + 1) * b {
                for x in bx * b..(bx + 1) * b {
                    for c in 0..3 {
                        st += f64::from(test[(y * w + x) * 3 + c]);
                        sr += f64::from(reference[(y * w + x) * 3 + c]);
                    }
                }
            }
            let k = (3 * b * b) as f64;
            if sr / k > 0.01 * mr {
                let d = st / sr - 1.0;
                n += 1;
                sq += d * d;
                max = max.max(d.abs());
            }
        }
    }
    BlockBias {
        image_mean_ratio: mt / mr,
        blocks: n,
        rel_diff_rms: if n > 0 { (sq / n as f64).sqrt() } else { 0.0 },
        rel_diff_max_abs: max,
    }
}

/// Least-squares slope of log(y) against log(x), over the points with x, y > 0.
/// `None` with fewer than two such points (or all x equal).
#[must_use]
pub fn log_log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> =
        points.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.ln(), y.ln())).collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Extrapolated seconds to reach relative RMSE `target` from a render of `seconds` with
/// noise-corrected MSE `mse_c` (peers kit: `T · mse_c / (target · mean_ref)²`, i.e. assuming
/// MSE ∝ 1/spp at a fixed cost per sample).
#[must_use]
pub fn time_to_error(seconds: f64, mse_c: f64, mean_ref: f64, target: f64) -> f64 {
    seconds * mse_c.max(0.0) / (target * mean_ref).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_known_difference() {
        let r = vec![1.0f32; 12];
        let t: Vec<f32> = (0..12).map(|i| if i % 2 == 0 { 1.1 } else { 0.9 }).collect();
        let m = compare(&t, &r, None);
        assert!((m.rmse - 0.1).abs() < 1e-6 && (m.rel_rmse - 0.1).abs() < 1e-6);
        let var = vec![0.0075f32; 12];
        let m = compare(&t, &r, Some(&var));
        assert!((m.rmse_c - 0.05).abs() < 1e-6, "{m:?}");
        assert!((time_to_error(2.0, m.mse_c, 1.0, 0.05) - 2.0).abs() < 1e-4);
    }

    #[test]
    fn slope_of_a_power_law() {
        let pts: Vec<(f64, f64)> = [1.0, 4.0, 16.0, 64.0].iter().map(|&x: &f64| (x, 3.0 * x.powf(-0.5))).collect();
        assert!((log_log_slope(&pts).unwrap() + 0.5).abs() < 1e-12);
        assert_eq!(log_log_slope(&pts[..1]), None);
    }

    #[test]
    fn block_bias_sees_a_uniform_scale() {
        let r = vec![1.0f32; 32 * 32 * 3];
        let t = vec![0.8f32; 32 * 32 * 3];
        let b = block_bias(&t, &r, 32, 32, 16);
        assert_eq!(b.blocks, 4);
        assert!((b.rel_diff_max_abs - 0.2).abs() < 1e-6 && (b.image_mean_ratio - 0.8).abs() < 1e-6);
    }
}
