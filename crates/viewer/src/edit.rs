//! The scene parameters behind the sliders: reading them from a built scene and writing them
//! into its description (which is then rebuilt and re-rendered).
//!
//! Every setter clamps to the slider's range and replaces non-finite input, so no slider
//! position can produce a description that fails to build or renders NaN.

use penumbra_core::scene::{LightDesc, MaterialDesc, ObjectDesc, Weight};
use penumbra_core::{Scene, SceneDesc};
use std::ops::RangeInclusive;

/// Largest Phong exponent on the gloss and translucency sliders; an absent N (a perfect mirror or
/// clear refraction) shows as this value.
pub const MAX_N: f32 = 1e6;

/// A scene parameter with a slider.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Param {
    /// Lens radius in world units.
    Aperture,
    /// Distance of the plane in focus along the view axis.
    FocusDistance,
    /// Phong exponent of the selected material's reflected lobe.
    GlossN,
    /// Phong exponent of the selected material's transmitted lobe.
    TranslucencyN,
    /// Selected light's centre, x.
    LightX,
    /// Selected light's centre, y.
    LightY,
    /// Selected light's centre, z.
    LightZ,
    /// Selected light's radius (0 = point light).
    LightRadius,
    /// Shutter interval length (only where something moves).
    Shutter,
    /// Lens by f-number (replaces the radius; the focal length follows the field of view).
    FNumber,
    /// Straight aperture blades (below 3: round).
    ApertureBlades,
    /// Rotation of a polygonal aperture, degrees.
    ApertureRotation,
    /// Selected light's power (watts), or the brightest channel of its surface radiance.
    LightPower,
    /// Index of refraction of the selected material.
    Ior,
}

impl Param {
    /// Every parameter, in the order of the controls panel.
    pub const ALL: [Self; 14] = [
        Self::Aperture,
        Self::FNumber,
        Self::ApertureBlades,
        Self::ApertureRotation,
        Self::FocusDistance,
        Self::GlossN,
        Self::TranslucencyN,
        Self::LightX,
        Self::LightY,
        Self::LightZ,
        Self::LightRadius,
        Self::LightPower,
        Self::Ior,
        Self::Shutter,
    ];

    /// Slider label (also the accessibility name the UI tests look for).
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Aperture => "Aperture",
            Self::FocusDistance => "Focus distance",
            Self::GlossN => "Gloss N",
            Self::TranslucencyN => "Translucency N",
            Self::LightX => "Light x",
            Self::LightY => "Light y",
            Self::LightZ => "Light z",
            Self::LightRadius => "Light radius",
            Self::Shutter => "Shutter",
            Self::FNumber => "f-number",
            Self::ApertureBlades => "Aperture blades",
            Self::ApertureRotation => "Blade rotation",
            Self::LightPower => "Light power",
            Self::Ior => "IOR",
        }
    }

    /// Key used in exported metadata.
    #[must_use]
    pub fn key(self) -> &'static str {
        match self {
            Self::Aperture => "aperture_radius",
            Self::FocusDistance => "focus_distance",
            Self::GlossN => "gloss_n",
            Self::TranslucencyN => "translucency_n",
            Self::LightX => "light_x",
            Self::LightY => "light_y",
            Self::LightZ => "light_z",
            Self::LightRadius => "light_radius",
            Self::Shutter => "shutter_length",
            Self::FNumber => "f_number",
            Self::ApertureBlades => "aperture_blades",
            Self::ApertureRotation => "aperture_rotation_deg",
            Self::LightPower => "light_power",
            Self::Ior => "ior",
        }
    }

    /// Slider range.
    #[must_use]
    pub fn range(self) -> RangeInclusive<f32> {
        match self {
            Self::Aperture => 0.0..=1.0,
            Self::FocusDistance => 0.05..=200.0,
            Self::GlossN | Self::TranslucencyN => 0.0..=MAX_N,
            Self::LightX | Self::LightY | Self::LightZ => -50.0..=50.0,
            Self::LightRadius => 0.0..=5.0,
            Self::Shutter => 0.0..=4.0,
            Self::FNumber => 0.1..=64.0,
            Self::ApertureBlades => 0.0..=12.0,
            Self::ApertureRotation => -180.0..=180.0,
            Self::LightPower => 0.0..=1e5,
            Self::Ior => 1.0..=3.0,
        }
    }

    /// Whether the slider is logarithmic.
    #[must_use]
    pub fn logarithmic(self) -> bool {
        matches!(self, Self::FocusDistance | Self::GlossN | Self::TranslucencyN | Self::FNumber | Self::LightPower)
    }

    /// Whether the slider takes whole numbers.
    #[must_use]
    pub fn integer(self) -> bool {
        self == Self::ApertureBlades
    }
}

