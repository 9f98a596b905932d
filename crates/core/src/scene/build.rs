//! Parsing, validation and building of render-ready scenes.

use super::asset::{FileAlpha, FileLight, FileLightKind, FileMaterial, LoadedMesh, MeshCache};
use super::desc::{
    CameraDesc, IntegratorKind, LightDesc, MAX_APERTURE_BLADES, MaterialDesc, NormalMode, ObjectDesc, Rotate, Scale,
    SceneDesc, V3,
};
use super::error::{SceneError, location_of};
use super::spans::{Step, path_at, path_string, span_of};
use super::transform::Transform;
use crate::accel::{Accel, AlphaCut, Blas, Hit, Instance, NormalMap, Owner, Plane, Primitive};
use crate::bsdf::{Reflection, Transmission};
use crate::camera::Camera;
use crate::fsio::{MAX_SCENE_BYTES, read_text_bounded};
use crate::interaction::Ray;
use crate::lens_outline::LensOutline;
use crate::light::LightSelection;
use crate::light::{
    DirectionalLight, EmitTriangle, EnvironmentLight, Light, MeshLight, PointLight, SphereLight, SpotLight,
};
use crate::light_silhouette::Silhouette;
use crate::material::{Material, Pbr};
use crate::settings::RenderSettings;
use crate::shape::Shape;
use crate::texture::Texture;
use glam::Affine3A;
use glam::Vec3A;
use std::borrow::Cow;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What a scene uses, decided once at build time; the integrator skips everything else.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneFeatures {
    /// The camera has a lens (draws lens samples).
    pub thin_lens: bool,
    /// Something moves and the shutter is open (draws time samples).
    pub motion: bool,
    /// There are triangles.
    pub triangles: bool,
    /// Some light has a radius (draws cone samples).
    pub area_lights: bool,
    /// Some material has a gloss or translucency lobe and some light is a point (delta)
    /// light, which such lobes see only by evaluating their density towards it.
    pub lobes_see_delta_lights: bool,
    /// The background is not black and lights diffuse surfaces.
    pub environment: bool,
    /// Some material has a texture, some emissive surface is also a light, or an environment
    /// map surrounds the scene: hits and escaping rays look these up (integrators are
    /// specialised on it, so that scenes without them pay nothing).
    pub hit_lookups: bool,
}

/// Largest sphere and sphere light radius accepted: r² must stay inside `f32` (a sphere of
/// radius 1e20 vanished), and at 1e5 the intersection of a unit-scale scene is still good to
/// about 1e-3 (`|o - c|² - r²` loses digits as r grows).
pub const MAX_RADIUS: f32 = 1e5;

/// Largest focus distance accepted: the focus point's squared distance must stay inside `f32`
/// (at 1e20 every camera ray was lost); `tests/extremes.rs` renders at this limit.
pub const MAX_FOCUS_DISTANCE: f32 = 1e12;

/// Smallest non-zero sphere light radius (0 is a point light): the radiance of a light of
/// given power grows as 1/r², and the square of the cone's angle as r²; at r = 1e-19 both left
/// `f32` and 76 % of the image was black. `tests/extremes.rs` renders at this limit.
pub const MIN_LIGHT_RADIUS: f32 = 1e-9;

/// Most objects the path tracer's caustic connections aim at (the first ones in the scene).
pub const MAX_CAUSTIC_TARGETS: usize = 8;

/// A render-ready scene.
pub struct Scene {
    /// The description it was built from (edited by the viewer, saved back to files).
    pub desc: SceneDesc,
    /// Where it came from (for relative paths and error messages).
    pub path: PathBuf,
    /// The camera.
    pub camera: Camera,
    /// Materials, by index.
    pub materials: Vec<Material>,
    /// Lights.
    pub lights: Vec<Light>,
    /// Geometry.
    pub accel: Accel,
    /// Background radiance.
    pub background: Vec3A,
    /// What the scene uses.
    pub features: SceneFeatures,
    /// Bounding spheres (centre, radius) of the static mirror and clear glass objects (spheres,
    /// quads, meshes placed once), in the scene's order: the path tracer's caustic connections
    /// aim at them (light focused through them makes caustics).
    pub caustic_targets: Vec<(Vec3A, f32)>,
    /// Textures of the materials, shared with the cache (empty without textured models).
    pub textures: Vec<Arc<Texture>>,
    /// glTF parameters of the materials mapped per hit (`Material::pbr`), empty without
    /// metallic-roughness or transmission textures.
    pub pbr: Vec<Pbr>,
    /// What building decided on its own (defaults, fallbacks of model files), for the log.
    pub notes: Vec<String>,
    /// Per material, the index of the mesh light made of its emitting triangles, or
    /// `u32::MAX`: rays that hit such a triangle weigh its emission against light sampling.
    pub emitter_of: Vec<u32>,
    /// The index of the environment map's light, if the scene has one (it replaces the
    /// background for rays that escape).
    pub environment: Option<u32>,
    /// The sphere lights whose direct views through the lens are also sampled from the light
    /// ([`crate::lens_light`]); empty for a pinhole.
    pub lens_lights: Vec<u32>,
    /// The sphere lights whose outlines a pinhole sees, as ellipses on the image plane: pixels
    /// they cross subtract them as a control variate ([`crate::light_silhouette`]).
    pub silhouettes: Vec<Silhouette>,
    /// Sphere lights in the frame seen through the lens near focus, with nothing between them
    /// and the lens: their outlines per lens point as a control variate
    /// ([`crate::lens_outline`]); these are not among `lens_lights`.
    pub lens_outlines: Vec<LensOutline>,
    /// With more than [`crate::light::MANY_LIGHTS`] lights, what diffuse hits choose among
    /// them by (`None`: every light is sampled).
    pub light_selection: Option<LightSelection>,
    /// Files read besides the scene and its mesh files (MTL, textures, glTF buffers,
    /// environment maps): their contents are part of the scene's hash too.
    pub dependencies: Vec<PathBuf>,
}

impl Scene {
    /// Samples per sphere light at the first diffuse vertex of a camera path when the scene
    /// does not say, for `integrator`: splitting pays where a shadow ray costs much less than
    /// a camera sample and direct light makes most of the noise. 4, with a flat loop or a BVH
    /// (under a BVH too a shadow ray costs well below a camera sample: on 5120-triangle meshes
    /// four beat two by 11-46 % in time to 1 %), halved with three or more sphere lights; 1
    /// without sphere lights (point lights are exact with one) and for the path tracer, whose
    /// noise is mostly indirect light.
    /// Measured in `docs/benchmarks.md` §2a and, for meshes under a BVH, §2n.
    #[must_use]
    pub fn auto_light_samples(&self, integrator: IntegratorKind) -> u32 {
        let spheres = self.lights.iter().filter(|l| !l.is_delta()).count();
        if spheres == 0 || integrator == IntegratorKind::Path {
            return 1;
        }
        if spheres >= 3 { 2 } else { 4 }
    }

