//! The scene file as written by users: plain serde types mirroring `docs/scene-format.md`.
//!
//! Every table rejects unknown keys, so a typo is an error rather than a silent default.

use crate::sampling::SamplerKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Three numbers: a point, a direction or an RGB colour.
pub type V3 = [f32; 3];

/// A whole scene file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// Free-form name shown in the viewer and written into exports.
    #[serde(default)]
    pub name: Option<String>,
    /// Render defaults (overridable on the command line).
    #[serde(default)]
    pub render: RenderDesc,
    /// The camera.
    pub camera: CameraDesc,
    /// Radiance of rays that hit nothing; non-black backgrounds also light the scene.
    #[serde(default)]
    pub background: Option<V3>,
    /// An environment map (instead of `background`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub environment: Option<EnvironmentDesc>,
    /// Named materials.
    #[serde(default)]
    pub materials: std::collections::BTreeMap<String, MaterialDesc>,
    /// Geometry.
    #[serde(default)]
    pub objects: Vec<ObjectDesc>,
    /// Sphere and point lights.
    #[serde(default)]
    pub lights: Vec<LightDesc>,
    /// Named camera views (the viewer's bookmarks); rendering uses `camera` only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bookmarks: Vec<BookmarkDesc>,
}

/// `[[bookmarks]]`: a named camera, checked like `[camera]`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BookmarkDesc {
    /// Name shown in the viewer (not empty).
    pub name: String,
    /// The view.
    pub camera: CameraDesc,
}

/// Most blades of a polygonal aperture (beyond, it is a disk to the eye, and the disk is
/// exact).
pub const MAX_APERTURE_BLADES: u32 = 32;

/// `[environment]`: an equirectangular map of the radiance from far away.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentDesc {
    /// EXR (linear) or PNG/JPEG (sRGB) file, relative to the scene file's folder.
    pub file: String,
    /// Multiplies the map's radiance.
    #[serde(default)]
    pub scale: Option<f32>,
    /// Degrees the map is turned about +y.
    #[serde(default)]
    pub rotate: Option<f32>,
}

/// Which estimator computes pixel values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorKind {
    /// Cook's distributed ray tracing: direct light at diffuse surfaces, reflected and
    /// transmitted rays (sharp or sampled from the gloss and translucency lobes).
    #[default]
    Distributed,
    /// Unbiased path tracing with next-event estimation (the reference).
    Path,
    /// Distributed ray tracing plus photon-mapped caustics and indirect diffuse light
    /// (progressive photon mapping; see `docs/photon-mapping.md`).
    Photon,
}

impl IntegratorKind {
    /// Name used on the command line and in files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Distributed => "distributed",
            Self::Path => "path",
            Self::Photon => "photon",
        }
    }

    /// Every integrator, in the order the viewer lists them.
    pub const ALL: [IntegratorKind; 3] = [Self::Distributed, Self::Photon, Self::Path];

    /// Parses a name as written by [`IntegratorKind::name`] (and the alias `cook`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name.to_ascii_lowercase().as_str() {
            "distributed" | "cook" => Self::Distributed,
            "path" => Self::Path,
            "photon" | "ppm" => Self::Photon,
            _ => return None,
        })
    }
}

/// `[render]`: defaults for image size, sampling and integrator.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RenderDesc {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel for a finished render.
    pub spp: u32,
    /// Seed of every random number.
    pub seed: u64,
    /// Sample generator.
    pub sampler: SamplerKind,
    /// Maximum number of path segments (camera ray = 1).
    pub max_depth: u32,
    /// Estimator.
    pub integrator: IntegratorKind,
    /// Samples of each sphere light at the first diffuse vertex of a camera path (shadow-ray
    /// splitting); absent = chosen from the scene (see `Scene::auto_light_samples`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub light_samples: Option<u32>,
    /// Path tracer: at diffuse bounces, also sample directions towards mirror and glass
    /// spheres (mixture with the cosine lobe; unbiased), so caustics converge faster.
    #[serde(skip_serializing_if = "is_true")]
    pub specular_sampling: bool,
    /// Photons emitted per photon map (one map per sample index) with the `photon` integrator;
    /// absent = half the pixel count, within 16384..=262144.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub photons: Option<u32>,
    /// Initial photon lookup radius in world units; absent = 0.5 % of the scene's diagonal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub photon_radius: Option<f32>,
    /// Radius shrinking parameter α in (0, 1) of progressive photon mapping; absent = 2/3.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub photon_alpha: Option<f32>,
    /// Photon-map indirect diffuse light too (false: caustics only).
    #[serde(skip_serializing_if = "is_true")]
    pub photon_indirect: bool,
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's skip_serializing_if passes a reference
fn is_true(b: &bool) -> bool {
    *b
}

