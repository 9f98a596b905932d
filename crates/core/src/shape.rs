//! Ray-shape intersection for the closed set of shapes: spheres, quads, triangles, planes.
//!
//! Moving shapes translate linearly over the shutter: a shape with velocity `v` is intersected
//! at time `t` by moving the ray origin by `-v·t` (a translation-only instance).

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

/// Sphere intersection in the form that stays accurate for distant spheres
/// (pbrt-v4 §6.8.1 / Ray Tracing Gems ch. 7): b'² - (|f|² - r²) computed as r² - |f - (f·d)d|².
#[inline]
#[must_use]
pub fn intersect_sphere(center: Vec3A, radius: f32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
    let f = o - center;
    let a = d.length_squared();
    let b = -f.dot(d);
    let perp = f + (b / a) * d;
    let disc = a * (radius * radius - perp.length_squared());
    if disc < 0.0 {
        return f32::INFINITY;
    }
    let sq = disc.sqrt();
    let q = b + sq.copysign(b);
    let c = f.length_squared() - radius * radius;
    let (mut t0, mut t1) = (c / q, q / a);
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    if t0 > tmin && t0 < tmax {
        t0
    } else if t1 > tmin && t1 < tmax {
        t1
    } else {
        f32::INFINITY
    }
}

/// Möller-Trumbore triangle test; returns (t, b1, b2).
#[inline]
#[must_use]
pub fn intersect_triangle(
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
    o: Vec3A,
    d: Vec3A,
    tmin: f32,
    tmax: f32,
) -> (f32, f32, f32) {
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < f32::MIN_POSITIVE {
        return (f32::INFINITY, 0.0, 0.0);
    }
    let inv = 1.0 / det;
    let s = o - v0;
    let b1 = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&b1) {
        return (f32::INFINITY, 0.0, 0.0);
    }
    let q = s.cross(e1);
    let b2 = d.dot(q) * inv;
    if b2 < 0.0 || b1 + b2 > 1.0 {
        return (f32::INFINITY, 0.0, 0.0);
    }
    let t = e2.dot(q) * inv;
    if t > tmin && t < tmax { (t, b1, b2) } else { (f32::INFINITY, 0.0, 0.0) }
}

/// Ray-parallelogram test; returns (t, u, v).
#[inline]
#[must_use]
pub fn intersect_quad(corner: Vec3A, edge_u: Vec3A, edge_v: Vec3A, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
    // A quad is two triangles sharing the diagonal; test it as one parallelogram with the
    // Möller-Trumbore barycentrics relaxed to the unit square.
    let p = d.cross(edge_v);
    let det = edge_u.dot(p);
    if det.abs() < f32::MIN_POSITIVE {
        return f32::INFINITY;
    }
    let inv = 1.0 / det;
    let s = o - corner;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return f32::INFINITY;
    }
    let q = s.cross(edge_u);
    let v = d.dot(q) * inv;
    if !(0.0..=1.0).contains(&v) {
        return f32::INFINITY;
    }
    let t = edge_v.dot(q) * inv;
    if t > tmin && t < tmax { t } else { f32::INFINITY }
}

/// Ray-plane test (plane through `point` with unit `normal`).
#[inline]
#[must_use]
pub fn intersect_plane(point: Vec3A, normal: Vec3A, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
    let denom = normal.dot(d);
    if denom.abs() < 1e-12 {
        return f32::INFINITY;
    }
    let t = (point - o).dot(normal) / denom;
    if t > tmin && t < tmax { t } else { f32::INFINITY }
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
