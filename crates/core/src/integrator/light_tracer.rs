//! Light tracing of the path tracer's caustics seen from the pinhole. Per sample index, paths
//! leave the sphere lights towards the mirror and glass objects (`Scene::caustic_targets`),
//! follow delta lobes to the first diffuse surface and connect it to the camera: light →
//! specular+ → diffuse → eye, the paths that camera rays find only when a bounce happens to
//! reach a light through the glass. Each path adds its value to the pixel it projects into
//! ([`SplatMap`], one per sample index like a photon map, traced from the seed and the index
//! alone), and sample i of a pixel adds map i's value there: a sample is still a function of
//! (seed, pixel, index), so images stay bit-identical on any thread count, mergeable, and
//! per-pixel counts (adaptive rounds) still apply.
//!
//! Unbiased by the balance heuristic over three strategies for a path camera → x → S+ → y on
//! a light, at the camera ray's diffuse hit x: the path's own cosine bounce (density p_path in
//! the direction ω leaving x, lobe choice included), the caustic connections (`caustic`:
//! n·p_cone(ω)), and the light paths, whose density in the same measure is
//! q = N_l · p_A(y) · p_dir(y → ω_y) · |cos_x(ω)| / (|cos_y| · p_cam(x))
//! (N_l paths of light l per index; p_A = 1/(4πr²) the density of the point y on the sphere;
//! p_dir that of its direction in the targets' cones from y; p_cam(x) the density of x under
//! the pixel's camera samples, |cos_x(cam)| / (d² · A_pixel · cos³θ); the delta chain maps
//! (x, ω) to (y, ω_y) with dA_x·cos_x·dω = dA_y·cos_y·dω_y). A light path then adds
//! L_e · T · k_d·cos_s/π / (p_path + n·p_cone + q), where T is the chain's weight; the path
//! tracer's own strategies put q into their denominators. Specular choices and Russian
//! roulette are left out of every density alike, so the weights still sum to one.
//!
//! Only pinholes, only sphere lights (others keep the path tracer's strategies), only the
//! path tracer with caustic connections on. Light paths per index: [`PATHS_PER_PIXEL`] times
//! the pixel count; adaptive rounds trace them for the first indices only
//! ([`LightPaths::round_indices`]).

use super::Tracer;
use super::caustic::{CAUSTIC_CONNECTIONS, TargetCones, passes_chain};
use crate::accel::Owner;
use crate::bsdf::Bsdf;
use crate::camera::Raster;
use crate::interaction::{Interaction, Ray};
use crate::light::Light;
use crate::math::offset_scale;
use crate::sampling::warp::uniform_sphere;
use crate::sampling::{PixelSampler, SamplerKind, mix64};
use crate::scene::{IntegratorKind, Scene};
use crate::settings::RenderSettings;
use crate::stats::Stats;
use glam::Vec3A;
use std::f32::consts::{FRAC_1_PI, PI};

/// Light paths traced per sample index, per pixel of the image.
pub const PATHS_PER_PIXEL: f32 = 0.25;

/// Light paths an adaptive render traces at most. Its rounds, which give a few pixels
/// thousands of samples, trace light paths for the first indices only: every index with light
/// paths costs a whole map however few pixels take it, and the maps are kept for later rounds
/// (about 2 KB per thousand paths on the caustic variants, at most 20 bytes a path). Uniform
/// renders trace them at every index, a pass's maps at a time.
pub const ROUND_PATHS: u32 = 1 << 24;

/// Salt that separates light-path numbers from camera samples and photons of the same seed.
const LIGHT_PATH_SALT: u64 = 0x6c69_6768_745f_7031; // "light_p1"

/// Everything that decides the light paths of a render.
#[derive(Clone, Debug, PartialEq)]
pub struct LightPaths {
    /// Per scene light, the first path index it sends (ascending; one past the end last).
    start: Vec<u32>,
    /// Per scene light, its paths per index times the density of a point on its surface:
    /// N_l · p_A, the light's factor in q (0 for lights that send none).
    density: Vec<f32>,
    /// Paths per index.
    pub count: u32,
    /// Sample indices below this have light paths.
    indices: u32,
    seed: u64,
    sampler: SamplerKind,
    max_depth: u32,
    width: u32,
    height: u32,
    raster: Raster,
    /// Area of a pixel on the image plane at unit distance.
    pixel_area: f32,
}

