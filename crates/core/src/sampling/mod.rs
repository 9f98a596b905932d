//! Random numbers and the warps that turn them into the distributions Penumbra samples.
//!
//! Every warp takes its uniform numbers `u` as arguments (pbrt-v4, Mitsuba 3 style), so the
//! chi-square tests in `tests/` can drive them directly and any [`Sampler`] can feed them.

mod hash;
#[allow(unsafe_code)]
mod lanes;
mod sampler;
pub mod warp;

pub use hash::{mix64, pcg_hash};
pub use sampler::{PixelSampler, SamplerKind};

/// Numbers in [0, 1) from seed `h`, the same on every run (for unit tests of the geometry
/// elsewhere in the crate).
#[cfg(test)]
pub(crate) fn test_uniforms(mut h: u64) -> impl FnMut() -> f64 {
    move || {
        h = mix64(h);
        (h >> 11) as f64 / (1u64 << 53) as f64
    }
}
