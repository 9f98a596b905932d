//! Per-pixel adaptive sampling: a first round of `min_spp` samples everywhere, then rounds that
//! give more samples only to the pixels that need them to reach a target relative error of
//! the image.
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
//!
//! **Splitting.** The state after round r ([`AdaptiveState`]: the film and every pixel's last
//! d²) decides round r + 1's plan ([`AdaptiveState::next`]), so a round can be split by tiles
//! (the 16×16 blocks of [`crate::render::blocks`], by index): each worker, given the state,
//! makes the same plan and renders only its tiles' ranges ([`render_round`]); the state plus
//! every tile's [`RoundPart`] is exactly the next state, which partial files carry between
//! machines ([`crate::partial`]).

pub use crate::film::tile_count;
pub use crate::rounds::{AdaptiveTarget, DEFAULT_MIN_SPP, Stop};

use crate::film::Film;
use crate::integrator::pass::{PassData, PassPlan, PassWork};
use crate::partial::{AdaptiveHeader, AdaptivePixels, Partial, PartialHeader, SampleSet};
use crate::render::{BLOCK, Block, blocks, render_blocks, render_pixel};
use crate::rounds::{half_d2, next_round};
use crate::sampling::PixelSampler;
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::stats::Stats;
use std::ops::Range;
use std::time::Instant;

impl AdaptiveTarget {
    /// The target a partial's header records (no deadline: a time budget is not part of the
    /// state, only of when one process stops).
    #[must_use]
    pub fn from_header(h: &AdaptiveHeader) -> Self {
        Self { rel_error: h.noise, min_spp: h.min_spp, max_spp: h.max_spp, deadline: None }
    }

    fn max_spp(&self) -> u32 {
        self.max_spp.max(2)
    }

    /// Samples of the first round (and of the second, which doubles every pixel).
    fn half(&self) -> u32 {
        (self.min_spp.max(4) / 2).min(self.max_spp() / 2).max(1)
    }
}

/// What [`render_adaptive`] returns.
#[derive(Clone, Debug)]
pub struct AdaptiveRender {
    /// The state at the end: its film's per-pixel counts are the samples each pixel got, its
    /// round the rounds rendered (the first, uniform one included).
    pub state: AdaptiveState,
    /// Work done.
    pub stats: Stats,
    /// Estimated relative RMSE of the image at the end (half-buffer estimate).
    pub rel_error: f64,
    /// Why it stopped.
    pub stop: Stop,
}

/// The state of an adaptive render after its first `round` rounds: a function of the scene,
/// the settings, the target and `round` alone.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveState {
    /// Every pixel's samples [0, n_p).
    pub film: Film,
    /// Each pixel's last half-difference d² = |A − B|²/(4·3) (0 before round 2).
    pub d2: Vec<f64>,
    /// Rounds rendered.
    pub round: u32,
}

/// What comes after a state.
#[derive(Clone, Debug, PartialEq)]
pub enum Next {
    /// Round `round + 1` gives pixel p samples `film.count[p]..want[p]`.
    Round(Vec<u32>),
    /// The render is finished.
    Stop(Stop),
}

