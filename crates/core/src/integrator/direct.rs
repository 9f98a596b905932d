//! Light sampling at a hit: direct light on the Lambertian lobe (Cook's shadow rays, split
//! k ways at the first diffuse vertex), point lights seen through gloss and translucency lobes,
//! area lights through a gloss lobe combined with lobe sampling (MIS), and the MIS weight of an
//! area light that a lobe-sampled ray hits.

use super::Tracer;
use crate::accel::Hit;
use crate::accel::{NO_PRIM, Owner};
use crate::bsdf::Bsdf;
use crate::bsdf::diffuse::cosine_direction;
use crate::interaction::Ray;
use crate::interaction::{Interaction, SHADOW_EPSILON};
use crate::light::{Light, LightFrom, LightSample, LightSelection, PICKS_PER_SPLIT, Pick};
use crate::material::Material;
use glam::{BVec4A, Vec2, Vec3A, Vec4};
use std::f32::consts::FRAC_1_PI;

/// How a light (or an emissive mesh that is one) seen by the next ray counts.
#[derive(Clone, Copy)]
pub(super) enum LightCount {
    /// Fully (after the camera, a mirror or a translucent lobe).
    Full,
    /// Not at all (after a diffuse bounce: next-event estimation took it).
    None,
    /// MIS-weighted with this lobe density (after a gloss bounce).
    Mis(f32),
}

