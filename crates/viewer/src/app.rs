//! The viewer application: runtime handles (renderer, scene, texture, watched file) and the
//! per-frame loop: poll, upload the newest frame, draw the panels, apply their commands.

use crate::compare::{Mode, Slot, Snapshot};
use crate::convergence::History;
use crate::dialog::{Dialogs, Purpose};
use crate::edit::{self, Selection};
use crate::equal_time::{EqualTime, Progress};
use crate::inspect::Summary;
use crate::look::{Look, compose};
use crate::orbit;
use crate::rebuild::{self, Rebuilder, is_heavy};
use crate::scenes::{self, BUILTIN};
use crate::state::{Command, MAX_SCALE, MAX_SIDE, MIN_SCALE, UiState};
use crate::ui;
use crate::undo::{Revision, UndoStack};
use egui::{ColorImage, TextureHandle, TextureOptions};
use glam::Vec3A;
use penumbra_core::image_io::{RgbImage, read_exr, write_atomic};
use penumbra_core::render::Block;
use penumbra_core::scene::{BookmarkDesc, CameraDesc, RenderDesc};
use penumbra_core::{Display, Frame, MeshCache, RenderSettings, Renderer, Scene, SceneDesc, Stats, Target};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::{Arc, OnceLock, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

/// How often a watched scene file's modification time is checked.
const WATCH_PERIOD: Duration = Duration::from_millis(500);

/// Start-up options (from the command line and environment).
#[derive(Clone, Debug)]
pub struct Options {
    /// Worker threads.
    pub threads: usize,
    /// Render resolution as a fraction of the scene's size.
    pub resolution_scale: f32,
    /// Log UI frame rate and restart latency to stderr (`PENUMBRA_STATS=1`).
    pub log_stats: bool,
    /// Nudge the aperture every this often (`PENUMBRA_AUTO_EDIT_MS`): a scripted "slider
    /// change" for measuring restart latency under Xvfb.
    pub auto_edit: Option<Duration>,
    /// Repaint every frame even with nothing new (`PENUMBRA_CONTINUOUS=1`), to measure the
    /// UI's highest frame rate while rendering.
    pub continuous: bool,
    /// Put the window into a look-dev state by itself (`PENUMBRA_SHOW`), for screenshots.
    pub show: Option<Show>,
    /// Run render workers at nice 5 (`PENUMBRA_NICE=0` turns it off), see [`run`].
    pub nice_workers: bool,
    /// Offer native open/save dialogs where the desktop has them (see [`crate::dialog`]).
    pub native_dialogs: bool,
}

/// A scripted look-dev state for the smoke test's screenshots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Show {
    /// The error view, from 8 spp on (`PENUMBRA_SHOW=error`).
    Error,
    /// At 16 spp keep A, move the light, and show A and B split (`PENUMBRA_SHOW=ab-split`).
    AbSplit,
    /// From the first full pass, an equal-time comparison of the scene's settings (A) against
    /// adaptive rounds (B), 8 s each (`PENUMBRA_SHOW=equal-time`).
    EqualTime,
}

impl Show {
    /// From the environment variable's value.
    ///
    /// # Errors
    /// Names the accepted values.
    pub fn from_name(s: &str) -> Result<Self, String> {
        match s {
            "error" => Ok(Self::Error),
            "ab-split" => Ok(Self::AbSplit),
            "equal-time" => Ok(Self::EqualTime),
            _ => Err(format!("PENUMBRA_SHOW must be `error`, `ab-split` or `equal-time`, got `{s}`")),
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            threads: penumbra_core::default_threads(),
            resolution_scale: 1.0,
            log_stats: false,
            auto_edit: None,
            continuous: false,
            show: None,
            nice_workers: false,
            native_dialogs: false,
        }
    }
}

/// Where the current scene came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// An embedded assets scene (index into [`BUILTIN`]).
    Builtin(usize),
    /// A file on disk (watched for changes).
    File(PathBuf),
}

impl Source {
    /// Short name for export file names.
    #[must_use]
    pub fn stem(&self) -> String {
        let p = match self {
            Self::Builtin(i) => Path::new(BUILTIN[*i].file),
            Self::File(p) => p.as_path(),
        };
        p.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned())
    }
}

/// Modification-time polling of the open scene file.
struct Watch {
    path: PathBuf,
    mtime: Option<SystemTime>,
    last_poll: Instant,
}

impl Watch {
    fn new(path: PathBuf) -> Self {
        let mtime = mtime(&path);
        Self { path, mtime, last_poll: Instant::now() }
    }

    /// Whether the file changed since the last call (checks at most every [`WATCH_PERIOD`]).
    fn changed(&mut self) -> bool {
        if self.last_poll.elapsed() < WATCH_PERIOD {
            return false;
        }
        self.last_poll = Instant::now();
        let m = mtime(&self.path);
        if m.is_some() && m != self.mtime {
            self.mtime = m;
            return true;
        }
        false
    }
}