impl Default for RenderDesc {
    fn default() -> Self {
        Self {
            width: 640,
            height: 360,
            spp: 64,
            seed: 0,
            sampler: SamplerKind::default(),
            max_depth: 8,
            integrator: IntegratorKind::default(),
            light_samples: None,
            specular_sampling: true,
            photons: None,
            photon_radius: None,
            photon_alpha: None,
            photon_indirect: true,
        }
    }
}

/// `[camera]`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// Centre of the lens.
    pub position: V3,
    /// Point the camera looks at.
    pub look_at: V3,
    /// Up vector (default +y).
    #[serde(default = "default_up")]
    pub up: V3,
    /// Full vertical field of view in degrees.
    #[serde(default = "default_vfov")]
    pub vfov_deg: f32,
    /// Lens radius in world units (0 = pinhole). Exclusive with `f_number`.
    #[serde(default)]
    pub aperture_radius: Option<f32>,
    /// f-number; the lens radius is focal_length / (2 f_number), the focal length being that of
    /// a 24 mm-high film at this field of view, in metres (scene units taken as metres).
    #[serde(default)]
    pub f_number: Option<f32>,
    /// Distance of the plane in focus along the view axis (default: distance to `look_at`).
    #[serde(default)]
    pub focus_distance: Option<f32>,
    /// Straight aperture blades, 3 to [`MAX_APERTURE_BLADES`] (absent: a round aperture): a
    /// regular polygon inscribed in the lens circle, so bokeh is polygonal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aperture_blades: Option<u32>,
    /// Degrees from the camera's right to the first corner of a polygonal aperture.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aperture_rotation_deg: Option<f32>,
    /// Shutter opening time.
    #[serde(default)]
    pub shutter_open: f32,
    /// Shutter closing time (equal to `shutter_open` = no motion blur).
    #[serde(default)]
    pub shutter_close: f32,
}

fn default_up() -> V3 {
    [0.0, 1.0, 0.0]
}
fn default_vfov() -> f32 {
    40.0
}

/// A material: a sum of diffuse, reflected and transmitted parts, plus emission.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    /// Lambertian reflectance k_d (RGB in [0,1]).
    #[serde(default)]
    pub diffuse: Option<V3>,
    /// Weight of the reflected ray k_r (scalar or RGB).
    #[serde(default)]
    pub k_reflected: Option<Weight>,
    /// Gloss exponent N of the reflected lobe; absent = perfect mirror.
    #[serde(default, alias = "phong_n")]
    pub gloss_n: Option<f32>,
    /// Weight of the transmitted ray k_t (scalar or RGB).
    #[serde(default)]
    pub k_transmitted: Option<Weight>,
    /// Index of refraction of the inside (outside is 1).
    #[serde(default)]
    pub ior: Option<f32>,
    /// Translucency exponent N of the transmitted lobe; absent = clear refraction.
    #[serde(default)]
    pub translucency_n: Option<f32>,
    /// Scale k_r by the Fresnel reflectance and k_t by the transmittance (a real dielectric).
    #[serde(default)]
    pub fresnel: bool,
    /// Emitted radiance (seen by camera and reflected rays; does not light diffuse surfaces).
    #[serde(default)]
    pub emission: Option<V3>,
}

/// A scalar or RGB weight.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Weight {
    /// Same weight in every channel.
    Scalar(f32),
    /// Per-channel weight.
    Rgb(V3),
}

impl Weight {
    /// As RGB.
    #[must_use]
    pub fn rgb(self) -> V3 {
        match self {
            Self::Scalar(s) => [s; 3],
            Self::Rgb(c) => c,
        }
    }
}

/// A scale: one factor, or one per axis (negative factors mirror).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Scale {
    /// The same factor on every axis.
    Uniform(f32),
    /// Factors along x, y and z.
    Axes(V3),
}

/// A rotation.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged, deny_unknown_fields)]
pub enum Rotate {
    /// Degrees about x, then y, then z (fixed axes).
    Degrees(V3),
    /// A quaternion `[x, y, z, w]` (normalised when built).
    Quaternion([f32; 4]),
    /// Degrees about an axis.
    AxisAngle {
        /// The axis (need not be unit).
        axis: V3,
        /// Degrees, counter-clockwise looking down the axis.
        angle: f32,
    },
}

