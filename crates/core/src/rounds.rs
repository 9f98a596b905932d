//! The rounds of per-pixel adaptive sampling: a first round of `min_spp` samples everywhere,
//! then rounds that give more samples only to the pixels that need them to reach a target
//! relative error of the image; what each finished round decides. Pure functions of films:
//! `adaptive` renders the rounds on the worker pool, the progressive `Renderer` block by block.
//!
//! **Error estimate.** A pixel's count only ever doubles, from n to 2n, so its samples are two
//! halves of equal size, [0, n) and [n, 2n), and the difference of their means A and B
//! estimates the error of the full mean M = (A + B)/2: E[(A − B)²] = Var A + Var B = 4·Var M
//! for independent halves. Halves by index range, not by index parity: every other point of
//! a Sobol' sequence covers only half of the pixel, so parity halves would measure the image's
//! gradient across the pixel, while each prefix half of a power-of-two count is a net of its
//! own. For Sobol' the estimate is on the safe side (its means converge faster than 1/√n).
//! One pixel's difference is a single noisy draw: it is averaged over its 3×3 neighbourhood.
//!
//! **Allocation.** The goal is the image's relative RMSE, sqrt(mean over pixels of e²)/μ with
//! μ the image mean: every pixel counts in absolute terms, so the dark ones have the image
//! mean as their floor and bright edges (a light in the frame, a defocused highlight) get the
//! samples their error calls for. The fewest samples that reach the target give pixel p
//! n_p ∝ σ_p, its per-sample deviation (minimise Σ n_p subject to Σ σ_p²/n_p = P·τ²μ²); each
//! round doubles the pixels still below their n_p.
//!
//! **Determinism.** Counts are a function of the films, whose sums are exact integers, and a
//! pixel's samples are always its indices [0, n_p): the image is a function of the scene, the
//! settings and the target, whatever the thread count, and equals a render of exactly those
//! per-pixel ranges.

use crate::film::Film;
use std::time::Instant;

/// Samples of the first, uniform round when not told otherwise: enough for the half-buffer
/// difference to be meaningful in most pixels.
pub const DEFAULT_MIN_SPP: u32 = 16;

/// When [`render_adaptive`](crate::adaptive::render_adaptive) stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveTarget {
    /// Estimated relative RMSE of the image to reach (0: none, stop by spp or time).
    pub rel_error: f64,
    /// Samples every pixel gets in the first round (rounded up to even, at least 4).
    pub min_spp: u32,
    /// Most samples any pixel gets.
    pub max_spp: u32,
    /// Stop after the round during which this instant passes.
    pub deadline: Option<Instant>,
}

/// Why [`render_adaptive`](crate::adaptive::render_adaptive) stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The estimated error reached the target.
    Target,
    /// Every pixel that needs more has `max_spp`.
    MaxSpp,
    /// The time budget ran out (after a whole round).
    Time,
}

/// The rounds of an adaptive render as a state machine, so that
/// [`render_adaptive`](crate::adaptive::render_adaptive) and the progressive `Renderer` (which
/// renders each round on its workers, block by block) make the same rounds: the next round's
/// per-pixel ranges, and what a finished round decides.
#[derive(Clone, Debug)]
pub(crate) struct Rounds {
    /// Samples each pixel has before the next round, and will have after it.
    pub(crate) have: Vec<u32>,
    pub(crate) want: Vec<u32>,
    /// Each pixel's last half-difference d² (see [`Estimate::new`]).
    d2: Vec<f64>,
    /// Rounds committed.
    pub(crate) done: u32,
    /// The goal (only `rel_error` and `max_spp` are read after the start).
    pub(crate) rel_error: f64,
    max_spp: u32,
    /// The estimate after the last round.
    pub(crate) estimate: f64,
}

impl Rounds {
    /// Before the first, uniform round of `min_spp / 2` samples (rounded as described on
    /// [`AdaptiveTarget::min_spp`]).
    pub(crate) fn new(px: usize, target: &AdaptiveTarget) -> Self {
        let max_spp = target.max_spp.max(2);
        let half = (target.min_spp.max(4) / 2).min(max_spp / 2).max(1);
        Self {
            have: vec![0; px],
            want: vec![half; px],
            d2: vec![0.0; px],
            done: 0,
            rel_error: target.rel_error,
            max_spp,
            estimate: f64::INFINITY,
        }
    }

