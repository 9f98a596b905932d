//! Triangles: Möller-Trumbore intersection, and the geometric normal by winding with an
//! optional shading normal interpolated from vertex normals.

use glam::Vec3A;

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

/// Geometric normal (by winding) and shading normal at the hit of `o + t·d`: the vertex normals
/// `table[k..k + 3]` interpolated and turned to the geometric normal's side (`k` = `u32::MAX`:
/// flat).
#[allow(clippy::too_many_arguments)]
#[inline]
#[must_use]
pub(super) fn normals(
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
    k: u32,
    o: Vec3A,
    d: Vec3A,
    tmin: f32,
    table: &[Vec3A],
) -> (Vec3A, Vec3A) {
    let ng = e1.cross(e2).normalize();
    if k == u32::MAX {
        return (ng, ng);
    }
    let (_, b1, b2) = intersect_triangle(v0, e1, e2, o, d, tmin, f32::INFINITY);
    let k = k as usize;
    let n = (table[k] * (1.0 - b1 - b2) + table[k + 1] * b1 + table[k + 2] * b2).try_normalize().unwrap_or(ng);
    (ng, if n.dot(ng) < 0.0 { -n } else { n })
}
