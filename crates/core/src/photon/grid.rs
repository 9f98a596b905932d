//! A hashed uniform grid for fixed-radius photon queries (Teschner et al. 2003, "Optimized
//! spatial hashing"; the layout of Hachisuka and Jensen's SPPM grid).
//!
//! Why a grid and not a kd-tree: every photon map of progressive photon mapping is queried with
//! one radius `r` known before it is built, so cells of side `2r` bound every query to the 2×2×2
//! cells around the point; the grid builds in O(n) by one counting sort (a kd-tree needs
//! O(n log n) and a k-nearest search we never use), and its contents and iteration order are a
//! pure function of the photon order, which keeps images bit-identical whatever the threads.

use glam::Vec3A;

/// Bucket ranges of a hashed grid over items sorted by bucket.
#[derive(Clone, Debug, Default)]
pub struct HashGrid {
    inv_cell: f32,
    mask: u64,
    /// Bounds of the items grown by the radius: queries outside find nothing.
    lo: Vec3A,
    hi: Vec3A,
    /// `start[b]..start[b + 1]` is the range of the sorted items in bucket `b`.
    start: Vec<u32>,
}

#[inline]
fn cell_hash(x: i32, y: i32, z: i32) -> u64 {
    // Three large odd multipliers (Teschner 2003) folded through a 64-bit finaliser.
    let h = (x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (y as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
        ^ (z as u64).wrapping_mul(0x1656_67b1_9e37_79f9);
    crate::sampling::mix64(h)
}

impl HashGrid {
    /// Sorts `items` by bucket (a stable counting sort, so the order within a bucket is the
    /// input order) for queries of radius `radius` (> 0), and returns the grid over them.
    /// Queries then walk contiguous runs of `items`.
    pub fn build_sorted<T: Copy>(items: &mut Vec<T>, position: impl Fn(&T) -> Vec3A, radius: f32) -> Self {
        let n = items.len();
        if n == 0 || radius <= 0.0 || !radius.is_finite() {
            return Self::default();
        }
        // Two buckets per item or more: a query walks 8 buckets and meets about 4 items of
        // unrelated cells, cheap beside the ~5 candidates per item found.
        let buckets = (2 * n).next_power_of_two().max(64);
        let mask = buckets as u64 - 1;
        let inv_cell = 0.5 / radius;
        let keys: Vec<u32> = items
            .iter()
            .map(|t| {
                let c = (position(t) * inv_cell).floor();
                (cell_hash(c.x as i32, c.y as i32, c.z as i32) & mask) as u32
            })
            .collect();
        let mut start = vec![0u32; buckets + 1];
        for &k in &keys {
            start[k as usize + 1] += 1;
        }
        for b in 0..buckets {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut sorted = items.clone();
        for (t, &k) in items.iter().zip(&keys) {
            let slot = &mut fill[k as usize];
            sorted[*slot as usize] = *t;
            *slot += 1;
        }
        *items = sorted;
        let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        for t in items.iter() {
            lo = lo.min(position(t));
            hi = hi.max(position(t));
        }
        Self { inv_cell, mask, lo: lo - Vec3A::splat(radius), hi: hi + Vec3A::splat(radius), start }
    }

    /// Whether nothing was stored.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.start.last().is_none_or(|&n| n == 0)
    }

    /// Calls `f` with the index (into the sorted items) of every item in the 2×2×2 cells
    /// around `p`: a superset of the items within the build radius, each at most once.
    #[inline]
    pub fn for_each_candidate(&self, p: Vec3A, mut f: impl FnMut(usize)) {
        if self.is_empty() || p.cmplt(self.lo).any() || p.cmpgt(self.hi).any() {
            return;
        }
        // The cells overlapping [p - r, p + r]: with cells of side 2r these are the cell of p
        // and its neighbour on the nearer side along each axis.
        let q = p * self.inv_cell;
        let c = q.floor();
        let lo = Vec3A::new(
            if q.x - c.x < 0.5 { c.x - 1.0 } else { c.x },
            if q.y - c.y < 0.5 { c.y - 1.0 } else { c.y },
            if q.z - c.z < 0.5 { c.z - 1.0 } else { c.z },
        );
        let (x0, y0, z0) = (lo.x as i32, lo.y as i32, lo.z as i32);
        let mut seen = [usize::MAX; 8];
        let mut k = 0;
        for dz in 0..2 {
            for dy in 0..2 {
                for dx in 0..2 {
                    let b = (cell_hash(x0 + dx, y0 + dy, z0 + dz) & self.mask) as usize;
                    // Two cells may hash to one bucket: visit each bucket once.
                    if seen[..k].contains(&b) {
                        continue;
                    }
                    seen[k] = b;
                    k += 1;
                    for i in self.start[b] as usize..self.start[b + 1] as usize {
                        f(i);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::mix64;

    fn unit(h: u64) -> f32 {
        (h >> 40) as f32 / (1u64 << 24) as f32
    }

    #[test]
    fn grid_finds_exactly_the_points_brute_force_finds() {
        let pts: Vec<Vec3A> = (0..3000u64)
            .map(|i| {
                let h = mix64(i);
                Vec3A::new(unit(h), unit(mix64(h)), unit(mix64(h ^ 7))) * 4.0 - Vec3A::splat(2.0)
            })
            .collect();
        for r in [0.01f32, 0.1, 0.37, 3.0] {
            let mut tagged: Vec<(Vec3A, u32)> = pts.iter().copied().zip(0..).collect();
            let g = HashGrid::build_sorted(&mut tagged, |t| t.0, r);
            for q in 0..200u64 {
                let h = mix64(q ^ 0xabc);
                let p = Vec3A::new(unit(h), unit(mix64(h)), unit(mix64(h ^ 3))) * 5.0 - Vec3A::splat(2.5);
                let mut found = Vec::new();
                g.for_each_candidate(p, |i| {
                    if tagged[i].0.distance_squared(p) < r * r {
                        found.push(tagged[i].1);
                    }
                });
                found.sort_unstable();
                let n = found.len();
                found.dedup();
                assert_eq!(n, found.len(), "an index was visited twice");
                let brute: Vec<u32> =
                    (0..pts.len() as u32).filter(|&i| pts[i as usize].distance_squared(p) < r * r).collect();
                assert_eq!(found, brute, "r = {r}, p = {p}");
            }
        }
    }

    #[test]
    fn empty_and_degenerate_inputs() {
        let g = HashGrid::build_sorted(&mut Vec::<Vec3A>::new(), |p| *p, 1.0);
        g.for_each_candidate(Vec3A::ZERO, |_| panic!("empty grid visited a point"));
        let g = HashGrid::build_sorted(&mut vec![Vec3A::ZERO; 5], |p| *p, 0.0);
        assert!(g.is_empty());
        let g = HashGrid::build_sorted(&mut vec![Vec3A::ONE; 5], |p| *p, 0.5);
        let mut n = 0;
        g.for_each_candidate(Vec3A::ONE, |_| n += 1);
        assert_eq!(n, 5);
    }
}
