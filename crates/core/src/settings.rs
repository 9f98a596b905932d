//! Render settings: everything besides the scene that decides an image.
//!
//! The scene file's `[render]` table ([`RenderDesc`]) is the editable form: the command line and
//! the viewer change a copy of it, and [`RenderSettings::resolve`] turns it into the one
//! validated struct every render, partial header and benchmark key uses. The limits are the
//! named constants below; [`RenderSettings::validate`] names the offending key, which the
//! scene loader turns into `render.KEY` with a line number and the CLI into `--key`.

use crate::sampling::SamplerKind;
use crate::scene::{IntegratorKind, RenderDesc, Scene};
use std::fmt;

/// Largest width or height.
pub const MAX_SIDE: u32 = 16384;
/// Largest image rendered (8K UHD is 33.2 Mpx): the film needs about 100 bytes per pixel.
pub const MAX_PIXELS: u64 = 1 << 25;
/// Most path segments.
pub const MAX_DEPTH: u32 = 64;
/// Most samples per area light at a camera path's first diffuse vertex.
pub const MAX_LIGHT_SAMPLES: u32 = 256;
/// Largest photon count per map (2^26 photons are about 2.7 GB).
pub const MAX_PHOTONS: u32 = 1 << 26;

/// Everything besides the scene that determines an image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Seed.
    pub seed: u64,
    /// Sample generator.
    pub sampler: SamplerKind,
    /// Maximum path segments.
    pub max_depth: u32,
    /// Estimator.
    pub integrator: IntegratorKind,
    /// Samples of each area light at the first diffuse vertex of every camera path.
    pub light_samples: u32,
    /// Path tracer: aim diffuse bounces at mirror and glass spheres too (caustics).
    pub specular_sampling: bool,
    /// Photon integrator: the photon maps.
    pub photons: PhotonSettings,
}

/// How the photon integrator builds its maps (`None`: the default derived from the scene).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhotonSettings {
    /// Photons emitted per map (one map per sample index).
    pub count: Option<u32>,
    /// Lookup radius of map 0 in world units.
    pub radius: Option<f32>,
    /// Radius shrinking parameter α in (0, 1).
    pub alpha: Option<f32>,
    /// Map indirect diffuse light too, not only caustics.
    pub indirect: bool,
}

/// A setting out of range: its `[render]` key and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SettingError {
    /// The `[render]` key (`max_depth`); the command-line option is `--max-depth`.
    pub key: &'static str,
    /// What is wrong, e.g. "must be in 1..=64, got 0".
    pub message: String,
}

impl SettingError {
    fn new(key: &'static str, message: String) -> Self {
        Self { key, message }
    }

    /// The command-line option of the key.
    #[must_use]
    pub fn option(&self) -> String {
        format!("--{}", self.key.replace('_', "-"))
    }
}

impl fmt::Display for SettingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

impl std::error::Error for SettingError {}

impl RenderSettings {
    /// The settings of a scene's own `[render]` table.
    #[must_use]
    pub fn from_scene(scene: &Scene) -> Self {
        Self::resolve(&scene.desc.render, scene)
    }

    /// The settings of `r` (a scene's `[render]` table, maybe edited) for `scene`, whose
    /// content decides the automatic light sample count.
    #[must_use]
    pub fn resolve(r: &RenderDesc, scene: &Scene) -> Self {
        Self::with_light_samples(r, r.light_samples.unwrap_or_else(|| scene.auto_light_samples(r.integrator)))
    }

    /// The settings of `r` with `light_samples` where it says "automatic".
    #[must_use]
    pub fn with_light_samples(r: &RenderDesc, light_samples: u32) -> Self {
        Self {
            width: r.width,
            height: r.height,
            seed: r.seed,
            sampler: r.sampler,
            max_depth: r.max_depth,
            integrator: r.integrator,
            light_samples: r.light_samples.unwrap_or(light_samples),
            specular_sampling: r.specular_sampling,
            photons: PhotonSettings {
                count: r.photons,
                radius: r.photon_radius,
                alpha: r.photon_alpha,
                indirect: r.photon_indirect,
            },
        }
    }

