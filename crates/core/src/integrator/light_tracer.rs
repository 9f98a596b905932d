//! Light tracing of the path tracer's caustics seen by the camera. Per sample index, paths
//! leave the lights towards the mirror and glass objects (`Scene::caustic_targets`),
//! follow delta lobes to the first diffuse surface and connect it to the camera: light →
//! specular+ → diffuse → eye, the paths that camera rays find only when a bounce happens to
//! reach a light through the glass. Each path adds its value to the pixel it projects into
//! ([`SplatMap`], one per sample index like a photon map, traced from the seed and the index
//! alone), and sample i of a pixel adds map i's value there: a sample is still a function of
//! (seed, pixel, index), so images stay bit-identical on any thread count, mergeable, and
//! per-pixel counts (adaptive rounds) still apply.
//!
//! Unbiased by the balance heuristic over two strategies for a path camera → x → S+ → y on a
//! light, at the camera ray's diffuse hit x: the path's own cosine bounce (density p_path in
//! the direction ω leaving x, lobe choice included) and the light paths, whose density in the
//! same measure is
//! q = N_l · p_A(y) · p_dir(y → ω_y) · |cos_x(ω)| / (|cos_y| · p_cam(x))
//! (N_l paths of light l per index; p_A = 1/(4πr²) the density of the point y on the sphere;
//! p_dir that of its direction in the targets' cones from y; p_cam(x) the density of x under
//! the pixel's camera samples, |cos_x(cam)| / (d² · A_pixel · cos³θ) for a camera ray at θ to
//! the view axis; the delta chain maps
//! (x, ω) to (y, ω_y) with dA_x·cos_x·dω = dA_y·cos_y·dω_y). A light path then adds
//! L_e · T · k_d·cos_s/π / (p_path + q), where T is the chain's weight, and the path tracer's
//! bounce counts p_path / (p_path + q). There the light paths take the place of the caustic
//! connections (`caustic`), which deeper diffuse hits still make: with both, the connections
//! removed little more error than they cost (V12, V9, P4, V14 and the held-out glass torus:
//! 1.2-1.55x the error per second without them, `docs/benchmarks.md` §2j). Specular choices and
//! Russian roulette are left out of every density alike, so the weights still sum to one.
//!
//! Point and spot lights send light paths too: no camera path reaches them, so their caustics
//! (which the path tracer alone never renders) count in full, I(ω)·T·k_d·cos_s/π ·
//! p_cam(x)/(N_l·p_dir(ω)·cos_x). Through a thin lens a connection takes a uniform lens point,
//! and p_cam(x) is that of the lens point's ray (the lens density cancels). Only sphere, point
//! and spot lights (others keep the path tracer's strategies), only the path tracer with
//! caustic connections on. Light paths per index: [`PATHS_PER_PIXEL`] times the pixel count;
//! adaptive rounds trace them for the first indices only, fewer per index from
//! [`DECAY_AFTER`] on ([`LightPaths::for_rounds`]).

use super::Tracer;
use super::caustic::{TargetCones, passes_chain};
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
    /// Per scene light, the luminance of its power (0: it sends no paths).
    power: Vec<f64>,
    /// Per scene light, the density of a point on its surface, 1/(4πr²) (0 for delta lights).
    area_density: Vec<f32>,
    /// Paths per index (of the first indices, in adaptive rounds).
    pub count: u32,
    /// Sample indices below this have light paths.
    indices: u32,
    /// Whether indices from [`DECAY_AFTER`] on have fewer paths (adaptive rounds).
    decays: bool,
    seed: u64,
    sampler: SamplerKind,
    max_depth: u32,
    width: u32,
    height: u32,
    raster: Raster,
    /// Area of a pixel on the image plane at unit distance.
    pixel_area: f32,
}

/// In adaptive rounds, index i ≥ this has `count · DECAY_AFTER / (i + 1)` paths: the pixels
/// that take late indices are few, so a late map serves few samples, and the light paths'
/// weight falls with their number where they are fewer.
pub const DECAY_AFTER: u32 = 64;

