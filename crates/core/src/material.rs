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
    /// Index in `Scene::pbr` of the glTF parameters that give `kd`, `kr`, `kt` and the lobes
    /// where it is hit (a material with a metallic-roughness or transmission texture).
    pub pbr: Option<u32>,
    /// Whether the vertex colours of the triangles it is hit on multiply its diffuse (base)
    /// colour (glTF `COLOR_0`).
    pub vertex_colors: bool,
}

/// Below this glTF roughness the gloss lobe is a mirror (see [`gloss_n_of_roughness`]).
const MIRROR_ROUGHNESS: f32 = 0.02;

/// The gloss exponent of a glTF roughness (`None` = mirror). Matching the Gaussian cores of a
/// microfacet lobe of width α = roughness² (reflected directions lie at twice the microfacet
/// angle: exp(−θ²/(4α²))) and of the gloss lobe (exp(−Nθ²/8)) gives N = 2/α².
#[must_use]
pub fn gloss_n_of_roughness(roughness: f32) -> Option<f32> {
    let r = roughness.clamp(0.0, 1.0);
    (r >= MIRROR_ROUGHNESS).then(|| 2.0 / (r * r * r * r))
}

/// glTF metallic-roughness factors, mapped onto the seed's model by [`Pbr::lobes`]: once with
/// the factors when a model is loaded, and per hit (times the textures' values) for materials
/// whose metallic, roughness or transmission varies over the surface. The mapping and its
/// reasons are in `docs/scene-format.md`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pbr {
    /// Base colour factor (linear RGB).
    pub base: Vec3A,
    /// Metallic factor in [0, 1].
    pub metallic: f32,
    /// Roughness factor in [0, 1].
    pub roughness: f32,
    /// `KHR_materials_transmission` factor in [0, 1].
    pub transmission: f32,
    /// The dielectric reflectance at normal incidence: F0 (from the ior) × specular factor ×
    /// specular colour.
    pub dielectric_spec: Vec3A,
    /// `KHR_materials_specular` factor in [0, 1] (the dielectric's k_r with Fresnel).
    pub spec_factor: f32,
    /// Index in `Scene::textures` of the base colour texture (sRGB-decoded).
    pub base_texture: Option<u32>,
    /// Index of the metallic-roughness texture (linear; G = roughness, B = metallic).
    pub metallic_roughness_texture: Option<u32>,
    /// Index of the transmission texture (linear; R = transmission).
    pub transmission_texture: Option<u32>,
}

/// What [`Pbr::lobes`] gives: the seed's weights and exponents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PbrLobes {
    /// Lambertian reflectance.
    pub kd: Vec3A,
    /// Reflected weight (with Fresnel for a transmitting material).
    pub kr: Vec3A,
    /// Gloss exponent (`None` = mirror).
    pub gloss_n: Option<f32>,
    /// Transmitted weight (zero unless the transmission factor is not).
    pub kt: Vec3A,
    /// Translucency exponent (`None` = clear).
    pub translucency_n: Option<f32>,
}

impl Pbr {
    /// Whether the material is a dielectric that transmits (Fresnel weighs its lobes).
    #[must_use]
    pub fn transmits(&self) -> bool {
        self.transmission * (1.0 - self.metallic) > 0.0
    }

    /// The lobes where the base colour texture reads `base_tex`, the metallic-roughness one
    /// `metal_tex` (B) and `rough_tex` (G), the transmission one `trans_tex` (R); all 1 where
    /// a material has no such texture.
    #[must_use]
    pub fn lobes(&self, base_tex: Vec3A, metal_tex: f32, rough_tex: f32, trans_tex: f32) -> PbrLobes {
        let base = self.base * base_tex;
        let metallic = (self.metallic * metal_tex).clamp(0.0, 1.0);
        let gloss_n = gloss_n_of_roughness(self.roughness * rough_tex);
        let transmission = (self.transmission * trans_tex).clamp(0.0, 1.0) * (1.0 - metallic);
        let ds = self.dielectric_spec;
        let kd = base * (1.0 - metallic) * (1.0 - transmission) * (1.0 - ds.max_element()).max(0.0);
        if self.transmits() {
            // A rough or clear dielectric: Fresnel weighs reflection against refraction. The
            // translucency lobe cos^N θ ≈ exp(−Nθ²/2) is as wide as the gloss lobe at N/4.
            return PbrLobes {
                kd,
                kr: Vec3A::splat(self.spec_factor),
                gloss_n,
                kt: base * transmission,
                translucency_n: gloss_n.map(|n| n / 4.0),
            };
        }
        let kr = ds * (1.0 - metallic) + base * metallic;
        PbrLobes { kd, kr, gloss_n, kt: Vec3A::ZERO, translucency_n: None }
    }
}

impl Material {
    /// Whether some factor varies over the surface (the integrators then ask
    /// `Scene::material_at` for its value at the hit).
    #[inline]
    #[must_use]
    pub fn is_textured(&self) -> bool {
        self.diffuse_texture.is_some() || self.emission_texture.is_some() || self.pbr.is_some() || self.vertex_colors
    }

    /// Whether the material has a diffuse part.
    #[must_use]
    pub fn is_diffuse(&self) -> bool {
        self.kd.max_element() > 0.0
    }

    /// Whether the material reflects or transmits: light leaving it can make caustics.
    #[must_use]
    pub fn is_specular(&self) -> bool {
        self.kr.max_element() > 0.0 || self.kt.max_element() > 0.0
    }

    /// Whether the material is a mirror or clear glass: it reflects or transmits, through delta
    /// lobes only, and has no diffuse lobe. The path tracer's caustic connections follow
    /// chains of such hits to a light.
    #[must_use]
    pub fn is_delta_specular(&self) -> bool {
        self.is_specular() && self.kd.max_element() <= 0.0 && self.reflection.is_delta() && self.transmission.is_delta()
    }

    /// Whether a reflected or transmitted lobe with weight has a density (gloss or
    /// translucency): lobe samples are drawn and point lights are seen through it.
    #[must_use]
    pub fn has_lobe_density(&self) -> bool {
        (self.kr.max_element() > 0.0 && !self.reflection.is_delta())
            || (self.kt.max_element() > 0.0 && !self.transmission.is_delta())
    }
}
