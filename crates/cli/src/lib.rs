//! Penumbra's headless commands, `penumbra render`, `merge`, `verify` and `import-peers`: their
//! options (clap `Args`) and the helpers they share (scene loading, settings from the command
//! line, image metadata, partial files). No GUI: the `penumbra` binary dispatches here.
#![forbid(unsafe_code)]

pub mod outputs;

use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressStyle};
use outputs::{Output, check_outputs};
use penumbra_core::adaptive::{
    AdaptiveState, AdaptiveTarget, DEFAULT_MIN_SPP, Next, Stop, TileSpec, render_adaptive_from, render_round,
};
use penumbra_core::fsio::{MAX_EXR_BYTES, MAX_SCENE_BYTES, read_bounded, read_text_bounded};
use penumbra_core::image_io::{read_exr, write_atomic, write_exr, write_png};
use penumbra_core::integrator::pass::PassPlan;
use penumbra_core::partial::{self, AdaptiveHeader, MergeError, Merger, Partial, PartialHeader, SampleSet};
use penumbra_core::render::blocks;
use penumbra_core::settings::{format_shutter, parse_shutter};
use penumbra_core::{
    Display, IntegratorKind, MeshCache, RenderSettings, SamplerKind, Scene, ToneMap, default_threads, render_range,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Options of `penumbra render`.
#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// Output PNG (tonemapped sRGB).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Output EXR (linear RGB, 32-bit float).
    #[arg(long)]
    pub exr: Option<PathBuf>,
    /// Samples per pixel (default: the scene's `render.spp`).
    #[arg(long, conflicts_with = "samples")]
    pub spp: Option<u32>,
    /// Render only sample indices A..B (A inclusive, B exclusive) instead of 0..spp.
    #[arg(long, value_name = "A..B")]
    pub samples: Option<String>,
    /// Write the raw accumulation (sums, sums of squares, counts and header) as a partial EXR
    /// for `penumbra merge`; with `--noise`, the adaptive state after the last round (or, with
    /// `--tiles`, the round's part), for `--resume` and `penumbra merge`.
    #[arg(long, value_name = "PART.exr")]
    pub partial: Option<PathBuf>,
    /// Override the camera's shutter interval (e.g. one frame of an animation).
    #[arg(long, value_name = "OPEN..CLOSE", allow_hyphen_values = true)]
    pub shutter: Option<String>,
    /// A model file's camera by name or index (default: its first); model files only.
    #[arg(long, value_name = "NAME|INDEX")]
    pub camera: Option<String>,
    /// Image width (default: the scene's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (default: the scene's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Random seed (default: the scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sampler: independent, stratified, sobol, mt.
    #[arg(long)]
    pub sampler: Option<String>,
    /// Integrator: distributed, photon, path.
    #[arg(long)]
    pub integrator: Option<String>,
    /// Photons per photon map, one map per sample index (photon integrator; default: the
    /// scene's `render.photons`, else half the pixel count within 16384..=262144).
    #[arg(long)]
    pub photons: Option<u32>,
    /// Initial photon lookup radius in world units (default: the scene's
    /// `render.photon_radius`, else 0.5 % of the scene's diagonal).
    #[arg(long)]
    pub photon_radius: Option<f32>,
    /// Photon-map indirect diffuse light too (`false`: caustics only).
    #[arg(long)]
    pub photon_indirect: Option<bool>,
    /// Maximum path segments (default: the scene's).
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Samples of each area light at the first diffuse hit of every camera ray (shadow-ray
    /// splitting; default: the scene's `render.light_samples`, else for the distributed
    /// integrator 4 per sphere light, 2 with three or more sphere lights, lowered to 1 in a
    /// uniform render where a pilot of every 16th pixel finds that the extra shadow rays remove
    /// next to none of the noise; 1 without area lights and for the path tracer; the photon
    /// integrator keeps the rule).
    #[arg(long)]
    pub light_samples: Option<u32>,
    /// Path tracer: caustic connections, extra rays from diffuse hits towards mirror and glass
    /// objects, followed to a light (default: the scene's `render.specular_sampling`, true).
    #[arg(long)]
    pub specular_sampling: Option<bool>,
    /// Exposure of the PNG in stops.
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Tone curve of the PNG: clamp or reinhard.
    #[arg(long, default_value = "clamp")]
    pub tonemap: String,
    /// Compare the result with this linear EXR and print RMSE and relative MSE.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Per-pixel variance of the reference's mean (EXR): also print the noise-corrected error.
    #[arg(long, requires = "reference")]
    pub ref_var: Option<PathBuf>,
    /// Render until the estimated relative error of the image is at most this, e.g. 0.01, with
    /// per-pixel adaptive sampling (rounds give samples only to the pixels that need them;
    /// uniform passes with the photon integrator); `--spp` is then the most any pixel gets.
    #[arg(long)]
    pub noise: Option<f64>,
    /// Stop adaptive sampling after the round during which this many seconds pass (the image
    /// holds whole rounds); with or without `--noise`.
    #[arg(long, value_name = "SECONDS")]
    pub time_limit: Option<f64>,
    /// Continue an adaptive render from this partial: the state after some rounds (the
    /// `--partial` of an adaptive render, or `penumbra merge` of a round's tiles with the state
    /// before it), of the same scene, settings and `--noise`/`--spp`. Without `--tiles`, the
    /// rounds left are rendered, and the image is the one an uninterrupted render gives.
    #[arg(long, value_name = "STATE.exr")]
    pub resume: Option<PathBuf>,
    /// Adaptive: render only the next round, and only these tiles of it (16x16 pixel blocks,
    /// row by row): `A..B`, or `K/N`, the K-th (from 0) of N runs of tiles with nearly equal
    /// planned samples. Writes the round's part with --partial, to merge with the state it
    /// continues (`penumbra merge STATE.exr PART.exr...`); fails if the render is finished.
    #[arg(long, value_name = "A..B|K/N", requires = "partial")]
    pub tiles: Option<String>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Options of `penumbra merge`.
#[derive(clap::Args, Debug, Clone)]
pub struct MergeArgs {
    /// Partial files (from `penumbra render --partial`), in any order: disjoint sample ranges,
    /// or an adaptive render's state with the parts (`--tiles`) of the round after it.
    #[arg(required = true)]
    pub partials: Vec<PathBuf>,
    /// Output PNG (tonemapped sRGB); the partials must cover samples 0..B exactly.
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Output EXR (linear RGB, 32-bit float); the partials must cover samples 0..B exactly.
    #[arg(long)]
    pub exr: Option<PathBuf>,
    /// Output partial holding the union of the inputs' samples (which need not start at 0).
    #[arg(long, value_name = "PART.exr")]
    pub partial: Option<PathBuf>,
    /// Exposure of the PNG in stops.
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Tone curve of the PNG: clamp or reinhard.
    #[arg(long, default_value = "clamp")]
    pub tonemap: String,
    /// Print nothing on success.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Options of `penumbra verify`.
#[derive(clap::Args, Debug, Clone)]
pub struct VerifyArgs {
    /// Partial files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// One JSON object per line and file instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Most worker threads a command starts: far more than any machine has cores, and few enough
/// that starting them is instant (a million took 31 s for a 0.05 s render).
pub const MAX_THREADS: usize = 1024;

/// The worker thread count of `--threads` (default: all cores), refused outside
/// 1..=[`MAX_THREADS`].
pub fn threads_option(threads: Option<usize>) -> Result<usize> {
    match threads {
        None => Ok(default_threads().clamp(1, MAX_THREADS)),
        Some(t) if (1..=MAX_THREADS).contains(&t) => Ok(t),
        Some(t) => bail!("--threads must be in 1..={MAX_THREADS}, got {t}"),
    }
}

/// The outputs of `--out`, `--exr` and `--partial` that are given.
fn given<'a>(list: [(&'a str, Option<&'a PathBuf>); 3]) -> Vec<Output<'a>> {
    list.into_iter().filter_map(|(option, p)| p.map(|p| Output { option, path: p.as_path() })).collect()
}

/// Parses a sampler name with a helpful error.
pub fn parse_sampler(name: &str) -> Result<SamplerKind> {
    SamplerKind::from_name(name)
        .with_context(|| format!("unknown sampler `{name}` (expected independent, stratified, sobol or mt)"))
}

/// Parses an integrator name.
pub fn parse_integrator(name: &str) -> Result<IntegratorKind> {
    IntegratorKind::from_name(name)
        .with_context(|| format!("unknown integrator `{name}` (expected distributed, photon or path)"))
}

/// Loads a scene file.
pub fn load_scene(path: &Path) -> Result<Scene> {
    let scene = Scene::load_with(path, &MeshCache::default())?;
    log_notes(&scene);
    Ok(scene)
}

/// Prints what the scene's build decided on its own (default camera and light of a model,
/// fallbacks for what a model file asks and Penumbra cannot do) to standard error.
pub fn log_notes(scene: &Scene) {
    for n in &scene.notes {
        eprintln!("note: {n}");
    }
}

/// Loads a scene file, with the camera's shutter interval replaced by `shutter` if given and,
/// for a model file, the camera `camera` (a name or index) of the file.
pub fn load_scene_with(path: &Path, shutter: Option<(f32, f32)>, camera: Option<&str>) -> Result<Scene> {
    let cache = MeshCache::default();
    let scene = match camera {
        None => Scene::load_with(path, &cache)?,
        Some(_) if !penumbra_core::scene::is_model(path) => {
            bail!("--camera chooses a camera of a model file (.gltf, .glb); a scene file has its own [camera]")
        }
        Some(c) => Scene::load_model(path, &cache, Some(c))?,
    };
    log_notes(&scene);
    let Some((open, close)) = shutter else { return Ok(scene) };
    let mut desc = scene.desc.clone();
    desc.camera.shutter_open = open;
    desc.camera.shutter_close = close;
    scene.rebuild(desc, &cache).with_context(|| format!("--shutter {}", format_shutter((open, close))))
}

/// Parses `--tonemap`.
pub fn parse_tonemap(name: &str) -> Result<ToneMap> {
    Ok(match name {
        "clamp" => ToneMap::Clamp,
        "reinhard" => ToneMap::Reinhard,
        t => bail!("unknown tonemap `{t}` (expected clamp or reinhard)"),
    })
}

/// Render settings: the scene's `[render]` table with the command line's options applied,
/// resolved and validated once (errors name the option).
pub fn settings_from(scene: &Scene, a: &RenderArgs) -> Result<RenderSettings> {
    let mut r = scene.desc.render.clone();
    r.width = a.width.unwrap_or(r.width);
    r.height = a.height.unwrap_or(r.height);
    r.seed = a.seed.unwrap_or(r.seed);
    if let Some(n) = &a.sampler {
        r.sampler = parse_sampler(n)?;
    }
    if let Some(n) = &a.integrator {
        r.integrator = parse_integrator(n)?;
    }
    r.max_depth = a.max_depth.unwrap_or(r.max_depth);
    r.specular_sampling = a.specular_sampling.unwrap_or(r.specular_sampling);
    r.light_samples = a.light_samples.or(r.light_samples);
    r.photons = a.photons.or(r.photons);
    r.photon_radius = a.photon_radius.or(r.photon_radius);
    r.photon_indirect = a.photon_indirect.unwrap_or(r.photon_indirect);
    let s = RenderSettings::resolve(&r, scene);
    s.validate().map_err(|e| anyhow!("{} {}", e.option(), e.message))?;
    Ok(s)
}

/// What an adaptive render made.
struct Adaptive {
    film: penumbra_core::Film,
    stats: penumbra_core::Stats,
    /// The samples per pixel written into the metadata (the mean, rounded up).
    spp: u32,
    /// The state (or the round's part, with `--tiles`) for `--partial`.
    partial: Option<Partial>,
}

/// The mean samples per pixel of `film`, rounded up (an adaptive image's `spp` metadata).
fn mean_spp(film: &penumbra_core::Film) -> u32 {
    let total: u64 = film.count.iter().map(|&c| u64::from(c)).sum();
    total.div_ceil(film.len().max(1) as u64) as u32
}

/// Why an adaptive render stopped, in words.
fn stop_words(stop: Stop) -> &'static str {
    match stop {
        Stop::Target => "reached the target",
        Stop::MaxSpp => "stopped at the --spp cap",
        Stop::Time => "stopped at the --time-limit",
    }
}

/// `render --noise` / `--time-limit`: per-pixel adaptive rounds (uniform passes to the noise
/// target with an integrator that needs per-pass photon maps); `--resume` continues from a
/// state, `--tiles` renders one round's tiles.
fn render_adaptively(
    scene: &Scene,
    s: &RenderSettings,
    a: &RenderArgs,
    shutter: Option<(f32, f32)>,
    tiles: Option<&TileSpec>,
    threads: usize,
    t0: Instant,
) -> Result<Adaptive> {
    // --spp is the cap; without it, effectively unbounded.
    let max = a.spp.unwrap_or(1 << 20);
    let target = a.noise.unwrap_or(0.0);
    if PassPlan::new(scene, s).fixes_counts() {
        if a.time_limit.is_some() || a.resume.is_some() || a.tiles.is_some() || a.partial.is_some() {
            bail!(
                "--time-limit, --resume, --tiles and --partial need per-pixel sample counts, which the {} integrator's photon maps do not allow here",
                s.integrator.name()
            );
        }
        let r = penumbra_core::render_to_noise(scene, s, target, 4, max, threads);
        println!(
            "noise target {target}: estimated relative error {:.5} after {} uniform passes, {} spp{}",
            r.rel_error,
            r.passes,
            r.spp,
            if r.rel_error > target { " (stopped at the --spp cap)" } else { "" }
        );
        return Ok(Adaptive { film: r.film, stats: r.stats, spp: r.spp, partial: None });
    }
    let goal = AdaptiveTarget {
        rel_error: target,
        min_spp: DEFAULT_MIN_SPP.min(max),
        max_spp: max,
        deadline: a.time_limit.map(|t| t0 + std::time::Duration::from_secs_f64(t)),
    };
    let base = PartialHeader::new(scene, s, shutter, SampleSet::default());
    let state = match &a.resume {
        None => AdaptiveState::new(s.width, s.height),
        Some(path) => {
            let p = read_partial(path)?;
            let expected = PartialHeader {
                adaptive: Some(AdaptiveHeader {
                    noise: goal.rel_error,
                    min_spp: goal.min_spp,
                    max_spp: goal.max_spp,
                    round: 0,
                    tiles: SampleSet::default(),
                }),
                ..base.clone()
            };
            if let Some(what) = expected.mismatch(&p.header) {
                bail!(
                    "--resume {}: rendered otherwise than this render ({what}: the partial's vs this one's)",
                    path.display()
                );
            }
            AdaptiveState::from_partial(&p).map_err(|e| anyhow!("--resume {}: {e}", path.display()))?
        }
    };
    if let Some(spec) = tiles {
        let (next, rel_error) = state.next(&goal);
        let want = match next {
            Next::Round(want) => want,
            Next::Stop(stop) => bail!(
                "nothing to render: the adaptive render is finished after round {} ({}, estimated relative error {rel_error:.5})",
                state.round,
                stop_words(stop)
            ),
        };
        let tiles = spec.resolve(s.width, s.height, &state.film.count, &want).map_err(|e| anyhow!("--tiles {e}"))?;
        let (part, stats) = render_round(scene, s, &state, &want, &tiles, threads);
        let total: u64 = part.film.count.iter().map(|&c| u64::from(c)).sum();
        println!(
            "adaptive: round {} of tiles {} (of 0..{}): {total} samples{}",
            part.round,
            if tiles.is_empty() { "(none)".to_string() } else { tiles.to_string() },
            penumbra_core::adaptive::tile_count(s.width, s.height),
            if state.round >= 2 {
                format!("; estimated relative error before it {rel_error:.5}")
            } else {
                String::new()
            }
        );
        let partial = Some(part.to_partial(&base, &goal));
        return Ok(Adaptive { spp: mean_spp(&part.film), film: part.film, stats, partial });
    }
    let r = render_adaptive_from(scene, s, &goal, state, threads);
    let film = &r.state.film;
    let counts = &film.count;
    let total: u64 = counts.iter().map(|&c| u64::from(c)).sum();
    let (lo, hi) = (counts.iter().min().copied().unwrap_or(0), counts.iter().max().copied().unwrap_or(0));
    println!(
        "adaptive: estimated relative error {:.5} after {} rounds, {} samples ({:.1} spp on average, {lo}..={hi} per pixel); {}",
        r.rel_error,
        r.state.round,
        total,
        total as f64 / counts.len().max(1) as f64,
        stop_words(r.stop)
    );
    let partial = a.partial.as_ref().map(|_| r.state.to_partial(&base, &goal));
    Ok(Adaptive { spp: mean_spp(film), film: r.state.film, stats: r.stats, partial })
}

/// What a finished render reports.
pub struct RenderReport {
    /// Wall time of the render itself (scene loaded).
    pub seconds: f64,
    /// Linear RGB.
    pub rgb: Vec<f32>,
    /// Settings used.
    pub settings: RenderSettings,
    /// Samples per pixel.
    pub spp: u32,
}

/// `penumbra render`.
pub fn render(a: &RenderArgs) -> Result<RenderReport> {
    if a.out.is_none() && a.exr.is_none() && a.reference.is_none() && a.partial.is_none() {
        bail!("nothing to write: give --out image.png, --exr image.exr and/or --partial part.exr");
    }
    let shutter = a.shutter.as_deref().map(parse_shutter).transpose().map_err(|e| anyhow!("--shutter {e}"))?;
    let scene = load_scene_with(&a.scene, shutter, a.camera.as_deref())?;
    let s = settings_from(&scene, a)?;
    let range = match &a.samples {
        Some(r) => partial::parse_range(r).map_err(|e| anyhow!("--samples {e}"))?,
        None => 0..a.spp.unwrap_or(scene.desc.render.spp),
    };
    let spp = range.end - range.start;
    if spp == 0 {
        bail!("--spp must be >= 1");
    }
    let tonemap = parse_tonemap(&a.tonemap)?;
    if !a.exposure.is_finite() {
        bail!("--exposure must be a finite number");
    }
    let threads = threads_option(a.threads)?;
    let mut inputs = scene.input_files();
    inputs.extend(a.reference.iter().chain(&a.ref_var).chain(&a.resume).cloned());
    check_outputs(
        &given([("--out", a.out.as_ref()), ("--exr", a.exr.as_ref()), ("--partial", a.partial.as_ref())]),
        &inputs,
    )?;
    // The reference is read before the render, so a bad one fails in a second, not after it.
    let reference = match &a.reference {
        Some(r) => {
            let image = read_exr(r)?;
            if (image.width, image.height) != (s.width, s.height) {
                bail!(
                    "comparing with {}: the reference is {}x{}, the render {}x{}",
                    r.display(),
                    image.width,
                    image.height,
                    s.width,
                    s.height
                );
            }
            Some((r, image))
        }
        None => None,
    };
    let ref_var = match &a.ref_var {
        Some(v) => {
            let var = read_exr(v)?;
            if (var.width, var.height) != (s.width, s.height) {
                bail!("--ref-var is {}x{}, the render {}x{}", var.width, var.height, s.width, s.height);
            }
            Some((v, var))
        }
        None => None,
    };
    let n_blocks = blocks(s.width, s.height).len();
    let progress = AtomicUsize::new(0);
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(n_blocks as u64) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} blocks, eta {eta}")
            .expect("template"),
    );
    if let Some(x) = a.noise
        && !(x.is_finite() && x > 0.0)
    {
        bail!("--noise must be a positive number, e.g. 0.01");
    }
    if let Some(t) = a.time_limit
        && !(t.is_finite() && t > 0.0)
    {
        bail!("--time-limit must be a positive number of seconds, e.g. 10");
    }
    let adaptive = a.noise.is_some() || a.time_limit.is_some();
    if adaptive && a.samples.is_some() {
        bail!("--noise and --time-limit decide the sample counts: they cannot be combined with --samples");
    }
    if !adaptive && (a.resume.is_some() || a.tiles.is_some()) {
        bail!("--resume and --tiles continue an adaptive render: give its --noise (and --spp)");
    }
    let tiles = a.tiles.as_deref().map(TileSpec::parse).transpose().map_err(|e| anyhow!("--tiles {e}"))?;
    if a.tiles.is_some() && (a.out.is_some() || a.exr.is_some() || a.reference.is_some() || a.time_limit.is_some()) {
        bail!(
            "--tiles renders one round of some tiles, not an image: write it with --partial only and merge it with the state it continues"
        );
    }
    let t0 = Instant::now();
    // The pilot that measures an automatic light-sample count of a uniform render is part of
    // the render's time.
    let automatic = !adaptive && a.light_samples.or(scene.desc.render.light_samples).is_none();
    let (s, pilot) = penumbra_core::pilot::resolve(&scene, s, automatic, threads);
    let mut adaptive_partial = None;
    let (film, stats, spp, secs) = if adaptive {
        let r = render_adaptively(&scene, &s, a, shutter, tiles.as_ref(), threads, t0)?;
        adaptive_partial = r.partial;
        (r.film, r.stats, r.spp, t0.elapsed().as_secs_f64())
    } else {
        let (film, stats, secs) = std::thread::scope(|sc| {
            // Timed inside the thread: the loop below only notices the end at its next poll.
            let h = sc.spawn(|| {
                let (film, stats) = render_range(&scene, &s, range.clone(), threads, Some(&progress));
                (film, stats, t0.elapsed().as_secs_f64())
            });
            while !h.is_finished() {
                bar.set_position(progress.load(Ordering::Relaxed) as u64);
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            h.join().expect("render thread")
        });
        (film, stats, spp, secs)
    };
    bar.finish_and_clear();
    let rgb = film.to_rgb();
    let estimate = (!adaptive && ref_var.is_some()).then(|| film.relative_error());
    let meta = s.image_metadata(&scene.name(), spp, shutter);
    write_images(a.out.as_deref(), a.exr.as_deref(), &s, &rgb, &meta, Display { exposure: a.exposure, tonemap })?;
    if let Some(path) = &a.partial {
        let p = match adaptive_partial {
            Some(p) => p,
            None => Partial::new(PartialHeader::new(&scene, &s, shutter, SampleSet::from_range(range.clone())), film),
        };
        let bytes = p.encode().with_context(|| format!("{}", path.display()))?;
        write_atomic(path, &bytes)?;
    }
    let samples = stats.samples as f64;
    println!(
        "rendered {} at {}x{}, {} spp{} ({} sampler, {} integrator, {} thread{}) in {:.3} s: {:.3} M samples/s, {:.3} M rays/s ({:.2} rays/sample)",
        scene.name(),
        s.width,
        s.height,
        spp,
        if range.start == 0 { String::new() } else { format!(" (samples {}..{})", range.start, range.end) },
        s.sampler,
        s.integrator.name(),
        threads,
        if threads == 1 { "" } else { "s" },
        secs,
        samples / secs / 1e6,
        stats.rays() as f64 / secs / 1e6,
        stats.rays() as f64 / samples.max(1.0)
    );
    if let Some(p) = pilot {
        println!(
            "light samples: {} per area light, chosen by a pilot (variance at 1 / {}: {:.3e} / {:.3e})",
            p.light_samples,
            penumbra_core::pilot::HIGH,
            p.variance[0],
            p.variance[1]
        );
    }
    if stats.photons > 0 {
        println!(
            "photons: {} emitted ({} per sample index), {} photon rays",
            stats.photons,
            stats.photons / u64::from(spp),
            stats.photon_rays
        );
    }
    if stats.light_paths > 0 {
        println!("light paths: {} traced for the caustics, {} rays", stats.light_paths, stats.light_path_rays);
    }
    if stats.nonfinite_samples > 0 {
        println!("warning: {} non-finite samples were replaced by zero", stats.nonfinite_samples);
    }
    if let Some((r, reference)) = &reference {
        let m =
            compare(&rgb, s.width, s.height, reference).with_context(|| format!("comparing with {}", r.display()))?;
        println!("vs {}: rmse {:.6e}, rel_rmse {:.5}, relmse {:.6e}", r.display(), m.rmse, m.rel_rmse, m.relmse);
        if let Some((v, var)) = &ref_var {
            let m = penumbra_core::metrics::compare(&rgb, &reference.rgb, Some(&var.rgb));
            println!(
                "noise-corrected (reference variance {}): rmse_c {:.6e}, rel_rmse_c {:.5}",
                v.display(),
                m.rmse_c,
                m.rel_rmse_c
            );
            if let Some(estimate) = estimate {
                // The plain estimate from per-pixel sample variances, against the truth (it
                // overstates the error of low-discrepancy samples).
                println!(
                    "estimated relative error (sample variance): {estimate:.5}, true / estimate {:.2}",
                    m.rel_rmse_c / estimate
                );
            }
        }
    }
    Ok(RenderReport { seconds: secs, rgb, settings: s, spp })
}

pub use penumbra_core::metrics::ErrorMetrics;

/// Compares linear RGB with a reference image of the same size.
pub fn compare(
    rgb: &[f32],
    width: u32,
    height: u32,
    reference: &penumbra_core::image_io::RgbImage,
) -> Result<ErrorMetrics> {
    if (reference.width, reference.height) != (width, height) {
        bail!("the reference is {}x{}, the render {}x{}", reference.width, reference.height, width, height);
    }
    Ok(penumbra_core::metrics::compare(rgb, &reference.rgb, None))
}

/// `penumbra import-peers`: peers JSON to a TOML scene (mesh paths rewritten for the new folder).
/// The scene is built (and so validated, errors naming the input) before anything is written;
/// the TOML is written atomically and never over the input or one of its meshes.
pub fn import_peers(input: &Path, out: &Path) -> Result<()> {
    let text = read_text_bounded(input, MAX_SCENE_BYTES, "a scene")
        .map_err(|e| anyhow!("{}: cannot read scene file: {e}", input.display()))?;
    let peers = penumbra_core::scene::peers::parse(&text, input)?;
    let scene = Scene::build(peers.to_desc(input)?, input, &MeshCache::default())?;
    let out_dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let desc = peers.to_desc_rebased(input, out_dir)?;
    let toml = toml::to_string(&desc).context("serialising the scene")?;
    let header = format!("# Imported from {} (peers-scene/1) by `penumbra import-peers`.\n", input.display());
    let text = header + &toml;
    // What is written must read back as the same description.
    let back = penumbra_core::scene::parse_toml(&text, out)?;
    if back != desc {
        bail!("{}: the converted scene does not read back as written (an internal error)", input.display());
    }
    std::fs::create_dir_all(out_dir).with_context(|| format!("cannot create {}", out_dir.display()))?;
    check_outputs(&[Output { option: "--out", path: out }], &scene.input_files())?;
    write_atomic(out, text.as_bytes())?;
    println!("wrote {}", out.display());
    Ok(())
}

/// Writes the finished PNG and/or EXR of linear `rgb`.
fn write_images(
    out: Option<&Path>,
    exr: Option<&Path>,
    s: &RenderSettings,
    rgb: &[f32],
    meta: &[(String, String)],
    display: Display,
) -> Result<()> {
    if let Some(out) = out {
        write_png(out, s.width, s.height, &display.apply(rgb), meta)?;
    }
    if let Some(exr) = exr {
        write_exr(exr, s.width, s.height, rgb, meta)?;
    }
    Ok(())
}

/// Reads and verifies one partial file; errors name the file.
pub fn read_partial(path: &Path) -> Result<Partial> {
    let bytes =
        read_bounded(path, MAX_EXR_BYTES, "a partial").map_err(|e| anyhow!("{}: cannot read: {e}", path.display()))?;
    Partial::decode(&bytes).with_context(|| format!("{}", path.display()))
}

/// `penumbra merge`.
pub fn merge(a: &MergeArgs) -> Result<()> {
    if a.out.is_none() && a.exr.is_none() && a.partial.is_none() {
        bail!("nothing to write: give --out image.png, --exr image.exr and/or --partial merged.exr");
    }
    let tonemap = parse_tonemap(&a.tonemap)?;
    if !a.exposure.is_finite() {
        bail!("--exposure must be a finite number");
    }
    check_outputs(
        &given([("--out", a.out.as_ref()), ("--exr", a.exr.as_ref()), ("--partial", a.partial.as_ref())]),
        &a.partials,
    )?;
    let t0 = Instant::now();
    let name = |i: usize| a.partials[i].display().to_string();
    let describe = |e: MergeError| match e {
        MergeError::Empty => anyhow!("no partials given"),
        MergeError::Mismatch { file, first, what } => {
            anyhow!(
                "{} does not match {}: {what}; partials of different scenes or settings cannot be merged",
                name(file),
                name(first)
            )
        }
        MergeError::Overlap { file, other, range } => anyhow!(
            "{} and {} both hold samples {}..{}; partials must hold disjoint sample ranges",
            name(file),
            name(other),
            range.start,
            range.end
        ),
        MergeError::TileOverlap { file, other, round, tiles } => anyhow!(
            "{} and {} both hold tiles {}..{} of adaptive round {round}; a round's parts must hold disjoint tiles",
            name(file),
            name(other),
            tiles.start,
            tiles.end
        ),
        MergeError::Round { file, round, held, why } => {
            anyhow!("{} holds adaptive round {round}, the partials before it round {held}: {why}", name(file))
        }
        MergeError::Pixel { file, pixel: (x, y), range, held } => anyhow!(
            "{} holds samples {}..{} of pixel ({x}, {y}), the partials before it {}..{}: {}",
            name(file),
            range.start,
            range.end,
            held.start,
            held.end,
            if range.start < held.end && held.start < range.end {
                "they overlap (the same part or state twice?)"
            } else {
                "they leave a gap (a round is missing between them)"
            }
        ),
    };
    // One partial in memory at a time besides the sum.
    let mut merger = Merger::new();
    for path in &a.partials {
        merger.add(read_partial(path)?).map_err(describe)?;
    }
    let merged = merger.finish().map_err(describe)?;
    let h = &merged.header;
    let s = h.settings;
    let end = h.samples.ranges().last().map_or(0, |r| r.end);
    if let Some(ad) = &h.adaptive {
        let status = AdaptiveStatus::of(&merged);
        if a.out.is_some() || a.exr.is_some() {
            let state = status
                .state
                .as_ref()
                .map_err(|e| anyhow!("the merged partials are not a whole adaptive state: {e}"))?;
            let meta = s.image_metadata(&h.scene_name, mean_spp(&state.film), h.shutter);
            let rgb = state.film.to_rgb();
            let display = Display { exposure: a.exposure, tonemap };
            write_images(a.out.as_deref(), a.exr.as_deref(), &s, &rgb, &meta, display)?;
        }
        if let Some(path) = &a.partial {
            write_atomic(path, &merged.encode().with_context(|| format!("{}", path.display()))?)?;
        }
        if !a.quiet {
            println!(
                "merged {} partials of {} at {}x{}: adaptive round {}, tiles {}; {} ({:.3} s)",
                a.partials.len(),
                h.scene_name,
                s.width,
                s.height,
                ad.round,
                ad.tiles,
                status.describe(),
                t0.elapsed().as_secs_f64()
            );
        }
        return Ok(());
    }
    if a.out.is_some() || a.exr.is_some() {
        if h.samples.as_prefix().is_none() {
            let gaps: Vec<String> =
                h.samples.gaps_below(end).iter().map(|r| format!("{}..{}", r.start, r.end)).collect();
            bail!(
                "the partials hold samples {} but a finished image needs 0..{end} with none missing: samples {} are missing",
                h.samples,
                gaps.join(", ")
            );
        }
        let rgb = merged.film.to_rgb();
        let meta = s.image_metadata(&h.scene_name, end, h.shutter);
        write_images(a.out.as_deref(), a.exr.as_deref(), &s, &rgb, &meta, Display { exposure: a.exposure, tonemap })?;
    }
    if let Some(path) = &a.partial {
        let bytes = merged.encode().with_context(|| format!("{}", path.display()))?;
        write_atomic(path, &bytes)?;
    }
    if !a.quiet {
        println!(
            "merged {} partials of {} at {}x{}: samples {} in {:.3} s",
            a.partials.len(),
            h.scene_name,
            s.width,
            s.height,
            h.samples,
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// What an adaptive partial is: a whole state (and then its estimate and whether the render
/// is finished) or a part of one.
struct AdaptiveStatus {
    /// The state, or why the partial is not one.
    state: Result<AdaptiveState, String>,
    /// Estimated relative error of a state (infinite before round 2).
    rel_error: Option<f64>,
    /// Why a state's render is finished, if it is.
    stop: Option<Stop>,
}

impl AdaptiveStatus {
    fn of(p: &Partial) -> Self {
        let state = AdaptiveState::from_partial(p);
        let (mut rel_error, mut stop) = (None, None);
        if let (Ok(st), Some(h)) = (&state, &p.header.adaptive) {
            let (next, err) = st.next(&AdaptiveTarget::from_header(h));
            rel_error = Some(err);
            if let Next::Stop(s) = next {
                stop = Some(s);
            }
        }
        Self { state, rel_error, stop }
    }

    fn describe(&self) -> String {
        match (&self.state, self.stop, self.rel_error) {
            (Err(e), ..) => format!("a part of a round, not a whole state ({e})"),
            (Ok(st), Some(stop), Some(e)) => {
                format!("finished after round {} ({}, estimated relative error {e:.5})", st.round, stop_words(stop))
            }
            (Ok(st), _, Some(e)) if e.is_finite() => {
                format!("estimated relative error {e:.5}; next: round {}", st.round + 1)
            }
            (Ok(st), ..) => format!("next: round {}", st.round + 1),
        }
    }
}

/// The `finished` value of `verify --json`.
fn stop_key(stop: Stop) -> &'static str {
    match stop {
        Stop::Target => "target",
        Stop::MaxSpp => "max_spp",
        Stop::Time => "time",
    }
}

fn json_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if u32::from(c) < 0x20 => out.push_str(&format!("\\u{:04x}", u32::from(c))),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// `penumbra verify`: exits non-zero if any file is not a valid partial.
pub fn verify(a: &VerifyArgs) -> Result<()> {
    let mut bad = 0;
    for path in &a.files {
        let file = path.display().to_string();
        match read_partial(path) {
            Ok(p) => {
                let h = &p.header;
                let s = &h.settings;
                let status = h.adaptive.as_ref().map(|ad| (ad, AdaptiveStatus::of(&p)));
                if a.json {
                    let adaptive = match &status {
                        None => String::new(),
                        Some((ad, st)) => format!(
                            ",\"noise\":{:?},\"min_spp\":{},\"max_spp\":{},\"round\":{},\"tiles\":\"{}\",\"tile_count\":{},\"state\":{},\"rel_error\":{},\"finished\":{},\"spp\":{}",
                            ad.noise,
                            ad.min_spp,
                            ad.max_spp,
                            ad.round,
                            ad.tiles,
                            penumbra_core::adaptive::tile_count(s.width, s.height),
                            st.state.is_ok(),
                            st.rel_error.filter(|e| e.is_finite()).map_or("null".into(), |e| format!("{e:?}")),
                            st.stop.map_or("null".into(), |stop| json_string(stop_key(stop))),
                            mean_spp(&p.film)
                        ),
                    };
                    println!(
                        "{{\"file\":{},\"ok\":true,\"scene\":{},\"scene_hash\":\"{:016x}\",\"width\":{},\"height\":{},\"seed\":{},\"sampler\":\"{}\",\"integrator\":\"{}\",\"max_depth\":{},\"light_samples\":{},\"shutter\":{},\"samples\":\"{}\",\"checksum\":\"{:016x}\"{adaptive}}}",
                        json_string(&file),
                        json_string(&h.scene_name),
                        h.scene_hash,
                        s.width,
                        s.height,
                        s.seed,
                        s.sampler.name(),
                        s.integrator.name(),
                        s.max_depth,
                        s.light_samples,
                        h.shutter.map_or("null".into(), |sh| json_string(&format_shutter(sh))),
                        if h.adaptive.is_some() { "per-pixel".to_string() } else { h.samples.to_string() },
                        partial::partial_checksum(&p)
                    );
                } else {
                    println!(
                        "ok {file}: {} (scene hash {:016x}) {}x{}, seed {}, {} sampler, {} integrator, max depth {}, light samples {}{}, samples {}",
                        h.scene_name,
                        h.scene_hash,
                        s.width,
                        s.height,
                        s.seed,
                        s.sampler.name(),
                        s.integrator.name(),
                        s.max_depth,
                        s.light_samples,
                        h.shutter.map_or(String::new(), |sh| format!(", shutter {}", format_shutter(sh))),
                        match &status {
                            None => h.samples.to_string(),
                            Some((ad, st)) => format!(
                                "per pixel: adaptive (noise {:?}, min_spp {}, max_spp {}) round {}, tiles {} of 0..{}; {}",
                                ad.noise,
                                ad.min_spp,
                                ad.max_spp,
                                ad.round,
                                ad.tiles,
                                penumbra_core::adaptive::tile_count(s.width, s.height),
                                st.describe()
                            ),
                        }
                    );
                }
            }
            Err(e) => {
                bad += 1;
                if a.json {
                    println!(
                        "{{\"file\":{},\"ok\":false,\"error\":{}}}",
                        json_string(&file),
                        json_string(&format!("{e:#}"))
                    );
                } else {
                    eprintln!("error: {e:#}");
                }
            }
        }
    }
    if bad > 0 {
        bail!("{bad} of {} files are not valid partials", a.files.len());
    }
    Ok(())
}