/// The paths of one index among the lights.
struct Split {
    /// Per scene light, the first path index it sends (ascending; one past the end last).
    start: Vec<u32>,
    /// Per scene light, its paths times the density of a point on its surface: N_l · p_A, the
    /// light's factor in q (0 for lights that send none or are delta lights).
    density: Vec<f32>,
}

impl LightPaths {
    /// The light paths a uniform render of `scene` with `s` traces, or `None`: another
    /// integrator, connections off, no mirror or glass target, no sphere, point or spot light
    /// with power, or a depth that leaves no room for a chain.
    #[must_use]
    pub fn new(scene: &Scene, s: &RenderSettings) -> Option<Self> {
        if s.integrator != IntegratorKind::Path
            || !s.specular_sampling
            || scene.caustic_targets.is_empty()
            || s.max_depth < 3
        {
            return None;
        }
        let lum = |l: &Light| match l {
            Light::Sphere(sl) if sl.radius <= 0.0 => 0.0,
            Light::Sphere(_) | Light::Point(_) | Light::Spot(_) => {
                f64::from(crate::bsdf::luminance(l.power()).max(0.0))
            }
            _ => 0.0,
        };
        let power: Vec<f64> = scene.lights.iter().map(lum).collect();
        let total: f64 = power.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let area_density = scene
            .lights
            .iter()
            .map(|l| match l {
                Light::Sphere(sl) => 1.0 / (4.0 * PI * sl.radius * sl.radius),
                _ => 0.0,
            })
            .collect();
        let lit = power.iter().filter(|&&w| w > 0.0).count() as u32;
        let count = ((f64::from(s.width) * f64::from(s.height) * f64::from(PATHS_PER_PIXEL)).round() as u32).max(lit);
        let raster = scene.camera.raster(s.width, s.height);
        let (u0, v0) = raster.image_plane(0.0, 0.0);
        let (u1, v1) = raster.image_plane(1.0, 1.0);
        Some(Self {
            power,
            area_density,
            count,
            indices: u32::MAX,
            decays: false,
            seed: mix64(s.seed ^ LIGHT_PATH_SALT),
            sampler: s.sampler,
            max_depth: s.max_depth,
            width: s.width,
            height: s.height,
            raster,
            pixel_area: ((u1 - u0) * (v1 - v0)).abs() as f32,
        })
    }

    /// The light paths of adaptive rounds: for the first [`LightPaths::round_indices`]
    /// indices only, fewer from [`DECAY_AFTER`] on.
    #[must_use]
    pub fn for_rounds(mut self) -> Self {
        self.decays = true;
        self.indices = self.round_indices();
        self
    }

    /// Sample indices below this have light paths.
    #[must_use]
    pub fn index_limit(&self) -> u32 {
        self.indices
    }

    /// Paths of sample index `index` (0 at and beyond the limit).
    #[must_use]
    pub fn count_at(&self, index: u32) -> u32 {
        if index >= self.indices {
            0
        } else if !self.decays || index < DECAY_AFTER {
            self.count
        } else {
            let lit = self.power.iter().filter(|&&w| w > 0.0).count() as u64;
            (u64::from(self.count) * u64::from(DECAY_AFTER) / (u64::from(index) + 1)).max(lit) as u32
        }
    }

    /// The indices with light paths in adaptive rounds: as many as keep their paths within
    /// [`ROUND_PATHS`], at least 16 and at most 4096. (On V12, 320x240, at `--noise 0.04`:
    /// 64 indices of full maps took 2.4x the time to 1 % of 512-1024, whose pixels stop by
    /// 1024 samples where with 64 some went on to 16384; `docs/benchmarks.md` §2j.)
    #[must_use]
    pub fn round_indices(&self) -> u32 {
        let rounds = Self { decays: true, indices: u32::MAX, ..self.clone() };
        let mut total = 0u64;
        let mut n = 0;
        while n < 4096 {
            total += u64::from(rounds.count_at(n));
            if total > u64::from(ROUND_PATHS) {
                break;
            }
            n += 1;
        }
        n.max(16)
    }

