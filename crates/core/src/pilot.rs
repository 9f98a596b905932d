//! Whether a uniform render's shadow rays pay, measured rather than guessed: a pilot render of
//! every 16th pixel at one and at four samples per area light tells how much of the image's
//! noise the extra shadow rays remove. Where they remove next to none, the render takes one
//! sample; elsewhere it keeps the count of [`Scene::auto_light_samples`].
//!
//! Splitting pays where direct light makes the noise (soft shadows: four samples reach 1 % in
//! a quarter of the time of one on P1) and is wasted where the noise is in the camera's
//! dimensions (a light or a bright silhouette in the frame, a defocused highlight: there the
//! error is the same at every count, and one sample reaches it 7-27 % sooner). No rule on the
//! scene's contents tells these apart (a light in the frame does not mean its edge dominates:
//! the held-out `H8_huge_close_light` of `bench/heldout` has a large one beside its two
//! spheres and keeps four), so the choice is made from the scene's own noise.
//!
//! **Estimate.** For each pilot pixel, samples [0, 32) in two halves: the squared difference
//! of their means over four estimates the variance of the 32-sample mean, as the adaptive
//! sampler's error estimate does ([`crate::adaptive`]). Both counts use the same sample
//! indices, so the camera's dimensions (pixel position, lens point, time) are the same and the
//! two sums differ by the light sampling alone. One sample is chosen when four leave more than
//! 1/1.1 of the variance of one, i.e. light sampling makes under about a tenth of it.
//!
//! Only that one-sided decision is made. How the shares of noise change with the sample count
//! depends on the sampler's convergence in each dimension (with Sobol', a lens blur's noise
//! falls much faster than a soft shadow's: on `bench/variants/V1_focus_wide.json` the light's
//! share is under a tenth at 16 samples and over half at 256), so a pilot at a low count cannot
//! rank two, four and eight samples; it can recognise noise that shadow rays do not touch at
//! all, where the two variances agree to a few per cent (`docs/benchmarks.md` §2f: over eight
//! seeds, at most 1.05 on scenes whose error is an edge, at least 1.24 on the others).
//!
//! The pilot costs about four samples per pixel, so adaptive renders (the direct-lit variants
//! of `bench/variants` average 17-25 samples a pixel at their target) and the viewer keep the
//! rule. The
//! choice, like the image, depends only on the scene and the settings (no clocks): every
//! machine of a farm makes the same one.

use crate::render::render_sample;
use crate::sampling::PixelSampler;
use crate::scene::{IntegratorKind, Scene};
use crate::settings::RenderSettings;
use crate::stats::Stats;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// Every `STEP`-th pixel in x and in y is a pilot pixel.
const STEP: u32 = 4;
/// Samples per pilot pixel, in two halves.
const SAMPLES: u32 = 32;
/// Pilot pixels a thread takes at a time.
const RUN: usize = 64;
/// The count the pilot compares with one.
pub const HIGH: u32 = 4;
/// One sample when the variance at one is below this times the variance at [`HIGH`].
const NEGLIGIBLE: f64 = 1.1;

/// What the pilot measured and chose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pilot {
    /// The chosen samples per area light at the first diffuse vertex.
    pub light_samples: u32,
    /// Estimated image variance (sum over the pilot pixels of the variance of a 32-sample
    /// mean, RGB summed) at one and at four samples.
    pub variance: [f64; 2],
}

/// Whether a pilot decides the light-sample count of a uniform render of `s` for `scene`: the
/// count is automatic
/// (`automatic`: the scene and the command line leave it open), the integrator is Cook's
/// distributed tracer (the path tracer takes one; the photon integrator keeps the rule of
/// [`Scene::auto_light_samples`], since its per-pass photon maps would have to be built for
/// the pilot too), some light is an area light (point lights are exact with one) and the
/// rule's count (in `s`) is more than one.
#[must_use]
pub fn applies(scene: &Scene, s: &RenderSettings, automatic: bool) -> bool {
    automatic
        && s.integrator == IntegratorKind::Distributed
        && s.light_samples > 1
        && scene.lights.iter().any(|l| !l.is_delta())
}

/// `s` with its light-sample count measured when [`applies`] (else unchanged), and the pilot.
#[must_use]
pub fn resolve(scene: &Scene, s: RenderSettings, automatic: bool, threads: usize) -> (RenderSettings, Option<Pilot>) {
    if !applies(scene, &s, automatic) {
        return (s, None);
    }
    let p = measure(scene, &s, threads);
    (RenderSettings { light_samples: p.light_samples, ..s }, Some(p))
}

