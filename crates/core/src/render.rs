//! Rendering: one camera sample, a block of pixels, a whole sample range on worker threads,
//! and the progressive [`Renderer`] the viewer drives.

use crate::camera::Raster;
pub use crate::film::Block;
use crate::film::Film;
use crate::integrator::Tracer;
use crate::integrator::pass::{IndexData, PassData, PassPlan, PassWork};
use crate::interaction::Ray;
use crate::lens_outline::{self, LensRim};
use crate::light_silhouette::{self, PixelRim};
use crate::rounds::{AdaptiveTarget, DEFAULT_MIN_SPP, Rounds};
use crate::sampling::PixelSampler;
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::stats::Stats;
use glam::{Vec2, Vec3A};
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Side of the square pixel blocks handed to threads.
pub const BLOCK: u32 = 16;

/// Renders one camera sample of pixel (x, y): the sampler must be started on that pixel.
/// (An integrator that needs per-pass data, like `photon`, renders without it here: use
/// [`render_sample_with`].)
#[inline]
pub fn render_sample(
    scene: &Scene,
    s: &RenderSettings,
    sampler: &mut PixelSampler,
    x: u32,
    y: u32,
    stats: &mut Stats,
) -> Vec3A {
    render_sample_with(scene, s, sampler, x, y, IndexData::default(), stats)
}

/// [`render_sample`] with what the integrator prepared for this sample index.
#[inline]
pub fn render_sample_with(
    scene: &Scene,
    s: &RenderSettings,
    sampler: &mut PixelSampler,
    x: u32,
    y: u32,
    data: IndexData<'_>,
    stats: &mut Stats,
) -> Vec3A {
    let raster = scene.camera.raster(s.width, s.height);
    let rim = Rim::of_pixel(scene, &raster, x, y, stats);
    let cs = camera_sample(scene, &raster, sampler, x, y, stats);
    trace_camera_ray(scene, s, sampler, &cs, rim.as_ref(), data, stats) + data.splat(y * s.width + x)
}

/// The control variate of a pixel crossed by lights' outlines: through a pinhole
/// ([`crate::light_silhouette`]) or a lens ([`crate::lens_outline`]).
#[derive(Clone, Copy, Debug)]
enum Rim {
    Pinhole(PixelRim),
    Lens(LensRim),
}

impl Rim {
    #[inline]
    fn of_pixel(scene: &Scene, raster: &Raster, x: u32, y: u32, stats: &mut Stats) -> Option<Self> {
        if let Some(r) = light_silhouette::pixel(scene, raster, x, y, stats) {
            return Some(Rim::Pinhole(r));
        }
        lens_outline::pixel(scene, raster, x, y).map(Rim::Lens)
    }

    /// What a sample whose camera ray is `ray` adds to its radiance (∫c − c).
    #[inline]
    fn correction(&self, scene: &Scene, ray: &Ray) -> Vec3A {
        match self {
            Rim::Pinhole(r) => r.correction(&scene.silhouettes, ray.d),
            Rim::Lens(r) => r.correction(&scene.lens_outlines, &scene.camera, ray.o, ray.d),
        }
    }
}

/// A camera sample: its ray, and where the scene samples its lights' views through the lens
/// ([`crate::lens_light`]), the ray's focal point and that technique's sample.
#[derive(Clone, Copy, Debug)]
struct CameraSample {
    ray: Ray,
    focus: Vec3A,
    u_light: Vec2,
}

/// The camera sample the sampler is started on (its first dimensions: pixel position, lens
/// point, time, and the lens-light technique's point).
#[inline]
fn camera_sample(
    scene: &Scene,
    raster: &Raster,
    sampler: &mut PixelSampler,
    x: u32,
    y: u32,
    stats: &mut Stats,
) -> CameraSample {
    let f = scene.features;
    let (u_pix, u_lens) = if f.thin_lens {
        stats.lens_samples += 1;
        // Pixel position and lens point stratified together (a 4D net for Sobol'): a blurred
        // edge depends on both at once.
        sampler.get_4d()
    } else {
        (sampler.get_2d(), Vec2::ZERO)
    };
    let cam = &scene.camera;
    let time = if f.motion {
        stats.time_samples += 1;
        cam.shutter_open + (cam.shutter_close - cam.shutter_open) * sampler.get_1d()
    } else {
        cam.shutter_open
    };
    let (px, py) = (x as f32 + u_pix.x, y as f32 + u_pix.y);
    let (o, d) = cam.ray_through(raster, px, py, u_lens);
    stats.samples += 1;
    stats.camera_rays += 1;
    let (focus, u_light) = if scene.lens_lights.is_empty() {
        (Vec3A::ZERO, Vec2::ZERO)
    } else {
        (cam.focus_point(raster, px, py), sampler.get_2d())
    };
    CameraSample { ray: Ray::new(o, d, time), focus, u_light }
}

/// Radiance along a camera ray (the sampler continues after the camera's dimensions), with
/// the control variate of the light outlines crossing its pixel (`rim`, see [`Rim`]); the
/// caller adds what the index's light paths bring to the
/// pixel ([`IndexData::splat`]).
#[inline]
fn trace_camera_ray(
    scene: &Scene,
    s: &RenderSettings,
    sampler: &mut PixelSampler,
    cs: &CameraSample,
    rim: Option<&Rim>,
    data: IndexData<'_>,
    stats: &mut Stats,
) -> Vec3A {
    let ray = &cs.ray;
    let lens = !scene.lens_lights.is_empty();
    let mut l = Tracer::new(scene, s.max_depth, ray.time, stats, sampler)
        .with_index_data(data)
        .with_light_samples(s.light_samples)
        .with_specular_sampling(s.specular_sampling)
        .with_lens_focus(lens.then_some(cs.focus))
        .li(s.integrator, ray);
    if lens {
        l += crate::lens_light::sample(scene, cs.focus, cs.u_light, ray.time, stats);
    }
    let l = if l.is_finite() {
        l.max(Vec3A::ZERO)
    } else {
        stats.nonfinite_samples += 1;
        Vec3A::ZERO
    };
    match rim {
        Some(rim) => l + rim.correction(scene, ray),
        None => l,
    }
}

/// The blocks covering a `width × height` image, row by row.
#[must_use]
pub fn blocks(width: u32, height: u32) -> Vec<Block> {
    let mut out = Vec::new();
    for y0 in (0..height).step_by(BLOCK as usize) {
        for x0 in (0..width).step_by(BLOCK as usize) {
            out.push(Block { x0, y0, w: BLOCK.min(width - x0), h: BLOCK.min(height - y0) });
        }
    }
    out
}

/// Renders samples `range` of every pixel of `block`; stops early (returning `None`) when
/// `cancel` says so. (Without per-pass data; see [`render_block_with`].)
pub fn render_block(
    scene: &Scene,
    s: &RenderSettings,
    block: Block,
    range: Range<u32>,
    stats: &mut Stats,
    cancel: &dyn Fn() -> bool,
) -> Option<Film> {
    render_block_with(scene, s, block, range, &PassData::default(), stats, cancel)
}

