//! Sphere lights (radius > 0, sampled by the cone they subtend) and point lights (radius 0).

use crate::math::Frame;
use crate::sampling::warp::Cone;
use glam::{Vec2, Vec3A, Vec4};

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
        Some(self.seen_from(p)?.sample(u))
    }

    /// What sampling this light from `p` needs, computed once for several samples.
    /// `None` if `p` is inside a sphere light or on a point light.
    #[inline]
    #[must_use]
    pub fn seen_from(&self, p: Vec3A) -> Option<LightFrom> {
        let to_c = self.center - p;
        let d2 = to_c.length_squared();
        let d = d2.sqrt();
        if self.is_point() {
            if d == 0.0 {
                return None;
            }
            let axis = to_c / d;
            return Some(LightFrom {
                frame: Frame { s: Vec3A::X, t: Vec3A::Y, n: axis },
                cone: Cone { cos_max: 1.0, one_minus_cos_max: 0.0 },
                d,
                radius: 0.0,
                weight: self.intensity / d2,
            });
        }
        if d <= self.radius * (1.0 + 1e-6) {
            return None;
        }
        let cone = Cone::subtended_by_sphere(self.radius, d);
        Some(LightFrom {
            frame: Frame::from_z(to_c / d),
            cone,
            d,
            radius: self.radius,
            weight: self.radiance * cone.solid_angle(),
        })
    }
}

/// A light as seen from one shading point (see [`Light::seen_from`]).
#[derive(Clone, Copy, Debug)]
pub struct LightFrom {
    /// Frame around the direction to the centre.
    frame: Frame,
    /// Subtended cone (zero for a point light).
    cone: Cone,
    /// Distance to the centre.
    d: f32,
    /// Radius (0 for a point light).
    radius: f32,
    /// What every sample carries: radiance / pdf, or I/d² for a point light.
    weight: Vec3A,
}

/// Four directions towards a sphere light, structure of arrays (see [`LightFrom::sample4`]).
#[derive(Clone, Copy, Debug)]
pub struct LightSamples4 {
    /// Unit directions, x, y and z components.
    pub wi: [Vec4; 3],
    /// Distances to the light's near surface.
    pub dist: Vec4,
    /// What each sample carries (the same for all four: radiance / pdf).
    pub weight: Vec3A,
}

impl LightFrom {
    /// [`LightFrom::sample`] of four points of a sphere light at once (`ux`, `uy` their
    /// coordinates; not for point lights). The same operations lane by lane.
    #[inline]
    #[must_use]
    pub fn sample4(&self, ux: Vec4, uy: Vec4) -> LightSamples4 {
        debug_assert!(self.radius > 0.0);
        let [lx, ly, lz] = self.cone.sample4(ux, uy);
        let Frame { s, t, n } = self.frame;
        let wi = [s.x * lx + t.x * ly + n.x * lz, s.y * lx + t.y * ly + n.y * lz, s.z * lx + t.z * ly + n.z * lz];
        let b = self.d * lz;
        let sin2 = (lx * lx + ly * ly).min(Vec4::ONE);
        let root = (Vec4::splat(self.radius * self.radius) - (self.d * self.d) * sin2).max(Vec4::ZERO).sqrt();
        LightSamples4 { wi, dist: (b - root).max(Vec4::ZERO), weight: self.weight }
    }

    /// One direction: uniform in the cone of a sphere light (`u` ignored for a point light).
    #[inline]
    #[must_use]
    pub fn sample(&self, u: Vec2) -> LightSample {
        if self.radius == 0.0 {
            return LightSample { wi: self.frame.n, dist: self.d, weight: self.weight };
        }
        // Unit within rounding: the cone sample is unit and the frame orthonormal.
        let local = self.cone.sample(u);
        let wi = self.frame.to_world(local);
        // Distance to the near surface along wi: d·cosθ - sqrt(r² - d²sin²θ), clamped at the
        // grazing edge of the cone where rounding can make the root negative.
        let b = self.d * local.z;
        let sin2 = (local.x * local.x + local.y * local.y).min(1.0);
        let dist = (b - (self.radius * self.radius - self.d * self.d * sin2).max(0.0).sqrt()).max(0.0);
        LightSample { wi, dist, weight: self.weight }
    }
}
