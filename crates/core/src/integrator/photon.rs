//! The photon integrator: Cook's distributed tracer plus, at each diffuse hit of a camera path,
//! photon-mapped light (progressive photon mapping, see [`crate::photon`]): caustics by
//! density estimation, indirect light by one final-gather ray. Also photon tracing from the
//! lights, which scatters by the same BSDF and lobe choice as camera paths.

use super::direct::LightCount;
use super::{Integrator, Tracer};
use crate::accel::Owner;
use crate::bsdf::diffuse::cosine_direction;
use crate::bsdf::{Bsdf, LobeKind};
use crate::interaction::{Interaction, Ray};
use crate::light::Light;
use crate::photon::{Photon as StoredPhoton, PhotonMap};
use glam::{Vec3, Vec3A};

/// Distributed ray tracing with photon-mapped caustics and indirect light (the tracer's photon
/// map for this sample index; without one it renders as `distributed`).
pub(super) struct Photon;

impl Integrator for Photon {
    fn li(&self, t: &mut Tracer<'_>, ray: &Ray) -> Vec3A {
        t.distributed_tree(ray)
    }
}

impl Tracer<'_> {
    /// Photon-mapped light at a diffuse hit of the camera path at `depth` (segments so far),
    /// divided by k_d: caustics by density estimation, indirect light by one final-gather ray.
    /// Zero without a photon map (checked in line: the distributed integrator calls this at
    /// every diffuse hit).
    #[inline(always)]
    pub(super) fn photon_estimate(&mut self, s: &Interaction, depth: u32) -> Vec3A {
        match self.photons {
            Some(map) => self.photon_estimate_from(map, s, depth),
            None => Vec3A::ZERO,
        }
    }

    /// [`Tracer::photon_estimate`] with the map `map`.
    fn photon_estimate_from(&mut self, map: &PhotonMap, s: &Interaction, depth: u32) -> Vec3A {
        // The photon's segments plus the camera's stay within max_depth, as in the path
        // tracer, so that both estimate the same truncated sum.
        let mut l = map.radiance_over_kd(s.p, s.n, self.max_depth.saturating_sub(depth), true);
        // (The distributed tracer stops before max_depth, so the gather vertex still counts.)
        if map.indirect {
            // (1/k_d)·∫ k_d/π L cos dω with a cosine-distributed ω: the estimate is L itself.
            let wi = cosine_direction(s.n, self.sampler.get_2d());
            if wi.dot(s.ng) > 0.0 {
                self.stats.secondary_rays += 1;
                l += self.gather(&s.spawn_above(wi, self.time), depth + 1, true);
            }
        }
        l
    }

    /// Radiance along a final-gather ray: photons at diffuse hits, plus emissive surfaces that
    /// emit no photons (not emissive meshes, which are lights) and, after a specular, glossy or translucent event, the background.
    /// Lights seen along it count nothing (the shadow rays and the caustic estimate at the
    /// gather's origin hold them), nor does the background seen straight from the origin (the
    /// distributed tracer's environment sample holds it). Specular, glossy and translucent
    /// surfaces are followed by one weighted branch each. `first`: the ray leaves the origin.
    fn gather(&mut self, ray: &Ray, depth: u32, first: bool) -> Vec3A {
        let scene = self.scene;
        let Some(map) = self.photons else {
            return Vec3A::ZERO;
        };
        let Some(hit) = scene.accel.intersect_ray(ray, self.stats) else {
            return if first { Vec3A::ZERO } else { self.escaped(ray, LightCount::Full) };
        };
        let Owner::Surface(mi) = hit.owner else {
            return Vec3A::ZERO;
        };
        let m = &*scene.material_at(mi, &hit, ray);
        // As in the path tracer, emission counts at the last vertex too; emissive meshes that
        // are lights count nothing, like lights (they emit photons).
        let mut l = self.surface_emission(m, ray, &hit, LightCount::None);
        if depth >= self.max_depth {
            return l;
        }
        let s = Interaction::new(&scene.accel, ray, &hit);
        let bsdf = Bsdf::new(m, &s, ray.d);
        if let Some(diffuse) = bsdf.diffuse() {
            l += diffuse.kd * map.radiance_over_kd(s.p, s.n, self.max_depth - depth, false);
        }
        let (_, pr, pt) = bsdf.lobe_weights();
        if pr + pt <= 0.0 {
            return l;
        }
        // One branch, chosen in proportion to its weight (unbiased, and keeps gathers cheap).
        if self.sampler.get_1d() * (pr + pt) < pr {
            let u = self.lobe_u(bsdf.reflected_needs_u());
            if let Some(b) = bsdf.sample_reflected(u) {
                self.stats.secondary_rays += 1;
                l += b.weight * ((pr + pt) / pr) * self.gather(&s.spawn_above(b.wi, self.time), depth + 1, false);
            }
        } else {
            let u = self.lobe_u(bsdf.transmitted_needs_u());
            if let Some(b) = bsdf.sample_transmitted(u) {
                self.stats.secondary_rays += 1;
                l += b.weight * ((pr + pt) / pt) * self.gather(&s.spawn(b.wi, self.time), depth + 1, false);
            }
        }
        l
    }

    /// Emits one photon of `light`'s share `power` and follows it, storing it at every diffuse
    /// surface it reaches (only after specular, glossy or translucent events, and not straight
    /// from the light, when `indirect` is false: then only caustics are mapped). Returns the
    /// flux it was emitted with (`power` times the light's tint for it).
    pub(crate) fn trace_photon(
        &mut self,
        light: &Light,
        power: Vec3A,
        indirect: bool,
        out: &mut Vec<StoredPhoton>,
    ) -> Vec3A {
        let scene = self.scene;
        let u_pos = self.sampler.get_2d();
        let u_dir = self.sampler.get_2d();
        let (o, d, tint) = light.sample_emission(u_pos, u_dir);
        let power = power * tint;
        let mut ray = Ray::new(o, d, self.time);
        let mut beta = power;
        let mut segments = 1u32;
        let mut caustic = true;
        loop {
            self.stats.photon_rays += 1;
            let Some(hit) = scene.accel.intersect_ray(&ray, self.stats) else {
                break;
            };
            let Owner::Surface(mi) = hit.owner else {
                break; // lights absorb, as they end camera paths
            };
            let m = &*scene.material_at(mi, &hit, &ray);
            let s = Interaction::new(&scene.accel, &ray, &hit);
            let bsdf = Bsdf::new(m, &s, ray.d);
            if bsdf.diffuse().is_some() && (indirect || (caustic && segments >= 2)) {
                out.push(StoredPhoton {
                    p: Vec3::from(s.p),
                    n: Vec3::from(s.n),
                    power: Vec3::from(beta),
                    segments: segments as u16,
                    caustic,
                });
            }
            // A camera path needs at least one segment to reach this photon's next landing.
            if segments + 2 > self.max_depth {
                break;
            }
            // Without indirect light a diffuse bounce can add nothing: leave it out of the choice.
            let (pd, pr, pt) = bsdf.lobe_weights();
            let pd = if indirect { pd } else { 0.0 };
            if pd + pr + pt <= 0.0 {
                break;
            }
            let Some(b) = self.sample_bounce(&s, &bsdf, (pd, pr, pt)) else { break };
            beta *= b.weight;
            ray = b.ray;
            if b.kind == LobeKind::Diffuse {
                caustic = false;
            }
            segments += 1;
            // Russian roulette on the throughput relative to the emitted flux.
            if segments > 4 {
                let q = (beta.max_element() / power.max_element()).min(0.95);
                if q <= 0.0 || self.sampler.get_1d() >= q {
                    break;
                }
                beta /= q;
            }
        }
        power
    }
}
