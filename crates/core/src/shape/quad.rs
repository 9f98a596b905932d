//! Quads: parallelograms `corner + u·edge_u + v·edge_v`, u, v in [0, 1].

use glam::Vec3A;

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
