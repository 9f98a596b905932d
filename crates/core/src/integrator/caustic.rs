//! Caustic connections of the path tracer. At a diffuse vertex, besides the path's own cosine
//! bounce, [`CAUSTIC_CONNECTIONS`] directions are drawn in the cones of the bounding spheres of
//! the scene's mirror and glass objects (`Scene::caustic_targets`) and followed through mirrors
//! and clear glass only; a connection scores where its chain reaches a light, and stops at the
//! first surface that is not a delta lobe. Caustic
//! paths (light ← glass or mirror ← diffuse) are what cosine sampling rarely finds; a connection
//! finds them at the price of a few ray casts, without the next-event estimates and bounces a
//! full path pays for. At the camera ray's hit of a sample index with light paths none are
//! made: the light paths find those caustics ([`super::light_tracer`]).
//!
//! Unbiased by the balance heuristic over the two strategies (multi-sample MIS): a light seen
//! through a delta chain after the path's own diffuse bounce counts with weight
//! p_path / (p_path + n·p_cone), each of the n connections with f / (p_path + n·p_cone), where
//! p_path is the density of the path's bounce (lobe choice times cos/π) and p_cone that of the
//! cones. Whatever else a direction leads to (a diffuse surface, an emissive mesh, the
//! background) stays the path's alone, with weight 1.

use super::Tracer;
use crate::accel::Owner;
use crate::bsdf::Bsdf;
use crate::interaction::{Interaction, Ray};
use crate::math::Frame;
use crate::sampling::warp::Cone;
use glam::{Vec2, Vec3A};
use std::borrow::Cow;
use std::f32::consts::FRAC_1_PI;

/// Connections per diffuse vertex. One gave the best error per second: against none (and the
/// cosine-and-cone mixture diffuse bounces had before), 2.1x on the kit's P4, 2.2x and 1.6x on
/// the caustic variants V6 and V9; two connections 1.0-1.1x of one on P4 and V9, 0.9x on V6
/// (`docs/benchmarks.md` §2d).
pub(super) const CAUSTIC_CONNECTIONS: u32 = 1;

/// Diffuse vertices whose path weight (luminance of the throughput from the camera) is at
/// least this make connections. Lighter hits, such as the floor seen in a glass's reflection
/// (Fresnel weight about 0.04), still see caustics: at 0.1, P4 gave 0.78x and V6 0.74x the
/// error per second of 0.03 (three seeds each); below 0.03 nothing more is gained.
pub(super) const CAUSTIC_WEIGHT: f32 = 0.03;

impl Tracer<'_> {
    /// Light reaching the diffuse vertex `s` through delta chains, by [`CAUSTIC_CONNECTIONS`]
    /// directions drawn in `cones` (not empty), per unit of path throughput: `kd` is the
    /// diffuse weight, `p_lobe` the probability that the path's own bounce takes the diffuse
    /// lobe, `depth` the segment that reached `s`. `LOOKUPS`: the scene's `hit_lookups`.
    pub(super) fn caustic_connections<const LOOKUPS: bool>(
        &mut self,
        s: &Interaction,
        kd: Vec3A,
        p_lobe: f32,
        depth: u32,
        cones: &TargetCones,
    ) -> Vec3A {
        let scene = self.scene;
        let n = CAUSTIC_CONNECTIONS as f32;
        let mut l = Vec3A::ZERO;
        for _ in 0..CAUSTIC_CONNECTIONS {
            let v = self.sampler.get_1d();
            let wi = cones.sample(v, self.sampler.get_2d());
            let cos = wi.dot(s.n);
            if cos <= 0.0 || wi.dot(s.ng) <= 0.0 {
                continue;
            }
            let p_cone = cones.pdf(wi);
            let mut beta = kd * (cos * FRAC_1_PI / (p_lobe * cos * FRAC_1_PI + n * p_cone));
            let mut ray = s.spawn_above(wi, self.time);
            let mut segment = depth + 1;
            let mut through_delta = false;
            self.stats.secondary_rays += 1;
            while let Some(hit) = scene.accel.intersect_ray(&ray, self.stats) {
                let m = match hit.owner {
                    Owner::Light(i) => {
                        if through_delta && ray.d.dot(hit.surface.ng) < 0.0 {
                            l += beta * scene.lights[i as usize].radiance();
                        }
                        break;
                    }
                    Owner::Surface(m) if !LOOKUPS => Cow::Borrowed(&scene.materials[m as usize]),
                    Owner::Surface(m) => scene.material_at(m, &hit, &ray),
                };
                if segment >= self.max_depth {
                    break;
                }
                let si = Interaction::new(&scene.accel, &ray, &hit);
                let bsdf = Bsdf::new(&m, &si, ray.d);
                let (pd, pr, pt) = bsdf.lobe_weights();
                if !passes_chain(&bsdf, pd) || pr + pt <= 0.0 {
                    break;
                }
                let Some(b) = self.sample_bounce(&si, &bsdf, (0.0, pr, pt)) else { break };
                beta *= b.weight;
                ray = b.ray;
                segment += 1;
                through_delta = true;
                self.stats.secondary_rays += 1;
            }
        }
        l
    }
}

