//! `penumbra`: the interactive viewer (no arguments, or `penumbra view`) and the headless
//! commands (`render`, `merge`, `verify`, `bench`, `import-peers`), dispatched to the
//! `penumbra-viewer`, `penumbra-cli` and `penumbra-bench` libraries. Without the cargo feature
//! `viewer` (on by default) the binary is headless and `penumbra view` is an error.

use anyhow::Result;
use clap::{Parser, Subcommand};
use penumbra_cli::{MergeArgs, RenderArgs, VerifyArgs};
use std::path::PathBuf;
use std::process::ExitCode;

/// Penumbra: an interactive distributed ray tracer.
#[derive(Parser, Debug)]
#[command(name = "penumbra", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene headless to PNG (tonemapped sRGB) and/or EXR (linear radiance), or a
    /// range of sample indices to a partial (`--samples A..B --partial part.exr`).
    Render(RenderArgs),
    /// Add partial renders of disjoint sample ranges (or an adaptive state and the tiles of its
    /// next round) into an image (or a bigger partial).
    Merge(MergeArgs),
    /// Check partial files (readable, checksum, header) and print their headers.
    Verify(VerifyArgs),
    /// Convergence benchmark: error against a reference per sampler and spp, sampler and
    /// effect costs (`--peers KIT`: the peers scenes; `--interactive`: the progressive renderer).
    Bench(penumbra_bench::BenchArgs),
    /// Convert a peers-scene/1 JSON file to a Penumbra TOML scene.
    ImportPeers {
        /// The JSON scene.
        input: PathBuf,
        /// The TOML file to write.
        #[arg(long, short)]
        out: PathBuf,
    },
    /// Open the interactive viewer (the default when no command is given).
    View(ViewArgs),
}

/// Options of `penumbra view`.
#[derive(clap::Args, Debug, Clone, Default)]
// A headless build parses them (same command line) but only reports that it has no viewer.
#[cfg_attr(not(feature = "viewer"), allow(dead_code))]
struct ViewArgs {
    /// Scene file (TOML); default: the built-in scene1. Reloaded when it changes on disk.
    scene: Option<PathBuf>,
    /// Render worker threads (default: all cores, or `PENUMBRA_THREADS`).
    #[arg(long)]
    threads: Option<usize>,
    /// Render resolution as a fraction of the scene's `[render]` size (0.05 to 4).
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
}

/// Runs the command line; errors print as one clear message and exit with status 1.
fn main() -> ExitCode {
    // `penumbra verify … | head -1` should end quietly, as other Unix tools do, rather than
    // panic in `println!` once the reader has gone: take the default SIGPIPE action back.
    sigpipe::reset();
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Render(args)) => penumbra_cli::render(&args).map(|_| ()),
        Some(Command::Merge(args)) => penumbra_cli::merge(&args),
        Some(Command::Verify(args)) => penumbra_cli::verify(&args),
        Some(Command::Bench(args)) => penumbra_bench::bench(&args),
        Some(Command::ImportPeers { input, out }) => penumbra_cli::import_peers(&input, &out),
        Some(Command::View(args)) => view(&args),
        None => view(&ViewArgs { scale: 1.0, ..ViewArgs::default() }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(feature = "viewer")]
fn env_number<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok())
}

/// `penumbra view` (and `penumbra` alone).
///
/// Environment: `PENUMBRA_THREADS` (worker threads), `PENUMBRA_STATS=1` (log the UI frame rate
/// and restart latency to stderr), `PENUMBRA_AUTO_EDIT_MS=N` (nudge the aperture every N ms, a
/// scripted slider change for measurements), `PENUMBRA_CONTINUOUS=1` (repaint every frame, to
/// measure the highest UI frame rate), `PENUMBRA_SHOW=error|ab-split` (put the window into the
/// error view, or an A/B split after a light move, for screenshots).
#[cfg(feature = "viewer")]
fn view(a: &ViewArgs) -> Result<()> {
    use penumbra_viewer::app;
    if !(a.scale.is_finite() && (0.05..=4.0).contains(&a.scale)) {
        anyhow::bail!("--scale must be in 0.05..=4, got {}", a.scale);
    }
    let threads = penumbra_cli::threads_option(a.threads.or_else(|| env_number("PENUMBRA_THREADS")))?;
    let show = match std::env::var("PENUMBRA_SHOW") {
        Ok(v) if !v.is_empty() => Some(app::Show::from_name(&v).map_err(|e| anyhow::anyhow!(e))?),
        _ => None,
    };
    let opts = app::Options {
        show,
        threads,
        resolution_scale: a.scale,
        log_stats: std::env::var("PENUMBRA_STATS").is_ok_and(|v| !v.is_empty() && v != "0"),
        continuous: std::env::var("PENUMBRA_CONTINUOUS").is_ok_and(|v| !v.is_empty() && v != "0"),
        auto_edit: env_number::<u64>("PENUMBRA_AUTO_EDIT_MS")
            .filter(|&ms| ms > 0)
            .map(std::time::Duration::from_millis),
        nice_workers: std::env::var("PENUMBRA_NICE").map_or(true, |v| v != "0"),
        native_dialogs: true,
    };
    app::run(a.scene.clone().map(app::Source::File), opts)
}

/// `penumbra view` in a build without the viewer.
#[cfg(not(feature = "viewer"))]
fn view(_: &ViewArgs) -> Result<()> {
    anyhow::bail!(
        "this penumbra was built without the viewer (cargo feature `viewer`): `penumbra view` is not available; \
         rebuild with default features, e.g. `cargo build --release`"
    )
}
