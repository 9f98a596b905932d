//! The slab test of one ray against the eight child boxes of a BVH node at once: in one AVX
//! register per quantity on CPUs that have AVX (detected at run time, since the build targets
//! any x86-64), otherwise in two four-lane SSE halves (glam's `Vec4`; its portable fallback
//! off x86). Both do the same IEEE operations in the same order lane by lane, so their
//! distances and masks are bit-identical (tested), and so are the walks built on them.
//!
//! A walk is written once, generic over [`Slab`], and [`Isa::run`] instantiates it either in
//! a function compiled with AVX enabled or in a plain one: the node test is inlined into the
//! walk (no call per node), and so is the caller's leaf closure where the compiler inlines it
//! (the large leaf tests of `accel` stay calls, compiled without AVX).

use glam::{Vec3A, Vec4};

/// The slab test's far distances are widened by 2·γ₃ (Pharr et al., *Physically Based
/// Rendering*, 4th ed., §6.8.2) so that rounding never drops a primitive whose hit lies on
/// its box's face.
const FAR_SCALE: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Eight lanes of a quantity (lane k: child k), aligned for one AVX load.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(super) struct Lanes(pub(super) [f32; 8]);

/// Eight boxes in structure-of-arrays form: per axis, the minima and the maxima.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Boxes {
    pub(super) min: [Lanes; 3],
    pub(super) max: [Lanes; 3],
}

/// A ray prepared for slab tests in one instruction set.
pub(super) trait Slab {
    /// The entry distance of the ray into each box within (tmin, tmax) (lane k: box k), and
    /// which boxes it enters (bit k).
    fn enter(&self, b: &Boxes, tmin: f32, tmax: f32) -> ([f32; 8], u32);
}

/// A walk over a tree, run by [`Isa::run`] with the ray prepared in the chosen instruction set.
pub(super) trait Walk {
    /// What the walk returns.
    type Out;
    /// Walks with `ray`; implementations are `#[inline(always)]`, so that they are compiled
    /// into [`Isa::run`]'s copy for the instruction set.
    fn run<S: Slab>(self, ray: &S) -> Self::Out;
}

/// The instruction set a tree's walks use: AVX where this CPU has it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Isa {
    /// Set only where the CPU has AVX.
    avx: bool,
}

impl Isa {
    /// AVX if this CPU has it, else the SSE halves.
    #[must_use]
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        return Self { avx: std::is_x86_feature_detected!("avx") };
        #[cfg(not(target_arch = "x86_64"))]
        Self { avx: false }
    }

    /// The SSE halves whatever the CPU.
    #[cfg(test)]
    pub(super) const HALVES: Self = Self { avx: false };

    /// Whether the walks use AVX.
    #[cfg(test)]
    pub(super) fn is_avx(self) -> bool {
        self.avx
    }

    /// Runs `walk` for the ray `o + t·d`.
    #[inline(always)]
    pub(super) fn run<W: Walk>(self, o: Vec3A, d: Vec3A, walk: W) -> W::Out {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is set only where the CPU has AVX.
            return unsafe { run_avx(o, d, walk) };
        }
        walk.run(&Halves::new(o, d))
    }
}

/// [`Isa::run`]'s copy compiled with AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn run_avx<W: Walk>(o: Vec3A, d: Vec3A, walk: W) -> W::Out {
    walk.run(&Avx::new(o, d))
}

/// The inverse direction, zero components replaced by a tiny value of the same sign so that
/// no lane computes 0·∞.
#[inline(always)]
pub(crate) fn inverse(d: Vec3A) -> [f32; 3] {
    // Lane by lane the scalar 1/x of each (corrected) component: one vector division.
    let safe = Vec3A::select(d.cmpeq(Vec3A::ZERO), Vec3A::splat(1e-30).copysign(d), d);
    safe.recip().to_array()
}

