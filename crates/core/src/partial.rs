//! Partial renders: the raw accumulation of an exact set of sample indices, stored as an EXR
//! file, and their merge.
//!
//! A partial holds a [`Film`] (exact fixed-point sums, sums of squares and counts) and a
//! [`PartialHeader`] naming everything that decides the image: a content hash of the scene,
//! the resolution, seed, sampler, integrator, maximum depth, shutter override and the sample
//! indices it holds. Because every random number is a function of (seed, pixel, sample index,
//! dimension) and the film sums are exact integers, partials of disjoint sample sets merge into
//! exactly the film a single render of their union gives, whatever the split and order.
//!
//! ## File format
//! An ordinary OpenEXR file, one scan-line layer, ZIP-compressed, with 25 `UINT` channels:
//! `count` (samples per pixel) and, for each of `sum` and `sq` (sum of squares) and each colour
//! `r`, `g`, `b`, the signed 128-bit value split into four 32-bit words `w0` (lowest) .. `w3`
//! (e.g. `sum.g.w2`). The layer's text attributes are the header (`penumbra.*` keys, see
//! [`PartialHeader::attributes`]), including `penumbra.checksum`: the FNV-1a 64-bit hash of
//! the canonical header text ([`PartialHeader::canonical`]) followed by the pixel payload
//! (per pixel: sum r, g, b then sq r, g, b as 16-byte little-endian two's complement, then the
//! count as 4-byte little-endian). A truncated, corrupted or edited file fails to decode or
//! fails the checksum, and is never merged.
//!
//! ## Adaptive partials
//! A partial of an adaptive render ([`crate::adaptive`]) holds per pixel one contiguous range
//! of sample indices, not one set for all: `penumbra.samples` is `per-pixel`, and its header
//! adds the target (`penumbra.adaptive.noise`, `.min_spp`, `.max_spp`), the round its newest
//! samples belong to (`.round`) and the tiles of that round it holds (`.tiles`, indices of
//! [`crate::film::TILE`]). Three more `UINT` channels give each pixel's first index
//! (`first`) and its last half-difference d² as the two words of an f64 (`d2.w0`, `d2.w1`);
//! the checksum covers them after the uniform payload (per pixel: first, then d²'s bits, as
//! little-endian). Uniform partials have none of this, so their bytes are as before.
//!
//! Adaptive partials merge when they are of the same round and hold disjoint tiles, or when
//! one is a whole round (every tile) and the other of the round after it; per pixel, their
//! ranges must be adjacent (or one empty), and the merged d² is that of the later range.

use crate::film::Film;
use crate::image_io::{check_exr_size, exr_string, exr_text};
use crate::scene::{ObjectDesc, RenderDesc, Scene};
use crate::settings::{PhotonSettings, RenderSettings, format_shutter, parse_shutter};
use std::fmt;
use std::ops::Range;

/// Version of the partial file format written by this build. 2: light splitting, specular
/// sampling and 4D lens points changed which samples an index means, so version-1 files
/// (their header lacks `light_samples`, `specular_sampling`) are refused, not mixed in. 3: the
/// path tracer's light paths (`integrator::light_tracer`) changed what a sample of a caustic
/// scene holds, so version-2 partials of the same header are refused too.
pub const FORMAT_VERSION: u32 = 3;

const CHANNEL_COLOURS: [&str; 3] = ["r", "g", "b"];

/// `penumbra.samples` of an adaptive partial: its pixels hold their own ranges.
const PER_PIXEL: &str = "per-pixel";

/// FNV-1a, 64-bit (Fowler, Noll, Vo): the hash of partial checksums and scene hashes.
#[derive(Clone, Copy, Debug)]
pub struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    /// Adds bytes.
    #[inline]
    pub fn write(&mut self, bytes: &[u8]) {
        let mut h = self.0;
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self.0 = h;
    }

    /// The hash so far.
    #[must_use]
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// FNV-1a 64 of `bytes`.
#[must_use]
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h = Fnv64::default();
    h.write(bytes);
    h.finish()
}

/// Content hash of a scene rendered with photon options `photons`: FNV-1a 64 of the scene
/// description serialised as TOML with its `[render]` table reset to the defaults but for the
/// photon options (the other render settings are recorded in the partial's header on their
/// own), followed by the length and bytes of each referenced mesh file, in order, and of
/// each other file the scene read ([`Scene::dependencies`]: MTL, textures, glTF buffers,
/// environment maps).
///
/// Hashing the parsed description rather than the file bytes makes partials independent of
/// comments, formatting and where the file lies (a worker may get a copy in another folder),
/// while any change that can alter the image (geometry, materials, lights, camera, shutter —
/// including a command-line shutter override applied to the description — and the mesh
/// contents) changes the hash.
#[must_use]
pub fn scene_hash(scene: &Scene, photons: &PhotonSettings) -> u64 {
    let mut desc = scene.desc.clone();
    desc.render = RenderDesc {
        photons: photons.count,
        photon_radius: photons.radius,
        photon_alpha: photons.alpha,
        photon_indirect: photons.indirect,
        ..RenderDesc::default()
    };
    let text = toml::to_string(&desc).unwrap_or_else(|_| format!("{desc:?}"));
    let mut h = Fnv64::default();
    h.write(b"penumbra-scene-v1\n");
    h.write(text.as_bytes());
    let base = scene.path.parent().unwrap_or(std::path::Path::new("."));
    for o in &desc.objects {
        if let ObjectDesc::Mesh { file, .. } = o {
            let bytes =
                crate::fsio::read_bounded(&base.join(file), crate::fsio::MAX_MESH_BYTES, "a mesh").unwrap_or_default();
            h.write(&(bytes.len() as u64).to_le_bytes());
            h.write(&bytes);
        }
    }
    // Then what models and the environment read besides (none for scenes of plain shapes
    // and bare OBJ meshes, whose hashes stay what they were).
    for f in &scene.dependencies {
        let bytes = std::fs::read(f).unwrap_or_default();
        h.write(&(bytes.len() as u64).to_le_bytes());
        h.write(&bytes);
    }
    h.finish()
}

