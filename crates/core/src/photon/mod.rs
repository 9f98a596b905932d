//! Progressive photon mapping for caustics and indirect diffuse light.
//!
//! The method is Knaus and Zwicker's probabilistic formulation of progressive photon mapping
//! ("Progressive photon mapping: a probabilistic approach", TOG 2011): iteration `i` traces an
//! independent photon map and renders with a radius that shrinks as
//! `r_{i+1}² = r_i² · (i + α) / (i + 1)` (i from 1); the average of the iteration images
//! converges to the solution of the rendering equation (bias and variance both vanish).
//!
//! Penumbra pairs **camera sample index `i` with photon map `i`**: every sample `i` of every
//! pixel is shaded with map `i` and radius `r_i`, and map `i` is a pure function of
//! (seed, i, photon index). A sample's value therefore depends only on (seed, pixel, sample
//! index), exactly as for the other integrators, so images stay bit-identical across thread
//! counts, passes and sample-range splits, and a film of samples `0..n` is the KZ average of
//! `n` iterations.
//!
//! Photons leave the lights (sphere lights from a uniform point with a cosine-distributed
//! direction, point lights in a uniform direction, spot lights in proportion to their falloff,
//! directional lights and environment maps from a disk as wide as the scene's bounding sphere);
//! each light gets a share of the photons proportional to its power's luminance, and each of
//! its photons carries `Φ_light / N_light` (an environment map's, that luminance in its
//! direction's colour), so the emitted photons sum to the lights' power: exactly, or, with an
//! environment map, in expectation. They scatter with the same choice
//! and lobes as the path tracer ([`crate::integrator`]), and are stored at every diffuse surface
//! they reach (only caustic photons, `L S+ D`, when indirect light is off).
//!
//! The camera side is Cook's distributed ray tracer; at each diffuse hit `x` it splits the
//! light as Jensen does ("Global illumination using photon maps", 1996):
//! * direct light: shadow rays, as in `distributed`;
//! * caustics (`L S+ x`): the density estimate `k_d/π · Σ Φ_p / (π r²)` over caustic photons
//!   within `r` of `x`;
//! * indirect light (a diffuse event before `x`): one final-gather ray from `x`, cosine
//!   distributed, followed through specular, glossy and translucent surfaces to a diffuse `y`,
//!   where the density estimate of every photon (direct ones too) gives the light leaving `y`.
//!
//! Each photon counts only if it is on the same side of the surface and if its segments and
//! the camera's stay within `max_depth`, so the sum of light paths is truncated exactly where
//! the path tracer truncates it, and both integrators converge to the same image.

pub mod grid;

use crate::integrator::Tracer;
use crate::sampling::{PixelSampler, SamplerKind, mix64};
use crate::scene::{IntegratorKind, Scene};
use crate::settings::RenderSettings;
use crate::shape::Shape;
use crate::stats::Stats;
use glam::{Vec3, Vec3A};
use grid::HashGrid;
use std::f32::consts::PI;

/// Default KZ shrinking parameter α (Knaus and Zwicker use 2/3; larger keeps more photons per
/// estimate, smaller reduces bias faster).
pub const DEFAULT_ALPHA: f32 = 2.0 / 3.0;

/// Default initial radius as a fraction of the scene's size ([`scene_size`]).
pub const DEFAULT_RADIUS_FRACTION: f32 = 0.005;

/// Final-gather lookups use this multiple of the radius: their blur is averaged over the
/// gather directions and never seen directly, and four times the photons per estimate make
/// gathers far less noisy. (It shrinks with the radius, so the estimate stays consistent.)
pub const GATHER_RADIUS_SCALE: f32 = 2.0;

/// Salt that separates photon random numbers from camera samples of the same seed.
const PHOTON_SALT: u64 = 0x7068_6f74_6f6e_5f31; // "photon_1"

/// Photons traced per work unit when one map is built on several threads.
const CHUNK: u32 = 4096;