    /// Material `m` where `ray` hit `hit`: the material itself, or for textured materials a
    /// copy with its textures looked up at the hit's texture coordinates.
    #[inline]
    #[must_use]
    pub fn material_at(&self, m: u32, hit: &Hit, ray: &Ray) -> Cow<'_, Material> {
        let mat = &self.materials[m as usize];
        if !mat.is_textured() {
            return Cow::Borrowed(mat);
        }
        let (uv, color) = self.accel.surface_at(hit.prim, ray);
        let mut out = *mat;
        if let Some(t) = mat.diffuse_texture {
            out.kd *= self.textures[t as usize].sample(uv);
        }
        if mat.vertex_colors {
            out.kd *= color;
        }
        if let Some(t) = mat.emission_texture {
            out.emission *= self.textures[t as usize].sample(uv);
        }
        if let Some(p) = mat.pbr {
            let p = &self.pbr[p as usize];
            let tex = |t: Option<u32>| t.map_or(Vec3A::ONE, |t| self.textures[t as usize].sample(uv));
            let mr = tex(p.metallic_roughness_texture);
            let base = if mat.vertex_colors { tex(p.base_texture) * color } else { tex(p.base_texture) };
            let l = p.lobes(base, mr.z, mr.y, tex(p.transmission_texture).x);
            out.kd = l.kd;
            out.kr = l.kr;
            out.reflection = Reflection::from_exponent(l.gloss_n);
            out.kt = l.kt;
            out.transmission = Transmission::from_exponent(l.translucency_n);
        }
        Cow::Owned(out)
    }

    /// Samples per sphere light for `integrator`: the scene's `[render] light_samples`, else
    /// [`Scene::auto_light_samples`].
    #[must_use]
    pub fn light_samples(&self, integrator: IntegratorKind) -> u32 {
        self.desc.render.light_samples.unwrap_or_else(|| self.auto_light_samples(integrator))
    }
}

struct Ctx<'a> {
    file: &'a Path,
    text: Option<&'a str>,
}

impl Ctx<'_> {
    fn err(&self, path: &[Step], message: impl Into<String>) -> SceneError {
        let location = self.text.and_then(|t| span_of(t, path).map(|s| location_of(t, s.start)));
        SceneError {
            file: self.file.to_path_buf(),
            location,
            field: (!path.is_empty()).then(|| path_string(path)),
            message: message.into(),
        }
    }
}

fn key(k: &str) -> Step {
    Step::Key(k.to_string())
}

fn at(base: &[Step], k: &str) -> Vec<Step> {
    let mut p = base.to_vec();
    p.push(key(k));
    p
}

