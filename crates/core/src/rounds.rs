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

use crate::film::{Block, Film};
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

/// The next round of an adaptive render over `scope` (the whole image when `None`) from its
/// state, the film and each pixel's last d²: the counts each pixel is to have after it, or why
/// there is none; with the scope's estimate (infinite while pixels catch up). The one decision
/// [`AdaptiveState::next`](crate::adaptive::AdaptiveState::next) (`render --noise`, the farm)
/// and the progressive `Renderer`'s [`Rounds`] make.
///
/// Pixels of the scope below `2·half` samples catch up first: 0 to `half` (the first, uniform
/// round), `half` to `2·half` (the second, which gives every pixel a half-difference). Then
/// the rounds go through the [`Estimate`] of the scope: none once it is at most `rel_error`,
/// none when no pixel can double within `max_spp`.
pub(crate) fn next_round(
    film: &Film,
    d2: &[f64],
    (half, rel_error, max_spp): (u32, f64, u32),
    scope: Option<Block>,
) -> (Result<Vec<u32>, Stop>, f64) {
    let have = &film.count;
    let w = film.width;
    let inside = |i: usize| scope.is_none_or(|r| r.contains(i as u32 % w, i as u32 / w));
    if (0..have.len()).any(|i| inside(i) && have[i] < 2 * half) {
        let want = have
            .iter()
            .enumerate()
            .map(|(i, &n)| match n {
                n if !inside(i) || n >= 2 * half => n,
                n if n < half => half,
                _ => 2 * half,
            })
            .collect();
        return (Ok(want), f64::INFINITY);
    }
    let est = Estimate::new(film, d2, scope);
    let estimate = est.rel_error();
    if estimate <= rel_error {
        return (Err(Stop::Target), estimate);
    }
    let want = est.allocate(have, rel_error, max_spp);
    (if want == *have { Err(Stop::MaxSpp) } else { Ok(want) }, estimate)
}

/// The d² = |A − B|²/(4·3) of a pixel whose mean was `a` over its first n samples and `b` over
/// the next n.
#[inline]
pub(crate) fn half_d2(a: glam::Vec3A, b: glam::Vec3A) -> f64 {
    let diff = a - b;
    f64::from(diff.dot(diff)) / 12.0
}

/// The rounds of an adaptive render stepped block by block, as the progressive `Renderer`
/// renders them: [`next_round`] over the render region (if any) when the last round is
/// committed, each finished block of the round added with the d² of the pixels it doubles.
/// Without a region these are exactly the rounds of `render --noise`.
#[derive(Clone, Debug)]
pub(crate) struct Rounds {
    /// Samples each pixel will have after the planned round.
    pub(crate) want: Vec<u32>,
    /// Each pixel's last half-difference d² (see [`Estimate::new`]).
    d2: Vec<f64>,
    /// Samples of the first round, the target and the cap (see [`next_round`]).
    goal: (u32, f64, u32),
    /// The estimate of the scope last planned (infinite while pixels catch up).
    pub(crate) estimate: f64,
    /// The scope `want` was planned for, and why there is no round for it.
    planned: Option<(Option<Block>, Option<Stop>)>,
}

impl Rounds {
    /// Before the first round, with `target`'s first round (see [`AdaptiveTarget::min_spp`]).
    pub(crate) fn new(px: usize, target: &AdaptiveTarget) -> Self {
        let max_spp = target.max_spp.max(2);
        let half = (target.min_spp.max(4) / 2).min(max_spp / 2).max(1);
        Self {
            want: vec![0; px],
            d2: vec![0.0; px],
            goal: (half, target.rel_error, max_spp),
            estimate: f64::INFINITY,
            planned: None,
        }
    }

    /// Plans the next round over `scope` from `film` (every round before it committed)
    /// unless it is planned already; returns why there is none.
    pub(crate) fn plan(&mut self, film: &Film, scope: Option<Block>) -> Option<Stop> {
        if let Some((s, stop)) = self.planned
            && s == scope
        {
            return stop;
        }
        let (next, estimate) = next_round(film, &self.d2, self.goal, scope);
        self.estimate = estimate;
        let stop = match next {
            Ok(want) => {
                self.want = want;
                None
            }
            Err(stop) => {
                self.want.clone_from(&film.count);
                Some(stop)
            }
        };
        self.planned = Some((scope, stop));
        stop
    }