    /// How `count` paths divide among the lights (see [`Split::new`]).
    fn split(&self, count: u32) -> Split {
        Split::new(&self.power, &self.area_density, count)
    }

    /// 1 / p_cam(x) for a camera ray `d` (unit) from the pinhole, or from a lens point given
    /// that point, that meets a surface of geometric normal `ng` at distance `t`:
    /// d² · A_pixel · cos³θ / |cos_x| (finite: at a grazing hit the light paths take all of
    /// the weight, and give a value of about 0).
    #[inline]
    pub(super) fn inverse_camera_density(&self, scene: &Scene, d: Vec3A, ng: Vec3A, t: f32) -> f32 {
        let c = d.dot(scene.camera.forward);
        (t * t * self.pixel_area * c * c * c / d.dot(ng).abs()).min(f32::MAX)
    }
}

impl Split {
    /// `count` paths among lights of power `power` (luminance) and surface densities
    /// `area_density`: in proportion to power, at least one per lit light (as photons).
    fn new(power: &[f64], area_density: &[f32], count: u32) -> Self {
        let total: f64 = power.iter().sum();
        let (mut start, mut density) = (Vec::with_capacity(power.len() + 1), Vec::with_capacity(power.len()));
        let (mut next, mut acc) = (0u32, 0.0f64);
        for (&w, &a) in power.iter().zip(area_density) {
            start.push(next);
            let first = next;
            if w > 0.0 {
                acc += w;
                next = (((acc / total) * f64::from(count)).round() as u32).max(next + 1);
            }
            density.push((next - first) as f32 * a);
        }
        start.push(next);
        Self { start, density }
    }

    /// The light sending path `k`.
    fn light_of(&self, k: u32) -> usize {
        self.start.partition_point(|&s| s <= k) - 1
    }

    /// Paths light `l` sends.
    fn paths_of(&self, l: usize) -> u32 {
        self.start[l + 1] - self.start[l]
    }
}

/// One sample index's light paths: the value each pixel they reach gets, by pixel.
#[derive(Clone, Debug, Default)]
pub struct SplatMap {
    pixels: Vec<u32>,
    values: Vec<Vec3A>,
    /// Per scene light, N_l · p_A of this index (see [`Split`]).
    density: Vec<f32>,
}

