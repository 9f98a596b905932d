//! Directional lights (glTF `KHR_lights_punctual` "directional", a sun): parallel light of
//! irradiance E from infinitely far away. A delta light, reached only by shadow rays (and
//! through lobes). Photons leave a disk as wide as the scene's bounding sphere, facing the
//! light, so its power is E·πR² (pbrt's `DistantLight` does the same).

use super::{LightFrom, LightSample};
use crate::math::Frame;
use crate::sampling::warp::concentric_disk;
use glam::{Vec2, Vec3A};
use std::f32::consts::PI;

/// A directional light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// Unit direction the light travels in.
    pub direction: Vec3A,
    /// Irradiance on a surface facing it (W·m⁻²).
    pub irradiance: Vec3A,
    /// Centre of the scene's bounding sphere (where photons aim).
    pub scene_center: Vec3A,
    /// Radius of the scene's bounding sphere (> 0).
    pub scene_radius: f32,
}

impl DirectionalLight {
    /// Power through the scene's bounding sphere: E·πR².
    #[must_use]
    pub fn power(&self) -> Vec3A {
        self.irradiance * (PI * self.scene_radius * self.scene_radius)
    }

    /// The same from everywhere: towards the light, infinitely far, carrying E.
    #[inline]
    #[must_use]
    pub fn seen_from(&self) -> Option<LightFrom<'static>> {
        Some(LightFrom::Delta(LightSample {
            wi: -self.direction,
            dist: f32::INFINITY,
            weight: self.irradiance,
            pdf: None,
        }))
    }

    /// A photon from a uniform point of the disk of radius R facing the light, one radius
    /// before the scene's centre: flux E·πR² / n each.
    #[must_use]
    pub fn sample_emission(&self, u_pos: Vec2) -> (Vec3A, Vec3A) {
        let frame = Frame::from_z(self.direction);
        let d = concentric_disk(u_pos) * self.scene_radius;
        let o = self.scene_center + frame.s * d.x + frame.t * d.y - self.direction * self.scene_radius;
        (o, self.direction)
    }
}
