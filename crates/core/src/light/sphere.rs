//! Sphere lights: a sphere of uniform surface radiance, emitting outward, sampled uniformly in
//! the cone it subtends (Shirley, "Monte Carlo techniques for direct lighting calculations",
//! 1996).

use super::{LightFrom, LightSample, LightSamples4};
use crate::math::{Frame, offset_scale};
use crate::sampling::warp::{Cone, cosine_hemisphere, uniform_sphere};
use glam::{Vec2, Vec3A, Vec4};

/// A sphere light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereLight {
    /// Centre.
    pub center: Vec3A,
    /// Radius (> 0).
    pub radius: f32,
    /// Surface radiance (W·m⁻²·sr⁻¹).
    pub radiance: Vec3A,
}

/// A sphere light seen from one point: the cone it subtends.
#[derive(Clone, Copy, Debug)]
pub struct SphereFrom {
    /// Frame around the direction to the centre.
    frame: Frame,
    /// Subtended cone.
    cone: Cone,
    /// Distance to the centre.
    d: f32,
    /// Radius.
    radius: f32,
    /// What every sample carries: radiance / pdf.
    weight: Vec3A,
}

impl SphereLight {
    /// Power: radiance·π·4πr².
    #[must_use]
    pub fn power(&self) -> Vec3A {
        use std::f32::consts::PI;
        self.radiance * (4.0 * PI * PI * self.radius * self.radius)
    }

    /// The cone seen from `p`; `None` inside the sphere: the surface emits outward only, so
    /// nothing reaches an interior point.
    #[inline]
    #[must_use]
    pub fn seen_from(&self, p: Vec3A) -> Option<LightFrom<'static>> {
        let to_c = self.center - p;
        let d = to_c.length_squared().sqrt();
        if d <= self.radius * (1.0 + 1e-6) {
            return None;
        }
        let cone = Cone::subtended_by_sphere(self.radius, d);
        Some(LightFrom::Sphere(SphereFrom {
            frame: Frame::from_z(to_c / d),
            cone,
            d,
            radius: self.radius,
            weight: self.radiance * cone.solid_angle(),
        }))
    }

    /// Density of the cone sample seen from `o`, the same for every direction `_wi` in the
    /// cone (0 inside the sphere).
    #[inline]
    #[must_use]
    pub fn pdf_li(&self, o: Vec3A, _wi: Vec3A) -> f32 {
        let d = (self.center - o).length();
        if d <= self.radius { 0.0 } else { Cone::subtended_by_sphere(self.radius, d).pdf() }
    }

    /// A uniform point on the sphere (pdf 1/A) with a cosine-distributed direction about its
    /// normal (pdf cos/π): flux L·cos/(pdf_A·pdf_ω) = πAL = Φ per photon before the split.
    #[must_use]
    pub fn sample_emission(&self, u_pos: Vec2, u_dir: Vec2) -> (Vec3A, Vec3A) {
        let n = uniform_sphere(u_pos);
        let p = self.center + n * self.radius;
        (p + n * offset_scale(p), Frame::from_z(n).to_world(cosine_hemisphere(u_dir)).normalize())
    }
}

impl SphereFrom {
    /// One direction uniform in the cone.
    #[inline(always)]
    #[must_use]
    pub fn sample(&self, u: Vec2) -> LightSample {
        // Unit within rounding: the cone sample is unit and the frame orthonormal.
        let local = self.cone.sample(u);
        let wi = self.frame.to_world(local);
        // Distance to the near surface along wi: d·cosθ - sqrt(r² - d²sin²θ), clamped at the
        // grazing edge of the cone where rounding can make the root negative.
        let b = self.d * local.z;
        let sin2 = (local.x * local.x + local.y * local.y).min(1.0);
        let dist = (b - (self.radius * self.radius - self.d * self.d * sin2).max(0.0).sqrt()).max(0.0);
        LightSample { wi, dist, weight: self.weight, pdf: None }
    }

    /// [`SphereFrom::sample`] of four points at once, lane by lane.
    #[inline(always)]
    #[must_use]
    pub fn sample4(&self, ux: Vec4, uy: Vec4) -> LightSamples4 {
        let [lx, ly, lz] = self.cone.sample4(ux, uy);
        let Frame { s, t, n } = self.frame;
        let wi = [s.x * lx + t.x * ly + n.x * lz, s.y * lx + t.y * ly + n.y * lz, s.z * lx + t.z * ly + n.z * lz];
        let b = self.d * lz;
        let sin2 = (lx * lx + ly * ly).min(Vec4::ONE);
        let root = (Vec4::splat(self.radius * self.radius) - (self.d * self.d) * sin2).max(Vec4::ZERO).sqrt();
        LightSamples4 { wi, dist: (b - root).max(Vec4::ZERO), weight: self.weight }
    }
}