/// What the material and light sliders apply to.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Selection {
    /// Material edited by the gloss and translucency sliders.
    pub material: Option<String>,
    /// Index of the light edited by the light sliders.
    pub light: usize,
}

impl Selection {
    /// The first material with a gloss or translucency lobe (else the first that reflects or
    /// transmits at all), and the first light.
    #[must_use]
    pub fn default_for(desc: &SceneDesc) -> Self {
        let lobed = desc.materials.iter().find(|(_, m)| m.gloss_n.is_some() || m.translucency_n.is_some());
        let any = desc.materials.iter().find(|(n, _)| reflects(desc, n) || transmits(desc, n));
        Self { material: lobed.or(any).map(|(n, _)| n.clone()), light: 0 }
    }

    /// Drops references that no longer exist in `desc`.
    pub fn fix(&mut self, desc: &SceneDesc) {
        if self.material.as_ref().is_none_or(|m| !desc.materials.contains_key(m)) {
            self.material = Self::default_for(desc).material;
        }
        if self.light >= desc.lights.len() {
            self.light = 0;
        }
    }
}

fn weight_nonzero(w: Option<Weight>) -> bool {
    w.is_some_and(|w| w.rgb().iter().any(|&c| c > 0.0))
}

/// Whether material `name` has a reflected ray.
#[must_use]
pub fn reflects(desc: &SceneDesc, name: &str) -> bool {
    desc.materials.get(name).is_some_and(|m| weight_nonzero(m.k_reflected))
}

/// Whether material `name` has a transmitted ray.
#[must_use]
pub fn transmits(desc: &SceneDesc, name: &str) -> bool {
    desc.materials.get(name).is_some_and(|m| weight_nonzero(m.k_transmitted))
}

/// Whether anything in the scene moves (the shutter slider only shows then).
#[must_use]
pub fn has_motion(desc: &SceneDesc) -> bool {
    desc.objects.iter().any(|o| {
        let v = match o {
            ObjectDesc::Sphere { velocity, .. }
            | ObjectDesc::Plane { velocity, .. }
            | ObjectDesc::Quad { velocity, .. }
            | ObjectDesc::Mesh { velocity, .. } => velocity,
        };
        v.is_some_and(|v| v.iter().any(|&c| c != 0.0))
    })
}

