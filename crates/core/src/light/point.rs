//! Point lights: a delta light of radiant intensity I, reached only by shadow rays (and, for
//! glossy and translucent surfaces, through their lobes).

use super::{LightFrom, LightSample};
use crate::sampling::warp::uniform_sphere;
use glam::{Vec2, Vec3A};

/// A point light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// Position.
    pub position: Vec3A,
    /// Radiant intensity (W·sr⁻¹).
    pub intensity: Vec3A,
}

impl PointLight {
    /// Power: 4π·I.
    #[must_use]
    pub fn power(&self) -> Vec3A {
        4.0 * std::f32::consts::PI * self.intensity
    }

    /// The direction and distance from `p`, carrying I/d²; `None` at the light itself.
    #[inline]
    #[must_use]
    pub fn seen_from(&self, p: Vec3A) -> Option<LightFrom<'static>> {
        let (wi, d, d2) = towards(self.position, p)?;
        Some(LightFrom::Delta(LightSample { wi, dist: d, weight: self.intensity / d2, pdf: None }))
    }

    /// A photon leaving in a uniform direction (flux Φ = 4πI before the split).
    #[must_use]
    pub fn sample_emission(&self, u_pos: Vec2) -> (Vec3A, Vec3A) {
        (self.position, uniform_sphere(u_pos))
    }
}

/// From `p` towards a point light at `position`: the unit direction, the distance and its
/// square; `None` at the light itself (shared by the point-like lights).
#[inline]
pub(super) fn towards(position: Vec3A, p: Vec3A) -> Option<(Vec3A, f32, f32)> {
    let to_c = position - p;
    let d2 = to_c.length_squared();
    let d = d2.sqrt();
    if d == 0.0 {
        return None;
    }
    Some((to_c / d, d, d2))
}