/// A sorted set of disjoint, non-adjacent, non-empty sample index ranges.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct SampleSet(Vec<Range<u32>>);

impl SampleSet {
    /// The set holding `range` (empty if the range is).
    #[must_use]
    pub fn from_range(range: Range<u32>) -> Self {
        if range.is_empty() { Self(Vec::new()) } else { Self(vec![range]) }
    }

    /// The ranges, sorted, disjoint and with gaps between them.
    #[must_use]
    pub fn ranges(&self) -> &[Range<u32>] {
        &self.0
    }

    /// Number of sample indices in the set.
    #[must_use]
    pub fn len(&self) -> u64 {
        self.0.iter().map(|r| u64::from(r.end - r.start)).sum()
    }

    /// Whether the set is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Whether `i` is in the set.
    #[must_use]
    pub fn contains(&self, i: u32) -> bool {
        self.0.iter().any(|r| r.contains(&i))
    }

    /// The single range `0..n` this set is, if it is one.
    #[must_use]
    pub fn as_prefix(&self) -> Option<u32> {
        match self.0.as_slice() {
            [r] if r.start == 0 => Some(r.end),
            _ => None,
        }
    }

    /// The first index in both sets, if any.
    #[must_use]
    pub fn overlap(&self, other: &Self) -> Option<Range<u32>> {
        for a in &self.0 {
            for b in &other.0 {
                let (s, e) = (a.start.max(b.start), a.end.min(b.end));
                if s < e {
                    return Some(s..e);
                }
            }
        }
        None
    }

    /// The union of two sets (which may overlap).
    #[must_use]
    pub fn union(&self, other: &Self) -> Self {
        let mut all: Vec<Range<u32>> = self.0.iter().chain(&other.0).cloned().collect();
        all.sort_by_key(|r| (r.start, r.end));
        let mut out: Vec<Range<u32>> = Vec::new();
        for r in all {
            match out.last_mut() {
                Some(last) if r.start <= last.end => last.end = last.end.max(r.end),
                _ => out.push(r),
            }
        }
        Self(out)
    }

    /// The ranges of `0..end` missing from the set.
    #[must_use]
    pub fn gaps_below(&self, end: u32) -> Vec<Range<u32>> {
        let mut out = Vec::new();
        let mut at = 0;
        for r in &self.0 {
            if r.start > at {
                out.push(at..r.start.min(end));
            }
            at = at.max(r.end);
        }
        if at < end {
            out.push(at..end);
        }
        out.retain(|r| !r.is_empty());
        out
    }

    /// Parses `A..B[,C..D...]` (an empty string is the empty set).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut set = Self::default();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let r = parse_range(part)?;
            let one = Self::from_range(r.clone());
            if let Some(o) = set.overlap(&one) {
                return Err(format!("sample ranges overlap at {}..{}", o.start, o.end));
            }
            set = set.union(&one);
        }
        Ok(set)
    }
}

impl fmt::Display for SampleSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, r) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{}..{}", r.start, r.end)?;
        }
        Ok(())
    }
}

/// Parses a sample range `A..B` (A < B).
pub fn parse_range(text: &str) -> Result<Range<u32>, String> {
    let (a, b) = text.split_once("..").ok_or_else(|| format!("`{text}` is not a range A..B"))?;
    let a: u32 = a.trim().parse().map_err(|_| format!("`{text}`: `{a}` is not a sample index"))?;
    let b: u32 = b.trim().parse().map_err(|_| format!("`{text}`: `{b}` is not a sample index"))?;
    if a >= b {
        return Err(format!("`{text}`: the range is empty (need A < B)"));
    }
    Ok(a..b)
}

/// The header of an adaptive partial beyond a uniform one's (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveHeader {
    /// Target relative error (`render --noise`).
    pub noise: f64,
    /// Samples of the first two rounds together.
    pub min_spp: u32,
    /// Most samples of a pixel.
    pub max_spp: u32,
    /// The round of the newest samples held (from 1).
    pub round: u32,
    /// Tiles of that round held.
    pub tiles: SampleSet,
}

/// The per-pixel data of an adaptive partial besides its film.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptivePixels {
    /// First sample index of each pixel's range (0 where it holds none).
    pub first: Vec<u32>,
    /// Each pixel's last half-difference d² (see [`crate::adaptive`]).
    pub d2: Vec<f64>,
}

