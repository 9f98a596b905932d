//! The film: per-pixel sums of radiance, of squared radiance, and sample counts.
//!
//! Sums are kept in exact fixed point (i128, 2⁻⁴⁰ units): every f32 sample converts to within
//! 2⁻⁴⁰, and integer addition is associative, so samples [0, a) and [a, b) rendered
//! apart (other threads, other passes, other machines) merge into exactly the film of [0, b).

use glam::Vec3A;

const SCALE: f64 = (1u64 << 40) as f64;

/// Side of the square tiles of an image: the blocks handed to render threads, and the unit by
/// which an adaptive round is split across workers (tile t is the t-th, row by row).
pub const TILE: u32 = 16;

/// Number of [`TILE`]s of a `width × height` image (saturating: a partial's header is read
/// before its resolution is checked).
#[must_use]
pub fn tile_count(width: u32, height: u32) -> u32 {
    width.div_ceil(TILE).saturating_mul(height.div_ceil(TILE))
}
/// A rectangle of pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Block {
    /// Left.
    pub x0: u32,
    /// Top.
    pub y0: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl Block {
    /// Whether pixel (x, y) is inside.
    #[inline]
    #[must_use]
    pub fn contains(&self, x: u32, y: u32) -> bool {
        x >= self.x0 && y >= self.y0 && x - self.x0 < self.w && y - self.y0 < self.h
    }

    /// Whether the two rectangles share a pixel.
    #[must_use]
    pub fn overlaps(&self, o: &Block) -> bool {
        self.x0 < o.x0 + o.w && o.x0 < self.x0 + self.w && self.y0 < o.y0 + o.h && o.y0 < self.y0 + self.h
    }

    /// Indices of its pixels in a `width`-wide image, row by row.
    pub fn pixels(self, width: u32) -> impl Iterator<Item = usize> {
        (self.y0..self.y0 + self.h)
            .flat_map(move |y| (self.x0..self.x0 + self.w).map(move |x| (y * width + x) as usize))
    }
}

/// Largest sample value kept; larger ones (never physical here) are clamped so sums cannot overflow.
const MAX_SAMPLE: f32 = 1e12;

/// Converts a scaled value to fixed point, truncating towards zero (a bias below 2⁻⁴⁰ per
/// sample, far under f32 precision). Magnitudes below 2⁶² (every radiance below ~4·10⁶,
/// squares below ~2·10³) go through i64, a single instruction, where an f64 to i128
/// conversion is a library call.
#[inline]
fn to_fixed(x: f64) -> i128 {
    const LIMIT: f64 = (1u64 << 62) as f64;
    if x.abs() < LIMIT { i128::from(x as i64) } else { x as i128 }
}

/// An i128 fixed-point sum as f64: one instruction when it fits in an i64 (sums below 2²³
/// in radiance units, nearly always), else the library conversion.
#[inline]
fn to_f64(x: i128) -> f64 {
    match i64::try_from(x) {
        Ok(v) => v as f64,
        Err(_) => wide_to_f64(x),
    }
}

/// The library conversion, out of line: inlined, the compiler computes both conversions and
/// selects (the i128 one is an instruction to it, safe to run speculatively), so every call
/// paid for the library routine.
#[cold]
#[inline(never)]
fn wide_to_f64(x: i128) -> f64 {
    x as f64
}

/// Accumulated samples of an image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Σ radiance per pixel and channel, in 2⁻⁴⁰ units.
    pub sum: Vec<[i128; 3]>,
    /// Σ radiance² per pixel and channel, in 2⁻⁴⁰ units.
    pub sum_sq: Vec<[i128; 3]>,
    /// Samples per pixel.
    pub count: Vec<u32>,
}

