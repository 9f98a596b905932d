//! Image files: tonemapped PNG (with text metadata), linear EXR, atomic writes, and the checks
//! that keep hostile files and strings from panicking or exhausting memory: EXR headers are
//! checked against the file's size before pixels are allocated, and header text is written in
//! a form each format can hold (EXR text as UTF-8 bytes, PNG text as `tEXt` when it is Latin-1
//! and `iTXt` otherwise, control characters escaped).

use std::io::Cursor;
use std::path::{Path, PathBuf};

/// An image file that could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// File system error. The OS error is part of the message and not a `source()`, so an
    /// error chain (`{:#}`) prints it once.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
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

/// The temporary file [`write_atomic`] writes `path` through: hidden, in the same folder (so
/// the rename is atomic), named by the writing process.
#[must_use]
pub fn temp_path(path: &Path, pid: u32) -> Option<PathBuf> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Some(dir.join(format!(".{}.{pid}.tmp", path.file_name()?.to_string_lossy())))
}

/// Removes temporary files of `path` left by writers that were killed inside the write window
/// (`.NAME.PID.tmp` of a process that no longer runs). Linux only: elsewhere there is no
/// `/proc` to tell a stale file from a running writer's, and nothing is removed.
pub fn remove_stale_temps(path: &Path) {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else { return };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = format!(".{}.", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = file.strip_prefix(&prefix).and_then(|r| r.strip_suffix(".tmp")) else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        let regular = e.file_type().is_ok_and(|t| t.is_file());
        if regular && pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder (created new, so
/// nothing planted at its name is followed), synced, renamed over the target, and the folder
/// synced, so a crash never leaves a half-written or lost file. Stale temporary files of the
/// same target are removed first.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    use std::io::Write;
    let io = |error| ImageError::Io { path: path.to_path_buf(), error };
    let tmp = temp_path(path, std::process::id()).ok_or_else(|| io(std::io::Error::other("no file name")))?;
    remove_stale_temps(path);
    // A file of this process's own id is from an earlier process that had the same id.
    let _ = std::fs::remove_file(&tmp);
    let result = (|| {
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        // Makes the rename itself durable; some file systems cannot sync a folder, which is not
        // an error of the write.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// `text` with control characters (which PNG text may not hold: a NUL ends it) written as
/// `\u{..}` escapes.
#[must_use]
pub fn escape_control(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() && c != '\n' {
            out.push_str(&format!("\\u{{{:x}}}", u32::from(c)));
        } else {
            out.push(c);
        }
    }
    out
}

/// Encodes RGBA8 pixels as PNG with text chunks: `tEXt` for Latin-1 values (as before, so the
/// bytes of existing images do not change), `iTXt` (UTF-8) for any other.
pub fn encode_png(width: u32, height: u32, rgba: &[u8], text: &[(String, String)]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        for (k, v) in text {
            let v = escape_control(v);
            if v.chars().all(|c| u32::from(c) < 0x100) {
                enc.add_text_chunk(k.clone(), v).map_err(|e| e.to_string())?;
            } else {
                enc.add_itxt_chunk(k.clone(), v).map_err(|e| e.to_string())?;
            }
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
    let f = std::fs::File::open(path).map_err(|source| ImageError::Io { path: path.to_path_buf(), error: source })?;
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
    let mut la = LayerAttributes { software_name: Some(Text::from("Penumbra")), ..LayerAttributes::default() };
    for (k, v) in attrs {
        la.other.insert(exr_text(k), AttributeValue::Text(exr_text(v)));
    }
    let layer = Layer::new(
        (w, height as usize),
        la,
        // FAST_LOSSLESS (RLE, 64x64 tiles) but with tiles written in increasing order: with an
        // unspecified order the exr crate writes them as its threads finish compressing them,
        // and the same image gives different bytes from run to run.
        Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS },
        SpecificChannels::rgb(|p: Vec2<usize>| {
            let i = (p.y() * w + p.x()) * 3;
            (rgb[i], rgb[i + 1], rgb[i + 2])
        }),
    );
    let mut buf = Cursor::new(Vec::new());
    Image::from_layer(layer).write().to_buffered(&mut buf).map_err(|e| e.to_string())?;
    let mut bytes = buf.into_inner();
    canonicalize_exr_header(&mut bytes)?;
    Ok(bytes)
}

/// EXR text of a string: its UTF-8 bytes (EXR text is bytes; the exr crate's `From<&str>`
/// panics on characters beyond Latin-1). ASCII, all Penumbra writes besides scene names, is the
/// same either way.
#[must_use]
pub fn exr_text(s: &str) -> exr::meta::attribute::Text {
    exr::meta::attribute::Text::from_slice_unchecked(s.as_bytes())
}

/// The string of EXR text: UTF-8 as written by [`exr_text`], else Latin-1 (files of other
/// programs, and partials written before text was UTF-8).
#[must_use]
pub fn exr_string(t: &exr::meta::attribute::Text) -> String {
    String::from_utf8(t.bytes().to_vec()).unwrap_or_else(|_| t.bytes().iter().map(|&b| char::from(b)).collect())
}

/// Largest ratio of decoded pixel bytes to file bytes believed (deflate's limit is about
/// 1032:1); a header promising more is corrupt, and is refused before pixels are allocated.
pub const MAX_EXR_EXPANSION: u64 = 2048;

/// Checks an EXR file's headers before its pixels are decoded: every layer within
/// [`crate::settings::MAX_SIDE`] and [`crate::settings::MAX_PIXELS`], and the pixel bytes they
/// describe within [`MAX_EXR_EXPANSION`] times the file's size. A flipped byte in a data window
/// then gives an error instead of a multi-gigabyte allocation.
pub fn check_exr_size(bytes: &[u8]) -> Result<(), String> {
    use crate::settings::{MAX_PIXELS, MAX_SIDE};
    let meta = exr::meta::MetaData::read_from_buffered(bytes, false).map_err(|e| format!("cannot read EXR: {e}"))?;
    let mut decoded = 0u64;
    for h in &meta.headers {
        let (w, ht) = (h.layer_size.x() as u64, h.layer_size.y() as u64);
        if w > u64::from(MAX_SIDE) || ht > u64::from(MAX_SIDE) || w * ht > MAX_PIXELS {
            return Err(format!(
                "the header describes {w}x{ht} pixels, more than the {MAX_SIDE} per side and {MAX_PIXELS} in all supported"
            ));
        }
        decoded = decoded.saturating_add((w * ht).saturating_mul(h.channels.bytes_per_pixel as u64));
    }
    let bound = (bytes.len() as u64).saturating_mul(MAX_EXR_EXPANSION).saturating_add(1 << 20);
    if decoded > bound {
        return Err(format!(
            "the header describes {decoded} bytes of pixels, more than {MAX_EXR_EXPANSION} times the file's {} bytes (a corrupt header)",
            bytes.len()
        ));
    }
    Ok(())
}

/// Sorts the header attributes of a single-part EXR file by name, in place.
///
/// The exr crate writes custom attributes in hash-map order, which differs from run to run, so
/// the same image and metadata would give different bytes. Sorting keeps the header's length
/// (so the chunk offsets after it stay valid) and makes the file a function of its contents.
pub fn canonicalize_exr_header(bytes: &mut [u8]) -> Result<(), String> {
    const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];
    if bytes.len() < 8 || bytes[..4] != MAGIC {
        return Err("not an EXR file".into());
    }
    let flags = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if flags & 0x1000 != 0 {
        return Ok(()); // multi-part: several headers; left as written
    }
    let start = 8;
    let mut at = start;
    let mut attrs: Vec<(usize, usize)> = Vec::new();
    let cstr = |b: &[u8], from: usize| b[from..].iter().position(|&c| c == 0).map(|n| from + n + 1);
    loop {
        if at >= bytes.len() {
            return Err("truncated EXR header".into());
        }
        if bytes[at] == 0 {
            break;
        }
        let after_name = cstr(bytes, at).ok_or("truncated EXR header")?;
        let after_type = cstr(bytes, after_name).ok_or("truncated EXR header")?;
        let size_at = after_type;
        if size_at + 4 > bytes.len() {
            return Err("truncated EXR header".into());
        }
        let size = i32::from_le_bytes([bytes[size_at], bytes[size_at + 1], bytes[size_at + 2], bytes[size_at + 3]]);
        let end = size_at + 4 + usize::try_from(size).map_err(|_| "negative EXR attribute size")?;
        if end > bytes.len() {
            return Err("truncated EXR header".into());
        }
        attrs.push((at, end));
        at = end;
    }
    let mut sorted: Vec<&[u8]> = attrs.iter().map(|&(s, e)| &bytes[s..e]).collect();
    let name = |a: &[u8]| a.iter().position(|&c| c == 0).map_or(a, |n| &a[..n]).to_vec();
    sorted.sort_by_key(|a| name(a));
    let joined: Vec<u8> = sorted.concat();
    bytes[start..at].copy_from_slice(&joined);
    Ok(())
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

/// Reads an input EXR file (bounded, regular file) and checks its header with
/// [`check_exr_size`].
fn read_exr_bytes(path: &Path) -> Result<Vec<u8>, ImageError> {
    let format = |message| ImageError::Format { path: path.to_path_buf(), message };
    let bytes = crate::fsio::read_bounded(path, crate::fsio::MAX_EXR_BYTES, "an EXR")
        .map_err(|e| format(format!("cannot read: {e}")))?;
    check_exr_size(&bytes).map_err(format)?;
    Ok(bytes)
}

/// Reads the first RGB(A) layer of an EXR file.
pub fn read_exr(path: &Path) -> Result<RgbImage, ImageError> {
    use exr::prelude::*;
    let bytes = read_exr_bytes(path)?;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |res: Vec2<usize>, _: &RgbaChannels| (res.x(), vec![0f32; res.x() * res.y() * 3]),
            |(w, px): &mut (usize, Vec<f32>), p: Vec2<usize>, (r, g, b, _a): (f32, f32, f32, f32)| {
                let i = (p.y() * *w + p.x()) * 3;
                px[i] = r;
                px[i + 1] = g;
                px[i + 2] = b;
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| ImageError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    let layer = &img.layer_data;
    let size = layer.size;
    Ok(RgbImage { width: size.x() as u32, height: size.y() as u32, rgb: layer.channel_data.pixels.1.clone() })
}

/// Reads the string attributes of an EXR file's first layer.
pub fn read_exr_attributes(path: &Path) -> Result<Vec<(String, String)>, ImageError> {
    use exr::meta::attribute::AttributeValue;
    let bytes = read_exr_bytes(path)?;
    let meta = exr::meta::MetaData::read_from_buffered(bytes.as_slice(), false)
        .map_err(|e| ImageError::Format { path: path.to_path_buf(), message: e.to_string() })?;
    let mut out = Vec::new();
    if let Some(h) = meta.headers.first() {
        for (k, v) in &h.own_attributes.other {
            if let AttributeValue::Text(t) = v {
                out.push((exr_string(k), exr_string(t)));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_bytes_are_a_function_of_the_image_and_metadata() {
        let rgb: Vec<f32> = (0..4 * 3 * 3).map(|i| i as f32 * 0.25).collect();
        let attrs: Vec<(String, String)> = (0..8).map(|i| (format!("penumbra.k{i}"), format!("v{i}"))).collect();
        let first = encode_exr(4, 3, &rgb, &attrs).expect("encode");
        for _ in 0..6 {
            assert_eq!(encode_exr(4, 3, &rgb, &attrs).expect("encode"), first);
        }
        // Many tiles, compressed on several threads, with sizes that differ.
        let (w, h) = (400u32, 300u32);
        let big: Vec<f32> = (0..w * h * 3).map(|i| ((i % 977) as f32).sin().abs() * (i % 5) as f32).collect();
        let first_big = encode_exr(w, h, &big, &attrs).expect("encode");
        for _ in 0..6 {
            assert_eq!(encode_exr(w, h, &big, &attrs).expect("encode"), first_big);
        }
        let dir = std::env::temp_dir().join(format!("penumbra-exr-det-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("a.exr");
        std::fs::write(&path, &first).expect("write");
        assert_eq!(read_exr(&path).expect("read").rgb, rgb);
        let mut read = read_exr_attributes(&path).expect("attrs");
        read.sort();
        assert_eq!(read, attrs);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
