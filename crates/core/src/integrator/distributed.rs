//! Cook, Porter and Carpenter 1984: at every hit, direct light at the diffuse lobe (cone-
//! sampled shadow rays), one reflected ray (mirror, or drawn from the gloss lobe) and one
//! transmitted ray (clear, or drawn from the translucency lobe). The effects add no rays:
//! each sample draws one lens point, one time, one point per light and one lobe direction per
//! hit. Diffuse surfaces get no indirect light (unless the photon integrator adds it).

use super::direct::LightCount;
use super::{Integrator, Tracer};
use crate::accel::Owner;
use crate::bsdf::{Bsdf, luminance};
use crate::interaction::{Interaction, Ray};
use glam::Vec3A;
use std::borrow::Cow;

/// Cook's distributed ray tracer.
pub(super) struct Distributed;

impl Integrator for Distributed {
    fn li(&self, t: &mut Tracer<'_>, ray: &Ray) -> Vec3A {
        t.distributed_tree(ray)
    }
}

impl Tracer<'_> {
    /// Cook's ray tree from a camera ray, specialised on the scene's `hit_lookups`.
    pub(super) fn distributed_tree(&mut self, ray: &Ray) -> Vec3A {
        if self.scene.features.hit_lookups {
            self.distributed::<true>(ray, 1, 1.0, None)
        } else {
            self.distributed::<false>(ray, 1, 1.0, None)
        }
    }

    /// Radiance along `ray` at tree depth `depth`, where the path from the camera has weight
    /// `path` (see [`Tracer::split`]). `lobe_pdf`: density of `ray.d` if it was
    /// drawn from a lobe whose vertex also sampled the lights (for the MIS weight of a light
    /// it hits). `LOOKUPS`: the scene's `hit_lookups` (without them, a hit's material is the
    /// table's, its emission the material's and an escaped ray sees the background).
    fn distributed<const LOOKUPS: bool>(&mut self, ray: &Ray, depth: u32, path: f32, lobe_pdf: Option<f32>) -> Vec3A {
        let scene = self.scene;
        let Some(hit) = scene.accel.intersect_ray(ray, self.stats) else {
            if !LOOKUPS {
                return scene.background;
            }
            return self.escaped(ray, lobe_pdf.map_or(LightCount::Full, LightCount::Mis));
        };
        let m = match hit.owner {
            Owner::Light(i) => {
                return if ray.d.dot(hit.surface.ng) < 0.0 {
                    self.light_seen(i, ray.o, ray.d, lobe_pdf) * self.view_weight(i, depth, ray)
                } else {
                    Vec3A::ZERO
                };
            }
            Owner::Surface(m) if !LOOKUPS => Cow::Borrowed(&scene.materials[m as usize]),
            Owner::Surface(m) => scene.material_at(m, &hit, ray),
        };
        let s = Interaction::new(&scene.accel, ray, &hit);
        let mut l = match lobe_pdf {
            Some(pg) if LOOKUPS => self.surface_emission(&m, ray, &hit, LightCount::Mis(pg)),
            _ => m.emission,
        };
        if depth >= self.max_depth {
            return l;
        }
        let bsdf = Bsdf::new(&m, &s, ray.d);
        if let Some(diffuse) = bsdf.diffuse() {
            l += diffuse.kd * (self.direct_diffuse(&s, scene.features.environment) + self.photon_estimate(&s, depth));
        }
        let (mut wr, mut wt) = (bsdf.reflected_weight(), bsdf.transmitted_weight());
        if wr.max_element() <= 0.0 && wt.max_element() <= 0.0 {
            return l;
        }
        if scene.features.lobes_see_delta_lights && bsdf.has_lobe_density() {
            l += self.delta_lights_through_lobes(&s, &bsdf);
        }
        if wr.max_element() > 0.0 && wt.max_element() > 0.0 && !self.split(path) {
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
            let mis = bsdf.reflection_has_density() && scene.features.area_lights;
            if mis {
                l += self.lobe_light_sampling(&s, &bsdf, wr, 1.0);
            }
            let u = self.lobe_u(bsdf.reflected_needs_u());
            if let Some(b) = bsdf.sample_reflected(u) {
                self.stats.secondary_rays += 1;
                l += wr
                    * self.distributed::<LOOKUPS>(
                        &s.spawn_above(b.wi, self.time),
                        depth + 1,
                        path * luminance(wr),
                        if mis { b.pdf } else { None },
                    );
            }
        }
        if wt.max_element() > 0.0 {
            let u = self.lobe_u(bsdf.transmitted_needs_u());
            if let Some(b) = bsdf.sample_transmitted(u) {
                self.stats.secondary_rays += 1;
                l += wt * self.distributed::<LOOKUPS>(&s.spawn(b.wi, self.time), depth + 1, path * luminance(wt), None);
            }
        }
        l
    }
}
