//! The seed's material model: diffuse + reflected (mirror or gloss lobe) + transmitted
//! (clear or translucency lobe) + emission, with optional Fresnel weighting.

use glam::Vec3A;

/// A render-ready material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Lambertian reflectance k_d.
    pub kd: Vec3A,
    /// Reflected weight k_r.
    pub kr: Vec3A,
    /// Gloss exponent; `None` = perfect mirror (no lobe sample drawn).
    pub gloss_n: Option<f32>,
    /// Transmitted weight k_t.
    pub kt: Vec3A,
    /// Index of refraction of the inside.
    pub ior: f32,
    /// Translucency exponent; `None` = clear refraction.
    pub translucency_n: Option<f32>,
    /// Scale k_r by Fresnel R and k_t by 1 - R.
    pub fresnel: bool,
    /// Emitted radiance (two-sided).
    pub emission: Vec3A,
}

impl Material {
    /// Whether the material has a diffuse part.
    #[must_use]
    pub fn is_diffuse(&self) -> bool {
        self.kd.max_element() > 0.0
    }
    /// Whether the material reflects.
    #[must_use]
    pub fn reflects(&self) -> bool {
        self.kr.max_element() > 0.0
    }
    /// Whether the material transmits.
    #[must_use]
    pub fn transmits(&self) -> bool {
        self.kt.max_element() > 0.0
    }
    /// Whether the material emits.
    #[must_use]
    pub fn emits(&self) -> bool {
        self.emission.max_element() > 0.0
    }
}
