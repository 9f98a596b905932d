//! Importer for the renderer-neutral `peers-scene/1` JSON format of `shared/peers` (the scenes
//! Penumbra is compared with Mitsuba 3 on).
//!
//! The format's conventions are Penumbra's own, so the mapping is one to one:
//!
//! | peers-scene/1 | Penumbra |
//! |---|---|
//! | camera `vfov_deg` (full vertical), `aperture_radius`, `focus_distance` (planar) | same fields |
//! | `diffuse {albedo}` | `diffuse = albedo` |
//! | `mirror` | `k_reflected = 1` (no gloss = ideal mirror) |
//! | `dielectric {ior}` | `k_reflected = 1, k_transmitted = 1, ior, fresnel = true` |
//! | `sphere`, `quad {corner, edge_u, edge_v}`, `mesh {file, normals = "flat"}` | same objects |
//! | sphere light `radiance` (one-sided outward, black surface) | sphere light `radiance` |
//! | integrator `direct` / `path`, `max_depth` in segments | `distributed` / `path`, same depth |
//!
//! `direct` maps to `distributed`: for a scene without glossy or translucent materials (none
//! exist in the format) Penumbra's distributed estimator is exactly the peers `direct` one
//! (specular chains, then next-event estimation at the first diffuse hit).

use super::desc::{
    CameraDesc, IntegratorKind, LightDesc, MaterialDesc, NormalMode, ObjectDesc, RenderDesc, SceneDesc, V3, Weight,
};
use super::error::{Location, SceneError};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The format tag every peers scene carries.
pub const FORMAT: &str = "peers-scene/1";

/// A `peers-scene/1` file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeersScene {
    /// Must be `peers-scene/1`.
    pub format: String,
    /// Scene name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Image size.
    pub image: PeersImage,
    /// Camera.
    pub camera: PeersCamera,
    /// Estimator.
    pub integrator: PeersIntegrator,
    /// Named materials.
    pub materials: BTreeMap<String, PeersMaterial>,
    /// Geometry.
    pub objects: Vec<PeersObject>,
    /// Lights.
    pub lights: Vec<PeersLight>,
}

/// `image`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeersImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// `camera`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeersCamera {
    /// Lens centre.
    pub position: V3,
    /// Target point.
    pub look_at: V3,
    /// Up vector.
    pub up: V3,
    /// Full vertical field of view in degrees.
    pub vfov_deg: f32,
    /// Lens radius (0 = pinhole).
    #[serde(default)]
    pub aperture_radius: f32,
    /// Depth of the focal plane along the view axis (required with a lens).
    #[serde(default)]
    pub focus_distance: Option<f32>,
}

/// `integrator`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeersIntegrator {
    /// `direct` or `path`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Maximum path segments.
    pub max_depth: u32,
}

/// A material.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum PeersMaterial {
    /// Lambertian.
    Diffuse {
        /// Albedo in [0, 1].
        albedo: V3,
    },
    /// Ideal mirror, reflectance 1.
    Mirror,
    /// Smooth dielectric, outside ior 1.
    Dielectric {
        /// Inside index of refraction.
        ior: f32,
    },
}

/// An object.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum PeersObject {
    /// Sphere.
    Sphere {
        /// Centre.
        center: V3,
        /// Radius.
        radius: f32,
        /// Material name.
        material: String,
    },
    /// Parallelogram.
    Quad {
        /// Corner.
        corner: V3,
        /// First edge.
        edge_u: V3,
        /// Second edge.
        edge_v: V3,
        /// Material name.
        material: String,
    },
    /// OBJ mesh in world coordinates.
    Mesh {
        /// Path relative to the JSON file's folder.
        file: String,
        /// Only `flat` is defined.
        #[serde(default)]
        normals: Option<String>,
        /// Material name.
        material: String,
    },
}

/// A light.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum PeersLight {
    /// Sphere light of constant outward radiance.
    Sphere {
        /// Centre.
        center: V3,
        /// Radius.
        radius: f32,
        /// Radiance, W·m⁻²·sr⁻¹ per channel.
        radiance: V3,
    },
}

fn err(path: &Path, field: Option<&str>, message: impl Into<String>) -> SceneError {
    SceneError { file: path.to_path_buf(), location: None, field: field.map(str::to_string), message: message.into() }
}

/// Parses peers JSON text; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<PeersScene, SceneError> {
    serde_json::from_str::<PeersScene>(text).map_err(|e| {
        // serde_json reports 1-based line and column.
        let location = (e.line() > 0).then(|| Location { line: e.line(), column: e.column() });
        SceneError { file: path.to_path_buf(), location, field: None, message: e.to_string() }
    })
}

