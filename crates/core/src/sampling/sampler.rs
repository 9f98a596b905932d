//! Deterministic per-pixel samplers.
//!
//! Every number a sampler returns is a pure function of (seed, pixel, sample index,
//! dimension), so an image does not depend on the thread count or on how sample ranges are
//! split between passes or machines (STYLE.md habit 4).

use super::hash::{mix64, sample_key, u32_to_unit};
use super::lanes::Lanes;
use glam::Vec2;
use rand_mt::Mt;
use serde::{Deserialize, Serialize};

/// The sample generators Penumbra offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Independent uniform numbers from a PCG32 stream seeded per pixel sample.
    Independent,
    /// Jittered 4x4 strata for each pair of dimensions, strata shuffled per block of 16 samples.
    Stratified,
    /// Owen-scrambled Sobol' (0,2)-sequence, padded per dimension pair (Burley 2020).
    #[default]
    Sobol,
    /// Mersenne Twister MT19937 (the seed report's generator), seeded per pixel sample.
    Mt,
}

impl SamplerKind {
    /// All samplers, in a fixed order (for benchmarks and tests).
    pub const ALL: [SamplerKind; 4] = [Self::Independent, Self::Stratified, Self::Sobol, Self::Mt];

    /// The name used on the command line and in scene files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Independent => "independent",
            Self::Stratified => "stratified",
            Self::Sobol => "sobol",
            Self::Mt => "mt",
        }
    }

    /// Parses a name as written by [`SamplerKind::name`] (also accepts a few aliases).
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name.to_ascii_lowercase().as_str() {
            "independent" | "pcg" | "random" => Self::Independent,
            "stratified" | "jittered" => Self::Stratified,
            "sobol" | "ldsampler" | "low-discrepancy" | "owen" => Self::Sobol,
            "mt" | "mersenne" | "mersenne-twister" | "mt19937" => Self::Mt,
            _ => return None,
        })
    }
}

impl std::fmt::Display for SamplerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Minimal PCG32 (O'Neill 2014), XSH-RR output.
#[derive(Clone, Copy, Debug)]
struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    fn new(key: u64) -> Self {
        let mut rng = Self { state: 0, inc: (mix64(key ^ 0x5851_f42d_4c95_7f2d) << 1) | 1 };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(key);
        rng.next_u32();
        rng
    }

    #[inline]
    fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }
}

/// Laine-Karras style hash permutation (Burley 2020, listing 2): bit i of the result depends
/// only on bits <= i of the input.
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Nested uniform (Owen) scramble of a 32-bit binary fraction: each bit is flipped by a hash
/// of the bits above it.
#[cfg(test)]
fn owen_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// Sobol' dimension 1 for one byte of the index, bit-reversed: `SOBOL1[k][b]` is the XOR of
/// the generator matrix columns selected by the bits of `b << 8k` (columns v₀ = 2³¹,
/// vᵢ₊₁ = vᵢ ^ (vᵢ >> 1)), reversed because the Owen scramble works on reversed bits.
/// Four lookups replace a loop over all 32 bits of a scrambled index.
static SOBOL1: [[u32; 256]; 4] = byte_tables(sobol_columns(1, 0, [1, 0, 0]));

/// Generator matrix columns of a Sobol' dimension from its primitive polynomial (degree,
/// middle coefficients `a`) and initial direction numbers (Joe and Kuo 2008, new-joe-kuo-6:
/// dimension 1 is x + 1 with m = 1, dimension 2 x² + x + 1 with m = 1, 3, dimension 3
/// x³ + x + 1 with m = 1, 3, 1).
const fn sobol_columns(degree: usize, a: u32, m_init: [u32; 3]) -> [u32; 32] {
    let mut m = [0u32; 32];
    let mut i = 0;
    while i < 32 {
        if i < degree {
            m[i] = m_init[i];
        } else {
            // m_i = 2a₁m_{i-1} ⊕ 4a₂m_{i-2} ⊕ … ⊕ 2^{s-1}a_{s-1}m_{i-s+1} ⊕ 2^s m_{i-s} ⊕ m_{i-s}
            let mut v = m[i - degree] ^ (m[i - degree] << degree);
            let mut k = 1;
            while k < degree {
                if (a >> (degree - 1 - k)) & 1 == 1 {
                    v ^= m[i - k] << k;
                }
                k += 1;
            }
            m[i] = v;
        }
        i += 1;
    }
    let mut cols = [0u32; 32];
    let mut j = 0;
    while j < 32 {
        cols[j] = m[j] << (31 - j);
        j += 1;
    }
    cols
}