impl LightPaths {
    /// The light paths a uniform render of `scene` with `s` traces, or `None`: another
    /// integrator, connections off, a lens, no mirror or glass target, no sphere light with
    /// power, or a depth that leaves no room for a chain.
    #[must_use]
    pub fn new(scene: &Scene, s: &RenderSettings) -> Option<Self> {
        if s.integrator != IntegratorKind::Path
            || !s.specular_sampling
            || scene.camera.has_lens()
            || scene.caustic_targets.is_empty()
            || s.max_depth < 3
        {
            return None;
        }
        let lum = |l: &Light| match l {
            Light::Sphere(sl) if sl.radius > 0.0 => f64::from(crate::bsdf::luminance(sl.power()).max(0.0)),
            _ => 0.0,
        };
        let power: Vec<f64> = scene.lights.iter().map(lum).collect();
        let total: f64 = power.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let count = ((f64::from(s.width) * f64::from(s.height) * f64::from(PATHS_PER_PIXEL)).round() as u32).max(1);
        // Paths per light in proportion to power, at least one per lit light (as photons).
        let (mut start, mut density) = (Vec::with_capacity(power.len() + 1), Vec::with_capacity(power.len()));
        let (mut next, mut acc) = (0u32, 0.0f64);
        for (l, &w) in scene.lights.iter().zip(&power) {
            start.push(next);
            let first = next;
            if w > 0.0 {
                acc += w;
                next = (((acc / total) * f64::from(count)).round() as u32).max(next + 1);
            }
            density.push(match l {
                Light::Sphere(sl) if next > first => (next - first) as f32 / (4.0 * PI * sl.radius * sl.radius),
                _ => 0.0,
            });
        }
        start.push(next);
        let raster = scene.camera.raster(s.width, s.height);
        let (u0, v0) = raster.image_plane(0.0, 0.0);
        let (u1, v1) = raster.image_plane(1.0, 1.0);
        Some(Self {
            start,
            density,
            count: next,
            indices: u32::MAX,
            seed: mix64(s.seed ^ LIGHT_PATH_SALT),
            sampler: s.sampler,
            max_depth: s.max_depth,
            width: s.width,
            height: s.height,
            raster,
            pixel_area: ((u1 - u0) * (v1 - v0)).abs() as f32,
        })
    }

    /// The same light paths, traced for sample indices below `n` only.
    #[must_use]
    pub fn below(mut self, n: u32) -> Self {
        self.indices = n;
        self
    }

    /// Sample indices below this have light paths.
    #[must_use]
    pub fn index_limit(&self) -> u32 {
        self.indices
    }

    /// The indices with light paths in adaptive rounds: [`ROUND_PATHS`] over the paths per
    /// index, within 16..=1024. (On V12, 320x240, at `--noise 0.04`: 64 indices took 2.4x the
    /// time to 1 % of 512-1024, whose pixels stop by 1024 samples, where with 64 some went on
    /// to 16384; `docs/benchmarks.md` §2j.)
    #[must_use]
    pub fn round_indices(&self) -> u32 {
        (ROUND_PATHS / self.count.max(1)).clamp(16, 1024)
    }

    /// The light sending path `k`.
    fn light_of(&self, k: u32) -> usize {
        self.start.partition_point(|&s| s <= k) - 1
    }

    /// 1 / p_cam(x) for a camera ray `d` (unit) from the pinhole that meets a surface of
    /// geometric normal `ng` at distance `t`: d² · A_pixel · cos³θ / |cos_x|.
    #[inline]
    pub(super) fn inverse_camera_density(&self, scene: &Scene, d: Vec3A, ng: Vec3A, t: f32) -> f32 {
        let c = d.dot(scene.camera.forward);
        t * t * self.pixel_area * c * c * c / d.dot(ng).abs()
    }
}

/// One sample index's light paths: the value each pixel they reach gets, by pixel.
#[derive(Clone, Debug, Default)]
pub struct SplatMap {
    pixels: Vec<u32>,
    values: Vec<Vec3A>,
}