impl Scene {
    /// Loads and builds a scene file (TOML, or peers JSON).
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::load_with(path, &MeshCache::default())
    }

    /// Loads a scene file, reusing meshes from `cache`: TOML, `peers-scene/1` JSON when the
    /// name ends in `.json` (see [`super::peers`]), or a model (`.obj`, `.gltf`, `.glb`) as a
    /// scene of its own with default camera and light where it has none ([`Scene::notes`]).
    pub fn load_with(path: &Path, cache: &MeshCache) -> Result<Self, SceneError> {
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
            return Self::build(super::peers::load_desc(path)?, path, cache).map_err(super::peers::in_peers_terms);
        }
        if super::asset::is_model(path) {
            return Self::load_model(path, cache, None);
        }
        let text = read_text_bounded(path, MAX_SCENE_BYTES, "a scene").map_err(|e| SceneError {
            file: path.to_path_buf(),
            location: None,
            field: None,
            message: format!("cannot read scene file: {e}"),
        })?;
        Self::from_toml(&text, path, cache)
    }

    /// A model file (`.obj`, `.gltf`, `.glb`) as a scene of its own, seen through its camera
    /// `camera` (a name, or an index among its cameras; `None`: the first), with defaults
    /// where the file has no camera or lights (see [`Scene::notes`]).
    pub fn load_model(path: &Path, cache: &MeshCache, camera: Option<&str>) -> Result<Self, SceneError> {
        let err = |message| SceneError { file: path.to_path_buf(), location: None, field: None, message };
        let mesh = cache.load(path).map_err(err)?;
        let (desc, mut notes) = super::asset::model_scene_desc(path, &mesh, camera).map_err(err)?;
        let mut scene = Self::build(desc, path, cache)?;
        notes.append(&mut scene.notes);
        scene.notes = notes;
        Ok(scene)
    }

    /// Parses TOML text; `path` names it in errors and anchors relative mesh paths.
    pub fn from_toml(text: &str, path: &Path, cache: &MeshCache) -> Result<Self, SceneError> {
        let desc = parse_toml(text, path)?;
        Self::build_inner(desc, path, Some(text), cache)
    }

    /// Builds a scene from a description (errors carry field paths but no line numbers).
    pub fn build(desc: SceneDesc, path: &Path, cache: &MeshCache) -> Result<Self, SceneError> {
        Self::build_inner(desc, path, None, cache)
    }

    fn build_inner(
        mut desc: SceneDesc,
        path: &Path,
        text: Option<&str>,
        cache: &MeshCache,
    ) -> Result<Self, SceneError> {
        let ctx = Ctx { file: path, text };
        let camera_note = model_camera(&ctx, &mut desc, cache)?;
        if let Some(name) = &desc.name
            && let Some(c) = name.chars().find(|c| c.is_control())
        {
            return Err(
                ctx.err(&[key("name")], format!("must be one line of text without control characters, got {c:?}"))
            );
        }
        validate_render(&ctx, &desc)?;
        let camera = build_camera(&ctx, &[key("camera")], &desc.camera)?;
        for (i, b) in desc.bookmarks.iter().enumerate() {
            let p = [key("bookmarks"), Step::Index(i)];
            if b.name.trim().is_empty() {
                return Err(ctx.err(&at(&p, "name"), "must not be empty"));
            }
            build_camera(&ctx, &at(&p, "camera"), &b.camera)?;
        }
        let mut names = HashMap::new();
        let mut materials = Vec::new();
        for (name, m) in &desc.materials {
            let p = vec![key("materials"), key(name)];
            names.insert(name.clone(), materials.len() as u32);
            materials.push(build_material(&ctx, &p, m)?);
        }
        let background = match desc.background {
            Some(b) => color(&ctx, &[key("background")], b)?,
            None => Vec3A::ZERO,
        };
        let mut prims = Vec::new();
        let mut planes = Vec::new();
        let mut normals = Vec::new();
        let mut corners = Corners::default();
        let mut textures = Vec::new();
        let mut pbr = Vec::new();
        let mut notes: Vec<String> = camera_note.into_iter().collect();
        let mut file_lights_placed = Vec::new();
        let mut dependencies = Vec::new();
        // Meshes placed more than once (same file, material and normals) become instances.
        let mut placements: HashMap<(String, Option<String>, NormalMode), usize> = HashMap::new();
        for o in &desc.objects {
            if let ObjectDesc::Mesh { file, material, normals, .. } = o {
                *placements.entry((file.clone(), material.clone(), *normals)).or_default() += 1;
            }
        }
        let mut blas_of = HashMap::new();
        let mut shared_blas = HashMap::new();
        let (mut blases, mut instances) = (Vec::new(), Vec::new());
        let base_dir = path.parent().unwrap_or(Path::new("."));
        let moving_possible = camera.shutter_close > camera.shutter_open;
        let mut moving = false;
        let mut caustic_targets = Vec::new();
        for (i, o) in desc.objects.iter().enumerate() {
            let first_prim = prims.len();
            let p = vec![key("objects"), Step::Index(i)];
            let mat_of = |name: &String| {
                names.get(name).copied().ok_or_else(|| {
                    let known: Vec<_> = desc.materials.keys().map(String::as_str).collect();
                    ctx.err(
                        &at(&p, "material"),
                        format!(
                            "unknown material `{name}` (defined: {})",
                            if known.is_empty() { "none".into() } else { known.join(", ") }
                        ),
                    )
                })
            };
            let vel = |v: &Option<V3>| -> Result<Vec3A, SceneError> {
                v.map_or(Ok(Vec3A::ZERO), |v| vector(&ctx, &at(&p, "velocity"), v))
            };
            match o {
                ObjectDesc::Sphere { center, radius, material, velocity, translate, rotate, scale } => {
                    let xf = transform_of(&ctx, &p, *translate, rotate.as_ref(), *scale)?;
                    let center = xf.point(vector(&ctx, &at(&p, "center"), *center)?);
                    let k = xf
                        .uniform_scale()
                        .ok_or_else(|| ctx.err(&at(&p, "scale"), "a sphere takes a uniform scale"))?;
                    let radius =
                        at_most(&ctx, &at(&p, "radius"), positive(&ctx, &at(&p, "radius"), *radius)? * k, MAX_RADIUS)?;
                    let velocity = vel(velocity)?;
                    moving |= velocity != Vec3A::ZERO;
                    prims.push(Primitive {
                        shape: Shape::Sphere { center, radius },
                        velocity,
                        owner: Owner::Surface(mat_of(material)?),
                    });
                }
                ObjectDesc::Plane { point, normal, material, velocity, translate, rotate, scale } => {
                    let xf = transform_of(&ctx, &p, *translate, rotate.as_ref(), *scale)?;
                    let point = xf.point(vector(&ctx, &at(&p, "point"), *point)?);
                    let normal = xf
                        .normal(vector(&ctx, &at(&p, "normal"), *normal)?)
                        .try_normalize()
                        .ok_or_else(|| ctx.err(&at(&p, "normal"), "normal must not be zero"))?;
                    let velocity = vel(velocity)?;
                    moving |= velocity != Vec3A::ZERO;
                    planes.push(Plane { point, normal, velocity, material: mat_of(material)? });
                }
                ObjectDesc::Quad { corner, edge_u, edge_v, material, velocity, translate, rotate, scale } => {
                    let xf = transform_of(&ctx, &p, *translate, rotate.as_ref(), *scale)?;
                    let corner = xf.point(vector(&ctx, &at(&p, "corner"), *corner)?);
                    let mut edge_u = xf.vector(vector(&ctx, &at(&p, "edge_u"), *edge_u)?);
                    let mut edge_v = xf.vector(vector(&ctx, &at(&p, "edge_v"), *edge_v)?);
                    if xf.mirrors() {
                        // Same parallelogram, winding (so the outside) kept.
                        std::mem::swap(&mut edge_u, &mut edge_v);
                    }
                    let normal = edge_u.cross(edge_v).try_normalize().ok_or_else(|| {
                        ctx.err(&at(&p, "edge_v"), "edges are parallel or zero: the quad has no area")
                    })?;
                    let velocity = vel(velocity)?;
                    moving |= velocity != Vec3A::ZERO;
                    prims.push(Primitive {
                        shape: Shape::Quad { corner, edge_u, edge_v, normal },
                        velocity,
                        owner: Owner::Surface(mat_of(material)?),
                    });
                }
                ObjectDesc::Mesh {
                    file,
                    material,
                    normals: mode,
                    scale,
                    rotate,
                    translate,
                    velocity,
                    file_lights,
                    lights: edits,
                    camera: _,
                } => {
                    let xf = transform_of(&ctx, &p, *translate, rotate.as_ref(), *scale)?;
                    let fixed = material.as_ref().map(mat_of).transpose()?;
                    let velocity = vel(velocity)?;
                    moving |= velocity != Vec3A::ZERO;
                    let mesh = cache.load(&base_dir.join(file)).map_err(|m| ctx.err(&at(&p, "file"), m))?;
                    notes.extend(mesh.warnings.iter().cloned());
                    dependencies.extend(mesh.dependencies.iter().cloned());
                    let smooth = match mode {
                        NormalMode::Flat => false,
                        NormalMode::Auto => mesh.normals.is_some(),
                        NormalMode::Smooth => {
                            if mesh.normals.is_none() && mesh.shared.iter().all(|m| m.geometry.normals.is_none()) {
                                return Err(ctx.err(
                                    &at(&p, "normals"),
                                    format!("`smooth` needs vertex normals, and `{file}` has none"),
                                ));
                            }
                            true
                        }
                    };
                    let key = (file.clone(), material.clone(), *mode);
                    // Cut-outs and normal maps are applied in a mesh's own BVH: a model with some
                    // is an instance even when placed once, so other scenes pay nothing for them.
                    let cut_out = fixed.is_none() && mesh.materials.iter().any(FileMaterial::has_mesh_detail);
                    let placed_once = placements.get(&key).is_none_or(|&n| n < 2) && !cut_out;
                    let known = blas_of.get(&key).copied();
                    let slots = match (fixed, known) {
                        (_, Some(_)) => Vec::new(),
                        (Some(m), None) => vec![m; mesh.materials.len() + 1],
                        (None, None) => file_material_slots(
                            &ctx,
                            &at(&p, "file"),
                            &mesh,
                            &names,
                            (&mut materials, &mut textures, &mut pbr),
                        )?,
                    };
                    let file_materials = fixed.is_none();
                    if placed_once {
                        let materials = &mesh.materials;
                        MeshGeometry {
                            mesh: &mesh,
                            materials,
                            xf: &xf,
                            smooth,
                            velocity,
                            slots: &slots,
                            file_materials,
                        }
                        .add(&mut prims, &mut normals, &mut corners);
                    } else {
                        // Placed more than once: stored once in object space, placed by instances.
                        let b = known.unwrap_or_else(|| {
                            let identity = Transform::default();
                            let blas = MeshGeometry {
                                mesh: &mesh,
                                materials: &mesh.materials,
                                xf: &identity,
                                smooth,
                                velocity: Vec3A::ZERO,
                                slots: &slots,
                                file_materials,
                            }
                            .blas(if cut_out {
                                mesh_detail(&mesh, &slots)
                            } else {
                                Default::default()
                            });
                            blases.push(blas);
                            blas_of.insert(key.clone(), blases.len() as u32 - 1);
                            blases.len() as u32 - 1
                        });
                        if let Some(prim) = place(&blases[b as usize], b, &xf, velocity, &mut instances) {
                            prims.push(prim);
                        }
                    }
                    // Meshes the file places more than once: stored once, placed by instances.
                    for (k, part) in mesh.shared.iter().enumerate() {
                        let b = match shared_blas.get(&(key.clone(), k)) {
                            Some(&b) => b,
                            None => {
                                let blas = MeshGeometry {
                                    mesh: &part.geometry,
                                    materials: &mesh.materials,
                                    xf: &Transform::default(),
                                    smooth: *mode != NormalMode::Flat && part.geometry.normals.is_some(),
                                    velocity: Vec3A::ZERO,
                                    slots: &slots,
                                    file_materials,
                                }
                                .blas(if cut_out {
                                    mesh_detail(&mesh, &slots)
                                } else {
                                    Default::default()
                                });
                                blases.push(blas);
                                shared_blas.insert((key.clone(), k), blases.len() as u32 - 1);
                                blases.len() as u32 - 1
                            }
                        };
                        for node in &part.placements {
                            let placed = xf.after(node);
                            if let Some(prim) = place(&blases[b as usize], b, &placed, velocity, &mut instances) {
                                prims.push(prim);
                            }
                        }
                    }
                    for name in edits.keys() {
                        if !mesh.lights.iter().any(|l| &l.name == name) {
                            let known: Vec<_> = mesh.lights.iter().map(|l| format!("`{}`", l.name)).collect();
                            return Err(ctx.err(
                                &at(&at(&p, "lights"), name),
                                format!(
                                    "`{file}` has no light `{name}` (its lights: {})",
                                    if known.is_empty() { "none".into() } else { known.join(", ") }
                                ),
                            ));
                        }
                    }
                    if *file_lights {
                        for l in &mesh.lights {
                            let mut placed = place_light(l, &xf);
                            if let Some(e) = edits.get(&l.name) {
                                let q = at(&at(&p, "lights"), &l.name);
                                if !e.enabled {
                                    continue;
                                }
                                let k = e.scale.map_or(Ok(1.0), |s| non_negative(&ctx, &at(&q, "scale"), s))?;
                                let tint = e.color.map_or(Ok(Vec3A::ONE), |c| color(&ctx, &at(&q, "color"), c))?;
                                placed.intensity *= tint * k;
                            }
                            file_lights_placed.push(placed);
                        }
                    }
                }
            }
            // In the scene's order, so that how the BVH orders primitives never changes an image.
            if caustic_targets.len() < MAX_CAUSTIC_TARGETS
                && let Some(target) = caustic_target(&prims[first_prim..], &materials)
            {
                caustic_targets.push(target);
            }
        }
        let mut lights = Vec::new();
        let mut black = None;
        for (i, l) in desc.lights.iter().enumerate() {
            let p = vec![key("lights"), Step::Index(i)];
            let light = build_light(&ctx, &p, l)?;
            if light.power().max_element() <= 0.0 {
                // A light of zero radiance lights nothing: no shadow ray is aimed at it, and
                // a sphere stays in the scene as the opaque black surface it is.
                notes.push(format!("lights[{i}] emits nothing: it is not sampled as a light"));
                if let Some(shape) = light.shape() {
                    let m = match black {
                        Some(m) => m,
                        None => {
                            materials.push(build_material(&ctx, &p, &MaterialDesc::default())?);
                            *black.insert(materials.len() as u32 - 1)
                        }
                    };
                    prims.push(Primitive { shape, velocity: Vec3A::ZERO, owner: Owner::Surface(m) });
                }
                continue;
            }
            if let Some(shape) = light.shape() {
                prims.push(Primitive { shape, velocity: Vec3A::ZERO, owner: Owner::Light(lights.len() as u32) });
            }
            lights.push(light);
        }
        let sphere = bounding_sphere(&prims, &camera);
        lights.extend(file_lights_placed.into_iter().map(|l| l.light(sphere)));
        let environment = match &desc.environment {
            None => None,
            Some(e) => {
                let p = [key("environment")];
                if desc.background.is_some() {
                    return Err(ctx.err(&p, "give `background` or `[environment]`, not both"));
                }
                let img = cache.linear_image(&base_dir.join(&e.file)).map_err(|m| ctx.err(&at(&p, "file"), m))?;
                dependencies.push(base_dir.join(&e.file));
                let scale = e.scale.map_or(Ok(1.0), |s| non_negative(&ctx, &at(&p, "scale"), s))?;
                let rotate = e.rotate.map_or(Ok(0.0), |r| finite(&ctx, &at(&p, "rotate"), r))?;
                let env = EnvironmentLight::new(img.width as usize, img.height as usize, &img.rgb, scale, rotate);
                match env {
                    Some(env) => {
                        lights.push(Light::Environment(env.around(sphere.0, sphere.1)));
                        Some(lights.len() as u32 - 1)
                    }
                    None => {
                        notes.push(format!("environment `{}` is black: it lights nothing", e.file));
                        None
                    }
                }
            }
        };
        let mut emitter_of = vec![u32::MAX; materials.len()];
        for (m, light) in
            emitting_meshes(&prims, &materials, &textures, &corners.uvs, (&blases, &instances), &mut notes)
        {
            emitter_of[m as usize] = lights.len() as u32;
            lights.push(Light::Mesh(light));
        }
        let motion = moving && moving_possible;
        let (t0, t1) = if motion {
            (camera.shutter_open, camera.shutter_close)
        } else {
            (camera.shutter_open, camera.shutter_open)
        };
        let (uvs, colors) = corners.into_parts();
        let accel =
            Accel::build(prims, planes, normals, t0, t1).with_corners(uvs, colors).with_instances(blases, instances);
        let features = SceneFeatures {
            thin_lens: camera.has_lens(),
            motion,
            triangles: accel.has_triangles(),
            area_lights: lights.iter().any(|l| !l.is_delta()),
            lobes_see_delta_lights: materials.iter().any(Material::has_lobe_density)
                && lights.iter().any(Light::is_delta),
            environment: background.max_element() > 0.0,
            hit_lookups: materials.iter().any(Material::is_textured)
                || emitter_of.iter().any(|&l| l != u32::MAX)
                || environment.is_some(),
        };
        let lens_outlines = crate::lens_outline::candidates(&camera, &lights, accel.primitives(), accel.planes());
        let mut lens_lights = crate::lens_light::candidates(&camera, &lights);
        lens_lights.retain(|&i| lens_outlines.iter().all(|o| o.light != i));
        let silhouettes = crate::light_silhouette::candidates(&camera, &lights, accel.primitives());
        let light_selection = LightSelection::new(&lights);
        Ok(Self {
            desc,
            path: path.to_path_buf(),
            camera,
            materials,
            lights,
            accel,
            background,
            features,
            caustic_targets,
            textures,
            pbr,
            notes,
            emitter_of,
            environment,
            lens_lights,
            silhouettes,
            lens_outlines,
            light_selection,
            dependencies,
        })
    }

    /// Rebuilds after the description was edited (the viewer's sliders).
    pub fn rebuild(&self, desc: SceneDesc, cache: &MeshCache) -> Result<Self, SceneError> {
        Self::build(desc, &self.path, cache)
    }

    /// Every file the scene was read from: the scene file and the meshes it loads (what no
    /// output of a command may overwrite).
    #[must_use]
    pub fn input_files(&self) -> Vec<PathBuf> {
        let base = self.path.parent().unwrap_or(Path::new("."));
        let meshes = self.desc.objects.iter().filter_map(|o| match o {
            ObjectDesc::Mesh { file, .. } => Some(base.join(file)),
            _ => None,
        });
        std::iter::once(self.path.clone()).chain(meshes).collect()
    }

    /// The scene's display name.
    #[must_use]
    pub fn name(&self) -> String {
        self.desc.name.clone().unwrap_or_else(|| {
            self.path.file_stem().map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned())
        })
    }
}