impl Tracer<'_> {
    /// Radiance of `ray` escaping the scene: the background, or the environment map counted
    /// as `count` says (it is also sampled as a light).
    #[inline]
    pub(super) fn escaped(&self, ray: &Ray, count: LightCount) -> Vec3A {
        let Some(li) = self.scene.environment else { return self.scene.background };
        let Light::Environment(env) = &self.scene.lights[li as usize] else { return self.scene.background };
        match count {
            LightCount::Full => env.radiance(ray.d),
            LightCount::None => Vec3A::ZERO,
            LightCount::Mis(pg) => {
                let pl = env.pdf(ray.d);
                env.radiance(ray.d) * (pg / (pg + pl))
            }
        }
    }

    /// Emission of material `m` at `hit` seen along `ray`: all of it, unless the surface is an
    /// emissive mesh that is also a light (`Scene::emitter_of`), which counts as `count` says,
    /// its light-sampling density taken at the hit.
    #[inline]
    pub(super) fn surface_emission(&self, m: &Material, ray: &Ray, hit: &Hit, count: LightCount) -> Vec3A {
        let Owner::Surface(mi) = hit.owner else { return Vec3A::ZERO };
        let li = self.scene.emitter_of.get(mi as usize).copied().unwrap_or(u32::MAX);
        if li == u32::MAX {
            return m.emission;
        }
        let Light::Mesh(light) = &self.scene.lights[li as usize] else { return m.emission };
        match count {
            LightCount::Full => m.emission,
            LightCount::None => Vec3A::ZERO,
            LightCount::Mis(pg) => {
                let pl = light.pdf_at(ray.o, ray.at(hit.surface.t), hit.surface.ng);
                if pl > 0.0 { m.emission * (pg / (pg + pl)) } else { m.emission }
            }
        }
    }

    /// Direct light from the lights on a Lambertian surface, divided by k_d:
    /// Σ_lights L·cos/π / pdf (unbiased cone sampling; Shirley 1996), plus the environment
    /// through one cosine-distributed shadow ray when `environment`.
    pub(super) fn direct_diffuse(&mut self, s: &Interaction, environment: bool) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        let origin = s.above();
        // Splitting: the first diffuse vertex of a camera path takes `light_split` samples of
        // each area light; later vertices take one.
        let k = std::mem::replace(&mut self.light_split, 1);
        let scene = self.scene;
        match &scene.light_selection {
            Some(selection) => {
                for &li in &selection.always {
                    sum += self.light_samples(s, origin, li as usize, k);
                }
                sum += self.chosen_lights(s, origin, selection, k * PICKS_PER_SPLIT);
            }
            None => {
                for li in 0..scene.lights.len() {
                    sum += self.light_samples(s, origin, li, k);
                }
            }
        }
        if environment {
            // Cosine-weighted direction: L·(cos/π)/(cos/π) = L.
            let wi = cosine_direction(s.n, self.sampler.get_2d());
            if wi.dot(s.ng) > 0.0 {
                self.stats.shadow_rays += 1;
                if !self.scene.accel.occluded(origin, wi, 0.0, f32::INFINITY, self.time, self.stats) {
                    sum += self.scene.background;
                }
            }
        }
        sum
    }

    /// Light `li`'s part of [`Tracer::direct_diffuse`] at `s`: the mean of `k` samples (one for
    /// a delta light).
    #[inline]
    fn light_samples(&mut self, s: &Interaction, origin: Vec3A, li: usize, k: u32) -> Vec3A {
        let scene = self.scene;
        let light = &scene.lights[li];
        let Some(from) = light.seen_from(light.sample_origin(s.p, origin)) else { return Vec3A::ZERO };
        if light.is_delta() {
            return self.light_contribution(s, origin, li, from.sample(Vec2::ZERO));
        }
        self.stats.cone_samples += u64::from(k);
        // Points first, then (from three on, four lanes wide) directions and shadow rays:
        // loops without data-dependent branches overlap in the CPU. For two, half-empty
        // lanes would cost more than they save.
        let mut part = Vec3A::ZERO;
        let mut us = [Vec2::ZERO; 4];
        for first in (0..k).step_by(4) {
            let n = (k - first).min(4) as usize;
            self.sampler.get_2d_split(first, k, &mut us[..n]);
            // Inside a sphere, one by one: each point is checked against the enclosing
            // sphere before its shadow ray is traced.
            let four = if k > 2 && s.inside == NO_PRIM {
                self.light_contributions4(s, origin, li, &from, &us, n)
            } else {
                None
            };
            match four {
                Some(c) => part += c,
                None => {
                    for &u in &us[..n] {
                        part += self.light_contribution(s, origin, li, from.sample(u));
                    }
                }
            }
        }
        self.sampler.skip_dimension();
        if k == 1 { part } else { part / k as f32 }
    }

    /// `n` samples of lights chosen among many ([`LightSelection`]): each point's x picks the
    /// light (and, remapped within the choice, stays uniform for the point on it); the mean of
    /// contribution / probability.
    fn chosen_lights(&mut self, s: &Interaction, origin: Vec3A, selection: &LightSelection, n: u32) -> Vec3A {
        let scene = self.scene;
        let mut part = Vec3A::ZERO;
        let (mut us, mut xs, mut picks) = ([Vec2::ZERO; 16], [0.0f32; 16], [Pick { light: 0, prob: 0.0, u: 0.0 }; 16]);
        for first in (0..n).step_by(16) {
            let m = (n - first).min(16) as usize;
            for c in (0..m).step_by(4) {
                let e = (c + 4).min(m);
                self.sampler.get_2d_split(first + c as u32, n, &mut us[c..e]);
            }
            for (x, u) in xs[..m].iter_mut().zip(&us) {
                *x = u.x;
            }
            if !selection.pick(s.p, &xs[..m], &mut picks[..m]) {
                break;
            }
            for (pick, u) in picks[..m].iter().zip(&us) {
                if pick.prob <= 0.0 {
                    continue;
                }
                let li = pick.light as usize;
                let light = &scene.lights[li];
                let Some(from) = light.seen_from(light.sample_origin(s.p, origin)) else { continue };
                self.stats.cone_samples += u64::from(!light.is_delta());
                let ls = from.sample(Vec2::new(pick.u, u.y));
                part += self.light_contribution(s, origin, li, ls) / pick.prob;
            }
        }
        self.sampler.skip_dimension();
        part / n as f32
    }

    /// The sum of [`Tracer::light_contribution`] over the first `n` (1..=4) points `us` of
    /// area light `li` (the other lanes are ignored); `None` if the light cannot take four at
    /// once.
    #[inline]
    fn light_contributions4(
        &mut self,
        s: &Interaction,
        origin: Vec3A,
        li: usize,
        from: &LightFrom<'_>,
        us: &[Vec2; 4],
        n: usize,
    ) -> Option<Vec3A> {
        let ux = Vec4::new(us[0].x, us[1].x, us[2].x, us[3].x);
        let uy = Vec4::new(us[0].y, us[1].y, us[2].y, us[3].y);
        let ls = from.sample4(ux, uy)?;
        let [wx, wy, wz] = ls.wi;
        let cos = wx * s.n.x + wy * s.n.y + wz * s.n.z;
        let cos_g = wx * s.ng.x + wy * s.ng.y + wz * s.ng.z;
        let lanes = BVec4A::new(n > 0, n > 1, n > 2, n > 3);
        let active = cos.cmpgt(Vec4::ZERO) & cos_g.cmpgt(Vec4::ZERO) & lanes;
        let n = active.bitmask().count_ones();
        if n == 0 {
            return Some(Vec3A::ZERO);
        }
        self.stats.shadow_rays += u64::from(n);
        let tmax = ls.dist * (1.0 - SHADOW_EPSILON);
        let own = Some(Owner::Light(li as u32));
        let blocked = self.scene.accel.occluded4(origin, ls.wi, tmax, active, self.time, own, s.from, self.stats);
        let lit = Vec4::select(active & !blocked, cos, Vec4::ZERO);
        Some(ls.weight * (lit.element_sum() * FRAC_1_PI))
    }

    /// One sample of light `li` at `s`: L·cos/π / pdf if the shadow ray is clear.
    #[inline]
    fn light_contribution(&mut self, s: &Interaction, origin: Vec3A, li: usize, ls: LightSample) -> Vec3A {
        let cos = s.n.dot(ls.wi);
        if cos <= 0.0 || ls.wi.dot(s.ng) <= 0.0 {
            return Vec3A::ZERO;
        }
        // The light's own sphere never blocks its shadow ray; stop just short of its surface.
        let tmax = ls.dist * (1.0 - SHADOW_EPSILON);
        if self.blocked_by_enclosing_sphere(s, origin, ls.wi, tmax) {
            return Vec3A::ZERO;
        }
        self.stats.shadow_rays += 1;
        let own = Some(Owner::Light(li as u32));
        if self.scene.accel.occluded_from(origin, ls.wi, 0.0, tmax, self.time, own, s.from, self.stats) {
            Vec3A::ZERO
        } else {
            ls.weight * (cos * FRAC_1_PI)
        }
    }

    /// Whether the static sphere that `s` was hit inside of blocks the shadow ray from `origin`
    /// along `wi` to `tmax` (the light point lies outside it): such rays are not traced.
    #[inline]
    fn blocked_by_enclosing_sphere(&self, s: &Interaction, origin: Vec3A, wi: Vec3A, tmax: f32) -> bool {
        s.inside != NO_PRIM && self.scene.accel.sphere_separates(s.inside, origin, origin + wi * tmax)
    }

    /// Delta lights seen through the gloss or translucency lobes: k·p(ω_light)·I/d².
    /// (Area lights reach lobes by the sampled rays hitting them; delta lights cannot be hit.)
    pub(super) fn delta_lights_through_lobes(&mut self, s: &Interaction, bsdf: &Bsdf<'_>) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        for light in &self.scene.lights {
            if !light.is_delta() {
                continue;
            }
            let Some(ls) = light.sample_li(s.p, Vec2::ZERO) else {
                continue;
            };
            let origin = s.spawn_origin(ls.wi);
            let tmax = ls.dist * (1.0 - SHADOW_EPSILON) - 2.0 * s.offset();
            if self.blocked_by_enclosing_sphere(s, origin, ls.wi, tmax) {
                continue;
            }
            let lobe = bsdf.eval_lobes(ls.wi);
            if lobe.max_element() <= 0.0 {
                continue;
            }
            self.stats.shadow_rays += 1;
            if !self.scene.accel.occluded(origin, ls.wi, 0.0, tmax, self.time, self.stats) {
                sum += lobe * ls.weight;
            }
        }
        sum
    }

    /// Radiance of light `i` seen along a ray from `o` in direction `d`, weighted by the balance heuristic when
    /// the ray was drawn from a lobe with density `lobe_pdf` at a vertex that also sampled the
    /// lights (see [`Tracer::lobe_light_sampling`]).
    pub(super) fn light_seen(&self, i: u32, o: Vec3A, d: Vec3A, lobe_pdf: Option<f32>) -> Vec3A {
        let light = &self.scene.lights[i as usize];
        match lobe_pdf {
            None => light.radiance(),
            Some(pg) => {
                let pl = light.pdf_li(o, d);
                if pl == 0.0 {
                    return light.radiance();
                }
                light.radiance() * (pg / (pg + pl))
            }
        }
    }

    /// Area lights through the reflected lobe (of weight `wr`) by light sampling, combined
    /// with lobe sampling by the balance heuristic (Veach 1997): Σ k_r·p_g(ω)·L·w_l/p_l with
    /// w_l = p_l/(p_l + c·p_g), where `c` is the probability that the lobe technique is used
    /// at this vertex. Wide lobes (small N) see small bright lights mostly through this term
    /// instead of as fireflies.
    pub(super) fn lobe_light_sampling(&mut self, s: &Interaction, bsdf: &Bsdf<'_>, wr: Vec3A, c: f32) -> Vec3A {
        let mut sum = Vec3A::ZERO;
        let origin = s.above();
        for (li, light) in self.scene.lights.iter().enumerate() {
            if light.is_delta() {
                continue;
            }
            self.stats.cone_samples += 1;
            let u = self.sampler.get_2d();
            let Some(ls) = light.sample_li(light.sample_origin(s.p, origin), u) else { continue };
            if ls.wi.dot(s.ng) <= 0.0 {
                continue;
            }
            let tmax = ls.dist * (1.0 - SHADOW_EPSILON);
            if self.blocked_by_enclosing_sphere(s, origin, ls.wi, tmax) {
                continue;
            }
            let pg = bsdf.reflected_pdf(ls.wi);
            if pg <= 0.0 {
                continue;
            }
            let pl = ls.pdf.unwrap_or_else(|| light.pdf_li(s.p, ls.wi));
            self.stats.shadow_rays += 1;
            let own = Some(Owner::Light(li as u32));
            if !self.scene.accel.occluded_from(origin, ls.wi, 0.0, tmax, self.time, own, NO_PRIM, self.stats) {
                // ls.weight = L / p_l.
                sum += wr * ls.weight * (pg * pl / (pl + c * pg));
            }
        }
        sum
    }
}