    /// Checks every setting against its limit; the error names the first bad key.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (key, side) in [("width", self.width), ("height", self.height)] {
            if !(1..=MAX_SIDE).contains(&side) {
                return Err(SettingError::new(key, format!("must be in 1..={MAX_SIDE}, got {side}")));
            }
        }
        let px = u64::from(self.width) * u64::from(self.height);
        if px > MAX_PIXELS {
            return Err(SettingError::new(
                "width",
                format!("{}x{} pixels is more than the {MAX_PIXELS} supported", self.width, self.height),
            ));
        }
        if !(1..=MAX_DEPTH).contains(&self.max_depth) {
            return Err(SettingError::new("max_depth", format!("must be in 1..={MAX_DEPTH}, got {}", self.max_depth)));
        }
        if !(1..=MAX_LIGHT_SAMPLES).contains(&self.light_samples) {
            return Err(SettingError::new(
                "light_samples",
                format!("must be in 1..={MAX_LIGHT_SAMPLES}, got {}", self.light_samples),
            ));
        }
        self.photons.validate()
    }

    /// The settings a partial's header records, as (`[render]` key, value) in header order.
    /// (Photon options are recorded through the scene hash; see
    /// [`crate::partial::scene_hash`].)
    #[must_use]
    pub fn header_fields(&self) -> [(&'static str, String); 8] {
        [
            ("width", self.width.to_string()),
            ("height", self.height.to_string()),
            ("seed", self.seed.to_string()),
            ("sampler", self.sampler.name().to_string()),
            ("integrator", self.integrator.name().to_string()),
            ("max_depth", self.max_depth.to_string()),
            ("light_samples", self.light_samples.to_string()),
            ("specular_sampling", self.specular_sampling.to_string()),
        ]
    }

    /// Settings from header fields (`get(key)`, keys as in [`RenderSettings::header_fields`]);
    /// the error is the key whose value is missing or unreadable, and that value. Photon
    /// options take their defaults.
    pub fn from_header_fields<'a>(
        get: impl Fn(&str) -> Option<&'a str>,
    ) -> Result<Self, (&'static str, Option<&'a str>)> {
        fn parse<'a, T: std::str::FromStr>(
            get: &impl Fn(&str) -> Option<&'a str>,
            key: &'static str,
        ) -> Result<T, (&'static str, Option<&'a str>)> {
            let v = get(key).ok_or((key, None))?;
            v.parse().map_err(|_| (key, Some(v)))
        }
        let named = |key: &'static str| get(key).ok_or((key, None));
        let sampler = named("sampler")?;
        let integrator = named("integrator")?;
        Ok(Self {
            width: parse(&get, "width")?,
            height: parse(&get, "height")?,
            seed: parse(&get, "seed")?,
            sampler: SamplerKind::from_name(sampler).ok_or(("sampler", Some(sampler)))?,
            max_depth: parse(&get, "max_depth")?,
            integrator: IntegratorKind::from_name(integrator).ok_or(("integrator", Some(integrator)))?,
            light_samples: parse(&get, "light_samples")?,
            specular_sampling: parse(&get, "specular_sampling")?,
            photons: PhotonSettings::default(),
        })
    }

    /// Metadata of an image rendered with these settings: the software, the scene's name, the
    /// samples per pixel, seed, sampler and integrator, and a shutter given on the command
    /// line. Renders, merges and viewer exports all start with these keys.
    #[must_use]
    pub fn image_metadata(&self, scene_name: &str, spp: u32, shutter: Option<(f32, f32)>) -> Vec<(String, String)> {
        let mut m = vec![
            ("Software".into(), format!("Penumbra {}", env!("CARGO_PKG_VERSION"))),
            ("penumbra.scene".into(), scene_name.to_string()),
            ("penumbra.spp".into(), spp.to_string()),
            ("penumbra.seed".into(), self.seed.to_string()),
            ("penumbra.sampler".into(), self.sampler.name().into()),
            ("penumbra.integrator".into(), self.integrator.name().into()),
        ];
        if let Some(sh) = shutter {
            m.push(("penumbra.shutter".into(), format_shutter(sh)));
        }
        m
    }

    /// The first header field in which `self` and `other` differ, as "key other vs self".
    #[must_use]
    pub fn mismatch(&self, other: &Self) -> Option<String> {
        if (self.width, self.height) != (other.width, other.height) {
            return Some(format!("resolution {}x{} vs {}x{}", other.width, other.height, self.width, self.height));
        }
        self.header_fields()
            .into_iter()
            .zip(other.header_fields())
            .find(|(a, b)| a.1 != b.1)
            .map(|((key, a), (_, b))| format!("{key} {b} vs {a}"))
    }
}

/// Parses a shutter interval `OPEN..CLOSE` (finite, OPEN <= CLOSE).
pub fn parse_shutter(text: &str) -> Result<(f32, f32), String> {
    let (a, b) = text.split_once("..").ok_or_else(|| format!("`{text}` is not a shutter interval OPEN..CLOSE"))?;
    let a: f32 = a.trim().parse().map_err(|_| format!("`{text}`: `{a}` is not a number"))?;
    let b: f32 = b.trim().parse().map_err(|_| format!("`{text}`: `{b}` is not a number"))?;
    if !a.is_finite() || !b.is_finite() || b < a {
        return Err(format!("`{text}`: need finite OPEN <= CLOSE"));
    }
    Ok((a, b))
}

/// Formats a shutter interval as `OPEN..CLOSE` (shortest round-trip decimals).
#[must_use]
pub fn format_shutter(s: (f32, f32)) -> String {
    format!("{:?}..{:?}", s.0, s.1)
}

impl Default for PhotonSettings {
    /// Counts and radii derived from the scene, α = 2/3, indirect light on.
    fn default() -> Self {
        Self { count: None, radius: None, alpha: None, indirect: true }
    }
}

impl PhotonSettings {
    /// Checks the photon options; the error names the `[render]` key.
    pub fn validate(&self) -> Result<(), SettingError> {
        if let Some(n) = self.count
            && n > MAX_PHOTONS
        {
            return Err(SettingError::new("photons", format!("must be at most {MAX_PHOTONS}, got {n}")));
        }
        if let Some(r) = self.radius {
            if !r.is_finite() {
                return Err(SettingError::new("photon_radius", format!("must be a finite number, got {r}")));
            }
            if r <= 0.0 {
                return Err(SettingError::new("photon_radius", format!("must be > 0, got {r}")));
            }
        }
        if let Some(a) = self.alpha
            && !(a > 0.0 && a < 1.0)
        {
            return Err(SettingError::new("photon_alpha", format!("must be in (0, 1), got {a}")));
        }
        Ok(())
    }
}