impl SplatMap {
    /// Traces the light paths of sample index `index` (in path order, so the sums do not
    /// depend on who builds the map).
    #[must_use]
    pub fn build(scene: &Scene, paths: &LightPaths, index: u32, stats: &mut Stats) -> Self {
        let mut sampler = PixelSampler::new(paths.sampler, paths.seed);
        let mut hits: Vec<(u32, Vec3A)> = Vec::new();
        let cam = &scene.camera;
        for k in 0..paths.count {
            // The stream of index `index` is the sample stream of "pixel" `index` under a salted
            // seed: path k is sample k.
            sampler.start(index, k);
            stats.light_paths += 1;
            let time = if scene.features.motion {
                cam.shutter_open + (cam.shutter_close - cam.shutter_open) * sampler.get_1d()
            } else {
                cam.shutter_open
            };
            let l = paths.light_of(k);
            let mut t = Tracer::new(scene, paths.max_depth, time, stats, &mut sampler);
            if let Some(hit) = t.trace_light_path(paths, l) {
                hits.push(hit);
            }
        }
        // Stable: a pixel's values stay in path order.
        hits.sort_by_key(|h| h.0);
        let mut map = Self::default();
        for (p, v) in hits {
            if map.pixels.last() == Some(&p) {
                *map.values.last_mut().expect("a value per pixel") += v;
            } else {
                map.pixels.push(p);
                map.values.push(v);
            }
        }
        map
    }

    /// The value the map's light paths add to a sample of `pixel`.
    #[inline]
    #[must_use]
    pub fn at(&self, pixel: u32) -> Vec3A {
        self.pixels.binary_search(&pixel).map_or(Vec3A::ZERO, |i| self.values[i])
    }

    /// Pixels the map reaches.
    #[must_use]
    pub fn len(&self) -> usize {
        self.pixels.len()
    }

    /// Whether no path reached the camera.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.pixels.is_empty()
    }
}

