//! Work an integrator needs done once per sample index before that index's camera samples are
//! traced: for the photon integrator, the photon map of each index (see [`crate::photon`]);
//! for the path tracer, the light paths of each index that reach the camera
//! ([`super::light_tracer`]); nothing otherwise. The render loops see only these types, and
//! the workers that render a pass's blocks are the ones that trace its data.

use super::light_tracer::{LightPaths, SharedSplats, SplatMap};
use crate::photon::{PhotonMap, PhotonSetup, SharedMaps};
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::stats::Stats;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// What a render's integrator prepares per sample index, decided once per render from the
/// scene and the settings.
#[derive(Clone, Debug, Default)]
pub struct PassPlan {
    photons: Option<Arc<PhotonSetup>>,
    light_paths: Option<Arc<LightPaths>>,
    /// The light paths of adaptive rounds ([`LightPaths::for_rounds`]).
    round_paths: Option<Arc<LightPaths>>,
}

impl PassPlan {
    /// The plan of a render of `scene` with `settings`.
    #[must_use]
    pub fn new(scene: &Scene, settings: &RenderSettings) -> Self {
        let light_paths = LightPaths::new(scene, settings);
        Self {
            photons: PhotonSetup::new(scene, settings).map(Arc::new),
            round_paths: light_paths.clone().map(|p| Arc::new(p.for_rounds())),
            light_paths: light_paths.map(Arc::new),
        }
    }

    /// Whether samples of one index must be rendered together (photon maps): then per-pixel
    /// sample counts do not apply.
    #[must_use]
    pub fn fixes_counts(&self) -> bool {
        self.photons.is_some()
    }

    /// Most sample indices one pass should hold: a pass's maps stay in memory until its
    /// samples are done, so keep them within about 2^22 photons (~170 MB) or light paths.
    #[must_use]
    pub fn max_pass_len(&self) -> u32 {
        let count = self.photons.as_ref().map(|p| p.count).or(self.light_paths.as_ref().map(|p| p.count));
        count.map_or(u32::MAX, |n| ((1u32 << 22) / n.max(1)).clamp(1, 64))
    }

    /// The (not yet done) work of the uniform pass of sample indices `range`.
    #[must_use]
    pub fn begin(&self, range: Range<u32>) -> PassWork {
        self.begin_with(range, self.light_paths.as_ref())
    }

    /// The light paths of a render's adaptive rounds ([`LightPaths::for_rounds`]), traced as
    /// rounds need them and kept for later rounds: each round takes [`PassWork::within`] the
    /// indices its pixels take.
    #[must_use]
    pub fn rounds(&self) -> PassWork {
        let n = self.round_paths.as_ref().map_or(0, |p| p.index_limit());
        self.begin_with(0..n, self.round_paths.as_ref())
    }

    fn begin_with(&self, range: Range<u32>, paths: Option<&Arc<LightPaths>>) -> PassWork {
        let splats = paths.and_then(|p| {
            let end = range.end.min(p.index_limit());
            (end > range.start).then(|| (p.clone(), Arc::new(SharedSplats::new(range.start..end))))
        });
        PassWork {
            photons: self.photons.as_ref().map(|setup| (setup.clone(), Arc::new(SharedMaps::new(range.clone())))),
            splats,
            range,
        }
    }
}

/// One pass's work, shared by the workers rendering it.
#[derive(Clone, Debug, Default)]
pub struct PassWork {
    photons: Option<(Arc<PhotonSetup>, Arc<SharedMaps>)>,
    splats: Option<(Arc<LightPaths>, Arc<SharedSplats>)>,
    /// The indices whose data [`PassWork::resolve`] gives.
    range: Range<u32>,
}

impl PassWork {
    /// The same work (and what is already done of it), resolving only the indices `range`.
    #[must_use]
    pub fn within(&self, range: Range<u32>) -> Self {
        Self { range, ..self.clone() }
    }

    /// Does the part of its indices nobody has claimed yet on this thread, waits for the rest,
    /// and returns what the pass's samples need; `None` once `cancel` says so (checked between
    /// indices and while waiting: a map in the making is finished, the others are left).
    #[must_use]
    pub fn resolve<'a>(&'a self, scene: &Scene, stats: &mut Stats, cancel: &dyn Fn() -> bool) -> Option<PassData<'a>> {
        let mut data = PassData::default();
        let r = self.range.clone();
        if let Some((setup, maps)) = &self.photons {
            (data.first, data.maps) =
                maps.get(r.clone(), |i, st| PhotonMap::build(scene, setup, i, 1, st), stats, cancel)?;
        }
        if let Some((paths, splats)) = &self.splats {
            (data.splats_first, data.splats) =
                splats.get(r, |i, st| SplatMap::build(scene, paths, i, st), stats, cancel)?;
            data.light_paths = Some(paths);
        }
        Some(data)
    }
}