impl PeersScene {
    /// Converts to a Penumbra scene description. Mesh paths stay relative to the JSON's folder
    /// (build the scene with the JSON's path, or use [`PeersScene::to_desc_rebased`]).
    pub fn to_desc(&self, path: &Path) -> Result<SceneDesc, SceneError> {
        if self.format != FORMAT {
            return Err(err(path, Some("format"), format!("expected `{FORMAT}`, got `{}`", self.format)));
        }
        let c = &self.camera;
        if c.aperture_radius > 0.0 && c.focus_distance.is_none() {
            return Err(err(path, Some("camera.focus_distance"), "required when aperture_radius > 0"));
        }
        let camera = CameraDesc {
            position: c.position,
            look_at: c.look_at,
            up: c.up,
            vfov_deg: c.vfov_deg,
            aperture_radius: Some(c.aperture_radius),
            f_number: None,
            focus_distance: c.focus_distance,
            aperture_blades: None,
            aperture_rotation_deg: None,
            shutter_open: 0.0,
            shutter_close: 0.0,
        };
        let integrator = match self.integrator.kind.as_str() {
            "direct" => IntegratorKind::Distributed,
            "path" => IntegratorKind::Path,
            k => {
                return Err(err(path, Some("integrator.type"), format!("expected `direct` or `path`, got `{k}`")));
            }
        };
        let render = RenderDesc {
            width: self.image.width,
            height: self.image.height,
            max_depth: self.integrator.max_depth,
            integrator,
            ..RenderDesc::default()
        };
        let materials = self
            .materials
            .iter()
            .map(|(name, m)| {
                let d = match *m {
                    PeersMaterial::Diffuse { albedo } => MaterialDesc { diffuse: Some(albedo), ..Default::default() },
                    PeersMaterial::Mirror => {
                        MaterialDesc { k_reflected: Some(Weight::Scalar(1.0)), ..Default::default() }
                    }
                    PeersMaterial::Dielectric { ior } => MaterialDesc {
                        k_reflected: Some(Weight::Scalar(1.0)),
                        k_transmitted: Some(Weight::Scalar(1.0)),
                        ior: Some(ior),
                        fresnel: true,
                        ..Default::default()
                    },
                };
                (name.clone(), d)
            })
            .collect();
        let mut objects = Vec::new();
        for (i, o) in self.objects.iter().enumerate() {
            objects.push(match o {
                PeersObject::Sphere { center, radius, material } => ObjectDesc::Sphere {
                    center: *center,
                    radius: *radius,
                    material: material.clone(),
                    velocity: None,
                    translate: None,
                    rotate: None,
                    scale: None,
                },
                PeersObject::Quad { corner, edge_u, edge_v, material } => ObjectDesc::Quad {
                    corner: *corner,
                    edge_u: *edge_u,
                    edge_v: *edge_v,
                    material: material.clone(),
                    velocity: None,
                    translate: None,
                    rotate: None,
                    scale: None,
                },
                PeersObject::Mesh { file, normals, material } => {
                    if let Some(n) = normals.as_deref().filter(|n| *n != "flat") {
                        return Err(err(
                            path,
                            Some(&format!("objects[{i}].normals")),
                            format!("only `flat` is defined, got `{n}`"),
                        ));
                    }
                    ObjectDesc::Mesh {
                        file: file.clone(),
                        material: Some(material.clone()),
                        normals: NormalMode::Flat,
                        scale: None,
                        rotate: None,
                        translate: None,
                        velocity: None,
                        file_lights: true,
                        lights: std::collections::BTreeMap::new(),
                        camera: None,
                    }
                }
            });
        }
        let lights = self
            .lights
            .iter()
            .map(|PeersLight::Sphere { center, radius, radiance }| LightDesc::Sphere {
                center: *center,
                radius: *radius,
                radiance: Some(*radiance),
                color: None,
                power: None,
            })
            .collect();
        Ok(SceneDesc {
            name: Some(self.name.clone()),
            render,
            camera,
            background: None,
            environment: None,
            materials,
            objects,
            lights,
            bookmarks: Vec::new(),
        })
    }