/// A photon stored on a diffuse surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Photon {
    /// Where it landed.
    pub p: Vec3,
    /// Shading normal on the side it arrived from.
    pub n: Vec3,
    /// Flux it carries (W per channel).
    pub power: Vec3,
    /// Path segments from the light to here (1 = straight from the light).
    pub segments: u16,
    /// Whether every scattering event before landing was specular, glossy or translucent
    /// (a caustic photon, `L S+ D`, when `segments >= 2`).
    pub caustic: bool,
}

/// Everything that decides the photon maps of a render, resolved from the scene and settings.
#[derive(Clone, Debug, PartialEq)]
pub struct PhotonSetup {
    /// Photons emitted per map (per camera sample index).
    pub count: u32,
    /// Radius of map 0 in world units.
    pub radius: f32,
    /// KZ shrinking parameter α in (0, 1).
    pub alpha: f32,
    /// Store photons that bounced off diffuse surfaces too (indirect light), not only caustics.
    pub indirect: bool,
    /// Per light, the first photon index it emits (ascending; lights without power get none).
    light_start: Vec<u32>,
    seed: u64,
    sampler: SamplerKind,
    max_depth: u32,
}

/// Diagonal of the bounds of the scene's bounded primitives and lights (infinite planes left
/// out), or the camera's distance to what it looks at when nothing is bounded.
#[must_use]
pub fn scene_extent(scene: &Scene) -> f32 {
    let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
    let mut add = |a: Vec3A, b: Vec3A| {
        lo = lo.min(a);
        hi = hi.max(b);
    };
    for p in scene.accel.primitives() {
        match p.shape {
            Shape::Sphere { center, radius } => add(center - Vec3A::splat(radius), center + Vec3A::splat(radius)),
            Shape::Quad { corner, edge_u, edge_v, .. } => {
                for q in [corner, corner + edge_u, corner + edge_v, corner + edge_u + edge_v] {
                    add(q, q);
                }
            }
            Shape::Triangle { v0, e1, e2, .. } => {
                for q in [v0, v0 + e1, v0 + e2] {
                    add(q, q);
                }
            }
            Shape::Instance { lo, hi, .. } => add(lo, hi),
        }
    }
    for l in &scene.lights {
        let (a, b) = l.bounds();
        add(a, b);
    }
    let d = (hi - lo).length();
    if d.is_finite() && d > 0.0 {
        d
    } else {
        let c = &scene.desc.camera;
        (Vec3A::from_array(c.look_at) - Vec3A::from_array(c.position)).length().max(1e-3)
    }
}

/// The size photon radii are measured against: the smaller of the diagonal of the bounded
/// geometry ([`scene_extent`]) and the diagonal of the view at the distance the camera looks
/// at (a huge ground quad must not blur the caustic of a small ball in the middle of the view).
#[must_use]
pub fn scene_size(scene: &Scene, aspect: f32) -> f32 {
    let c = &scene.desc.camera;
    let d = (Vec3A::from_array(c.look_at) - Vec3A::from_array(c.position)).length();
    let h = 2.0 * d * scene.camera.tan_half_vfov;
    let view = h * (1.0 + aspect * aspect).sqrt();
    let extent = scene_extent(scene);
    if view.is_finite() && view > 0.0 { extent.min(view) } else { extent }
}

/// The materials some primitive or plane uses (model files may bring materials of their own).
fn used_materials(scene: &Scene) -> Vec<&crate::material::Material> {
    let mut used = vec![false; scene.materials.len()];
    let (_, blases) = scene.accel.instances();
    let placed = blases.iter().flat_map(|b| b.primitives());
    for p in scene.accel.primitives().iter().chain(placed) {
        if let crate::accel::Owner::Surface(m) = p.owner {
            used[m as usize] = true;
        }
    }
    for pl in scene.accel.planes() {
        used[pl.material as usize] = true;
    }
    scene.materials.iter().zip(used).filter_map(|(m, u)| u.then_some(m)).collect()
}

