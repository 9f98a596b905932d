//! The Owen-scrambled Sobol' arithmetic four lanes at a time, on x86-64 CPUs with SSE4.1 and
//! SSSE3 (detected at run time: the build runs on any x86-64, and elsewhere the sampler keeps its
//! scalar code). Each lane does exactly the integer operations of the scalar code, and the final
//! conversion to [0, 1) is exact, so the numbers are bit-identical to the scalar ones (tested).
//!
//! The scrambles (four dependent multiplies per hash) and the bit reversals (about a dozen
//! instructions each on x86, which has no bit-reverse instruction) led the profile of camera and
//! light samples; four lanes do them at the cost of one.

use glam::Vec2;

/// Proof that this CPU runs the four-lane code: only [`Lanes::detect`] makes one, so its
/// methods are safe to call.
#[derive(Clone, Copy, Debug)]
pub(super) struct Lanes(());

impl Lanes {
    /// `Some` on x86-64 CPUs with SSE4.1 and SSSE3.
    #[must_use]
    pub(super) fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("sse4.1") && std::is_x86_feature_detected!("ssse3") {
            return Some(Self(()));
        }
        None
    }

    /// Points `base + first .. base + first + out.len()` (at most four) of the scrambled (0,2)
    /// sequence with seeds `[index, x, y]`: lane by lane `sobol_2d_keyed(i.reverse_bits(),
    /// keys)`. `table` is dimension 1's byte table.
    #[inline]
    pub(super) fn split_points(self, base: u32, first: u32, keys: [u32; 3], table: &[[u32; 256]; 4], out: &mut [Vec2]) {
        assert!(out.len() <= 4, "four lanes");
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only where the CPU has the features.
        unsafe {
            x86::split_points(base, first, keys, table, out);
        }
    }

    /// Four scrambled coordinates at once: lane `l` is
    /// `u32_to_unit(laine_karras(x[l], seeds[l]).reverse_bits())`.
    #[inline]
    #[must_use]
    pub(super) fn units(self, x: [u32; 4], seeds: [u32; 4]) -> [f32; 4] {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only where the CPU has the features.
        unsafe {
            x86::units(x, seeds)
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no lanes off x86-64: {x:?} {seeds:?}")
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::super::sampler::table_reversed;
    use glam::Vec2;
    use std::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_and_si128, _mm_cvtepi32_ps, _mm_loadu_si128, _mm_mul_ps, _mm_mullo_epi32,
        _mm_or_si128, _mm_set1_epi8, _mm_set1_epi32, _mm_set1_ps, _mm_setr_epi8, _mm_setr_epi32, _mm_shuffle_epi8,
        _mm_slli_epi16, _mm_srli_epi16, _mm_srli_epi32, _mm_storeu_ps, _mm_storeu_si128, _mm_unpacklo_epi64,
        _mm_xor_si128,
    };

    /// `laine_karras` of the scalar sampler, per lane.
    #[inline]
    #[target_feature(enable = "sse4.1,ssse3")]
    fn laine_karras(x: __m128i, seed: __m128i) -> __m128i {
        let mut x = _mm_add_epi32(x, seed);
        for c in [0x6c50_b47c_u32, 0xb82f_1e52, 0xc7af_e638, 0x8d22_f6e6] {
            x = _mm_xor_si128(x, _mm_mullo_epi32(x, _mm_set1_epi32(c as i32)));
        }
        x
    }

    /// `u32::reverse_bits` per lane: the bits of each byte by a nibble table, then the bytes.
    #[inline]
    #[target_feature(enable = "sse4.1,ssse3")]
    fn reverse_bits(x: __m128i) -> __m128i {
        let nibbles = _mm_setr_epi8(0x0, 0x8, 0x4, 0xc, 0x2, 0xa, 0x6, 0xe, 0x1, 0x9, 0x5, 0xd, 0x3, 0xb, 0x7, 0xf);
        let low = _mm_set1_epi8(0x0f);
        let lo = _mm_shuffle_epi8(nibbles, _mm_and_si128(x, low));
        let hi = _mm_shuffle_epi8(nibbles, _mm_and_si128(_mm_srli_epi16(x, 4), low));
        // `lo` holds nibbles (< 16), so the 16-bit shift never carries into the next byte.
        let bytes = _mm_or_si128(_mm_slli_epi16(lo, 4), hi);
        _mm_shuffle_epi8(bytes, _mm_setr_epi8(3, 2, 1, 0, 7, 6, 5, 4, 11, 10, 9, 8, 15, 14, 13, 12))
    }

    /// `u32_to_unit` per lane: the top 24 bits as an exact float times 2⁻²⁴.
    #[inline]
    #[target_feature(enable = "sse4.1,ssse3")]
    fn to_unit(x: __m128i) -> [f32; 4] {
        let f = _mm_mul_ps(_mm_cvtepi32_ps(_mm_srli_epi32(x, 8)), _mm_set1_ps(1.0 / 16_777_216.0));
        let mut out = [0f32; 4];
        // SAFETY: `out` has room for four floats.
        unsafe { _mm_storeu_ps(out.as_mut_ptr(), f) };
        out
    }

    fn load(v: [u32; 4]) -> __m128i {
        // SAFETY: `v` is 16 readable bytes; the load is unaligned.
        unsafe { _mm_loadu_si128(v.as_ptr().cast()) }
    }

    fn store(x: __m128i) -> [u32; 4] {
        let mut out = [0u32; 4];
        // SAFETY: `out` is 16 writable bytes; the store is unaligned.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), x) };
        out
    }

    #[target_feature(enable = "sse4.1,ssse3")]
    pub(super) fn split_points(
        base: u32,
        first: u32,
        [hi, hx, hy]: [u32; 3],
        table: &[[u32; 256]; 4],
        out: &mut [Vec2],
    ) {
        let start = base.wrapping_add(first) as i32;
        let index = _mm_add_epi32(_mm_set1_epi32(start), _mm_setr_epi32(0, 1, 2, 3));
        let idx = reverse_bits(laine_karras(reverse_bits(index), _mm_set1_epi32(hi as i32)));
        let lanes = store(idx);
        if out.len() <= 2 {
            // Two points (two light samples, the common split) fill one vector with both
            // coordinates, [x0, x1, y0, y1]: half the table look-ups and scrambles.
            let y_rev =
                _mm_setr_epi32(table_reversed(table, lanes[0]) as i32, table_reversed(table, lanes[1]) as i32, 0, 0);
            let seeds = _mm_setr_epi32(hx as i32, hx as i32, hy as i32, hy as i32);
            let xy = to_unit(reverse_bits(laine_karras(_mm_unpacklo_epi64(idx, y_rev), seeds)));
            for (l, o) in out.iter_mut().enumerate() {
                *o = Vec2::new(xy[l], xy[2 + l]);
            }
            return;
        }
        let y_rev = load(lanes.map(|i| table_reversed(table, i)));
        let x = to_unit(reverse_bits(laine_karras(idx, _mm_set1_epi32(hx as i32))));
        let y = to_unit(reverse_bits(laine_karras(y_rev, _mm_set1_epi32(hy as i32))));
        for (l, o) in out.iter_mut().enumerate() {
            *o = Vec2::new(x[l], y[l]);
        }
    }

    #[target_feature(enable = "sse4.1,ssse3")]
    pub(super) fn units(x: [u32; 4], seeds: [u32; 4]) -> [f32; 4] {
        to_unit(reverse_bits(laine_karras(load(x), load(seeds))))
    }
}
