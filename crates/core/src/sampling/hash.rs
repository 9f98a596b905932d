//! Integer hashes used to derive every random number from (seed, pixel, sample, dimension).

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix with full avalanche.
#[inline]
#[must_use]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// PCG-RXS-M-XS 32-bit hash (Jarzynski and Olano 2020, "Hash functions for GPU rendering").
#[inline]
#[must_use]
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// Hash of a (seed, pixel, sample index) triple: the key every sampler starts a sample from.
#[inline]
#[must_use]
pub(crate) fn sample_key(seed: u64, pixel: u32, index: u32) -> u64 {
    mix64(mix64(seed ^ 0x9e37_79b9_7f4a_7c15) ^ ((u64::from(pixel) << 32) | u64::from(index)))
}

/// Converts 32 random bits to a float in [0, 1) (never 1.0: 24 bits of mantissa).
#[inline]
#[must_use]
pub(crate) fn u32_to_unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}
