//! The seed's material model: diffuse + reflected (mirror or gloss lobe) + transmitted (clear
//! or translucency lobe) + emission, with optional Fresnel weighting. How it scatters lives in
//! [`crate::bsdf`]; this is the data, and the questions scene analysis asks of it.

use crate::bsdf::{Reflection, Transmission};
use glam::Vec3A;

/// A render-ready material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Lambertian reflectance k_d.
    pub kd: Vec3A,
    /// Reflected weight k_r.
    pub kr: Vec3A,
    /// The reflected lobe.
    pub reflection: Reflection,
    /// Transmitted weight k_t.
    pub kt: Vec3A,
    /// Index of refraction of the inside.
    pub ior: f32,
    /// The transmitted lobe.
    pub transmission: Transmission,
    /// Scale k_r by Fresnel R and k_t by 1 - R.
    pub fresnel: bool,
    /// Emitted radiance (two-sided).
    pub emission: Vec3A,
    /// Index in `Scene::textures` of a texture multiplying `kd` where it is hit.
    pub diffuse_texture: Option<u32>,
    /// Index in `Scene::textures` of a texture multiplying `emission` where it is hit.
    pub emission_texture: Option<u32>,
}

impl Material {
    /// Whether some factor varies over the surface (the integrators then ask
    /// `Scene::material_at` for its value at the hit).
    #[inline]
    #[must_use]
    pub fn is_textured(&self) -> bool {
        self.diffuse_texture.is_some() || self.emission_texture.is_some()
    }

    /// Whether the material has a diffuse part.
    #[must_use]
    pub fn is_diffuse(&self) -> bool {
        self.kd.max_element() > 0.0
    }

    /// Whether the material reflects or transmits: light leaving it can make caustics, and
    /// the path tracer aims diffuse bounces at spheres of it.
    #[must_use]
    pub fn is_specular(&self) -> bool {
        self.kr.max_element() > 0.0 || self.kt.max_element() > 0.0
    }

    /// Whether a reflected or transmitted lobe with weight has a density (gloss or
    /// translucency): lobe samples are drawn and point lights are seen through it.
    #[must_use]
    pub fn has_lobe_density(&self) -> bool {
        (self.kr.max_element() > 0.0 && !self.reflection.is_delta())
            || (self.kt.max_element() > 0.0 && !self.transmission.is_delta())
    }
}