/// `t[k][b]`: the XOR of the columns selected by the bits of `b << 8k`, bit-reversed (the Owen
/// scramble works on reversed bits). Four lookups replace a loop over all 32 bits of an index.
const fn byte_tables(cols: [u32; 32]) -> [[u32; 256]; 4] {
    let mut t = [[0u32; 256]; 4];
    let mut k = 0;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            let mut y = 0u32;
            let mut bit = 0;
            while bit < 8 {
                if b & (1 << bit) != 0 {
                    y ^= cols[8 * k + bit];
                }
                bit += 1;
            }
            t[k][b] = y.reverse_bits();
            b += 1;
        }
        k += 1;
    }
    t
}

static SOBOL2: [[u32; 256]; 4] = byte_tables(sobol_columns(2, 1, [1, 3, 0]));
static SOBOL3: [[u32; 256]; 4] = byte_tables(sobol_columns(3, 1, [1, 3, 1]));

#[inline]
pub(super) fn table_reversed(t: &[[u32; 256]; 4], index: u32) -> u32 {
    let b = index.to_le_bytes();
    t[0][b[0] as usize] ^ t[1][b[1] as usize] ^ t[2][b[2] as usize] ^ t[3][b[3] as usize]
}

/// Sobol' dimension 1 of the (0,2)-sequence, bit-reversed.
#[inline]
fn sobol_1_reversed(index: u32) -> u32 {
    table_reversed(&SOBOL1, index)
}

/// Sobol' dimension 0 (van der Corput) and 1 of the (0,2)-sequence, as 32-bit fractions.
#[cfg(test)]
fn sobol_02(index: u32) -> (u32, u32) {
    (index.reverse_bits(), sobol_1_reversed(index).reverse_bits())
}

/// The bit-by-bit definition of [`sobol_02`]'s second dimension (kept for the test).
#[cfg(test)]
fn sobol_1_reference(index: u32) -> u32 {
    let mut y = 0u32;
    let mut v = 1u32 << 31;
    let mut i = index;
    while i != 0 {
        if i & 1 != 0 {
            y ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    y
}

/// Random permutation element (Kensler 2013, "Correlated multi-jittered sampling").
#[inline]
fn permute(mut i: u32, l: u32, p: u32) -> u32 {
    let mut w = l - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170_893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929_eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | (p >> 27));
        i = i.wrapping_mul(0x6935_fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dc_b303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e50_1cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860_a3df);
        i &= w;
        i ^= i >> 5;
        if i < l {
            break;
        }
    }
    (i.wrapping_add(p)) % l
}

const STRATA_SIDE: u32 = 4;
const STRATA: u32 = STRATA_SIDE * STRATA_SIDE;

enum State {
    Pcg(Pcg32),
    Mt(Box<Mt>),
    Counter,
}

/// A sampler positioned at one (pixel, sample index); hands out consecutive dimensions.
pub struct PixelSampler {
    kind: SamplerKind,
    seed: u64,
    key: u64,
    pixel: u32,
    index: u32,
    /// `index.reverse_bits()`, computed once per sample.
    index_rev: u32,
    dim: u32,
    state: State,
    /// `seed_dim_key(seed, d)` for the first dimensions, computed once per sampler.
    dim_keys: Box<[u64; DIM_KEYS]>,
    /// The four-lane scrambles, where the CPU runs them (asked once per sampler).
    lanes: Option<Lanes>,
}

