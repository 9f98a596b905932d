//! Shapes: spheres, quads, triangles (in the BVH) and infinite planes (beside it). Each file
//! holds one shape's intersection and normals; this module dispatches over the closed set and
//! owns their bounds.
//!
//! Moving shapes translate linearly over the shutter: a shape with velocity `v` is intersected
//! at time `t` by moving the ray origin by `-v·t` (a translation-only instance).

mod plane;
mod quad;
mod sphere;
mod triangle;

pub use plane::intersect_plane;
pub use quad::intersect_quad;
pub use sphere::intersect_sphere;
pub use triangle::{Triangles4, intersect_triangle};

use glam::Vec3A;

/// A bounded shape stored in the BVH.
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    /// Sphere.
    Sphere {
        /// Centre at time 0.
        center: Vec3A,
        /// Radius.
        radius: f32,
    },
    /// Parallelogram `corner + u·edge_u + v·edge_v`.
    Quad {
        /// Corner.
        corner: Vec3A,
        /// First edge.
        edge_u: Vec3A,
        /// Second edge.
        edge_v: Vec3A,
        /// Unit normal `edge_u × edge_v`.
        normal: Vec3A,
    },
    /// Triangle with optional vertex normals (index into the scene's normal table).
    Triangle {
        /// Vertex 0.
        v0: Vec3A,
        /// v1 - v0.
        e1: Vec3A,
        /// v2 - v0.
        e2: Vec3A,
        /// Index of the first of three vertex normals, or `u32::MAX` for flat shading.
        normals: u32,
        /// Index of the first of three texture coordinates, or `u32::MAX` for none.
        uvs: u32,
    },
    /// A placement of a mesh stored once (the accel's instance `index`), with its world
    /// bounds; the accel intersects it, through the mesh's own BVH in object space.
    Instance {
        /// Index in the accel's instance table.
        index: u32,
        /// World bounds, minimum corner.
        lo: Vec3A,
        /// World bounds, maximum corner.
        hi: Vec3A,
    },
}

/// Surface data at a hit.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// Ray parameter.
    pub t: f32,
    /// Unit geometric normal (sphere: outward; quad and triangle: by winding).
    pub ng: Vec3A,
    /// Unit shading normal, on the same side as `ng`.
    pub ns: Vec3A,
}

impl Shape {
    /// Axis-aligned bounds (min, max) at time 0.
    #[must_use]
    pub fn bounds(&self) -> (Vec3A, Vec3A) {
        match *self {
            Shape::Sphere { center, radius } => (center - Vec3A::splat(radius), center + Vec3A::splat(radius)),
            Shape::Quad { corner, edge_u, edge_v, .. } => {
                points_bounds(&[corner, corner + edge_u, corner + edge_v, corner + edge_u + edge_v])
            }
            Shape::Triangle { v0, e1, e2, .. } => points_bounds(&[v0, v0 + e1, v0 + e2]),
            Shape::Instance { lo, hi, .. } => (lo, hi),
        }
    }

    /// Ray parameter of the nearest hit along `o + t·d` in (tmin, tmax), else infinity
    /// (`o` in the shape's frame at the ray's time). Instances are the accel's to test: they
    /// are never hit here.
    #[inline]
    #[must_use]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
        match *self {
            Shape::Sphere { center, radius } => intersect_sphere(center, radius, o, d, tmin, tmax),
            Shape::Quad { corner, edge_u, edge_v, .. } => intersect_quad(corner, edge_u, edge_v, o, d, tmin, tmax),
            Shape::Triangle { v0, e1, e2, .. } => intersect_triangle(v0, e1, e2, o, d, tmin, tmax).0,
            Shape::Instance { .. } => f32::INFINITY,
        }
    }

    /// Geometric and shading normals at the hit at parameter `t` of `o + t·d` (`o` in the
    /// shape's frame); `normals` is the scene's table of vertex normals.
    #[inline]
    #[must_use]
    pub fn normals_at(&self, o: Vec3A, d: Vec3A, t: f32, tmin: f32, normals: &[Vec3A]) -> (Vec3A, Vec3A) {
        match *self {
            Shape::Sphere { center, radius } => {
                let n = sphere::normal(center, radius, o + d * t);
                (n, n)
            }
            Shape::Quad { normal, .. } => (normal, normal),
            Shape::Triangle { v0, e1, e2, normals: k, .. } => triangle::normals(v0, e1, e2, k, o, d, tmin, normals),
            // The accel answers for instances (`Accel::intersect`).
            Shape::Instance { .. } => (Vec3A::Y, Vec3A::Y),
        }
    }
}