/// [`render_block`] with `pass`, the data of sample indices `range` (see [`PassWork::resolve`]).
pub fn render_block_with(
    scene: &Scene,
    s: &RenderSettings,
    block: Block,
    range: Range<u32>,
    pass: &PassData<'_>,
    stats: &mut Stats,
    cancel: &dyn Fn() -> bool,
) -> Option<Film> {
    render_block_from(scene, s, block, range.clone(), &|_, _| range.clone(), pass, stats, cancel)
}

/// [`render_block_with`] where pixel (x, y) renders indices `span(x, y)` (within `range`): the
/// progressive renderer's passes over a render region, which bring each pixel from the count it
/// has to the pass's end, and its adaptive rounds. `pass` holds the data of indices `range`.
#[allow(clippy::too_many_arguments)]
fn render_block_from(
    scene: &Scene,
    s: &RenderSettings,
    block: Block,
    range: Range<u32>,
    span: &dyn Fn(u32, u32) -> Range<u32>,
    pass: &PassData<'_>,
    stats: &mut Stats,
    cancel: &dyn Fn() -> bool,
) -> Option<Film> {
    let mut film = Film::new(block.w, block.h);
    let mut sampler = PixelSampler::new(s.sampler, s.seed);
    if pass.per_index() {
        // One sample index at a time over the whole block keeps its data in cache (the film's
        // exact sums make the order of samples irrelevant).
        for index in range {
            for by in 0..block.h {
                if cancel() {
                    return None;
                }
                for bx in 0..block.w {
                    let (x, y) = (block.x0 + bx, block.y0 + by);
                    if !span(x, y).contains(&index) {
                        continue;
                    }
                    sampler.start(y * s.width + x, index);
                    let v = render_sample_with(scene, s, &mut sampler, x, y, pass.at(index), stats);
                    film.add((by * block.w + bx) as usize, v);
                }
            }
        }
        return Some(film);
    }
    let raster = scene.camera.raster(s.width, s.height);
    for by in 0..block.h {
        if cancel() {
            return None;
        }
        for bx in 0..block.w {
            let (x, y) = (block.x0 + bx, block.y0 + by);
            let i = (by * block.w + bx) as usize;
            let range = span(x, y);
            render_pixel(scene, s, &raster, &mut sampler, (x, y), range, pass, stats, |vs| film.add_all(i, vs));
        }
    }
    Some(film)
}

/// Samples `range` of pixel `(x, y)`, handed to `sink` in runs (first index, values), with a
/// counter-based sampler that can resume a sample at any dimension: the camera rays of up to
/// [`BATCH`] samples are made first, in a loop without data-dependent branches whose
/// iterations overlap in the CPU, then traced.
#[inline]
#[allow(clippy::too_many_arguments)]
fn render_pixel_batched(
    scene: &Scene,
    s: &RenderSettings,
    raster: &Raster,
    sampler: &mut PixelSampler,
    (x, y): (u32, u32),
    range: Range<u32>,
    pass: &PassData<'_>,
    stats: &mut Stats,
    mut sink: impl FnMut(u32, &[Vec3A]),
) {
    let pixel = y * s.width + x;
    let rim = Rim::of_pixel(scene, raster, x, y, stats);
    let mut rays =
        [CameraSample { ray: Ray::new(Vec3A::ZERO, Vec3A::Z, 0.0), focus: Vec3A::ZERO, u_light: Vec2::ZERO }; BATCH];
    let mut values = [Vec3A::ZERO; BATCH];
    let mut first = range.start;
    while first < range.end {
        let n = (range.end - first).min(BATCH as u32);
        let mut dim = 0;
        for (k, ray) in rays[..n as usize].iter_mut().enumerate() {
            sampler.start(pixel, first + k as u32);
            *ray = camera_sample(scene, raster, sampler, x, y, stats);
            dim = sampler.dimension();
        }
        for (k, (ray, v)) in rays[..n as usize].iter().zip(&mut values).enumerate() {
            let data = pass.at(first + k as u32);
            sampler.start_at(pixel, first + k as u32, dim);
            *v = trace_camera_ray(scene, s, sampler, ray, rim.as_ref(), data, stats) + data.splat(pixel);
        }
        sink(first, &values[..n as usize]);
        first += n;
    }
}

/// Samples `range` of pixel `(x, y)` with the data of `pass`, handed to `sink` in runs: batched
/// ([`render_pixel_batched`]) with a counter-based sampler, one at a time with a stream.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn render_pixel(
    scene: &Scene,
    s: &RenderSettings,
    raster: &Raster,
    sampler: &mut PixelSampler,
    (x, y): (u32, u32),
    range: Range<u32>,
    pass: &PassData<'_>,
    stats: &mut Stats,
    mut sink: impl FnMut(&[Vec3A]),
) {
    if sampler.resumable() {
        render_pixel_batched(scene, s, raster, sampler, (x, y), range, pass, stats, |_, vs| sink(vs));
    } else {
        for index in range {
            sampler.start(y * s.width + x, index);
            sink(&[render_sample_with(scene, s, sampler, x, y, pass.at(index), stats)]);
        }
    }
}

/// Camera samples of one pixel made before any is traced (see [`render_pixel_batched`]).
const BATCH: usize = 8;

/// Renders samples `range` of every pixel on `threads` threads. The result does not depend on
/// the thread count. `progress` counts finished blocks.
///
/// When the integrator prepares per-pass data (photon maps), the range is rendered in passes
/// of at most [`PassPlan::max_pass_len`] indices, whose data the same threads build before
/// rendering its blocks; `progress` then rises in proportion over the passes and still ends at
/// the block count.
pub fn render_range(
    scene: &Scene,
    s: &RenderSettings,
    range: Range<u32>,
    threads: usize,
    progress: Option<&AtomicUsize>,
) -> (Film, Stats) {
    let plan = PassPlan::new(scene, s);
    let len = plan.max_pass_len();
    let passes = (range.end.saturating_sub(range.start)).div_ceil(len).max(1);
    let mut film = Film::new(s.width, s.height);
    let mut stats = Stats::default();
    for c in 0..passes {
        let a = range.start.saturating_add(c.saturating_mul(len));
        let sub = a..a.saturating_add(len).min(range.end);
        let work = plan.begin(sub.clone());
        let (f, st) = render_pass(scene, s, sub, &work, threads, progress.map(|p| (p, c, passes)));
        if passes == 1 {
            return (f, st);
        }
        film.merge(&f);
        stats += st;
    }
    (film, stats)
}

/// Renders samples `range` with the pass's `work` on `threads` threads, which first resolve it
/// (see [`PassWork::resolve`]); progress is `(counter, pass, passes)`: blocks of this call
/// count `1/passes` each, after `pass` passes.
fn render_pass(
    scene: &Scene,
    s: &RenderSettings,
    range: Range<u32>,
    work: &PassWork,
    threads: usize,
    progress: Option<(&AtomicUsize, u32, u32)>,
) -> (Film, Stats) {
    let n_blocks = blocks(s.width, s.height).len();
    let done = AtomicUsize::new(0);
    render_blocks(
        s,
        threads,
        |stats| work.resolve(scene, stats, &|| false).expect("never cancelled"),
        |pass, b, stats| {
            let film = render_block_with(scene, s, b, range.clone(), pass, stats, &|| false);
            match progress {
                Some((p, _, 1)) => {
                    p.fetch_add(1, Ordering::Relaxed);
                }
                Some((p, pass, passes)) => {
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    p.fetch_max((pass as usize * n_blocks + n) / passes as usize, Ordering::Relaxed);
                }
                None => {}
            }
            film
        },
    )
}