/// Everything that decides a partial's pixels, besides the sample indices' values.
#[derive(Clone, Debug, PartialEq)]
pub struct PartialHeader {
    /// Display name of the scene (written into final images' metadata).
    pub scene_name: String,
    /// [`scene_hash`] of the scene rendered.
    pub scene_hash: u64,
    /// Render settings. Photon options are not header fields but part of the scene hash, so
    /// a decoded header carries their defaults.
    pub settings: RenderSettings,
    /// Shutter interval given on the command line, if any (it is also in the scene hash).
    pub shutter: Option<(f32, f32)>,
    /// Sample indices accumulated (empty in an adaptive partial, whose pixels hold their own
    /// ranges).
    pub samples: SampleSet,
    /// What an adaptive partial holds (`None`: a uniform partial).
    pub adaptive: Option<AdaptiveHeader>,
}

impl PartialHeader {
    /// The header of a render of `samples` of `scene` with `settings`.
    #[must_use]
    pub fn new(scene: &Scene, settings: &RenderSettings, shutter: Option<(f32, f32)>, samples: SampleSet) -> Self {
        Self {
            scene_name: scene.name(),
            scene_hash: scene_hash(scene, &settings.photons),
            settings: *settings,
            shutter,
            samples,
            adaptive: None,
        }
    }

    /// The header as `penumbra.*` text attributes (without the checksum).
    #[must_use]
    pub fn attributes(&self) -> Vec<(String, String)> {
        let mut v = vec![
            ("penumbra.partial".to_string(), FORMAT_VERSION.to_string()),
            ("penumbra.scene".to_string(), self.scene_name.clone()),
            ("penumbra.scene_hash".to_string(), format!("{:016x}", self.scene_hash)),
        ];
        v.extend(self.settings.header_fields().into_iter().map(|(k, value)| (format!("penumbra.{k}"), value)));
        match &self.adaptive {
            None => v.push(("penumbra.samples".to_string(), self.samples.to_string())),
            Some(a) => v.extend([
                ("penumbra.samples".to_string(), PER_PIXEL.to_string()),
                ("penumbra.adaptive.noise".to_string(), format!("{:?}", a.noise)),
                ("penumbra.adaptive.min_spp".to_string(), a.min_spp.to_string()),
                ("penumbra.adaptive.max_spp".to_string(), a.max_spp.to_string()),
                ("penumbra.adaptive.round".to_string(), a.round.to_string()),
                ("penumbra.adaptive.tiles".to_string(), a.tiles.to_string()),
            ]),
        }
        if let Some(sh) = self.shutter {
            v.push(("penumbra.shutter".to_string(), format_shutter(sh)));
        }
        v
    }

    /// The header as one line of text, the first part of the checksummed bytes.
    #[must_use]
    pub fn canonical(&self) -> String {
        let mut out = String::new();
        for (k, v) in self.attributes() {
            out.push_str(&k);
            out.push('=');
            out.push_str(&v.replace('\\', "\\\\").replace('\n', "\\n"));
            out.push('\n');
        }
        out
    }

    fn from_attributes(attrs: &[(String, String)]) -> Result<Self, PartialError> {
        let get = |k: &str| {
            attrs
                .iter()
                .find(|(key, _)| key == k)
                .map(|(_, v)| v.as_str())
                .ok_or_else(|| PartialError::Format(format!("missing header attribute `{k}`")))
        };
        let bad = |k: &str, v: &str| PartialError::Format(format!("bad header attribute `{k}` = `{v}`"));
        let version = get("penumbra.partial")?;
        if version != FORMAT_VERSION.to_string() {
            return Err(PartialError::Version(version.to_string()));
        }
        let hash = get("penumbra.scene_hash")?;
        let scene_hash = u64::from_str_radix(hash, 16).map_err(|_| bad("penumbra.scene_hash", hash))?;
        let settings = RenderSettings::from_header_fields(|k| {
            attrs.iter().find(|(key, _)| key.strip_prefix("penumbra.") == Some(k)).map(|(_, v)| v.as_str())
        })
        .map_err(|(k, v)| match v {
            None => PartialError::Format(format!("missing header attribute `penumbra.{k}`")),
            Some(v) => bad(&format!("penumbra.{k}"), v),
        })?;
        let samples_text = get("penumbra.samples")?;
        let (samples, adaptive) = if samples_text == PER_PIXEL {
            let number = |k: &str| -> Result<u32, PartialError> {
                let v = get(k)?;
                v.parse().map_err(|_| bad(k, v))
            };
            let noise_text = get("penumbra.adaptive.noise")?;
            let noise: f64 = noise_text.parse().map_err(|_| bad("penumbra.adaptive.noise", noise_text))?;
            if !(noise.is_finite() && noise >= 0.0) {
                return Err(bad("penumbra.adaptive.noise", noise_text));
            }
            let round = number("penumbra.adaptive.round")?;
            if round == 0 {
                return Err(bad("penumbra.adaptive.round", "0"));
            }
            let tiles_text = get("penumbra.adaptive.tiles")?;
            let tiles = SampleSet::parse(tiles_text).map_err(|_| bad("penumbra.adaptive.tiles", tiles_text))?;
            let (w, h) = (settings.width, settings.height);
            let all = crate::film::tile_count(w, h);
            if tiles.ranges().last().is_some_and(|r| r.end > all) {
                return Err(PartialError::Format(format!(
                    "header attribute `penumbra.adaptive.tiles` = `{tiles_text}` goes beyond the {w}x{h} image's tiles 0..{all}"
                )));
            }
            let a = AdaptiveHeader {
                noise,
                min_spp: number("penumbra.adaptive.min_spp")?,
                max_spp: number("penumbra.adaptive.max_spp")?,
                round,
                tiles,
            };
            (SampleSet::default(), Some(a))
        } else {
            (SampleSet::parse(samples_text).map_err(|_| bad("penumbra.samples", samples_text))?, None)
        };
        let shutter = match attrs.iter().find(|(k, _)| k == "penumbra.shutter") {
            Some((_, v)) => Some(parse_shutter(v).map_err(|_| bad("penumbra.shutter", v))?),
            None => None,
        };
        Ok(Self { scene_name: get("penumbra.scene")?.to_string(), scene_hash, settings, shutter, samples, adaptive })
    }

