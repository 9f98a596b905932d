//! Image files: tonemapped PNG (with text metadata), linear EXR, atomic writes.

use std::io::Cursor;
use std::path::{Path, PathBuf};

/// An image file that could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Encoding or decoding error.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, synced, then
/// renamed over the target, so a crash never leaves a half-written or lost file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    use std::io::Write;
    let io = |source| ImageError::Io { path: path.to_path_buf(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| io(std::io::Error::other("no file name")))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Encodes RGBA8 pixels as PNG with `tEXt` chunks.
pub fn encode_png(width: u32, height: u32, rgba: &[u8], text: &[(String, String)]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        for (k, v) in text {
            enc.add_text_chunk(k.clone(), v.clone()).map_err(|e| e.to_string())?;
        }
        let mut w = enc.write_header().map_err(|e| e.to_string())?;
        w.write_image_data(rgba).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Writes a PNG atomically.
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[u8],
    text: &[(String, String)],
) -> Result<(), ImageError> {
    let bytes = encode_png(width, height, rgba, text)
        .map_err(|message| ImageError::Format { path: path.to_path_buf(), message })?;
    write_atomic(path, &bytes)
}

/// Reads the text chunks of a PNG file.
pub fn read_png_text(path: &Path) -> Result<Vec<(String, String)>, ImageError> {
    let f = std::fs::File::open(path).map_err(|source| ImageError::Io { path: path.to_path_buf(), source })?;
    let dec = png::Decoder::new(std::io::BufReader::new(f));
    let r = dec.read_info().map_err(|e| ImageError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    let info = r.info();
    let mut out: Vec<(String, String)> =
        info.uncompressed_latin1_text.iter().map(|t| (t.keyword.clone(), t.text.clone())).collect();
    for t in &info.utf8_text {
        if let Ok(s) = t.get_text() {
            out.push((t.keyword.clone(), s));
        }
    }
    Ok(out)
}

/// Encodes linear RGB (3 floats per pixel, row 0 on top) as a 32-bit float EXR with string
/// attributes.
pub fn encode_exr(width: u32, height: u32, rgb: &[f32], attrs: &[(String, String)]) -> Result<Vec<u8>, String> {
    use exr::prelude::*;
    let w = width as usize;
    let mut la = LayerAttributes::default();
    la.software_name = Some(Text::from("Penumbra"));
    for (k, v) in attrs {
        la.other.insert(Text::from(k.as_str()), AttributeValue::Text(Text::from(v.as_str())));
    }
    let layer = Layer::new(
        (w, height as usize),
        la,
        Encoding::FAST_LOSSLESS,
        SpecificChannels::rgb(|p: Vec2<usize>| {
            let i = (p.y() * w + p.x()) * 3;
            (rgb[i], rgb[i + 1], rgb[i + 2])
        }),
    );
    let mut buf = Cursor::new(Vec::new());
    Image::from_layer(layer).write().to_buffered(&mut buf).map_err(|e| e.to_string())?;
    Ok(buf.into_inner())
}

/// Writes a linear EXR atomically.
pub fn write_exr(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[f32],
    attrs: &[(String, String)],
) -> Result<(), ImageError> {
    let bytes = encode_exr(width, height, rgb, attrs)
        .map_err(|message| ImageError::Format { path: path.to_path_buf(), message })?;
    write_atomic(path, &bytes)
}

/// A linear RGB image read from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// 3 floats per pixel, row 0 on top.
    pub rgb: Vec<f32>,
}

/// Reads the first RGB(A) layer of an EXR file.
pub fn read_exr(path: &Path) -> Result<RgbImage, ImageError> {
    use exr::prelude::*;
    let img = read_first_rgba_layer_from_file(
        path,
        |res: Vec2<usize>, _| (res.x(), vec![0f32; res.x() * res.y() * 3]),
        |(w, px): &mut (usize, Vec<f32>), p: Vec2<usize>, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = (p.y() * *w + p.x()) * 3;
            px[i] = r;
            px[i + 1] = g;
            px[i + 2] = b;
        },
    )
    .map_err(|e| ImageError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    let layer = &img.layer_data;
    let size = layer.size;
    Ok(RgbImage { width: size.x() as u32, height: size.y() as u32, rgb: layer.channel_data.pixels.1.clone() })
}

/// Reads the string attributes of an EXR file's first layer.
pub fn read_exr_attributes(path: &Path) -> Result<Vec<(String, String)>, ImageError> {
    use exr::meta::attribute::AttributeValue;
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| ImageError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    let mut out = Vec::new();
    if let Some(h) = meta.headers.first() {
        for (k, v) in &h.own_attributes.other {
            if let AttributeValue::Text(t) = v {
                out.push((k.to_string(), t.to_string()));
            }
        }
    }
    Ok(out)
}