/// The camera of a model a `mesh` object names (`camera = NAME|INDEX`) made the scene's:
/// written into `desc.camera` (its lens and shutter kept) and the object's key cleared, so the
/// built scene's description is an ordinary one (the viewer edits and saves its camera). A
/// note says which it is.
fn model_camera(ctx: &Ctx<'_>, desc: &mut SceneDesc, cache: &MeshCache) -> Result<Option<String>, SceneError> {
    let mut chosen = None;
    for (i, o) in desc.objects.iter().enumerate() {
        if let ObjectDesc::Mesh { camera: Some(_), .. } = o {
            if chosen.is_some() {
                return Err(ctx.err(
                    &[key("objects"), Step::Index(i), key("camera")],
                    "only one object may give the scene's camera",
                ));
            }
            chosen = Some(i);
        }
    }
    let Some(i) = chosen else { return Ok(None) };
    let p = [key("objects"), Step::Index(i)];
    let ObjectDesc::Mesh { file, camera, translate, rotate, scale, .. } = &mut desc.objects[i] else { unreachable!() };
    let Some(sel) = camera.take() else { return Ok(None) };
    let xf = transform_of(ctx, &p, *translate, rotate.as_ref(), *scale)?;
    let base_dir = ctx.file.parent().unwrap_or(Path::new("."));
    let mesh = cache.load(&base_dir.join(&*file)).map_err(|m| ctx.err(&at(&p, "file"), m))?;
    let c = mesh.camera(&sel).map_err(|m| ctx.err(&at(&p, "camera"), format!("`{file}`: {m}")))?;
    let (lo, hi) = mesh.bounds();
    let (center, radius) = if lo.is_finite() && hi.is_finite() {
        ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1e-3))
    } else {
        (c.position + c.forward, 1.0)
    };
    c.place(&xf, xf.point(center), radius, &mut desc.camera);
    Ok(Some(format!("camera `{}` of `{file}`", c.name)))
}

