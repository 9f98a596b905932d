//! Following one lobe per hit, as the path tracer and the photon tracer do: the lobe is chosen
//! in proportion to its weight's luminance, then its direction drawn; diffuse bounces of the
//! path tracer may also aim at the scene's specular spheres (a mixture, still unbiased).

use super::Tracer;
use crate::bsdf::{Bsdf, LobeKind};
use crate::interaction::{Interaction, Ray};
use crate::math::Frame;
use crate::sampling::warp::{Cone, cosine_hemisphere};
use glam::Vec3A;
use std::f32::consts::FRAC_1_PI;

/// A sampled bounce: the new ray, the throughput factor, and the lobe that scattered it with
/// its density (`None` for delta lobes).
pub(super) struct Bounce {
    pub ray: Ray,
    pub weight: Vec3A,
    pub kind: LobeKind,
    pub pdf: Option<f32>,
}

impl Tracer<'_> {
    /// Chooses the diffuse, reflected or transmitted lobe with probability proportional to
    /// `probs` (luminances; their sum > 0) and samples its direction. The throughput factor is
    /// k/P(lobe); `None` if the direction carries nothing.
    #[inline(always)]
    pub(super) fn sample_bounce(
        &mut self,
        s: &Interaction,
        bsdf: &Bsdf<'_>,
        (pd, pr, pt): (f32, f32, f32),
    ) -> Option<Bounce> {
        let total = pd + pr + pt;
        let u = self.sampler.get_1d() * total;
        let time = self.time;
        if u < pd {
            let diffuse = bsdf.diffuse()?;
            if self.aim_specular && !self.scene.specular_spheres.is_empty() {
                return self.diffuse_bounce_aimed(diffuse.kd, s, u / pd, total / pd);
            }
            let b = diffuse.sample(s.n, s.ng, self.sampler.get_2d())?;
            Some(Bounce { ray: s.spawn_above(b.wi, time), weight: b.weight * (total / pd), kind: b.kind, pdf: b.pdf })
        } else if u < pd + pr {
            let u = self.lobe_u(bsdf.reflected_needs_u());
            let b = bsdf.sample_reflected(u)?;
            Some(Bounce { ray: s.spawn_above(b.wi, time), weight: b.weight * (total / pr), kind: b.kind, pdf: b.pdf })
        } else {
            let u = self.lobe_u(bsdf.transmitted_needs_u());
            let b = bsdf.sample_transmitted(u)?;
            Some(Bounce { ray: s.spawn(b.wi, time), weight: b.weight * (total / pt), kind: b.kind, pdf: b.pdf })
        }
    }

    /// A diffuse bounce drawn from a mixture: with probability 1/2 the cosine lobe, else
    /// uniformly in the cone of one of the scene's specular spheres (picked uniformly among
    /// those `s.p` is outside of). The weight f·cos/p uses the mixture density of the direction
    /// (one-sample balance heuristic), so the estimate stays unbiased while caustic paths
    /// (diffuse ← glass/mirror ← light), which cosine sampling rarely finds, get sampled where
    /// they come from. `v` in [0, 1) picks the strategy and sphere; `lobe` = total / pd.
    fn diffuse_bounce_aimed(&mut self, kd: Vec3A, s: &Interaction, v: f32, lobe: f32) -> Option<Bounce> {
        // (Axis towards each sphere's centre, its cone); only the chosen cone needs a frame.
        let mut cones = [(Vec3A::Z, Cone { cos_max: 1.0, one_minus_cos_max: 0.0 }); crate::scene::MAX_SPECULAR_SPHERES];
        let mut n = 0;
        for &(c, r) in &self.scene.specular_spheres {
            let to_c = c - s.p;
            let d = to_c.length();
            if d > r * (1.0 + 1e-4) {
                cones[n] = (to_c / d, Cone::subtended_by_sphere(r, d));
                n += 1;
            }
        }
        let cones = &cones[..n];
        let u = self.sampler.get_2d();
        let pc = if n == 0 { 0.0 } else { 0.5 };
        let wi = if v < pc {
            let j = ((v / pc * n as f32) as usize).min(n - 1);
            let (axis, cone) = cones[j];
            Frame::from_z(axis).to_world(cone.sample(u))
        } else {
            Frame::from_z(s.n).to_world(cosine_hemisphere(u))
        };
        let cos = wi.dot(s.n);
        if cos <= 0.0 || wi.dot(s.ng) <= 0.0 {
            return None;
        }
        let p_cone: f32 = cones
            .iter()
            .filter(|(axis, cone)| wi.dot(*axis) >= cone.cos_max)
            .map(|(_, cone)| 1.0 / cone.solid_angle())
            .sum::<f32>()
            / n.max(1) as f32;
        let pdf = (1.0 - pc) * cos * FRAC_1_PI + pc * p_cone;
        Some(Bounce {
            ray: s.spawn_above(wi, self.time),
            weight: kd * (cos * FRAC_1_PI / pdf * lobe),
            kind: LobeKind::Diffuse,
            pdf: Some(pdf),
        })
    }
}
