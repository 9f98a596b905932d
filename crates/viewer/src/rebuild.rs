//! Scene builds off the UI thread: a helper thread builds the newest requested scene (a large
//! OBJ or glTF, its BVH) while the UI keeps drawing the last frame. Requests carry a
//! generation; a newer one supersedes the older: queued ones are skipped unbuilt, and the
//! result of one already building is dropped by the app, which installs only the newest.

use egui::Context;
use penumbra_core::{Scene, SceneDesc};
use std::sync::{Arc, OnceLock, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The work of one request.
pub type Work = Box<dyn FnOnce() -> Result<Scene, String> + Send>;

/// A finished build.
pub struct Built {
    /// The request's generation.
    pub generation: u64,
    /// The scene, or the error naming what failed.
    pub result: Result<Scene, String>,
    /// How long the build took.
    pub took: Duration,
}

/// The helper thread.
pub struct Rebuilder {
    jobs: Option<mpsc::Sender<(u64, Work)>>,
    done: mpsc::Receiver<Built>,
    thread: Option<JoinHandle<()>>,
    /// Repainted when a build is done (set once the UI runs).
    pub repaint: Arc<OnceLock<Context>>,
}

impl Default for Rebuilder {
    fn default() -> Self {
        let (jobs, rx) = mpsc::channel::<(u64, Work)>();
        let (tx, done) = mpsc::channel();
        let repaint = Arc::new(OnceLock::<Context>::new());
        let ctx = repaint.clone();
        let thread = std::thread::Builder::new()
            .name("penumbra-rebuild".into())
            .spawn(move || {
                while let Ok(mut job) = rx.recv() {
                    // Only the newest request is worth building.
                    while let Ok(newer) = rx.try_recv() {
                        job = newer;
                    }
                    let t0 = Instant::now();
                    let result = (job.1)();
                    if tx.send(Built { generation: job.0, result, took: t0.elapsed() }).is_err() {
                        return;
                    }
                    if let Some(c) = ctx.get() {
                        c.request_repaint();
                    }
                }
            })
            .ok();
        Self { jobs: Some(jobs), done, thread, repaint }
    }
}

impl Rebuilder {
    /// Queues `work` as request `generation`; false if the helper is gone.
    pub fn send(&self, generation: u64, work: Work) -> bool {
        self.jobs.as_ref().is_some_and(|j| j.send((generation, work)).is_ok())
    }

    /// A finished build, if any.
    pub fn try_recv(&self) -> Option<Built> {
        self.done.try_recv().ok()
    }
}

impl Drop for Rebuilder {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Whether building `desc` is worth a thread: it places model files (whose BVH can take
/// seconds); scenes of spheres, planes and quads build in well under a millisecond, and are
/// built at once, so an edit of them restarts in the same UI frame.
#[must_use]
pub fn is_heavy(desc: &SceneDesc) -> bool {
    desc.objects.iter().any(|o| matches!(o, penumbra_core::scene::ObjectDesc::Mesh { .. }))
}