    /// Like [`PeersScene::to_desc`], with mesh paths rewritten to be valid from `out_dir`
    /// (absolute when no relative path exists), for writing the scene as TOML elsewhere.
    pub fn to_desc_rebased(&self, path: &Path, out_dir: &Path) -> Result<SceneDesc, SceneError> {
        let mut desc = self.to_desc(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        for o in &mut desc.objects {
            if let ObjectDesc::Mesh { file, .. } = o {
                let full = base.join(&*file);
                let full = full.canonicalize().unwrap_or(full);
                let out = out_dir.canonicalize().unwrap_or_else(|_| out_dir.to_path_buf());
                *file = relative_path(&full, &out).unwrap_or(full).to_string_lossy().into_owned();
            }
        }
        Ok(desc)
    }
}

/// `target` relative to directory `from` (both absolute), e.g. `../meshes/a.obj`.
fn relative_path(target: &Path, from: &Path) -> Option<std::path::PathBuf> {
    if !target.is_absolute() || !from.is_absolute() {
        return None;
    }
    let t: Vec<_> = target.components().collect();
    let f: Vec<_> = from.components().collect();
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut out = std::path::PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    Some(out)
}

/// Reads a peers JSON file and converts it to a scene description.
pub fn load_desc(path: &Path) -> Result<SceneDesc, SceneError> {
    let text = crate::fsio::read_text_bounded(path, crate::fsio::MAX_SCENE_BYTES, "a scene")
        .map_err(|e| err(path, None, format!("cannot read scene file: {e}")))?;
    parse(&text, path)?.to_desc(path)
}

/// `e` with its field named as the peers file names it: the scene is checked as a Penumbra
/// description, whose names differ from the JSON's for the image size, the depth and the
/// albedo.
#[must_use]
pub fn in_peers_terms(mut e: SceneError) -> SceneError {
    e.field = e.field.map(|f| peers_field(&f));
    e
}

fn peers_field(field: &str) -> String {
    const RENAMED: [(&str, &str); 3] = [
        ("render.width", "image.width"),
        ("render.height", "image.height"),
        ("render.max_depth", "integrator.max_depth"),
    ];
    for (ours, theirs) in RENAMED {
        if let Some(rest) = field.strip_prefix(ours) {
            return format!("{theirs}{rest}");
        }
    }
    match field.strip_prefix("materials.").and_then(|m| m.strip_suffix(".diffuse")) {
        Some(name) => format!("materials.{name}.albedo"),
        None => field.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &str = r#"{
 "format": "peers-scene/1", "name": "t",
 "image": {"width": 32, "height": 24},
 "camera": {"position": [0, 2.5, 7], "look_at": [0, 0.6, 0], "up": [0, 1, 0], "vfov_deg": 45.0,
            "aperture_radius": 0.1, "focus_distance": 4.0},
 "integrator": {"type": "direct", "max_depth": 8},
 "materials": {"g": {"type": "diffuse", "albedo": [0.75, 0.75, 0.75]},
               "m": {"type": "mirror"}, "d": {"type": "dielectric", "ior": 1.5}},
 "objects": [{"type": "sphere", "center": [0, 0.7, 0], "radius": 0.7, "material": "d"},
             {"type": "quad", "corner": [-15, 0, 15], "edge_u": [30, 0, 0], "edge_v": [0, 0, -30], "material": "g"}],
 "lights": [{"type": "sphere", "center": [1.5, 4.5, 1.0], "radius": 0.8, "radiance": [12, 12, 12]}]
}"#;

    #[test]
    fn converts_every_field() {
        let d = parse(P, Path::new("t.json")).unwrap().to_desc(Path::new("t.json")).unwrap();
        assert_eq!((d.render.width, d.render.height, d.render.max_depth), (32, 24, 8));
        assert_eq!(d.render.integrator, IntegratorKind::Distributed);
        assert_eq!(d.camera.aperture_radius, Some(0.1));
        assert_eq!(d.camera.focus_distance, Some(4.0));
        let glass = &d.materials["d"];
        assert!(glass.fresnel && glass.ior == Some(1.5));
        assert_eq!(d.materials["m"].k_reflected, Some(Weight::Scalar(1.0)));
        assert!(matches!(d.lights[0], LightDesc::Sphere { radiance: Some([12.0, 12.0, 12.0]), .. }));
    }

    #[test]
    fn rejects_unknown_fields_and_formats() {
        let bad = P.replace("\"vfov_deg\"", "\"fov\": 3, \"vfov_deg\"");
        let e = parse(&bad, Path::new("t.json")).unwrap_err();
        assert!(e.to_string().contains("unknown field"), "{e}");
        let bad = P.replace("peers-scene/1", "peers-scene/2");
        let e = parse(&bad, Path::new("t.json")).unwrap().to_desc(Path::new("t.json")).unwrap_err();
        assert!(e.to_string().contains("format"), "{e}");
    }

    #[test]
    fn errors_name_the_fields_of_the_json_file() {
        let dir = std::env::temp_dir().join(format!("penumbra-peers-fields-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (from, to, field) in [
            ("\"width\": 32", "\"width\": 0", "image.width"),
            ("\"max_depth\": 8", "\"max_depth\": 0", "integrator.max_depth"),
            ("\"albedo\": [0.75, 0.75, 0.75]", "\"albedo\": [-1, 0.75, 0.75]", "materials.g.albedo"),
            ("\"radius\": 0.7", "\"radius\": -0.7", "objects[0].radius"),
        ] {
            assert!(P.contains(from), "{from}");
            let path = dir.join("scene.json");
            std::fs::write(&path, P.replace(from, to)).unwrap();
            let e = crate::scene::Scene::load(&path).err().expect("an invalid scene loads");
            assert_eq!(e.field.as_deref(), Some(field), "{e}");
            assert!(e.to_string().contains("scene.json"), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn relative_paths() {
        let r = relative_path(Path::new("/a/b/m/x.obj"), Path::new("/a/c")).unwrap();
        assert_eq!(r, Path::new("../b/m/x.obj"));
    }
}