/// Whether light can reach a diffuse surface after a specular, glossy or translucent one: some
/// light has power, and among the materials in use some is diffuse and some reflects or
/// transmits (a conservative test: it does not ask whether the surfaces see each other).
#[must_use]
pub fn has_caustic_paths(scene: &Scene) -> bool {
    let used = used_materials(scene);
    scene.lights.iter().any(|l| l.power().max_element() > 0.0)
        && used.iter().any(|m| m.is_diffuse())
        && used.iter().any(|m| m.is_specular())
}

/// Whether light can reach a diffuse surface after another diffuse one.
#[must_use]
pub fn has_indirect_paths(scene: &Scene) -> bool {
    scene.lights.iter().any(|l| l.power().max_element() > 0.0) && used_materials(scene).iter().any(|m| m.is_diffuse())
}

/// Default photons per map for a `width × height` image: half the pixel count, within
/// 2^14..=2^18, so tracing a map costs a fraction of one camera sample per pixel.
#[must_use]
pub fn default_photon_count(width: u32, height: u32) -> u32 {
    ((u64::from(width) * u64::from(height) / 2).clamp(1 << 14, 1 << 18)) as u32
}

fn luminance(c: Vec3A) -> f32 {
    c.dot(Vec3A::new(0.2126, 0.7152, 0.0722))
}

impl PhotonSetup {
    /// The photon maps a render of `scene` with `s` needs, or `None` when it needs none: another
    /// integrator, zero photons, or no light path that a photon map would add (no caustic paths,
    /// and indirect light off or impossible).
    #[must_use]
    pub fn new(scene: &Scene, s: &RenderSettings) -> Option<Self> {
        if s.integrator != IntegratorKind::Photon {
            return None;
        }
        let r = &s.photons;
        let indirect = r.indirect && has_indirect_paths(scene);
        if !indirect && !has_caustic_paths(scene) {
            return None;
        }
        // The camera ray and one scattering event take two segments: no photon path fits.
        if s.max_depth < 3 {
            return None;
        }
        let count = r.count.unwrap_or_else(|| default_photon_count(s.width, s.height));
        if count == 0 {
            return None;
        }
        let aspect = s.width as f32 / s.height.max(1) as f32;
        let radius = r.radius.unwrap_or_else(|| DEFAULT_RADIUS_FRACTION * scene_size(scene, aspect));
        let alpha = r.alpha.unwrap_or(DEFAULT_ALPHA);
        // Photons per light in proportion to power (luminance), at least one per lit light;
        // fixed counts instead of a random choice make the emitted power exact.
        let lum: Vec<f64> = scene.lights.iter().map(|l| f64::from(luminance(l.power()).max(0.0))).collect();
        let total: f64 = lum.iter().sum();
        let mut light_start = Vec::with_capacity(lum.len() + 1);
        let mut next = 0u32;
        let mut acc = 0.0f64;
        for &w in &lum {
            light_start.push(next);
            if w > 0.0 {
                acc += w;
                let end = ((acc / total) * f64::from(count)).round() as u32;
                next = end.max(next + 1);
            }
        }
        light_start.push(next);
        Some(Self {
            count: next,
            radius,
            alpha,
            indirect,
            light_start,
            seed: mix64(s.seed ^ PHOTON_SALT),
            sampler: s.sampler,
            max_depth: s.max_depth,
        })
    }

    /// Radius used with camera sample index `index` (map `index`):
    /// `r_{i+1}² = r_i² (i + α)/(i + 1)` with `i = index + 1` counted from 1.
    #[must_use]
    pub fn radius_at(&self, index: u32) -> f32 {
        radius_at(self.radius, self.alpha, index)
    }

    /// The light emitting photon `k` and the number of photons that light emits.
    fn light_of(&self, k: u32) -> (usize, u32) {
        let l = self.light_start.partition_point(|&s| s <= k) - 1;
        (l, self.light_start[l + 1] - self.light_start[l])
    }
}