/// TOML text in which a `mesh` object that names the scene's camera may leave out `[camera]`
/// or its `position` and `look_at`: placeholders, which the model's camera replaces, are
/// added (at the end, or right after the `[camera]` line), with the offset and length of the
/// insertion so errors still point into the original text.
fn with_camera_placeholders(text: &str) -> Option<(String, usize, usize)> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let names_one = table.get("objects")?.as_array()?.iter().any(|o| o.get("camera").is_some());
    if !names_one {
        return None;
    }
    let place = "position = [0, 0, 0]\n";
    let look = "look_at = [0, 0, -1]\n";
    match table.get("camera").and_then(toml::Value::as_table) {
        None => {
            let add = format!("\n[camera]\n{place}{look}");
            Some((format!("{text}{add}"), text.len(), add.len()))
        }
        Some(c) => {
            let add = format!(
                "{}{}",
                if c.contains_key("position") { "" } else { place },
                if c.contains_key("look_at") { "" } else { look }
            );
            if add.is_empty() {
                return None;
            }
            let mut at = 0;
            let header = text.split_inclusive('\n').find_map(|line| {
                at += line.len();
                let bare = line.split('#').next().unwrap_or("").trim();
                (bare == "[camera]").then_some(at)
            })?;
            let mut out = text[..header].to_string();
            let add = if text[..header].ends_with('\n') { add } else { format!("\n{add}") };
            out.push_str(&add);
            out.push_str(&text[header..]);
            Some((out, header, add.len()))
        }
    }
}

/// Deserialises TOML with errors that name the file, line, column and field.
pub fn parse_toml(text: &str, path: &Path) -> Result<SceneDesc, SceneError> {
    match with_camera_placeholders(text) {
        None => parse_spanned(text, text, path, |s| s),
        Some((filled, at, len)) => {
            parse_spanned(&filled, text, path, |s| if s >= at + len { s - len } else { s.min(at) })
        }
    }
}

/// Deserialises `parsed`, a copy of `text` with an insertion, reporting errors in `text` at
/// the offsets `back` maps them to.
fn parse_spanned(
    parsed: &str,
    text: &str,
    path: &Path,
    back: impl Fn(usize) -> usize,
) -> Result<SceneDesc, SceneError> {
    toml::from_str::<SceneDesc>(parsed).map_err(|e| {
        let span = e.span().map(|s| back(s.start)..back(s.end));
        let mut location = span.as_ref().map(|s| location_of(text, s.start));
        let mut field_path = span.as_ref().map(|s| path_at(text, s.start)).unwrap_or_default();
        // Internally tagged tables (objects, lights) report the whole table: point at the
        // offending key itself.
        if let Some(name) = e.message().strip_prefix("unknown field `").and_then(|m| m.split('`').next()) {
            let mut p = field_path.clone();
            p.push(Step::Key(name.to_string()));
            if let Some(span) = span_of(text, &p) {
                location = Some(location_of(text, span.start));
                field_path = p;
            }
        }
        SceneError {
            file: path.to_path_buf(),
            location,
            field: (!field_path.is_empty()).then(|| path_string(&field_path)),
            message: e.message().trim().to_string(),
        }
    })
}

/// Scene material indices of a model's materials, in its order, and one more for triangles
/// without one (the default grey diffuse): a scene material of the same name replaces a file
/// material; the others are built from the file, textures included.
fn file_material_slots(
    ctx: &Ctx<'_>,
    p: &[Step],
    mesh: &LoadedMesh,
    names: &HashMap<String, u32>,
    (materials, textures, pbr): (&mut Vec<Material>, &mut Vec<Arc<Texture>>, &mut Vec<Pbr>),
) -> Result<Vec<u32>, SceneError> {
    let mut slots = Vec::with_capacity(mesh.materials.len() + 1);
    let mut texture_index = |t: Option<usize>| -> Option<u32> {
        let t = &mesh.textures[t?];
        Some(match textures.iter().position(|u| Arc::ptr_eq(u, t)) {
            Some(i) => i as u32,
            None => {
                textures.push(t.clone());
                textures.len() as u32 - 1
            }
        })
    };
    for fm in &mesh.materials {
        if let Some(&i) = names.get(&fm.name) {
            slots.push(i);
            continue;
        }
        let mut m = build_material(ctx, p, &fm.desc)
            .map_err(|e| ctx.err(p, format!("material `{}`: {}", fm.name, e.message)))?;
        m.diffuse_texture = texture_index(fm.diffuse_texture);
        m.emission_texture = texture_index(fm.emission_texture);
        m.vertex_colors = fm.vertex_colors;
        if let Some(p) = &fm.pbr {
            let mut remap = |t: Option<u32>| texture_index(t.map(|t| t as usize));
            pbr.push(Pbr {
                base_texture: remap(p.base_texture),
                metallic_roughness_texture: remap(p.metallic_roughness_texture),
                transmission_texture: remap(p.transmission_texture),
                ..*p
            });
            m.pbr = Some(pbr.len() as u32 - 1);
        }
        slots.push(materials.len() as u32);
        materials.push(m);
    }
    slots.push(materials.len() as u32);
    let grey = MaterialDesc { diffuse: Some([0.8; 3]), ..MaterialDesc::default() };
    materials.push(build_material(ctx, p, &grey)?);
    Ok(slots)
}

/// The emitting triangles of each emissive material as one mesh light (materials in index
/// order). Spheres, quads and planes with emission stay lit only by what sees them, as do
/// moving triangles (a light is sampled where it is at time 0), with a note.
fn emitting_meshes(
    prims: &[Primitive],
    materials: &[Material],
    textures: &[Arc<Texture>],
    uvs: &[glam::Vec2],
    (blases, instances): (&[Blas], &[Instance]),
    notes: &mut Vec<String>,
) -> Vec<(u32, MeshLight)> {
    let mut tris: Vec<Vec<EmitTriangle>> = vec![Vec::new(); materials.len()];
    // Cut-outs are tested in the meshes stored once (instances), per scene material.
    let mut cuts: Vec<Option<AlphaCut>> = vec![None; materials.len()];
    let mut moving = false;
    let mut add = |p: &Primitive, uvs: &[glam::Vec2], to_world: Option<&Affine3A>, cut: Option<&AlphaCut>| {
        let (Shape::Triangle { v0, e1, e2, uvs: k, .. }, Owner::Surface(m)) = (p.shape, p.owner) else { return };
        if materials[m as usize].emission.max_element() <= 0.0 {
            return;
        }
        if cuts[m as usize].is_none() {
            cuts[m as usize] = cut.cloned();
        }
        if p.velocity != Vec3A::ZERO {
            moving = true;
            return;
        }
        let uv = if k == u32::MAX { [glam::Vec2::ZERO; 3] } else { [0, 1, 2].map(|c| uvs[k as usize + c]) };
        let t = match to_world {
            None => EmitTriangle { v0, e1, e2, uv },
            Some(w) => EmitTriangle {
                v0: w.transform_point3a(v0),
                e1: w.transform_vector3a(e1),
                e2: w.transform_vector3a(e2),
                uv,
            },
        };
        tris[m as usize].push(t);
    };
    for p in prims {
        if let Shape::Instance { index, .. } = p.shape {
            if p.velocity != Vec3A::ZERO {
                continue;
            }
            let inst = &instances[index as usize];
            let b = &blases[inst.blas as usize];
            let to_world = inst.to_object.inverse();
            for q in b.primitives() {
                let cut = match q.owner {
                    Owner::Surface(m) => b.alpha_of(m),
                    _ => None,
                };
                add(q, b.uvs(), Some(&to_world), cut);
            }
        } else {
            add(p, uvs, None, None);
        }
    }
    if moving {
        notes.push("moving emissive triangles light nothing (they are seen, not sampled)".into());
    }
    tris.into_iter()
        .enumerate()
        .filter(|(_, t)| !t.is_empty())
        .filter_map(|(m, t)| {
            let mat = &materials[m];
            let texture = mat.emission_texture.map(|i| textures[i as usize].clone());
            MeshLight::new(t, mat.emission, texture, cuts[m].clone()).map(|l| (m as u32, l))
        })
        .collect()
}