    /// Why partials with these headers cannot be added, if they cannot (samples aside).
    #[must_use]
    pub fn mismatch(&self, other: &Self) -> Option<String> {
        let (a, b) = (&self.settings, &other.settings);
        if (a.width, a.height) != (b.width, b.height) {
            return a.mismatch(b);
        }
        if self.scene_hash != other.scene_hash || self.scene_name != other.scene_name {
            let what = match (self.shutter, other.shutter) {
                (x, y) if x != y => format!(
                    "shutter {} vs {}",
                    other.shutter.map_or("(scene's)".into(), format_shutter),
                    self.shutter.map_or("(scene's)".into(), format_shutter)
                ),
                _ => format!(
                    "scene `{}` (hash {:016x}) vs `{}` (hash {:016x})",
                    other.scene_name, other.scene_hash, self.scene_name, self.scene_hash
                ),
            };
            return Some(what);
        }
        if let Some(m) = a.mismatch(b) {
            return Some(m);
        }
        if self.shutter != other.shutter {
            return Some("shutter override differs".into());
        }
        match (&self.adaptive, &other.adaptive) {
            (None, None) => None,
            (Some(_), None) => Some("a uniform partial (sample range) vs an adaptive one".into()),
            (None, Some(_)) => Some("an adaptive partial vs a uniform one (sample range)".into()),
            (Some(a), Some(b)) => [
                ("adaptive target noise", format!("{:?}", a.noise), format!("{:?}", b.noise)),
                ("adaptive min_spp", a.min_spp.to_string(), b.min_spp.to_string()),
                ("adaptive max_spp", a.max_spp.to_string(), b.max_spp.to_string()),
            ]
            .into_iter()
            .find(|(_, x, y)| x != y)
            .map(|(key, x, y)| format!("{key} {y} vs {x}")),
        }
    }
}

/// A partial render: header and accumulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Partial {
    /// What was rendered.
    pub header: PartialHeader,
    /// The sums.
    pub film: Film,
    /// An adaptive partial's ranges and d² (`Some` exactly when `header.adaptive` is).
    pub pixels: Option<AdaptivePixels>,
}

/// A partial file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PartialError {
    /// Not a readable EXR, or not a partial.
    #[error("not a valid penumbra partial: {0}")]
    Format(String),
    /// Written by another format version.
    #[error("partial format version {0} is not supported (this build reads version {FORMAT_VERSION})")]
    Version(String),
    /// The payload or header does not match the checksum.
    #[error("checksum mismatch (header says {expected:016x}, contents hash to {actual:016x}): the file is corrupt")]
    Checksum {
        /// From the header.
        expected: u64,
        /// Computed.
        actual: u64,
    },
}

/// The checksum of a partial (see the module docs).
#[must_use]
pub fn partial_checksum(p: &Partial) -> u64 {
    let mut h = Fnv64(checksum(&p.header, &p.film));
    if let Some(px) = &p.pixels {
        let mut buf = Vec::with_capacity(12 * 2048);
        for (first, d2) in px.first.iter().zip(&px.d2) {
            buf.extend_from_slice(&first.to_le_bytes());
            buf.extend_from_slice(&d2.to_bits().to_le_bytes());
            if buf.len() >= 12 * 2047 {
                h.write(&buf);
                buf.clear();
            }
        }
        h.write(&buf);
    }
    h.finish()
}

/// The checksum of a header and film (a uniform partial's; see the module docs).
#[must_use]
pub fn checksum(header: &PartialHeader, film: &Film) -> u64 {
    let mut h = Fnv64::default();
    h.write(header.canonical().as_bytes());
    let mut buf = Vec::with_capacity(100 * 256);
    for i in 0..film.len() {
        for c in 0..3 {
            buf.extend_from_slice(&film.sum[i][c].to_le_bytes());
        }
        for c in 0..3 {
            buf.extend_from_slice(&film.sum_sq[i][c].to_le_bytes());
        }
        buf.extend_from_slice(&film.count[i].to_le_bytes());
        if buf.len() >= 100 * 255 {
            h.write(&buf);
            buf.clear();
        }
    }
    h.write(&buf);
    h.finish()
}

/// Name of the channel holding word `w` of colour `c` of `which` (`sum` or `sq`).
fn word_channel(which: &str, c: usize, w: usize) -> String {
    format!("{which}.{}.w{w}", CHANNEL_COLOURS[c])
}

