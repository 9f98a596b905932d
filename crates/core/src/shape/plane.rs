//! Infinite planes, tested outside the BVH.

use glam::Vec3A;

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
