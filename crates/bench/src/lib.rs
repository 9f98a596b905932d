//! Penumbra's benchmark, `penumbra bench`: the speed/accuracy trade, measured (issues 4 and 7).
//!
//! * `penumbra bench SCENE --out DIR` (or `--all` for every `assets/*.toml`): a converged
//!   reference (cached by the scene's content), a ladder of spp per sampler, the error of each
//!   rung against the reference, `convergence.csv` + `convergence.png` (log-log error against
//!   time) and the fitted slopes; the cost of each sampler's generator and the error each
//!   reaches in the same time (`samplers.csv`); the cost of each effect on and off (`effects.csv`).
//! * `penumbra bench --peers KIT --out DIR`: the peers scenes against the kit's
//!   references, time to 1 % / 5 % relative RMSE, in the kit's JSON row format (`bench/peers.sh`
//!   puts Mitsuba's rows beside them): a uniform spp ladder, and with `--peers-noise X` adaptive
//!   renders as `render --noise X` makes them.
//! * `penumbra bench --interactive SCENE`: spp/s of the progressive renderer and the latency of
//!   the first coarse preview after a restart.
#![forbid(unsafe_code)]

mod plot;

use anyhow::{Context, Result, bail};
use penumbra_core::adaptive::{AdaptiveTarget, DEFAULT_MIN_SPP, Stop, render_adaptive};
use penumbra_core::image_io::{read_exr, write_exr};
use penumbra_core::metrics::{ErrorMetrics, compare, log_log_slope, time_to_error};
use penumbra_core::pilot;
use penumbra_core::sampling::PixelSampler;
use penumbra_core::scene::{LightDesc, ObjectDesc};
use penumbra_core::settings::MAX_SIDE;
use penumbra_core::{
    Film, MeshCache, RenderSettings, Renderer, SamplerKind, Scene, SceneDesc, Stats, Target, default_threads,
    render_range,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Options of `penumbra bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Scene files (TOML or peers JSON). Not needed with `--all` or `--peers`.
    pub scenes: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Bench every `*.toml` in `--assets` (default `assets/`).
    #[arg(long)]
    pub all: bool,
    /// Folder of scenes for `--all`.
    #[arg(long, default_value = "assets")]
    pub assets: PathBuf,
    /// Image width (default: the scene's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (default: the scene's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Ladder of samples per pixel.
    #[arg(long, value_delimiter = ',', default_value = "1,4,16,64,256")]
    pub ladder: Vec<u32>,
    /// Samplers to compare.
    #[arg(long, value_delimiter = ',', default_value = "independent,stratified,sobol,mt")]
    pub samplers: Vec<String>,
    /// Samples per pixel of the reference (independent sampler, so its own variance estimate
    /// is unbiased and can be subtracted).
    #[arg(long, default_value_t = 4096)]
    pub ref_spp: u32,
    /// Use this linear EXR as the reference instead of rendering one.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Per-pixel variance of `--reference`'s mean (EXR), subtracted from the MSE.
    #[arg(long)]
    pub ref_var: Option<PathBuf>,
    /// Reference cache folder (default `$PENUMBRA_CACHE`, else `~/.cache/penumbra`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Skip the effect-cost table.
    #[arg(long)]
    pub no_effects: bool,
    /// Samples per pixel of each effect-cost render.
    #[arg(long, default_value_t = 16)]
    pub effect_spp: u32,
    /// Bench the peers kit at this folder (`scenes/`, `refs/`) instead.
    #[arg(long)]
    pub peers: Option<PathBuf>,
    /// Peers scenes to run (names without `.json`; default: every `scenes/*.json` of the kit
    /// that has a `refs/<name>_ref.exr`).
    #[arg(long, value_delimiter = ',')]
    pub peers_scenes: Vec<String>,
    /// Sampler for `--peers` and `--interactive`.
    #[arg(long, default_value = "sobol")]
    pub sampler: String,
    /// Spp ladder for `--peers`.
    #[arg(long, value_delimiter = ',', default_value = "16,64,256")]
    pub peers_spp: Vec<u32>,
    /// With `--peers`: also render each scene adaptively (`render --noise X`, stopping after 20
    /// times the time of the top of `--peers-spp`, at least 10 s) to each of these targets; rows
    /// with config `penumbra:SAMPLER:adaptive:X` and their mean spp.
    #[arg(long, value_delimiter = ',')]
    pub peers_noise: Vec<f64>,
    /// `--peers-noise` for the path-traced scenes (their noise is ten times higher at equal
    /// time; default: the `--peers-noise` targets).
    #[arg(long, value_delimiter = ',')]
    pub peers_noise_path: Vec<f64>,
    /// Measure the progressive renderer instead (spp/s, time to the first preview).
    #[arg(long)]
    pub interactive: bool,
    /// Seconds of progressive rendering measured by `--interactive`.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// With `--interactive`: refine to this many spp instead, and measure only that (a fixed
    /// amount of work, for instruction counts: `valgrind --tool=callgrind`).
    #[arg(long)]
    pub interactive_spp: Option<u32>,
}

/// 1-minute load average (Linux), for the record next to every timing.
#[must_use]
pub fn load1() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|x| x.parse().ok()))
        .unwrap_or(f64::NAN)
}

/// CPU model and core count, for the record.
#[must_use]
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cpu}, {} cores", default_threads())
}

/// Writes one result file atomically (the bench's files are outputs like any other: a killed
/// bench leaves the previous file or the new one, never half of one).
fn write_file(path: &Path, text: impl AsRef<[u8]>) -> Result<()> {
    Ok(penumbra_core::image_io::write_atomic(path, text.as_ref())?)
}

/// Largest spp of the reference and of a ladder rung: beyond it a bench runs for days.
pub const MAX_BENCH_SPP: u32 = 1 << 24;

/// Checks the numeric options before any work: each error names its option.
fn validate(a: &BenchArgs) -> Result<()> {
    penumbra_cli::threads_option(a.threads)?;
    let spp_ok = |v: u32| (1..=MAX_BENCH_SPP).contains(&v);
    if !spp_ok(a.ref_spp) {
        bail!("--ref-spp must be in 1..={MAX_BENCH_SPP}, got {}", a.ref_spp);
    }
    if !spp_ok(a.effect_spp) {
        bail!("--effect-spp must be in 1..={MAX_BENCH_SPP}, got {}", a.effect_spp);
    }
    for (option, list) in [("--ladder", &a.ladder), ("--peers-spp", &a.peers_spp)] {
        if let Some(v) = list.iter().find(|&&v| !spp_ok(v)) {
            bail!("{option}: every spp must be in 1..={MAX_BENCH_SPP}, got {v}");
        }
    }
    for (option, list) in [("--peers-noise", &a.peers_noise), ("--peers-noise-path", &a.peers_noise_path)] {
        if let Some(x) = list.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            bail!("{option}: every target must be a positive number, e.g. 0.004, got {x}");
        }
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 3600.0) {
        bail!("--seconds must be a number of seconds in (0, 3600], got {}", a.seconds);
    }
    if a.out.exists() && !a.out.is_dir() {
        bail!("--out {}: is not a folder", a.out.display());
    }
    Ok(())
}

/// `penumbra bench`.
pub fn bench(a: &BenchArgs) -> Result<()> {
    validate(a)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    if let Some(kit) = &a.peers {
        return peers(a, kit);
    }
    let mut scenes = a.scenes.clone();
    if a.all {
        let mut found: Vec<PathBuf> = std::fs::read_dir(&a.assets)
            .with_context(|| format!("cannot list {}", a.assets.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        found.sort();
        scenes.extend(found);
    }
    if scenes.is_empty() {
        bail!("no scene: give SCENE files, --all, or --peers KIT");
    }
    if a.interactive {
        for s in &scenes {
            interactive(a, s)?;
        }
        return Ok(());
    }
    let samplers = a.samplers.iter().map(|n| penumbra_cli::parse_sampler(n)).collect::<Result<Vec<_>>>()?;
    let mut ladder = a.ladder.clone();
    ladder.sort_unstable();
    ladder.dedup();
    if ladder.is_empty() {
        bail!("--ladder needs at least one spp > 0");
    }
    let mut summary = String::new();
    let _ = writeln!(summary, "machine: {}\n", machine());
    summary += &sampler_costs(&a.out)?;
    let several = scenes.len() > 1;
    for path in &scenes {
        let dir = if several { a.out.join(stem(path)) } else { a.out.clone() };
        std::fs::create_dir_all(&dir)?;
        summary += &bench_scene(a, path, &dir, &samplers, &ladder)?;
    }
    write_file(&a.out.join("summary.md"), &summary)?;
    println!("wrote {}", a.out.join("summary.md").display());
    Ok(())
}

fn stem(p: &Path) -> String {
    p.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned())
}

fn settings(a: &BenchArgs, scene: &Scene) -> RenderSettings {
    let mut s = RenderSettings::from_scene(scene);
    if let Some(w) = a.width {
        s.width = w.clamp(1, MAX_SIDE);
    }
    if let Some(h) = a.height {
        s.height = h.clamp(1, MAX_SIDE);
    }
    s
}

/// 64-bit FNV-1a.
fn fnv1a(h: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x0100_0000_01b3);
    }
}

/// Key of a reference: the scene's content (its description and every mesh file's bytes), every
/// render setting it is rendered with, and the reference spp. Editing anything that changes
/// the image changes the key.
fn reference_key(scene: &Scene, s: &RenderSettings, spp: u32) -> Result<String> {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    fnv1a(&mut h, toml::to_string(&scene.desc).context("serialising the scene")?.as_bytes());
    let base = scene.path.parent().unwrap_or(Path::new("."));
    for o in &scene.desc.objects {
        if let ObjectDesc::Mesh { file, .. } = o {
            fnv1a(&mut h, &std::fs::read(base.join(file)).with_context(|| format!("reading mesh {file}"))?);
        }
    }
    let tag = format!("{s:?} spp{spp} v2");
    fnv1a(&mut h, tag.as_bytes());
    Ok(format!("{h:016x}"))
}

fn cache_dir(a: &BenchArgs) -> PathBuf {
    a.cache.clone().unwrap_or_else(|| {
        std::env::var_os("PENUMBRA_CACHE").map(PathBuf::from).unwrap_or_else(|| {
            std::env::var_os("HOME")
                .map_or_else(|| PathBuf::from(".penumbra-cache"), |h| PathBuf::from(h).join(".cache/penumbra"))
        })
    })
}

fn variance_rgb(film: &Film) -> Vec<f32> {
    (0..film.len()).flat_map(|i| film.variance_of_mean(i).to_array()).collect()
}

/// The reference image and its per-pixel variance: given, cached, or rendered now.
fn reference(
    a: &BenchArgs,
    scene: &Scene,
    s: &RenderSettings,
    threads: usize,
) -> Result<(Vec<f32>, Option<Vec<f32>>, String)> {
    if let Some(r) = &a.reference {
        let img = read_exr(r)?;
        if (img.width, img.height) != (s.width, s.height) {
            bail!("--reference is {}x{}, the bench renders {}x{}", img.width, img.height, s.width, s.height);
        }
        let var = a.ref_var.as_ref().map(|v| read_exr(v).map(|i| i.rgb)).transpose()?;
        return Ok((img.rgb, var, format!("given: {}", r.display())));
    }
    // Independent sampler and another seed than the ladder: its noise is independent of every
    // rung, and its sample variance estimates its own squared error without bias.
    let rs = RenderSettings { sampler: SamplerKind::Independent, seed: s.seed ^ 0x5e_ed0f_4ef5, ..*s };
    let key = reference_key(scene, &rs, a.ref_spp)?;
    let dir = cache_dir(a);
    let (ref_path, var_path) = (dir.join(format!("ref-{key}.exr")), dir.join(format!("ref-{key}-var.exr")));
    if let (Ok(r), Ok(v)) = (read_exr(&ref_path), read_exr(&var_path))
        && (r.width, r.height) == (s.width, s.height)
    {
        return Ok((r.rgb, Some(v.rgb), format!("cached: {}", ref_path.display())));
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create cache {}", dir.display()))?;
    let t0 = Instant::now();
    println!("rendering reference {}x{} at {} spp (cached as {})", s.width, s.height, a.ref_spp, ref_path.display());
    let (film, _) = render_range(scene, &rs, 0..a.ref_spp, threads, None);
    let rgb = film.to_rgb();
    let var = variance_rgb(&film);
    let meta = vec![("penumbra.reference_spp".to_string(), a.ref_spp.to_string())];
    write_exr(&ref_path, s.width, s.height, &rgb, &meta)?;
    write_exr(&var_path, s.width, s.height, &var, &meta)?;
    Ok((
        rgb,
        Some(var),
        format!("rendered in {:.1} s, {} spp: {}", t0.elapsed().as_secs_f64(), a.ref_spp, ref_path.display()),
    ))
}

/// One rung of the ladder.
#[derive(Clone, Debug)]
struct Rung {
    sampler: SamplerKind,
    spp: u32,
    seconds: f64,
    stats: Stats,
    m: ErrorMetrics,
    load: f64,
}

impl Rung {
    /// The error plotted and fitted: noise-corrected relative RMSE, or the raw one when the
    /// correction leaves nothing (error at the reference's own level).
    fn error(&self) -> f64 {
        if self.m.rel_rmse_c > 0.0 { self.m.rel_rmse_c } else { self.m.rel_rmse }
    }
}

fn bench_scene(a: &BenchArgs, path: &Path, dir: &Path, samplers: &[SamplerKind], ladder: &[u32]) -> Result<String> {
    let scene = Scene::load_with(path, &MeshCache::default())?;
    let s = settings(a, &scene);
    let threads = penumbra_cli::threads_option(a.threads)?;
    let (ref_rgb, ref_var, ref_note) = reference(a, &scene, &s, threads)?;
    println!("{}: reference {ref_note}", scene.name());
    // Warm-up (page faults, thread start) outside the timings.
    let _ = render_range(
        &scene,
        &RenderSettings { width: s.width.min(64), height: s.height.min(64), ..s },
        0..1,
        threads,
        None,
    );
    let mut rungs = Vec::new();
    for &sampler in samplers {
        let rs = RenderSettings { sampler, ..s };
        let mut film = Film::new(s.width, s.height);
        let mut stats = Stats::default();
        let mut seconds = 0.0;
        let mut done = 0;
        for &spp in ladder {
            // Rungs extend one another: samples [done, spp) are added to the film of [0, done),
            // which is exactly the film of [0, spp); time accumulates.
            let load = load1();
            let t0 = Instant::now();
            let (f, st) = render_range(&scene, &rs, done..spp, threads, None);
            film.merge(&f);
            seconds += t0.elapsed().as_secs_f64();
            stats += st;
            done = spp;
            let m = compare(&film.to_rgb(), &ref_rgb, ref_var.as_deref());
            let r = Rung { sampler, spp, seconds, stats, m, load };
            println!(
                "  {:<11} {:>6} spp {:>8.3} s  rel_rmse {:.5}  rel_rmse_c {:.5}  {:.2} M samples/s  {:.2} M rays/s  load {:.1}",
                sampler.name(),
                spp,
                seconds,
                m.rel_rmse,
                m.rel_rmse_c,
                stats.samples as f64 / seconds / 1e6,
                stats.rays() as f64 / seconds / 1e6,
                load
            );
            rungs.push(r);
        }
    }
    write_convergence_csv(&dir.join("convergence.csv"), &scene.name(), &rungs)?;
    let slopes: Vec<(SamplerKind, Option<f64>, Option<f64>)> = samplers
        .iter()
        .map(|&k| {
            let pts: Vec<&Rung> = rungs.iter().filter(|r| r.sampler == k).collect();
            let by_time = log_log_slope(&pts.iter().map(|r| (r.seconds, r.error())).collect::<Vec<_>>());
            let by_spp = log_log_slope(&pts.iter().map(|r| (f64::from(r.spp), r.error())).collect::<Vec<_>>());
            (k, by_time, by_spp)
        })
        .collect();
    crate::plot::convergence_png(&dir.join("convergence.png"), &scene.name(), &rungs_for_plot(&rungs, samplers), &s)?;
    let mut md = String::new();
    let _ = writeln!(md, "## {} ({}x{}, {} integrator)\n", scene.name(), s.width, s.height, s.integrator.name());
    let _ = writeln!(md, "Reference: {ref_note}. Error = noise-corrected relative RMSE.\n");
    let _ = writeln!(
        md,
        "| sampler | spp | seconds | M samples/s | M rays/s | rays/sample | rel_rmse | rel_rmse_c | relmse | t@1% [s] | t@5% [s] | load |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &rungs {
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {:.2} | {:.2} | {:.2} | {:.5} | {:.5} | {:.3e} | {} | {} | {:.1} |",
            r.sampler.name(),
            r.spp,
            r.seconds,
            r.stats.samples as f64 / r.seconds / 1e6,
            r.stats.rays() as f64 / r.seconds / 1e6,
            r.stats.rays() as f64 / r.stats.samples.max(1) as f64,
            r.m.rel_rmse,
            r.m.rel_rmse_c,
            r.m.relmse,
            fmt_t(time_to_error(r.seconds, r.m.mse_c, r.m.mean_ref, 0.01)),
            fmt_t(time_to_error(r.seconds, r.m.mse_c, r.m.mean_ref, 0.05)),
            r.load
        );
    }
    let _ = writeln!(md, "\nFitted log-log slopes (error against time; against spp):\n");
    let _ = writeln!(md, "| sampler | slope vs time | slope vs spp | error at equal time T | T [s] |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    // Equal-time comparison at the time the independent sampler took for the top rung.
    let t_eq =
        rungs.iter().filter(|r| r.sampler == SamplerKind::Independent).map(|r| r.seconds).fold(f64::NAN, f64::max);
    let t_eq = if t_eq.is_finite() { t_eq } else { rungs.iter().map(|r| r.seconds).fold(0.0, f64::max) };
    let mut sampler_csv = String::from("scene,sampler,slope_vs_time,slope_vs_spp,equal_time_s,error_at_equal_time\n");
    for (k, bt, bs) in &slopes {
        let pts: Vec<(f64, f64)> = rungs.iter().filter(|r| r.sampler == *k).map(|r| (r.seconds, r.error())).collect();
        let e = error_at_time(&pts, t_eq);
        println!(
            "  slope {:<11} vs time {:>7}  vs spp {:>7}  error at {:.3} s: {:.5}",
            k.name(),
            fmt_opt(*bt),
            fmt_opt(*bs),
            t_eq,
            e
        );
        let _ = writeln!(md, "| {} | {} | {} | {:.5} | {:.3} |", k.name(), fmt_opt(*bt), fmt_opt(*bs), e, t_eq);
        let _ = writeln!(sampler_csv, "\"{}\",{},{},{},{t_eq},{e}", scene.name(), k.name(), fmt_opt(*bt), fmt_opt(*bs));
    }
    write_file(&dir.join("slopes.csv"), sampler_csv)?;
    // Relative to the combined summary in --out (the scene's own summary fixes it below).
    let rel = dir.strip_prefix(&a.out).ok().filter(|p| !p.as_os_str().is_empty());
    let img = rel.map_or_else(|| "convergence.png".to_string(), |r| format!("{}/convergence.png", r.display()));
    let _ = writeln!(md, "\n![convergence]({img})\n");
    if !a.no_effects {
        md += &effects(&scene, &s, threads, a.effect_spp, &dir.join("effects.csv"))?;
    }
    write_file(&dir.join("summary.md"), md.replace(&format!("({img})"), "(convergence.png)"))?;
    println!("wrote {}/convergence.csv, convergence.png, slopes.csv, summary.md", dir.display());
    Ok(md)
}

/// Error at time `t` by log-log interpolation of the ladder; beyond its ends, extrapolated
/// with the 1/√time law.
fn error_at_time(pts: &[(f64, f64)], t: f64) -> f64 {
    let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    let (Some(first), Some(last)) = (pts.first(), pts.last()) else {
        return f64::NAN;
    };
    if t <= first.0 {
        return first.1 * (first.0 / t).sqrt();
    }
    if t >= last.0 {
        return last.1 * (last.0 / t).sqrt();
    }
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if t >= a.0 && t <= b.0 {
            let f = (t / a.0).ln() / (b.0 / a.0).ln();
            return (a.1.ln() + f * (b.1 / a.1).ln()).exp();
        }
    }
    last.1
}

fn rungs_for_plot(rungs: &[Rung], samplers: &[SamplerKind]) -> Vec<(String, Vec<(f64, f64)>)> {
    samplers
        .iter()
        .map(|&k| {
            (k.name().to_string(), rungs.iter().filter(|r| r.sampler == k).map(|r| (r.seconds, r.error())).collect())
        })
        .collect()
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or_else(|| "n/a".into(), |v| format!("{v:.3}"))
}

fn fmt_t(t: f64) -> String {
    if !t.is_finite() {
        "n/a".into()
    } else if t >= 100.0 {
        format!("{t:.0}")
    } else if t >= 1.0 {
        format!("{t:.2}")
    } else {
        format!("{t:.4}")
    }
}

fn write_convergence_csv(path: &Path, scene: &str, rungs: &[Rung]) -> Result<()> {
    let mut csv = String::from(
        "scene,sampler,spp,seconds,samples_per_s,rays_per_s,rays_per_sample,rmse,rel_rmse,relmse,rmse_c,rel_rmse_c,t_to_1pct,t_to_5pct,load1\n",
    );
    for r in rungs {
        let _ = writeln!(
            csv,
            "\"{scene}\",{},{},{:.6},{:.1},{:.1},{:.4},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{:.2}",
            r.sampler.name(),
            r.spp,
            r.seconds,
            r.stats.samples as f64 / r.seconds,
            r.stats.rays() as f64 / r.seconds,
            r.stats.rays() as f64 / r.stats.samples.max(1) as f64,
            r.m.rmse,
            r.m.rel_rmse,
            r.m.relmse,
            r.m.rmse_c,
            r.m.rel_rmse_c,
            time_to_error(r.seconds, r.m.mse_c, r.m.mean_ref, 0.01),
            time_to_error(r.seconds, r.m.mse_c, r.m.mean_ref, 0.05),
            r.load
        );
    }
    write_file(path, csv)
}

/// Cost of each generator: nanoseconds per pixel sample started plus 8 two-dimensional draws
/// (a typical camera sample here draws 2-10 dimensions), on one thread.
fn sampler_costs(out: &Path) -> Result<String> {
    let mut md = String::from("## Sampler cost (one thread, `start` + 8 `get_2d` per sample)\n\n");
    md += "Best of 5 runs. A draw is one `get_2d` (two numbers).\n\n| sampler | ns per sample (start + 8 draws) | ns per draw | ns per start |\n|---|---|---|---|\n";
    let mut csv = String::from("sampler,ns_per_sample_start_plus_8_draws,ns_per_draw,ns_per_start\n");
    let n = 200_000u32;
    for kind in SamplerKind::ALL {
        let mut s = PixelSampler::new(kind, 1);
        let mut acc = 0f32;
        // Best of 5 runs: the machine is shared, and the fastest run is the least disturbed.
        let (mut per_sample, mut per_64) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..5 {
            let t0 = Instant::now();
            for i in 0..n {
                s.start(i % 4096, i / 4096);
                for _ in 0..8 {
                    let v = s.get_2d();
                    acc += v.x + v.y;
                }
            }
            per_sample = per_sample.min(t0.elapsed().as_secs_f64() * 1e9 / f64::from(n));
            // Draws without restarting: 64 draws per start.
            let t1 = Instant::now();
            let m = n / 8;
            for i in 0..m {
                s.start(i % 4096, i / 4096);
                for _ in 0..64 {
                    let v = s.get_2d();
                    acc += v.x + v.y;
                }
            }
            per_64 = per_64.min(t1.elapsed().as_secs_f64() * 1e9 / f64::from(m));
        }
        // per_sample = start + 8 d, per_64 = start + 64 d.
        let per_draw = ((per_64 - per_sample) / 56.0).max(0.0);
        let per_start = (per_sample - 8.0 * per_draw).max(0.0);
        std::hint::black_box(acc);
        println!(
            "sampler cost {:<11}: {per_sample:8.1} ns/sample (start + 8 draws), {per_draw:6.2} ns/draw, {per_start:8.1} ns/start",
            kind.name()
        );
        let _ = writeln!(md, "| {} | {per_sample:.1} | {per_draw:.2} | {per_start:.1} |", kind.name());
        let _ = writeln!(csv, "{},{per_sample:.2},{per_draw:.3},{per_start:.2}", kind.name());
    }
    write_file(&out.join("sampler_cost.csv"), csv)?;
    md.push('\n');
    Ok(md)
}

/// The scene with every effect off: pinhole, point lights of the same power, sharp mirrors and
/// refraction, nothing moving.
fn effects_off(d: &SceneDesc) -> SceneDesc {
    let mut d = d.clone();
    d.camera.aperture_radius = Some(0.0);
    d.camera.f_number = None;
    d.camera.shutter_close = d.camera.shutter_open;
    for m in d.materials.values_mut() {
        m.gloss_n = None;
        m.translucency_n = None;
    }
    for o in &mut d.objects {
        match o {
            ObjectDesc::Sphere { velocity, .. }
            | ObjectDesc::Plane { velocity, .. }
            | ObjectDesc::Quad { velocity, .. }
            | ObjectDesc::Mesh { velocity, .. } => *velocity = None,
        }
    }
    for l in &mut d.lights {
        let LightDesc::Sphere { radius, radiance, color, power, .. } = l else { continue };
        if *radius > 0.0 {
            // Same power: Φ = L·π·4πr² per channel.
            let phi = match (*radiance, *power) {
                (Some(r), _) => r.map(|c| {
                    c * color.map_or(1.0, |k| k[0].max(k[1]).max(k[2]))
                        * 4.0
                        * std::f32::consts::PI.powi(2)
                        * *radius
                        * *radius
                }),
                (None, Some(p)) => color.unwrap_or([1.0; 3]).map(|c| c * p),
                (None, None) => [0.0; 3],
            };
            let peak = phi[0].max(phi[1]).max(phi[2]);
            *radius = 0.0;
            *radiance = None;
            *power = Some(peak);
            *color = Some(if peak > 0.0 { phi.map(|c| c / peak) } else { [1.0; 3] });
        }
    }
    d
}

/// The effect-cost table: rays per sample and time per sample with each effect on and off.
fn effects(scene: &Scene, s: &RenderSettings, threads: usize, spp: u32, csv_path: &Path) -> Result<String> {
    let d = &scene.desc;
    let off = effects_off(d);
    let mut variants: Vec<(&str, SceneDesc)> = vec![("all off (pinhole, point lights, sharp, static)", off.clone())];
    {
        let mut v = off.clone();
        v.camera.aperture_radius = Some(match d.camera.aperture_radius {
            Some(r) if r > 0.0 => r,
            _ => 0.1,
        });
        v.camera.f_number = None;
        variants.push(("+ thin lens", v));
    }
    {
        let mut v = off.clone();
        v.lights = d.lights.clone();
        for l in &mut v.lights {
            let LightDesc::Sphere { radius, .. } = l else { continue };
            if *radius == 0.0 {
                *radius = 0.5; // the scene's lights are points: give them a size (same power)
            }
        }
        variants.push(("+ sphere lights", v));
    }
    {
        let mut v = off.clone();
        let mut any = false;
        for (name, m) in &mut v.materials {
            let orig = &d.materials[name];
            if orig.gloss_n.is_some() || orig.translucency_n.is_some() {
                m.gloss_n = orig.gloss_n;
                m.translucency_n = orig.translucency_n;
                any = true;
            }
        }
        if !any {
            for m in v.materials.values_mut() {
                if m.k_reflected.is_some() {
                    m.gloss_n = Some(50.0);
                    any = true;
                }
            }
        }
        if any {
            variants.push(("+ gloss/translucency", v));
        }
    }
    {
        let mut v = off.clone();
        v.camera.shutter_open = 0.0;
        v.camera.shutter_close = 1.0;
        let mut moved = false;
        for (o, orig) in v.objects.iter_mut().zip(&d.objects) {
            if let (ObjectDesc::Sphere { velocity, .. }, ObjectDesc::Sphere { velocity: ov, .. }) = (&mut *o, orig)
                && ov.is_some()
            {
                *velocity = *ov;
                moved = true;
            }
        }
        if !moved
            && let Some(ObjectDesc::Sphere { velocity, .. }) =
                v.objects.iter_mut().find(|o| matches!(o, ObjectDesc::Sphere { .. }))
        {
            *velocity = Some([0.5, 0.0, 0.0]);
            moved = true;
        }
        if moved {
            variants.push(("+ motion blur", v));
        }
    }
    variants.push(("as written (every effect the scene uses)", d.clone()));
    let mut md = format!("### Effect costs ({} spp per row, {}x{})\n\n", spp, s.width, s.height);
    md += "| variant | rays/sample | µs/sample | lens samples/sample | time samples/sample | cone samples/sample | lobe samples/sample | triangle tests/sample | load |\n|---|---|---|---|---|---|---|---|---|\n";
    let mut csv = String::from(
        "scene,variant,rays_per_sample,us_per_sample,lens_per_sample,time_per_sample,cone_per_sample,lobe_per_sample,triangle_tests_per_sample,load1\n",
    );
    for (name, desc) in variants {
        let sc = Scene::build(desc, &scene.path, &MeshCache::default())?;
        let load = load1();
        // Best of 3 (shared machine); the counters are the same every time.
        let mut secs = f64::INFINITY;
        let mut st = Stats::default();
        for _ in 0..3 {
            let t0 = Instant::now();
            st = render_range(&sc, s, 0..spp, threads, None).1;
            secs = secs.min(t0.elapsed().as_secs_f64());
        }
        let n = st.samples.max(1) as f64;
        // Wall time × threads / samples = CPU time per sample.
        let us = secs * threads as f64 * 1e6 / n;
        let per = |x: u64| x as f64 / n;
        println!("  effect {:<44} {:6.3} rays/sample {:7.3} µs/sample (CPU)", name, st.rays() as f64 / n, us);
        let _ = writeln!(
            md,
            "| {name} | {:.3} | {us:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} | {load:.1} |",
            st.rays() as f64 / n,
            per(st.lens_samples),
            per(st.time_samples),
            per(st.cone_samples),
            per(st.lobe_samples),
            per(st.triangle_tests)
        );
        let _ = writeln!(
            csv,
            "\"{}\",\"{name}\",{:.4},{us:.4},{:.4},{:.4},{:.4},{:.4},{:.2},{load:.2}",
            scene.name(),
            st.rays() as f64 / n,
            per(st.lens_samples),
            per(st.time_samples),
            per(st.cone_samples),
            per(st.lobe_samples),
            per(st.triangle_tests)
        );
    }
    md += "\nµs/sample is CPU time (best-of-3 wall time × threads / samples).\n\n";
    write_file(csv_path, csv)?;
    Ok(md)
}

/// The kit's scenes that have a reference, sorted by name.
fn kit_scenes(kit: &Path) -> Result<Vec<String>> {
    let dir = kit.join("scenes");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            e.path()
                .file_stem()
                .filter(|_| e.path().extension().is_some_and(|x| x == "json"))
                .map(|s| s.to_string_lossy().into_owned())
        })
        .filter(|n| kit.join("refs").join(format!("{n}_ref.exr")).is_file())
        .collect();
    names.sort();
    Ok(names)
}

/// `--peers KIT`: the kit's scenes against its references; rows in the kit's ladder JSON format.
fn peers(a: &BenchArgs, kit: &Path) -> Result<()> {
    let sampler = penumbra_cli::parse_sampler(&a.sampler)?;
    let threads = penumbra_cli::threads_option(a.threads)?;
    let mut rows = Vec::new();
    let mut md = format!(
        "machine: {}\n\n| scene | config | spp | render_s | M samples/s | M rays/s | rel_rmse | rel_rmse_c | block bias max | t@1% [s] | t@5% [s] | load |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        machine()
    );
    let names = if a.peers_scenes.is_empty() { kit_scenes(kit)? } else { a.peers_scenes.clone() };
    if names.is_empty() {
        bail!("{}: no scenes/*.json with a refs/<name>_ref.exr", kit.display());
    }
    let top_spp = a.peers_spp.iter().copied().max();
    for name in &names {
        let path = kit.join("scenes").join(format!("{name}.json"));
        let scene = Scene::load_with(&path, &MeshCache::default())?;
        let s = RenderSettings { sampler, ..RenderSettings::from_scene(&scene) };
        // As `penumbra render`: an automatic light-sample count of a uniform render is measured
        // by a pilot, timed with the render.
        let automatic = scene.desc.render.light_samples.is_none();
        let r = read_exr(&kit.join("refs").join(format!("{name}_ref.exr")))?;
        let var = read_exr(&kit.join("refs").join(format!("{name}_ref_var.exr")))?;
        // One row: a render, its error against the reference, its time to 1 % and 5 %; the
        // image is kept when `keep` (the top of the ladder, and every adaptive render).
        let mut row = |config: String, keep: bool, run: &dyn Fn() -> (Film, Stats)| -> Result<f64> {
            let load_before = load1();
            let t0 = Instant::now();
            let (film, st) = run();
            let secs = t0.elapsed().as_secs_f64();
            let load_after = load1();
            let spp = film.count.iter().map(|&c| f64::from(c)).sum::<f64>() / film.count.len().max(1) as f64;
            let rgb = film.to_rgb();
            let m = compare(&rgb, &r.rgb, Some(&var.rgb));
            let b = penumbra_core::metrics::block_bias(&rgb, &r.rgb, s.width, s.height, 16);
            let (t1, t5) =
                (time_to_error(secs, m.mse_c, m.mean_ref, 0.01), time_to_error(secs, m.mse_c, m.mean_ref, 0.05));
            let (msps, mrps) = (st.samples as f64 / secs / 1e6, st.rays() as f64 / secs / 1e6);
            println!(
                "{name:<13} {config:<26} {spp:>7.1} spp {secs:7.3} s  {msps:.2} M samples/s {mrps:.2} M rays/s  rel_rmse {:.5} rel_rmse_c {:.5}  blocks max {:.4}  t@1% {} s  t@5% {} s  load {load_before:.1}/{load_after:.1}",
                m.rel_rmse,
                m.rel_rmse_c,
                b.rel_diff_max_abs,
                fmt_t(t1),
                fmt_t(t5)
            );
            let _ = writeln!(
                md,
                "| {name} | {config} | {spp:.1} | {secs:.3} | {msps:.2} | {mrps:.2} | {:.5} | {:.5} | {:.4} | {} | {} | {load_before:.1}/{load_after:.1} |",
                m.rel_rmse,
                m.rel_rmse_c,
                b.rel_diff_max_abs,
                fmt_t(t1),
                fmt_t(t5)
            );
            if keep {
                let file = config.trim_start_matches("penumbra:").replace(':', "_");
                write_exr(&a.out.join(format!("{name}_penumbra_{file}_{spp:.0}.exr")), s.width, s.height, &rgb, &[])?;
            }
            rows.push(serde_json::json!({
                "scene": name, "config": config, "spp": spp,
                "render_s": secs, "samples_per_s": st.samples as f64 / secs, "rays_per_s": st.rays() as f64 / secs,
                "load1_before": load_before, "load1_after": load_after,
                "rmse": m.rmse, "rel_rmse": m.rel_rmse, "relmse": m.relmse, "mean_test": m.mean_test, "mean_ref": m.mean_ref,
                "mse_corr": m.mse_c, "rmse_c": m.rmse_c, "rel_rmse_c": m.rel_rmse_c,
                "block_rel_diff_max_abs": b.rel_diff_max_abs, "block_rel_diff_rms": b.rel_diff_rms,
                "t_to_1pct": t1, "t_to_5pct": t5, "threads": threads,
            }));
            Ok(secs)
        };
        // Warm-up render with another seed, excluded (as the kit does for Mitsuba).
        let _ = render_range(&scene, &RenderSettings { seed: s.seed + 1_000_003, ..s }, 0..4, threads, None);
        let uniform = format!("penumbra:{}", sampler.name());
        let mut top_secs = 0.0;
        for &spp in &a.peers_spp {
            let secs = row(uniform.clone(), Some(spp) == top_spp, &|| {
                let (s, _) = pilot::resolve(&scene, s, automatic, threads);
                render_range(&scene, &s, 0..spp, threads, None)
            })?;
            if Some(spp) == top_spp {
                top_secs = secs;
            }
        }
        let path_traced = s.integrator == penumbra_core::IntegratorKind::Path;
        let noises = if path_traced && !a.peers_noise_path.is_empty() { &a.peers_noise_path } else { &a.peers_noise };
        for &noise in noises {
            if penumbra_core::integrator::pass::PassPlan::new(&scene, &s).fixes_counts() {
                println!("{name}: no adaptive rows: the {} integrator renders uniform passes", s.integrator.name());
                break;
            }
            // As `render --noise X --time-limit T`, T 20 times the ladder's top rung (at least
            // 10 s): a scene whose fireflies keep the estimate above the target still ends, after
            // whole rounds.
            let limit = Duration::from_secs_f64((20.0 * top_secs).max(10.0));
            let deadline = Some(Instant::now() + limit);
            let target = AdaptiveTarget { rel_error: noise, min_spp: DEFAULT_MIN_SPP, max_spp: 1 << 20, deadline };
            row(format!("{uniform}:adaptive:{noise}"), true, &|| {
                let out = render_adaptive(&scene, &s, &target, threads);
                if out.stop != Stop::Target {
                    println!("{name}: the adaptive render to {noise} stopped early ({:?})", out.stop);
                }
                (out.state.film, out.stats)
            })?;
        }
    }
    let json = serde_json::json!({ "machine": machine(), "rows": rows });
    write_file(&a.out.join("penumbra_peers.json"), serde_json::to_string_pretty(&json)?)?;
    write_file(&a.out.join("penumbra_peers.md"), md)?;
    println!("wrote {}/penumbra_peers.json and penumbra_peers.md", a.out.display());
    Ok(())
}

/// `--interactive`: the progressive renderer at the scene's (or the given) size.
fn interactive(a: &BenchArgs, path: &Path) -> Result<()> {
    let scene = Arc::new(Scene::load_with(path, &MeshCache::default())?);
    let mut s = settings(a, &scene);
    s.sampler = penumbra_cli::parse_sampler(&a.sampler)?;
    let threads = penumbra_cli::threads_option(a.threads)?;
    let load = load1();
    if let Some(spp) = a.interactive_spp {
        let r = Renderer::start(scene.clone(), s, threads, Target { spp: Some(spp.max(1)), rel_error: None }, false);
        let f =
            r.wait_for_spp(spp.max(1), Duration::from_secs(3600)).context("the target spp not reached in an hour")?;
        let text = format!(
            "{}: {}x{}, {} sampler, {threads} threads, load {load:.1}: {} spp in {:.3} s of rendering, {:.2} full-resolution spp/s\n",
            scene.name(),
            s.width,
            s.height,
            s.sampler.name(),
            f.spp,
            f.elapsed.as_secs_f64(),
            f64::from(f.spp) / f.elapsed.as_secs_f64(),
        );
        print!("{text}");
        return write_file(&a.out.join(format!("interactive_{}.txt", stem(path))), text);
    }
    let r = Renderer::new(scene.clone(), s, threads);
    // Steady refinement: samples between the first full pass and the last frame after
    // `seconds`, over the render time between them (frames carry their epoch's time, so the
    // rate is not rounded to whole passes of the waiting time).
    let first = r.wait_for_spp(1, Duration::from_secs(60)).context("no first pass within 60 s")?;
    let spp0 = first.spp;
    std::thread::sleep(Duration::from_secs_f64(a.seconds));
    let f = r.current().context("no frame")?;
    let dt = (f.elapsed - first.elapsed).as_secs_f64();
    let spp_per_s = if dt > 0.0 { f64::from(f.spp - spp0) / dt } else { f64::NAN };
    // Restart latency: bump the scene (a slider change), time until a frame of the new epoch.
    let mut preview = Vec::new();
    let mut first_full = Vec::new();
    let mut builds = Vec::new();
    for i in 0..10 {
        let mut desc = scene.desc.clone();
        desc.camera.vfov_deg *= 1.0 + 0.001 * (i as f32 + 1.0);
        let t = Instant::now();
        let sc = Arc::new(Scene::build(desc, &scene.path, &MeshCache::default())?);
        builds.push(t.elapsed().as_secs_f64() * 1e3);
        let epoch = r.restart(sc, s);
        let mut got_preview = None;
        loop {
            if let Some(fr) = r.latest().filter(|f| f.epoch == epoch) {
                if got_preview.is_none() {
                    got_preview = Some(t.elapsed());
                }
                if !fr.preview {
                    first_full.push(t.elapsed().as_secs_f64() * 1e3);
                    break;
                }
            }
            if t.elapsed() > Duration::from_secs(30) {
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        preview.push(got_preview.unwrap_or_default().as_secs_f64() * 1e3);
        std::thread::sleep(Duration::from_millis(200));
    }
    drop(r);
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let max_p = preview.iter().copied().fold(0.0, f64::max);
    let text = format!(
        "{}: {}x{}, {} sampler, {threads} threads, load {load:.1}: {spp_per_s:.2} full-resolution spp/s over {dt:.1} s ({} -> {} spp); after a restart (scene rebuilt, incl. BVH): first coarse preview median {:.1} ms (max {max_p:.1} ms; of which the scene build median {:.2} ms), first full-resolution 1-spp pass median {:.1} ms\n",
        scene.name(),
        s.width,
        s.height,
        s.sampler.name(),
        spp0,
        f.spp,
        median(&mut preview),
        median(&mut builds),
        median(&mut first_full),
    );
    print!("{text}");
    let out = a.out.join(format!("interactive_{}.txt", stem(path)));
    write_file(&out, text)?;
    Ok(())
}
