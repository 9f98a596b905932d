//! Spot lights (glTF `KHR_lights_punctual` "spot"): a point of radiant intensity I on its axis,
//! masked by the cone falloff glTF specifies: f(cos θ) = clamp((cos θ − cos θ_o) / (cos θ_i −
//! cos θ_o), 0, 1)², 1 inside the inner cone and 0 outside the outer one. A delta light,
//! reached only by shadow rays (and through lobes).

use super::{LightFrom, LightSample};
use crate::math::Frame;
use glam::{Vec2, Vec3A};
use std::f32::consts::TAU;

/// A spot light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    /// Position.
    pub position: Vec3A,
    /// Unit direction it shines in (the cone's axis).
    pub direction: Vec3A,
    /// Radiant intensity on the axis (W·sr⁻¹).
    pub intensity: Vec3A,
    /// cos θ_i of the inner cone, where the falloff starts.
    pub cos_inner: f32,
    /// cos θ_o of the outer cone (at most `cos_inner`), beyond which nothing is emitted.
    pub cos_outer: f32,
}

impl SpotLight {
    /// The falloff at cos θ from the axis (glTF's formula; a hard edge when the cones meet).
    #[inline]
    #[must_use]
    pub fn falloff(&self, cos: f32) -> f32 {
        let width = self.cos_inner - self.cos_outer;
        if width <= 0.0 {
            return if cos >= self.cos_outer { 1.0 } else { 0.0 };
        }
        let t = ((cos - self.cos_outer) / width).clamp(0.0, 1.0);
        t * t
    }

    /// Power: I·∫f dω = 2πI·[(1 − cos θ_i) + (cos θ_i − cos θ_o)/3] (the square of the linear
    /// ramp integrates to a third of the ring's width in cos θ).
    #[must_use]
    pub fn power(&self) -> Vec3A {
        self.intensity * (TAU * self.cone_integral())
    }

    /// ∫f d(cos θ) over [−1, 1]: the inner cap and a third of the ramp.
    fn cone_integral(&self) -> f32 {
        (1.0 - self.cos_inner) + (self.cos_inner - self.cos_outer).max(0.0) / 3.0
    }

    /// The direction and distance from `p`, carrying I·f/d²; `None` at the light itself and
    /// outside the outer cone (nothing reaches `p`).
    #[inline]
    #[must_use]
    pub fn seen_from(&self, p: Vec3A) -> Option<LightFrom<'static>> {
        let (wi, d, d2) = super::point::towards(self.position, p)?;
        let f = self.falloff(-wi.dot(self.direction));
        if f <= 0.0 {
            return None;
        }
        Some(LightFrom::Delta(LightSample { wi, dist: d, weight: self.intensity * (f / d2), pdf: None }))
    }

    /// A photon leaving in a direction drawn in proportion to the falloff, so every photon
    /// carries the same flux Φ/n: with probability (1 − cos θ_i)/∫f a uniform cos θ in the
    /// inner cap, else cos θ = cos θ_o + (cos θ_i − cos θ_o)·t with t of density 3t² (t = ∛u).
    #[must_use]
    pub fn sample_emission(&self, u_dir: Vec2) -> (Vec3A, Vec3A) {
        let cap = 1.0 - self.cos_inner;
        let total = self.cone_integral();
        let pick = u_dir.x * total;
        let cos = if pick < cap {
            1.0 - pick
        } else {
            let t = ((pick - cap) / (total - cap).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0).cbrt();
            self.cos_outer + (self.cos_inner - self.cos_outer) * t
        };
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let (sp, cp) = (TAU * u_dir.y).sin_cos();
        let d = Frame::from_z(self.direction).to_world(Vec3A::new(sin * cp, sin * sp, cos)).normalize();
        (self.position, d)
    }
}