/// KZ radius after `index` shrinking steps from `r1`.
#[must_use]
pub fn radius_at(r1: f32, alpha: f32, index: u32) -> f32 {
    let alpha = f64::from(alpha);
    let mut r2 = f64::from(r1) * f64::from(r1);
    for i in 1..=index {
        r2 *= (f64::from(i) + alpha) / (f64::from(i) + 1.0);
    }
    r2.sqrt() as f32
}

/// One photon map: the photons of one camera sample index and their lookup grids.
#[derive(Clone, Debug, Default)]
pub struct PhotonMap {
    /// Every stored photon, sorted by grid bucket (photon-index order within a bucket).
    pub photons: Vec<Photon>,
    /// The caustic photons (`L S+ D`), sorted by their own grid's bucket: the lookup at every
    /// camera hit walks only these.
    pub caustics: Vec<Photon>,
    /// Lookup radius of the caustic estimate (seen directly).
    pub radius: f32,
    /// Lookup radius at final-gather points ([`GATHER_RADIUS_SCALE`] × `radius`).
    pub gather_radius: f32,
    /// Total power emitted by the photons of this map (W per channel, summed in f64).
    pub emitted: [f64; 3],
    /// Photons emitted.
    pub emitted_count: u32,
    /// Whether the map holds every photon for final gathering of indirect light (else only
    /// caustic photons).
    pub indirect: bool,
    grid: HashGrid,
    caustic_grid: HashGrid,
}

impl PhotonMap {
    /// Traces map `index` of `setup` on `threads` threads (the result does not depend on them).
    #[must_use]
    pub fn build(scene: &Scene, setup: &PhotonSetup, index: u32, threads: usize, stats: &mut Stats) -> Self {
        let chunks = setup.count.div_ceil(CHUNK) as usize;
        let trace_chunk = |c: usize, stats: &mut Stats| {
            let mut out = Vec::new();
            let mut emitted = [0f64; 3];
            let mut sampler = PixelSampler::new(setup.sampler, setup.seed);
            let k0 = c as u32 * CHUNK;
            for k in k0..(k0 + CHUNK).min(setup.count) {
                let e = trace_one(scene, setup, &mut sampler, index, k, &mut out, stats);
                for (acc, v) in emitted.iter_mut().zip(e.to_array()) {
                    *acc += f64::from(v);
                }
            }
            (out, emitted)
        };
        let results: Vec<(Vec<Photon>, [f64; 3])> = if threads <= 1 || chunks <= 1 {
            (0..chunks).map(|c| trace_chunk(c, stats)).collect()
        } else {
            let next = std::sync::atomic::AtomicUsize::new(0);
            let slots: Vec<std::sync::Mutex<Option<(Vec<Photon>, [f64; 3])>>> =
                (0..chunks).map(|_| std::sync::Mutex::new(None)).collect();
            let total = std::sync::Mutex::new(Stats::default());
            std::thread::scope(|sc| {
                for _ in 0..threads.min(chunks) {
                    sc.spawn(|| {
                        let mut st = Stats::default();
                        loop {
                            let c = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            if c >= chunks {
                                break;
                            }
                            *slots[c].lock().expect("slot") = Some(trace_chunk(c, &mut st));
                        }
                        *total.lock().expect("stats") += st;
                    });
                }
            });
            *stats += total.into_inner().expect("stats");
            slots.into_iter().map(|s| s.into_inner().expect("slot").expect("chunk traced")).collect()
        };
        let mut photons = Vec::with_capacity(results.iter().map(|r| r.0.len()).sum());
        let mut emitted = [0f64; 3];
        for (p, e) in results {
            photons.extend(p);
            for c in 0..3 {
                emitted[c] += e[c];
            }
        }
        let radius = setup.radius_at(index);
        let mut caustics: Vec<Photon> = photons.iter().filter(|p| p.caustic && p.segments >= 2).copied().collect();
        let caustic_grid = HashGrid::build_sorted(&mut caustics, |p| Vec3A::from(p.p), radius);
        let gather_radius = radius * GATHER_RADIUS_SCALE;
        let grid = if setup.indirect {
            HashGrid::build_sorted(&mut photons, |p| Vec3A::from(p.p), gather_radius)
        } else {
            HashGrid::default()
        };
        Self {
            photons,
            caustics,
            radius,
            gather_radius,
            emitted,
            emitted_count: setup.count,
            indirect: setup.indirect,
            grid,
            caustic_grid,
        }
    }

