//! Turning linear radiance into display pixels: a pure function of the linear image.

use serde::{Deserialize, Serialize};

/// How linear radiance maps to display values (after exposure).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToneMap {
    /// Clamp to [0, 1] (what a plain ray tracer shows).
    #[default]
    Clamp,
    /// Reinhard's x / (1 + x), per channel: keeps bright lights from clipping.
    Reinhard,
}

/// sRGB opto-electronic transfer function (IEC 61966-2-1).
#[inline]
#[must_use]
pub fn srgb_encode(x: f32) -> f32 {
    if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

/// Display settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Display {
    /// Exposure in stops (multiplies radiance by 2^exposure).
    pub exposure: f32,
    /// Tone curve.
    pub tonemap: ToneMap,
}

impl Default for Display {
    fn default() -> Self {
        Self { exposure: 0.0, tonemap: ToneMap::Clamp }
    }
}

impl Display {
    /// Maps one linear value to an 8-bit sRGB value.
    #[inline]
    #[must_use]
    pub fn map(&self, x: f32, scale: f32) -> u8 {
        let x = if x.is_finite() { (x * scale).max(0.0) } else { 0.0 };
        let y = match self.tonemap {
            ToneMap::Clamp => x.min(1.0),
            ToneMap::Reinhard => x / (1.0 + x),
        };
        (srgb_encode(y) * 255.0 + 0.5) as u8
    }

    /// Linear RGB (3 floats per pixel) to RGBA8.
    #[must_use]
    pub fn apply(&self, rgb: &[f32]) -> Vec<u8> {
        let scale = self.exposure.exp2();
        let mut out = Vec::with_capacity(rgb.len() / 3 * 4);
        for p in rgb.chunks_exact(3) {
            out.extend_from_slice(&[self.map(p[0], scale), self.map(p[1], scale), self.map(p[2], scale), 255]);
        }
        out
    }
}
