//! Emissive meshes as area lights: the triangles of one emitting material, sampled by area
//! (a triangle in proportion to its area, then a uniform point on it) and converted to solid
//! angle, pdf = d² / (|cos θ_l| · A). Emission is two-sided, as the material's is. The
//! triangles stay ordinary surfaces in the BVH (they may also reflect); the integrators weigh
//! the emission a ray sees on them through [`MeshLight::pdf_at`].
//!
//! A material with a cut-out (glTF `MASK`) emits only where its surface is: a light point drawn
//! on a cut-out texel carries nothing (light sampling stays unbiased, drawing as before), and
//! the power that light selection and photon counts go by is scaled by the covered fraction,
//! estimated once from a fixed grid of points; a photon from a covered point carries 1/that
//! fraction, so the emitted flux is exact whatever the estimate.

use super::{LightFrom, LightSample};
use crate::accel::AlphaCut;
use crate::math::{Frame, offset_scale};
use crate::sampling::warp::cosine_hemisphere;
use crate::shape::intersect_triangle;
use crate::texture::Texture;
use glam::{Vec2, Vec3A};
use std::sync::Arc;

/// One emitting triangle (and its texture coordinates when the emission is textured).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmitTriangle {
    /// Vertex 0.
    pub v0: Vec3A,
    /// v1 − v0.
    pub e1: Vec3A,
    /// v2 − v0.
    pub e2: Vec3A,
    /// Texture coordinates of the three vertices.
    pub uv: [Vec2; 3],
}

/// The emitting triangles of one material.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshLight {
    tris: Arc<[EmitTriangle]>,
    /// Cumulative areas, normalised: `cdf[i]` = area of triangles 0..=i over the total.
    cdf: Arc<[f32]>,
    area: f32,
    /// Emitted radiance (the material's `emission`).
    pub radiance: Vec3A,
    /// The material's emission texture, if any.
    texture: Option<Arc<Texture>>,
    /// The material's cut-out.
    cutout: Option<AlphaCut>,
    /// Fraction of the area not cut out (1 without a cut-out; at least 1/(2·COVERAGE_POINTS)).
    coverage: f32,
}

/// Points (a square grid of them, by area) that estimate a cut-out light's covered fraction.
const COVERAGE_POINTS: usize = 64 * 64;

/// A mesh light seen from one point.
#[derive(Clone, Copy, Debug)]
pub struct MeshFrom<'a> {
    light: &'a MeshLight,
    p: Vec3A,
}

impl MeshLight {
    /// A light of `tris` (at least one with area) emitting `radiance`, times `texture`, where
    /// `cut` leaves its surface.
    #[must_use]
    pub fn new(
        tris: Vec<EmitTriangle>,
        radiance: Vec3A,
        texture: Option<Arc<Texture>>,
        cut: Option<AlphaCut>,
    ) -> Option<Self> {
        let mut acc = 0.0f64;
        let mut cdf: Vec<f32> = tris
            .iter()
            .map(|t| {
                acc += f64::from(0.5 * t.e1.cross(t.e2).length());
                acc as f32
            })
            .collect();
        if !(acc > 0.0 && acc.is_finite()) {
            return None;
        }
        for c in &mut cdf {
            *c = (f64::from(*c) / acc) as f32;
        }
        let mut light = Self {
            tris: tris.into(),
            cdf: cdf.into(),
            area: acc as f32,
            radiance,
            texture,
            cutout: cut,
            coverage: 1.0,
        };
        if light.cutout.is_some() {
            let side = (COVERAGE_POINTS as f64).sqrt() as usize;
            let covered = (0..side * side)
                .filter(|k| {
                    let u = Vec2::new((k % side) as f32 + 0.5, (k / side) as f32 + 0.5) / side as f32;
                    let (i, b1, b2) = light.sample_point(u);
                    light.covered(i, b1, b2)
                })
                .count();
            light.coverage = (covered as f32).max(0.5) / (side * side) as f32;
        }
        Some(light)
    }

    /// Texture coordinates at barycentrics (b1, b2) of triangle `i`.
    #[inline]
    fn uv_at(&self, i: usize, b1: f32, b2: f32) -> Vec2 {
        let uv = self.tris[i].uv;
        uv[0] * (1.0 - b1 - b2) + uv[1] * b1 + uv[2] * b2
    }

    /// Whether the surface is there (not cut out) at barycentrics (b1, b2) of triangle `i`.
    #[inline]
    fn covered(&self, i: usize, b1: f32, b2: f32) -> bool {
        self.cutout.as_ref().is_none_or(|c| c.covers(self.uv_at(i, b1, b2)))
    }

    /// Total area.
    #[must_use]
    pub fn area(&self) -> f32 {
        self.area
    }

    /// The triangles.
    #[must_use]
    pub fn triangles(&self) -> &[EmitTriangle] {
        &self.tris
    }

    /// Power, both sides: π·A·L (with the texture's mean for a textured emission), times the
    /// covered fraction of a cut-out.
    #[must_use]
    pub fn power(&self) -> Vec3A {
        let mean = self.texture.as_ref().map_or(Vec3A::ONE, |t| t.mean());
        2.0 * std::f32::consts::PI * self.area * self.radiance * mean * self.coverage
    }

