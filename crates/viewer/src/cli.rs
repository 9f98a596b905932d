//! The command line: `penumbra render`, `penumbra view`, ...

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use penumbra_core::image_io::{read_exr, write_exr, write_png};
use penumbra_core::render::blocks;
use penumbra_core::{
    Display, IntegratorKind, MeshCache, RenderSettings, SamplerKind, Scene, ToneMap,
    default_threads, render_range,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Penumbra: an interactive distributed ray tracer.
#[derive(Parser, Debug)]
#[command(name = "penumbra", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene headless to PNG (tonemapped sRGB) and/or EXR (linear radiance).
    Render(RenderArgs),
    /// Convergence benchmark: error against a reference per sampler and spp, sampler and
    /// effect costs (`--peers KIT`: the peers scenes; `--interactive`: the progressive renderer).
    Bench(crate::bench::BenchArgs),
    /// Convert a peers-scene/1 JSON file to a Penumbra TOML scene.
    ImportPeers {
        /// The JSON scene.
        input: PathBuf,
        /// The TOML file to write.
        #[arg(long, short)]
        out: PathBuf,
    },
}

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
    #[arg(long)]
    pub spp: Option<u32>,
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
    /// Integrator: distributed, path.
    #[arg(long)]
    pub integrator: Option<String>,
    /// Maximum path segments (default: the scene's).
    #[arg(long)]
    pub max_depth: Option<u32>,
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
    /// Render progressive passes until the estimated relative error of the image (from the
    /// per-pixel sums of squares) is at most this, e.g. 0.01; `--spp` is then the maximum.
    #[arg(long)]
    pub noise: Option<f64>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the command line; errors print as one clear message and exit with status 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Render(args)) => render(&args).map(|_| ()),
        Some(Command::Bench(args)) => crate::bench::bench(&args),
        Some(Command::ImportPeers { input, out }) => import_peers(&input, &out),
        None => {
            println!(
                "No viewer in this build yet; try `penumbra render assets/scene1.toml --out scene1.png`."
            );
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Parses a sampler name with a helpful error.
pub fn parse_sampler(name: &str) -> Result<SamplerKind> {
    SamplerKind::from_name(name).with_context(|| {
        format!("unknown sampler `{name}` (expected independent, stratified, sobol or mt)")
    })
}

/// Parses an integrator name.
pub fn parse_integrator(name: &str) -> Result<IntegratorKind> {
    Ok(match name {
        "distributed" | "cook" => IntegratorKind::Distributed,
        "path" => IntegratorKind::Path,
        _ => bail!("unknown integrator `{name}` (expected distributed or path)"),
    })
}

/// Loads a scene file.
pub fn load_scene(path: &Path) -> Result<Scene> {
    Ok(Scene::load_with(path, &MeshCache::default())?)
}

/// Render settings from the scene's defaults and the command line.
pub fn settings_from(scene: &Scene, a: &RenderArgs) -> Result<RenderSettings> {
    let mut s = RenderSettings::from_scene(scene);
    if let Some(w) = a.width {
        s.width = w;
    }
    if let Some(h) = a.height {
        s.height = h;
    }
    if !(1..=16384).contains(&s.width) || !(1..=16384).contains(&s.height) {
        bail!(
            "--width and --height must be in 1..=16384, got {}x{}",
            s.width,
            s.height
        );
    }
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    if let Some(n) = &a.sampler {
        s.sampler = parse_sampler(n)?;
    }
    if let Some(n) = &a.integrator {
        s.integrator = parse_integrator(n)?;
    }
    if let Some(d) = a.max_depth {
        if d == 0 || d > 64 {
            bail!("--max-depth must be in 1..=64, got {d}");
        }
        s.max_depth = d;
    }
    Ok(s)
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
    if a.out.is_none() && a.exr.is_none() && a.reference.is_none() {
        bail!("nothing to write: give --out image.png and/or --exr image.exr");
    }
    let scene = load_scene(&a.scene)?;
    let s = settings_from(&scene, a)?;
    let spp = a.spp.unwrap_or(scene.desc.render.spp);
    if spp == 0 {
        bail!("--spp must be >= 1");
    }
    let tonemap = match a.tonemap.as_str() {
        "clamp" => ToneMap::Clamp,
        "reinhard" => ToneMap::Reinhard,
        t => bail!("unknown tonemap `{t}` (expected clamp or reinhard)"),
    };
    if !a.exposure.is_finite() {
        bail!("--exposure must be a finite number");
    }
    let threads = a.threads.unwrap_or_else(default_threads).max(1);
    let n_blocks = blocks(s.width, s.height).len();
    let progress = AtomicUsize::new(0);
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(n_blocks as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} blocks, eta {eta}",
        )
        .expect("template"),
    );
    if let Some(x) = a.noise {
        if !(x.is_finite() && x > 0.0) {
            bail!("--noise must be a positive number, e.g. 0.01");
        }
    }
    let t0 = Instant::now();
    let (film, stats, spp) = if let Some(target) = a.noise {
        // --spp is the cap; without it, effectively unbounded.
        let max = a.spp.unwrap_or(1 << 20);
        let r = penumbra_core::render_to_noise(&scene, &s, target, 4, max, threads);
        println!(
            "noise target {target}: estimated relative error {:.5} after {} passes, {} spp{}",
            r.rel_error,
            r.passes,
            r.spp,
            if r.rel_error > target {
                " (stopped at the --spp cap)"
            } else {
                ""
            }
        );
        (r.film, r.stats, r.spp)
    } else {
        let (film, stats) = std::thread::scope(|sc| {
            let h = sc.spawn(|| render_range(&scene, &s, 0..spp, threads, Some(&progress)));
            while !h.is_finished() {
                bar.set_position(progress.load(Ordering::Relaxed) as u64);
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            h.join().expect("render thread")
        });
        (film, stats, spp)
    };
    let secs = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let rgb = film.to_rgb();
    let meta = metadata(&scene, &s, spp);
    if let Some(out) = &a.out {
        let rgba = Display {
            exposure: a.exposure,
            tonemap,
        }
        .apply(&rgb);
        write_png(out, s.width, s.height, &rgba, &meta)?;
    }
    if let Some(exr) = &a.exr {
        write_exr(exr, s.width, s.height, &rgb, &meta)?;
    }
    let samples = stats.samples as f64;
    println!(
        "rendered {} at {}x{}, {} spp ({} sampler, {} integrator, {} threads) in {:.3} s: {:.3} M samples/s, {:.3} M rays/s ({:.2} rays/sample)",
        scene.name(),
        s.width,
        s.height,
        spp,
        s.sampler,
        s.integrator.name(),
        threads,
        secs,
        samples / secs / 1e6,
        stats.rays() as f64 / secs / 1e6,
        stats.rays() as f64 / samples.max(1.0)
    );
    if stats.nonfinite_samples > 0 {
        println!(
            "warning: {} non-finite samples were replaced by zero",
            stats.nonfinite_samples
        );
    }
    if let Some(r) = &a.reference {
        let reference = read_exr(r)?;
        let m = compare(&rgb, s.width, s.height, &reference)
            .with_context(|| format!("comparing with {}", r.display()))?;
        println!(
            "vs {}: rmse {:.6e}, rel_rmse {:.5}, relmse {:.6e}",
            r.display(),
            m.rmse,
            m.rel_rmse,
            m.relmse
        );
        if let Some(v) = &a.ref_var {
            let var = read_exr(v)?;
            if (var.width, var.height) != (s.width, s.height) {
                bail!(
                    "--ref-var is {}x{}, the render {}x{}",
                    var.width,
                    var.height,
                    s.width,
                    s.height
                );
            }
            let m = penumbra_core::metrics::compare(&rgb, &reference.rgb, Some(&var.rgb));
            println!(
                "noise-corrected (reference variance {}): rmse_c {:.6e}, rel_rmse_c {:.5}",
                v.display(),
                m.rmse_c,
                m.rel_rmse_c
            );
        }
    }
    Ok(RenderReport {
        seconds: secs,
        rgb,
        settings: s,
        spp,
    })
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
        bail!(
            "the reference is {}x{}, the render {}x{}",
            reference.width,
            reference.height,
            width,
            height
        );
    }
    Ok(penumbra_core::metrics::compare(rgb, &reference.rgb, None))
}

