//! Equal-time comparison: two render settings of one scene refined in alternation, one turn (a
//! pass) at a time, each with its own progressive renderer, so both get the same render time.
//!
//! The [`Schedule`] always gives the next turn to the side with less render time, and each
//! side's time is the sum of its own turns (from resuming its renderer to its workers going
//! idle after the pause), with the other side paused and idle all along. So after every turn
//! |t_A − t_B| is at most the longest single turn: the side behind runs until it is ahead, by
//! no more than the turn it just had. A turn ends once the side publishes a new full pass (or
//! reaches its target). Pausing never changes a renderer's image (each pixel's samples are its
//! indices [0, n)), so each side's image is the one a plain render of its samples gives.

use crate::compare::Slot;
use crate::convergence::History;
use penumbra_core::image_io::RgbImage;
use penumbra_core::scene::RenderDesc;
use penumbra_core::{Frame, IntegratorKind, RenderSettings, Renderer, SamplerKind, Scene, Target};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The noise target of an adaptive side when the Target noise control is 0.
pub const DEFAULT_ADAPTIVE_NOISE: f64 = 0.01;

/// What one side changes of the scene's `[render]` table (`None`: as the scene has it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Variant {
    /// Sample generator.
    pub sampler: Option<SamplerKind>,
    /// Integrator.
    pub integrator: Option<IntegratorKind>,
    /// Shadow rays per sphere light at the first diffuse hit.
    pub light_samples: Option<u32>,
    /// Per-pixel adaptive rounds towards a noise target (uniform passes when false).
    pub adaptive: bool,
}

impl Variant {
    /// The `[render]` table of this side.
    #[must_use]
    pub fn apply(&self, render: &RenderDesc) -> RenderDesc {
        let mut r = render.clone();
        if let Some(s) = self.sampler {
            r.sampler = s;
        }
        if let Some(k) = self.integrator {
            r.integrator = k;
        }
        if self.light_samples.is_some() {
            r.light_samples = self.light_samples;
        }
        r
    }

    /// Its target: none for uniform passes (the schedule's budget stops them), a noise target
    /// for adaptive rounds (`noise`, or [`DEFAULT_ADAPTIVE_NOISE`] when 0), capped at `spp`.
    #[must_use]
    pub fn target(&self, noise: f32, spp: u32) -> Target {
        if !self.adaptive {
            return Target::default();
        }
        let e = if noise > 0.0 { f64::from(noise) } else { DEFAULT_ADAPTIVE_NOISE };
        Target { spp: (spp > 0).then_some(spp), rel_error: Some(e) }
    }

    /// A short description ("sobol, path, 4 light samples, adaptive").
    #[must_use]
    pub fn describe(&self, s: &RenderSettings) -> String {
        let ls =
            if s.light_samples == 1 { "1 light sample".into() } else { format!("{} light samples", s.light_samples) };
        let how = if self.adaptive { "adaptive" } else { "uniform" };
        format!("{}, {}, {ls}, {how}", s.sampler.name(), s.integrator.name())
    }
}

/// Who renders next, and each side's render time so far.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// Render time of each side: the sum of its turns.
    pub time: [Duration; 2],
    /// Each side's longest turn.
    pub longest: [Duration; 2],
    /// Turns each side had.
    pub turns: [u32; 2],
    /// A side reached its own target and renders no more.
    pub finished: [bool; 2],
    /// Stop when both sides have this much.
    pub budget: Duration,
}

impl Schedule {
    /// A schedule of `budget` each.
    #[must_use]
    pub fn new(budget: Duration) -> Self {
        Self { time: [Duration::ZERO; 2], longest: [Duration::ZERO; 2], turns: [0; 2], finished: [false; 2], budget }
    }

    /// The side with less time (A on a tie), unless it has its budget or is finished: then the
    /// comparison is over (the other side is ahead already, and running it on would break the
    /// equal time).
    #[must_use]
    pub fn next(&self) -> Option<Slot> {
        let s = if self.time[1] < self.time[0] { Slot::B } else { Slot::A };
        let i = s.index();
        (self.time[i] < self.budget && !self.finished[i]).then_some(s)
    }

    /// Adds a turn of `side` that took `took`; `finished` if the side reached its target.
    pub fn account(&mut self, side: Slot, took: Duration, finished: bool) {
        let i = side.index();
        self.time[i] += took;
        self.longest[i] = self.longest[i].max(took);
        self.turns[i] += 1;
        self.finished[i] |= finished;
    }