impl AdaptiveState {
    /// Before the first round: no samples.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self { film: Film::new(width, height), d2: vec![0.0; width as usize * height as usize], round: 0 }
    }

    /// The next round's plan, or why there is none, and the estimated relative RMSE of the
    /// image now (infinite before round 2: the first two rounds always run, the second
    /// doubling every pixel so that every pixel has a half-difference); see
    /// [`crate::rounds::next_round`].
    #[must_use]
    pub fn next(&self, target: &AdaptiveTarget) -> (Next, f64) {
        let goal = (target.half(), target.rel_error, target.max_spp());
        let (next, rel_error) = next_round(&self.film, &self.d2, goal, None);
        (next.map_or_else(Next::Stop, Next::Round), rel_error)
    }

    /// Adds a round's part (of some or all tiles): its samples, and the d² of the pixels it
    /// rendered.
    pub fn absorb(&mut self, part: &RoundPart) {
        self.film.merge(&part.film);
        for (i, d) in self.d2.iter_mut().enumerate() {
            if part.film.count[i] > 0 {
                *d = part.d2[i];
            }
        }
        self.round = part.round;
    }

    /// The state held by an adaptive partial: every tile of its round and every pixel's
    /// samples from index 0 (else why not, naming what is missing).
    pub fn from_partial(p: &Partial) -> Result<Self, String> {
        let (Some(h), Some(px)) = (&p.header.adaptive, &p.pixels) else {
            return Err("a uniform partial (a sample range), not the state of an adaptive render".into());
        };
        let (w, h_px) = (p.film.width, p.film.height);
        let all = tile_count(w, h_px);
        if h.tiles.as_prefix() != Some(all) {
            let missing: Vec<String> =
                h.tiles.gaps_below(all).iter().map(|r| format!("{}..{}", r.start, r.end)).collect();
            return Err(format!(
                "holds tiles {} of round {} but the image has tiles 0..{all}: tiles {} are missing",
                h.tiles,
                h.round,
                missing.join(",")
            ));
        }
        for i in 0..p.film.len() {
            if px.first[i] != 0 || p.film.count[i] == 0 {
                let (x, y) = (i as u32 % w, i as u32 / w);
                return Err(format!(
                    "pixel ({x}, {y}) holds samples {}..{}, not 0..n: this is round {}'s part without the state of round {} it continues; merge them",
                    px.first[i],
                    px.first[i] + p.film.count[i],
                    h.round,
                    h.round.saturating_sub(1)
                ));
            }
        }
        Ok(Self { film: p.film.clone(), d2: px.d2.clone(), round: h.round })
    }

    /// The state as a partial (`base`: the header of the scene and settings).
    #[must_use]
    pub fn to_partial(&self, base: &PartialHeader, target: &AdaptiveTarget) -> Partial {
        let tiles = SampleSet::from_range(0..tile_count(self.film.width, self.film.height));
        let pixels = AdaptivePixels { first: vec![0; self.film.len()], d2: self.d2.clone() };
        Partial::adaptive(adaptive_header(base, target, self.round, tiles), self.film.clone(), pixels)
    }
}

/// The header of an adaptive partial of round `round` holding `tiles`.
fn adaptive_header(base: &PartialHeader, t: &AdaptiveTarget, round: u32, tiles: SampleSet) -> PartialHeader {
    let adaptive = AdaptiveHeader { noise: t.rel_error, min_spp: t.min_spp, max_spp: t.max_spp, round, tiles };
    PartialHeader { samples: SampleSet::default(), adaptive: Some(adaptive), ..base.clone() }
}

/// One round's samples of some tiles.
#[derive(Clone, Debug, PartialEq)]
pub struct RoundPart {
    /// The round (1 for the first).
    pub round: u32,
    /// Tile indices rendered.
    pub tiles: SampleSet,
    /// Pixel p's first sample index here (0 where the part holds none).
    pub first: Vec<u32>,
    /// The samples.
    pub film: Film,
    /// The new d² of the pixels rendered (0 elsewhere).
    pub d2: Vec<f64>,
}

impl RoundPart {
    /// The part as a partial (`base`: the header of the scene and settings).
    #[must_use]
    pub fn to_partial(&self, base: &PartialHeader, target: &AdaptiveTarget) -> Partial {
        let pixels = AdaptivePixels { first: self.first.clone(), d2: self.d2.clone() };
        Partial::adaptive(adaptive_header(base, target, self.round, self.tiles.clone()), self.film.clone(), pixels)
    }
}

/// Renders `scene` adaptively until `target` (see the module comment) on `threads` threads.
#[must_use]
pub fn render_adaptive(scene: &Scene, s: &RenderSettings, target: &AdaptiveTarget, threads: usize) -> AdaptiveRender {
    render_adaptive_from(scene, s, target, AdaptiveState::new(s.width, s.height), threads)
}