fn mtime(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// Frames up to this many pixels are tonemapped on the UI thread (about 5 ms for 640x360);
/// bigger ones on a helper thread, so a 2560x1440 pass (close to a second of tonemapping on a
/// busy 2-core machine) never stalls the UI.
const SYNC_TONEMAP_PIXELS: usize = 400_000;

type Tonemapped = (Arc<Frame>, Look, ColorImage);

/// A helper thread that tonemaps big frames, one at a time, and asks for a repaint when done.
struct Tonemapper {
    jobs: Option<mpsc::Sender<(Arc<Frame>, Look)>>,
    done: mpsc::Receiver<Tonemapped>,
    /// A job is in flight (at most one: the UI sends the newest frame when the last one is back).
    busy: bool,
    repaint: Arc<OnceLock<egui::Context>>,
    thread: Option<JoinHandle<()>>,
}

impl Tonemapper {
    fn new() -> Self {
        let (jobs, rx) = mpsc::channel::<(Arc<Frame>, Look)>();
        let (tx, done) = mpsc::channel::<Tonemapped>();
        let repaint = Arc::new(OnceLock::<egui::Context>::new());
        let ctx = repaint.clone();
        let thread = std::thread::Builder::new()
            .name("penumbra-tonemap".into())
            .spawn(move || {
                for (frame, look) in rx {
                    let image = compose(&frame, &look);
                    if tx.send((frame, look, image)).is_err() {
                        return;
                    }
                    if let Some(c) = ctx.get() {
                        c.request_repaint();
                    }
                }
            })
            .ok();
        Self { jobs: Some(jobs), done, busy: false, repaint, thread }
    }

    /// Queues a frame; false if the helper is gone.
    fn send(&self, frame: Arc<Frame>, look: Look) -> bool {
        self.jobs.as_ref().is_some_and(|j| j.send((frame, look)).is_ok())
    }
}

impl Drop for Tonemapper {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// An equal-time comparison and its two images on screen.
struct EqualTimeRun {
    run: EqualTime,
    /// As of this UI frame.
    progress: Progress,
    textures: [Option<TextureHandle>; 2],
    /// The frame and look each texture shows.
    shown: [Option<(Arc<Frame>, Look)>; 2],
    /// Big frames are tonemapped off the UI thread, as the live render's are.
    tonemappers: [Tonemapper; 2],
    /// Resume the live render when the comparison ends (it was running when it started).
    resume: bool,
}

/// Frame-rate and latency counters (logged with `PENUMBRA_STATS=1`).
#[derive(Debug, Default)]
pub struct Metrics {
    /// UI frames drawn in the current logging window.
    pub frames: u64,
    /// Time spent in [`ViewerApp::ui`] in the current window (sum and maximum).
    pub ui_time: Duration,
    /// Longest [`ViewerApp::ui`] call in the current window.
    pub ui_time_max: Duration,
    /// Frames uploaded to the texture in the current logging window.
    pub uploads: u64,
    window_start: Option<Instant>,
    /// When the last restart was requested.
    restart_at: Option<Instant>,
    /// Restart → first image of the new epoch on screen (preview or pass), last restart.
    pub last_first_image: Option<Duration>,
    /// Restart → first full-resolution pass on screen, last restart.
    pub last_first_pass: Option<Duration>,
    /// When the last scene edit was asked for (its build included in edit → first image).
    edit_at: Option<Instant>,
    /// Edit → first image of its scene on screen, build included, last edit.
    pub last_edit_to_image: Option<Duration>,
    /// Scenes built (or loaded) on the UI thread: only scenes without model files should be.
    pub ui_thread_builds: u64,
    first_pass_pending: bool,
}

/// The viewer: UI state plus runtime handles.
pub struct ViewerApp {
    /// What the user chose.
    pub state: UiState,
    renderer: Renderer,
    scene: Arc<Scene>,
    /// The `[render]` table the user edits (integrator, light samples, photons): changing it
    /// restarts the renderer without rebuilding the scene; saved with the scene.
    render: RenderDesc,
    settings: RenderSettings,
    cache: MeshCache,
    source: Source,
    watch: Option<Watch>,
    home_camera: CameraDesc,
    texture: Option<TextureHandle>,
    /// Frame on screen, only ever of the current epoch (cleared on restart).
    shown: Option<Arc<Frame>>,
    /// Its histogram, mean and sample range.
    summary: Option<Summary>,
    shown_look: Look,
    notify_set: bool,
    tonemapper: Tonemapper,
    export_tx: mpsc::Sender<Result<String, String>>,
    export_rx: mpsc::Receiver<Result<String, String>>,
    exports_running: usize,
    /// `Renderer::finished` as of the newest frame: asked once per new frame, not every UI
    /// frame, because it takes the accumulation lock that workers hold while merging a pass.
    renderer_done: bool,
    opts: Options,
    /// Error against time of the current epoch.
    history: History,
    /// Undo and redo of edits.
    undo: UndoStack,
    /// The renderer's target this epoch.
    epoch_target: Target,
    /// Whether this epoch refines by adaptive rounds (a noise target, per-pixel counts apply).
    adaptive: bool,
    /// Control of the command being applied, for grouping its edit in [`Self::undo`].
    edit_control: Option<String>,
    /// Camera bookmarks (saved with the scene).
    bookmarks: Vec<BookmarkDesc>,
    /// Builds of heavy scenes off the UI thread.
    rebuilder: Rebuilder,
    /// Generation of the newest build request.
    generation: u64,
    /// The newest build requested and not installed yet.
    pending: Option<Pending>,
    /// Reference image for the true error: (file name, image).
    reference: Option<(String, RgbImage)>,
    /// Reference images being read off the UI thread: (request number, file name, image).
    reference_tx: mpsc::Sender<(u64, String, Result<RgbImage, String>)>,
    reference_rx: mpsc::Receiver<(u64, String, Result<RgbImage, String>)>,
    /// The number of the latest reference request: an older read that ends later is dropped.
    reference_request: u64,
    /// Counters.
    pub metrics: Metrics,
    last_auto_edit: Instant,
    /// Steps of [`Options::show`] done.
    show_step: u8,
    /// The equal-time comparison, while it runs and until it is closed.
    equal_time: Option<EqualTimeRun>,
    /// Native file dialogs.
    dialogs: Dialogs,
}

/// A build running off the UI thread, and what to do with its scene.
struct Pending {
    generation: u64,
    started: Instant,
    then: Then,
}

enum Then {
    /// Install an edit: `desc` is what was asked for (the base of further edits meanwhile),
    /// `before` the state the first of a chain of superseding edits replaced.
    Edit { desc: Box<SceneDesc>, before: Box<Revision>, control: Option<String> },
    /// Install an undone or redone revision (its `[render]` table and bookmarks are set
    /// already). If the build fails, the entry goes back on its stack, when the stacks are
    /// still as the undo or redo left them (`depth`), and `[render]` back to `render`.
    Restore { desc: Box<SceneDesc>, entry: Box<Revision>, undo: bool, depth: (usize, usize), render: Box<RenderDesc> },
    /// Install the new version of the watched file.
    Reload(PathBuf),
    /// Finish opening a file.
    Open(Source),
}

/// Read-only view of the runtime for the panels.
pub struct View<'a> {
    /// The scene being rendered.
    pub scene: &'a Scene,
    /// The `[render]` table as the user set it.
    pub render: &'a RenderDesc,
    /// Render settings.
    pub settings: &'a RenderSettings,
    /// Frame on screen (current epoch), if any yet.
    pub frame: Option<&'a Frame>,
    /// Its summary for the Inspect section.
    pub summary: Option<&'a Summary>,
    /// Its texture (may still show the previous epoch's image right after a restart).
    pub texture: Option<&'a TextureHandle>,
    /// Current epoch.
    pub epoch: u64,
    /// Whether the target was reached.
    pub finished: bool,
    /// Where the scene came from.
    pub source: &'a Source,
    /// Error against time of the current epoch.
    pub history: &'a History,
    /// Camera bookmarks.
    pub bookmarks: &'a [BookmarkDesc],
    /// The render region, if any.
    pub region: Option<Block>,
    /// Seconds the scene build in progress has taken so far.
    pub rebuilding: Option<f64>,
    /// Whether this epoch refines by per-pixel adaptive rounds.
    pub adaptive: bool,
    /// Entries undo and redo would restore.
    pub undo_depth: (usize, usize),
    /// File name and size of the loaded reference image.
    pub reference: Option<(&'a str, (u32, u32))>,
    /// The equal-time comparison, if one is open.
    pub equal_time: Option<EqualTimeView<'a>>,
    /// Why native file dialogs cannot open, `None` if they can.
    pub dialogs_unavailable: Option<&'a str>,
    /// The file dialog open now.
    pub dialog_running: Option<Purpose>,
}

/// Read-only view of an equal-time comparison.
pub struct EqualTimeView<'a> {
    /// Times, frames and error curves so far.
    pub progress: &'a Progress,
    /// Each side's settings and description.
    pub sides: &'a [crate::equal_time::SideInfo; 2],
    /// Each side's image.
    pub textures: [Option<&'a TextureHandle>; 2],
}

fn set_texture(ctx: &egui::Context, t: &mut Option<TextureHandle>, side: usize, image: ColorImage) {
    match t {
        Some(t) => t.set(image, TextureOptions::LINEAR),
        None => *t = Some(ctx.load_texture(format!("penumbra-equal-time-{side}"), image, TextureOptions::LINEAR)),
    }
}

fn load(source: &Source, cache: &MeshCache) -> Result<Scene, String> {
    match source {
        Source::Builtin(i) => {
            let b = BUILTIN[*i];
            Scene::from_toml(b.toml, Path::new(b.file), cache).map_err(|e| e.to_string())
        }
        Source::File(p) => {
            let scene = Scene::load_with(p, cache).map_err(|e| e.to_string())?;
            for n in &scene.notes {
                eprintln!("note: {n}");
            }
            Ok(scene)
        }
    }
}

/// Whether opening `path` builds a heavy scene (a model file, or a scene file that places one):
/// then it loads off the UI thread. An unreadable file is not heavy: its error shows at once.
fn opens_heavy(path: &Path) -> bool {
    if penumbra_core::scene::is_model(path) {
        return true;
    }
    let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    is_toml
        && penumbra_core::fsio::read_text_bounded(path, penumbra_core::fsio::MAX_SCENE_BYTES, "scene")
            .ok()
            .and_then(|t| toml::from_str::<SceneDesc>(&t).ok())
            .is_some_and(|d| is_heavy(&d))
}

/// Render settings of `render` for `scene` at `scale` of its resolution, each side in
/// 1..=[`MAX_SIDE`].
#[must_use]
pub fn scaled_settings(scene: &Scene, render: &RenderDesc, scale: f32) -> RenderSettings {
    let mut s = RenderSettings::resolve(render, scene);
    let scale = if scale.is_finite() { scale.clamp(MIN_SCALE, MAX_SCALE) } else { 1.0 };
    let side = |n: u32| ((n as f32 * scale).round() as u32).clamp(1, MAX_SIDE);
    s.width = side(s.width);
    s.height = side(s.height);
    s
}

impl ViewerApp {
    /// Opens `source` (the default scene when `None`) and starts rendering it.
    ///
    /// A scene file that exists but does not load opens the default scene with the error on
    /// screen, and is watched: fixing the file loads it. A missing file is an error.
    pub fn new(source: Option<Source>, opts: Options) -> Result<Self, String> {
        let source = source.unwrap_or(Source::Builtin(scenes::DEFAULT));
        let cache = MeshCache::default();
        let mut state = UiState { resolution_scale: opts.resolution_scale, ..UiState::default() };
        let scene = match load(&source, &cache) {
            Ok(s) => s,
            Err(e) if matches!(&source, Source::File(p) if p.is_file()) => {
                state.scene_error = Some(format!("{e}\n(showing the default scene until the file is fixed)"));
                load(&Source::Builtin(scenes::DEFAULT), &cache)?
            }
            Err(e) => return Err(e),
        };
        let scene_bookmarks = scene.desc.bookmarks.clone();
        let scene = Arc::new(scene);
        let (export_tx, export_rx) = mpsc::channel();
        let (reference_tx, reference_rx) = mpsc::channel();
        state.selection = Selection::default_for(&scene.desc);
        if let Source::File(p) = &source {
            state.open_path = p.display().to_string();
        }
        let render = scene.desc.render.clone();
        let settings = scaled_settings(&scene, &render, state.resolution_scale);
        let epoch_target = state.target();
        let renderer = Renderer::start(scene.clone(), settings, opts.threads.max(1), epoch_target, state.paused);
        let watch = match &source {
            Source::File(p) => Some(Watch::new(p.clone())),
            Source::Builtin(_) => None,
        };
        let metrics = Metrics { restart_at: Some(Instant::now()), first_pass_pending: true, ..Metrics::default() };
        Ok(Self {
            home_camera: scene.desc.camera.clone(),
            state,
            renderer,
            scene,
            render,
            settings,
            cache,
            source,
            watch,
            texture: None,
            shown: None,
            summary: None,
            shown_look: Look::default(),
            notify_set: false,
            tonemapper: Tonemapper::new(),
            export_tx,
            export_rx,
            exports_running: 0,
            renderer_done: false,
            history: History::default(),
            undo: UndoStack::default(),
            epoch_target,
            // The default target has no noise goal: uniform passes.
            adaptive: false,
            edit_control: None,
            bookmarks: scene_bookmarks,
            rebuilder: Rebuilder::default(),
            generation: 0,
            pending: None,
            reference: None,
            reference_tx,
            reference_rx,
            reference_request: 0,
            metrics,
            last_auto_edit: Instant::now(),
            show_step: 0,
            equal_time: None,
            dialogs: Dialogs::new(opts.native_dialogs),
            opts,
        })
    }

    /// The scene being rendered.
    #[must_use]
    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    /// Render settings of the current epoch.
    #[must_use]
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The `[render]` table as the user set it.
    #[must_use]
    pub fn render_desc(&self) -> &RenderDesc {
        &self.render
    }

    /// Camera bookmarks.
    #[must_use]
    pub fn bookmarks(&self) -> &[BookmarkDesc] {
        &self.bookmarks
    }

    /// The progressive renderer (tests wait on it: `wait_idle`, `wait_for_spp`, `film`).
    #[must_use]
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Error against time of the current epoch.
    #[must_use]
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The renderer's current epoch.
    #[must_use]
    pub fn epoch(&self) -> u64 {
        self.renderer.epoch()
    }

    /// The frame on screen (always of the current epoch), if one arrived since the last restart.
    #[must_use]
    pub fn shown(&self) -> Option<&Arc<Frame>> {
        self.shown.as_ref()
    }

    /// Display settings of the image on screen (lags [`UiState::display`] while a big frame is
    /// being tonemapped off the UI thread).
    #[must_use]
    pub fn shown_display(&self) -> Display {
        self.shown_look.display
    }

    /// The look of the image on screen (lags [`UiState::look`] like [`Self::shown_display`]).
    #[must_use]
    pub fn shown_look(&self) -> Look {
        self.shown_look.clone()
    }

    /// Samples per pixel on screen (0 right after a restart, and for the coarse preview).
    #[must_use]
    pub fn shown_spp(&self) -> u32 {
        self.shown.as_ref().map_or(0, |f| f.spp)
    }

    /// Whether refinement reached its target.
    #[must_use]
    pub fn finished(&self) -> bool {
        // The renderer marks an epoch done only when a pass claimed under the new target lands;
        // lowering the target below the passes already handed out never sets it, so the frame
        // on screen is checked against the target as well.
        let t = self.state.target();
        self.renderer_done
            || self.shown.as_ref().is_some_and(|f| {
                !f.preview
                    && (t.spp.is_some_and(|n| f.spp >= n)
                        || t.rel_error.is_some_and(|e| f.spp >= 4 && f.rel_error <= e))
            })
    }

    /// Where the scene came from.
    #[must_use]
    pub fn source(&self) -> &Source {
        &self.source
    }

    /// One UI frame. eframe calls it through [`eframe::App::ui`]; the headless tests call it directly.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let t0 = Instant::now();
        let ctx = ui.ctx().clone();
        if !self.notify_set {
            let c = ctx.clone();
            self.renderer.set_notify(move || c.request_repaint());
            let _ = self.tonemapper.repaint.set(ctx.clone());
            let _ = self.rebuilder.repaint.set(ctx.clone());
            self.notify_set = true;
        }
        let mut commands = Vec::new();
        self.poll_watch();
        self.poll_rebuild();
        self.poll_exports();
        self.poll_references();
        self.poll_dialogs();
        self.poll_auto_edit(&mut commands);
        self.poll_show(&mut commands);
        // Keys that are letters or the space bar belong to a text field when one has focus.
        let typing = ctx.memory(|m| m.focused().is_some());
        ctx.input_mut(|i| {
            for f in std::mem::take(&mut i.raw.dropped_files) {
                let p = f.path().to_path_buf();
                if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml")) || penumbra_core::scene::is_model(&p) {
                    commands.push(Command::Open(p));
                } else {
                    self.state.error(format!("not a scene file (.toml) or model (.obj, .gltf, .glb): {}", p.display()));
                }
            }
            if i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::S)) {
                commands.push(Command::Export);
            }
            // Ctrl+Shift+Z first: the plain shortcut would match it too.
            let shift = egui::Modifiers::COMMAND | egui::Modifiers::SHIFT;
            if !typing && i.consume_shortcut(&egui::KeyboardShortcut::new(shift, egui::Key::Z)) {
                commands.push(Command::Redo);
            }
            if !typing && i.consume_shortcut(&egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Z)) {
                commands.push(Command::Undo);
            }
            // One drag of a slider or of the camera is one undo entry.
            if !i.pointer.any_down() {
                self.undo.end_group();
            }
            if let Mode::Flip(slot) = self.state.compare
                && !typing
                && i.consume_key(egui::Modifiers::NONE, egui::Key::Space)
            {
                self.state.compare = Mode::Flip(if slot == Slot::A { Slot::B } else { Slot::A });
            }
        });
        self.upload(&ctx);
        self.poll_equal_time(&ctx);
        let view = View {
            scene: &self.scene,
            render: &self.render,
            settings: &self.settings,
            frame: self.shown.as_deref(),
            summary: self.summary.as_ref(),
            texture: self.texture.as_ref(),
            epoch: self.renderer.epoch(),
            finished: self.finished(),
            source: &self.source,
            history: &self.history,
            bookmarks: &self.bookmarks,
            region: self.renderer.region(),
            rebuilding: self.pending.as_ref().map(|p| p.started.elapsed().as_secs_f64()),
            adaptive: self.adaptive,
            undo_depth: self.undo.depth(),
            reference: self.reference.as_ref().map(|(name, img)| (name.as_str(), (img.width, img.height))),
            equal_time: self.equal_time.as_ref().map(|e| EqualTimeView {
                progress: &e.progress,
                sides: &e.run.sides,
                textures: [e.textures[0].as_ref(), e.textures[1].as_ref()],
            }),
            dialogs_unavailable: self.dialogs.unavailable.as_deref(),
            dialog_running: self.dialogs.running(),
        };
        commands.extend(ui::draw(ui, &mut self.state, &view));
        for c in commands {
            self.apply(c);
        }
        // Display-only changes made this frame are picked up right away.
        if self.state.look() != self.shown_look {
            self.upload(&ctx);
        }
        if self.watch.is_some() || self.opts.auto_edit.is_some() {
            ctx.request_repaint_after(WATCH_PERIOD);
        }
        if self.opts.continuous {
            ctx.request_repaint();
        }
        self.count_frame(t0.elapsed());
    }

    /// Puts the newest frame of the current epoch on screen if it is new or the display changed.
    /// Never waits on the renderer (`current()` only clones an `Arc` under a short lock) nor on
    /// tonemapping a big frame, which goes to the helper thread.
    fn upload(&mut self, ctx: &egui::Context) {
        while let Ok((frame, look, image)) = self.tonemapper.done.try_recv() {
            self.tonemapper.busy = false;
            if frame.epoch == self.renderer.epoch() {
                self.show(ctx, frame, look, image);
            }
        }
        let newest = self.renderer.current();
        let is_new = match (&newest, &self.shown) {
            (Some(n), Some(s)) => !Arc::ptr_eq(n, s),
            (Some(_), None) => true,
            _ => false,
        };
        let Some(frame) = (if is_new { newest } else { self.shown.clone() }) else {
            return;
        };
        let look = self.state.look();
        if !is_new && look == self.shown_look && self.texture.is_some() {
            return;
        }
        if frame.rgb.len() / 3 <= SYNC_TONEMAP_PIXELS {
            let image = compose(&frame, &look);
            self.show(ctx, frame, look, image);
        } else if !self.tonemapper.busy {
            self.tonemapper.busy = self.tonemapper.send(frame, look.clone());
        }
    }

    fn show(&mut self, ctx: &egui::Context, frame: Arc<Frame>, look: Look, image: ColorImage) {
        let options = TextureOptions::LINEAR;
        match &mut self.texture {
            Some(t) => t.set(image, options),
            None => self.texture = Some(ctx.load_texture("penumbra-render", image, options)),
        }
        if !self.shown.as_ref().is_some_and(|s| Arc::ptr_eq(s, &frame)) {
            self.renderer_done = self.renderer.finished();
            self.note_first_images(&frame);
            self.history.record(&frame, self.reference.as_ref().map(|r| &r.1));
            self.summary = Some(Summary::of(&frame));
            self.metrics.uploads += 1;
        }
        self.shown = Some(frame);
        self.shown_look = look;
    }

    fn note_first_images(&mut self, frame: &Frame) {
        let Some(t0) = self.metrics.restart_at else {
            return;
        };
        let now = Instant::now();
        if self.shown.is_none() {
            if let Some(e) = self.metrics.edit_at.take() {
                let dt = now - e;
                self.metrics.last_edit_to_image = Some(dt);
                if self.opts.log_stats {
                    eprintln!("[penumbra] edit -> first image (build included) {:.1} ms", dt.as_secs_f64() * 1e3);
                }
            }
            let dt = now - t0;
            self.metrics.last_first_image = Some(dt);
            if self.opts.log_stats {
                let kind = if frame.preview { "coarse preview" } else { "full pass" };
                eprintln!("[penumbra] restart -> first image ({kind}) {:.1} ms", dt.as_secs_f64() * 1e3);
            }
        }
        if !frame.preview && self.metrics.first_pass_pending {
            self.metrics.first_pass_pending = false;
            let dt = now - t0;
            self.metrics.last_first_pass = Some(dt);
            if self.opts.log_stats {
                eprintln!(
                    "[penumbra] restart -> first full pass ({}x{}) {:.1} ms",
                    frame.width,
                    frame.height,
                    dt.as_secs_f64() * 1e3
                );
            }
        }
    }

    fn count_frame(&mut self, ui_time: Duration) {
        let m = &mut self.metrics;
        m.frames += 1;
        m.ui_time += ui_time;
        m.ui_time_max = m.ui_time_max.max(ui_time);
        let start = *m.window_start.get_or_insert_with(Instant::now);
        let dt = start.elapsed().as_secs_f64();
        if dt >= 2.0 {
            if self.opts.log_stats {
                let spp = self.shown.as_ref().map_or(0, |f| f.spp);
                eprintln!(
                    "[penumbra] ui {:.1} fps ({} frames in {:.1} s; app code {:.2} ms/frame mean, {:.1} ms max), {} images uploaded, epoch {}, {} spp",
                    m.frames as f64 / dt,
                    m.frames,
                    dt,
                    m.ui_time.as_secs_f64() * 1e3 / m.frames as f64,
                    m.ui_time_max.as_secs_f64() * 1e3,
                    m.uploads,
                    self.renderer.epoch(),
                    spp
                );
            }
            m.frames = 0;
            m.uploads = 0;
            m.ui_time = Duration::ZERO;
            m.ui_time_max = Duration::ZERO;
            m.window_start = Some(Instant::now());
        }
    }

    fn poll_watch(&mut self) {
        let Some(w) = &mut self.watch else { return };
        if !w.changed() {
            return;
        }
        let path = w.path.clone();
        if opens_heavy(&path) {
            let (p, cache) = (path.clone(), self.cache.clone());
            self.request(Then::Reload(path), Box::new(move || Scene::load_with(&p, &cache).map_err(|e| e.to_string())));
            return;
        }
        self.pending = None;
        self.metrics.ui_thread_builds += 1;
        let result = Scene::load_with(&path, &self.cache).map_err(|e| e.to_string());
        self.reloaded(&path, result);
    }

    /// Installs the new version of the watched file, or shows why it did not load.
    fn reloaded(&mut self, path: &Path, result: Result<Scene, String>) {
        match result {
            Ok(scene) => {
                self.state.scene_error = None;
                self.state.info(format!("reloaded {}", path.display()));
                self.home_camera = scene.desc.camera.clone();
                // The file is the truth after an edit on disk, its `[render]` table and
                // bookmarks too; edits made before it cannot be undone into it.
                self.render = scene.desc.render.clone();
                self.bookmarks = scene.desc.bookmarks.clone();
                self.undo.clear();
                self.install(scene);
            }
            Err(e) => self.state.scene_error = Some(format!("reload failed, showing the last good scene:\n{e}")),
        }
    }

    fn poll_auto_edit(&mut self, commands: &mut Vec<Command>) {
        let Some(period) = self.opts.auto_edit else {
            return;
        };
        if self.last_auto_edit.elapsed() >= period {
            self.last_auto_edit = Instant::now();
            let a = self.scene.camera.aperture_radius;
            commands.push(Command::Set(edit::Param::Aperture, if a > 0.1 { 0.05 } else { 0.2 }));
        }
    }

    fn poll_show(&mut self, commands: &mut Vec<Command>) {
        let spp = self.shown_spp();
        match (self.opts.show, self.show_step) {
            (Some(Show::Error), 0) if spp >= 8 => {
                self.state.view = crate::inspect::ViewMode::Error;
                self.show_step = 1;
            }
            (Some(Show::AbSplit), 0) if spp >= 16 => {
                commands.push(Command::Snapshot(Slot::A));
                match edit::get(&self.scene, &self.state.selection, edit::Param::LightX) {
                    Some(x) => commands.push(Command::Set(edit::Param::LightX, x + 6.0)),
                    None => commands.push(Command::Set(edit::Param::Aperture, 0.0)),
                }
                self.show_step = 1;
            }
            (Some(Show::EqualTime), 0) if spp >= 1 => {
                self.state.equal_seconds = 8.0;
                commands.push(Command::StartEqualTime);
                self.show_step = 1;
            }
            (Some(Show::AbSplit), 1) if spp >= 16 => {
                self.state.compare = Mode::Split(0.5);
                self.show_step = 2;
            }
            _ => {}
        }
    }

    /// Replaces the scene (same resolution rule) and restarts.
    fn install(&mut self, scene: Scene) {
        self.state.selection.fix(&scene.desc);
        self.scene = Arc::new(scene);
        self.restart();
    }

    fn restart(&mut self) {
        self.settings = scaled_settings(&self.scene, &self.render, self.state.resolution_scale);
        self.epoch_target = self.state.target();
        self.adaptive = self.epoch_target.rel_error.is_some()
            && !penumbra_core::integrator::pass::PassPlan::new(&self.scene, &self.settings).fixes_counts();
        self.renderer.restart_with(self.scene.clone(), self.settings, self.epoch_target);
        self.shown = None;
        self.summary = None;
        self.history.clear();
        self.renderer_done = false;
        self.metrics.restart_at = Some(Instant::now());
        self.metrics.first_pass_pending = true;
    }

    /// Rebuilds the scene from an edited description; on error keeps the current scene. A
    /// heavy scene builds off the UI thread, and the edit applies to what was last asked for.
    fn edit_desc(&mut self, f: impl FnOnce(&mut SceneDesc) -> bool) {
        let (base, before) = match &self.pending {
            Some(Pending { then: Then::Edit { desc, before, .. }, .. }) => ((**desc).clone(), Some(before.clone())),
            // An edit during an undo's build applies on top of the revision being restored.
            _ => (self.target_desc().clone(), None),
        };
        let mut desc = base.clone();
        if !f(&mut desc) || desc == base {
            return;
        }
        self.metrics.edit_at = Some(Instant::now());
        if is_heavy(&desc) {
            let before = before.unwrap_or_else(|| Box::new(self.revision()));
            let (d, path, cache) = (desc.clone(), self.scene.path.clone(), self.cache.clone());
            let then = Then::Edit { desc: Box::new(desc), before, control: self.edit_control.clone() };
            self.request(then, Box::new(move || Scene::build(d, &path, &cache).map_err(|e| e.to_string())));
            return;
        }
        let before = self.revision();
        self.pending = None;
        self.metrics.ui_thread_builds += 1;
        match Scene::build(desc, &self.scene.path, &self.cache) {
            Ok(s) => {
                self.undo.record(before, self.edit_control.clone());
                self.state.scene_error = None;
                self.install(s);
            }
            Err(e) => self.state.error(e.to_string()),
        }
    }

    /// Starts a build off the UI thread, superseding any in progress.
    fn request(&mut self, then: Then, work: rebuild::Work) {
        self.generation += 1;
        if self.rebuilder.send(self.generation, work) {
            self.pending = Some(Pending { generation: self.generation, started: Instant::now(), then });
        } else {
            self.state.error("the scene build thread is gone");
        }
    }

    /// Installs the newest build when it is done; older ones were superseded and are dropped.
    fn poll_rebuild(&mut self) {
        while let Some(b) = self.rebuilder.try_recv() {
            if self.pending.as_ref().is_none_or(|p| p.generation != b.generation) {
                continue;
            }
            let Some(p) = self.pending.take() else { continue };
            if self.opts.log_stats {
                eprintln!("[penumbra] scene build off the UI thread {:.1} ms", b.took.as_secs_f64() * 1e3);
            }
            match (p.then, b.result) {
                (Then::Edit { before, control, .. }, Ok(scene)) => {
                    self.undo.record(*before, control);
                    self.state.scene_error = None;
                    self.install(scene);
                }
                (Then::Restore { .. }, Ok(scene)) => {
                    self.state.scene_error = None;
                    self.install(scene);
                }
                (Then::Restore { entry, undo, depth, render, .. }, Err(e)) => {
                    if self.undo.depth() == depth {
                        self.undo.unpop(*entry, undo);
                    }
                    self.render = *render;
                    self.state.error(format!("cannot restore: {e}"));
                }
                (Then::Reload(path), result) => self.reloaded(&path, result),
                (Then::Open(source), Ok(scene)) => self.opened(source, scene),
                (_, Err(e)) => self.state.error(e),
            }
        }
    }

    /// The description the scene will have once the build in progress is installed: that of an
    /// undo or redo being restored, else the current one (an edit's build is recorded when it
    /// lands, so until then the scene is still the one before it).
    fn target_desc(&self) -> &SceneDesc {
        match &self.pending {
            Some(Pending { then: Then::Restore { desc, .. }, .. }) => desc,
            _ => &self.scene.desc,
        }
    }

    /// Everything an edit can change, as it is now (with an undo or redo building: as it restores).
    fn revision(&self) -> Revision {
        Revision { desc: self.target_desc().clone(), render: self.render.clone(), bookmarks: self.bookmarks.clone() }
    }

    /// Restores a revision (undo or redo) taken off the `undo` or redo stack: rebuilds the
    /// scene if its description differs (off the UI thread for a scene of model files),
    /// restarts if the description or the `[render]` table does.
    fn restore(&mut self, r: Revision, undo: bool) -> Result<(), String> {
        let render_changed = r.render != self.render;
        if r.desc == self.scene.desc {
            // (Also when an undo building supersedes it: back to the scene on screen.)
            self.pending = None;
            self.bookmarks = r.bookmarks;
            if render_changed {
                self.render = r.render;
                self.restart();
            }
            return Ok(());
        }
        if is_heavy(&r.desc) {
            let (d, path, cache) = (r.desc.clone(), self.scene.path.clone(), self.cache.clone());
            let old_render = std::mem::replace(&mut self.render, r.render.clone());
            self.bookmarks = r.bookmarks.clone();
            let then = Then::Restore {
                desc: Box::new(r.desc.clone()),
                entry: Box::new(r),
                undo,
                depth: self.undo.depth(),
                render: Box::new(old_render),
            };
            self.request(then, Box::new(move || Scene::build(d, &path, &cache).map_err(|e| e.to_string())));
            return Ok(());
        }
        self.pending = None;
        self.metrics.ui_thread_builds += 1;
        let scene = Scene::build(r.desc, &self.scene.path, &self.cache).map_err(|e| e.to_string())?;
        self.render = r.render;
        self.bookmarks = r.bookmarks;
        self.install(scene);
        Ok(())
    }

    fn undo_redo(&mut self, undo: bool) {
        let current = self.revision();
        // An edit still building counts as made: undo goes back to the scene before it (still
        // the one installed, so without a build), and redo forward to it again. It cleared the
        // redo stack, so a redo meanwhile has nothing to do and lets it build.
        if matches!(self.pending, Some(Pending { then: Then::Edit { .. }, .. })) {
            if !undo {
                self.state.info("nothing to redo");
                return;
            }
            if let Some(Pending { then: Then::Edit { desc, before, control }, .. }) = self.pending.take() {
                self.undo.record(*before, control);
                self.undo.end_group();
                return self.step_history(Revision { desc: *desc, ..current }, true);
            }
        }
        self.step_history(current, undo);
    }

    fn step_history(&mut self, current: Revision, undo: bool) {
        let r = if undo { self.undo.undo(current) } else { self.undo.redo(current) };
        let Some(r) = r else {
            self.state.info(if undo { "nothing to undo" } else { "nothing to redo" });
            return;
        };
        if let Err(e) = self.restore(r.clone(), undo) {
            self.undo.unpop(r, undo);
            self.state.error(format!("cannot restore: {e}"));
        }
    }

    fn open(&mut self, source: Source) {
        if let Source::File(p) = &source
            && opens_heavy(p)
        {
            let (path, cache) = (p.clone(), self.cache.clone());
            self.state.info(format!("loading {}…", p.display()));
            self.request(Then::Open(source), Box::new(move || load(&Source::File(path), &cache)));
            return;
        }
        self.pending = None;
        self.metrics.ui_thread_builds += 1;
        match load(&source, &self.cache) {
            Ok(scene) => self.opened(source, scene),
            Err(e) => self.state.error(e),
        }
    }

    /// Makes a loaded scene the current one.
    fn opened(&mut self, source: Source, scene: Scene) {
        {
            {
                self.state.scene_error = None;
                self.state.selection = Selection::default_for(&scene.desc);
                self.home_camera = scene.desc.camera.clone();
                self.watch = match &source {
                    Source::File(p) => Some(Watch::new(p.clone())),
                    Source::Builtin(_) => None,
                };
                if let Source::File(p) = &source {
                    self.state.open_path = p.display().to_string();
                }
                let notes = scene.notes.iter().map(|n| format!("\n{n}")).collect::<String>();
                self.state.info(format!("opened {}{notes}", scene.name()));
                self.render = scene.desc.render.clone();
                self.bookmarks = scene.desc.bookmarks.clone();
                self.undo.clear();
                self.source = source;
                self.install(scene);
            }
        }
    }

    /// Depth along the view axis of the surface under image point (u, v) ∈ [0, 1]², v down.
    #[must_use]
    pub fn depth_at(&self, u: f32, v: f32) -> Option<f32> {
        let cam = &self.scene.camera;
        let (w, h) = (self.settings.width, self.settings.height);
        let d = cam.pinhole_dir(u * w as f32, v * h as f32, w, h).try_normalize()?;
        let hit = self.scene.accel.intersect(
            cam.position,
            d,
            1e-4,
            f32::INFINITY,
            cam.shutter_open,
            &mut Stats::default(),
        )?;
        let p: Vec3A = cam.position + d * hit.surface.t;
        let depth = cam.depth_of(p);
        (depth.is_finite() && depth > 0.0).then_some(depth)
    }

    /// Applies one command from the panels.
    pub fn apply(&mut self, c: Command) {
        // Drags of one control (a slider, the orbit) group into one undo entry.
        self.edit_control = match &c {
            Command::Set(p, _) => Some(format!("{p:?}")),
            Command::SetColor(p, _) => Some(format!("{p:?}")),
            Command::Orbit(..) => Some("orbit".into()),
            Command::Pan(..) => Some("pan".into()),
            Command::Zoom(_) => Some("zoom".into()),
            Command::SetPhotons(_) => Some("photons".into()),
            Command::SetLightSamples(_) => Some("light samples".into()),
            Command::SetPhotonRadius(_) => Some("photon radius".into()),
            _ => None,
        };
        match c {
            Command::Set(p, v) => {
                let sel = self.state.selection.clone();
                self.edit_desc(|d| edit::set(d, &sel, p, v));
            }
            Command::SelectMaterial(m) => self.state.selection.material = Some(m),
            Command::SelectLight(i) => self.state.selection.light = i,
            Command::Orbit(yaw, pitch) => self.edit_desc(|d| {
                orbit::orbit(&mut d.camera, yaw, pitch);
                true
            }),
            Command::Pan(dx, dy) => self.edit_desc(|d| {
                orbit::pan(&mut d.camera, dx, dy);
                true
            }),
            Command::Zoom(f) => self.edit_desc(|d| {
                orbit::zoom(&mut d.camera, f);
                true
            }),
            Command::ResetCamera => {
                let home = self.home_camera.clone();
                self.edit_desc(|d| {
                    d.camera = home;
                    true
                });
            }
            Command::FocusAt(u, v) => match self.depth_at(u, v) {
                Some(depth) => {
                    let sel = self.state.selection.clone();
                    self.edit_desc(|d| edit::set(d, &sel, edit::Param::FocusDistance, depth));
                    // (A mesh scene is still building: the new value, as the setter clamps it.)
                    let r = edit::Param::FocusDistance.range();
                    self.state.info(format!("focus distance {:.3}", depth.clamp(*r.start(), *r.end())));
                }
                None => self.state.info("nothing under the cursor to focus on"),
            },
            Command::SetPaused(p) => {
                self.state.paused = p;
                self.renderer.set_paused(p);
            }
            Command::UpdateTarget => {
                // Adaptive rounds are a function of their noise target (and spp cap): a new
                // one starts them over; the uniform passes just stop at a new target.
                let target = self.state.target();
                if self.adaptive || (target.rel_error.is_some() && target != self.epoch_target) {
                    if target != self.epoch_target {
                        self.restart();
                    }
                } else {
                    self.renderer.set_target(target);
                    self.epoch_target = target;
                }
                self.renderer_done = false;
            }
            Command::UpdateResolution => {
                if scaled_settings(&self.scene, &self.render, self.state.resolution_scale) != self.settings {
                    self.restart();
                }
            }
            Command::LoadBuiltin(i) => self.open(Source::Builtin(i)),
            Command::Open(p) => self.open(Source::File(p)),
            Command::SaveSceneAs(p) => self.save_scene(&p),
            Command::Export => self.export(),
            Command::LoadReference(p) => self.load_reference(p),
            Command::ClearReference => {
                self.reference_request += 1;
                self.reference = None;
            }
            Command::Snapshot(slot) => match self.shown.clone().filter(|f| !f.preview) {
                Some(frame) => {
                    let meta = crate::export::metadata(
                        &self.scene,
                        &self.settings,
                        &frame,
                        self.state.display,
                        &self.state.selection,
                    );
                    self.state.info(format!("kept {} spp as {}", frame.spp, slot.name()));
                    self.state.slots[slot.index()] = Some(Snapshot { frame, meta });
                }
                None => self.state.error("no full pass of the current settings yet: nothing to keep"),
            },
            Command::ClearSnapshot(slot) => self.state.slots[slot.index()] = None,
            Command::SetColor(p, rgb) => {
                let sel = self.state.selection.clone();
                self.edit_desc(|d| edit::set_color(d, &sel, p, rgb));
            }
            Command::SetRegion(region) => {
                if self.renderer.set_region(region) {
                    self.renderer_done = false;
                } else {
                    self.state.error("the region has no pixel inside the image");
                }
            }
            Command::Undo => self.undo_redo(true),
            Command::Redo => self.undo_redo(false),
            Command::AddBookmark(name) => {
                self.undo.record(self.revision(), None);
                let camera = self.scene.desc.camera.clone();
                match self.bookmarks.iter_mut().find(|b| b.name == name) {
                    Some(b) => b.camera = camera,
                    None => self.bookmarks.push(BookmarkDesc { name: name.clone(), camera }),
                }
                self.state.info(format!("bookmark {name} saved (File > Save scene as keeps it)"));
            }
            Command::RecallBookmark(i) => {
                if let Some(b) = self.bookmarks.get(i) {
                    let camera = b.camera.clone();
                    self.edit_desc(|d| {
                        d.camera = camera;
                        true
                    });
                }
            }
            Command::DeleteBookmark(i) => {
                if i < self.bookmarks.len() {
                    self.undo.record(self.revision(), None);
                    self.bookmarks.remove(i);
                }
            }
            Command::SetIntegrator(k) => self.edit_render(|r| r.integrator = k),
            Command::SetPhotons(n) => self.edit_render(|r| r.photons = n),
            Command::SetLightSamples(k) => self.edit_render(|r| r.light_samples = k),
            Command::SetPhotonRadius(x) => self.edit_render(|r| r.photon_radius = x),
            Command::Browse(purpose) => {
                if let Err(e) = self.dialogs.start(purpose, self.tonemapper.repaint.get().cloned()) {
                    self.state.error(format!("{e}: type the path"));
                }
            }
            Command::StartEqualTime => self.start_equal_time(),
            Command::StopEqualTime => {
                if let Some(e) = &self.equal_time {
                    e.run.request_stop();
                }
            }
            Command::CloseEqualTime => {
                if let Some(e) = self.equal_time.take() {
                    self.end_equal_time(e);
                }
            }
        }
    }

    /// The equal-time comparison, if one is open (tests read its progress and renderers).
    #[must_use]
    pub fn equal_time(&self) -> Option<(&EqualTime, &Progress)> {
        self.equal_time.as_ref().map(|e| (&e.run, &e.progress))
    }

    /// Starts comparing the two sides of [`UiState::equal_time`] on the scene as it is, at the
    /// current resolution; the live render pauses meanwhile (both sides get the cores).
    fn start_equal_time(&mut self) {
        if let Some(e) = self.equal_time.take() {
            self.end_equal_time(e);
        }
        let mut sides = Vec::with_capacity(2);
        for (v, name) in self.state.equal_time.iter().zip(["A", "B"]) {
            let render = v.apply(&self.render);
            let settings = scaled_settings(&self.scene, &render, self.state.resolution_scale);
            if let Err(e) = settings.validate() {
                self.state.error(format!("equal time, side {name}: render.{e}"));
                return;
            }
            let target = v.target(self.state.target_noise, self.state.target_spp);
            sides.push((settings, target, v.describe(&settings)));
        }
        let Ok(sides) = <[_; 2]>::try_from(sides) else { return };
        let seconds = f64::from(self.state.equal_seconds);
        let budget = Duration::from_secs_f64(if seconds.is_finite() { seconds.clamp(0.1, 3600.0) } else { 10.0 });
        let reference = self.reference.as_ref().map(|(_, img)| Arc::new(img.clone()));
        let ctx = self.tonemapper.repaint.get().cloned();
        let repaint = move || {
            if let Some(c) = &ctx {
                c.request_repaint();
            }
        };
        let threads = self.opts.threads.max(1);
        let run = EqualTime::start(&self.scene, sides, threads, budget, reference, repaint);
        let resume = !self.state.paused;
        self.renderer.set_paused(true);
        if self.opts.nice_workers {
            // The sides' workers are new threads: they yield to the UI like the live render's.
            let _ = std::thread::Builder::new()
                .name("penumbra-renice".into())
                .spawn(move || lower_worker_priority(3 * threads));
        }
        let progress = run.progress();
        self.state
            .info(format!("equal time: {} each, alternating", crate::ui::convergence::seconds(budget.as_secs_f64())));
        self.state.reveal_equal_time = true;
        self.equal_time = Some(EqualTimeRun {
            run,
            progress,
            textures: [None, None],
            shown: [None, None],
            tonemappers: [Tonemapper::new(), Tonemapper::new()],
            resume,
        });
    }

    /// Stops a comparison and resumes the live render if the comparison paused it. The turn in
    /// progress ends and the sides' threads are joined on a helper thread, never on the UI's.
    fn end_equal_time(&mut self, e: EqualTimeRun) {
        e.run.request_stop();
        if e.resume && !self.state.paused {
            self.renderer.set_paused(false);
        }
        if let Err(err) = std::thread::Builder::new().name("penumbra-equal-time-end".into()).spawn(move || drop(e)) {
            self.state.error(format!("equal time: {err}"));
        }
    }

    /// Takes the comparison's progress and puts each side's newest frame on screen.
    fn poll_equal_time(&mut self, ctx: &egui::Context) {
        let look = Look { display: self.state.display, view: self.state.view, pair: None };
        let Some(e) = &mut self.equal_time else { return };
        e.progress = e.run.progress();
        for i in 0..2 {
            let tm = &mut e.tonemappers[i];
            let _ = tm.repaint.set(ctx.clone());
            while let Ok((frame, l, image)) = tm.done.try_recv() {
                tm.busy = false;
                set_texture(ctx, &mut e.textures[i], i, image);
                e.shown[i] = Some((frame, l));
            }
            let Some(frame) = e.progress.frames[i].clone() else { continue };
            if e.shown[i].as_ref().is_some_and(|(f, l)| Arc::ptr_eq(f, &frame) && *l == look) {
                continue;
            }
            if frame.rgb.len() / 3 <= SYNC_TONEMAP_PIXELS {
                let image = compose(&frame, &look);
                set_texture(ctx, &mut e.textures[i], i, image);
                e.shown[i] = Some((frame, look.clone()));
            } else if !tm.busy {
                tm.busy = tm.send(frame, look.clone());
            }
        }
        if !e.progress.running && e.resume {
            e.resume = false;
            if !self.state.paused {
                self.renderer.set_paused(false);
            }
        }
    }

    /// Applies an edit of the render settings: a restart, never a scene rebuild. Out-of-range
    /// values are refused with the setting named.
    fn edit_render(&mut self, f: impl FnOnce(&mut RenderDesc)) {
        let mut render = self.render.clone();
        f(&mut render);
        if render == self.render {
            return;
        }
        match RenderSettings::resolve(&render, &self.scene).validate() {
            Ok(()) => {
                self.undo.record(self.revision(), self.edit_control.clone());
                self.render = render;
                self.restart();
            }
            Err(e) => self.state.error(format!("render.{e}")),
        }
    }

    fn save_scene(&mut self, path: &Path) {
        let desc =
            SceneDesc { render: self.render.clone(), bookmarks: self.bookmarks.clone(), ..self.scene.desc.clone() };
        let result = toml::to_string(&desc)
            .map_err(|e| e.to_string())
            .and_then(|text| write_atomic(path, text.as_bytes()).map_err(|e| e.to_string()));
        match result {
            Ok(()) => self.state.info(format!("saved {}", path.display())),
            Err(e) => self.state.error(format!("cannot save the scene: {e}")),
        }
    }

    fn export(&mut self) {
        let Some(frame) = self.shown.clone() else {
            self.state.error("no image of the current settings yet: nothing to export");
            return;
        };
        let meta =
            crate::export::metadata(&self.scene, &self.settings, &frame, self.state.display, &self.state.selection);
        let dir = PathBuf::from(&self.state.export_dir);
        let (stem, display, tx) = (self.source.stem(), self.state.display, self.export_tx.clone());
        let ctx = self.tonemapper.repaint.get().cloned();
        self.exports_running += 1;
        self.state.info("exporting…");
        // Encoding a 4x frame takes seconds: never on the UI thread. The files are written
        // atomically, so a half-done export is never visible.
        let spawned = std::thread::Builder::new().name("penumbra-export".into()).spawn(move || {
            let message = match crate::export::export(&dir, &stem, &frame, display, &meta) {
                Ok((png, exr)) => Ok(format!("exported {} and {}", png.display(), exr.display())),
                Err(e) => Err(format!("export failed: {e:#}")),
            };
            let _ = tx.send(message);
            if let Some(c) = ctx {
                c.request_repaint();
            }
        });
        if let Err(e) = spawned {
            self.exports_running -= 1;
            self.state.error(format!("export failed: {e}"));
        }
    }

    /// Reads a reference EXR on its own thread: a large one takes a while to decode, and the UI
    /// keeps drawing meanwhile.
    fn load_reference(&mut self, p: PathBuf) {
        self.reference_request += 1;
        let (request, tx) = (self.reference_request, self.reference_tx.clone());
        let ctx = self.tonemapper.repaint.get().cloned();
        let name = p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned());
        self.state.info(format!("reading the reference {name}…"));
        let spawned = std::thread::Builder::new().name("penumbra-reference".into()).spawn(move || {
            let _ = tx.send((request, name, read_exr(&p).map_err(|e| e.to_string())));
            if let Some(c) = ctx {
                c.request_repaint();
            }
        });
        if let Err(e) = spawned {
            self.state.error(format!("cannot load the reference: {e}"));
        }
    }

    fn poll_references(&mut self) {
        while let Ok((request, name, read)) = self.reference_rx.try_recv() {
            if request != self.reference_request {
                continue;
            }
            match read {
                Ok(img) => {
                    self.state.info(format!("reference {name}: {}x{}", img.width, img.height));
                    self.reference = Some((name, img));
                }
                Err(e) => self.state.error(format!("cannot load the reference: {e}")),
            }
        }
    }

    /// Acts on a file dialog that closed.
    fn poll_dialogs(&mut self) {
        let Some((purpose, path)) = self.dialogs.poll() else { return };
        let Some(path) = path else {
            self.state.info("the file dialog gave no file (cancelled, or no desktop portal answered): type the path");
            return;
        };
        match purpose {
            Purpose::Open => {
                self.state.show_open = false;
                self.apply(Command::Open(path));
            }
            Purpose::Reference => {
                self.state.show_reference = false;
                self.state.reference_path = path.display().to_string();
                self.apply(Command::LoadReference(path));
            }
            Purpose::SaveScene => {
                self.state.save_path = path.display().to_string();
                self.apply(Command::SaveSceneAs(path));
            }
            Purpose::ExportFolder => self.state.export_dir = path.display().to_string(),
        }
    }

    /// Exports started and not finished yet.
    #[must_use]
    pub fn exports_running(&self) -> usize {
        self.exports_running
    }

    fn poll_exports(&mut self) {
        while let Ok(message) = self.export_rx.try_recv() {
            self.exports_running = self.exports_running.saturating_sub(1);
            match message {
                Ok(m) => self.state.info(m),
                Err(m) => self.state.error(m),
            }
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        ViewerApp::ui(self, ui);
    }
}