impl Shape {
    /// Texture coordinates at the hit of `o + t·d` (`o` in the shape's frame), interpolated
    /// from `uvs`; zero for shapes without them.
    #[must_use]
    pub fn uv_at(&self, o: Vec3A, d: Vec3A, tmin: f32, uvs: &[glam::Vec2]) -> glam::Vec2 {
        self.surface_at(o, d, tmin, uvs, &[]).0
    }

    /// Texture coordinates and vertex colour at the hit of `o + t·d`, interpolated from `uvs`
    /// and `colors` (one colour per coordinate; empty: white); zero and white for shapes
    /// without them.
    #[must_use]
    pub fn surface_at(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        uvs: &[glam::Vec2],
        colors: &[Vec3A],
    ) -> (glam::Vec2, Vec3A) {
        match *self {
            Shape::Triangle { v0, e1, e2, uvs: k, .. } if k != u32::MAX => {
                let (_, b1, b2) = intersect_triangle(v0, e1, e2, o, d, tmin, f32::INFINITY);
                let k = k as usize;
                let uv = uvs[k] * (1.0 - b1 - b2) + uvs[k + 1] * b1 + uvs[k + 2] * b2;
                let color = colors.get(k..k + 3).map_or(Vec3A::ONE, |c| c[0] * (1.0 - b1 - b2) + c[1] * b1 + c[2] * b2);
                (uv, color)
            }
            _ => (glam::Vec2::ZERO, Vec3A::ONE),
        }
    }
}

fn points_bounds(pts: &[Vec3A]) -> (Vec3A, Vec3A) {
    (pts.iter().copied().fold(Vec3A::INFINITY, Vec3A::min), pts.iter().copied().fold(Vec3A::NEG_INFINITY, Vec3A::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_hits_from_outside_and_inside_and_far_away() {
        let t = intersect_sphere(Vec3A::ZERO, 1.0, Vec3A::new(0.0, 0.0, -5.0), Vec3A::Z, 0.0, f32::INFINITY);
        assert!((t - 4.0).abs() < 1e-6);
        let t = intersect_sphere(Vec3A::ZERO, 1.0, Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY);
        assert!((t - 1.0).abs() < 1e-6);
        // A sphere of radius 1 at distance 1e5: the naive discriminant loses it to rounding.
        let t = intersect_sphere(Vec3A::new(0.0, 0.0, 1e5), 1.0, Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY);
        assert!((t - (1e5 - 1.0)).abs() < 0.02, "{t}");
        let t = intersect_sphere(Vec3A::ZERO, 1.0, Vec3A::new(0.0, 2.0, -5.0), Vec3A::Z, 0.0, f32::INFINITY);
        assert!(t.is_infinite());
    }

    #[test]
    fn quad_and_triangle_agree_with_their_definitions() {
        let o = Vec3A::new(0.25, 0.25, 1.0);
        let t = intersect_quad(Vec3A::ZERO, Vec3A::X, Vec3A::Y, o, -Vec3A::Z, 0.0, f32::INFINITY);
        assert!((t - 1.0).abs() < 1e-6);
        let t =
            intersect_quad(Vec3A::ZERO, Vec3A::X, Vec3A::Y, Vec3A::new(0.9, 0.9, 1.0), -Vec3A::Z, 0.0, f32::INFINITY);
        assert!((t - 1.0).abs() < 1e-6, "quad covers the whole parallelogram");
        let (t, ..) = intersect_triangle(
            Vec3A::ZERO,
            Vec3A::X,
            Vec3A::Y,
            Vec3A::new(0.9, 0.9, 1.0),
            -Vec3A::Z,
            0.0,
            f32::INFINITY,
        );
        assert!(t.is_infinite(), "triangle does not");
        let t = intersect_plane(
            Vec3A::ZERO,
            Vec3A::Y,
            Vec3A::new(0.0, 1.0, 0.0),
            Vec3A::new(1.0, -1.0, 0.0).normalize(),
            0.0,
            f32::INFINITY,
        );
        assert!((t - 2f32.sqrt()).abs() < 1e-6);
    }
}