impl Partial {
    /// A partial of `film` with `header`.
    ///
    /// # Panics
    /// If the film's size differs from the header's resolution.
    #[must_use]
    pub fn new(header: PartialHeader, film: Film) -> Self {
        assert_eq!((film.width, film.height), (header.settings.width, header.settings.height), "film size");
        assert!(header.adaptive.is_none(), "an adaptive header needs its pixels: Partial::adaptive");
        Self { header, film, pixels: None }
    }

    /// An adaptive partial of `film` and `pixels` with `header`.
    ///
    /// # Panics
    /// If the sizes differ from the header's resolution or the header is not adaptive.
    #[must_use]
    pub fn adaptive(header: PartialHeader, film: Film, pixels: AdaptivePixels) -> Self {
        assert_eq!((film.width, film.height), (header.settings.width, header.settings.height), "film size");
        assert!(header.adaptive.is_some(), "a uniform header: Partial::new");
        assert_eq!((pixels.first.len(), pixels.d2.len()), (film.len(), film.len()), "pixel data size");
        Self { header, film, pixels: Some(pixels) }
    }

    /// Encodes as an EXR file (see the module docs).
    pub fn encode(&self) -> Result<Vec<u8>, PartialError> {
        use exr::prelude::*;
        let f = &self.film;
        let n = f.len();
        let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::with_capacity(25);
        channels.push(AnyChannel::new("count", FlatSamples::U32(f.count.clone())));
        for (which, data) in [("sum", &f.sum), ("sq", &f.sum_sq)] {
            for c in 0..3 {
                for w in 0..4 {
                    let words: Vec<u32> = (0..n).map(|i| ((data[i][c] as u128) >> (32 * w)) as u32).collect();
                    channels.push(AnyChannel::new(word_channel(which, c, w).as_str(), FlatSamples::U32(words)));
                }
            }
        }
        if let Some(px) = &self.pixels {
            channels.push(AnyChannel::new("first", FlatSamples::U32(px.first.clone())));
            for w in 0..2 {
                let words: Vec<u32> = px.d2.iter().map(|d| (d.to_bits() >> (32 * w)) as u32).collect();
                channels.push(AnyChannel::new(format!("d2.w{w}").as_str(), FlatSamples::U32(words)));
            }
        }
        let mut la = LayerAttributes { software_name: Some(Text::from("Penumbra")), ..LayerAttributes::default() };
        let mut attrs = self.header.attributes();
        attrs.push(("penumbra.checksum".into(), format!("{:016x}", partial_checksum(self))));
        for (k, v) in &attrs {
            la.other.insert(exr_text(k), AttributeValue::Text(exr_text(v)));
        }
        let layer = Layer::new(
            (f.width as usize, f.height as usize),
            la,
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(channels)),
        );
        let mut buf = std::io::Cursor::new(Vec::new());
        Image::from_layer(layer)
            .write()
            .to_buffered(&mut buf)
            .map_err(|e| PartialError::Format(format!("cannot encode: {e}")))?;
        let mut bytes = buf.into_inner();
        crate::image_io::canonicalize_exr_header(&mut bytes).map_err(PartialError::Format)?;
        Ok(bytes)
    }

    /// Decodes and verifies an EXR partial. The header is checked against the file's size
    /// ([`check_exr_size`]) before any pixels are allocated.
    pub fn decode(bytes: &[u8]) -> Result<Self, PartialError> {
        use exr::meta::attribute::AttributeValue;
        use exr::prelude::*;
        check_exr_size(bytes).map_err(PartialError::Format)?;
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .pedantic()
            .from_buffered(std::io::Cursor::new(bytes))
            .map_err(|e| PartialError::Format(format!("cannot read EXR: {e}")))?;
        let layer = &image.layer_data;
        let mut attrs = Vec::new();
        for (k, v) in &layer.attributes.other {
            if let AttributeValue::Text(t) = v {
                attrs.push((exr_string(k), exr_string(t)));
            }
        }
        if !attrs.iter().any(|(k, _)| k == "penumbra.partial") {
            return Err(PartialError::Format("an EXR without a `penumbra.partial` header (a finished image?)".into()));
        }
        let header = PartialHeader::from_attributes(&attrs)?;
        let expected = attrs
            .iter()
            .find(|(k, _)| k == "penumbra.checksum")
            .and_then(|(_, v)| u64::from_str_radix(v, 16).ok())
            .ok_or_else(|| PartialError::Format("missing or bad header attribute `penumbra.checksum`".into()))?;
        let (w, h) = (header.settings.width, header.settings.height);
        if (layer.size.x(), layer.size.y()) != (w as usize, h as usize) {
            return Err(PartialError::Format(format!(
                "the header says {w}x{h} but the pixels are {}x{}",
                layer.size.x(),
                layer.size.y()
            )));
        }
        let channel = |name: &str| -> std::result::Result<&Vec<u32>, PartialError> {
            let c = layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == name)
                .ok_or_else(|| PartialError::Format(format!("missing channel `{name}`")))?;
            match &c.sample_data {
                FlatSamples::U32(v) if v.len() == w as usize * h as usize => Ok(v),
                _ => Err(PartialError::Format(format!("channel `{name}` is not {w}x{h} UINT samples"))),
            }
        };
        let mut film = Film::new(w, h);
        film.count.clone_from(channel("count")?);
        for (which, data) in [("sum", &mut film.sum), ("sq", &mut film.sum_sq)] {
            for c in 0..3 {
                for wd in 0..4 {
                    let words = channel(&word_channel(which, c, wd))?;
                    for (px, &word) in data.iter_mut().zip(words) {
                        px[c] = ((px[c] as u128) | (u128::from(word) << (32 * wd))) as i128;
                    }
                }
            }
        }
        let pixels = match &header.adaptive {
            None => None,
            Some(_) => {
                let first = channel("first")?.clone();
                let (lo, hi) = (channel("d2.w0")?, channel("d2.w1")?);
                let d2 =
                    lo.iter().zip(hi).map(|(&l, &h)| f64::from_bits(u64::from(l) | (u64::from(h) << 32))).collect();
                Some(AdaptivePixels { first, d2 })
            }
        };
        let p = Self { header, film, pixels };
        let actual = partial_checksum(&p);
        if actual != expected {
            return Err(PartialError::Checksum { expected, actual });
        }
        match &p.pixels {
            None => {
                let n = p.header.samples.len();
                if let Some(i) = p.film.count.iter().position(|&c| u64::from(c) != n) {
                    return Err(PartialError::Format(format!(
                        "pixel {i} holds {} samples but the header lists {n} ({})",
                        p.film.count[i], p.header.samples
                    )));
                }
            }
            Some(px) => {
                for (i, ((&first, &count), &d2)) in px.first.iter().zip(&p.film.count).zip(&px.d2).enumerate() {
                    if first.checked_add(count).is_none() {
                        return Err(PartialError::Format(format!(
                            "pixel {i} holds {count} samples from index {first}, beyond the last index"
                        )));
                    }
                    if !(d2.is_finite() && d2 >= 0.0) {
                        return Err(PartialError::Format(format!("pixel {i} has d2 {d2}, not a finite number >= 0")));
                    }
                }
            }
        }
        Ok(p)
    }
}