    /// Bounds of the triangles.
    #[must_use]
    pub fn bounds(&self) -> (Vec3A, Vec3A) {
        self.tris.iter().fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), t| {
            let (a, b, c) = (t.v0, t.v0 + t.e1, t.v0 + t.e2);
            (lo.min(a).min(b).min(c), hi.max(a).max(b).max(c))
        })
    }

    /// Always some: every point outside the surface sees a mesh light (or its back).
    #[inline]
    #[must_use]
    pub fn seen_from(&self, p: Vec3A) -> Option<LightFrom<'_>> {
        Some(LightFrom::Mesh(MeshFrom { light: self, p }))
    }

    /// A triangle by area and the barycentrics of a uniform point on it, from `u`.
    #[inline]
    fn sample_point(&self, u: Vec2) -> (usize, f32, f32) {
        let i = self.cdf.partition_point(|&c| c <= u.x).min(self.tris.len() - 1);
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        // Reuse u.x within the chosen triangle's share.
        let ux = ((u.x - lo) / (self.cdf[i] - lo).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        let s = ux.sqrt();
        (i, 1.0 - s, u.y * s)
    }

    /// Emitted radiance at barycentrics (b1, b2) of triangle `i`.
    #[inline]
    fn radiance_at(&self, i: usize, b1: f32, b2: f32) -> Vec3A {
        if !self.covered(i, b1, b2) {
            return Vec3A::ZERO;
        }
        match &self.texture {
            None => self.radiance,
            Some(t) => self.radiance * t.sample(self.uv_at(i, b1, b2)),
        }
    }

    /// Solid-angle density, from `o`, of the light point `q` with unit normal `n`.
    #[inline]
    #[must_use]
    pub fn pdf_at(&self, o: Vec3A, q: Vec3A, n: Vec3A) -> f32 {
        let to = q - o;
        let d2 = to.length_squared();
        let cos = n.dot(to).abs() / d2.sqrt();
        if cos <= 0.0 { 0.0 } else { d2 / (cos * self.area) }
    }

    /// Density of drawing direction `wi` from `o`: of the nearest light point along it (the
    /// one a ray sees; the integrators use [`MeshLight::pdf_at`] of their hit instead of this
    /// search over every triangle).
    #[must_use]
    pub fn pdf_li(&self, o: Vec3A, wi: Vec3A) -> f32 {
        let mut best = (f32::INFINITY, Vec3A::ZERO);
        for t in self.tris.iter() {
            let (h, ..) = intersect_triangle(t.v0, t.e1, t.e2, o, wi, 0.0, best.0);
            if h < best.0 {
                best = (h, t.e1.cross(t.e2).normalize());
            }
        }
        if best.0.is_finite() { self.pdf_at(o, o + wi * best.0, best.1) } else { 0.0 }
    }

    /// A photon: a point by area, a cosine-distributed direction on a side chosen by `u_dir.x`
    /// (two-sided emission; flux Φ per photon before the split), and its tint: 1, or under a
    /// cut-out 1/coverage where the surface is and 0 where it is cut out.
    #[must_use]
    pub fn sample_emission(&self, u_pos: Vec2, u_dir: Vec2) -> (Vec3A, Vec3A, Vec3A) {
        let (i, b1, b2) = self.sample_point(u_pos);
        let t = &self.tris[i];
        let q = t.v0 + t.e1 * b1 + t.e2 * b2;
        let side = if u_dir.x < 0.5 { 1.0 } else { -1.0 };
        let ux = if u_dir.x < 0.5 { 2.0 * u_dir.x } else { 2.0 * u_dir.x - 1.0 };
        let n = t.e1.cross(t.e2).normalize() * side;
        let d = Frame::from_z(n).to_world(cosine_hemisphere(Vec2::new(ux, u_dir.y))).normalize();
        let tint = if self.cutout.is_none() {
            Vec3A::ONE
        } else if self.covered(i, b1, b2) {
            Vec3A::splat(1.0 / self.coverage)
        } else {
            Vec3A::ZERO
        };
        (q + n * offset_scale(q), d, tint)
    }
}

impl MeshFrom<'_> {
    /// One direction towards a point drawn by area: radiance · |cos θ_l| · A / d².
    #[inline]
    #[must_use]
    pub fn sample(&self, u: Vec2) -> LightSample {
        let l = self.light;
        let (i, b1, b2) = l.sample_point(u);
        let t = &l.tris[i];
        let q = t.v0 + t.e1 * b1 + t.e2 * b2;
        let n = t.e1.cross(t.e2).normalize();
        let to = q - self.p;
        let d2 = to.length_squared();
        let dist = d2.sqrt();
        let wi = to / dist;
        let pdf = l.pdf_at(self.p, q, n);
        let weight = if pdf > 0.0 && pdf.is_finite() { l.radiance_at(i, b1, b2) / pdf } else { Vec3A::ZERO };
        LightSample { wi, dist, weight, pdf: Some(pdf) }
    }
}