/// Lowers the scheduling priority of the renderer's worker threads (nice 5), so that when every
/// core is busy the UI thread and a software rasteriser still get theirs: under Xvfb on 2 busy
/// cores the UI drew 10-21 frames/s with the workers at normal priority and 27-36 with them
/// niced, while the workers still take all otherwise idle CPU. Linux only; `renice` is in the
/// essential bsdutils package, and failures are ignored. [`Options::nice_workers`] turns it on.
fn lower_worker_priority(workers: usize) {
    #[cfg(target_os = "linux")]
    {
        // Threads name themselves once they run, so wait (briefly) until all have.
        let mut tids = Vec::new();
        for _ in 0..50 {
            let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return };
            tids = tasks
                .flatten()
                .filter(|t| {
                    // Thread names are cut to 15 bytes: "penumbra-worker-3" reads "penumbra-worker".
                    std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.starts_with("penumbra-worker"))
                })
                .map(|t| t.file_name().to_string_lossy().into_owned())
                .collect::<Vec<_>>();
            if tids.len() >= workers {
                break;
            }
            std::thread::sleep(Duration::from_millis(4));
        }
        if !tids.is_empty() {
            let _ = std::process::Command::new("renice")
                .args(["-n", "5", "-p"])
                .args(&tids)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .status();
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = workers;
}

