//! The photon side of [`IntegratorKind::Photon`](crate::scene::IntegratorKind::Photon): photon
//! tracing from the lights with the integrator's own scattering choices, and the estimates at
//! the camera's diffuse hits (caustic density estimate, final gather). A child of `integrator`
//! so that photons scatter by the very code camera paths use (`split_weights`, `reflected_dir`,
//! `transmitted_dir`).

use super::{Lobe, Local, Tracer, luminance};
use crate::accel::Owner;
use crate::light::Light;
use crate::math::{Frame, offset_scale};
use crate::photon::Photon;
use crate::sampling::warp::{cosine_hemisphere, uniform_sphere};
use glam::{Vec3, Vec3A};

impl Tracer<'_> {
    /// Photon-mapped light at a diffuse hit of the camera path at `depth` (segments so far),
    /// divided by k_d: caustics by density estimation, indirect light by one final-gather ray.
    /// Zero without a photon map.
    #[inline]
    pub(super) fn photon_estimate(&mut self, s: &Local, depth: u32) -> Vec3A {
        let Some(map) = self.photons else {
            return Vec3A::ZERO;
        };
        // The photon's segments plus the camera's stay within max_depth, as in the path
        // tracer, so that both estimate the same truncated sum.
        let mut l = map.radiance_over_kd(s.p, s.n, self.max_depth.saturating_sub(depth), true);
        // (The distributed tracer stops before max_depth, so the gather vertex still counts.)
        if map.indirect {
            // (1/k_d)·∫ k_d/π L cos dω with a cosine-distributed ω: the estimate is L itself.
            let wi = Frame::from_z(s.n).to_world(cosine_hemisphere(self.sampler.get_2d()));
            if wi.dot(s.ng) > 0.0 {
                self.stats.secondary_rays += 1;
                l += self.gather(s.p + s.ng * s.eps, wi, depth + 1, true);
            }
        }
        l
    }

    /// Radiance along a final-gather ray: photons at diffuse hits, plus emissive surfaces (which
    /// emit no photons) and, after a specular, glossy or translucent event, the background.
    /// Lights seen along it count nothing (the shadow rays and the caustic estimate at the
    /// gather's origin hold them), nor does the background seen straight from the origin (the
    /// distributed tracer's environment sample holds it). Specular, glossy and translucent
    /// surfaces are followed by one weighted branch each. `first`: the ray leaves the origin.
    fn gather(&mut self, o: Vec3A, d: Vec3A, depth: u32, first: bool) -> Vec3A {
        let scene = self.scene;
        let Some(map) = self.photons else {
            return Vec3A::ZERO;
        };
        let Some(hit) = scene.accel.intersect(o, d, 0.0, f32::INFINITY, self.time, self.stats) else {
            return if first { Vec3A::ZERO } else { scene.background };
        };
        let Owner::Surface(mi) = hit.owner else {
            return Vec3A::ZERO;
        };
        let m = &scene.materials[mi as usize];
        // As in the path tracer, emission counts at the last vertex too.
        let mut l = m.emission;
        if depth >= self.max_depth {
            return l;
        }
        let s = self.local(d, o + d * hit.surface.t, &hit);
        if m.is_diffuse() {
            l += m.kd * map.radiance_over_kd(s.p, s.n, self.max_depth - depth, false);
        }
        let (wr, wt, eta) = Self::split_weights(m, &s, d);
        let (pr, pt) = (luminance(wr), luminance(wt));
        if pr + pt <= 0.0 {
            return l;
        }
        // One branch, chosen in proportion to its weight (unbiased, and keeps gathers cheap).
        if self.sampler.get_1d() * (pr + pt) < pr {
            if let Some((w, _)) = self.reflected_dir(m, &s, d) {
                self.stats.secondary_rays += 1;
                l += wr * ((pr + pt) / pr) * self.gather(s.p + s.ng * s.eps, w, depth + 1, false);
            }
        } else if let Some((w, through)) = self.transmitted_dir(m, &s, d, eta) {
            self.stats.secondary_rays += 1;
            let origin = s.p + if through { -s.ng } else { s.ng } * s.eps;
            l += wt * ((pr + pt) / pt) * self.gather(origin, w, depth + 1, false);
        }
        l
    }

    /// Emits one photon of flux `power` from `light` and follows it, storing it at every diffuse
    /// surface it reaches (only after specular, glossy or translucent events, and not straight
    /// from the light, when `indirect` is false: then only caustics are mapped).
    ///
    /// Sphere lights: a uniform point on the sphere (pdf 1/A) and a cosine-weighted direction
    /// about its normal (pdf cos/π) give flux L·cos/(pdf_A·pdf_ω) = πAL = Φ per photon before
    /// the 1/N split. Point lights: a uniform direction, Φ = 4πI.
    pub(crate) fn trace_photon(&mut self, light: &Light, power: Vec3A, indirect: bool, out: &mut Vec<Photon>) {
        let scene = self.scene;
        let u_pos = self.sampler.get_2d();
        let u_dir = self.sampler.get_2d();
        let (mut o, mut d) = if light.is_point() {
            (light.center, uniform_sphere(u_pos))
        } else {
            let n = uniform_sphere(u_pos);
            let p = light.center + n * light.radius;
            (p + n * offset_scale(p), Frame::from_z(n).to_world(cosine_hemisphere(u_dir)).normalize())
        };
        let mut beta = power;
        let mut segments = 1u32;
        let mut caustic = true;
        loop {
            self.stats.photon_rays += 1;
            let Some(hit) = scene.accel.intersect(o, d, 0.0, f32::INFINITY, self.time, self.stats) else {
                break;
            };
            let Owner::Surface(mi) = hit.owner else {
                break; // lights absorb, as they end camera paths
            };
            let m = &scene.materials[mi as usize];
            let s = self.local(d, o + d * hit.surface.t, &hit);
            if m.is_diffuse() && (indirect || (caustic && segments >= 2)) {
                let n = Vec3::from(s.n);
                out.push(Photon { p: Vec3::from(s.p), n, power: Vec3::from(beta), segments: segments as u16, caustic });
            }
            // A camera path needs at least one segment to reach this photon's next landing.
            if segments + 2 > self.max_depth {
                break;
            }
            let (wr, wt, eta) = Self::split_weights(m, &s, d);
            // Without indirect light a diffuse bounce can add nothing: leave it out of the choice.
            let pd = if indirect { luminance(m.kd) } else { 0.0 };
            let (pr, pt) = (luminance(wr), luminance(wt));
            let total = pd + pr + pt;
            if total <= 0.0 {
                break;
            }
            let Some(b) = self.sample_bounce(m, &s, d, (wr, wt, eta), (pd, pr, pt)) else { break };
            beta *= b.weight;
            (o, d) = (b.o, b.d);
            if matches!(b.lobe, Lobe::Diffuse) {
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
    }
}