/// How mesh normals are shaded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalMode {
    /// Smooth if the OBJ has vertex normals, flat otherwise.
    #[default]
    Auto,
    /// Geometric face normals.
    Flat,
    /// Interpolated vertex normals (required in the file).
    Smooth,
}

/// One object.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObjectDesc {
    /// A sphere.
    Sphere {
        /// Centre at shutter time 0.
        center: V3,
        /// Radius (> 0).
        radius: f32,
        /// Material name.
        material: String,
        /// Velocity in world units per unit of shutter time.
        #[serde(default)]
        velocity: Option<V3>,
        /// Translation, applied last.
        #[serde(default)]
        translate: Option<V3>,
        /// Rotation, applied after scaling.
        #[serde(default)]
        rotate: Option<Rotate>,
        /// Scale, applied first (a sphere takes a uniform one).
        #[serde(default)]
        scale: Option<Scale>,
    },
    /// An infinite plane.
    Plane {
        /// A point on the plane.
        point: V3,
        /// Normal (need not be unit).
        normal: V3,
        /// Material name.
        material: String,
        /// Velocity.
        #[serde(default)]
        velocity: Option<V3>,
        /// Translation, applied last.
        #[serde(default)]
        translate: Option<V3>,
        /// Rotation, applied after scaling.
        #[serde(default)]
        rotate: Option<Rotate>,
        /// Scale, applied first (a sphere takes a uniform one).
        #[serde(default)]
        scale: Option<Scale>,
    },
    /// A parallelogram `corner + u·edge_u + v·edge_v`, u, v in [0,1].
    Quad {
        /// One corner.
        corner: V3,
        /// First edge.
        edge_u: V3,
        /// Second edge.
        edge_v: V3,
        /// Material name.
        material: String,
        /// Velocity.
        #[serde(default)]
        velocity: Option<V3>,
        /// Translation, applied last.
        #[serde(default)]
        translate: Option<V3>,
        /// Rotation, applied after scaling.
        #[serde(default)]
        rotate: Option<Rotate>,
        /// Scale, applied first (a sphere takes a uniform one).
        #[serde(default)]
        scale: Option<Scale>,
    },
    /// A triangle mesh from a Wavefront OBJ file.
    Mesh {
        /// Path, relative to the scene file's folder.
        file: String,
        /// Material name for every triangle; absent = the file's own materials (MTL), each
        /// replaced by a scene material of the same name if there is one.
        #[serde(default)]
        material: Option<String>,
        /// Normal shading.
        #[serde(default)]
        normals: NormalMode,
        /// Scale, applied first.
        #[serde(default)]
        scale: Option<Scale>,
        /// Rotation, applied after scaling.
        #[serde(default)]
        rotate: Option<Rotate>,
        /// Translation, applied last.
        #[serde(default)]
        translate: Option<V3>,
        /// Velocity.
        #[serde(default)]
        velocity: Option<V3>,
        /// Whether the file's own lights (glTF punctual lights) are added to the scene.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        file_lights: bool,
        /// Changes to the file's lights, by their names in the file.
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        lights: BTreeMap<String, FileLightEdit>,
        /// The file's camera (a name, or an index in its camera list) as the scene's, placed
        /// with the object; `[camera]` then gives only the lens and shutter. Taken when the
        /// scene is built (the built scene's description has it in `[camera]`, this unset).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        camera: Option<String>,
    },
}

/// A change to one light of a model file (`[objects.lights.NAME]`): its kind, place and
/// direction stay the file's.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FileLightEdit {
    /// Multiplies its intensity (irradiance for a directional light); >= 0.
    #[serde(default)]
    pub scale: Option<f32>,
    /// Multiplies its colour (linear RGB, each >= 0).
    #[serde(default)]
    pub color: Option<V3>,
    /// False leaves it out.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub enabled: bool,
}

fn yes() -> bool {
    true
}

/// One light. Light kinds grow (area and environment lights): outside this crate, code that
/// edits one kind must let the others be.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
#[non_exhaustive]
pub enum LightDesc {
    /// A sphere light (radius 0 = point light).
    Sphere {
        /// Centre.
        center: V3,
        /// Radius (>= 0; 0 is a point light).
        #[serde(default)]
        radius: f32,
        /// Emitted radiance of the surface, W·m⁻²·sr⁻¹ per channel (sphere lights only).
        #[serde(default)]
        radiance: Option<V3>,
        /// Colour multiplied by `power` (default white).
        #[serde(default)]
        color: Option<V3>,
        /// Total emitted power in watts per channel (times `color`).
        #[serde(default)]
        power: Option<f32>,
    },
}
