//! Per-pixel adaptive sampling: a first round of `min_spp` samples everywhere, then rounds that
//! give more samples only to the pixels that need them to reach a target relative error of
//! the image. This module renders them on the worker pool (`render --noise`, `--time-limit`);
//! the rounds themselves, estimate and allocation, are [`crate::rounds`], which the progressive
//! `Renderer` steps too.

use crate::film::Film;
use crate::render::{Block, render_blocks, render_pixel_batched, render_sample};
use crate::rounds::Rounds;
pub use crate::rounds::{AdaptiveTarget, DEFAULT_MIN_SPP, Stop};
use crate::sampling::PixelSampler;
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::stats::Stats;

/// What [`render_adaptive`] returns.
#[derive(Clone, Debug)]
pub struct AdaptiveRender {
    /// The accumulated film; its per-pixel counts are the samples each pixel got.
    pub film: Film,
    /// Work done.
    pub stats: Stats,
    /// Rounds rendered (the first, uniform one included).
    pub rounds: u32,
    /// Estimated relative RMSE of the image at the end (half-buffer estimate).
    pub rel_error: f64,
    /// Why it stopped.
    pub stop: Stop,
}

/// Renders `scene` adaptively until `target` (see [`crate::rounds`]) on `threads` threads.
#[must_use]
pub fn render_adaptive(scene: &Scene, s: &RenderSettings, target: &AdaptiveTarget, threads: usize) -> AdaptiveRender {
    let px = (s.width * s.height) as usize;
    let mut rounds = Rounds::new(px, target);
    let mut film = Film::new(s.width, s.height);
    let mut stats = Stats::default();
    loop {
        let (round, st) = render_round(scene, s, &rounds.have, &rounds.want, threads);
        stats += st;
        if let Some((stop, rel_error)) = rounds.commit(&mut film, &round, target.deadline) {
            return AdaptiveRender { film, stats, rounds: rounds.done, rel_error, stop };
        }
    }
}

/// Renders samples `have[p]..want[p]` of every pixel `p`.
fn render_round(scene: &Scene, s: &RenderSettings, have: &[u32], want: &[u32], threads: usize) -> (Film, Stats) {
    render_blocks(s, threads, |_| (), |(), b, stats| Some(render_block_round(scene, s, b, have, want, stats)))
}

/// One block of [`render_round`].
fn render_block_round(
    scene: &Scene,
    s: &RenderSettings,
    b: Block,
    have: &[u32],
    want: &[u32],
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
            if sampler.resumable() {
                render_pixel_batched(scene, s, &raster, &mut sampler, (x, y), range, stats, |_, vs| {
                    film.add_all(i, vs)
                });
            } else {
                for index in range {
                    sampler.start(pixel as u32, index);
                    film.add(i, render_sample(scene, s, &mut sampler, x, y, stats));
                }
            }
        }
    }
    film
}