/// A model file's light placed in the scene by `xf` (still in file form: a directional light
/// needs the scene's bounds, known once every object is placed).
fn place_light(l: &FileLight, xf: &Transform) -> FileLight {
    let axis = |d: Vec3A| xf.vector(d).normalize_or_zero();
    let kind = match l.kind {
        FileLightKind::Point => FileLightKind::Point,
        FileLightKind::Spot { direction, cos_inner, cos_outer } => {
            FileLightKind::Spot { direction: axis(direction), cos_inner, cos_outer }
        }
        FileLightKind::Directional { direction } => FileLightKind::Directional { direction: axis(direction) },
    };
    FileLight { name: l.name.clone(), position: xf.point(l.position), intensity: l.intensity, kind }
}

impl FileLight {
    /// The render-ready light; `sphere` (centre, radius) bounds the scene, which a directional
    /// light's photons cover.
    fn light(self, (scene_center, scene_radius): (Vec3A, f32)) -> Light {
        let (position, intensity) = (self.position, self.intensity);
        match self.kind {
            FileLightKind::Point => Light::Point(PointLight { position, intensity }),
            FileLightKind::Spot { direction, cos_inner, cos_outer } => {
                Light::Spot(SpotLight { position, direction, intensity, cos_inner, cos_outer })
            }
            FileLightKind::Directional { direction } => {
                Light::Directional(DirectionalLight { direction, irradiance: intensity, scene_center, scene_radius })
            }
        }
    }
}

/// The sphere (centre, radius) around the bounded primitives at time 0, or around the camera
/// and its look-at point when there are none (a scene of planes).
fn bounding_sphere(prims: &[Primitive], camera: &Camera) -> (Vec3A, f32) {
    let (lo, hi) = prims.iter().fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), p| {
        let (a, b) = p.shape.bounds();
        (lo.min(a), hi.max(b))
    });
    if lo.is_finite() && hi.is_finite() {
        let radius = (0.5 * (hi - lo).length()).max(1e-3);
        return ((lo + hi) * 0.5, radius);
    }
    let target = camera.position + camera.forward * camera.focus_distance;
    ((camera.position + target) * 0.5, (0.5 * camera.focus_distance).max(1e-3))
}

/// Per scene material, the cut-out and the normal map of the file material it stands for
/// (`slots` maps file materials to scene materials). They are the mesh's detail: a scene
/// material replacing the file's by name keeps them.
fn mesh_detail(mesh: &LoadedMesh, slots: &[u32]) -> (Vec<Option<AlphaCut>>, Vec<Option<NormalMap>>) {
    let n = slots.iter().max().map_or(0, |&m| m as usize + 1);
    let (mut cuts, mut maps) = (vec![None; n], vec![None; n]);
    for (fm, &slot) in mesh.materials.iter().zip(slots) {
        if let Some(FileAlpha { factor, texture: Some(t), cutoff }) = fm.alpha {
            cuts[slot as usize] = Some(AlphaCut { texture: mesh.textures[t].clone(), factor, cutoff });
        }
        if let Some((t, scale)) = fm.normal_map {
            maps[slot as usize] = Some(NormalMap { texture: mesh.textures[t].clone(), scale });
        }
    }
    (cuts, maps)
}

/// The instance primitive placing mesh `b` (index `index`) by `xf`, its placement recorded in
/// `instances`; `None` for an empty mesh.
fn place(b: &Blas, index: u32, xf: &Transform, velocity: Vec3A, instances: &mut Vec<Instance>) -> Option<Primitive> {
    let (lo, hi) = b.bounds();
    let owner = b.primitives().first()?.owner;
    let corners = (0..8).map(|k| {
        Vec3A::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    });
    let (wlo, whi) =
        corners.map(|c| xf.point(c)).fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(a, b), c| (a.min(c), b.max(c)));
    instances.push(Instance { blas: index, to_object: xf.m.inverse(), normal_to_world: xf.normal_matrix() });
    let shape = Shape::Instance { index: instances.len() as u32 - 1, lo: wlo, hi: whi };
    Some(Primitive { shape, velocity, owner })
}

/// One placed model's triangles on their way into the BVH.
struct MeshGeometry<'a> {
    /// The triangles (of the file, or of one of its shared meshes).
    mesh: &'a LoadedMesh,
    /// The file's materials.
    materials: &'a [FileMaterial],
    xf: &'a Transform,
    smooth: bool,
    velocity: Vec3A,
    /// Scene material of each file material, then of triangles without one.
    slots: &'a [u32],
    /// Whether the file's materials are used (else one scene material replaces them all).
    file_materials: bool,
}