/// How a light reached through delta lobes after the path's last diffuse bounce counts: the
/// share of the bounce's own strategy against the connections made there (`weight`: 1 when
/// none were made), and at the camera ray's diffuse hit of a sample index with light paths
/// (where no connections are made), what their share needs (see [`super::light_tracer`]):
/// `den`, the density of the bounce in its direction ω, and `lt` = |cos_x(ω)| / p_cam(x) (0:
/// no light paths).
#[derive(Clone, Copy, Debug)]
pub(super) struct ChainShare {
    pub weight: f32,
    pub den: f32,
    pub lt: f32,
}

impl ChainShare {
    /// A light counts in full.
    pub const FULL: Self = Self { weight: 1.0, den: 1.0, lt: 0.0 };

    /// After a diffuse bounce of density `p_path` (lobe choice included) in direction `wi`
    /// where connections were made in `cones` (if any); `lt_cam`: 1 / p_cam(x) at the camera
    /// ray's hit of an index with light paths, else 0; `ng`: the hit's geometric normal.
    #[inline]
    pub(super) fn after_bounce(p_path: f32, cones: Option<&TargetCones>, wi: Vec3A, ng: Vec3A, lt_cam: f32) -> Self {
        let lt = if lt_cam > 0.0 { wi.dot(ng).abs() * lt_cam } else { 0.0 };
        match cones {
            Some(cones) => {
                let den = p_path + CAUSTIC_CONNECTIONS as f32 * cones.pdf(wi);
                Self { weight: p_path / den, den, lt }
            }
            None => Self { weight: 1.0, den: p_path, lt },
        }
    }
}

impl Tracer<'_> {
    /// The weight of light `i`, met by `ray` at distance `t` (normal `ng` there), under `share`.
    #[inline]
    pub(super) fn chain_weight(&self, share: &ChainShare, i: u32, ray: &Ray, t: f32, ng: Vec3A) -> f32 {
        if share.lt > 0.0 {
            share.weight * self.light_path_share(i, ray.at(t), ng, ray, share.den, share.lt)
        } else {
            share.weight
        }
    }
}

/// Whether a connection's chain goes on through this hit, and a light seen after it keeps the
/// weight the last diffuse bounce gave it: only mirrors and clear glass (no diffuse lobe, no
/// lobe with a density).
#[inline]
pub(super) fn passes_chain(bsdf: &Bsdf<'_>, pd: f32) -> bool {
    pd <= 0.0 && !bsdf.has_lobe_density()
}

/// The cones of directions from a point towards the caustic targets (bounding spheres) it is
/// outside of.
pub(super) struct TargetCones {
    /// (Axis towards the sphere's centre, its cone); only the chosen cone needs a frame.
    cones: [(Vec3A, Cone); crate::scene::MAX_CAUSTIC_TARGETS],
    n: usize,
}

impl TargetCones {
    /// The cones of `spheres` (centre, radius) seen from `p`.
    #[inline]
    pub(super) fn around(spheres: &[(Vec3A, f32)], p: Vec3A) -> Self {
        let mut cones = [(Vec3A::Z, Cone { cos_max: 1.0, one_minus_cos_max: 0.0 }); crate::scene::MAX_CAUSTIC_TARGETS];
        let mut n = 0;
        for &(c, r) in spheres {
            let to_c = c - p;
            let d = to_c.length();
            if d > r * (1.0 + 1e-4) {
                cones[n] = (to_c / d, Cone::subtended_by_sphere(r, d));
                n += 1;
            }
        }
        Self { cones, n }
    }

    /// Whether the point is inside every target.
    #[inline]
    pub(super) fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// A direction uniform in one of the cones: `v` in [0, 1) picks the cone, `u` the
    /// direction in it (not empty).
    #[inline]
    pub(super) fn sample(&self, v: f32, u: Vec2) -> Vec3A {
        let j = ((v * self.n as f32) as usize).min(self.n - 1);
        let (axis, cone) = self.cones[j];
        Frame::from_z(axis).to_world(cone.sample(u))
    }

    /// Density of `wi` under [`TargetCones::sample`] (0 if empty).
    #[inline]
    pub(super) fn pdf(&self, wi: Vec3A) -> f32 {
        self.cones[..self.n]
            .iter()
            .filter(|(axis, cone)| wi.dot(*axis) >= cone.cos_max)
            .map(|(_, cone)| 1.0 / cone.solid_angle())
            .sum::<f32>()
            / self.n.max(1) as f32
    }
}
