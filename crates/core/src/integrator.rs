//! Estimators of pixel radiance.
//!
//! * [`IntegratorKind::Distributed`]: Cook, Porter and Carpenter 1984. At every hit: direct
//!   light at the diffuse part (one cone-sampled shadow ray per sphere light), one reflected ray
//!   (mirror, or drawn from the gloss lobe) and one transmitted ray (clear, or drawn from the
//!   translucency lobe). The effects add no rays: each sample draws one lens point, one time,
//!   one point per light and one lobe direction per hit. Diffuse surfaces get no indirect light.
//! * [`IntegratorKind::Path`]: an unbiased path tracer with next-event estimation for the
//!   diffuse part and lobe sampling for the rest, used as the reference.
//! * [`IntegratorKind::Photon`]: the distributed tracer plus, at each diffuse hit, a photon
//!   density estimate of caustic and indirect light (progressive photon mapping, see
//!   [`crate::photon`]; the photon side lives in `integrator/photon.rs`).
//!
//! Both treat the reflected part as the scattering distribution `k_r·p(ω)` (the seed's pdf is
//! the lobe itself), so a sampled direction carries weight `k_r`, and one below the surface
//! carries nothing: energy is conserved whenever k_d + k_r + k_t <= 1.

use crate::accel::{Hit, NO_PRIM, Owner};
use crate::light::{LightFrom, LightSample};
use crate::material::Material;
use crate::math::{Frame, fresnel_dielectric, offset_scale, reflect, refract};
use crate::sampling::PixelSampler;
use crate::sampling::warp::{
    Cone, cosine_hemisphere, cosine_power_lobe, cosine_power_lobe_pdf, gloss_lobe, gloss_lobe_pdf,
};
use crate::scene::{IntegratorKind, Scene};
use crate::stats::Stats;
use glam::Vec3A;
use std::f32::consts::FRAC_1_PI;

mod photon;

/// Hits deeper than this in the distributed ray tree choose one of reflection and
/// transmission at random (weighted) instead of tracing both, bounding the tree's size.
const SPLIT_DEPTH: u32 = 2;

/// Luminance weights (Rec. 709).
#[inline]
fn luminance(c: Vec3A) -> f32 {
    c.dot(Vec3A::new(0.2126, 0.7152, 0.0722))
}

/// Which part of a material scattered a sampled bounce.
enum Lobe {
    /// The Lambertian part.
    Diffuse,
    /// The reflected part, with the gloss-lobe density of the direction (`None`: mirror).
    Reflected(Option<f32>),
    /// The transmitted part.
    Transmitted,
}

/// A sampled bounce: the new ray, the throughput factor, and the part that scattered it.
struct Bounce {
    o: Vec3A,
    d: Vec3A,
    weight: Vec3A,
    lobe: Lobe,
}

/// How the path tracer counts a light its next ray hits.
#[derive(Clone, Copy)]
enum LightCount {
    Full,
    None,
    Mis(f32),
}

/// One radiance estimate along a camera ray.
pub struct Tracer<'a> {
    scene: &'a Scene,
    max_depth: u32,
    time: f32,
    /// Work counters.
    pub stats: &'a mut Stats,
    sampler: &'a mut PixelSampler,
    photons: Option<&'a crate::photon::PhotonMap>,
    /// Samples per sphere light at the next diffuse vertex (then 1).
    light_split: u32,
    /// Whether diffuse bounces of the path tracer also aim at specular spheres.
    aim_specular: bool,
}

