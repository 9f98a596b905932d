//! An unbiased path tracer, the reference: next-event estimation for the diffuse lobe, one lobe
//! followed per hit (chosen by weight; heavy paths on smooth glass follow both), MIS between
//! gloss-lobe and light sampling, caustic connections at diffuse hits (`caustic`), Russian
//! roulette past four bounces.

use super::caustic::{CAUSTIC_WEIGHT, ChainShare, TargetCones, passes_chain};
use super::direct::LightCount;
use super::{Integrator, Tracer};
use crate::accel::Owner;
use crate::bsdf::{Bsdf, LobeKind, luminance};
use crate::interaction::{Interaction, Ray};
use glam::{Vec2, Vec3A};
use std::borrow::Cow;

/// The path tracer.
pub(super) struct Path;

impl Integrator for Path {
    fn li(&self, t: &mut Tracer<'_>, ray: &Ray) -> Vec3A {
        if t.scene.features.hit_lookups {
            t.path_from::<true>(*ray, Vec3A::ONE, LightCount::Full, ChainShare::FULL, 1)
        } else {
            t.path_from::<false>(*ray, Vec3A::ONE, LightCount::Full, ChainShare::FULL, 1)
        }
    }
}

impl Tracer<'_> {
    /// The path tracer from `ray` with throughput `beta` at segment `depth`; `light_weight`
    /// says how a light hit by `ray` counts, and `caustic` how a light reached through delta
    /// lobes since the last diffuse bounce does (see [`ChainShare`]); `LOOKUPS`:
    /// the scene's `hit_lookups`.
    fn path_from<const LOOKUPS: bool>(
        &mut self,
        mut ray: Ray,
        mut beta: Vec3A,
        mut light_weight: LightCount,
        mut caustic: ChainShare,
        mut depth: u32,
    ) -> Vec3A {
        let scene = self.scene;
        let mut l = Vec3A::ZERO;
        loop {
            let Some(hit) = scene.accel.intersect_ray(&ray, self.stats) else {
                // A uniform background is reached only by escaping rays in the path tracer; an
                // environment map is also sampled as a light.
                l += beta * if LOOKUPS { self.escaped(&ray, light_weight) } else { scene.background };
                break;
            };
            let m = match hit.owner {
                Owner::Light(i) => {
                    if ray.d.dot(hit.surface.ng) < 0.0 {
                        match light_weight {
                            LightCount::Full => {
                                let w = self.chain_weight(&caustic, i, &ray, hit.surface.t, hit.surface.ng);
                                l +=
                                    beta * scene.lights[i as usize].radiance() * (w * self.view_weight(i, depth, &ray));
                            }
                            LightCount::Mis(pdf) => l += beta * self.light_seen(i, ray.o, ray.d, Some(pdf)),
                            LightCount::None => {}
                        }
                    }
                    break;
                }
                Owner::Surface(m) if !LOOKUPS => Cow::Borrowed(&scene.materials[m as usize]),
                Owner::Surface(m) => scene.material_at(m, &hit, &ray),
            };
            let s = Interaction::new(&scene.accel, &ray, &hit);
            l += beta * if LOOKUPS { self.surface_emission(&m, &ray, &hit, light_weight) } else { m.emission };
            if depth >= self.max_depth {
                break;
            }
            let bsdf = Bsdf::new(&m, &s, ray.d);
            let (pd, pr, pt) = bsdf.lobe_weights();
            let total = pd + pr + pt;
            // Connections made here, with whom the path's own diffuse bounce shares caustics, and
            // at the camera ray's hit of an index with light paths, 1 / p_cam (else 0).
            let mut connections = None;
            let lt_cam = match self.light_paths {
                Some((paths, _)) if depth == 1 => paths.inverse_camera_density(scene, ray.d, s.ng, hit.surface.t),
                _ => 0.0,
            };
            if let Some(diffuse) = bsdf.diffuse() {
                l += beta * diffuse.kd * self.direct_diffuse(&s, false);
                // Where light paths reach the camera ray's hit they take the connections' place
                // (as much error for a quarter to a third less time on the caustic variants).
                if self.connect_caustics
                    && lt_cam == 0.0
                    && pd > 0.0
                    && !scene.caustic_targets.is_empty()
                    && luminance(beta) >= CAUSTIC_WEIGHT
                {
                    let cones = TargetCones::around(&scene.caustic_targets, s.p);
                    if !cones.is_empty() {
                        l += beta * self.caustic_connections::<LOOKUPS>(&s, diffuse.kd, pd / total, depth, &cones);
                        connections = Some(cones);
                    }
                }
            }
            if scene.features.lobes_see_delta_lights && bsdf.has_lobe_density() {
                l += beta * self.delta_lights_through_lobes(&s, &bsdf);
            }
            if total <= 0.0 {
                break;
            }
            let mis = bsdf.reflection_has_density() && scene.features.area_lights && pr > 0.0;
            if mis {
                l += beta * self.lobe_light_sampling(&s, &bsdf, bsdf.reflected_weight(), pr / total);
            }
            if bsdf.is_smooth_dielectric(pd, pr, pt) && self.split(luminance(beta)) {
                // A heavy path on smooth glass follows both the reflected and the refracted ray,
                // weighted by Fresnel, instead of choosing one (Cook's tree, and the kit's
                // reference): the highlight and what shows through lose the coin-flip noise.
                if let Some(b) = bsdf.sample_reflected(Vec2::ZERO) {
                    self.stats.secondary_rays += 1;
                    l += self.path_from::<LOOKUPS>(
                        s.spawn_above(b.wi, self.time),
                        beta * b.weight,
                        LightCount::Full,
                        caustic,
                        depth + 1,
                    );
                }
                if let Some(b) = bsdf.sample_transmitted(Vec2::ZERO) {
                    self.stats.secondary_rays += 1;
                    l += self.path_from::<LOOKUPS>(
                        s.spawn(b.wi, self.time),
                        beta * b.weight,
                        LightCount::Full,
                        caustic,
                        depth + 1,
                    );
                }
                break;
            }
            let Some(b) = self.sample_bounce(&s, &bsdf, (pd, pr, pt)) else { break };
            caustic = match (b.kind, b.pdf) {
                (LobeKind::Diffuse, Some(p)) if connections.is_some() || lt_cam > 0.0 => {
                    ChainShare::after_bounce(p * pd / total, connections.as_ref(), b.ray.d, s.ng, lt_cam)
                }
                _ if passes_chain(&bsdf, pd) => caustic,
                _ => ChainShare::FULL,
            };
            beta *= b.weight;
            ray = b.ray;
            light_weight = match (b.kind, b.pdf) {
                (LobeKind::Diffuse, _) => LightCount::None,
                (LobeKind::Reflected, Some(p)) if mis => LightCount::Mis(p * pr / total),
                _ => LightCount::Full,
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