/// Continues an adaptive render from `state` (a render of the same scene, settings and
/// target) until `target`: the result is the one [`render_adaptive`] gives.
#[must_use]
pub fn render_adaptive_from(
    scene: &Scene,
    s: &RenderSettings,
    target: &AdaptiveTarget,
    mut state: AdaptiveState,
    threads: usize,
) -> AdaptiveRender {
    let all = SampleSet::from_range(0..tile_count(s.width, s.height));
    let mut stats = Stats::default();
    let rounds = PassPlan::new(scene, s).rounds();
    loop {
        let (next, rel_error) = state.next(target);
        let stop = match next {
            Next::Stop(Stop::Target) => Some(Stop::Target),
            _ if state.round >= 2 && target.deadline.is_some_and(|d| Instant::now() >= d) => Some(Stop::Time),
            Next::Stop(stop) => Some(stop),
            Next::Round(want) => {
                let (part, st) = render_round_with(scene, s, &state, &want, &all, threads, &rounds);
                stats += st;
                state.absorb(&part);
                None
            }
        };
        if let Some(stop) = stop {
            return AdaptiveRender { state, stats, rel_error, stop };
        }
    }
}

/// Index of a block among [`blocks`] (row by row).
fn tile_index(b: Block, width: u32) -> u32 {
    (b.y0 / BLOCK) * width.div_ceil(BLOCK) + b.x0 / BLOCK
}

/// Which tiles a worker renders: `A..B` (tile indices, row by row) or `K/N`, the K-th (from 0)
/// of N contiguous runs of tiles with nearly equal planned samples (so every worker of a round
/// gets about the same work, whatever the plan).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TileSpec {
    /// Tiles `A..B`.
    Range(Range<u32>),
    /// Share K of N.
    Share {
        /// Which share, from 0.
        k: u32,
        /// Of how many.
        n: u32,
    },
}

impl TileSpec {
    /// Parses `A..B` or `K/N`.
    pub fn parse(text: &str) -> Result<Self, String> {
        if let Some((k, n)) = text.split_once('/') {
            let k: u32 = k.trim().parse().map_err(|_| format!("`{text}`: `{k}` is not a share index"))?;
            let n: u32 = n.trim().parse().map_err(|_| format!("`{text}`: `{n}` is not a number of shares"))?;
            if n == 0 || k >= n {
                return Err(format!("`{text}`: need K < N (share K of N, from 0)"));
            }
            return Ok(Self::Share { k, n });
        }
        crate::partial::parse_range(text)
            .map(Self::Range)
            .map_err(|e| format!("{e} (expected tiles A..B or a share K/N)"))
    }

    /// The tiles of a round that gives pixel p samples `have[p]..want[p]` of a `width ×
    /// height` image.
    pub fn resolve(&self, width: u32, height: u32, have: &[u32], want: &[u32]) -> Result<SampleSet, String> {
        let all = tile_count(width, height);
        match *self {
            Self::Range(ref r) if r.end > all => {
                Err(format!("tiles {}..{}: the {width}x{height} image has tiles 0..{all}", r.start, r.end))
            }
            Self::Range(ref r) => Ok(SampleSet::from_range(r.clone())),
            Self::Share { k, n } => {
                let mut work = vec![0u64; all as usize];
                for b in blocks(width, height) {
                    let t = tile_index(b, width) as usize;
                    for y in b.y0..b.y0 + b.h {
                        for x in b.x0..b.x0 + b.w {
                            let p = (y * width + x) as usize;
                            work[t] += u64::from(want[p] - have[p]);
                        }
                    }
                }
                // Pixels given nothing cost next to nothing; only a round without samples (no
                // round is) would split by tile count.
                if work.iter().all(|&w| w == 0) {
                    work.fill(1);
                }
                // Tile t goes to the share its work's midpoint falls in (integers, so every
                // worker splits alike); midpoints rise with t, so shares are contiguous.
                let total: u128 = work.iter().map(|&w| u128::from(w)).sum();
                let (mut before, mut first, mut end) = (0u128, None, 0);
                for (t, &w) in work.iter().enumerate() {
                    // (Tiles without work after the last with some have their midpoint at the
                    // end: they go to the last share.)
                    let share = (((2 * before + u128::from(w)) * u128::from(n) / (2 * total)) as u32).min(n - 1);
                    if share == k {
                        first.get_or_insert(t as u32);
                        end = t as u32 + 1;
                    }
                    before += u128::from(w);
                }
                Ok(first.map_or_else(SampleSet::default, |a| SampleSet::from_range(a..end)))
            }
        }
    }
}