/// Local geometry at a surface hit, oriented towards the incoming ray.
struct Local {
    p: Vec3A,
    /// Shading normal on the side of the incoming ray.
    n: Vec3A,
    /// Geometric normal on the side of the incoming ray.
    ng: Vec3A,
    /// Whether the ray arrived on the outside (geometric normal side).
    front: bool,
    eps: f32,
    /// The primitive hit, when shadow rays leaving the surface cannot hit it again (flat, or a
    /// sphere from outside); else [`NO_PRIM`].
    from: u32,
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
        Self { scene, max_depth, time, stats, sampler, photons: None, light_split: 1, aim_specular: false }
    }

    /// Uses `map` for the photon integrator's density estimates (without one, `photon`
    /// renders as `distributed`).
    #[must_use]
    pub fn with_photons(mut self, map: Option<&'a crate::photon::PhotonMap>) -> Self {
        self.photons = map;
        self
    }

    /// Takes `k` samples of each sphere light at the first diffuse vertex of the path (Cook's
    /// shadow-ray splitting; `k` = 1 by default).
    #[must_use]
    pub fn with_light_samples(mut self, k: u32) -> Self {
        self.light_split = k.max(1);
        self
    }

    /// Lets the path tracer aim diffuse bounces at mirror and glass spheres too (see
    /// `diffuse_bounce_aimed`; off by default, and never in the photon tracer).
    #[must_use]
    pub fn with_specular_sampling(mut self, on: bool) -> Self {
        self.aim_specular = on;
        self
    }

    /// Radiance arriving at `o` from direction `-d`, by the chosen estimator.
    pub fn li(&mut self, kind: IntegratorKind, o: Vec3A, d: Vec3A) -> Vec3A {
        match kind {
            IntegratorKind::Distributed | IntegratorKind::Photon => self.distributed(o, d, 1, None),
            IntegratorKind::Path => self.path(o, d),
        }
    }

    fn local(&self, d: Vec3A, p: Vec3A, hit: &Hit) -> Local {
        let (ng, ns) = (hit.surface.ng, hit.surface.ns);
        let front = d.dot(ng) < 0.0;
        let (n, ng) = if front { (ns, ng) } else { (-ns, -ng) };
        let from = if front || self.scene.accel.is_flat_primitive(hit.prim) { hit.prim } else { NO_PRIM };
        Local { p, n, ng, front, eps: offset_scale(p), from }
    }

    /// Direct light from the sphere and point lights on a Lambertian surface, divided by k_d:
    /// Σ_lights L·cos/π / pdf (unbiased cone sampling; Shirley 1996).
    fn direct_diffuse(&mut self, s: &Local, environment: bool) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        let origin = s.p + s.ng * s.eps;
        // Splitting: the first diffuse vertex of a camera path takes `light_split` samples of
        // each sphere light; later vertices take one.
        let k = std::mem::replace(&mut self.light_split, 1);
        for (li, light) in self.scene.lights.iter().enumerate() {
            let Some(from) = light.seen_from(s.p) else { continue };
            if light.is_point() {
                sum += self.light_contribution(s, origin, li, from.sample(glam::Vec2::ZERO));
                continue;
            }
            self.stats.cone_samples += u64::from(k);
            // Points first, then (from three on, four lanes wide) directions and shadow rays:
            // loops without data-dependent branches overlap in the CPU. For two, half-empty
            // lanes would cost more than they save.
            let mut part = Vec3A::ZERO;
            let mut us = [glam::Vec2::ZERO; 4];
            for first in (0..k).step_by(4) {
                let n = (k - first).min(4) as usize;
                self.sampler.get_2d_split(first, k, &mut us[..n]);
                if k > 2 {
                    part += self.light_contributions4(s, origin, li, &from, &us, n);
                } else {
                    for &u in &us[..n] {
                        part += self.light_contribution(s, origin, li, from.sample(u));
                    }
                }
            }
            self.sampler.skip_dimension();
            sum += if k == 1 { part } else { part / k as f32 };
        }
        if environment {
            // Cosine-weighted direction: L·(cos/π)/(cos/π) = L.
            let wi = Frame::from_z(s.n).to_world(cosine_hemisphere(self.sampler.get_2d()));
            if wi.dot(s.ng) > 0.0 {
                self.stats.shadow_rays += 1;
                if !self.scene.accel.occluded(origin, wi, 0.0, f32::INFINITY, self.time, self.stats) {
                    sum += self.scene.background;
                }
            }
        }
        sum
    }

    /// The sum of [`Tracer::light_contribution`] over the first `n` (1..=4) points `us` of
    /// sphere light `li` (the other lanes are ignored).
    #[inline]
    fn light_contributions4(
        &mut self,
        s: &Local,
        origin: Vec3A,
        li: usize,
        from: &LightFrom,
        us: &[glam::Vec2; 4],
        n: usize,
    ) -> Vec3A {
        use glam::Vec4;
        let ux = Vec4::new(us[0].x, us[1].x, us[2].x, us[3].x);
        let uy = Vec4::new(us[0].y, us[1].y, us[2].y, us[3].y);
        let ls = from.sample4(ux, uy);
        let [wx, wy, wz] = ls.wi;
        let cos = wx * s.n.x + wy * s.n.y + wz * s.n.z;
        let cos_g = wx * s.ng.x + wy * s.ng.y + wz * s.ng.z;
        let lanes = glam::BVec4A::new(n > 0, n > 1, n > 2, n > 3);
        let active = cos.cmpgt(Vec4::ZERO) & cos_g.cmpgt(Vec4::ZERO) & lanes;
        let n = active.bitmask().count_ones();
        if n == 0 {
            return Vec3A::ZERO;
        }
        self.stats.shadow_rays += u64::from(n);
        let tmax = ls.dist * (1.0 - 1e-4);
        let own = Some(Owner::Light(li as u32));
        let blocked = self.scene.accel.occluded4(origin, ls.wi, tmax, active, self.time, own, s.from, self.stats);
        let lit = Vec4::select(active & !blocked, cos, Vec4::ZERO);
        ls.weight * (lit.element_sum() * FRAC_1_PI)
    }

    /// One sample of light `li` at `s`: L·cos/π / pdf if the shadow ray is clear.
    #[inline]
    fn light_contribution(&mut self, s: &Local, origin: Vec3A, li: usize, ls: LightSample) -> Vec3A {
        let cos = s.n.dot(ls.wi);
        if cos <= 0.0 || ls.wi.dot(s.ng) <= 0.0 {
            return Vec3A::ZERO;
        }
        self.stats.shadow_rays += 1;
        // The light's own sphere never blocks its shadow ray; stop just short of its surface.
        let tmax = ls.dist * (1.0 - 1e-4);
        let own = Some(Owner::Light(li as u32));
        if self.scene.accel.occluded_from(origin, ls.wi, 0.0, tmax, self.time, own, s.from, self.stats) {
            Vec3A::ZERO
        } else {
            ls.weight * (cos * FRAC_1_PI)
        }
    }

    /// Point lights seen through the gloss or translucency lobes: k·p(ω_light)·I/d².
    /// (Sphere lights reach lobes by the sampled rays hitting them; point lights cannot be hit.)
    fn point_lights_through_lobes(
        &mut self,
        s: &Local,
        d: Vec3A,
        m: &Material,
        wr: Vec3A,
        wt: Vec3A,
        eta: f32,
    ) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        let mirror = reflect(d, s.n);
        let refracted = refract(d, s.n, eta);
        for light in &self.scene.lights {
            if !light.is_point() {
                continue;
            }
            let Some(ls) = light.sample(s.p, glam::Vec2::ZERO) else {
                continue;
            };
            let above = ls.wi.dot(s.ng) > 0.0;
            let lobe = match (above, m.gloss_n, m.translucency_n) {
                (true, Some(n), _) if wr.max_element() > 0.0 => {
                    wr * gloss_lobe_pdf(n, Frame::from_z(mirror).to_local(ls.wi))
                }
                (false, _, Some(n)) if wt.max_element() > 0.0 => match refracted {
                    Some(t) => wt * cosine_power_lobe_pdf(n, Frame::from_z(t).to_local(ls.wi)),
                    None => Vec3A::ZERO,
                },
                _ => continue,
            };
            if lobe.max_element() <= 0.0 {
                continue;
            }
            let origin = s.p + if above { s.ng } else { -s.ng } * s.eps;
            self.stats.shadow_rays += 1;
            if !self.scene.accel.occluded(
                origin,
                ls.wi,
                0.0,
                ls.dist * (1.0 - 1e-4) - 2.0 * s.eps,
                self.time,
                self.stats,
            ) {
                sum += lobe * ls.weight;
            }
        }
        sum
    }

    /// Radiance of light `i` seen along a ray from `o`, weighted by the balance heuristic when
    /// the ray was drawn from a gloss lobe with density `lobe_pdf` (the light was also sampled
    /// explicitly at that vertex, see [`Tracer::gloss_light_sampling`]).
    fn light_seen(&self, i: u32, o: Vec3A, lobe_pdf: Option<f32>) -> Vec3A {
        let light = &self.scene.lights[i as usize];
        match lobe_pdf {
            None => light.radiance,
            Some(pg) => {
                let d = (light.center - o).length();
                if d <= light.radius {
                    return light.radiance;
                }
                let pl = Cone::subtended_by_sphere(light.radius, d).pdf();
                light.radiance * (pg / (pg + pl))
            }
        }
    }

    /// Sphere lights through a gloss lobe by light sampling, combined with lobe sampling by the
    /// balance heuristic (Veach 1997): Σ k_r·p_g(ω)·L·w_l/p_l with w_l = p_l/(p_l + c·p_g),
    /// where `c` is the probability that the lobe technique is used at this vertex. Wide lobes
    /// (small N) see small bright lights mostly through this term instead of as fireflies.
    fn gloss_light_sampling(&mut self, s: &Local, d: Vec3A, n: f32, wr: Vec3A, c: f32) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        let frame = Frame::from_z(reflect(d, s.n));
        let origin = s.p + s.ng * s.eps;
        for (li, light) in self.scene.lights.iter().enumerate() {
            if light.is_point() {
                continue;
            }
            self.stats.cone_samples += 1;
            let u = self.sampler.get_2d();
            let Some(ls) = light.sample(s.p, u) else { continue };
            if ls.wi.dot(s.ng) <= 0.0 {
                continue;
            }
            let pg = gloss_lobe_pdf(n, frame.to_local(ls.wi));
            if pg <= 0.0 {
                continue;
            }
            let pl = Cone::subtended_by_sphere(light.radius, (light.center - s.p).length()).pdf();
            self.stats.shadow_rays += 1;
            let own = Some(Owner::Light(li as u32));
            if !self.scene.accel.occluded_from(
                origin,
                ls.wi,
                0.0,
                ls.dist * (1.0 - 1e-4),
                self.time,
                own,
                NO_PRIM,
                self.stats,
            ) {
                // ls.weight = L / p_l.
                sum += wr * ls.weight * (pg * pl / (pl + c * pg));
            }
        }
        sum
    }

    /// Chooses the diffuse, reflected or transmitted part with probability proportional to
    /// `probs` (luminances; `total` their sum > 0) and samples its direction. Returns the new
    /// ray, the throughput factor k/P(part), and the part; `None` if the direction carries
    /// nothing. Shared by the path tracer and the photon tracer.
    #[allow(clippy::too_many_arguments)]
    fn sample_bounce(
        &mut self,
        m: &Material,
        s: &Local,
        d: Vec3A,
        (wr, wt, eta): (Vec3A, Vec3A, f32),
        (pd, pr, pt): (f32, f32, f32),
    ) -> Option<Bounce> {
        let total = pd + pr + pt;
        let u = self.sampler.get_1d() * total;
        if u < pd {
            if self.aim_specular && !self.scene.specular_spheres.is_empty() {
                return self.diffuse_bounce_aimed(m, s, u / pd, total / pd);
            }
            let wi = Frame::from_z(s.n).to_world(cosine_hemisphere(self.sampler.get_2d()));
            (wi.dot(s.ng) > 0.0).then(|| Bounce {
                o: s.p + s.ng * s.eps,
                d: wi,
                weight: m.kd * (total / pd),
                lobe: Lobe::Diffuse,
            })
        } else if u < pd + pr {
            let (w, pdf) = self.reflected_dir(m, s, d)?;
            Some(Bounce { o: s.p + s.ng * s.eps, d: w, weight: wr * (total / pr), lobe: Lobe::Reflected(pdf) })
        } else {
            let (w, through) = self.transmitted_dir(m, s, d, eta)?;
            let o = s.p + if through { -s.ng } else { s.ng } * s.eps;
            Some(Bounce { o, d: w, weight: wt * (total / pt), lobe: Lobe::Transmitted })
        }
    }

    /// A diffuse bounce drawn from a mixture: with probability 1/2 the cosine lobe, else
    /// uniformly in the cone of one of the scene's specular spheres (picked uniformly among
    /// those `s.p` is outside of). The weight f·cos/p uses the mixture density of the direction
    /// (one-sample balance heuristic), so the estimate stays unbiased while caustic paths
    /// (diffuse ← glass/mirror ← light), which cosine sampling rarely finds, get sampled where
    /// they come from. `v` in [0, 1) picks the strategy and sphere; `lobe` = total / pd.
    fn diffuse_bounce_aimed(&mut self, m: &Material, s: &Local, v: f32, lobe: f32) -> Option<Bounce> {
        let mut cones = [(Frame::from_z(Vec3A::Z), Cone { cos_max: 1.0, one_minus_cos_max: 0.0 });
            crate::scene::MAX_SPECULAR_SPHERES];
        let mut n = 0;
        for &(c, r) in &self.scene.specular_spheres {
            let to_c = c - s.p;
            let d = to_c.length();
            if d > r * (1.0 + 1e-4) {
                cones[n] = (Frame::from_z(to_c / d), Cone::subtended_by_sphere(r, d));
                n += 1;
            }
        }
        let cones = &cones[..n];
        let u = self.sampler.get_2d();
        let pc = if n == 0 { 0.0 } else { 0.5 };
        let wi = if v < pc {
            let j = ((v / pc * n as f32) as usize).min(n - 1);
            let (frame, cone) = cones[j];
            frame.to_world(cone.sample(u))
        } else {
            Frame::from_z(s.n).to_world(cosine_hemisphere(u))
        };
        let cos = wi.dot(s.n);
        if cos <= 0.0 || wi.dot(s.ng) <= 0.0 {
            return None;
        }
        let p_cone: f32 = cones
            .iter()
            .filter(|(frame, cone)| wi.dot(frame.n) >= cone.cos_max)
            .map(|(_, cone)| 1.0 / cone.solid_angle())
            .sum::<f32>()
            / n.max(1) as f32;
        let pdf = (1.0 - pc) * cos * FRAC_1_PI + pc * p_cone;
        Some(Bounce {
            o: s.p + s.ng * s.eps,
            d: wi,
            weight: m.kd * (cos * FRAC_1_PI / pdf * lobe),
            lobe: Lobe::Diffuse,
        })
    }

    /// Reflected and transmitted weights after Fresnel, and the relative index for refraction.
    fn split_weights(m: &Material, s: &Local, d: Vec3A) -> (Vec3A, Vec3A, f32) {
        let eta = if s.front { 1.0 / m.ior } else { m.ior };
        if m.fresnel {
            let f = fresnel_dielectric(-d.dot(s.n), eta);
            (m.kr * f, m.kt * (1.0 - f), eta)
        } else {
            (m.kr, m.kt, eta)
        }
    }

    /// A reflected direction: the mirror direction, or one drawn from the gloss lobe.
    /// `None` if it falls below the surface (it carries nothing).
    /// Also returns the lobe density of the direction (`None` for a mirror).
    fn reflected_dir(&mut self, m: &Material, s: &Local, d: Vec3A) -> Option<(Vec3A, Option<f32>)> {
        let r = reflect(d, s.n);
        let (w, pdf) = match m.gloss_n {
            None => (r, None),
            Some(n) => {
                self.stats.lobe_samples += 1;
                let local = gloss_lobe(n, self.sampler.get_2d());
                (Frame::from_z(r).to_world(local).normalize(), Some(gloss_lobe_pdf(n, local)))
            }
        };
        (w.dot(s.ng) > 0.0).then_some((w, pdf))
    }

    /// A transmitted direction and whether it leaves on the far side (false on total internal
    /// reflection, where the transmitted share is reflected instead).
    fn transmitted_dir(&mut self, m: &Material, s: &Local, d: Vec3A, eta: f32) -> Option<(Vec3A, bool)> {
        let (axis, through) = match refract(d, s.n, eta) {
            Some(t) => (t, true),
            None => (reflect(d, s.n), false),
        };
        let w = match m.translucency_n {
            None => axis,
            Some(n) => {
                self.stats.lobe_samples += 1;
                Frame::from_z(axis).to_world(cosine_power_lobe(n, self.sampler.get_2d())).normalize()
            }
        };
        let side = w.dot(s.ng);
        if (through && side < 0.0) || (!through && side > 0.0) { Some((w, through)) } else { None }
    }

    /// `lobe_pdf`: density of `d` if it was drawn from a gloss lobe whose vertex also sampled
    /// the lights (for the MIS weight of a light it hits).
    fn distributed(&mut self, o: Vec3A, d: Vec3A, depth: u32, lobe_pdf: Option<f32>) -> Vec3A {
        let scene = self.scene;
        let Some(hit) = scene.accel.intersect(o, d, 0.0, f32::INFINITY, self.time, self.stats) else {
            return scene.background;
        };
        let m = match hit.owner {
            Owner::Light(i) => {
                return if d.dot(hit.surface.ng) < 0.0 { self.light_seen(i, o, lobe_pdf) } else { Vec3A::ZERO };
            }
            Owner::Surface(m) => &scene.materials[m as usize],
        };
        let s = self.local(d, o + d * hit.surface.t, &hit);
        let mut l = m.emission;
        if depth >= self.max_depth {
            return l;
        }
        if m.is_diffuse() {
            l += m.kd * (self.direct_diffuse(&s, scene.features.environment) + self.photon_estimate(&s, depth));
        }
        let (mut wr, mut wt, eta) = Self::split_weights(m, &s, d);
        if wr.max_element() <= 0.0 && wt.max_element() <= 0.0 {
            return l;
        }
        if scene.features.lobes && (m.gloss_n.is_some() || m.translucency_n.is_some()) {
            l += self.point_lights_through_lobes(&s, d, m, wr, wt, eta);
        }
        if depth > SPLIT_DEPTH && wr.max_element() > 0.0 && wt.max_element() > 0.0 {
            // Choose one branch with probability proportional to its weight (unbiased).
            let pr = luminance(wr) / (luminance(wr) + luminance(wt)).max(f32::MIN_POSITIVE);
            if self.sampler.get_1d() < pr {
                wr /= pr;
                wt = Vec3A::ZERO;
            } else {
                wt /= 1.0 - pr;
                wr = Vec3A::ZERO;
            }
        }
        if wr.max_element() > 0.0 {
            let mis = m.gloss_n.is_some() && scene.features.area_lights;
            if let (true, Some(n)) = (mis, m.gloss_n) {
                l += self.gloss_light_sampling(&s, d, n, wr, 1.0);
            }
            if let Some((w, pdf)) = self.reflected_dir(m, &s, d) {
                self.stats.secondary_rays += 1;
                l += wr * self.distributed(s.p + s.ng * s.eps, w, depth + 1, if mis { pdf } else { None });
            }
        }
        if wt.max_element() > 0.0 {
            if let Some((w, through)) = self.transmitted_dir(m, &s, d, eta) {
                self.stats.secondary_rays += 1;
                let origin = s.p + if through { -s.ng } else { s.ng } * s.eps;
                l += wt * self.distributed(origin, w, depth + 1, None);
            }
        }
        l
    }

    fn path(&mut self, o: Vec3A, d: Vec3A) -> Vec3A {
        self.path_from(o, d, Vec3A::ONE, LightCount::Full, 1)
    }

    /// The path tracer from ray `o + t·d` with throughput `beta` at segment `depth`.
    /// `light_weight`: how a light hit by the next ray counts: fully (after the camera, a
    /// mirror or a translucent lobe), not at all (after a diffuse bounce: next-event estimation
    /// took it), or MIS-weighted with this lobe density (after a gloss bounce).
    fn path_from(
        &mut self,
        mut o: Vec3A,
        mut d: Vec3A,
        mut beta: Vec3A,
        mut light_weight: LightCount,
        mut depth: u32,
    ) -> Vec3A {
        let scene = self.scene;
        let mut l = Vec3A::ZERO;
        loop {
            let Some(hit) = scene.accel.intersect(o, d, 0.0, f32::INFINITY, self.time, self.stats) else {
                // The background is reached only by escaping rays in the path tracer.
                l += beta * scene.background;
                break;
            };
            let m = match hit.owner {
                Owner::Light(i) => {
                    if d.dot(hit.surface.ng) < 0.0 {
                        match light_weight {
                            LightCount::Full => l += beta * scene.lights[i as usize].radiance,
                            LightCount::Mis(pdf) => l += beta * self.light_seen(i, o, Some(pdf)),
                            LightCount::None => {}
                        }
                    }
                    break;
                }
                Owner::Surface(m) => &scene.materials[m as usize],
            };
            let s = self.local(d, o + d * hit.surface.t, &hit);
            l += beta * m.emission;
            if depth >= self.max_depth {
                break;
            }
            if m.is_diffuse() {
                l += beta * m.kd * self.direct_diffuse(&s, false);
            }
            let (wr, wt, eta) = Self::split_weights(m, &s, d);
            if scene.features.lobes && (m.gloss_n.is_some() || m.translucency_n.is_some()) {
                l += beta * self.point_lights_through_lobes(&s, d, m, wr, wt, eta);
            }
            let (pd, pr, pt) = (luminance(m.kd), luminance(wr), luminance(wt));
            let total = pd + pr + pt;
            if total <= 0.0 {
                break;
            }
            let mis = m.gloss_n.is_some() && scene.features.area_lights && pr > 0.0;
            if let (true, Some(n)) = (mis, m.gloss_n) {
                l += beta * self.gloss_light_sampling(&s, d, n, wr, pr / total);
            }
            if depth == 1 && pd <= 0.0 && pr > 0.0 && pt > 0.0 && m.gloss_n.is_none() && m.translucency_n.is_none() {
                // A camera ray on smooth glass follows both the reflected and the refracted ray,
                // weighted by Fresnel, instead of choosing one (Cook's tree, and the kit's
                // reference): the highlight and what shows through lose the coin-flip noise.
                if let Some((w, _)) = self.reflected_dir(m, &s, d) {
                    self.stats.secondary_rays += 1;
                    l += self.path_from(s.p + s.ng * s.eps, w, beta * wr, LightCount::Full, depth + 1);
                }
                if let Some((w, through)) = self.transmitted_dir(m, &s, d, eta) {
                    self.stats.secondary_rays += 1;
                    let origin = s.p + if through { -s.ng } else { s.ng } * s.eps;
                    l += self.path_from(origin, w, beta * wt, LightCount::Full, depth + 1);
                }
                break;
            }
            let Some(b) = self.sample_bounce(m, &s, d, (wr, wt, eta), (pd, pr, pt)) else { break };
            beta *= b.weight;
            (o, d) = (b.o, b.d);
            light_weight = match b.lobe {
                Lobe::Diffuse => LightCount::None,
                Lobe::Reflected(Some(p)) if mis => LightCount::Mis(p * pr / total),
                Lobe::Reflected(_) | Lobe::Transmitted => LightCount::Full,
            };
            self.stats.secondary_rays += 1;
            depth += 1;
            // Russian roulette past a few bounces keeps long paths cheap and unbiased.
            if depth > 4 {
                let q = beta.max_element().min(0.95);
                if q <= 0.0 || self.sampler.get_1d() >= q {
                    break;
                }
                beta /= q;
            }
        }
        l
    }
}