/// `penumbra import-peers`: peers JSON to a TOML scene (mesh paths rewritten for the new folder).
pub fn import_peers(input: &Path, out: &Path) -> Result<()> {
    let text = std::fs::read_to_string(input)
        .with_context(|| format!("cannot read {}", input.display()))?;
    let peers = penumbra_core::scene::peers::parse(&text, input)?;
    let out_dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let desc = peers.to_desc_rebased(input, out_dir)?;
    let toml = toml::to_string(&desc).context("serialising the scene")?;
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let header = format!(
        "# Imported from {} (peers-scene/1) by `penumbra import-peers`.\n",
        input.display()
    );
    std::fs::write(out, header + &toml)
        .with_context(|| format!("cannot write {}", out.display()))?;
    // Check that the written file loads.
    load_scene(out)?;
    println!("wrote {}", out.display());
    Ok(())
}

/// Metadata written into exported images.
pub fn metadata(scene: &Scene, s: &RenderSettings, spp: u32) -> Vec<(String, String)> {
    vec![
        (
            "Software".into(),
            format!("Penumbra {}", env!("CARGO_PKG_VERSION")),
        ),
        ("penumbra.scene".into(), scene.name()),
        ("penumbra.spp".into(), spp.to_string()),
        ("penumbra.seed".into(), s.seed.to_string()),
        ("penumbra.sampler".into(), s.sampler.name().into()),
        ("penumbra.integrator".into(), s.integrator.name().into()),
    ]
}
