//! The reflected lobe: a perfect mirror, or the seed's gloss lobe about the mirror direction
//! (Shirley: p(θ) = (N+2)/(8π)·cos^N(θ/2), a density over the whole sphere).

use crate::math::{Frame, reflect};
use crate::sampling::warp::{gloss_lobe, gloss_lobe_pdf};
use glam::{Vec2, Vec3A};

/// How a material reflects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reflection {
    /// Perfect mirror (a delta lobe: draws no numbers).
    Mirror,
    /// The gloss lobe of exponent N.
    Gloss(f32),
}

impl Reflection {
    /// The lobe for a gloss exponent (`None`: a mirror).
    #[must_use]
    pub fn from_exponent(n: Option<f32>) -> Self {
        n.map_or(Self::Mirror, Self::Gloss)
    }

    /// Whether this is a delta lobe.
    #[inline]
    #[must_use]
    pub fn is_delta(self) -> bool {
        matches!(self, Self::Mirror)
    }

    /// A reflected direction for a ray of direction `d` on shading normal `n`, and its
    /// density (`None` for the mirror). `u` is ignored by the mirror.
    #[inline]
    #[must_use]
    pub fn sample(self, d: Vec3A, n: Vec3A, u: Vec2) -> (Vec3A, Option<f32>) {
        let r = reflect(d, n);
        match self {
            Self::Mirror => (r, None),
            Self::Gloss(e) => {
                let (local, pdf) = gloss_lobe(e, u);
                (Frame::from_z(r).to_world(local).normalize(), Some(pdf))
            }
        }
    }

    /// Density of `wi` (0 for the mirror). The lobe is its own scattering distribution, so
    /// this is also what `eval` gives per unit weight.
    #[inline]
    #[must_use]
    pub fn pdf(self, d: Vec3A, n: Vec3A, wi: Vec3A) -> f32 {
        match self {
            Self::Mirror => 0.0,
            Self::Gloss(e) => gloss_lobe_pdf(e, Frame::from_z(reflect(d, n)).to_local(wi)),
        }
    }
}