/// Why a set of partials cannot be merged; `file` indexes the offending input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MergeError {
    /// No input.
    Empty,
    /// Input `file` was rendered differently from input `first`.
    Mismatch {
        /// The offending input.
        file: usize,
        /// The input it was compared with.
        first: usize,
        /// What differs.
        what: String,
    },
    /// Inputs `file` and `other` hold some of the same samples.
    Overlap {
        /// The offending input.
        file: usize,
        /// An earlier input.
        other: usize,
        /// Samples in both.
        range: Range<u32>,
    },
    /// Adaptive inputs `file` and `other` both hold tiles `tiles` of round `round`.
    TileOverlap {
        /// The offending input.
        file: usize,
        /// An earlier input.
        other: usize,
        /// The round.
        round: u32,
        /// Tiles in both.
        tiles: Range<u32>,
    },
    /// Adaptive input `file` is of round `round`, which does not continue (or is not continued
    /// by) what the inputs before it hold: round `held`, `why`.
    Round {
        /// The offending input.
        file: usize,
        /// Its round.
        round: u32,
        /// The round of the inputs before it.
        held: u32,
        /// What is wrong.
        why: String,
    },
    /// Adaptive input `file`'s samples of pixel `pixel` overlap (or leave a gap after) those the
    /// inputs before it hold.
    Pixel {
        /// The offending input.
        file: usize,
        /// (x, y).
        pixel: (u32, u32),
        /// Its samples of the pixel.
        range: Range<u32>,
        /// Those held before.
        held: Range<u32>,
    },
}

/// Adds partials one at a time (so only the sum and the partial being added are in memory),
/// checking that each matches the first and holds samples no earlier one holds.
#[derive(Debug, Default)]
pub struct Merger {
    sum: Option<Partial>,
    /// Per input: its sample set (uniform) or its round and tiles (adaptive).
    inputs: Vec<(Option<u32>, SampleSet)>,
}

impl Merger {
    /// An empty merge.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the next input (numbered in the errors by the order of the calls, from 0).
    pub fn add(&mut self, p: Partial) -> Result<(), MergeError> {
        let k = self.inputs.len();
        let key = match &p.header.adaptive {
            None => (None, p.header.samples.clone()),
            Some(a) => (Some(a.round), a.tiles.clone()),
        };
        match &mut self.sum {
            None => self.sum = Some(p),
            Some(sum) => {
                if let Some(what) = sum.header.mismatch(&p.header) {
                    return Err(MergeError::Mismatch { file: k, first: 0, what });
                }
                if p.pixels.is_some() {
                    add_adaptive(sum, &self.inputs, k, &p)?;
                } else {
                    for (j, (_, q)) in self.inputs.iter().enumerate() {
                        if let Some(range) = q.overlap(&p.header.samples) {
                            return Err(MergeError::Overlap { file: k, other: j, range });
                        }
                    }
                    sum.film.merge(&p.film);
                    sum.header.samples = sum.header.samples.union(&p.header.samples);
                }
            }
        }
        self.inputs.push(key);
        Ok(())
    }

    /// The sum of the inputs.
    pub fn finish(self) -> Result<Partial, MergeError> {
        self.sum.ok_or(MergeError::Empty)
    }
}

