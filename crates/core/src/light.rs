//! Sphere lights (radius > 0, sampled by the cone they subtend) and point lights (radius 0).

use crate::math::Frame;
use crate::sampling::warp::Cone;
use glam::{Vec2, Vec3A};

/// A light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Centre.
    pub center: Vec3A,
    /// Radius (0 = point light).
    pub radius: f32,
    /// Surface radiance of a sphere light (W·m⁻²·sr⁻¹); zero for point lights.
    pub radiance: Vec3A,
    /// Radiant intensity of a point light (W·sr⁻¹); zero for sphere lights.
    pub intensity: Vec3A,
}

/// A direction towards a light with what arrives along it.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the shading point.
    pub wi: Vec3A,
    /// Distance to the light's surface (or point).
    pub dist: f32,
    /// Radiance (sphere) or irradiance-at-normal-incidence I/d² (point) divided by the pdf.
    pub weight: Vec3A,
}

impl Light {
    /// Whether this is a point light.
    #[must_use]
    pub fn is_point(&self) -> bool {
        self.radius == 0.0
    }

    /// Power in watts per channel: radiance·π·4πr² for a sphere, 4π·I for a point.
    #[must_use]
    pub fn power(&self) -> Vec3A {
        use std::f32::consts::PI;
        if self.is_point() {
            4.0 * PI * self.intensity
        } else {
            self.radiance * (4.0 * PI * PI * self.radius * self.radius)
        }
    }

    /// Samples a direction from `p` (Shirley, "Monte Carlo techniques for direct lighting
    /// calculations" 1996: uniform in the subtended cone). `None` if `p` is inside the sphere:
    /// the surface emits outward only, so nothing reaches an interior point.
    #[inline]
    #[must_use]
    pub fn sample(&self, p: Vec3A, u: Vec2) -> Option<LightSample> {
        let to_c = self.center - p;
        let d2 = to_c.length_squared();
        let d = d2.sqrt();
        if self.is_point() {
            if d == 0.0 {
                return None;
            }
            return Some(LightSample { wi: to_c / d, dist: d, weight: self.intensity / d2 });
        }
        if d <= self.radius * (1.0 + 1e-6) {
            return None;
        }
        let cone = Cone::subtended_by_sphere(self.radius, d);
        let axis = to_c / d;
        let wi = Frame::from_z(axis).to_world(cone.sample(u)).normalize();
        // Distance to the near surface along wi: d·cosθ - sqrt(r² - d²sin²θ), clamped at the
        // grazing edge of the cone where rounding can make the root negative.
        let cos_t = wi.dot(axis).min(1.0);
        let b = d * cos_t;
        let perp2 = (to_c - b * wi).length_squared();
        let dist = (b - (self.radius * self.radius - perp2).max(0.0).sqrt()).max(0.0);
        Some(LightSample { wi, dist, weight: self.radiance * cone.solid_angle() })
    }
}