/// Opens the viewer window (blocks until it is closed).
///
/// The window is drawn with OpenGL (glow) by default: on software rasterisers (llvmpipe under
/// Xvfb, 2 cores busy rendering) it ran at 16-35 frames/s where wgpu on lavapipe managed 4.
/// `PENUMBRA_RENDERER=wgpu` picks wgpu, and wgpu is tried anyway when OpenGL cannot start.
pub fn run(source: Option<Source>, opts: Options) -> anyhow::Result<()> {
    let workers = opts.threads.max(1);
    let nice = opts.nice_workers;
    let app = Rc::new(RefCell::new(Some(ViewerApp::new(source, opts).map_err(|e| anyhow::anyhow!(e))?)));
    if nice {
        lower_worker_priority(workers);
    }
    let order = match std::env::var("PENUMBRA_RENDERER").as_deref() {
        Ok("wgpu") => vec![eframe::Renderer::Wgpu],
        _ => vec![eframe::Renderer::Glow, eframe::Renderer::Wgpu],
    };
    let mut last_error = None;
    for renderer in order {
        let native = eframe::NativeOptions {
            renderer,
            viewport: egui::ViewportBuilder::default()
                .with_title("Penumbra")
                .with_inner_size([1100.0, 640.0])
                .with_min_inner_size([120.0, 80.0])
                .with_drag_and_drop(true),
            ..Default::default()
        };
        let slot = app.clone();
        let result = eframe::run_native(
            "Penumbra",
            native,
            Box::new(move |_cc| {
                let app = slot.borrow_mut().take().ok_or("the viewer was already started")?;
                Ok(Box::new(app) as Box<dyn eframe::App>)
            }),
        );
        match result {
            Ok(()) => return Ok(()),
            // Retry with the next renderer only if the window never got the app.
            Err(e) if app.borrow().is_some() => {
                eprintln!("penumbra: the {renderer:?} renderer failed ({e}); trying the next one");
                last_error = Some(e);
            }
            Err(e) => return Err(anyhow::anyhow!("the viewer window failed: {e}")),
        }
    }
    Err(anyhow::anyhow!("cannot open the viewer window: {}", last_error.map_or_else(String::new, |e| e.to_string())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_files_that_place_models_open_off_the_ui_thread() {
        let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models");
        assert!(opens_heavy(&models.join("crates.toml")));
        assert!(opens_heavy(&models.join("crate.obj")));
        assert!(!opens_heavy(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scene1.toml").as_path()));
    }
}