/// The worker pool of a whole-image render: `threads` threads take the image's blocks in turn;
/// each first makes its state with `setup` (e.g. a pass's photon maps), then renders blocks with
/// `block`, whose films are assembled into the image's. The result does not depend on the
/// thread count (the film's sums are exact).
pub(crate) fn render_blocks<T>(
    s: &RenderSettings,
    threads: usize,
    setup: impl Fn(&mut Stats) -> T + Sync,
    block: impl Fn(&T, Block, &mut Stats) -> Option<Film> + Sync,
) -> (Film, Stats) {
    let all = blocks(s.width, s.height);
    let next = AtomicUsize::new(0);
    let film = Mutex::new(Film::new(s.width, s.height));
    let total = Mutex::new(Stats::default());
    std::thread::scope(|sc| {
        for _ in 0..threads.max(1) {
            sc.spawn(|| {
                let mut stats = Stats::default();
                let state = setup(&mut stats);
                while let Some(&b) = all.get(next.fetch_add(1, Ordering::Relaxed)) {
                    if let Some(f) = block(&state, b, &mut stats) {
                        film.lock().expect("film lock").merge_block(b.x0, b.y0, &f);
                    }
                }
                *total.lock().expect("stats lock") += stats;
            });
        }
    });
    (film.into_inner().expect("film"), total.into_inner().expect("stats"))
}

/// What [`render_to_noise`] returns.
#[derive(Clone, Debug)]
pub struct NoiseRender {
    /// The accumulated film.
    pub film: Film,
    /// Work done.
    pub stats: Stats,
    /// Samples per pixel reached.
    pub spp: u32,
    /// The film's estimated relative standard error ([`Film::relative_error`]) at the end.
    pub rel_error: f64,
    /// Passes rendered.
    pub passes: u32,
}

/// Renders progressive passes until the film's estimated relative error (from the per-pixel
/// sums of squares) is at most `target`, or `max_spp` is reached.
///
/// The first pass takes `min_spp` samples (at least 4, so every pixel has a variance); each
/// further pass aims at the spp the error predicts (error ∝ 1/√spp), at most 4× the current
/// count. Sample ranges are contiguous, so the result is exactly the film of `0..spp`.
pub fn render_to_noise(
    scene: &Scene,
    s: &RenderSettings,
    target: f64,
    min_spp: u32,
    max_spp: u32,
    threads: usize,
) -> NoiseRender {
    let max_spp = max_spp.max(1);
    let first = min_spp.max(4).min(max_spp);
    let (mut film, mut stats) = render_range(scene, s, 0..first, threads, None);
    let mut spp = first;
    let mut passes = 1;
    let mut rel_error = film.relative_error();
    while rel_error > target && spp < max_spp {
        let predicted = f64::from(spp) * (rel_error / target).powi(2) * 1.05;
        let next =
            (predicted.ceil() as u64).clamp(u64::from(spp) + 1, u64::from(spp) * 4).min(u64::from(max_spp)) as u32;
        let (f, st) = render_range(scene, s, spp..next, threads, None);
        film.merge(&f);
        stats += st;
        spp = next;
        passes += 1;
        rel_error = film.relative_error();
    }
    NoiseRender { film, stats, spp, rel_error, passes }
}

/// The number of worker threads to use by default: every core.
#[must_use]
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// An image published by the progressive renderer: always whole passes of one epoch.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Epoch the frame belongs to.
    pub epoch: u64,
    /// Samples per pixel in it (0 for the coarse preview).
    pub spp: u32,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Linear RGB means, 3 floats per pixel, row 0 on top.
    pub rgb: Vec<f32>,
    /// Estimated variance of each pixel's mean (averaged over channels; empty in the preview;
    /// 0 before a pixel has 2 samples): the estimate adaptive rounds act on, the difference of
    /// the halves of the pixel's last power-of-two count (with a noise target: of its last
    /// doubling), scaled to its count and averaged over its 3×3 neighbourhood. Unlike the
    /// sample variance, which overstates the error of Sobol' samples 2-4x, it holds for
    /// low-discrepancy samples (`docs/viewer.md` gives the measured factor).
    pub var: Vec<f32>,
    /// Samples of each pixel (empty in the preview).
    pub count: Vec<u32>,
    /// Whether this is the coarse low-resolution preview shown right after a restart.
    pub preview: bool,
    /// Estimated relative RMSE of the image (of the render region, with a noise target and a
    /// region): with a noise target the rounds' estimate; else, with the whole image at one
    /// count, the half-difference of the last power-of-two count scaled to this one; else the
    /// pixels' own estimates (`var`) over the image mean. Infinite before 2 samples.
    pub rel_error: f64,
    /// Work done in this epoch.
    pub stats: Stats,
    /// Render time spent in this epoch.
    pub elapsed: Duration,
}

/// When the progressive renderer stops refining by itself.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Target {
    /// Stop at this many samples per pixel.
    pub spp: Option<u32>,
    /// Stop when the relative standard error falls below this.
    pub rel_error: Option<f64>,
}

struct Job {
    epoch: u64,
    scene: Arc<Scene>,
    settings: RenderSettings,
    target: Target,
    preview_scale: u32,
    /// What the integrator prepares per pass, decided once per job.
    plan: PassPlan,
}

/// The sample indices each pixel of a pass renders.
#[derive(Clone, Debug)]
enum Span {
    /// The same for every pixel (the whole image at one count).
    All(Range<u32>),
    /// Pixel i renders `from[i]..to[i]`.
    Pixels(Arc<Vec<u32>>, Arc<Vec<u32>>),
}

/// A finished block of a pass: its index among the image's blocks, where it lies, its samples.
struct DoneBlock {
    index: usize,
    block: Block,
    film: Film,
}

/// A pass in flight: how many of its blocks are still out, and its finished blocks that wait
/// for the earlier passes to be in the accumulation.
struct OpenPass {
    pass: u32,
    left: usize,
    waiting: Vec<DoneBlock>,
}

/// What a frame shows of one block of the image, as of the last time samples of it went into
/// the accumulation; frames are assembled from these outside the accumulation lock.
struct BlockView {
    /// Linear RGB means, counts and variance of the mean before smoothing (NaN: no estimate
    /// yet), row by row.
    rgb: Vec<f32>,
    count: Vec<u32>,
    var: Vec<f64>,
    /// Over the block's pixels: Σ mean radiance, Σ variance of the mean, pixels with one.
    mean: f64,
    var_sum: f64,
    with_var: usize,
    /// Fewest and most samples of a pixel, and whether every pixel's variance was measured
    /// at its count (by the halves of that count).
    min: u32,
    max: u32,
    fresh: bool,
}