/// Dimensions whose (seed, dimension) key is tabulated.
const DIM_KEYS: usize = 64;

/// The per-(seed, dimension) half of [`PixelSampler::pixel_dim_hash`].
#[inline]
fn seed_dim_key(seed: u64, dim: u32) -> u64 {
    mix64(seed.wrapping_add(u64::from(dim).wrapping_mul(0x9e37_79b9_7f4a_7c15)))
}

impl PixelSampler {
    /// A sampler of the given kind and seed; call [`PixelSampler::start`] before drawing.
    #[must_use]
    pub fn new(kind: SamplerKind, seed: u64) -> Self {
        let state = match kind {
            SamplerKind::Independent => State::Pcg(Pcg32::new(0)),
            SamplerKind::Mt => State::Mt(Box::new(Mt::new(0))),
            SamplerKind::Stratified | SamplerKind::Sobol => State::Counter,
        };
        Self {
            kind,
            seed,
            key: 0,
            pixel: 0,
            index: 0,
            index_rev: 0,
            dim: 0,
            state,
            dim_keys: Box::new(std::array::from_fn(|d| seed_dim_key(seed, d as u32))),
            lanes: if kind == SamplerKind::Sobol { Lanes::detect() } else { None },
        }
    }

    /// The kind of this sampler.
    #[must_use]
    pub fn kind(&self) -> SamplerKind {
        self.kind
    }

    /// Positions the sampler at sample `index` of pixel `pixel` (a linear pixel id), dimension 0.
    #[inline]
    pub fn start(&mut self, pixel: u32, index: u32) {
        self.pixel = pixel;
        self.index = index;
        self.index_rev = index.reverse_bits();
        self.dim = 0;
        // Only the stream generators need the per-sample key; the counter-based samplers hash
        // (pixel, dimension) and index on their own.
        match &mut self.state {
            State::Pcg(rng) => {
                self.key = sample_key(self.seed, pixel, index);
                *rng = Pcg32::new(self.key);
            }
            // MT19937 takes a 32-bit seed; fold the 64-bit key.
            State::Mt(mt) => {
                self.key = sample_key(self.seed, pixel, index);
                mt.reseed((self.key ^ (self.key >> 32)) as u32);
            }
            State::Counter => {}
        }
    }

    /// Whether [`PixelSampler::start_at`] can resume a sample at a later dimension: true for
    /// the counter-based samplers (Sobol', stratified), whose numbers are pure functions of
    /// (pixel, index, dimension); false for the stream generators.
    #[must_use]
    pub fn resumable(&self) -> bool {
        matches!(self.state, State::Counter)
    }

    /// Positions a counter-based sampler at sample `index` of `pixel`, dimension `dim`: the
    /// numbers it then draws equal those [`PixelSampler::start`] would give after `dim`
    /// dimensions. Only for [`PixelSampler::resumable`] samplers.
    #[inline]
    pub fn start_at(&mut self, pixel: u32, index: u32, dim: u32) {
        debug_assert!(self.resumable());
        self.start(pixel, index);
        self.dim = dim;
    }

    /// The current dimension (how many slots this sample has consumed).
    #[must_use]
    pub fn dimension(&self) -> u32 {
        self.dim
    }

    /// Hash of (seed, pixel, dimension), the same for every sample index of the pixel.
    #[inline]
    fn pixel_dim_hash(&self) -> u64 {
        let d = self.dim as usize;
        let seed_dim = if d < DIM_KEYS { self.dim_keys[d] } else { seed_dim_key(self.seed, self.dim) };
        mix64(seed_dim ^ u64::from(self.pixel))
    }