    /// Adds `round` (samples `have..want` of each pixel) to `film`, and decides the next round;
    /// returns why to stop, with the final estimate, when this was the last.
    pub(crate) fn commit(&mut self, film: &mut Film, round: &Film, deadline: Option<Instant>) -> Option<(Stop, f64)> {
        self.done += 1;
        if self.done == 1 {
            // The first round has no halves to compare: the second doubles every pixel.
            film.merge(round);
            self.have.clone_from(&self.want);
            self.want = self.have.iter().map(|&n| 2 * n).collect();
            return None;
        }
        for (i, d) in self.d2.iter_mut().enumerate() {
            if self.want[i] > self.have[i] {
                let diff = film.mean(i) - round.mean(i);
                *d = f64::from(diff.dot(diff)) / 12.0;
            }
        }
        film.merge(round);
        self.have.clone_from(&self.want);
        let est = Estimate::new(film, &self.d2);
        self.estimate = est.rel_error();
        let stop = if self.estimate <= self.rel_error {
            Some(Stop::Target)
        } else if deadline.is_some_and(|d| Instant::now() >= d) {
            Some(Stop::Time)
        } else {
            self.want = est.allocate(&self.have, self.rel_error, self.max_spp);
            (self.want == self.have).then_some(Stop::MaxSpp)
        };
        stop.map(|s| (s, self.estimate))
    }
}

/// The error estimate of every pixel (also [`crate::adaptive::AdaptiveState`]'s).
pub(crate) struct Estimate {
    /// Squared error of each pixel's mean, averaged over channels and its 3×3 neighbourhood.
    e2: Vec<f64>,
    /// Mean radiance of the image (over pixels and channels).
    mean: f64,
}

impl Estimate {
    /// From the film and each pixel's last half-difference d² = |A − B|²/(4·3).
    pub(crate) fn new(film: &Film, d2: &[f64]) -> Self {
        let (w, h) = (film.width as usize, film.height as usize);
        let sum: f64 = (0..w * h).map(|i| f64::from(film.mean(i).element_sum()) / 3.0).sum();
        let mut e2 = vec![0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                let (mut acc, mut n) = (0f64, 0u32);
                for yy in y.saturating_sub(1)..(y + 2).min(h) {
                    for xx in x.saturating_sub(1)..(x + 2).min(w) {
                        acc += d2[yy * w + xx];
                        n += 1;
                    }
                }
                e2[y * w + x] = acc / f64::from(n);
            }
        }
        Self { e2, mean: sum / (w * h).max(1) as f64 }
    }

    /// Estimated relative RMSE of the image.
    pub(crate) fn rel_error(&self) -> f64 {
        if self.mean <= 0.0 {
            return if self.e2.iter().all(|&e| e == 0.0) { 0.0 } else { f64::INFINITY };
        }
        (self.e2.iter().sum::<f64>() / self.e2.len() as f64).sqrt() / self.mean
    }

    /// The counts of the next round: the pixels below σ_p·Σσ/(P·τ²μ²) double (within
    /// `max_spp`); with no target, every pixel does.
    pub(crate) fn allocate(&self, have: &[u32], target: f64, max_spp: u32) -> Vec<u32> {
        let p = self.e2.len() as f64;
        let sigma: Vec<f64> = self.e2.iter().zip(have).map(|(&e2, &n)| (e2 * f64::from(n)).sqrt()).collect();
        let total: f64 = sigma.iter().sum();
        let budget = p * (target * self.mean).powi(2);
        let double = |n: u32| if n.saturating_mul(2) <= max_spp { 2 * n } else { n };
        let mut want: Vec<u32> = have
            .iter()
            .zip(&sigma)
            .map(|(&n, &sd)| if budget <= 0.0 || sd * total / budget > f64::from(n) { double(n) } else { n })
            .collect();
        if want == have {
            // Above target, yet every pixel is at its share (the estimate of the shares is
            // rounded by doubling): the pixels with more than the average error double.
            let avg = self.e2.iter().sum::<f64>() / p;
            for ((w, &n), &e2) in want.iter_mut().zip(have).zip(&self.e2) {
                if e2 >= avg {
                    *w = double(n);
                }
            }
        }
        want
    }
}