/// Each pixel's half-difference estimate over uniform passes (without a noise target): the
/// sums at its last power-of-two count, and the variance of the mean measured by the halves
/// of that count.
struct Halves {
    sum: Vec<[i128; 3]>,
    at: Vec<u32>,
    var: Vec<f64>,
    var_at: Vec<u32>,
}

impl Halves {
    fn new(px: usize) -> Self {
        Self { sum: vec![[0; 3]; px], at: vec![0; px], var: vec![0.0; px], var_at: vec![0; px] }
    }

    /// Pixel `i` of `film` changed: at a power-of-two count n, the halves of n measure its
    /// variance, and its sums are the first half of 2n. (Passes end on every power of two, so
    /// each pixel's count passes through all of them.)
    #[inline]
    fn update(&mut self, film: &Film, i: usize) {
        let n = film.count[i];
        if !n.is_power_of_two() {
            return;
        }
        if n >= 2 && self.at[i] * 2 == n {
            self.var[i] = film.half_variance(i, &self.sum[i]);
            self.var_at[i] = n;
        }
        self.sum[i] = film.sum[i];
        self.at[i] = n;
    }

    /// The variance of pixel `i`'s mean at `count` samples, scaled from where it was measured
    /// (error ∝ 1/√n), once it was.
    fn variance(&self, i: usize, count: u32) -> Option<f64> {
        (self.var_at[i] > 0).then(|| self.var[i] * f64::from(self.var_at[i]) / f64::from(count))
    }
}

struct Accum {
    epoch: u64,
    /// Whole passes [0, spp), plus the blocks in `merged`: each block goes in when it finishes
    /// (if every earlier pass is in), so a commit makes no pass over the image.
    film: Film,
    /// The finished blocks of the first open pass, already in `film` (taken out again by
    /// [`Renderer::film`], which answers whole passes only).
    merged: Vec<DoneBlock>,
    /// Per block of the image (`Shared::blocks`), what the frame shows of it.
    views: Vec<Option<Arc<BlockView>>>,
    spp: u32,
    stats: Stats,
    started: Instant,
    /// Next pass to hand out, and the blocks of it handed out so far.
    next_pass: u32,
    next_block: usize,
    /// Passes in flight, in pass order.
    open: Vec<OpenPass>,
    /// The integrator's work of the pass being handed out.
    pass_work: PassWork,
    /// With adaptive rounds, their light paths, kept from round to round (see
    /// [`PassPlan::rounds`]).
    round_work: PassWork,
    done: bool,
    /// When to stop (kept here so that workers read it under the same lock as the film).
    target: Target,
    /// The sample range of the pass being handed out (all its pixels' indices lie in it).
    pass_range: Range<u32>,
    /// Samples each pixel will have once every pass handed out is committed.
    planned: Vec<u32>,
    /// Where each pixel starts and ends in the current pass.
    pass_span: Span,
    /// Per-pixel adaptive rounds, with a noise target and an integrator without per-pass work
    /// (see [`crate::adaptive`]): each pass is a round, decided when the last one is committed.
    rounds: Option<Rounds>,
    /// The blocks of the current pass (those of the region with work), with their indices.
    pass_blocks: Arc<Vec<(usize, Block)>>,
    /// Without rounds: each pixel's half-difference, and the image's estimate at the last
    /// power-of-two count of the whole image (spp, relative error).
    halves: Halves,
    half_estimate: Option<(u32, f64)>,
    /// The noise figure of the last commit.
    rel_error: f64,
}

impl Accum {
    /// Fewest samples of a pixel in `region` (the whole image when `None`).
    fn level(counts: &[u32], width: u32, region: Option<Block>) -> u32 {
        match region {
            None => counts.iter().copied().min().unwrap_or(0),
            Some(r) => r.pixels(width).map(|i| counts[i]).min().unwrap_or(0),
        }
    }

    /// Adds a finished block of the first open pass to the film, and makes its view.
    fn absorb(&mut self, done: DoneBlock) {
        let b = done.block;
        let w = self.film.width;
        match &mut self.rounds {
            Some(r) => r.absorb(&mut self.film, b, &done.film),
            None => {
                self.film.merge_block(b.x0, b.y0, &done.film);
                for i in b.pixels(w) {
                    self.halves.update(&self.film, i);
                }
            }
        }
        let px = (b.w * b.h) as usize;
        let mut v = BlockView {
            rgb: Vec::with_capacity(3 * px),
            count: Vec::with_capacity(px),
            var: Vec::with_capacity(px),
            mean: 0.0,
            var_sum: 0.0,
            with_var: 0,
            min: u32::MAX,
            max: 0,
            fresh: true,
        };
        for i in b.pixels(w) {
            let m = self.film.mean(i);
            let n = self.film.count[i];
            v.rgb.extend_from_slice(&m.to_array());
            v.count.push(n);
            v.mean += f64::from(m.element_sum()) / 3.0;
            v.min = v.min.min(n);
            v.max = v.max.max(n);
            let var = match &self.rounds {
                Some(r) => r.pixel_variance(i, n),
                None => {
                    v.fresh &= self.halves.var_at[i] == n;
                    self.halves.variance(i, n)
                }
            };
            if let Some(var) = var {
                v.var_sum += var;
                v.with_var += 1;
            }
            v.var.push(var.unwrap_or(f64::NAN));
        }
        self.views[done.index] = Some(Arc::new(v));
        self.merged.push(done);
    }

    /// The noise figure of the passes just committed. With a noise target, the rounds'
    /// estimate (the one `render --noise` prints). Otherwise, when the whole image is at one
    /// count: from 2 spp on, the half-difference of the last power-of-two count (each half a
    /// net; the sample variance overstates the error of low-discrepancy samples, 2.2-3.8x on
    /// the kit's direct-lighting scenes with Sobol'), scaled by sqrt(n/spp) up to the next.
    /// Else (a region, or a cleared one catching up) every pixel's own estimate, averaged.
    fn figure(&mut self, region: Option<Block>) -> f64 {
        if let Some(r) = &self.rounds {
            return r.estimate;
        }
        let spp = self.spp;
        let (mut mean, mut var, mut with, mut even, mut fresh) = (0.0, 0.0, 0usize, true, true);
        for v in self.views.iter().flatten() {
            mean += v.mean;
            var += v.var_sum;
            with += v.with_var;
            even &= v.min == spp && v.max == spp;
            fresh &= v.fresh;
        }
        let px = self.film.len() as f64;
        let relative = |var: f64, n: f64| {
            if mean <= 0.0 { if var == 0.0 { 0.0 } else { f64::INFINITY } } else { (var / n).sqrt() / (mean / px) }
        };
        even &= region.is_none() && self.views.iter().all(Option::is_some);
        if !even {
            self.half_estimate = None;
        } else if spp >= 2 && spp.is_power_of_two() && fresh {
            self.half_estimate = Some((spp, relative(var, px)));
        }
        match self.half_estimate {
            Some((n, e)) => e * (f64::from(n) / f64::from(spp)).sqrt(),
            None if with > 0 => relative(var, with as f64),
            None => f64::INFINITY,
        }
    }

    fn reached(&self, rel_error: f64) -> bool {
        self.target.spp.is_some_and(|t| self.spp >= t)
            || self.target.rel_error.is_some_and(|t| self.spp >= 4 && rel_error <= t)
    }
}