/// The current value of `p`, or `None` when it does not apply to this scene or selection.
#[must_use]
pub fn get(scene: &Scene, sel: &Selection, p: Param) -> Option<f32> {
    let desc = &scene.desc;
    let light = desc.lights.get(sel.light);
    let mat = sel.material.as_deref();
    match p {
        Param::Aperture => Some(scene.camera.aperture_radius),
        Param::FocusDistance => Some(scene.camera.focus_distance),
        Param::GlossN => {
            let m = mat.filter(|m| reflects(desc, m))?;
            Some(desc.materials[m].gloss_n.unwrap_or(MAX_N).min(MAX_N))
        }
        Param::TranslucencyN => {
            let m = mat.filter(|m| transmits(desc, m))?;
            Some(desc.materials[m].translucency_n.unwrap_or(MAX_N).min(MAX_N))
        }
        Param::LightX | Param::LightY | Param::LightZ => {
            let LightDesc::Sphere { center, .. } = light? else { return None };
            Some(center[axis(p)])
        }
        Param::LightRadius => {
            let LightDesc::Sphere { radius, .. } = light? else { return None };
            Some(*radius)
        }
        Param::Shutter => has_motion(desc).then_some(desc.camera.shutter_close - desc.camera.shutter_open),
        Param::FNumber => Some(match desc.camera.f_number {
            Some(f) => f,
            // A pinhole is the slowest lens on the slider.
            None if scene.camera.aperture_radius <= 0.0 => *Param::FNumber.range().end(),
            None => (focal_length(scene) / (2.0 * scene.camera.aperture_radius)).clamp(0.1, 64.0),
        }),
        Param::ApertureBlades => Some(desc.camera.aperture_blades.unwrap_or(0) as f32),
        Param::ApertureRotation => Some(desc.camera.aperture_rotation_deg.unwrap_or(0.0)),
        Param::LightPower => match light? {
            LightDesc::Sphere { power: Some(w), .. } => Some(*w),
            LightDesc::Sphere { radiance: Some(r), .. } => Some(r.iter().copied().fold(0.0, f32::max)),
            _ => None,
        },
        Param::Ior => {
            let m = mat.filter(|m| transmits(desc, m))?;
            Some(desc.materials[m].ior.unwrap_or(DEFAULT_IOR))
        }
    }
}

/// A colour of the scene with a picker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ColorParam {
    /// Selected light's colour (`color` of a light given by power; the chromaticity of one
    /// given by radiance, whose brightest channel stays).
    Light,
    /// Selected material's diffuse reflectance k_d.
    Diffuse,
    /// Selected material's reflected weight k_r.
    Reflected,
    /// Selected material's transmitted weight k_t.
    Transmitted,
}

impl ColorParam {
    /// Every colour, in the order of the controls panel.
    pub const ALL: [Self; 4] = [Self::Light, Self::Diffuse, Self::Reflected, Self::Transmitted];

    /// Label of the picker.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Light => "Light colour",
            Self::Diffuse => "Diffuse k_d",
            Self::Reflected => "Reflected k_r",
            Self::Transmitted => "Transmitted k_t",
        }
    }
}

/// The current colour, or `None` when it does not apply (no such light or material).
#[must_use]
pub fn get_color(desc: &SceneDesc, sel: &Selection, c: ColorParam) -> Option<[f32; 3]> {
    let mat = sel.material.as_ref().and_then(|m| desc.materials.get(m));
    match c {
        ColorParam::Light => match desc.lights.get(sel.light)? {
            LightDesc::Sphere { radiance: Some(r), .. } => {
                let max = r.iter().copied().fold(0.0, f32::max);
                Some(if max > 0.0 { r.map(|x| x / max) } else { [0.0; 3] })
            }
            LightDesc::Sphere { color, .. } => Some(color.unwrap_or([1.0; 3])),
            _ => None,
        },
        ColorParam::Diffuse => Some(mat?.diffuse.unwrap_or([0.0; 3])),
        ColorParam::Reflected => Some(mat?.k_reflected.map_or([0.0; 3], Weight::rgb)),
        ColorParam::Transmitted => Some(mat?.k_transmitted.map_or([0.0; 3], Weight::rgb)),
    }
}