/// Adds adaptive input `k`, `p`, to `sum` (of the same scene, settings and target; `inputs`
/// the earlier inputs' rounds and tiles): checks everything before changing the sum.
fn add_adaptive(
    sum: &mut Partial,
    inputs: &[(Option<u32>, SampleSet)],
    k: usize,
    p: &Partial,
) -> Result<(), MergeError> {
    let (Some(a), Some(b)) = (&sum.header.adaptive, &p.header.adaptive) else {
        unreachable!("the headers matched, so both are adaptive")
    };
    let (w, h) = (sum.film.width, sum.film.height);
    let all = SampleSet::from_range(0..crate::film::tile_count(w, h));
    let whole = |t: &SampleSet| *t == all;
    let missing = |t: &SampleSet| {
        let gaps: Vec<String> =
            t.gaps_below(all.len() as u32).iter().map(|r| format!("{}..{}", r.start, r.end)).collect();
        gaps.join(",")
    };
    let round_error = |why: String| MergeError::Round { file: k, round: b.round, held: a.round, why };
    let (round, tiles) = if b.round == a.round {
        for (j, (r, t)) in inputs.iter().enumerate() {
            if let (Some(r), Some(o)) = (r, t.overlap(&b.tiles))
                && *r == b.round
            {
                return Err(MergeError::TileOverlap { file: k, other: j, round: b.round, tiles: o });
            }
        }
        (a.round, a.tiles.union(&b.tiles))
    } else if b.round == a.round + 1 {
        if !whole(&a.tiles) {
            return Err(round_error(format!(
                "round {} is not whole before it: tiles {} are missing",
                a.round,
                missing(&a.tiles)
            )));
        }
        (b.round, b.tiles.clone())
    } else if a.round == b.round + 1 {
        if !whole(&b.tiles) {
            return Err(round_error(format!(
                "it holds only tiles {} of its round (tiles {} are missing)",
                b.tiles,
                missing(&b.tiles)
            )));
        }
        (a.round, a.tiles.clone())
    } else {
        return Err(round_error("only a whole round and (tiles of) the round after it merge".into()));
    };
    let (sa, sb) = (sum.pixels.as_ref().expect("adaptive"), p.pixels.as_ref().expect("adaptive"));
    for i in 0..sum.film.len() {
        let (fa, ca, fb, cb) = (sa.first[i], sum.film.count[i], sb.first[i], p.film.count[i]);
        if ca > 0 && cb > 0 && fa + ca != fb && fb + cb != fa {
            let pixel = (i as u32 % w, i as u32 / w);
            return Err(MergeError::Pixel { file: k, pixel, range: fb..fb + cb, held: fa..fa + ca });
        }
    }
    let sa = sum.pixels.as_mut().expect("adaptive");
    for i in 0..sum.film.len() {
        let (fa, ca, fb, cb) = (sa.first[i], sum.film.count[i], sb.first[i], p.film.count[i]);
        if cb > 0 && (ca == 0 || fb > fa) {
            sa.d2[i] = sb.d2[i];
        }
        sa.first[i] = match (ca, cb) {
            (0, 0) => 0,
            (0, _) => fb,
            (_, 0) => fa,
            _ => fa.min(fb),
        };
    }
    sum.film.merge(&p.film);
    sum.header.adaptive = Some(AdaptiveHeader { round, tiles, ..a.clone() });
    Ok(())
}