/// The frame's per-pixel buffers from the blocks' views: RGB, the variance of the mean
/// averaged over each pixel's 3×3 neighbourhood (those of its neighbours that have one, as
/// [`crate::rounds`] averages d²), counts.
fn assemble(views: &[Option<Arc<BlockView>>], blocks: &[Block], w: u32, h: u32) -> (Vec<f32>, Vec<f32>, Vec<u32>) {
    let (wu, hu) = (w as usize, h as usize);
    let mut rgb = vec![0f32; 3 * wu * hu];
    let mut count = vec![0u32; wu * hu];
    let mut raw = vec![f64::NAN; wu * hu];
    for (v, b) in views.iter().zip(blocks) {
        let Some(v) = v else { continue };
        let bw = b.w as usize;
        for row in 0..b.h as usize {
            let dst = (b.y0 as usize + row) * wu + b.x0 as usize;
            rgb[3 * dst..3 * (dst + bw)].copy_from_slice(&v.rgb[3 * row * bw..3 * (row + 1) * bw]);
            count[dst..dst + bw].copy_from_slice(&v.count[row * bw..(row + 1) * bw]);
            raw[dst..dst + bw].copy_from_slice(&v.var[row * bw..(row + 1) * bw]);
        }
    }
    // Separable 3×3 mean over the pixels with an estimate: sums and numbers along rows, then
    // along columns.
    let mut rows = vec![(0f64, 0u32); wu * hu];
    for y in 0..hu {
        for x in 0..wu {
            let mut acc = (0f64, 0u32);
            for xx in x.saturating_sub(1)..(x + 2).min(wu) {
                let v = raw[y * wu + xx];
                if !v.is_nan() {
                    acc = (acc.0 + v, acc.1 + 1);
                }
            }
            rows[y * wu + x] = acc;
        }
    }
    let mut var = vec![0f32; wu * hu];
    for y in 0..hu {
        for x in 0..wu {
            let i = y * wu + x;
            if count[i] < 2 || raw[i].is_nan() {
                continue;
            }
            let (mut s, mut n) = (0f64, 0u32);
            for yy in y.saturating_sub(1)..(y + 2).min(hu) {
                let (a, k) = rows[yy * wu + x];
                s += a;
                n += k;
            }
            var[i] = (s / f64::from(n)) as f32;
        }
    }
    (rgb, var, count)
}

struct Shared {
    job: Mutex<Arc<Job>>,
    accum: Mutex<Accum>,
    wake: Condvar,
    latest: Mutex<Option<Arc<Frame>>>,
    epoch: AtomicU64,
    /// The epoch whose accumulation reached its target (0: none), read without the lock.
    done_epoch: AtomicU64,
    paused: AtomicBool,
    /// Work items claimed and not yet finished.
    in_flight: AtomicUsize,
    /// The last epoch whose coarse preview a worker took on (0: none yet).
    preview_epoch: AtomicU64,
    quit: AtomicBool,
    notify: Mutex<Option<Box<dyn Fn() + Send + Sync>>>,
    blocks: Mutex<Arc<Vec<Block>>>,
    /// Only these pixels are refined (see [`Renderer::set_region`]).
    region: Mutex<Option<Block>>,
}

/// Where a pass starting at sample `start` ends: at the next power of two below 8 (1, 2, 4, 8:
/// the first images come fast), then at the next multiple of 8 (later passes amortise per-pass
/// work). Every power of two is a pass boundary, whatever targets clipped earlier passes (the
/// noise figure compares the halves of power-of-two counts).
fn pass_end(start: u32) -> u32 {
    if start < 8 { (start + 1).next_power_of_two() } else { (start / 8 + 1) * 8 }
}

/// A progressive renderer: refines an accumulation film on worker threads, pass by pass.
///
/// Changing the scene or settings bumps the epoch and restarts accumulation at once; stale
/// work is dropped, and published frames always hold whole passes of a single epoch.
pub struct Renderer {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl Renderer {
    /// Starts `threads` workers rendering `scene` (no target, not paused).
    #[must_use]
    pub fn new(scene: Arc<Scene>, settings: RenderSettings, threads: usize) -> Self {
        Self::start(scene, settings, threads, Target::default(), false)
    }

    /// Starts `threads` workers rendering `scene` towards `target`, `paused` or not: both hold
    /// before any worker runs, so no pass past the target is ever claimed.
    #[must_use]
    pub fn start(scene: Arc<Scene>, settings: RenderSettings, threads: usize, target: Target, paused: bool) -> Self {
        let plan = PassPlan::new(&scene, &settings);
        let job = Arc::new(Job { epoch: 1, scene, settings, target, preview_scale: 8, plan });
        let shared = Arc::new(Shared {
            accum: Mutex::new(Self::fresh_accum(&job, Film::new(0, 0))),
            blocks: Mutex::new(Arc::new(blocks(settings.width, settings.height))),
            job: Mutex::new(job),
            wake: Condvar::new(),
            latest: Mutex::new(None),
            epoch: AtomicU64::new(1),
            done_epoch: AtomicU64::new(0),
            paused: AtomicBool::new(paused),
            in_flight: AtomicUsize::new(0),
            preview_epoch: AtomicU64::new(0),
            quit: AtomicBool::new(false),
            notify: Mutex::new(None),
            region: Mutex::new(None),
        });
        let workers = (0..threads.max(1))
            .map(|i| {
                let sh = shared.clone();
                std::thread::Builder::new()
                    .name(format!("penumbra-worker-{i}"))
                    .spawn(move || worker(&sh))
                    .expect("spawn worker")
            })
            .collect();
        Self { shared, workers }
    }

    /// The adaptive rounds of a job, if it has a noise target and per-pixel counts apply;
    /// with `render --noise`'s defaults: the first rounds give every pixel
    /// [`DEFAULT_MIN_SPP`] samples, the spp target caps every pixel.
    fn rounds(job: &Job) -> Option<Rounds> {
        let rel_error = job.target.rel_error.filter(|_| !job.plan.fixes_counts())?;
        let max_spp = job.target.spp.unwrap_or(1 << 20);
        let goal = AdaptiveTarget { rel_error, min_spp: DEFAULT_MIN_SPP.min(max_spp), max_spp, deadline: None };
        Some(Rounds::new((job.settings.width * job.settings.height) as usize, &goal))
    }

    /// An empty accumulation for `job`, in `film` zeroed when it has the job's size (the
    /// previous epoch's, so a restart neither frees its ~25 MB nor faults fresh pages in during
    /// the first pass), else in a new film.
    fn fresh_accum(job: &Job, mut film: Film) -> Accum {
        let (w, h) = (job.settings.width, job.settings.height);
        if (film.width, film.height) == (w, h) {
            film.clear();
        } else {
            film = Film::new(w, h);
        }
        let px = (w * h) as usize;
        let rounds = Self::rounds(job);
        Accum {
            epoch: job.epoch,
            film,
            merged: Vec::new(),
            views: (0..blocks(w, h).len()).map(|_| None).collect(),
            spp: 0,
            stats: Stats::default(),
            started: Instant::now(),
            next_pass: 0,
            next_block: 0,
            open: Vec::new(),
            pass_work: PassWork::default(),
            round_work: if rounds.is_some() { job.plan.rounds() } else { PassWork::default() },
            done: false,
            target: job.target,
            pass_range: 0..0,
            planned: vec![0; px],
            pass_span: Span::All(0..0),
            halves: Halves::new(if rounds.is_some() { 0 } else { px }),
            rounds,
            pass_blocks: Arc::new(Vec::new()),
            half_estimate: None,
            rel_error: f64::INFINITY,
        }
    }

