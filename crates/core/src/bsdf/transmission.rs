//! The transmitted lobe: clear refraction, or the translucency lobe about the refracted
//! direction (Lawrence: p(θ) = (N+1)/(2π)·cos^N θ). On total internal reflection the
//! transmitted share follows the mirror direction instead.

use crate::math::{Frame, reflect, refract};
use crate::sampling::warp::{cosine_power_lobe, cosine_power_lobe_pdf};
use glam::{Vec2, Vec3A};

/// How a material transmits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transmission {
    /// Clear refraction (a delta lobe: draws no numbers).
    Clear,
    /// The translucency lobe of exponent N.
    Translucent(f32),
}

impl Transmission {
    /// The lobe for a translucency exponent (`None`: clear).
    #[must_use]
    pub fn from_exponent(n: Option<f32>) -> Self {
        n.map_or(Self::Clear, Self::Translucent)
    }

    /// Whether this is a delta lobe.
    #[inline]
    #[must_use]
    pub fn is_delta(self) -> bool {
        matches!(self, Self::Clear)
    }

    /// A transmitted direction for a ray of direction `d` on shading normal `n` with relative
    /// index `eta`, and whether it refracts (false on total internal reflection).
    #[inline]
    #[must_use]
    pub fn sample(self, d: Vec3A, n: Vec3A, eta: f32, u: Vec2) -> (Vec3A, bool) {
        let (axis, through) = match refract(d, n, eta) {
            Some(t) => (t, true),
            None => (reflect(d, n), false),
        };
        let w = match self {
            Self::Clear => axis,
            Self::Translucent(e) => Frame::from_z(axis).to_world(cosine_power_lobe(e, u)).normalize(),
        };
        (w, through)
    }

    /// Density of `wi` about the refracted direction (0 when clear or on total internal
    /// reflection); also the scattering per unit weight, as for the gloss lobe.
    #[inline]
    #[must_use]
    pub fn pdf(self, d: Vec3A, n: Vec3A, eta: f32, wi: Vec3A) -> f32 {
        match (self, refract(d, n, eta)) {
            (Self::Translucent(e), Some(t)) => cosine_power_lobe_pdf(e, Frame::from_z(t).to_local(wi)),
            _ => 0.0,
        }
    }
}