impl Film {
    /// An empty film.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self { width, height, sum: vec![[0; 3]; n], sum_sq: vec![[0; 3]; n], count: vec![0; n] }
    }

    /// Every pixel back to no samples, in place.
    pub fn clear(&mut self) {
        self.sum.fill([0; 3]);
        self.sum_sq.fill([0; 3]);
        self.count.fill(0);
    }

    /// Number of pixels.
    #[must_use]
    pub fn len(&self) -> usize {
        self.count.len()
    }

    /// Whether the film has no pixels.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.count.is_empty()
    }

    /// Adds one sample to pixel `i` (see [`Film::add_all`]).
    #[inline]
    pub fn add(&mut self, i: usize, v: Vec3A) {
        self.add_all(i, std::slice::from_ref(&v));
    }

    /// Adds samples to pixel `i` (finite radiance expected, clamped to ±10¹²; negative only
    /// where a control variate was subtracted, see [`crate::light_silhouette`]): the sums are
    /// the same however the samples are grouped.
    #[inline]
    pub fn add_all(&mut self, i: usize, vs: &[Vec3A]) {
        let (mut sum, mut sq) = ([0i128; 3], [0i128; 3]);
        for v in vs {
            let v = v.clamp(Vec3A::splat(-MAX_SAMPLE), Vec3A::splat(MAX_SAMPLE));
            for c in 0..3 {
                let x = f64::from(v[c]);
                sum[c] += to_fixed(x * SCALE);
                sq[c] += to_fixed(x * x * SCALE);
            }
        }
        for c in 0..3 {
            self.sum[i][c] += sum[c];
            self.sum_sq[i][c] += sq[c];
        }
        self.count[i] += vs.len() as u32;
    }

    /// Adds every pixel of `other` (same size) into this film.
    ///
    /// # Panics
    /// If the sizes differ.
    pub fn merge(&mut self, other: &Film) {
        assert_eq!((self.width, self.height), (other.width, other.height), "film sizes differ");
        for i in 0..self.len() {
            for c in 0..3 {
                self.sum[i][c] += other.sum[i][c];
                self.sum_sq[i][c] += other.sum_sq[i][c];
            }
            self.count[i] += other.count[i];
        }
    }

    /// Adds a `w × h` block film at pixel offset (x0, y0).
    pub fn merge_block(&mut self, x0: u32, y0: u32, block: &Film) {
        self.combine_block::<false>(x0, y0, block);
    }

    /// Takes out a block film added with [`Film::merge_block`] at (x0, y0).
    pub fn unmerge_block(&mut self, x0: u32, y0: u32, block: &Film) {
        self.combine_block::<true>(x0, y0, block);
    }

    /// Adds (`TAKE`: subtracts) the block film's sums and counts at pixel offset (x0, y0).
    fn combine_block<const TAKE: bool>(&mut self, x0: u32, y0: u32, block: &Film) {
        for y in 0..block.height {
            for x in 0..block.width {
                let src = (y * block.width + x) as usize;
                let dst = ((y0 + y) * self.width + x0 + x) as usize;
                for c in 0..3 {
                    if TAKE {
                        self.sum[dst][c] -= block.sum[src][c];
                        self.sum_sq[dst][c] -= block.sum_sq[src][c];
                    } else {
                        self.sum[dst][c] += block.sum[src][c];
                        self.sum_sq[dst][c] += block.sum_sq[src][c];
                    }
                }
                if TAKE {
                    self.count[dst] -= block.count[src];
                } else {
                    self.count[dst] += block.count[src];
                }
            }
        }
    }

    /// Estimated relative RMSE of this film's image when `first` holds the first half of every
    /// pixel's samples (the same film at half the count): the halves' means A and B give
    /// E|A − B|² = 4·Var((A + B)/2) per channel. Unlike the sample variance, this holds for
    /// low-discrepancy samples, whose means converge faster than 1/√n when each half is a net of
    /// its own (a prefix of a power-of-two count). Pixels whose counts are not in that ratio
    /// count as exact; infinite for a black image with noise.
    #[must_use]
    pub fn half_difference_error(&self, first: &Film) -> f64 {
        let (mut e2, mut mean) = (0.0f64, 0.0f64);
        for i in 0..self.len() {
            let n = self.count[i];
            mean += f64::from(self.mean(i).element_sum()) / 3.0;
            if n >= 2 && first.count[i] * 2 == n {
                e2 += self.half_variance(i, &first.sum[i]);
            }
        }
        if mean <= 0.0 {
            return if e2 == 0.0 { 0.0 } else { f64::INFINITY };
        }
        (e2 / self.len() as f64).sqrt() / (mean / self.len() as f64)
    }

    /// The variance of pixel `i`'s mean (averaged over channels) that the difference of its
    /// halves estimates, |A − B|²/(4·3), when `first` holds the sums of the first half of its
    /// samples (its count is even).
    #[must_use]
    #[inline]
    pub fn half_variance(&self, i: usize, first: &[i128; 3]) -> f64 {
        // A − B from the exact sums: (ΣA − (Σ − ΣA)) / (n/2).
        let k = 1.0 / (SCALE * f64::from(self.count[i] / 2));
        let d2: f64 = (0..3).map(|c| to_f64(2 * first[c] - self.sum[i][c]) * k).map(|d| d * d).sum();
        d2 / 12.0
    }

    /// Mean radiance of pixel `i` (zero with no samples).
    #[must_use]
    pub fn mean(&self, i: usize) -> Vec3A {
        let n = self.count[i];
        if n == 0 {
            return Vec3A::ZERO;
        }
        let k = 1.0 / (SCALE * f64::from(n));
        let s = self.sum[i];
        Vec3A::new((to_f64(s[0]) * k) as f32, (to_f64(s[1]) * k) as f32, (to_f64(s[2]) * k) as f32)
    }

    /// Estimated variance of pixel `i`'s mean, per channel: s²/n with s² the sample variance.
    #[must_use]
    #[inline]
    pub fn variance_of_mean(&self, i: usize) -> Vec3A {
        let n = f64::from(self.count[i]);
        if n < 2.0 {
            return Vec3A::ZERO;
        }
        let k = 1.0 / (SCALE * n);
        let mut out = [0f32; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let mean = to_f64(self.sum[i][c]) * k;
            let mean_sq = to_f64(self.sum_sq[i][c]) * k;
            *o = ((mean_sq - mean * mean).max(0.0) / (n - 1.0)) as f32;
        }
        Vec3A::from_array(out)
    }

    fn relative(var: f64, mean: f64, len: usize) -> f64 {
        if mean <= 0.0 || len == 0 {
            return f64::INFINITY;
        }
        let n = len as f64;
        (var / n).sqrt() / (mean / n)
    }

    /// Linear RGB means, row-major, 3 floats per pixel.
    #[must_use]
    pub fn to_rgb(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.len() * 3);
        for i in 0..self.len() {
            out.extend_from_slice(&self.mean(i).to_array());
        }
        out
    }

    /// Smallest per-pixel sample count.
    #[must_use]
    pub fn min_count(&self) -> u32 {
        self.count.iter().copied().min().unwrap_or(0)
    }

    /// Relative standard error of the image: sqrt(mean per-pixel variance of the mean) divided
    /// by the mean radiance (both averaged over pixels and channels).
    #[must_use]
    pub fn relative_error(&self) -> f64 {
        let mut var = 0.0f64;
        let mut mean = 0.0f64;
        for i in 0..self.len() {
            var += f64::from(self.variance_of_mean(i).element_sum()) / 3.0;
            mean += f64::from(self.mean(i).element_sum()) / 3.0;
        }
        Self::relative(var, mean, self.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merging_is_exact_whatever_the_split() {
        let values: Vec<Vec3A> =
            (0..1000).map(|i| Vec3A::splat((i as f32 * 0.7311).sin().abs() * 10f32.powi(i % 7 - 3))).collect();
        let mut whole = Film::new(1, 1);
        values.iter().for_each(|v| whole.add(0, *v));
        for split in [0, 1, 333, 999] {
            let (mut a, mut b) = (Film::new(1, 1), Film::new(1, 1));
            values[..split].iter().for_each(|v| a.add(0, *v));
            values[split..].iter().for_each(|v| b.add(0, *v));
            b.merge(&a);
            assert_eq!(b, whole, "split at {split}");
        }
        // Adding in batches (as the renderer does) gives the same sums, clamping included.
        let mut batched = Film::new(1, 1);
        values.chunks(8).for_each(|c| batched.add_all(0, c));
        assert_eq!(batched, whole);
        let (mut one, mut all) = (Film::new(1, 1), Film::new(1, 1));
        let odd = [Vec3A::splat(-1.0), Vec3A::splat(2e12), Vec3A::new(0.5, 0.0, 3.0)];
        odd.iter().for_each(|v| one.add(0, *v));
        all.add_all(0, &odd);
        assert_eq!(one, all);
    }

    #[test]
    fn mean_and_variance_match_direct_formulas() {
        let mut f = Film::new(1, 1);
        for v in [1.0f32, 2.0, 3.0, 4.0] {
            f.add(0, Vec3A::splat(v));
        }
        assert!((f.mean(0).x - 2.5).abs() < 1e-9);
        // sample variance 5/3, of the mean 5/12
        assert!((f.variance_of_mean(0).x - 5.0 / 12.0).abs() < 1e-6);
    }
}