/// Measures whether `s` (whose light-sample count is the rule's) takes one sample instead for
/// `scene` (see the module comment), on `threads` threads; the result does not depend on the
/// thread count.
#[must_use]
pub fn measure(scene: &Scene, s: &RenderSettings, threads: usize) -> Pilot {
    let v1 = pilot_variance(scene, &RenderSettings { light_samples: 1, ..*s }, threads);
    let v4 = pilot_variance(scene, &RenderSettings { light_samples: HIGH, ..*s }, threads);
    Pilot { light_samples: choose([v1, v4], s.light_samples), variance: [v1, v4] }
}

/// One sample if the measured variances say light sampling makes next to none of the noise,
/// else `rule` (also when the estimates are not finite).
fn choose([v1, v4]: [f64; 2], rule: u32) -> u32 {
    if !(v1.is_finite() && v4.is_finite()) {
        return rule;
    }
    if v1 <= NEGLIGIBLE * v4 { 1 } else { rule }
}

/// The pilot's estimated image variance at the settings' light-sample count.
fn pilot_variance(scene: &Scene, s: &RenderSettings, threads: usize) -> f64 {
    let pixels: Vec<(u32, u32)> = (first(s.height)..s.height)
        .step_by(STEP as usize)
        .flat_map(|y| (first(s.width)..s.width).step_by(STEP as usize).map(move |x| (x, y)))
        .collect();
    // Runs of pixels handed out in turn, so that a costly region does not leave a thread idle;
    // each run's sum lands in its own slot (an f64's bits).
    let runs: Vec<&[(u32, u32)]> = pixels.chunks(RUN).collect();
    let sums: Vec<AtomicU64> = runs.iter().map(|_| AtomicU64::new(0)).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..threads.max(1) {
            sc.spawn(|| {
                let mut stats = Stats::default();
                let mut sampler = PixelSampler::new(s.sampler, s.seed);
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(run) = runs.get(k) else { break };
                    let d2: f64 = run.iter().map(|&(x, y)| pixel_d2(scene, s, &mut sampler, x, y, &mut stats)).sum();
                    sums[k].store(d2.to_bits(), Ordering::Relaxed);
                }
            });
        }
    });
    // Summed in run order, whichever thread took a run: the same total on any thread count.
    sums.iter().map(|b| f64::from_bits(b.load(Ordering::Relaxed))).sum()
}

/// The first pilot coordinate of an axis of `n` pixels: the middle of the first step.
fn first(n: u32) -> u32 {
    (STEP / 2).min(n.saturating_sub(1))
}

/// Samples [0, SAMPLES) of pixel (x, y): the squared difference of the two halves' means over
/// four, RGB summed.
fn pixel_d2(scene: &Scene, s: &RenderSettings, sampler: &mut PixelSampler, x: u32, y: u32, stats: &mut Stats) -> f64 {
    let pixel = y * s.width + x;
    let mut half = [[0f64; 3]; 2];
    for i in 0..SAMPLES {
        sampler.start(pixel, i);
        let v = render_sample(scene, s, sampler, x, y, stats);
        let h = &mut half[(i >= SAMPLES / 2) as usize];
        for (c, a) in h.iter_mut().enumerate() {
            *a += f64::from(v[c]);
        }
    }
    let n = f64::from(SAMPLES / 2);
    (0..3).map(|c| ((half[0][c] - half[1][c]) / n).powi(2) / 4.0).sum()
}

#[cfg(test)]
mod tests {
    use super::choose;

    #[test]
    fn noise_the_shadow_rays_do_not_remove_takes_one_sample() {
        // A light's edge in the frame: the same variance at both counts.
        assert_eq!(choose([6.785, 6.757], 4), 1);
        // Soft shadows (P1): four samples cut the variance 4.9x; the rule's count stays.
        assert_eq!(choose([8.1e-4, 1.66e-4], 4), 4);
        // A wide lens (V1): at 32 samples the light's share is a fifth; the rule's count stays.
        assert_eq!(choose([4.25e-3, 3.43e-3], 4), 4);
        assert_eq!(choose([1.41e-3, 1.02e-3], 2), 2);
        // No noise at all: one; non-finite estimates: the rule.
        assert_eq!(choose([0.0, 0.0], 4), 1);
        assert_eq!(choose([f64::NAN, 1.0], 4), 4);
        assert_eq!(choose([1.0, f64::INFINITY], 2), 2);
    }
}