/// A ray for the slab test in two four-lane halves: origin and inverse direction per axis.
pub(super) struct Halves {
    o: [Vec4; 3],
    inv: [Vec4; 3],
}

impl Halves {
    #[inline(always)]
    pub(super) fn new(o: Vec3A, d: Vec3A) -> Self {
        Self { o: [o.x, o.y, o.z].map(Vec4::splat), inv: inverse(d).map(Vec4::splat) }
    }
}

impl Slab for Halves {
    #[inline(always)]
    fn enter(&self, b: &Boxes, tmin: f32, tmax: f32) -> ([f32; 8], u32) {
        let mut near = [0.0; 8];
        let mut mask = 0;
        for h in [0, 4] {
            let half = |l: &Lanes| Vec4::from_slice(&l.0[h..h + 4]);
            let t0 = [0, 1, 2].map(|a| (half(&b.min[a]) - self.o[a]) * self.inv[a]);
            let t1 = [0, 1, 2].map(|a| (half(&b.max[a]) - self.o[a]) * self.inv[a]);
            let n = t0[0].min(t1[0]).max(t0[1].min(t1[1])).max(t0[2].min(t1[2]).max(Vec4::splat(tmin)));
            let f = t0[0].max(t1[0]).min(t0[1].max(t1[1])).min(t0[2].max(t1[2])) * FAR_SCALE;
            let f = f.min(Vec4::splat(tmax));
            n.write_to_slice(&mut near[h..h + 4]);
            mask |= n.cmple(f).bitmask() << h;
        }
        (near, mask)
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use avx::Avx;

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Boxes, FAR_SCALE, Slab, inverse};
    use glam::Vec3A;
    use std::arch::x86_64::{
        __m256, _CMP_LE_OS, _mm256_cmp_ps, _mm256_load_ps, _mm256_max_ps, _mm256_min_ps, _mm256_movemask_ps,
        _mm256_mul_ps, _mm256_set1_ps, _mm256_storeu_ps, _mm256_sub_ps,
    };

    /// A ray for the slab test in AVX registers: origin and inverse direction per axis. Only
    /// [`Avx::new`], which needs AVX, makes one, so having one proves the CPU has AVX.
    pub(in super::super) struct Avx {
        o: [__m256; 3],
        inv: [__m256; 3],
    }

    impl Avx {
        #[inline]
        #[target_feature(enable = "avx")]
        pub(in super::super) fn new(o: Vec3A, d: Vec3A) -> Self {
            Self { o: [o.x, o.y, o.z].map(|x| _mm256_set1_ps(x)), inv: inverse(d).map(|x| _mm256_set1_ps(x)) }
        }
    }

    impl Slab for Avx {
        // The operations of `Halves::enter` in the same order with the same operands:
        // `a.min(b)` there is `_mm_min_ps(a, b)`, here `_mm256_min_ps(a, b)`. Min and max pick
        // an operand by position for NaNs and zeros of either sign, so the order matters.
        #[inline(always)]
        fn enter(&self, b: &Boxes, tmin: f32, tmax: f32) -> ([f32; 8], u32) {
            // SAFETY: `self` exists only where the CPU has AVX; `Lanes` are 32-byte aligned.
            unsafe {
                let t = |bound: &[super::Lanes; 3], a: usize| {
                    _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(bound[a].0.as_ptr()), self.o[a]), self.inv[a])
                };
                let (t0, t1) = ([t(&b.min, 0), t(&b.min, 1), t(&b.min, 2)], [t(&b.max, 0), t(&b.max, 1), t(&b.max, 2)]);
                let near = _mm256_max_ps(
                    _mm256_max_ps(_mm256_min_ps(t0[0], t1[0]), _mm256_min_ps(t0[1], t1[1])),
                    _mm256_max_ps(_mm256_min_ps(t0[2], t1[2]), _mm256_set1_ps(tmin)),
                );
                let far = _mm256_mul_ps(
                    _mm256_min_ps(
                        _mm256_min_ps(_mm256_max_ps(t0[0], t1[0]), _mm256_max_ps(t0[1], t1[1])),
                        _mm256_max_ps(t0[2], t1[2]),
                    ),
                    _mm256_set1_ps(FAR_SCALE),
                );
                let far = _mm256_min_ps(far, _mm256_set1_ps(tmax));
                let mut out = [0.0; 8];
                _mm256_storeu_ps(out.as_mut_ptr(), near);
                (out, _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OS>(near, far)) as u32)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hash(i: u32) -> f32 {
        (crate::sampling::pcg_hash(i) >> 8) as f32 / 16_777_216.0
    }