/// Renders round `state.round + 1` of the pixels of `tiles`: pixel p's samples
/// `state.film.count[p]..want[p]`, and the d² of the half it completes.
#[must_use]
pub fn render_round(
    scene: &Scene,
    s: &RenderSettings,
    state: &AdaptiveState,
    want: &[u32],
    tiles: &SampleSet,
    threads: usize,
) -> (RoundPart, Stats) {
    render_round_with(scene, s, state, want, tiles, threads, &PassPlan::new(scene, s).rounds())
}

/// [`render_round`] with the rounds' light paths traced so far (see [`PassPlan::rounds`]).
fn render_round_with(
    scene: &Scene,
    s: &RenderSettings,
    state: &AdaptiveState,
    want: &[u32],
    tiles: &SampleSet,
    threads: usize,
    rounds: &PassWork,
) -> (RoundPart, Stats) {
    let have = &state.film.count;
    // The indices some pixel of these tiles takes, whose light paths (if any) the round traces.
    let (mut lo, mut hi) = (u32::MAX, 0);
    for b in blocks(s.width, s.height).into_iter().filter(|&b| tiles.contains(tile_index(b, s.width))) {
        for p in b.pixels(s.width).filter(|&p| have[p] < want[p]) {
            (lo, hi) = (lo.min(have[p]), hi.max(want[p]));
        }
    }
    let work = rounds.within(lo.min(hi)..hi);
    let (film, stats) = render_blocks(
        s,
        threads,
        |stats| work.resolve(scene, stats, &|| false).expect("never cancelled"),
        |pass, b, stats| {
            tiles.contains(tile_index(b, s.width)).then(|| render_block_round(scene, s, b, have, want, pass, stats))
        },
    );
    let mut d2 = vec![0f64; film.len()];
    let mut first = vec![0u32; film.len()];
    for i in 0..film.len() {
        if film.count[i] > 0 {
            first[i] = have[i];
            // The first round has no earlier half to compare with.
            if have[i] > 0 {
                d2[i] = half_d2(state.film.mean(i), film.mean(i));
            }
        }
    }
    (RoundPart { round: state.round + 1, tiles: tiles.clone(), first, film, d2 }, stats)
}

/// One block of [`render_round`].
fn render_block_round(
    scene: &Scene,
    s: &RenderSettings,
    b: Block,
    have: &[u32],
    want: &[u32],
    pass: &PassData<'_>,
    stats: &mut Stats,
) -> Film {
    let mut film = Film::new(b.w, b.h);
    let mut sampler = PixelSampler::new(s.sampler, s.seed);
    let raster = scene.camera.raster(s.width, s.height);
    for by in 0..b.h {
        for bx in 0..b.w {
            let (x, y) = (b.x0 + bx, b.y0 + by);
            let pixel = (y * s.width + x) as usize;
            let i = (by * b.w + bx) as usize;
            let range = have[pixel]..want[pixel];
            render_pixel(scene, s, &raster, &mut sampler, (x, y), range, pass, stats, |vs| film.add_all(i, vs));
        }
    }
    film
}
