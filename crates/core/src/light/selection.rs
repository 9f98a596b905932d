//! Many lights: a diffuse hit samples a few of them, chosen in proportion to an estimate of
//! their unoccluded irradiance there, instead of every one. Sampling every light costs a shadow
//! ray per light and hit, which pays for a handful (thirteen similar lights: `bench/variants`
//! V10, 0.05 of Mitsuba's time) and not for hundreds (400 small lights: 200 rays a sample).
//!
//! The estimate for a light of power Φ whose bounds have centre c and half-diagonal r is
//! lum(Φ) / max(|p − c|², r²): the irradiance of a point source, capped near the light. Any
//! estimate that is positive wherever the light can contribute keeps the sum unbiased, since
//! each pick counts its light's contribution over its probability. Lights at infinity
//! (directional, environment) have no distance and are sampled at every hit as before.

use super::Light;
use crate::bsdf::luminance;
use glam::Vec3A;

/// More lights than this make a scene choose among them.
pub const MANY_LIGHTS: usize = 16;

/// Light samples per diffuse hit, for each sample per light the split asks for: with k = 1,
/// four lights of the many are sampled at every diffuse hit.
pub const PICKS_PER_SPLIT: u32 = 4;

/// A local light as the choice sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Local {
    light: u32,
    center: Vec3A,
    r2: f32,
    lum: f32,
}

/// The lights of a scene with more than [`MANY_LIGHTS`], for choosing among them.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSelection {
    local: Vec<Local>,
    /// Lights at infinity, sampled at every hit.
    pub always: Vec<u32>,
}

/// A chosen light: its index, the probability of the choice, and the pick's number remapped
/// to [0, 1) within the choice (uniform again, for sampling a point on the light).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pick {
    /// Index of the light in the scene.
    pub light: u32,
    /// Probability of choosing it.
    pub prob: f32,
    /// The pick's number remapped within the choice.
    pub u: f32,
}

impl LightSelection {
    /// `None` for scenes of at most [`MANY_LIGHTS`] lights (they sample every light).
    #[must_use]
    pub fn new(lights: &[Light]) -> Option<Self> {
        if lights.len() <= MANY_LIGHTS {
            return None;
        }
        let (mut local, mut always) = (Vec::new(), Vec::new());
        for (i, l) in lights.iter().enumerate() {
            let (lo, hi) = l.bounds();
            if !(lo.is_finite() && hi.is_finite()) {
                always.push(i as u32);
                continue;
            }
            let lum = luminance(l.power());
            if lum > 0.0 && lum.is_finite() {
                let r2 = ((hi - lo) * 0.5).length_squared().max(1e-12);
                local.push(Local { light: i as u32, center: (lo + hi) * 0.5, r2, lum });
            }
        }
        Some(Self { local, always })
    }

    /// The estimate of local light `j` at `p`.
    #[inline]
    fn weight(l: &Local, p: Vec3A) -> f32 {
        l.lum / (p - l.center).length_squared().max(l.r2)
    }

    /// Chooses a local light for each number of `us` (in [0, 1)) at `p`, into `out` (same
    /// length); returns false if no local light can contribute. One pass over the lights for
    /// all picks: the numbers are taken in increasing order.
    pub fn pick(&self, p: Vec3A, us: &[f32], out: &mut [Pick]) -> bool {
        let total: f32 = self.local.iter().map(|l| Self::weight(l, p)).sum();
        if !(total > 0.0 && total.is_finite()) {
            return false;
        }
        let mut order: [usize; 16] = std::array::from_fn(|i| i);
        let order = &mut order[..us.len()];
        order.sort_unstable_by(|&a, &b| us[a].total_cmp(&us[b]));
        let (mut next, mut below) = (0, 0.0f32);
        let last = self.local.len() - 1;
        for (j, l) in self.local.iter().enumerate() {
            let w = Self::weight(l, p);
            while next < order.len() {
                let k = order[next];
                let t = us[k] * total;
                if t >= below + w && j < last {
                    break;
                }
                let u = if w > 0.0 { ((t - below) / w).clamp(0.0, 1.0 - f32::EPSILON / 2.0) } else { 0.5 };
                out[k] = Pick { light: l.light, prob: w / total, u };
                next += 1;
            }
            below += w;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{PointLight, SphereLight};

    fn lights() -> Vec<Light> {
        (0..24)
            .map(|i| {
                let f = i as f32;
                let c = Vec3A::new((f * 1.7).sin() * 4.0, 2.0 + (f * 0.9).cos(), (f * 2.3).cos() * 4.0);
                if i % 3 == 0 {
                    Light::Point(PointLight { position: c, intensity: Vec3A::splat(1.0 + f) })
                } else {
                    Light::Sphere(SphereLight { center: c, radius: 0.1 + 0.02 * f, radiance: Vec3A::splat(5.0 + f) })
                }
            })
            .collect()
    }

    #[test]
    fn few_lights_choose_nothing_many_do() {
        assert!(LightSelection::new(&lights()[..MANY_LIGHTS]).is_none());
        let sel = LightSelection::new(&lights()).unwrap();
        assert_eq!((sel.local.len(), sel.always.len()), (24, 0));
    }

    #[test]
    fn picks_follow_their_probabilities_chi_square() {
        let sel = LightSelection::new(&lights()).unwrap();
        let p = Vec3A::new(0.5, 0.0, -1.0);
        let n = 200_000;
        let mut counts = [0u32; 24];
        let mut remapped = [0u32; 10];
        let mut probs = [0.0f32; 24];
        let mut h = 1u64;
        for _ in 0..n / 16 {
            let us: [f32; 16] = std::array::from_fn(|_| {
                h = crate::sampling::mix64(h);
                (h >> 40) as f32 / (1u64 << 24) as f32
            });
            let mut out = [Pick { light: 0, prob: 0.0, u: 0.0 }; 16];
            assert!(sel.pick(p, &us, &mut out));
            for o in out {
                counts[o.light as usize] += 1;
                probs[o.light as usize] = o.prob;
                remapped[((o.u * 10.0) as usize).min(9)] += 1;
            }
        }
        let total: f32 = sel.local.iter().map(|l| LightSelection::weight(l, p)).sum();
        let mut chi2 = 0.0;
        for (j, l) in sel.local.iter().enumerate() {
            let expect = f64::from(LightSelection::weight(l, p) / total) * f64::from(n);
            if counts[l.light as usize] > 0 {
                assert!((probs[l.light as usize] * total - LightSelection::weight(l, p)).abs() < 1e-4 * total, "{j}");
            }
            chi2 += (f64::from(counts[l.light as usize]) - expect).powi(2) / expect;
        }
        // 23 degrees of freedom: the 99.99th percentile is about 58.
        assert!(chi2 < 58.0, "choices: chi2 {chi2} over 24 lights");
        let chi2u: f64 =
            remapped.iter().map(|&c| (f64::from(c) - f64::from(n) / 10.0).powi(2) / (f64::from(n) / 10.0)).sum();
        assert!(chi2u < 36.0, "remapped numbers not uniform: chi2 {chi2u} over 10 bins");
    }
}