/// What the samples of a pass need, by sample index.
#[derive(Clone, Debug, Default)]
pub struct PassData<'a> {
    /// The photon map of each index from `first` on, in order (empty: none).
    maps: Vec<&'a PhotonMap>,
    first: u32,
    /// The light paths of each index from `splats_first` on (empty: none).
    splats: Vec<&'a SplatMap>,
    splats_first: u32,
    light_paths: Option<&'a LightPaths>,
}

impl PassData<'_> {
    /// Whether samples depend on per-index photon maps: then blocks are rendered one sample
    /// index at a time, so that the index's map stays in cache.
    #[must_use]
    pub fn per_index(&self) -> bool {
        !self.maps.is_empty()
    }

    /// The data of sample index `index` (none outside the pass).
    #[must_use]
    pub fn at(&self, index: u32) -> IndexData<'_> {
        let get = |first: u32| index.checked_sub(first).map(|k| k as usize);
        let splats = get(self.splats_first).and_then(|k| self.splats.get(k).copied());
        IndexData {
            photons: get(self.first).and_then(|k| self.maps.get(k).copied()),
            light_paths: self.light_paths.zip(splats),
        }
    }
}

/// What one sample index's camera samples need (see [`crate::integrator::Tracer::with_index_data`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct IndexData<'a> {
    pub(crate) photons: Option<&'a PhotonMap>,
    /// The light paths of the render and this index's map of them.
    pub(crate) light_paths: Option<(&'a LightPaths, &'a SplatMap)>,
}

impl IndexData<'_> {
    /// What this index's light paths add to a sample of `pixel`.
    #[inline]
    #[must_use]
    pub fn splat(&self, pixel: u32) -> glam::Vec3A {
        self.light_paths.map_or(glam::Vec3A::ZERO, |(_, m)| m.at(pixel))
    }
}

/// Per-index data of one pass (or of a render's rounds), built by whichever workers need it
/// first: each builds the indices it needs that nobody has claimed yet, then waits for the
/// others.
#[derive(Debug)]
pub struct PerIndex<T> {
    first: u32,
    slots: Vec<OnceLock<T>>,
    claimed: Vec<AtomicBool>,
}

impl<T> PerIndex<T> {
    /// Empty slots for sample indices `range`.
    #[must_use]
    pub fn new(range: Range<u32>) -> Self {
        Self {
            first: range.start,
            slots: range.clone().map(|_| OnceLock::new()).collect(),
            claimed: range.map(|_| AtomicBool::new(false)).collect(),
        }
    }

    /// The data of the indices of `range` that have slots (the first of them, and each in
    /// order), building unclaimed ones on this thread with `build` and waiting for those
    /// being built; `None` once `cancel` says so (a builder that stops leaves its later
    /// claims to nobody: only the cancelled render was waiting for them).
    pub fn get(
        &self,
        range: Range<u32>,
        build: impl Fn(u32, &mut Stats) -> T,
        stats: &mut Stats,
        cancel: &dyn Fn() -> bool,
    ) -> Option<(u32, Vec<&T>)> {
        let end = self.first + self.slots.len() as u32;
        let (lo, hi) = (range.start.clamp(self.first, end), range.end.clamp(self.first, end));
        let ks = (lo - self.first) as usize..(hi.max(lo) - self.first) as usize;
        for k in ks.clone() {
            if cancel() {
                return None;
            }
            if !self.claimed[k].swap(true, Ordering::AcqRel) {
                let _ = self.slots[k].set(build(self.first + k as u32, stats));
            }
        }
        let mut out = Vec::with_capacity(ks.len());
        for slot in &self.slots[ks] {
            loop {
                if let Some(v) = slot.get() {
                    out.push(v);
                    break;
                }
                if cancel() {
                    return None;
                }
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        }
        Some((lo, out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn per_index_builds_each_index_once_and_stops_when_cancelled() {
        let slots = PerIndex::<u32>::new(10..20);
        let built = Cell::new(0);
        let build = |i: u32, _: &mut Stats| {
            built.set(built.get() + 1);
            i * 2
        };
        let mut st = Stats::default();
        // Outside the slots' range: clipped.
        let (first, got) = slots.get(5..13, build, &mut st, &|| false).expect("not cancelled");
        assert_eq!((first, got.iter().map(|v| **v).collect::<Vec<_>>()), (10, vec![20, 22, 24]));
        // Cancelled after two more builds (the check comes before each index): nothing
        // returned, the rest left unclaimed.
        let calls = Cell::new(0);
        let cancel = || {
            calls.set(calls.get() + 1);
            calls.get() > 5
        };
        assert!(slots.get(10..20, build, &mut st, &cancel).is_none());
        assert_eq!(built.get(), 5);
        let (_, all) = slots.get(10..20, build, &mut st, &|| false).expect("not cancelled");
        assert_eq!(all.iter().map(|v| **v).collect::<Vec<_>>(), (10..20).map(|i| i * 2).collect::<Vec<_>>());
        assert_eq!(built.get(), 10, "each index built once");
    }
}
