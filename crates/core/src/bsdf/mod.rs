//! Scattering at a surface hit: the seed's material as a sum of lobes (Lambertian, reflected,
//! transmitted) with weights k_d, k_r and k_t, the last two optionally split by Fresnel.
//!
//! Each lobe lives in its own file and answers the same three questions: draw a direction from
//! uniform numbers `u` (`sample`), the scattering distribution times the cosine towards a
//! direction (`eval`), and the density of drawing it (`pdf`). A lobe's weight is the
//! scattering distribution divided by its pdf, so a sampled direction carries `k` (the seed's
//! lobes are their own densities). Delta lobes (mirror, clear refraction) have no density:
//! they draw no numbers and `eval`/`pdf` are zero.
//!
//! [`Bsdf`] is a material at one hit, built by the integrators for the incoming direction. It
//! is the only place that knows which lobes a material has; integrators ask it.

pub mod diffuse;
mod reflection;
mod transmission;

pub use diffuse::Diffuse;
pub use reflection::Reflection;
pub use transmission::Transmission;

use crate::interaction::Interaction;
use crate::material::Material;
use crate::math::fresnel_dielectric;
use glam::{Vec2, Vec3A};

/// Luminance weights (Rec. 709).
#[inline]
#[must_use]
pub fn luminance(c: Vec3A) -> f32 {
    c.dot(Vec3A::new(0.2126, 0.7152, 0.0722))
}

/// Which lobe of a material scattered a direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeKind {
    /// The Lambertian lobe.
    Diffuse,
    /// The reflected lobe (mirror or gloss).
    Reflected,
    /// The transmitted lobe (clear or translucent; reflected on total internal reflection).
    Transmitted,
}

/// A direction drawn from a lobe.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Unit direction away from the surface.
    pub wi: Vec3A,
    /// Scattering distribution · cos / pdf: what the direction's radiance is multiplied by.
    pub weight: Vec3A,
    /// Density of `wi` under the lobe that drew it; `None` for a delta lobe.
    pub pdf: Option<f32>,
    /// The lobe that drew it.
    pub kind: LobeKind,
}

/// A material at one surface hit, for one incoming direction.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf<'a> {
    material: &'a Material,
    /// The hit (normals on the side of the incoming ray).
    si: &'a Interaction,
    /// Incoming ray direction (towards the surface).
    d: Vec3A,
    /// Reflected and transmitted weights after Fresnel.
    kr: Vec3A,
    kt: Vec3A,
    /// Relative index of refraction across the surface along `d`.
    eta: f32,
}

impl<'a> Bsdf<'a> {
    /// `material` hit by a ray of direction `d` at `si`.
    #[inline]
    #[must_use]
    pub fn new(material: &'a Material, si: &'a Interaction, d: Vec3A) -> Self {
        let m = material;
        let eta = if si.front { 1.0 / m.ior } else { m.ior };
        let (kr, kt) = if m.fresnel {
            let f = fresnel_dielectric(-d.dot(si.n), eta);
            (m.kr * f, m.kt * (1.0 - f))
        } else {
            (m.kr, m.kt)
        };
        Self { material, si, d, kr, kt, eta }
    }

    /// The Lambertian lobe, if the material has one.
    #[inline]
    #[must_use]
    pub fn diffuse(&self) -> Option<Diffuse> {
        let kd = self.material.kd;
        (kd.max_element() > 0.0).then_some(Diffuse { kd })
    }

    /// Weight of the reflected lobe at this hit (k_r, after Fresnel).
    #[inline]
    #[must_use]
    pub fn reflected_weight(&self) -> Vec3A {
        self.kr
    }

    /// Weight of the transmitted lobe at this hit (k_t, after Fresnel).
    #[inline]
    #[must_use]
    pub fn transmitted_weight(&self) -> Vec3A {
        self.kt
    }

