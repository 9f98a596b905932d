//! Following one lobe per hit, as the path tracer and the photon tracer do: the lobe is chosen
//! in proportion to its weight's luminance, then its direction drawn.

use super::Tracer;
use crate::bsdf::{Bsdf, LobeKind};
use crate::interaction::{Interaction, Ray};
use glam::Vec3A;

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
            let b = bsdf.diffuse()?.sample(s.n, s.ng, self.sampler.get_2d())?;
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
}