    /// Adds block `b`'s samples of the planned round (`round`, a film of the block) to
    /// `film`, with the d² of the pixels whose samples it doubles.
    pub(crate) fn absorb(&mut self, film: &mut Film, b: Block, round: &Film) {
        for (k, i) in b.pixels(film.width).enumerate() {
            if self.want[i] > film.count[i] && film.count[i] > 0 {
                self.d2[i] = half_d2(film.mean(i), round.mean(k));
            }
        }
        film.merge_block(b.x0, b.y0, round);
    }

    /// Every block of the planned round is in the film.
    pub(crate) fn finish(&mut self) {
        self.planned = None;
    }

    /// The variance of the mean of pixel `i`, with `count` samples in the film, that the
    /// estimate acts on (before smoothing): its last d², once it has one.
    pub(crate) fn pixel_variance(&self, i: usize, count: u32) -> Option<f64> {
        (count >= 2 * self.goal.0).then_some(self.d2[i])
    }
}

/// The error estimate of every pixel (also [`crate::adaptive::AdaptiveState`]'s), and of the
/// image or a region of it.
pub(crate) struct Estimate {
    /// Squared error of each pixel's mean, averaged over channels and its 3×3 neighbourhood.
    e2: Vec<f64>,
    /// The pixels estimated (every one without a scope), row by row.
    scope: Option<Block>,
    width: u32,
    /// Mean radiance of those pixels (over pixels and channels).
    mean: f64,
}

impl Estimate {
    /// From the film and each pixel's last half-difference d² = |A − B|²/(4·3), of the
    /// pixels of `scope` (all without one).
    pub(crate) fn new(film: &Film, d2: &[f64], scope: Option<Block>) -> Self {
        let (w, h) = (film.width as usize, film.height as usize);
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
        let mut est = Self { e2, scope, width: film.width, mean: 0.0 };
        let sum: f64 = est.pixels().map(|i| f64::from(film.mean(i).element_sum()) / 3.0).sum();
        est.mean = sum / est.len().max(1) as f64;
        est
    }

    fn pixels(&self) -> Box<dyn Iterator<Item = usize> + '_> {
        match self.scope {
            None => Box::new(0..self.e2.len()),
            Some(r) => Box::new(r.pixels(self.width)),
        }
    }

    fn len(&self) -> usize {
        self.scope.map_or(self.e2.len(), |r| (r.w * r.h) as usize)
    }

    /// Estimated relative RMSE of the image (or region).
    pub(crate) fn rel_error(&self) -> f64 {
        if self.mean <= 0.0 {
            return if self.pixels().all(|i| self.e2[i] == 0.0) { 0.0 } else { f64::INFINITY };
        }
        (self.pixels().map(|i| self.e2[i]).sum::<f64>() / self.len() as f64).sqrt() / self.mean
    }

    /// The counts of the next round: the pixels below σ_p·Σσ/(P·τ²μ²) double (within
    /// `max_spp`); with no target, every pixel does. Pixels outside the scope keep theirs.
    pub(crate) fn allocate(&self, have: &[u32], target: f64, max_spp: u32) -> Vec<u32> {
        let p = self.len() as f64;
        let sigma = |i: usize| (self.e2[i] * f64::from(have[i])).sqrt();
        let total: f64 = self.pixels().map(sigma).sum();
        let budget = p * (target * self.mean).powi(2);
        let double = |n: u32| if n.saturating_mul(2) <= max_spp { 2 * n } else { n };
        let mut want = have.to_vec();
        let mut changed = false;
        for i in self.pixels() {
            let n = have[i];
            if budget <= 0.0 || sigma(i) * total / budget > f64::from(n) {
                want[i] = double(n);
                changed |= want[i] != n;
            }
        }
        if !changed {
            // Above target, yet every pixel is at its share (the estimate of the shares is
            // rounded by doubling): the pixels with more than the average error double.
            let avg = self.pixels().map(|i| self.e2[i]).sum::<f64>() / p;
            for i in self.pixels() {
                if self.e2[i] >= avg {
                    want[i] = double(have[i]);
                }
            }
        }
        want
    }
}