    /// The longest turn of either side: |t_A − t_B| never exceeds it.
    #[must_use]
    pub fn bound(&self) -> Duration {
        self.longest[0].max(self.longest[1])
    }
}

/// What the comparison has so far, shared with the UI.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Times and turns.
    pub schedule: Schedule,
    /// Each side's newest full frame.
    pub frames: [Option<Arc<Frame>>; 2],
    /// Each side's error against its own render time.
    pub history: [History; 2],
    /// The driver is still giving turns.
    pub running: bool,
}

/// One side as started: its settings and description.
#[derive(Clone, Debug)]
pub struct SideInfo {
    /// Its resolved settings.
    pub settings: RenderSettings,
    /// What it is ("sobol, path, 1 light sample, uniform").
    pub label: String,
}

/// A running (or finished) equal-time comparison.
pub struct EqualTime {
    renderers: [Arc<Renderer>; 2],
    progress: Arc<Mutex<Progress>>,
    stop: Arc<AtomicBool>,
    driver: Option<JoinHandle<()>>,
    /// The two sides.
    pub sides: [SideInfo; 2],
}

/// How long the driver waits between checks of a turn's end (a new pass wakes it sooner).
const POLL: Duration = Duration::from_millis(20);
/// Longest wait for a paused side's workers to finish the work they claimed.
const IDLE_TIMEOUT: Duration = Duration::from_secs(600);

