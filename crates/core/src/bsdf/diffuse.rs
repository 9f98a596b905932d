//! The Lambertian lobe: f = k_d/π, directions drawn cosine-weighted about the shading normal.

use super::{BsdfSample, LobeKind};
use crate::math::Frame;
use crate::sampling::warp::cosine_hemisphere;
use glam::{Vec2, Vec3A};
use std::f32::consts::FRAC_1_PI;

/// A Lambertian lobe of reflectance `kd`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diffuse {
    /// Reflectance k_d.
    pub kd: Vec3A,
}

impl Diffuse {
    /// A cosine-distributed direction about `n` (weight k_d: f·cos/pdf); `None` if it falls
    /// below the geometric normal `ng` (a shading normal can tilt past it).
    #[inline]
    #[must_use]
    pub fn sample(&self, n: Vec3A, ng: Vec3A, u: Vec2) -> Option<BsdfSample> {
        let wi = cosine_direction(n, u);
        (wi.dot(ng) > 0.0).then_some(BsdfSample { wi, weight: self.kd, pdf: Some(pdf(n, wi)), kind: LobeKind::Diffuse })
    }

    /// f·cos towards `wi`: k_d·cos/π above the surface, else zero.
    #[inline]
    #[must_use]
    pub fn eval(&self, n: Vec3A, wi: Vec3A) -> Vec3A {
        self.kd * pdf(n, wi)
    }

    /// Density of [`Diffuse::sample`]'s directions: cos/π above the surface.
    #[inline]
    #[must_use]
    pub fn pdf(&self, n: Vec3A, wi: Vec3A) -> f32 {
        pdf(n, wi)
    }
}

/// A cosine-distributed direction about `n` (pdf cos/π): the Lambertian lobe's sample, also
/// used where only the direction matters (final gathers, the environment's shadow ray).
#[inline]
#[must_use]
pub fn cosine_direction(n: Vec3A, u: Vec2) -> Vec3A {
    Frame::from_z(n).to_world(cosine_hemisphere(u))
}

/// Density of [`cosine_direction`]: cos/π above the surface, else zero.
#[inline]
#[must_use]
pub fn pdf(n: Vec3A, wi: Vec3A) -> f32 {
    n.dot(wi).max(0.0) * FRAC_1_PI
}