    /// One number in [0, 1).
    #[inline]
    pub fn get_1d(&mut self) -> f32 {
        let v = match &mut self.state {
            State::Pcg(rng) => u32_to_unit(rng.next_u32()),
            State::Mt(mt) => u32_to_unit(mt.next_u32()),
            State::Counter => {
                let h = self.pixel_dim_hash();
                match self.kind {
                    SamplerKind::Sobol => {
                        // owen(owen(i, a).reverse_bits(), b) with owen(x, s) =
                        // rev(lk(rev(x), s)): the inner reversals cancel.
                        let idx = laine_karras(self.index_rev, h as u32).reverse_bits();
                        u32_to_unit(laine_karras(idx, (h >> 32) as u32).reverse_bits())
                    }
                    _ => {
                        let block = self.index / STRATA;
                        let p = mix64(h ^ u64::from(block));
                        let s = permute(self.index % STRATA, STRATA, p as u32);
                        let jitter = u32_to_unit((p >> 32) as u32 ^ pcg_hash_index(self.index));
                        (s as f32 + jitter) / STRATA as f32
                    }
                }
            }
        };
        self.dim += 1;
        v
    }

    /// Points `first .. first + out.len()` of `k` in the current 2D dimension, into `out`,
    /// without moving to the next dimension (call [`PixelSampler::skip_dimension`] after the
    /// last ones). For the Sobol' and stratified samplers point `j` is point `index·k + j` of
    /// the pixel's sequence in that dimension, so the `k·spp` points of a pixel form one
    /// stratified set (splitting: several shadow rays per camera ray); the stream samplers
    /// just draw the next numbers.
    #[inline]
    pub fn get_2d_split(&mut self, first: u32, k: u32, out: &mut [Vec2]) {
        if self.kind == SamplerKind::Sobol {
            // The (pixel, dimension) seeds once for all k points (24-bit values: below 1).
            let keys = sobol_keys(self.pixel_dim_hash());
            let base = self.index.wrapping_mul(k);
            if let Some(lanes) = self.lanes.filter(|_| out.len() > 1) {
                lanes.split_points(base, first, keys, &SOBOL1, out);
                return;
            }
            for (j, o) in (first..).zip(out.iter_mut()) {
                *o = sobol_2d_keyed(base.wrapping_add(j).reverse_bits(), keys);
            }
            return;
        }
        let (index, index_rev) = (self.index, self.index_rev);
        for (j, o) in (first..).zip(out.iter_mut()) {
            self.index = index.wrapping_mul(k).wrapping_add(j);
            self.index_rev = self.index.reverse_bits();
            *o = self.get_2d();
            self.dim -= 1;
        }
        self.index = index;
        self.index_rev = index_rev;
    }

    /// A pixel position and a lens point, stratified together: for the Sobol' sampler, Sobol'
    /// dimensions 0-3 of one shuffled index, each Owen-scrambled; the others draw two 2D
    /// points. The lens point takes dimensions 0 and 1, the one pair of the four whose every
    /// prefix of 2^k points is a (0,k,2)-net: a defocused pixel's noise is nearly all over the
    /// lens, while the pixel's own box matters only at edges near focus. Consumes two
    /// dimensions.
    #[inline]
    pub fn get_4d(&mut self) -> (Vec2, Vec2) {
        if self.kind != SamplerKind::Sobol {
            let a = self.get_2d();
            return (a, self.get_2d());
        }
        let h = self.pixel_dim_hash();
        let [hi, hx, hy] = sobol_keys(h);
        let h2 = mix64(h ^ 0x2545_f491_4f6c_dd1d);
        let idx = laine_karras(self.index_rev, hi).reverse_bits();
        let y_rev = sobol_1_reversed(idx);
        let z_rev = table_reversed(&SOBOL2, idx);
        let w_rev = table_reversed(&SOBOL3, idx);
        let (x, seeds) = ([idx, y_rev, z_rev, w_rev], [hx, hy, h2 as u32, (h2 >> 32) as u32]);
        let v = match self.lanes {
            Some(lanes) => lanes.units(x, seeds),
            None => std::array::from_fn(|l| u32_to_unit(laine_karras(x[l], seeds[l]).reverse_bits())),
        };
        self.dim += 2;
        (Vec2::new(v[2], v[3]), Vec2::new(v[0], v[1]))
    }