impl EqualTime {
    /// Starts comparing `sides` (settings and target each) on `scene`, `threads` workers each,
    /// for `budget` of render time each. `repaint` is called whenever a side has a new frame.
    pub fn start(
        scene: &Arc<Scene>,
        sides: [(RenderSettings, Target, String); 2],
        threads: usize,
        budget: Duration,
        reference: Option<Arc<RgbImage>>,
        repaint: impl Fn() + Send + Sync + 'static,
    ) -> Self {
        let repaint = Arc::new(repaint);
        let (tx, rx) = mpsc::channel::<()>();
        let renderers = [0, 1].map(|i| {
            let (settings, target, _) = &sides[i];
            let r = Renderer::start(scene.clone(), *settings, threads.max(1), *target, true);
            let (tx, repaint) = (tx.clone(), repaint.clone());
            r.set_notify(move || {
                let _ = tx.send(());
                repaint();
            });
            Arc::new(r)
        });
        let progress = Arc::new(Mutex::new(Progress {
            schedule: Schedule::new(budget),
            frames: [None, None],
            history: [History::default(), History::default()],
            running: true,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let driver = {
            let (renderers, progress, stop) = (renderers.clone(), progress.clone(), stop.clone());
            std::thread::Builder::new()
                .name("penumbra-equal-time".into())
                .spawn(move || {
                    drive(&renderers, &progress, &stop, &rx, reference.as_deref());
                    lock(&progress).running = false;
                    repaint();
                })
                .ok()
        };
        if driver.is_none() {
            lock(&progress).running = false;
        }
        let sides = sides.map(|(settings, _, label)| SideInfo { settings, label });
        Self { renderers, progress, stop, driver, sides }
    }

    /// A copy of what the comparison has so far.
    #[must_use]
    pub fn progress(&self) -> Progress {
        lock(&self.progress).clone()
    }

    /// A side's renderer (tests read its film).
    #[must_use]
    pub fn renderer(&self, side: Slot) -> &Renderer {
        &self.renderers[side.index()]
    }

    /// Ends the comparison after the turn in progress (its time is still accounted); returns
    /// at once.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Release);
    }
}

impl Drop for EqualTime {
    fn drop(&mut self) {
        self.request_stop();
        if let Some(d) = self.driver.take() {
            let _ = d.join();
        }
    }
}

fn lock(p: &Mutex<Progress>) -> std::sync::MutexGuard<'_, Progress> {
    p.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Gives turns until the schedule says stop (or `stop` is set).
fn drive(
    renderers: &[Arc<Renderer>; 2],
    progress: &Mutex<Progress>,
    stop: &AtomicBool,
    wake: &mpsc::Receiver<()>,
    reference: Option<&RgbImage>,
) {
    let mut seen: [Option<Arc<Frame>>; 2] = [None, None];
    while !stop.load(Ordering::Acquire) {
        let Some(side) = lock(progress).schedule.next() else { return };
        let (i, r) = (side.index(), &renderers[side.index()]);
        let before = lock(progress).schedule.time[i];
        while wake.try_recv().is_ok() {}
        let t0 = Instant::now();
        r.set_paused(false);
        // The turn: until a full pass newer than the last one seen lands, or the target.
        let mut new_frame = None;
        loop {
            if let Some(f) = r.current().filter(|f| !f.preview && !seen[i].as_ref().is_some_and(|s| Arc::ptr_eq(s, f)))
            {
                new_frame = Some((f, t0.elapsed()));
                break;
            }
            if r.finished() || stop.load(Ordering::Acquire) {
                break;
            }
            let _ = wake.recv_timeout(POLL);
        }
        r.set_paused(true);
        // The work claimed before the pause still runs: it is this side's time (and its
        // samples, committed in its next turn's pass).
        r.wait_idle(IDLE_TIMEOUT);
        let took = t0.elapsed();
        // The claimed work may have completed a pass after the pause: it lands at the turn's end.
        let tail = r.current().filter(|f| !f.preview && new_frame.as_ref().is_none_or(|(n, _)| !Arc::ptr_eq(n, f)));
        let mut p = lock(progress);
        for (f, at) in new_frame.into_iter().chain(tail.map(|f| (f, took))) {
            if seen[i].as_ref().is_some_and(|s| Arc::ptr_eq(s, &f)) {
                continue;
            }
            p.history[i].record_at(&f, (before + at).as_secs_f64(), reference);
            p.frames[i] = Some(f.clone());
            seen[i] = Some(f);
        }
        p.schedule.account(side, took, r.finished());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic generator of turn lengths (no clock involved).
    fn lengths(seed: u64) -> impl FnMut() -> Duration {
        let mut x = seed;
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            Duration::from_micros(1 + x % 900_000)
        }
    }

    #[test]
    fn the_side_behind_goes_next_and_the_gap_stays_within_the_longest_turn() {
        for seed in 1..50 {
            let mut next_len = lengths(seed);
            let mut s = Schedule::new(Duration::from_secs(20));
            // Side B's turns are 3x as long (a costlier setting): it gets fewer turns.
            while let Some(side) = s.next() {
                let t = next_len() * if side == Slot::B { 3 } else { 1 };
                let behind = if s.time[0] <= s.time[1] { Slot::A } else { Slot::B };
                assert_eq!(side, behind, "seed {seed}: the side ahead got the turn");
                s.account(side, t, false);
                let gap = s.time[0].abs_diff(s.time[1]);
                assert!(gap <= s.bound(), "seed {seed}: gap {gap:?} over the longest turn {:?}", s.bound());
            }
            assert!(s.time.iter().all(|t| *t >= s.budget), "seed {seed}: stopped before the budget: {s:?}");
            assert!(s.turns[0] > s.turns[1], "seed {seed}: {s:?}");
        }
    }

    #[test]
    fn a_finished_side_ends_the_comparison_once_it_is_behind() {
        let mut s = Schedule::new(Duration::from_secs(10));
        s.account(Slot::A, Duration::from_secs(2), true);
        assert_eq!(s.next(), Some(Slot::B), "B is behind: it catches up");
        s.account(Slot::B, Duration::from_secs(1), false);
        assert_eq!(s.next(), Some(Slot::B));
        s.account(Slot::B, Duration::from_secs(3), false);
        assert_eq!(s.next(), None, "A is behind and finished: equal time ends there");
        assert!(s.time[0].abs_diff(s.time[1]) <= s.bound());
    }

    #[test]
    fn variants_change_only_what_they_name() {
        let r = RenderDesc::default();
        assert_eq!(Variant::default().apply(&r), r);
        let v = Variant { light_samples: Some(4), sampler: Some(SamplerKind::Independent), ..Variant::default() };
        let out = v.apply(&r);
        assert_eq!((out.light_samples, out.sampler), (Some(4), SamplerKind::Independent));
        assert_eq!(RenderDesc { light_samples: r.light_samples, sampler: r.sampler, ..out }, r);
        assert_eq!(Variant::default().target(0.05, 1024), Target::default());
        let adaptive = Variant { adaptive: true, ..Variant::default() };
        assert_eq!(adaptive.target(0.0, 0), Target { spp: None, rel_error: Some(DEFAULT_ADAPTIVE_NOISE) });
    }
}