impl Tracer<'_> {
    /// One light path from light `l` (numbers from the sampler as started): its pixel and the
    /// value it adds there, if it reaches a diffuse surface the pinhole sees after at least
    /// one delta lobe.
    fn trace_light_path(&mut self, paths: &LightPaths, l: usize) -> Option<(u32, Vec3A)> {
        let scene = self.scene;
        let Light::Sphere(light) = &scene.lights[l] else { return None };
        let n_y = uniform_sphere(self.sampler.get_2d());
        let y = light.center + n_y * light.radius;
        let (v, u) = (self.sampler.get_1d(), self.sampler.get_2d());
        let cones = TargetCones::around(&scene.caustic_targets, y);
        if cones.is_empty() {
            return None;
        }
        let w = cones.sample(v, u);
        if w.dot(n_y) <= 0.0 {
            return None;
        }
        let mut ray = Ray::new(y + n_y * offset_scale(y), w, self.time);
        let mut throughput = light.radiance;
        let mut chain = 0u32;
        loop {
            self.stats.light_path_rays += 1;
            let hit = scene.accel.intersect_ray(&ray, self.stats)?;
            let Owner::Surface(mi) = hit.owner else { return None };
            let m = scene.material_at(mi, &hit, &ray);
            let s = Interaction::new(&scene.accel, &ray, &hit);
            let bsdf = Bsdf::new(&m, &s, ray.d);
            let (pd, pr, pt) = bsdf.lobe_weights();
            if bsdf.diffuse().is_some() {
                return if chain == 0 {
                    None
                } else {
                    self.connect_to_camera(paths, s.p, -ray.d, throughput, (l, y, n_y, w))
                };
            }
            // The camera ray and the segment to the light take two of the path's segments.
            if !passes_chain(&bsdf, pd) || pr + pt <= 0.0 || chain + 2 >= self.max_depth {
                return None;
            }
            let b = self.sample_bounce(&s, &bsdf, (0.0, pr, pt))?;
            throughput *= b.weight;
            ray = b.ray;
            chain += 1;
        }
    }

    /// Connects the diffuse point `p`, which light reaches from direction `wi` with chain
    /// weight `throughput` times the emitted radiance, to the pinhole; `(l, y, n_y, w_y)`: the
    /// light, the point on it, its normal and the direction the path left it in.
    fn connect_to_camera(
        &mut self,
        paths: &LightPaths,
        p: Vec3A,
        wi: Vec3A,
        throughput: Vec3A,
        (l, y, n_y, w_y): (usize, Vec3A, Vec3A, Vec3A),
    ) -> Option<(u32, Vec3A)> {
        let scene = self.scene;
        let cam = &scene.camera;
        let to = p - cam.position;
        let dist = to.length();
        let d = to / dist;
        let fwd = d.dot(cam.forward);
        if !(fwd > 0.0 && dist.is_finite()) {
            return None;
        }
        let (px, py) = paths.raster.to_raster(d.dot(cam.right) / fwd, d.dot(cam.up) / fwd);
        if !(px >= 0.0 && py >= 0.0 && px < paths.width as f32 && py < paths.height as f32) {
            return None;
        }
        let pixel = (py as u32).min(paths.height - 1) * paths.width + (px as u32).min(paths.width - 1);
        // The camera ray through the point must meet it first; its hit is the one the path
        // tracer's camera sample would shade there.
        let ray = Ray::new(cam.position, d, self.time);
        self.stats.light_path_rays += 1;
        let hit = scene.accel.intersect_ray(&ray, self.stats)?;
        let Owner::Surface(mi) = hit.owner else { return None };
        if (hit.surface.t - dist).abs() > 1e-4 * dist {
            return None;
        }
        let m = scene.material_at(mi, &hit, &ray);
        let s = Interaction::new(&scene.accel, &ray, &hit);
        let bsdf = Bsdf::new(&m, &s, ray.d);
        let kd = bsdf.diffuse()?.kd;
        let (cos_g, cos_s) = (wi.dot(s.ng), wi.dot(s.n));
        if cos_g <= 0.0 || cos_s <= 0.0 {
            return None;
        }
        let (pd, pr, pt) = bsdf.lobe_weights();
        let p_path = pd / (pd + pr + pt) * cos_s * FRAC_1_PI;
        let cones = TargetCones::around(&scene.caustic_targets, s.p);
        let p_cone = if cones.is_empty() { 0.0 } else { CAUSTIC_CONNECTIONS as f32 * cones.pdf(wi) };
        let lt = cos_g * paths.inverse_camera_density(scene, d, s.ng, hit.surface.t);
        let q = light_density(scene, paths, l, y, n_y, w_y, lt);
        let v = throughput * kd * (cos_s * FRAC_1_PI / (p_path + p_cone + q));
        v.is_finite().then_some((pixel, v))
    }

    /// The factor den / (den + q) by which light paths take their share of a light `i`
    /// reached by `ray` at `y` (normal `ng`) through delta lobes from the camera ray's diffuse
    /// hit, whose own strategies' densities add up to `den`; `lt` is |cos_x(ω)| / p_cam(x)
    /// there (see the module comment). 1 without light paths.
    #[inline]
    pub(super) fn light_path_share(&self, i: u32, y: Vec3A, ng: Vec3A, ray: &Ray, den: f32, lt: f32) -> f32 {
        match self.light_paths {
            Some(paths) if lt > 0.0 => {
                let q = light_density(self.scene, paths, i as usize, y, ng, -ray.d, lt);
                den / (den + q)
            }
            _ => 1.0,
        }
    }
}

/// q: the density of light `l`'s paths leaving `y` (normal `n_y`) in direction `w_y`, in the
/// measure of the path tracer's direction at the diffuse hit (`lt` = |cos_x| / p_cam there).
#[inline]
fn light_density(scene: &Scene, paths: &LightPaths, l: usize, y: Vec3A, n_y: Vec3A, w_y: Vec3A, lt: f32) -> f32 {
    let n_l = paths.density[l];
    let cos_y = w_y.dot(n_y);
    if n_l <= 0.0 || cos_y <= 0.0 {
        return 0.0;
    }
    n_l * TargetCones::around(&scene.caustic_targets, y).pdf(w_y) * lt / cos_y
}

/// The light paths of one pass of sample indices, traced by whichever render workers need
/// them first (see [`super::pass::PerIndex`]).
pub type SharedSplats = super::pass::PerIndex<SplatMap>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splat_map_sums_by_pixel() {
        let map = SplatMap { pixels: vec![3, 9], values: vec![Vec3A::ONE, Vec3A::splat(2.0)] };
        assert_eq!(map.at(3), Vec3A::ONE);
        assert_eq!(map.at(9), Vec3A::splat(2.0));
        assert_eq!(map.at(4), Vec3A::ZERO);
    }
}