    /// Moves to the next dimension (after [`PixelSampler::get_2d_split`]).
    #[inline]
    pub fn skip_dimension(&mut self) {
        self.dim += 1;
    }

    /// Two numbers in [0, 1)^2, stratified together by the stratified and Sobol' samplers.
    #[inline]
    pub fn get_2d(&mut self) -> Vec2 {
        let v = match &mut self.state {
            State::Pcg(rng) => Vec2::new(u32_to_unit(rng.next_u32()), u32_to_unit(rng.next_u32())),
            State::Mt(mt) => Vec2::new(u32_to_unit(mt.next_u32()), u32_to_unit(mt.next_u32())),
            State::Counter => {
                let h = self.pixel_dim_hash();
                match self.kind {
                    SamplerKind::Sobol => sobol_2d(self.index_rev, h),
                    _ => {
                        let block = self.index / STRATA;
                        let p = mix64(h ^ u64::from(block));
                        let s = permute(self.index % STRATA, STRATA, p as u32);
                        let j = mix64(p ^ u64::from(self.index));
                        let jx = u32_to_unit(j as u32);
                        let jy = u32_to_unit((j >> 32) as u32);
                        Vec2::new(
                            ((s % STRATA_SIDE) as f32 + jx) / STRATA_SIDE as f32,
                            ((s / STRATA_SIDE) as f32 + jy) / STRATA_SIDE as f32,
                        )
                    }
                }
            }
        };
        self.dim += 1;
        // Guard against rounding to exactly 1.0 in the stratified sum.
        v.min(Vec2::splat(1.0 - f32::EPSILON / 2.0))
    }
}

/// Point `rev(index_rev)` of the padded Owen-scrambled Sobol' (0,2)-sequence of the (pixel,
/// dimension) with hash `h`. Shuffling the index with a nested uniform scramble keeps every
/// power-of-two prefix an aligned block of the sequence, hence a net (Burley 2020).
/// Reversals cancelled: idx = owen(index) = rev(lk(rev(index))), owen(rev(idx)) = rev(lk(idx)),
/// owen(y) = rev(lk(rev(y))).
#[inline]
fn sobol_2d(index_rev: u32, h: u64) -> Vec2 {
    sobol_2d_keyed(index_rev, sobol_keys(h))
}

/// The three scramble seeds (index, x, y) of a (pixel, dimension) hash.
#[inline]
fn sobol_keys(h: u64) -> [u32; 3] {
    let hh = mix64(h);
    [h as u32, hh as u32, (hh >> 32) as u32]
}

/// [`sobol_2d`] with the seeds of [`sobol_keys`].
#[inline]
fn sobol_2d_keyed(index_rev: u32, [hi, hx, hy]: [u32; 3]) -> Vec2 {
    let idx = laine_karras(index_rev, hi).reverse_bits();
    let y_rev = sobol_1_reversed(idx);
    Vec2::new(u32_to_unit(laine_karras(idx, hx).reverse_bits()), u32_to_unit(laine_karras(y_rev, hy).reverse_bits()))
}

