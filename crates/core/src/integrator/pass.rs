//! Work an integrator needs done once per pass of sample indices before their camera samples
//! are traced: for the photon integrator, the photon map of each index (one map per sample
//! index, see [`crate::photon`]); nothing for the others. The render loops see only these
//! types, and the workers that render a pass's blocks are the ones that trace its maps.

use crate::photon::{PhotonMap, PhotonSetup, SharedMaps};
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::stats::Stats;
use std::ops::Range;
use std::sync::Arc;

/// What a render's integrator prepares per pass, decided once per render from the scene and
/// the settings.
#[derive(Clone, Debug, Default)]
pub struct PassPlan {
    photons: Option<Arc<PhotonSetup>>,
}

impl PassPlan {
    /// The plan of a render of `scene` with `settings`.
    #[must_use]
    pub fn new(scene: &Scene, settings: &RenderSettings) -> Self {
        Self { photons: PhotonSetup::new(scene, settings).map(Arc::new) }
    }

    /// Whether the integrator needs per-pass work (then samples of one index are rendered
    /// together: per-pixel sample counts do not apply).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.photons.is_none()
    }

    /// Most sample indices one pass should hold: a pass's photon maps stay in memory until its
    /// samples are done, so keep them within about 2^22 photons (~170 MB).
    #[must_use]
    pub fn max_pass_len(&self) -> u32 {
        self.photons.as_ref().map_or(u32::MAX, |p| ((1u32 << 22) / p.count.max(1)).clamp(1, 64))
    }

    /// The (not yet done) work of the pass of sample indices `range`.
    #[must_use]
    pub fn begin(&self, range: Range<u32>) -> PassWork {
        PassWork { photons: self.photons.as_ref().map(|setup| (setup.clone(), Arc::new(SharedMaps::new(range)))) }
    }
}

/// One pass's work, shared by the workers rendering it.
#[derive(Clone, Debug, Default)]
pub struct PassWork {
    photons: Option<(Arc<PhotonSetup>, Arc<SharedMaps>)>,
}

impl PassWork {
    /// Does the part nobody has claimed yet on this thread, waits for the rest, and returns
    /// what the pass's samples need.
    #[must_use]
    pub fn resolve<'a>(&'a self, scene: &Scene, stats: &mut Stats) -> PassData<'a> {
        PassData {
            maps: self.photons.as_ref().map_or_else(Vec::new, |(setup, maps)| maps.get_all(scene, setup, stats)),
        }
    }
}

/// What the samples of a pass need, by sample index.
#[derive(Clone, Debug, Default)]
pub struct PassData<'a> {
    /// The photon map of each index of the pass, in order (empty: none).
    maps: Vec<&'a PhotonMap>,
}

impl PassData<'_> {
    /// Whether samples depend on per-index data: then blocks are rendered one sample index at a
    /// time, so that the index's data stays in cache.
    #[must_use]
    pub fn per_index(&self) -> bool {
        !self.maps.is_empty()
    }

    /// The data of the `k`-th sample index of the pass.
    #[must_use]
    pub fn at(&self, k: usize) -> IndexData<'_> {
        IndexData { photons: self.maps.get(k).copied() }
    }
}

/// What one sample index's camera samples need (see [`crate::integrator::Tracer::with_index_data`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct IndexData<'a> {
    pub(crate) photons: Option<&'a PhotonMap>,
}
