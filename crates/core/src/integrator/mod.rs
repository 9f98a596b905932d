//! Estimators of pixel radiance, one file each behind [`Integrator`]:
//!
//! * `distributed`: Cook, Porter and Carpenter 1984 (the default).
//! * `path`: an unbiased path tracer with next-event estimation, the reference.
//! * `photon`: the distributed tracer plus a photon density estimate of caustic and indirect
//!   light at each diffuse hit (progressive photon mapping, see [`crate::photon`]).
//!
//! They share a [`Tracer`] (one camera sample's state: scene, sampler, time, counters) and its
//! building blocks: light sampling (`direct`), the choice of one lobe per hit (`bounce`), the
//! path tracer's caustic connections (`caustic`) and its light paths to the camera
//! (`light_tracer`).
//! Scattering is asked of [`crate::bsdf::Bsdf`], lights of [`crate::light::Light`]; the
//! sampler's numbers are drawn here, in a fixed order per sample, and handed to them.
//!
//! The reflected part is the scattering distribution `k_r·p(ω)` (the seed's pdf is the lobe
//! itself), so a sampled direction carries weight `k_r`, and one below the surface carries
//! nothing: energy is conserved whenever k_d + k_r + k_t <= 1.

mod bounce;
mod caustic;
mod direct;
mod distributed;
pub mod light_tracer;
pub mod pass;
mod path;
mod photon;

use crate::interaction::Ray;
use crate::photon::PhotonMap;
use crate::sampling::PixelSampler;
use crate::scene::{IntegratorKind, Scene};
use crate::stats::Stats;
use glam::{Vec2, Vec3A};

/// A radiance estimator.
pub trait Integrator: Sync {
    /// Radiance arriving along `-ray.d` at `ray.o`, for one camera sample.
    fn li(&self, tracer: &mut Tracer<'_>, ray: &Ray) -> Vec3A;
}

/// Hits whose path weight is at least this trace both the reflected and the transmitted ray
/// (Cook's tree; the path tracer on smooth glass); lighter ones choose one at random, weighted
/// (unbiased). The branches that carry most of the pixel lose the choice's noise, and the tree
/// stays small: with energy-conserving materials a depth's weights add up to at most 1, so at
/// most 10 hits per depth split. Against splitting only near the camera it gave 1.77x the
/// error per second on scene1 (distributed) and 1.32x on P4 (path tracer); 0.05 to 0.3 were
/// tried (`docs/benchmarks.md` §2c).
const SPLIT_WEIGHT: f32 = 0.1;

/// Most hits of one camera sample's tree that split: materials whose weights add up to more
/// than 1 would otherwise double the tree at every depth.
const MAX_SPLITS: u32 = 16;

/// The state of one radiance estimate along a camera ray.
pub struct Tracer<'a> {
    scene: &'a Scene,
    max_depth: u32,
    time: f32,
    /// Work counters.
    pub stats: &'a mut Stats,
    sampler: &'a mut PixelSampler,
    photons: Option<&'a PhotonMap>,
    /// The render's light paths, when this sample index has them ([`light_tracer`]): the path
    /// tracer's first diffuse hit then shares caustics with them.
    light_paths: Option<(&'a light_tracer::LightPaths, &'a light_tracer::SplatMap)>,
    /// Samples per area light at the next diffuse vertex (then 1).
    light_split: u32,
    /// Whether the path tracer makes caustic connections at diffuse hits.
    connect_caustics: bool,
    /// Hits of this camera sample's tree that traced both reflection and transmission so far
    /// (see [`Tracer::split`]).
    splits: u32,
    /// The camera ray's focal point where the scene samples its lights' views through the
    /// lens ([`crate::lens_light`]): a light the camera ray sees is weighted against that.
    lens_focus: Option<Vec3A>,
}

impl<'a> Tracer<'a> {
    /// A tracer for one camera sample at shutter time `time`.
    pub fn new(
        scene: &'a Scene,
        max_depth: u32,
        time: f32,
        stats: &'a mut Stats,
        sampler: &'a mut PixelSampler,
    ) -> Self {
        Self {
            scene,
            max_depth,
            time,
            stats,
            sampler,
            photons: None,
            light_paths: None,
            light_split: 1,
            connect_caustics: false,
            splits: 0,
            lens_focus: None,
        }
    }

    /// Uses what the integrator prepared for this sample index (the photon integrator's map;
    /// without one, `photon` renders as `distributed`).
    #[must_use]
    pub fn with_index_data(mut self, data: pass::IndexData<'a>) -> Self {
        self.photons = data.photons;
        self.light_paths = data.light_paths;
        self
    }

    /// Takes `k` samples of each area light at the first diffuse vertex of the path (Cook's
    /// shadow-ray splitting; `k` = 1 by default).
    #[must_use]
    pub fn with_light_samples(mut self, k: u32) -> Self {
        self.light_split = k.max(1);
        self
    }

    /// The camera ray's focal point, where the scene samples its lights' views through the
    /// lens (see [`crate::lens_light`]).
    #[must_use]
    pub fn with_lens_focus(mut self, focus: Option<Vec3A>) -> Self {
        self.lens_focus = focus;
        self
    }

    /// Lets the path tracer make caustic connections towards mirror and glass objects at
    /// diffuse hits (off by default; the other integrators never do).
    #[must_use]
    pub fn with_specular_sampling(mut self, on: bool) -> Self {
        self.connect_caustics = on;
        self
    }

    /// Radiance along `ray` by the estimator `kind` (dispatched statically: this runs once per
    /// camera sample).
    pub fn li(&mut self, kind: IntegratorKind, ray: &Ray) -> Vec3A {
        match kind {
            IntegratorKind::Distributed => distributed::Distributed.li(self, ray),
            IntegratorKind::Path => path::Path.li(self, ray),
            IntegratorKind::Photon => photon::Photon.li(self, ray),
        }
    }

    /// The weight of light `i` seen by `ray` at tree or path depth `depth`: against the lens
    /// technique for the camera ray itself (depth 1), else 1.
    #[inline]
    fn view_weight(&self, i: u32, depth: u32, ray: &Ray) -> f32 {
        match self.lens_focus {
            Some(focus) if depth == 1 => crate::lens_light::view_weight(self.scene, i, focus, ray.o, ray.d),
            _ => 1.0,
        }
    }

    /// Whether a hit reached with path weight `weight` (the luminance of the product of the
    /// branch weights from the camera) traces both reflection and transmission instead of
    /// choosing one at random: at weights of at least [`SPLIT_WEIGHT`], at most [`MAX_SPLITS`]
    /// times per camera sample. Counts the split.
    #[inline]
    fn split(&mut self, weight: f32) -> bool {
        let split = weight >= SPLIT_WEIGHT && self.splits < MAX_SPLITS;
        self.splits += u32::from(split);
        split
    }

    /// Uniform numbers for a lobe sample, drawn only if the lobe has a density (delta lobes
    /// take none, so that the sample's later dimensions do not move).
    #[inline]
    fn lobe_u(&mut self, needed: bool) -> Vec2 {
        if needed {
            self.stats.lobe_samples += 1;
            self.sampler.get_2d()
        } else {
            Vec2::ZERO
        }
    }
}