    /// Random boxes (some flat, some empty lanes of zeros), rays mostly aimed near one of them
    /// (some along an axis, some starting in a box's face plane), intervals (some infinite).
    fn cases() -> impl Iterator<Item = (Boxes, Vec3A, Vec3A, f32, f32)> {
        (0..20_000u32).map(|r| {
            let h = |k: u32| hash(64 * r + k);
            let mut b = Boxes::default();
            for k in 0..8 {
                for a in 0..3 {
                    let (c, e) = (h(6 * k as u32 + a as u32) * 20.0 - 10.0, h(6 * k as u32 + a as u32 + 3) * 3.0);
                    let e = if (r + k as u32).is_multiple_of(7) { 0.0 } else { e };
                    b.min[a].0[k] = c - e;
                    b.max[a].0[k] = c + e;
                }
            }
            if r % 5 == 0 {
                let k = (r / 5 % 8) as usize;
                (0..3).for_each(|a| (b.min[a].0[k], b.max[a].0[k]) = (0.0, 0.0));
            }
            let mut o = Vec3A::new(h(48), h(49), h(50)) * 30.0 - 15.0;
            if r % 4 == 1 {
                o.x = b.min[0].0[(r % 8) as usize];
            }
            // Towards a box's centre, off by up to about its size.
            let k = (r / 3 % 8) as usize;
            let centre = Vec3A::from([0, 1, 2].map(|a| b.min[a].0[k] + b.max[a].0[k])) * 0.5;
            let mut d = (centre + Vec3A::new(h(51) - 0.5, h(52) - 0.5, h(53) - 0.5) * 2.0 - o).normalize();
            match r % 6 {
                0 => d = Vec3A::new(0.0, -0.0, if r % 12 == 0 { 1.0 } else { -1.0 }),
                1 => d = Vec3A::new(d.x, 0.0, d.z).normalize(),
                _ => {}
            }
            let tmax = if r % 3 == 0 { f32::INFINITY } else { h(54) * 30.0 };
            (b, o, d, if r % 2 == 0 { 0.0 } else { 1e-4 }, tmax)
        })
    }

    #[test]
    fn avx_and_sse_halves_give_bit_identical_distances_and_masks() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::is_x86_feature_detected!("avx") {
                eprintln!("skipped: this CPU has no AVX");
                return;
            }
            #[target_feature(enable = "avx")]
            fn enter_avx(b: &Boxes, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> ([f32; 8], u32) {
                Avx::new(o, d).enter(b, tmin, tmax)
            }
            let mut entered = 0;
            for (i, (b, o, d, tmin, tmax)) in cases().enumerate() {
                let (near, mask) = Halves::new(o, d).enter(&b, tmin, tmax);
                // SAFETY: the CPU has AVX (checked above).
                let (near_avx, mask_avx) = unsafe { enter_avx(&b, o, d, tmin, tmax) };
                assert_eq!(mask, mask_avx, "case {i}: masks");
                assert_eq!(near.map(f32::to_bits), near_avx.map(f32::to_bits), "case {i}: distances");
                entered += mask.count_ones();
            }
            assert!(entered > 5_000, "the cases enter few boxes ({entered})");
        }
        #[cfg(not(target_arch = "x86_64"))]
        eprintln!("skipped: AVX is x86-64's");
    }
}