    /// Whether the reflected lobe has a density (gloss), so that light sampling can be
    /// combined with it.
    #[inline]
    #[must_use]
    pub fn reflection_has_density(&self) -> bool {
        !self.material.reflection.is_delta()
    }

    /// Whether the reflected or the transmitted lobe has a density (point lights reach it
    /// through [`Bsdf::eval_lobes`]).
    #[inline]
    #[must_use]
    pub fn has_lobe_density(&self) -> bool {
        !self.material.reflection.is_delta() || !self.material.transmission.is_delta()
    }

    /// Whether this is smooth glass: no diffuse lobe, and both a mirror and a clear
    /// transmitted lobe with weight.
    #[inline]
    #[must_use]
    pub fn is_smooth_dielectric(&self, pd: f32, pr: f32, pt: f32) -> bool {
        pd <= 0.0
            && pr > 0.0
            && pt > 0.0
            && self.material.reflection.is_delta()
            && self.material.transmission.is_delta()
    }

    /// Whether sampling the reflected lobe needs uniform numbers.
    #[inline]
    #[must_use]
    pub fn reflected_needs_u(&self) -> bool {
        !self.material.reflection.is_delta()
    }

    /// Whether sampling the transmitted lobe needs uniform numbers.
    #[inline]
    #[must_use]
    pub fn transmitted_needs_u(&self) -> bool {
        !self.material.transmission.is_delta()
    }

    /// A reflected direction (mirror, or drawn from the gloss lobe with `u`), weighted k_r;
    /// `None` if it falls below the surface (it carries nothing).
    #[inline]
    #[must_use]
    pub fn sample_reflected(&self, u: Vec2) -> Option<BsdfSample> {
        let (wi, pdf) = self.material.reflection.sample(self.d, self.si.n, u);
        (wi.dot(self.si.ng) > 0.0).then_some(BsdfSample { wi, weight: self.kr, pdf, kind: LobeKind::Reflected })
    }

    /// A transmitted direction (clear, or drawn from the translucency lobe with `u`), weighted
    /// k_t; `None` if it ends on the wrong side. On total internal reflection it follows the
    /// mirror direction and stays on the incoming side.
    #[inline]
    #[must_use]
    pub fn sample_transmitted(&self, u: Vec2) -> Option<BsdfSample> {
        let (wi, through) = self.material.transmission.sample(self.d, self.si.n, self.eta, u);
        let side = wi.dot(self.si.ng);
        ((through && side < 0.0) || (!through && side > 0.0)).then_some(BsdfSample {
            wi,
            weight: self.kt,
            pdf: None,
            kind: LobeKind::Transmitted,
        })
    }

    /// Density of `wi` under the reflected lobe (0 for a mirror).
    #[inline]
    #[must_use]
    pub fn reflected_pdf(&self, wi: Vec3A) -> f32 {
        self.material.reflection.pdf(self.d, self.si.n, wi)
    }

    /// The reflected and transmitted lobes' scattering towards `wi` (k·p(ω); the diffuse lobe
    /// and delta lobes excluded): how a point light is seen through them.
    #[inline]
    #[must_use]
    pub fn eval_lobes(&self, wi: Vec3A) -> Vec3A {
        if wi.dot(self.si.ng) > 0.0 {
            if self.kr.max_element() > 0.0 && !self.material.reflection.is_delta() {
                return self.kr * self.material.reflection.pdf(self.d, self.si.n, wi);
            }
        } else if self.kt.max_element() > 0.0 && !self.material.transmission.is_delta() {
            return self.kt * self.material.transmission.pdf(self.d, self.si.n, self.eta, wi);
        }
        Vec3A::ZERO
    }

    /// Luminances of the diffuse, reflected and transmitted weights: the probabilities (up to
    /// their sum) with which integrators that follow one lobe per hit choose it.
    #[inline]
    #[must_use]
    pub fn lobe_weights(&self) -> (f32, f32, f32) {
        (luminance(self.material.kd), luminance(self.kr), luminance(self.kt))
    }
}