#[inline]
fn pcg_hash_index(i: u32) -> u32 {
    super::hash::pcg_hash(i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_lane_scrambles_equal_the_scalar_ones_bit_for_bit() {
        let Some(lanes) = Lanes::detect() else {
            eprintln!("this CPU has no SSE4.1/SSSE3: the scalar code is the only code");
            return;
        };
        let mut h = 0x1234_5678_9abc_def0u64;
        for _ in 0..200_000 {
            h = mix64(h);
            let (keys, base, first) = (sobol_keys(h), (h >> 32) as u32, h as u32 & 0xffff);
            let n = (h >> 20) as usize % 4 + 1;
            let mut four = [Vec2::splat(-1.0); 4];
            lanes.split_points(base, first, keys, &SOBOL1, &mut four[..n]);
            for (j, p) in four.iter().enumerate() {
                let want = if j < n {
                    sobol_2d_keyed(base.wrapping_add(first + j as u32).reverse_bits(), keys)
                } else {
                    Vec2::splat(-1.0)
                };
                assert_eq!(p.to_array().map(f32::to_bits), want.to_array().map(f32::to_bits), "point {j} of {n}");
            }
            let g = mix64(h ^ 1);
            let (x, seeds) =
                ([h as u32, (h >> 32) as u32, g as u32, (g >> 32) as u32], [g as u32, h as u32, 7, u32::MAX]);
            let want: [f32; 4] = std::array::from_fn(|l| u32_to_unit(laine_karras(x[l], seeds[l]).reverse_bits()));
            assert_eq!(lanes.units(x, seeds).map(f32::to_bits), want.map(f32::to_bits));
        }
    }

    #[test]
    fn samplers_with_and_without_lanes_draw_the_same_numbers() {
        let mut with = PixelSampler::new(SamplerKind::Sobol, 11);
        let mut without = PixelSampler::new(SamplerKind::Sobol, 11);
        without.lanes = None;
        for pixel in [0, 1, 77, 1 << 20] {
            for index in [0, 1, 5, 63, 1000] {
                let draw = |s: &mut PixelSampler| {
                    s.start(pixel, index);
                    let (a, b) = s.get_4d();
                    let mut split = [Vec2::ZERO; 4];
                    s.get_2d_split(1, 4, &mut split[..3]);
                    s.skip_dimension();
                    let mut v = vec![a, b, s.get_2d()];
                    v.extend(split);
                    v.into_iter().flat_map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>()
                };
                assert_eq!(draw(&mut with), draw(&mut without), "pixel {pixel}, index {index}");
            }
        }
    }

    fn draw(kind: SamplerKind, pixel: u32, index: u32) -> Vec<f32> {
        let mut s = PixelSampler::new(kind, 7);
        s.start(pixel, index);
        let mut v = vec![s.get_1d()];
        let p = s.get_2d();
        v.extend([p.x, p.y, s.get_1d()]);
        v
    }

    #[test]
    fn samples_are_pure_functions_of_pixel_index_dimension() {
        for kind in SamplerKind::ALL {
            let a = draw(kind, 3, 5);
            let _ = draw(kind, 4, 6);
            assert_eq!(a, draw(kind, 3, 5), "{kind}");
            assert_ne!(a, draw(kind, 3, 6), "{kind}");
            assert!(a.iter().all(|x| (0.0..1.0).contains(x)), "{kind}: {a:?}");
        }
    }

    #[test]
    fn split_points_of_all_samples_form_one_net() {
        // 16 samples × 4 split points = the first 64 points of the pixel's sequence in that
        // dimension: a (0,6,2)-net, one point in every elementary interval of area 1/64. A
        // non-power-of-two split (k = 3) still yields the sequence's first 48 points, whose
        // first 32 form a (0,5,2)-net.
        for (k, spp) in [(4u32, 16u32), (3, 16)] {
            let mut s = PixelSampler::new(SamplerKind::Sobol, 9);
            let mut pts = Vec::new();
            for i in 0..spp {
                s.start(21, i);
                let _ = s.get_1d();
                let mut out = vec![Vec2::ZERO; k as usize];
                // Two calls, as the integrator makes for k > its buffer.
                s.get_2d_split(0, k, &mut out[..1]);
                s.get_2d_split(1, k, &mut out[1..]);
                s.skip_dimension();
                assert_eq!(s.dimension(), 2);
                // The dimension after the split is the one a plain draw would reach.
                let after = s.get_2d();
                s.start(21, i);
                let _ = s.get_1d();
                let _ = s.get_2d();
                assert_eq!(after, s.get_2d());
                // Point j is the plain draw of sample index·k + j in that dimension.
                let mut plain = PixelSampler::new(SamplerKind::Sobol, 9);
                for (j, p) in out.iter().enumerate() {
                    plain.start(21, i * k + j as u32);
                    let _ = plain.get_1d();
                    assert_eq!(*p, plain.get_2d(), "k = {k}, sample {i}, point {j}");
                }
                pts.extend(out);
            }
            let n = pts.len();
            let m = if n.is_power_of_two() { n } else { n.next_power_of_two() / 2 };
            let log = m.trailing_zeros();
            for a in 0..=log {
                let (wx, wy) = (1u32 << a, 1u32 << (log - a));
                let mut count = vec![0u32; m];
                for p in &pts[..m] {
                    let c = ((p.y * wy as f32) as u32 * wx + (p.x * wx as f32) as u32) as usize;
                    count[c] += 1;
                }
                assert!(count.iter().all(|&c| c == 1), "k = {k}, {wx}x{wy}: {count:?}");
            }
        }
    }

    #[test]
    fn sobol_dimensions_two_and_three_start_as_published() {
        // Unscrambled points 1..4 (Joe-Kuo direction numbers, index order, not Gray code).
        let dim2: Vec<u32> = (1..5).map(|i| table_reversed(&SOBOL2, i).reverse_bits()).collect();
        let dim3: Vec<u32> = (1..5).map(|i| table_reversed(&SOBOL3, i).reverse_bits()).collect();
        assert_eq!(dim2, [0x8000_0000, 0xc000_0000, 0x4000_0000, 0x6000_0000]);
        assert_eq!(dim3, [0x8000_0000, 0xc000_0000, 0x4000_0000, 0x2000_0000]);
    }

    #[test]
    fn four_dimensional_sobol_points_are_stratified_in_every_pair() {
        // 64 points: every coordinate is a (0,1)-sequence (one point per 1/64 interval) and
        // every pair, the lens pair (Sobol' dimensions 0, 1), the pixel pair (2, 3) and the
        // mixed ones, holds one point per cell of an 8x8 grid.
        let mut s = PixelSampler::new(SamplerKind::Sobol, 5);
        let pts: Vec<[f32; 4]> = (0..64)
            .map(|i| {
                s.start(17, i);
                let (a, b) = s.get_4d();
                assert_eq!(s.dimension(), 2);
                [a.x, a.y, b.x, b.y]
            })
            .collect();
        for c in 0..4 {
            let mut seen = [false; 64];
            for p in &pts {
                let k = (p[c] * 64.0) as usize;
                assert!(!seen[k], "coordinate {c} not stratified");
                seen[k] = true;
            }
        }
        for (i, j) in [(0, 1), (2, 3), (0, 2), (1, 3), (0, 3), (1, 2)] {
            let mut count = [0u32; 64];
            for p in &pts {
                count[(p[j] * 8.0) as usize * 8 + (p[i] * 8.0) as usize] += 1;
            }
            assert!(count.iter().all(|&c| c == 1), "pair ({i}, {j}): {count:?}");
        }
        // Other samplers: two 2D draws.
        let mut s = PixelSampler::new(SamplerKind::Independent, 5);
        s.start(1, 2);
        let (a, b) = s.get_4d();
        s.start(1, 2);
        assert_eq!((a, b), (s.get_2d(), s.get_2d()));
    }

    #[test]
    fn split_points_of_stream_samplers_are_the_next_draws() {
        for kind in [SamplerKind::Independent, SamplerKind::Stratified, SamplerKind::Mt] {
            let mut s = PixelSampler::new(kind, 4);
            s.start(2, 3);
            let mut out = [Vec2::ZERO; 3];
            s.get_2d_split(0, 3, &mut out);
            s.skip_dimension();
            assert_eq!(s.dimension(), 1);
            assert!(out.iter().all(|p| (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y)), "{kind}");
            assert!(out[0] != out[1] && out[1] != out[2], "{kind}: {out:?}");
        }
    }

    #[test]
    fn sobol_prefixes_are_stratified() {
        // The first 2^k points of one pixel's dimension pair form a (0,k,2)-net: for k = 4,
        // every elementary interval of area 1/16 holds exactly one point.
        let mut s = PixelSampler::new(SamplerKind::Sobol, 3);
        for shape in [(1u32, 16u32), (2, 8), (4, 4), (8, 2), (16, 1)] {
            let mut count = vec![0u32; 16];
            for i in 0..16 {
                s.start(11, i);
                let _ = s.get_2d();
                let p = s.get_2d();
                let cx = (p.x * shape.0 as f32) as u32;
                let cy = (p.y * shape.1 as f32) as u32;
                count[(cy * shape.0 + cx) as usize] += 1;
            }
            assert!(count.iter().all(|&c| c == 1), "{shape:?}: {count:?}");
        }
    }

    #[test]
    fn every_prefix_of_a_pixels_lens_points_is_a_net() {
        // The lens pair of `get_4d`: for every k ≤ 8 and pixel, the first 2^k lens points hold
        // one point in each elementary interval of area 2^-k, of every shape.
        let mut s = PixelSampler::new(SamplerKind::Sobol, 9);
        for pixel in [0, 3, 1 << 17] {
            let lens: Vec<Vec2> = (0..256)
                .map(|i| {
                    s.start(pixel, i);
                    s.get_4d().1
                })
                .collect();
            for k in 0..=8u32 {
                for a in 0..=k {
                    let (nx, ny) = (1u32 << a, 1u32 << (k - a));
                    let mut count = vec![0u32; 1 << k];
                    for p in &lens[..1 << k] {
                        count[((p.y * ny as f32) as u32 * nx + (p.x * nx as f32) as u32) as usize] += 1;
                    }
                    assert!(count.iter().all(|&c| c == 1), "pixel {pixel}, 2^{k} points, {nx}x{ny}");
                }
            }
        }
    }

    #[test]
    fn stratified_blocks_cover_every_stratum() {
        let mut s = PixelSampler::new(SamplerKind::Stratified, 1);
        let mut count = [0u32; 16];
        for i in 16..32 {
            s.start(2, i);
            let p = s.get_2d();
            count[((p.y * 4.0) as usize) * 4 + (p.x * 4.0) as usize] += 1;
        }
        assert_eq!(count, [1; 16]);
    }

    #[test]
    fn cancelled_reversals_equal_the_nested_scrambles() {
        for (i, h) in [(0u32, 1u64), (5, 0xdead_beef_1234), (1 << 20, 77), (u32::MAX, 3)] {
            let idx = owen_scramble(i, h as u32);
            let (x, y) = sobol_02(idx);
            let fast_idx = laine_karras(i.reverse_bits(), h as u32).reverse_bits();
            assert_eq!(idx, fast_idx);
            assert_eq!(owen_scramble(x, 9), laine_karras(fast_idx, 9).reverse_bits());
            assert_eq!(owen_scramble(y, 9), laine_karras(sobol_1_reversed(fast_idx), 9).reverse_bits());
        }
    }

    #[test]
    fn sobol_tables_match_the_bitwise_definition() {
        for i in (0..1000u32).chain([u32::MAX, 0x8000_0000, 0x1234_5678, 0xdead_beef]) {
            assert_eq!(sobol_02(i).1, sobol_1_reference(i), "index {i:#x}");
        }
    }

    #[test]
    fn permute_is_a_permutation() {
        for l in [1u32, 2, 5, 16, 100] {
            let mut seen = vec![false; l as usize];
            for i in 0..l {
                seen[permute(i, l, 0xdead_beef) as usize] = true;
            }
            assert!(seen.iter().all(|&b| b), "l = {l}");
        }
    }
}