impl SplatMap {
    /// Traces the light paths of sample index `index` (in path order, so the sums do not
    /// depend on who builds the map).
    #[must_use]
    pub fn build(scene: &Scene, paths: &LightPaths, index: u32, stats: &mut Stats) -> Self {
        let split = paths.split(paths.count_at(index));
        let mut sampler = PixelSampler::new(paths.sampler, paths.seed);
        let mut hits: Vec<(u32, Vec3A)> = Vec::new();
        let cam = &scene.camera;
        for k in 0..split.start.last().copied().unwrap_or(0) {
            // The stream of index `index` is the sample stream of "pixel" `index` under a salted
            // seed: path k is sample k.
            sampler.start(index, k);
            stats.light_paths += 1;
            let time = if scene.features.motion {
                cam.shutter_open + (cam.shutter_close - cam.shutter_open) * sampler.get_1d()
            } else {
                cam.shutter_open
            };
            let l = split.light_of(k);
            let mut t = Tracer::new(scene, paths.max_depth, time, stats, &mut sampler);
            if let Some(hit) = t.trace_light_path(paths, &split, l) {
                hits.push(hit);
            }
        }
        // Stable: a pixel's values stay in path order.
        hits.sort_by_key(|h| h.0);
        let mut map = Self { density: split.density, ..Self::default() };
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
}

impl Tracer<'_> {
    /// One light path from light `l` (numbers from the sampler as started): its pixel and the
    /// value it adds there, if it reaches a diffuse surface the camera sees after at least
    /// one delta lobe.
    fn trace_light_path(&mut self, paths: &LightPaths, split: &Split, l: usize) -> Option<(u32, Vec3A)> {
        let scene = self.scene;
        let (origin, mut ray, mut throughput) = match &scene.lights[l] {
            Light::Sphere(light) => {
                let n_y = uniform_sphere(self.sampler.get_2d());
                let y = light.center + n_y * light.radius;
                let w = aim(scene, y, self.sampler.get_1d(), self.sampler.get_2d())?.0;
                if w.dot(n_y) <= 0.0 {
                    return None;
                }
                let ray = Ray::new(y + n_y * offset_scale(y), w, self.time);
                (Origin::Area { l, y, n_y, w }, ray, light.radiance)
            }
            // Delta lights: I(ω) / (N_l · p_dir(ω)), which no camera path can reach.
            Light::Point(light) => {
                let (w, p_dir) = aim(scene, light.position, self.sampler.get_1d(), self.sampler.get_2d())?;
                let weight = light.intensity / (split.paths_of(l) as f32 * p_dir);
                (Origin::Delta, Ray::new(light.position, w, self.time), weight)
            }
            Light::Spot(light) => {
                let (w, p_dir) = aim(scene, light.position, self.sampler.get_1d(), self.sampler.get_2d())?;
                let f = light.falloff(w.dot(light.direction));
                if f <= 0.0 {
                    return None;
                }
                let weight = light.intensity * (f / (split.paths_of(l) as f32 * p_dir));
                (Origin::Delta, Ray::new(light.position, w, self.time), weight)
            }
            _ => return None,
        };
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
                    self.connect_to_camera(paths, &split.density, s.p, -ray.d, throughput, &origin)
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

    /// Connects the diffuse point `p`, which light reaches from direction `wi` with weight
    /// `throughput` (the emitted radiance times the chain's weight, for a delta light already
    /// over its density), to the camera.
    fn connect_to_camera(
        &mut self,
        paths: &LightPaths,
        density: &[f32],
        p: Vec3A,
        wi: Vec3A,
        throughput: Vec3A,
        origin: &Origin,
    ) -> Option<(u32, Vec3A)> {
        let scene = self.scene;
        let cam = &scene.camera;
        // Through a lens, a uniform point of the aperture: the camera samples' lens points have
        // that density too, so it leaves the weights, and p_cam(x) given the lens point has the
        // pinhole's form along the ray from it.
        let lens = if cam.has_lens() {
            let l = cam.lens_point(self.sampler.get_2d()) * cam.aperture_radius;
            l.x * cam.right + l.y * cam.up
        } else {
            Vec3A::ZERO
        };
        let o = cam.position + lens;
        let to = p - o;
        let dist = to.length();
        let d = to / dist;
        let fwd = d.dot(cam.forward);
        if !(fwd > 0.0 && dist.is_finite()) {
            return None;
        }
        // The image point whose focal point the ray from the lens point through `p` passes.
        let (u, v) = if cam.has_lens() {
            let f = cam.focus_distance;
            (lens.dot(cam.right) / f + d.dot(cam.right) / fwd, lens.dot(cam.up) / f + d.dot(cam.up) / fwd)
        } else {
            (d.dot(cam.right) / fwd, d.dot(cam.up) / fwd)
        };
        let (px, py) = paths.raster.to_raster(u, v);
        if !(px >= 0.0 && py >= 0.0 && px < paths.width as f32 && py < paths.height as f32) {
            return None;
        }
        let pixel = (py as u32).min(paths.height - 1) * paths.width + (px as u32).min(paths.width - 1);
        // The camera ray through the point must meet it first; its hit is the one the path
        // tracer's camera sample would shade there.
        let ray = Ray::new(o, d, self.time);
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
        let inv_p_cam = paths.inverse_camera_density(scene, d, s.ng, hit.surface.t);
        let v = match *origin {
            // β·f·(cos_s/cos_g)·p_cam: the light's flux arrives in the measure cos_g·dω·dA.
            Origin::Delta => throughput * kd * (cos_s * FRAC_1_PI / (cos_g * inv_p_cam)),
            Origin::Area { l, y, n_y, w } => {
                let (pd, pr, pt) = bsdf.lobe_weights();
                let p_path = pd / (pd + pr + pt) * cos_s * FRAC_1_PI;
                let q = light_density(scene, density[l], y, n_y, w, cos_g * inv_p_cam);
                throughput * kd * (cos_s * FRAC_1_PI / (p_path + q))
            }
        };
        v.is_finite().then_some((pixel, v))
    }

    /// The factor den / (den + q) by which light paths take their share of a light `i`
    /// reached by `ray` at `y` (normal `ng`) through delta lobes from the camera ray's diffuse
    /// hit, whose own strategies' densities add up to `den`; `lt` is |cos_x(ω)| / p_cam(x)
    /// there (see the module comment). 1 without light paths.
    #[inline]
    pub(super) fn light_path_share(&self, i: u32, y: Vec3A, ng: Vec3A, ray: &Ray, den: f32, lt: f32) -> f32 {
        match self.light_paths {
            Some((_, map)) if lt > 0.0 => {
                let q = light_density(self.scene, map.density[i as usize], y, ng, -ray.d, lt);
                den / (den + q)
            }
            _ => 1.0,
        }
    }
}

/// Where a light path started, for its value at the camera.
enum Origin {
    /// Point `y` (normal `n_y`) of sphere light `l`, left in direction `w`: weighed against the
    /// path tracer's strategies.
    Area { l: usize, y: Vec3A, n_y: Vec3A, w: Vec3A },
    /// A point or spot light, which only light paths find through delta lobes: in full.
    Delta,
}

/// A direction from `p` uniform in the cones of the caustic targets it is outside of (`v`
/// picks the cone, `u` the direction) and its density; `None` inside all of them.
#[inline]
fn aim(scene: &Scene, p: Vec3A, v: f32, u: glam::Vec2) -> Option<(Vec3A, f32)> {
    let cones = TargetCones::around(&scene.caustic_targets, p);
    if cones.is_empty() {
        return None;
    }
    let w = cones.sample(v, u);
    Some((w, cones.pdf(w)))
}

/// q: the density of the paths of a light with factor `n_l` (N_l · p_A) leaving `y` (normal
/// `n_y`) in direction `w_y`, in the measure of the path tracer's direction at the diffuse hit
/// (`lt` = |cos_x| / p_cam there).
#[inline]
fn light_density(scene: &Scene, n_l: f32, y: Vec3A, n_y: Vec3A, w_y: Vec3A, lt: f32) -> f32 {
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
    fn paths_divide_by_power_with_one_at_least_per_lit_light() {
        let split = Split::new(&[3.0, 0.0, 1.0, 1e-9], &[0.5, 0.0, 2.0, 1.0], 100);
        assert_eq!(split.start, vec![0, 75, 75, 100, 101]);
        assert_eq!((0..4).map(|l| split.paths_of(l)).collect::<Vec<_>>(), vec![75, 0, 25, 1]);
        assert_eq!(split.density, vec![37.5, 0.0, 50.0, 1.0]);
        assert_eq!((split.light_of(0), split.light_of(74), split.light_of(75), split.light_of(100)), (0, 0, 2, 3));
    }

    #[test]
    fn splat_map_sums_by_pixel() {
        let map = SplatMap { pixels: vec![3, 9], values: vec![Vec3A::ONE, Vec3A::splat(2.0)], density: Vec::new() };
        assert_eq!(map.at(3), Vec3A::ONE);
        assert_eq!(map.at(9), Vec3A::splat(2.0));
        assert_eq!(map.at(4), Vec3A::ZERO);
    }
}