/// Adds partials of disjoint sample sets of one scene and settings. The result is exactly the
/// partial a single render of the union would give.
pub fn merge(parts: &[Partial]) -> Result<Partial, MergeError> {
    let mut m = Merger::new();
    for p in parts {
        m.add(p.clone())?;
    }
    m.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::render_range;
    use crate::scene::MeshCache;
    use std::path::Path;

    const SCENE: &str = r#"
name = "partial test"
[render]
width = 21
height = 13
[camera]
position = [0.0, 1.0, 5.0]
look_at = [0.0, 0.5, 0.0]
aperture_radius = 0.05
shutter_open = 0.0
shutter_close = 1.0
[materials.white]
diffuse = [0.8, 0.8, 0.8]
[materials.glossy]
k_reflected = 0.6
gloss_n = 50
diffuse = [0.2, 0.1, 0.05]
[[objects]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "white"
[[objects]]
type = "sphere"
center = [0.0, 0.6, 0.0]
radius = 0.6
material = "glossy"
velocity = [0.3, 0.0, 0.0]
[[lights]]
type = "sphere"
center = [2.0, 4.0, 3.0]
radius = 0.5
power = 400.0
"#;

    fn scene() -> Scene {
        Scene::from_toml(SCENE, Path::new("mem/partial.toml"), &MeshCache::default()).expect("scene")
    }

    fn part(scene: &Scene, r: Range<u32>) -> Partial {
        let s = RenderSettings::from_scene(scene);
        let (film, _) = render_range(scene, &s, r.clone(), 2, None);
        Partial::new(PartialHeader::new(scene, &s, None, SampleSet::from_range(r)), film)
    }

    #[test]
    fn encoding_is_deterministic() {
        let sc = scene();
        let p = part(&sc, 0..2);
        let a = p.encode().expect("encode");
        for _ in 0..4 {
            assert_eq!(p.encode().expect("encode"), a);
        }
        // Many blocks, compressed on several threads.
        let mut h = p.header.clone();
        (h.settings.width, h.settings.height) = (64, 300);
        let mut film = Film::new(64, 300);
        for (i, px) in film.sum.iter_mut().enumerate() {
            *px = [(i * i) as i128, (i % 7) as i128 * 1_000_000_007, 3];
        }
        film.count.fill(2);
        let big = Partial::new(h, film);
        let first = big.encode().expect("encode");
        for _ in 0..4 {
            assert_eq!(big.encode().expect("encode"), first);
        }
        assert_eq!(Partial::decode(&first).expect("decode"), big);
    }

    #[test]
    fn encode_decode_round_trips_exactly() {
        let sc = scene();
        let mut p = part(&sc, 3..7);
        // Extreme values survive the word split.
        p.film.sum[0] = [i128::MAX, i128::MIN, -1];
        p.film.sum_sq[1] = [1 << 100, -(1 << 90), 12345];
        let bytes = p.encode().expect("encode");
        let q = Partial::decode(&bytes).expect("decode");
        assert_eq!(p, q);
    }

    #[test]
    fn split_ranges_merge_into_the_single_render() {
        let sc = scene();
        let whole = part(&sc, 0..12);
        let pieces = [part(&sc, 5..9), part(&sc, 0..5), part(&sc, 9..12)];
        let decoded: Vec<Partial> =
            pieces.iter().map(|p| Partial::decode(&p.encode().expect("encode")).expect("decode")).collect();
        let merged = merge(&decoded).expect("merge");
        assert_eq!(merged.header.samples.as_prefix(), Some(12));
        assert_eq!(merged, whole);
        assert_eq!(merged.film.to_rgb(), whole.film.to_rgb());
    }

    #[test]
    fn every_corrupted_byte_is_detected() {
        let sc = scene();
        let bytes = part(&sc, 0..2).encode().expect("encode");
        let mut undetected = Vec::new();
        // Flip one bit at a spread of offsets across the header and payload.
        for k in 0..97 {
            let at = k * (bytes.len() - 1) / 96;
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            if let Ok(p) = Partial::decode(&b) {
                // Only bytes the decoder ignores may change (e.g. padding): the data must be equal.
                if p != Partial::decode(&bytes).expect("clean") {
                    undetected.push(at);
                }
            }
        }
        assert!(undetected.is_empty(), "corruptions decoded to different data at {undetected:?}");
        for cut in [bytes.len() / 3, bytes.len() - 1, 10] {
            assert!(Partial::decode(&bytes[..cut]).is_err(), "truncated at {cut}");
        }
    }

    #[test]
    fn checksum_catches_a_changed_payload() {
        let sc = scene();
        let p = part(&sc, 0..2);
        let mut q = p.clone();
        q.film.sum[5][1] += 1;
        assert_ne!(checksum(&p.header, &p.film), checksum(&q.header, &q.film));
        let mut h = p.header.clone();
        h.samples = SampleSet::from_range(0..3);
        assert_ne!(checksum(&p.header, &p.film), checksum(&h, &p.film));
    }

    #[test]
    fn merge_refuses_overlaps_and_mismatches() {
        let sc = scene();
        let (a, b) = (part(&sc, 0..4), part(&sc, 3..6));
        assert!(
            matches!(merge(&[a.clone(), b]), Err(MergeError::Overlap { file: 1, other: 0, range }) if range == (3..4))
        );
        let mut c = part(&sc, 4..6);
        c.header.settings.seed = 99;
        assert!(matches!(merge(&[a.clone(), c]), Err(MergeError::Mismatch { file: 1, .. })));
        let mut d = part(&sc, 4..6);
        d.header.scene_hash ^= 1;
        assert!(matches!(merge(&[a, d]), Err(MergeError::Mismatch { file: 1, .. })));
    }

    #[test]
    fn scene_hash_follows_content_not_formatting() {
        let hash = |s: &Scene| scene_hash(s, &RenderSettings::from_scene(s).photons);
        let a = scene();
        let reformatted = SCENE.replace("radius = 0.6", "radius   =   0.60   # comment");
        let b = Scene::from_toml(&reformatted, Path::new("elsewhere/x.toml"), &MeshCache::default()).expect("b");
        assert_eq!(hash(&a), hash(&b));
        let spp = SCENE.replace("height = 13", "height = 13\nspp = 3\nseed = 4");
        let c = Scene::from_toml(&spp, Path::new("c.toml"), &MeshCache::default()).expect("c");
        assert_eq!(hash(&a), hash(&c), "render defaults are recorded separately");
        let moved = SCENE.replace("radius = 0.6", "radius = 0.61");
        let d = Scene::from_toml(&moved, Path::new("d.toml"), &MeshCache::default()).expect("d");
        assert_ne!(hash(&a), hash(&d));
    }

    #[test]
    fn sample_sets_parse_union_and_find_gaps() {
        let s = SampleSet::parse("8..12,0..4").expect("parse");
        assert_eq!(s.to_string(), "0..4,8..12");
        assert_eq!(s.len(), 8);
        assert_eq!(s.gaps_below(16), vec![4..8, 12..16]);
        assert_eq!(s.union(&SampleSet::from_range(4..8)).as_prefix(), Some(12));
        assert!(SampleSet::parse("0..4,3..5").is_err());
        assert!(parse_range("4..4").is_err());
        assert!(parse_range("a..4").is_err());
        assert_eq!(parse_shutter("0.25..0.5"), Ok((0.25, 0.5)));
        assert!(parse_shutter("0.5..0.25").is_err());
        assert_eq!(format_shutter((0.1, 1.0)), "0.1..1.0");
    }
}