    /// Calls `f` (from a worker thread) whenever a new frame is published.
    pub fn set_notify(&self, f: impl Fn() + Send + Sync + 'static) {
        *self.shared.notify.lock().expect("notify lock") = Some(Box::new(f));
    }

    /// The current epoch.
    #[must_use]
    pub fn epoch(&self) -> u64 {
        self.shared.epoch.load(Ordering::Acquire)
    }

    /// Replaces the scene and settings and restarts accumulation; returns the new epoch.
    pub fn restart(&self, scene: Arc<Scene>, settings: RenderSettings) -> u64 {
        let target = self.shared.job.lock().expect("job lock").target;
        self.restart_with(scene, settings, target)
    }

    /// Restart with a new target too.
    pub fn restart_with(&self, scene: Arc<Scene>, settings: RenderSettings, target: Target) -> u64 {
        let mut job = self.shared.job.lock().expect("job lock");
        let epoch = job.epoch + 1;
        let plan = PassPlan::new(&scene, &settings);
        let new = Arc::new(Job { epoch, scene, settings, target, preview_scale: job.preview_scale, plan });
        if (job.settings.width, job.settings.height) != (settings.width, settings.height) {
            *self.shared.blocks.lock().expect("blocks lock") = Arc::new(blocks(settings.width, settings.height));
            // A region is in pixels of the old size.
            *self.shared.region.lock().expect("region lock") = None;
        }
        // The accumulation is reset by the first worker that claims work of the new epoch:
        // the caller (the UI thread) never waits for a worker committing a pass.
        *job = new;
        self.shared.epoch.store(epoch, Ordering::Release);
        drop(job);
        self.shared.wake.notify_all();
        epoch
    }

    /// Sets when refinement stops by itself (without restarting).
    pub fn set_target(&self, target: Target) {
        let mut job = self.shared.job.lock().expect("job lock");
        let j = &**job;
        let j_epoch = j.epoch;
        *job = Arc::new(Job {
            epoch: j.epoch,
            scene: j.scene.clone(),
            settings: j.settings,
            target,
            preview_scale: j.preview_scale,
            plan: j.plan.clone(),
        });
        let mut a = self.shared.accum.lock().expect("accum lock");
        // (An accumulation of an older epoch takes the job's target when it is reset.)
        // An adaptive accumulation keeps the goal it started with (its image is a function of
        // it): restart to change it.
        if a.epoch == j_epoch && a.rounds.is_none() {
            a.target = target;
            // A target at or below what is already accumulated is reached at once.
            a.done = a.spp > 0 && a.reached(a.rel_error);
            self.shared.done_epoch.store(if a.done { a.epoch } else { 0 }, Ordering::Release);
        }
        drop(a);
        drop(job);
        self.shared.wake.notify_all();
    }

    /// Refines only the pixels of `region` from the next pass on (`None`: the whole image).
    /// Pixels outside keep their samples bit for bit; each pixel's samples stay its indices
    /// [0, n), so when the region is cleared the whole frame is brought up to the level of the
    /// rest, and a pixel's value never depends on the regions it was in. Returns false (and
    /// changes nothing) for a region with no pixel inside the image.
    pub fn set_region(&self, region: Option<Block>) -> bool {
        let job = self.shared.job.lock().expect("job lock").clone();
        let (w, h) = (job.settings.width, job.settings.height);
        let region = match region {
            None => None,
            Some(r) if r.x0 < w && r.y0 < h && r.w > 0 && r.h > 0 => {
                Some(Block { x0: r.x0, y0: r.y0, w: r.w.min(w - r.x0), h: r.h.min(h - r.y0) })
            }
            Some(_) => return false,
        };
        *self.shared.region.lock().expect("region lock") = region;
        let mut a = self.shared.accum.lock().expect("accum lock");
        // The new area may need samples the old one had reached (adaptive rounds plan the
        // next round over it).
        if a.epoch == job.epoch {
            a.done = false;
            self.shared.done_epoch.store(0, Ordering::Release);
        }
        drop(a);
        self.shared.wake.notify_all();
        true
    }

    /// The render region, if any.
    #[must_use]
    pub fn region(&self) -> Option<Block> {
        *self.shared.region.lock().expect("region lock")
    }

    /// Sets the preview downscale factor (1 disables the coarse preview); applies at the next restart.
    pub fn set_preview_scale(&self, scale: u32) {
        let mut job = self.shared.job.lock().expect("job lock");
        let j = &**job;
        *job = Arc::new(Job {
            epoch: j.epoch,
            scene: j.scene.clone(),
            settings: j.settings,
            target: j.target,
            preview_scale: scale.max(1),
            plan: j.plan.clone(),
        });
    }

    /// Pauses or resumes the workers.
    pub fn set_paused(&self, paused: bool) {
        // Under the lock claims hold: once this returns, every claim either counted itself in
        // flight before, or sees the pause.
        let _claims = self.shared.accum.lock().expect("accum lock");
        self.shared.paused.store(paused, Ordering::Release);
        self.shared.wake.notify_all();
    }

    /// Whether paused.
    #[must_use]
    pub fn paused(&self) -> bool {
        self.shared.paused.load(Ordering::Acquire)
    }