/// Writes colour `rgb` (each channel clamped to [0, 1], non-finite ones 0) into `desc`.
/// Returns false when `c` does not apply.
pub fn set_color(desc: &mut SceneDesc, sel: &Selection, c: ColorParam, rgb: [f32; 3]) -> bool {
    let rgb = rgb.map(|x| if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 });
    // A grey weight stays a scalar, as a file would write it.
    let weight = if rgb[0] == rgb[1] && rgb[1] == rgb[2] { Weight::Scalar(rgb[0]) } else { Weight::Rgb(rgb) };
    match c {
        ColorParam::Light => match desc.lights.get_mut(sel.light) {
            Some(LightDesc::Sphere { radiance: Some(r), .. }) => {
                let max = r.iter().copied().fold(0.0, f32::max);
                *r = rgb.map(|x| x * max);
                true
            }
            Some(LightDesc::Sphere { color, .. }) => {
                *color = Some(rgb);
                true
            }
            _ => false,
        },
        ColorParam::Diffuse => material(desc, sel).map(|m| m.diffuse = Some(rgb)).is_some(),
        ColorParam::Reflected => material(desc, sel).map(|m| m.k_reflected = Some(weight)).is_some(),
        ColorParam::Transmitted => material(desc, sel).map(|m| m.k_transmitted = Some(weight)).is_some(),
    }
}

fn material<'a>(desc: &'a mut SceneDesc, sel: &Selection) -> Option<&'a mut MaterialDesc> {
    sel.material.as_ref().and_then(|m| desc.materials.get_mut(m))
}

/// Index of refraction of a material that does not give one (the scene format's default).
const DEFAULT_IOR: f32 = 1.5;

/// Focal length of the scene's lens in metres (as the scene format derives it for
/// `f_number`: a 24 mm-high film at the field of view).
fn focal_length(scene: &Scene) -> f32 {
    0.012 / scene.camera.tan_half_vfov
}

fn axis(p: Param) -> usize {
    match p {
        Param::LightX => 0,
        Param::LightY => 1,
        _ => 2,
    }
}

/// Smallest radius of a light given by surface radiance (a point light needs `power`).
const MIN_RADIANCE_LIGHT_RADIUS: f32 = 1e-3;