    /// Reflected radiance of a diffuse surface at `p` (normal `n`, facing the viewer) divided by
    /// k_d, from photons of at most `max_segments` segments: (1/π)·Σ Φ / (π r²) (Jensen 1996,
    /// with a constant kernel). `caustics` selects the caustic photons (`L S+ D`) only;
    /// otherwise every photon counts, direct ones included (the final-gather estimate).
    #[inline]
    #[must_use]
    pub fn radiance_over_kd(&self, p: Vec3A, n: Vec3A, max_segments: u32, caustics: bool) -> Vec3A {
        let (grid, photons, min_segments) =
            if caustics { (&self.caustic_grid, &self.caustics, 2) } else { (&self.grid, &self.photons, 1) };
        if grid.is_empty() || max_segments < min_segments {
            return Vec3A::ZERO;
        }
        let r = if caustics { self.radius } else { self.gather_radius };
        let r2 = r * r;
        let mut sum = Vec3A::ZERO;
        grid.for_each_candidate(p, |i| {
            let ph = &photons[i];
            if Vec3A::from(ph.p).distance_squared(p) < r2
                && Vec3A::from(ph.n).dot(n) > 0.0
                && u32::from(ph.segments) <= max_segments
            {
                sum += Vec3A::from(ph.power);
            }
        });
        sum * (1.0 / (PI * PI * r2))
    }
}

/// Emits photon `k` of map `index` and traces it, appending what it stores to `out`; returns
/// the flux it was emitted with.
fn trace_one(
    scene: &Scene,
    setup: &PhotonSetup,
    sampler: &mut PixelSampler,
    index: u32,
    k: u32,
    out: &mut Vec<Photon>,
    stats: &mut Stats,
) -> Vec3A {
    // The photon stream of map `index` is the sample stream of "pixel" `index` under a salted
    // seed: photon k is sample k, so maps are pure functions of (seed, index, k).
    sampler.start(index, k);
    stats.photons += 1;
    let cam = &scene.camera;
    let time = if scene.features.motion {
        cam.shutter_open + (cam.shutter_close - cam.shutter_open) * sampler.get_1d()
    } else {
        cam.shutter_open
    };
    let (l, n_l) = setup.light_of(k);
    let light = &scene.lights[l];
    let power = light.power() / n_l as f32;
    let mut tracer = Tracer::new(scene, setup.max_depth, time, stats, sampler);
    tracer.trace_photon(light, power, setup.indirect, out)
}

/// Photon maps of one pass, built by whichever render workers need them first (see
/// [`crate::integrator::pass::PerIndex`]).
pub type SharedMaps = crate::integrator::pass::PerIndex<PhotonMap>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_follows_the_kz_recurrence() {
        assert_eq!(radius_at(2.0, 0.5, 0), 2.0);
        let r1 = radius_at(2.0, 0.5, 1);
        assert!((r1 * r1 - 4.0 * 1.5 / 2.0).abs() < 1e-5);
        // r_i² ~ i^(α-1): the radius keeps shrinking, ever more slowly.
        let (a, b) = (radius_at(1.0, 2.0 / 3.0, 100), radius_at(1.0, 2.0 / 3.0, 10_000));
        assert!(b < a && a < 1.0);
        let slope = (f64::from(b).ln() - f64::from(a).ln()) * 2.0 / (100f64.ln());
        assert!((slope - (2.0 / 3.0 - 1.0)).abs() < 0.01, "{slope}");
    }
}
