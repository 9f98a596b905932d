//! Spheres: intersection stable for distant spheres, and the outward normal.

use glam::Vec3A;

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

/// Outward unit normal at `p` on the sphere.
#[inline]
#[must_use]
pub(super) fn normal(center: Vec3A, radius: f32, p: Vec3A) -> Vec3A {
    ((p - center) / radius).normalize()
}