/// Writes `v` (clamped to the slider range) into `desc`. Returns false when `p` does not apply.
pub fn set(desc: &mut SceneDesc, sel: &Selection, p: Param, v: f32) -> bool {
    let r = p.range();
    let v = if v.is_finite() { v.clamp(*r.start(), *r.end()) } else { *r.start() };
    match p {
        Param::Aperture => {
            desc.camera.aperture_radius = Some(v);
            desc.camera.f_number = None;
        }
        Param::FocusDistance => desc.camera.focus_distance = Some(v),
        Param::GlossN | Param::TranslucencyN => {
            let Some(m) = sel.material.as_ref().and_then(|m| desc.materials.get_mut(m)) else {
                return false;
            };
            // The slider's top end is the sharp limit; N = 1e6 is indistinguishable from it.
            if p == Param::GlossN {
                m.gloss_n = Some(v);
            } else {
                m.translucency_n = Some(v);
            }
        }
        Param::LightX | Param::LightY | Param::LightZ | Param::LightRadius => {
            let Some(LightDesc::Sphere { center, radius, radiance, power, .. }) = desc.lights.get_mut(sel.light) else {
                return false;
            };
            if p == Param::LightRadius {
                let radiance_only = radiance.is_some() && power.is_none();
                *radius = if radiance_only { v.max(MIN_RADIANCE_LIGHT_RADIUS) } else { v };
            } else {
                center[axis(p)] = v;
            }
        }
        Param::Shutter => {
            if !has_motion(desc) {
                return false;
            }
            desc.camera.shutter_close = desc.camera.shutter_open + v;
        }
        Param::FNumber => {
            desc.camera.f_number = Some(v);
            desc.camera.aperture_radius = None;
        }
        Param::ApertureBlades => {
            let n = v.round() as u32;
            desc.camera.aperture_blades = (n >= 3).then_some(n);
        }
        Param::ApertureRotation => desc.camera.aperture_rotation_deg = Some(v),
        Param::LightPower => match desc.lights.get_mut(sel.light) {
            Some(LightDesc::Sphere { power: Some(w), .. }) => *w = v,
            Some(LightDesc::Sphere { radiance: Some(r), .. }) => {
                // Keeps the colour: scales every channel so the brightest is v.
                let max = r.iter().copied().fold(0.0, f32::max);
                *r = if max > 0.0 { r.map(|c| c * v / max) } else { [v; 3] };
            }
            _ => return false,
        },
        Param::Ior => {
            let Some(m) = sel.material.as_ref().and_then(|m| desc.materials.get_mut(m)) else {
                return false;
            };
            m.ior = Some(v);
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenes::BUILTIN;
    use penumbra_core::{MeshCache, RenderSettings, render_range};
    use std::path::Path;

    fn scene(i: usize) -> Scene {
        Scene::from_toml(BUILTIN[i].toml, Path::new(BUILTIN[i].file), &MeshCache::default()).unwrap()
    }

    #[test]
    fn get_reads_what_set_wrote() {
        let s = scene(0);
        let sel = Selection::default_for(&s.desc);
        assert_eq!(sel.material.as_deref(), Some("glassy"));
        for p in Param::ALL {
            let mut desc = s.desc.clone();
            let mid = (p.range().start() + p.range().end()) / 2.0;
            let applies = set(&mut desc, &sel, p, mid);
            let built = Scene::build(desc, &s.path, &MeshCache::default()).unwrap();
            assert_eq!(applies, get(&built, &sel, p).is_some(), "{p:?}");
            if applies {
                assert_eq!(get(&built, &sel, p), Some(mid), "{p:?}");
            }
        }
    }

    #[test]
    fn colours_round_trip_and_are_clamped() {
        let s = scene(0);
        let sel = Selection::default_for(&s.desc);
        for c in ColorParam::ALL {
            let mut desc = s.desc.clone();
            assert!(set_color(&mut desc, &sel, c, [0.25, f32::NAN, 7.0]), "{c:?}");
            Scene::build(desc.clone(), &s.path, &MeshCache::default()).unwrap();
            assert_eq!(get_color(&desc, &sel, c), Some([0.25, 0.0, 1.0]), "{c:?}");
        }
    }

    #[test]
    fn non_finite_input_is_clamped() {
        let s = scene(0);
        let sel = Selection::default_for(&s.desc);
        let mut desc = s.desc.clone();
        set(&mut desc, &sel, Param::FocusDistance, f32::NAN);
        set(&mut desc, &sel, Param::Aperture, f32::INFINITY);
        assert_eq!(desc.camera.focus_distance, Some(0.05));
        assert_eq!(desc.camera.aperture_radius, Some(0.0));
    }

    /// Every slider at its minimum and at its maximum builds and renders finite, non-negative
    /// pixels, in every assets scene.
    #[test]
    fn every_slider_extreme_renders_finite_pixels() {
        for (i, _) in BUILTIN.iter().enumerate() {
            let s = scene(i);
            let sel = Selection::default_for(&s.desc);
            for p in Param::ALL {
                for v in [*p.range().start(), *p.range().end()] {
                    let mut desc = s.desc.clone();
                    if !set(&mut desc, &sel, p, v) {
                        continue;
                    }
                    let built = Scene::build(desc, &s.path, &MeshCache::default())
                        .unwrap_or_else(|e| panic!("{} {p:?}={v}: {e}", BUILTIN[i].file));
                    let settings = RenderSettings { width: 24, height: 14, ..RenderSettings::from_scene(&built) };
                    let (film, stats) = render_range(&built, &settings, 0..2, 1, None);
                    let rgb = film.to_rgb();
                    assert!(
                        rgb.iter().all(|c| c.is_finite() && *c >= 0.0),
                        "{} {p:?}={v}: non-finite pixel",
                        BUILTIN[i].file
                    );
                    assert_eq!(stats.nonfinite_samples, 0, "{} {p:?}={v}", BUILTIN[i].file);
                }
            }
        }
    }
}