impl MeshGeometry<'_> {
    /// The triangles as a mesh of their own (an instance's object space), with the cut-outs
    /// and normal maps of `detail` (per scene material; empty: none).
    fn blas(&self, (alpha, maps): (Vec<Option<AlphaCut>>, Vec<Option<NormalMap>>)) -> Blas {
        let (mut prims, mut normals, mut corners) = (Vec::new(), Vec::new(), Corners::default());
        self.add(&mut prims, &mut normals, &mut corners);
        // The file's tangents, beside the coordinates, where a normal map will read them.
        let tangents = match &self.mesh.tangents {
            Some(t) if maps.iter().any(Option::is_some) => self.tangents(t),
            _ => Vec::new(),
        };
        let (uvs, colors) = corners.into_parts();
        Blas::new(prims, normals, uvs)
            .with_colors(colors)
            .with_alpha(alpha)
            .with_normal_maps(maps)
            .with_tangents(tangents)
    }

    /// The tangents of the triangles [`Self::add`] gives coordinates, in the same order (one
    /// per coordinate), placed by the transform.
    fn tangents(&self, t: &[glam::Vec4]) -> Vec<glam::Vec4> {
        let order = if self.xf.mirrors() { [0, 2, 1] } else { [0, 1, 2] };
        let hand = if self.xf.mirrors() { -1.0 } else { 1.0 };
        let mut out = Vec::new();
        for (k, tri) in self.mesh.positions.chunks_exact(3).enumerate() {
            let v = order.map(|c| self.xf.point(tri[c]));
            let m = self.mesh.material_of[k];
            let skipped = (v[1] - v[0]).cross(v[2] - v[0]).length_squared() == 0.0
                || (self.file_materials && self.material_is_cut_away(m));
            if skipped || !self.keeps_corners(m) {
                continue;
            }
            out.extend(order.map(|c| {
                let g = t[3 * k + c];
                let xyz = self.xf.vector(g.truncate().into()).normalize_or_zero();
                xyz.extend(hand * g.w)
            }));
        }
        out
    }

    /// Appends the triangles (degenerate ones dropped), their normals, and the texture
    /// coordinates and vertex colours of those whose materials look them up.
    fn add(&self, prims: &mut Vec<Primitive>, normals: &mut Vec<Vec3A>, corners: &mut Corners) {
        let mesh = self.mesh;
        // A mirroring placement flips the winding: swap two corners to keep the outside out.
        let order = if self.xf.mirrors() { [0, 2, 1] } else { [0, 1, 2] };
        let default_slot = self.slots[self.slots.len() - 1];
        for (k, tri) in mesh.positions.chunks_exact(3).enumerate() {
            let v = order.map(|c| self.xf.point(tri[c]));
            let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
            if e1.cross(e2).length_squared() == 0.0 {
                continue; // degenerate triangles have no surface
            }
            let n_idx = match (&mesh.normals, self.smooth) {
                (Some(ns), true) => {
                    normals.extend(order.map(|c| self.xf.normal(ns[3 * k + c]).normalize_or_zero()));
                    normals.len() as u32 - 3
                }
                _ => u32::MAX,
            };
            let m = mesh.material_of[k];
            if self.file_materials && self.material_is_cut_away(m) {
                continue;
            }
            let slot = if m == u32::MAX { default_slot } else { self.slots[m as usize] };
            let uv_idx = if self.keeps_corners(m) {
                let (uvs, colors) = (&mesh.uvs, &mesh.colors);
                corners.uvs.extend(order.map(|c| uvs.as_ref().map_or(glam::Vec2::ZERO, |t| t[3 * k + c])));
                corners.colors.extend(order.map(|c| colors.as_ref().map_or(Vec3A::ONE, |t| t[3 * k + c])));
                corners.uvs.len() as u32 - 3
            } else {
                u32::MAX
            };
            prims.push(Primitive {
                shape: Shape::Triangle { v0: v[0], e1, e2, normals: n_idx, uvs: uv_idx },
                velocity: self.velocity,
                owner: Owner::Surface(slot),
            });
        }
    }

    /// Whether file material `m` is cut away everywhere (a coverage factor below its cutoff).
    fn material_is_cut_away(&self, m: u32) -> bool {
        self.materials.get(m as usize).and_then(|fm| fm.alpha).is_some_and(|a| a.cuts_everything())
    }

    /// Whether the triangles of file material `m` keep their corners' texture coordinates and
    /// colours: only where the material looks them up, and the file has some.
    fn keeps_corners(&self, m: u32) -> bool {
        (self.mesh.uvs.is_some() || self.mesh.colors.is_some())
            && self.file_materials
            && self.materials.get(m as usize).is_some_and(FileMaterial::is_textured)
    }
}

/// The corners' texture coordinates and vertex colours of the triangles that keep them (a
/// triangle's `uvs` index points at its three entries in both).
#[derive(Default)]
struct Corners {
    uvs: Vec<glam::Vec2>,
    colors: Vec<Vec3A>,
}

impl Corners {
    /// The coordinates and the colours; no colours where every corner is white (no file had
    /// any), so lookups skip them.
    fn into_parts(self) -> (Vec<glam::Vec2>, Vec<Vec3A>) {
        let colors = if self.colors.iter().all(|&c| c == Vec3A::ONE) { Vec::new() } else { self.colors };
        (self.uvs, colors)
    }
}

/// The placement of object `p` from its `translate`, `rotate` and `scale` keys.
fn transform_of(
    ctx: &Ctx<'_>,
    p: &[Step],
    translate: Option<V3>,
    rotate: Option<&Rotate>,
    scale: Option<Scale>,
) -> Result<Transform, SceneError> {
    Transform::from_parts(translate, rotate, scale).map_err(|(k, m)| ctx.err(&at(p, k), m))
}

fn finite(ctx: &Ctx<'_>, p: &[Step], v: f32) -> Result<f32, SceneError> {
    if v.is_finite() { Ok(v) } else { Err(ctx.err(p, format!("must be a finite number, got {v}"))) }
}

fn positive(ctx: &Ctx<'_>, p: &[Step], v: f32) -> Result<f32, SceneError> {
    let v = finite(ctx, p, v)?;
    if v > 0.0 { Ok(v) } else { Err(ctx.err(p, format!("must be > 0, got {v}"))) }
}

fn at_most(ctx: &Ctx<'_>, p: &[Step], v: f32, max: f32) -> Result<f32, SceneError> {
    if v <= max {
        Ok(v)
    } else {
        Err(ctx.err(p, format!("must be at most {max:e}, got {v:e} (too large for single-precision ray tracing)")))
    }
}

fn non_negative(ctx: &Ctx<'_>, p: &[Step], v: f32) -> Result<f32, SceneError> {
    let v = finite(ctx, p, v)?;
    if v >= 0.0 { Ok(v) } else { Err(ctx.err(p, format!("must be >= 0, got {v}"))) }
}

fn vector(ctx: &Ctx<'_>, p: &[Step], v: V3) -> Result<Vec3A, SceneError> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            let mut q = p.to_vec();
            q.push(Step::Index(i));
            return Err(ctx.err(&q, format!("must be a finite number, got {x}")));
        }
    }
    Ok(Vec3A::from_array(v))
}

fn color(ctx: &Ctx<'_>, p: &[Step], v: V3) -> Result<Vec3A, SceneError> {
    let c = vector(ctx, p, v)?;
    if c.min_element() < 0.0 {
        return Err(ctx.err(p, format!("colour components must be >= 0, got {v:?}")));
    }
    Ok(c)
}

/// Checks the `[render]` table: every render setting through [`RenderSettings::validate`]
/// (explicit values only: an automatic light sample count is always valid), and `spp`.
fn validate_render(ctx: &Ctx<'_>, d: &SceneDesc) -> Result<(), SceneError> {
    let p = [key("render")];
    if d.render.spp == 0 {
        return Err(ctx.err(&at(&p, "spp"), "must be >= 1"));
    }
    RenderSettings::with_light_samples(&d.render, 1).validate().map_err(|e| ctx.err(&at(&p, e.key), e.message))
}

