//! Image textures: decoded once to linear RGB (sRGB colours through the exact sRGB curve),
//! looked up with bilinear filtering and a wrap mode per axis. Texture coordinates follow
//! glTF: (0, 0) is the top-left corner of the image, u to the right, v down.

use glam::{Vec2, Vec3A};
use std::path::Path;

/// What a coordinate outside [0, 1] reads (glTF sampler wrap modes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Wrap {
    /// Tiles the image.
    #[default]
    Repeat,
    /// Repeats the edge texel.
    Clamp,
    /// Tiles the image, every other copy mirrored.
    Mirror,
}

impl Wrap {
    /// The texel index of integer coordinate `i` in an axis of `n` texels.
    #[inline]
    fn index(self, i: i64, n: u32) -> usize {
        let n = i64::from(n);
        (match self {
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::Clamp => i.clamp(0, n - 1),
            Wrap::Mirror => {
                let k = i.rem_euclid(2 * n);
                if k < n { k } else { 2 * n - 1 - k }
            }
        }) as usize
    }
}

/// What an image's texels mean, and so how they are decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Decode {
    /// Colours, stored sRGB-encoded: decoded through the sRGB curve.
    Srgb,
    /// Data (metallic-roughness, transmission): taken as stored.
    Linear,
    /// The alpha channel (coverage), in all three channels; 1 where the image has none.
    Alpha,
}

/// A decoded RGB texture in linear values.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    texels: Vec<[f32; 3]>,
    wrap: [Wrap; 2],
}

/// Most texels an image may have (2²⁵, e.g. 8192 × 4096): decoded to linear `f32` RGB it takes
/// 12 bytes a texel (384 MiB at the limit), and a small compressed file can declare far more
/// (a 16384² PNG of one colour is a few megabytes and would decode to 3 GiB).
pub const MAX_TEXELS: u64 = 1 << 25;

/// Decodes an image file's bytes, refusing one of more than [`MAX_TEXELS`] texels before its
/// pixels are allocated.
pub fn decode_image(bytes: &[u8]) -> Result<image::DynamicImage, String> {
    let reader =
        image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| e.to_string())?;
    let (w, h) = reader.into_dimensions().map_err(|e| e.to_string())?;
    if u64::from(w) * u64::from(h) > MAX_TEXELS {
        return Err(format!("{w} × {h} texels is more than the {MAX_TEXELS} an image may have"));
    }
    image::load_from_memory(bytes).map_err(|e| e.to_string())
}

/// The sRGB transfer function inverted (IEC 61966-2-1).
#[must_use]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.040_45 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

impl Texture {
    /// A texture from rows of linear RGB texels, top row first.
    ///
    /// # Panics
    /// If `texels` does not hold `width · height` texels or an axis is empty.
    #[must_use]
    pub fn from_texels(width: u32, height: u32, texels: Vec<[f32; 3]>, wrap: [Wrap; 2]) -> Self {
        assert!(width > 0 && height > 0 && texels.len() == width as usize * height as usize);
        Self { width, height, texels, wrap }
    }

    /// Decodes an image (PNG or JPEG, 8 or 16 bits) as `decode` says.
    #[must_use]
    pub fn from_image(img: &image::DynamicImage, decode: Decode, wrap: [Wrap; 2]) -> Self {
        let (w, h) = (img.width().max(1), img.height().max(1));
        let texels = if decode == Decode::Alpha {
            img.to_rgba32f().pixels().map(|p| [p.0[3]; 3]).collect()
        } else {
            let srgb = decode == Decode::Srgb;
            let f = |c: f32| if srgb { srgb_to_linear(c) } else { c };
            img.to_rgb32f().pixels().map(|p| [f(p.0[0]), f(p.0[1]), f(p.0[2])]).collect()
        };
        Self::from_texels(w, h, texels, wrap)
    }

    /// Loads an image file; the error says which file and why.
    pub fn load(path: &Path, decode: Decode, wrap: [Wrap; 2]) -> Result<Self, String> {
        let bytes = crate::fsio::read_bounded(path, crate::fsio::MAX_MESH_BYTES, "an image")
            .map_err(|e| format!("cannot load texture `{}`: {e}", path.display()))?;
        let img = decode_image(&bytes).map_err(|e| format!("cannot load texture `{}`: {e}", path.display()))?;
        if img.width() == 0 || img.height() == 0 {
            return Err(format!("texture `{}` is empty", path.display()));
        }
        Ok(Self::from_image(&img, decode, wrap))
    }

    /// Size in texels.
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The bilinearly filtered value at `uv` (texel centres at half-integer coordinates).
    #[must_use]
    pub fn sample(&self, uv: Vec2) -> Vec3A {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return Vec3A::ZERO;
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (ix0, ix1) = (self.wrap[0].index(x0, self.width), self.wrap[0].index(x0 + 1, self.width));
        let (iy0, iy1) = (self.wrap[1].index(y0, self.height), self.wrap[1].index(y0 + 1, self.height));
        let at = |ix: usize, iy: usize| Vec3A::from_array(self.texels[iy * self.width as usize + ix]);
        let top = at(ix0, iy0) * (1.0 - fx) + at(ix1, iy0) * fx;
        let bottom = at(ix0, iy1) * (1.0 - fx) + at(ix1, iy1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// The mean texel value.
    #[must_use]
    pub fn mean(&self) -> Vec3A {
        let sum: Vec3A = self.texels.iter().map(|t| Vec3A::from_array(*t)).sum();
        sum / self.texels.len() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_by_two(wrap: Wrap) -> Texture {
        Texture::from_texels(2, 2, vec![[0.0; 3], [1.0; 3], [2.0; 3], [3.0; 3]], [wrap; 2])
    }

    #[test]
    fn bilinear_hits_texel_centres_and_interpolates_between() {
        let t = two_by_two(Wrap::Clamp);
        assert_eq!(t.sample(Vec2::new(0.25, 0.25)).x, 0.0);
        assert_eq!(t.sample(Vec2::new(0.75, 0.75)).x, 3.0);
        assert!((t.sample(Vec2::new(0.5, 0.5)).x - 1.5).abs() < 1e-6);
        // Clamped: beyond the edge reads the edge texel.
        assert_eq!(t.sample(Vec2::new(-3.0, 0.25)).x, 0.0);
    }

    #[test]
    fn wrap_modes_tile_clamp_and_mirror() {
        assert_eq!(Wrap::Repeat.index(-1, 4), 3);
        assert_eq!(Wrap::Repeat.index(5, 4), 1);
        assert_eq!(Wrap::Clamp.index(-1, 4), 0);
        assert_eq!(Wrap::Mirror.index(4, 4), 3);
        assert_eq!(Wrap::Mirror.index(-1, 4), 0);
        let t = two_by_two(Wrap::Repeat);
        assert!((t.sample(Vec2::new(1.25, 0.25)).x - t.sample(Vec2::new(0.25, 0.25)).x).abs() < 1e-6);
    }

    #[test]
    fn srgb_decoding_matches_the_standard_curve() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
    }
}
