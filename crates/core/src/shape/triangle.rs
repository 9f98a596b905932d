//! Triangles: Möller-Trumbore intersection (one at a time, or four at once in SSE lanes for a
//! BVH leaf, bit for bit the same), and the geometric normal by winding with an optional
//! shading normal interpolated from vertex normals.

use glam::{BVec4A, Vec3A, Vec4};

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

/// Up to four triangles in structure-of-arrays form (lane k: triangle k), tested against one
/// ray at once. Each lane computes exactly what [`intersect_triangle`] computes, operation for
/// operation (glam's `cross` and `dot` orders), so hits equal the scalar ones bit for bit.
#[derive(Clone, Copy, Debug)]
pub struct Triangles4 {
    v0: [Vec4; 3],
    e1: [Vec4; 3],
    e2: [Vec4; 3],
    /// Lanes holding a triangle.
    used: BVec4A,
}

impl Triangles4 {
    /// The triangles `(v0, e1, e2)` (at most four) in lanes 0, 1, ...
    ///
    /// # Panics
    /// With more than four triangles.
    #[must_use]
    pub fn new(tris: &[(Vec3A, Vec3A, Vec3A)]) -> Self {
        assert!(tris.len() <= 4, "Triangles4 holds at most four triangles, got {}", tris.len());
        let lane = |f: &dyn Fn(&(Vec3A, Vec3A, Vec3A)) -> Vec3A, a: usize| {
            Vec4::from_array(std::array::from_fn(|k| tris.get(k).map_or(0.0, |t| f(t)[a])))
        };
        let axes = |f: &dyn Fn(&(Vec3A, Vec3A, Vec3A)) -> Vec3A| [0, 1, 2].map(|a| lane(f, a));
        let used = BVec4A::from_array(std::array::from_fn(|k| k < tris.len()));
        Self { v0: axes(&|t| t.0), e1: axes(&|t| t.1), e2: axes(&|t| t.2), used }
    }

    /// Hit distances of `o + t·d` in (tmin, tmax), infinity where a lane has none.
    #[inline(always)]
    #[must_use]
    pub fn hits(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> Vec4 {
        let [dx, dy, dz] = [Vec4::splat(d.x), Vec4::splat(d.y), Vec4::splat(d.z)];
        let [e1x, e1y, e1z] = self.e1;
        let [e2x, e2y, e2z] = self.e2;
        // p = d × e2, det = e1 · p (glam: x = a.y·b.z − b.y·a.z, and so on; dots summed x, y, z).
        let (px, py, pz) = (dy * e2z - e2y * dz, dz * e2x - e2z * dx, dx * e2y - e2x * dy);
        let det = e1x * px + e1y * py + e1z * pz;
        let inv = Vec4::ONE / det;
        let (sx, sy, sz) =
            (Vec4::splat(o.x) - self.v0[0], Vec4::splat(o.y) - self.v0[1], Vec4::splat(o.z) - self.v0[2]);
        let b1 = (sx * px + sy * py + sz * pz) * inv;
        let (qx, qy, qz) = (sy * e1z - e1y * sz, sz * e1x - e1z * sx, sx * e1y - e1x * sy);
        let b2 = (dx * qx + dy * qy + dz * qz) * inv;
        let t = (e2x * qx + e2y * qy + e2z * qz) * inv;
        // The scalar test's rejections, NaN included: it keeps a NaN b2 (and then rejects its t).
        let ok = det.abs().cmpge(Vec4::splat(f32::MIN_POSITIVE))
            & b1.cmpge(Vec4::ZERO)
            & b1.cmple(Vec4::ONE)
            & !b2.cmplt(Vec4::ZERO)
            & !(b1 + b2).cmpgt(Vec4::ONE)
            & t.cmpgt(Vec4::splat(tmin))
            & t.cmplt(Vec4::splat(tmax));
        Vec4::select(ok & self.used, t, Vec4::splat(f32::INFINITY))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(i: u32) -> f32 {
        (crate::sampling::pcg_hash(i) >> 8) as f32 / 16_777_216.0
    }

    fn point(i: u32) -> Vec3A {
        Vec3A::new(unit(3 * i), unit(3 * i + 1), unit(3 * i + 2)) * 4.0 - 2.0
    }

    #[test]
    fn four_lanes_hit_exactly_where_the_scalar_test_does() {
        let mut hits = 0;
        for set in 0..500u32 {
            let n = (set % 4 + 1) as usize;
            let tris: Vec<(Vec3A, Vec3A, Vec3A)> = (0..n as u32)
                .map(|k| {
                    let v0 = point(100 * set + 10 * k);
                    // Some triangles are degenerate (zero area).
                    let e1 = if k == 3 && set % 7 == 0 { Vec3A::ZERO } else { point(100 * set + 10 * k + 1) };
                    (v0, e1, point(100 * set + 10 * k + 2))
                })
                .collect();
            let four = Triangles4::new(&tris);
            for r in 0..40u32 {
                let o = point(50_000 + 100 * set + r) * 3.0;
                // Aim at a vertex, an edge's midpoint or a random point of a triangle, or
                // run parallel to one.
                let (v0, e1, e2) = tris[r as usize % n];
                let target = match r % 4 {
                    0 => v0 + e1,
                    1 => v0 + (e1 + e2) * 0.5,
                    2 => v0 + e1 * unit(r) * 0.5 + e2 * unit(r + 1) * 0.5,
                    _ => o + e1,
                };
                let d = (target - o).normalize_or_zero();
                let (tmin, tmax) = if r % 5 == 0 { (0.5, 3.0) } else { (0.0, f32::INFINITY) };
                let lanes = four.hits(o, d, tmin, tmax);
                for (k, &(v0, e1, e2)) in tris.iter().enumerate() {
                    let scalar = intersect_triangle(v0, e1, e2, o, d, tmin, tmax).0;
                    assert_eq!(lanes[k].to_bits(), scalar.to_bits(), "set {set}, ray {r}, triangle {k}");
                    hits += usize::from(scalar.is_finite());
                }
                for k in n..4 {
                    assert_eq!(lanes[k], f32::INFINITY, "set {set}, ray {r}: empty lane {k}");
                }
            }
        }
        assert!(hits > 2000, "only {hits} hits: the rays miss too often to test anything");
    }
}