fn build_camera(ctx: &Ctx<'_>, p: &[Step], c: &CameraDesc) -> Result<Camera, SceneError> {
    let position = vector(ctx, &at(p, "position"), c.position)?;
    let look_at = vector(ctx, &at(p, "look_at"), c.look_at)?;
    let up = vector(ctx, &at(p, "up"), c.up)?;
    let forward = (look_at - position)
        .try_normalize()
        .ok_or_else(|| ctx.err(&at(p, "look_at"), "must differ from `position`"))?;
    let right = forward
        .cross(up)
        .try_normalize()
        .ok_or_else(|| ctx.err(&at(p, "up"), "must not be zero or parallel to the view direction"))?;
    let true_up = right.cross(forward);
    let vfov = finite(ctx, &at(p, "vfov_deg"), c.vfov_deg)?;
    if !(vfov > 0.0 && vfov < 180.0) {
        return Err(ctx.err(&at(p, "vfov_deg"), format!("must be in (0, 180) degrees, got {vfov}")));
    }
    let tan_half_vfov = (0.5 * vfov.to_radians()).tan();
    let aperture_radius = match (c.aperture_radius, c.f_number) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(&at(p, "f_number"), "give `aperture_radius` or `f_number`, not both"));
        }
        (Some(a), None) => non_negative(ctx, &at(p, "aperture_radius"), a)?,
        (None, Some(f)) => {
            let f = positive(ctx, &at(p, "f_number"), f)?;
            // Focal length of a 24 mm-high film at this field of view, in metres.
            let focal_length = 0.012 / tan_half_vfov;
            focal_length / (2.0 * f)
        }
        (None, None) => 0.0,
    };
    let focus_distance = match c.focus_distance {
        Some(f) => {
            at_most(ctx, &at(p, "focus_distance"), positive(ctx, &at(p, "focus_distance"), f)?, MAX_FOCUS_DISTANCE)?
        }
        None => (look_at - position).length(),
    };
    let aperture_blades = match c.aperture_blades {
        None => 0,
        Some(n) if (3..=MAX_APERTURE_BLADES).contains(&n) => n,
        Some(n) => {
            return Err(ctx.err(
                &at(p, "aperture_blades"),
                format!("must be 3 to {MAX_APERTURE_BLADES} (leave it out for a round aperture), got {n}"),
            ));
        }
    };
    let aperture_rotation =
        c.aperture_rotation_deg.map_or(Ok(0.0), |r| finite(ctx, &at(p, "aperture_rotation_deg"), r))?.to_radians();
    let shutter_open = finite(ctx, &at(p, "shutter_open"), c.shutter_open)?;
    let shutter_close = finite(ctx, &at(p, "shutter_close"), c.shutter_close)?;
    if shutter_close < shutter_open {
        return Err(
            ctx.err(&at(p, "shutter_close"), format!("must be >= shutter_open ({shutter_open}), got {shutter_close}"))
        );
    }
    Ok(Camera {
        position,
        forward,
        right,
        up: true_up,
        tan_half_vfov,
        aperture_radius,
        aperture_blades,
        aperture_rotation,
        focus_distance,
        shutter_open,
        shutter_close,
    })
}

fn build_material(ctx: &Ctx<'_>, p: &[Step], m: &MaterialDesc) -> Result<Material, SceneError> {
    let kd = m.diffuse.map_or(Ok(Vec3A::ZERO), |c| color(ctx, &at(p, "diffuse"), c))?;
    let kr = m.k_reflected.map_or(Ok(Vec3A::ZERO), |w| color(ctx, &at(p, "k_reflected"), w.rgb()))?;
    let kt = m.k_transmitted.map_or(Ok(Vec3A::ZERO), |w| color(ctx, &at(p, "k_transmitted"), w.rgb()))?;
    let emission = m.emission.map_or(Ok(Vec3A::ZERO), |c| color(ctx, &at(p, "emission"), c))?;
    let exponent = |name: &str, n: Option<f32>| -> Result<Option<f32>, SceneError> {
        match n {
            None => Ok(None),
            Some(n) if n.is_nan() => Err(ctx.err(&at(p, name), "must be a number >= 0, got NaN")),
            // N = inf is the sharp limit: the same as leaving N out.
            Some(n) if n == f32::INFINITY => Ok(None),
            Some(n) if n < 0.0 => Err(ctx.err(&at(p, name), format!("must be >= 0, got {n}"))),
            Some(n) => Ok(Some(n)),
        }
    };
    let gloss_n = exponent("gloss_n", m.gloss_n)?;
    let translucency_n = exponent("translucency_n", m.translucency_n)?;
    let ior = match m.ior {
        Some(i) => positive(ctx, &at(p, "ior"), i)?,
        None => 1.0,
    };
    Ok(Material {
        kd,
        kr,
        reflection: Reflection::from_exponent(gloss_n),
        kt,
        ior,
        transmission: Transmission::from_exponent(translucency_n),
        fresnel: m.fresnel,
        emission,
        diffuse_texture: None,
        emission_texture: None,
        pbr: None,
        vertex_colors: false,
    })
}

/// A light's radiance, refused if it is not a finite number (a huge power, or colour times
/// radiance, beyond `f32`): every sample of it would be dropped as non-finite.
fn finite_radiance(ctx: &Ctx<'_>, p: &[Step], key: &str, radiance: Vec3A) -> Result<Vec3A, SceneError> {
    if radiance.is_finite() {
        Ok(radiance)
    } else {
        Err(ctx
            .err(&at(p, key), "gives a surface radiance beyond single precision: make it smaller or the light bigger"))
    }
}

fn build_light(ctx: &Ctx<'_>, p: &[Step], l: &LightDesc) -> Result<Light, SceneError> {
    let LightDesc::Sphere { center, radius, radiance, color: col, power } = l;
    let center = vector(ctx, &at(p, "center"), *center)?;
    let radius = at_most(ctx, &at(p, "radius"), non_negative(ctx, &at(p, "radius"), *radius)?, MAX_RADIUS)?;
    if radius > 0.0 && radius < MIN_LIGHT_RADIUS {
        return Err(ctx.err(
            &at(p, "radius"),
            format!("must be 0 (a point light) or at least {MIN_LIGHT_RADIUS:e}, got {radius:e}"),
        ));
    }
    let col = col.map_or(Ok(Vec3A::ONE), |c| color(ctx, &at(p, "color"), c))?;
    use std::f32::consts::PI;
    match (radiance, power) {
        (Some(_), Some(_)) => Err(ctx.err(&at(p, "power"), "give `radiance` or `power`, not both")),
        (None, None) => Err(ctx.err(p, "missing field `radiance` (W/m²/sr) or `power` (W)")),
        (Some(r), None) => {
            let r = color(ctx, &at(p, "radiance"), *r)? * col;
            if radius == 0.0 {
                return Err(
                    ctx.err(&at(p, "radiance"), "a point light (radius 0) has no surface: give `power` instead")
                );
            }
            Ok(Light::Sphere(SphereLight { center, radius, radiance: finite_radiance(ctx, p, "radiance", r)? }))
        }
        (None, Some(w)) => {
            let w = non_negative(ctx, &at(p, "power"), *w)?;
            let phi = col * w;
            if radius == 0.0 {
                Ok(Light::Point(PointLight { position: center, intensity: phi / (4.0 * PI) }))
            } else {
                let radiance = finite_radiance(ctx, p, "power", phi / (4.0 * PI * PI * radius * radius))?;
                Ok(Light::Sphere(SphereLight { center, radius, radiance }))
            }
        }
    }
}

/// The sphere caustic connections aim at for one object's primitives: the sphere itself, or a
/// bounding sphere of the object's static mirror and clear glass quads and triangles (`None`
/// without any; placements of meshes stored once are not aimed at).
fn caustic_target(prims: &[Primitive], materials: &[Material]) -> Option<(Vec3A, f32)> {
    let mut corners = Vec::new();
    for p in prims {
        let Owner::Surface(m) = p.owner else { continue };
        if p.velocity != Vec3A::ZERO || !materials[m as usize].is_delta_specular() {
            continue;
        }
        match p.shape {
            Shape::Sphere { center, radius } => return Some((center, radius)),
            Shape::Quad { corner, edge_u, edge_v, .. } => {
                corners.extend([corner, corner + edge_u, corner + edge_v, corner + edge_u + edge_v]);
            }
            Shape::Triangle { v0, e1, e2, .. } => corners.extend([v0, v0 + e1, v0 + e2]),
            Shape::Instance { .. } => {}
        }
    }
    let (lo, hi) = corners.iter().fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let center = (lo + hi) * 0.5;
    let radius = corners.iter().map(|&v| v.distance(center)).fold(0.0, f32::max);
    (radius > 0.0 && radius.is_finite()).then_some((center, radius))
}