    /// Blocks until no worker holds claimed work (or `timeout`); returns whether that
    /// happened. While paused (or finished) nothing is claimed after that, so the film stays
    /// as it is.
    pub fn wait_idle(&self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        loop {
            if self.shared.in_flight.load(Ordering::Acquire) == 0 {
                return true;
            }
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Whether the current epoch reached its target.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.shared.done_epoch.load(Ordering::Acquire) == self.epoch()
    }

    /// The newest published frame (check its epoch against [`Renderer::epoch`]).
    #[must_use]
    pub fn latest(&self) -> Option<Arc<Frame>> {
        self.shared.latest.lock().expect("latest lock").clone()
    }

    /// The newest frame of the current epoch, if any.
    #[must_use]
    pub fn current(&self) -> Option<Arc<Frame>> {
        let e = self.epoch();
        self.latest().filter(|f| f.epoch == e)
    }

    /// A copy of the accumulation film of the current epoch (whole passes only) and its spp.
    #[must_use]
    pub fn film(&self) -> (u64, u32, Film) {
        let job = self.shared.job.lock().expect("job lock").clone();
        let a = self.shared.accum.lock().expect("accum lock");
        if a.epoch == job.epoch {
            let mut film = a.film.clone();
            for d in &a.merged {
                film.unmerge_block(d.block.x0, d.block.y0, &d.film);
            }
            (a.epoch, a.spp, film)
        } else {
            // Restarted, and no worker has reset the accumulation yet: nothing accumulated.
            (job.epoch, 0, Film::new(job.settings.width, job.settings.height))
        }
    }

    /// Blocks until the current epoch has at least `spp` samples per pixel (or `timeout`).
    pub fn wait_for_spp(&self, spp: u32, timeout: Duration) -> Option<Arc<Frame>> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Some(f) = self.current()
                && f.spp >= spp
            {
                return Some(f);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        self.shared.wake.notify_all();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

enum Work {
    Preview(Arc<Job>),
    /// A block (its index among the image's blocks, and where it lies) of a pass, the pass's
    /// sample range and the indices each pixel renders in it.
    Block(Arc<Job>, u32, Range<u32>, (usize, Block), PassWork, Span),
}

/// The `w`×`h` RGB image of `film`, a render at 1/`k` of that size, each of its pixels
/// repeated over the k×k pixels it stands for. Each mean is taken once, not once per pixel it
/// covers: a mean converts exact fixed-point sums, and k² of them cost more than the preview's
/// render.
fn upscale(film: &Film, k: u32, w: u32, h: u32) -> Vec<f32> {
    let means: Vec<[f32; 3]> = (0..film.len()).map(|i| film.mean(i).to_array()).collect();
    let (k, small_w) = (k as usize, film.width as usize);
    let mut rgb = vec![0f32; (w * h * 3) as usize];
    for (y, row) in rgb.chunks_exact_mut(w as usize * 3).enumerate() {
        let small_row = &means[y / k * small_w..][..small_w];
        for (x, px) in row.chunks_exact_mut(3).enumerate() {
            px.copy_from_slice(&small_row[x / k]);
        }
    }
    rgb
}

fn claim(sh: &Shared) -> Option<Work> {
    let job = sh.job.lock().expect("job lock").clone();
    // Declared before the guard, so the old accumulation (tens of MB) is freed after the
    // lock is released.
    let mut _stale = None;
    let mut a = sh.accum.lock().expect("accum lock");
    if sh.paused.load(Ordering::Acquire) {
        return None;
    }
    // The first claim of an epoch is its preview, before the accumulation is reset: the reset
    // (zeroing and freeing tens of MB) then runs on another worker while the preview renders.
    if job.preview_scale > 1 && sh.preview_epoch.fetch_max(job.epoch, Ordering::AcqRel) < job.epoch {
        sh.in_flight.fetch_add(1, Ordering::AcqRel);
        return Some(Work::Preview(job));
    }
    if a.epoch < job.epoch {
        let film = std::mem::replace(&mut a.film, Film::new(0, 0));
        _stale = Some(std::mem::replace(&mut *a, Renderer::fresh_accum(&job, film)));
    }
    if a.epoch != job.epoch || a.done {
        return None;
    }
    if a.next_block == 0 && !begin_pass(sh, &job, &mut a) {
        return None;
    }
    let pass = a.next_pass;
    let range = a.pass_range.clone();
    let b = a.pass_blocks[a.next_block];
    let work = a.pass_work.clone();
    let span = a.pass_span.clone();
    a.next_block += 1;
    if a.next_block == a.pass_blocks.len() {
        a.next_block = 0;
        a.next_pass += 1;
    }
    sh.in_flight.fetch_add(1, Ordering::AcqRel);
    Some(Work::Block(job, pass, range, b, work, span))
}

/// Marks the accumulation's epoch as having reached its target.
fn finish(sh: &Shared, a: &mut Accum) {
    a.done = true;
    sh.done_epoch.store(a.epoch, Ordering::Release);
}

/// Sets up the next pass (its blocks, sample ranges, integrator work); false when there is
/// none to hand out now.
fn begin_pass(sh: &Shared, job: &Job, a: &mut Accum) -> bool {
    let (w, h) = (job.settings.width, job.settings.height);
    let region = *sh.region.lock().expect("region lock");
    let all = sh.blocks.lock().expect("blocks lock").clone();
    let with_work = |from: &[u32], to: &[u32]| -> Vec<(usize, Block)> {
        all.iter()
            .copied()
            .enumerate()
            .filter(|(_, b)| region.is_none_or(|r| b.overlaps(&r)) && b.pixels(w).any(|i| from[i] < to[i]))
            .collect()
    };
    let pass = a.next_pass;
    if let Some(r) = a.rounds.as_mut() {
        // A round is decided by the one before: wait until that is committed.
        if !a.open.is_empty() {
            return false;
        }
        if r.plan(&a.film, region).is_some() {
            // Nothing left to do in this scope (a region moved to pixels at the target).
            finish(sh, a);
            return false;
        }
        let (from, to) = (a.film.count.clone(), r.want.clone());
        let (lo, hi) = from
            .iter()
            .zip(&to)
            .filter(|(f, t)| f < t)
            .fold((u32::MAX, 0), |(lo, hi), (&f, &t)| (lo.min(f), hi.max(t)));
        a.pass_blocks = Arc::new(with_work(&from, &to));
        a.pass_span = Span::Pixels(Arc::new(from), Arc::new(to));
        a.open.push(OpenPass { pass, left: a.pass_blocks.len(), waiting: Vec::new() });
        a.pass_range = 0..0;
        // The light paths of the round's indices, if any.
        a.pass_work = a.round_work.within(lo.min(hi)..hi);
        return true;
    }
    // A new pass brings the pixels of the region (all of them without one) from the fewest
    // samples any of them will have to that plus the pass's count (targets may change between
    // passes); with the whole image at one count, a pass is the sample range after the last.
    let start = Accum::level(&a.planned, w, region);
    if a.target.spp.is_some_and(|t| start >= t) {
        // Nothing to hand out. With no pass left to commit (a region moved to pixels already
        // at the target) none will mark the target reached: this claim does.
        if a.open.is_empty() {
            finish(sh, a);
        }
        return false;
    }
    let end = a.target.spp.map_or(pass_end(start), |t| pass_end(start).min(t));
    if region.is_none() && a.planned.iter().all(|&n| n == start) {
        a.planned.fill(end);
        a.pass_blocks = Arc::new(all.iter().copied().enumerate().collect());
        a.pass_span = Span::All(start..end);
    } else {
        let from = a.planned.clone();
        let mut to = from.clone();
        for y in 0..h {
            for x in 0..w {
                if region.is_none_or(|r| r.contains(x, y)) {
                    let i = (y * w + x) as usize;
                    to[i] = to[i].max(end);
                }
            }
        }
        a.pass_blocks = Arc::new(with_work(&from, &to));
        a.planned.clone_from(&to);
        a.pass_span = Span::Pixels(Arc::new(from), Arc::new(to));
    }
    a.open.push(OpenPass { pass, left: a.pass_blocks.len(), waiting: Vec::new() });
    a.pass_range = start..end;
    // The pass's integrator work (photon maps), done by the first workers that reach its
    // blocks.
    a.pass_work = job.plan.begin(start..end);
    true
}

/// Publishes `frame` unless a newer one of the same epoch is already out (workers commit in
/// order under the accumulation lock but publish after releasing it).
fn publish(sh: &Shared, frame: Frame) {
    {
        let mut latest = sh.latest.lock().expect("latest lock");
        // Samples done grow with every commit, even when the region's fewest samples (spp)
        // drop, as when a cleared region lets the rest of the image catch up.
        let rank = |f: &Frame| (f.epoch, u32::from(!f.preview), f.stats.samples);
        if latest.as_ref().is_some_and(|l| rank(l) >= rank(&frame)) {
            return;
        }
        *latest = Some(Arc::new(frame));
    }
    if let Some(f) = sh.notify.lock().expect("notify lock").as_ref() {
        f();
    }
}

fn worker(sh: &Shared) {
    loop {
        if sh.quit.load(Ordering::Acquire) {
            return;
        }
        let Some(work) = claim(sh) else {
            let a = sh.accum.lock().expect("accum lock");
            if !sh.quit.load(Ordering::Acquire) {
                let _ = sh.wake.wait_timeout(a, Duration::from_millis(50));
            }
            continue;
        };
        match work {
            Work::Preview(job) => render_preview(sh, &job),
            Work::Block(job, pass, range, b, work, span) => {
                render_claimed_block(sh, &job, pass, range, b, &work, &span)
            }
        }
        sh.in_flight.fetch_sub(1, Ordering::AcqRel);
    }
}

/// What a commit publishes, taken under the lock and assembled into a [`Frame`] after it.
struct Snapshot {
    views: Vec<Option<Arc<BlockView>>>,
    blocks: Arc<Vec<Block>>,
    frame: Frame,
}

/// Renders block `b` of pass `pass` (samples `range`) and commits it, unless a restart made
/// it stale.
fn render_claimed_block(
    sh: &Shared,
    job: &Job,
    pass: u32,
    range: Range<u32>,
    (index, b): (usize, Block),
    work: &PassWork,
    span: &Span,
) {
    let epoch = job.epoch;
    let mut stats = Stats::default();
    let cancel = || sh.epoch.load(Ordering::Relaxed) != epoch || sh.quit.load(Ordering::Relaxed);
    // The first workers to reach a pass do its integrator work (one map of an index each).
    let Some(data) = work.resolve(&job.scene, &mut stats, &cancel) else {
        return;
    };
    let w = job.settings.width;
    let film = match span {
        Span::All(r) => {
            render_block_from(&job.scene, &job.settings, b, range, &|_, _| r.clone(), &data, &mut stats, &cancel)
        }
        Span::Pixels(from, to) => {
            let span = |x: u32, y: u32| from[(y * w + x) as usize]..to[(y * w + x) as usize];
            render_block_from(&job.scene, &job.settings, b, range, &span, &data, &mut stats, &cancel)
        }
    };
    let Some(film) = film else {
        return;
    };
    let mut a = sh.accum.lock().expect("accum lock");
    if a.epoch != epoch {
        return;
    }
    a.stats += stats;
    let Some(k) = a.open.iter().position(|o| o.pass == pass) else {
        return;
    };
    let done = DoneBlock { index, block: b, film };
    if k == 0 {
        a.absorb(done);
    } else {
        a.open[k].waiting.push(done);
    }
    a.open[k].left -= 1;
    let Some(snapshot) = commit(sh, &mut a) else {
        return;
    };
    drop(a);
    let Snapshot { views, blocks, mut frame } = snapshot;
    (frame.rgb, frame.var, frame.count) = assemble(&views, &blocks, frame.width, frame.height);
    publish(sh, frame);
}

/// Commits the finished passes at the head of the open ones, in order, so a frame always
/// holds whole passes; returns what to publish, if any pass was committed.
fn commit(sh: &Shared, a: &mut Accum) -> Option<Snapshot> {
    let mut snapshot = None;
    while a.open.first().is_some_and(|o| o.left == 0) {
        let o = a.open.remove(0);
        a.merged.clear();
        let region = *sh.region.lock().expect("region lock");
        let Accum { film, rounds, .. } = &mut *a;
        let stop = rounds.as_mut().and_then(|r| {
            r.finish();
            r.plan(film, region)
        });
        a.spp = Accum::level(&a.film.count, a.film.width, region);
        a.rel_error = a.figure(region);
        let reached = match &a.rounds {
            Some(_) => stop.is_some(),
            None => a.reached(a.rel_error),
        };
        if reached {
            finish(sh, a);
        }
        snapshot = Some(Snapshot {
            views: a.views.clone(),
            blocks: sh.blocks.lock().expect("blocks lock").clone(),
            frame: Frame {
                epoch: a.epoch,
                spp: a.spp,
                width: a.film.width,
                height: a.film.height,
                rgb: Vec::new(),
                var: Vec::new(),
                count: Vec::new(),
                preview: false,
                rel_error: a.rel_error,
                stats: a.stats,
                elapsed: a.started.elapsed(),
            },
        });
        // The next pass's finished blocks go in after the frame's views are taken.
        if let Some(next) = a.open.first_mut() {
            for done in std::mem::take(&mut next.waiting) {
                a.absorb(done);
            }
        }
        drop(o);
    }
    if snapshot.is_some() && a.rounds.is_some() {
        // Workers wait for this round before claiming the next.
        sh.wake.notify_all();
    }
    snapshot
}

/// One sample per pixel of a 1/scale-resolution image, upscaled by pixel replication.
fn render_preview(sh: &Shared, job: &Job) {
    let t0 = Instant::now();
    let k = job.preview_scale.max(1);
    let (w, h) = (job.settings.width, job.settings.height);
    // One light sample per hit: the preview is for a first look, as soon as possible.
    let small = RenderSettings { width: w.div_ceil(k), height: h.div_ceil(k), light_samples: 1, ..job.settings };
    let mut stats = Stats::default();
    let cancel = || sh.epoch.load(Ordering::Relaxed) != job.epoch;
    let whole = Block { x0: 0, y0: 0, w: small.width, h: small.height };
    let Some(film) = render_block(&job.scene, &small, whole, 0..1, &mut stats, &cancel) else {
        return;
    };
    let rgb = upscale(&film, k, w, h);
    if sh.epoch.load(Ordering::Acquire) != job.epoch {
        return;
    }
    // No lock: `publish` keeps a full frame of this epoch, or any of a later one, over it.
    let frame = Frame {
        epoch: job.epoch,
        spp: 0,
        width: w,
        height: h,
        rgb,
        var: Vec::new(),
        count: Vec::new(),
        preview: true,
        rel_error: f64::INFINITY,
        stats,
        elapsed: t0.elapsed(),
    };
    publish(sh, frame);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_preview_repeats_each_of_its_pixels_over_the_ones_it_stands_for() {
        // A 3×2 preview of a 10×7 image at k = 4: the last column and row cover fewer pixels.
        let mut film = Film::new(3, 2);
        for i in 0..6 {
            film.add(i, Vec3A::new(i as f32, 10.0 + i as f32, 0.25 * i as f32));
        }
        let rgb = upscale(&film, 4, 10, 7);
        assert_eq!(rgb.len(), 10 * 7 * 3);
        for y in 0..7usize {
            for x in 0..10usize {
                let want = film.mean(y / 4 * 3 + x / 4).to_array();
                assert_eq!(rgb[(y * 10 + x) * 3..][..3], want, "pixel ({x}, {y})");
            }
        }
    }
}
