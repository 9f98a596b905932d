//! Models from other tools, loaded once per file and shared between rebuilds: triangles with
//! optional vertex normals and texture coordinates, a material slot per triangle, the file's
//! materials mapped onto Penumbra's model (see `docs/scene-format.md`), their textures, and
//! (glTF) cameras and lights. Wavefront OBJ + MTL here; glTF in [`super::gltf`].

use super::desc::{CameraDesc, LightDesc, MaterialDesc, NormalMode, ObjectDesc, RenderDesc, SceneDesc, Weight};
use super::transform::Transform;
use crate::fsio::{MAX_MESH_BYTES, MAX_SCENE_BYTES, read_bounded, read_text_bounded};
use crate::image_io::RgbImage;
use crate::texture::{Decode, Texture, Wrap};
use glam::{Vec2, Vec3A};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Models and textures loaded from files, shared between rebuilds (the viewer rebuilds on
/// every edit).
#[derive(Clone, Default)]
pub struct MeshCache {
    meshes: Arc<Mutex<HashMap<PathBuf, Arc<LoadedMesh>>>>,
    textures: Arc<Mutex<HashMap<(PathBuf, Decode, [Wrap; 2]), Arc<Texture>>>>,
    images: Arc<Mutex<HashMap<PathBuf, Arc<RgbImage>>>>,
}

/// A material of a model file: its Penumbra form and the textures it multiplies.
#[derive(Clone, Debug)]
pub struct FileMaterial {
    /// The name in the file (what a scene material of the same name replaces).
    pub name: String,
    /// Factors, in scene-file form.
    pub desc: MaterialDesc,
    /// Index in [`LoadedMesh::textures`] of the texture multiplying the diffuse colour.
    pub diffuse_texture: Option<usize>,
    /// Index in [`LoadedMesh::textures`] of the texture multiplying the emission.
    pub emission_texture: Option<usize>,
    /// glTF parameters mapped per hit (texture indices into [`LoadedMesh::textures`]), for a
    /// material whose metallic, roughness or transmission comes from a texture.
    pub pbr: Option<crate::material::Pbr>,
    /// Its cut-out (glTF `alphaMode` `MASK`, and `BLEND` taken as one), if any.
    pub alpha: Option<FileAlpha>,
    /// Its tangent-space normal map (glTF `normalTexture`): an index in
    /// [`LoadedMesh::textures`] and the scale of the tangent-plane components.
    pub normal_map: Option<(usize, f32)>,
    /// Whether triangles of it carry vertex colours (glTF `COLOR_0`), which multiply its
    /// base colour.
    pub vertex_colors: bool,
}

/// A model material's cut-out: coverage = `factor` × the alpha of texture `texture`; below
/// `cutoff` there is no surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FileAlpha {
    /// Coverage factor.
    pub factor: f32,
    /// Index in [`LoadedMesh::textures`] of the coverage texture (`None`: the factor alone).
    pub texture: Option<usize>,
    /// Coverage below which the surface is not there.
    pub cutoff: f32,
}

impl FileAlpha {
    /// Whether the whole material is cut away (its triangles are dropped at load).
    #[must_use]
    pub fn cuts_everything(&self) -> bool {
        self.texture.is_none() && self.factor < self.cutoff
    }
}

impl FileMaterial {
    /// Whether some factor comes from a texture (the triangles then keep coordinates).
    #[must_use]
    pub fn is_textured(&self) -> bool {
        self.diffuse_texture.is_some()
            || self.emission_texture.is_some()
            || self.pbr.is_some()
            || self.alpha.is_some_and(|a| a.texture.is_some())
            || self.normal_map.is_some()
            || self.vertex_colors
    }

    /// Whether it has detail that a model's own BVH handles (a coverage texture, a normal
    /// map): a model with such materials is always an instance.
    #[must_use]
    pub fn has_mesh_detail(&self) -> bool {
        self.alpha.is_some_and(|a| a.texture.is_some()) || self.normal_map.is_some()
    }
}

/// A camera found in a model file, in the file's world space.
#[derive(Clone, Debug, PartialEq)]
pub struct FileCamera {
    /// Name in the file (may be empty).
    pub name: String,
    /// Index in the file's camera list (the order `--camera INDEX` counts in).
    pub index: usize,
    /// Centre of the lens.
    pub position: Vec3A,
    /// Unit view direction.
    pub forward: Vec3A,
    /// Unit up direction.
    pub up: Vec3A,
    /// Full vertical field of view, degrees.
    pub vfov_deg: f32,
    /// Width over height of the image the camera was made for, if the file says.
    pub aspect: Option<f32>,
}

impl FileCamera {
    /// Sets `desc`'s place, direction, up and field of view to this camera's placed by `xf`,
    /// looking at (and so focused on) the plane through `center` (the model's centre, placed),
    /// `radius` its size. The lens and shutter keys of `desc` stay.
    pub fn place(&self, xf: &Transform, center: Vec3A, radius: f32, desc: &mut CameraDesc) {
        let position = xf.point(self.position);
        let forward = xf.vector(self.forward).normalize_or(self.forward);
        let depth = (center - position).dot(forward).max(1e-3 * radius);
        desc.position = position.to_array();
        desc.look_at = (position + forward * depth).to_array();
        desc.up = xf.vector(self.up).normalize_or(self.up).to_array();
        desc.vfov_deg = self.vfov_deg.clamp(1.0, 170.0);
    }
}

/// A punctual light found in a model file, in the file's world space.
#[derive(Clone, Debug, PartialEq)]
pub struct FileLight {
    /// Name in the file (may be empty).
    pub name: String,
    /// Position (unused by directional lights).
    pub position: Vec3A,
    /// Radiant intensity per channel, W/sr (point and spot lights), or irradiance, W/m²
    /// (directional lights).
    pub intensity: Vec3A,
    /// What kind of light.
    pub kind: FileLightKind,
}

/// The kinds of [`FileLight`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FileLightKind {
    /// Emits equally in every direction.
    Point,
    /// Emits along unit `direction`, falling off from cos θ_i to cos θ_o.
    Spot {
        /// Unit axis of the cone.
        direction: Vec3A,
        /// cos θ of the inner cone.
        cos_inner: f32,
        /// cos θ of the outer cone.
        cos_outer: f32,
    },
    /// Parallel light travelling along unit `direction`.
    Directional {
        /// Unit direction of travel.
        direction: Vec3A,
    },
}

/// The triangles of one model file, in the file's world space (glTF node transforms applied).
#[derive(Debug, Default)]
pub struct LoadedMesh {
    /// Three positions per triangle.
    pub positions: Vec<Vec3A>,
    /// Three vertex normals per triangle, if the file has them.
    pub normals: Option<Vec<Vec3A>>,
    /// Three texture coordinates per triangle (glTF convention: v down), if the file has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Three tangents per triangle (glTF `TANGENT`: xyz along growing u, w = ±1 the
    /// handedness, the bitangent being cross(normal, xyz)·w), if the file has them; zero for
    /// triangles of primitives without.
    pub tangents: Option<Vec<glam::Vec4>>,
    /// Three linear RGB vertex colours per triangle (glTF `COLOR_0`), if the file has them;
    /// white for triangles of primitives without.
    pub colors: Option<Vec<Vec3A>>,
    /// Per triangle, an index into `materials`, or `u32::MAX` for none.
    pub material_of: Vec<u32>,
    /// The file's materials.
    pub materials: Vec<FileMaterial>,
    /// The textures its materials use (shared with other files through the cache).
    pub textures: Vec<Arc<Texture>>,
    /// Cameras (glTF).
    pub cameras: Vec<FileCamera>,
    /// Punctual lights (glTF `KHR_lights_punctual`).
    pub lights: Vec<FileLight>,
    /// Things the loader could not take and what it did instead, for the log.
    pub warnings: Vec<String>,
    /// Other files it read (MTL, textures, glTF buffers and images), in order.
    pub dependencies: Vec<PathBuf>,
    /// Meshes the file places more than once (glTF meshes of several nodes), each stored once
    /// in its own space: placed as instances, not copied into `positions`.
    pub shared: Vec<SharedMesh>,
}

/// A mesh of a model file placed more than once (see [`LoadedMesh::shared`]).
#[derive(Debug, Default)]
pub struct SharedMesh {
    /// Its triangles in its own space (only the geometry fields are used: `positions`,
    /// `normals`, `uvs`, `material_of`; materials are the file's).
    pub geometry: LoadedMesh,
    /// Where the file places it: its nodes' world transforms.
    pub placements: Vec<super::transform::Transform>,
}

impl LoadedMesh {
    /// Number of triangles, each placement of a shared mesh counted.
    #[must_use]
    pub fn triangles(&self) -> usize {
        self.positions.len() / 3
            + self.shared.iter().map(|m| m.geometry.triangles() * m.placements.len()).sum::<usize>()
    }

    /// The camera `sel`: an index in the file's camera list, or a name; an unknown one is an
    /// error listing the file's cameras.
    pub fn camera(&self, sel: &str) -> Result<&FileCamera, String> {
        let by_index = sel.parse::<usize>().ok().and_then(|i| self.cameras.iter().find(|c| c.index == i));
        by_index.or_else(|| self.cameras.iter().find(|c| c.name == sel)).ok_or_else(|| {
            let names: Vec<String> = self.cameras.iter().map(|c| format!("{}: `{}`", c.index, c.name)).collect();
            format!(
                "no camera `{sel}` in the file (its cameras: {})",
                if names.is_empty() { "none".into() } else { names.join(", ") }
            )
        })
    }

    /// Bounds (min, max) of the triangles, shared meshes where they are placed.
    #[must_use]
    pub fn bounds(&self) -> (Vec3A, Vec3A) {
        let placed = self
            .shared
            .iter()
            .flat_map(|m| m.placements.iter().flat_map(|xf| m.geometry.positions.iter().map(|p| xf.point(*p))));
        self.positions
            .iter()
            .copied()
            .chain(placed)
            .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)))
    }
}

impl MeshCache {
    /// The model in `path` (OBJ, or glTF `.gltf`/`.glb`), loaded on first use.
    pub fn load(&self, path: &Path) -> Result<Arc<LoadedMesh>, String> {
        if let Some(m) = self.meshes.lock().ok().and_then(|c| c.get(path).cloned()) {
            return Ok(m);
        }
        let mesh = Arc::new(if is_gltf(path) { super::gltf::load(path, self)? } else { load_obj(path, self)? });
        if let Ok(mut c) = self.meshes.lock() {
            c.insert(path.to_path_buf(), mesh.clone());
        }
        Ok(mesh)
    }

    /// The linear RGB image in `path` (EXR as stored; PNG and JPEG decoded from sRGB), once.
    pub fn linear_image(&self, path: &Path) -> Result<Arc<RgbImage>, String> {
        if let Some(i) = self.images.lock().ok().and_then(|c| c.get(path).cloned()) {
            return Ok(i);
        }
        let img = if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
            crate::image_io::read_exr(path).map_err(|e| e.to_string())?
        } else {
            let bytes = read_bounded(path, MAX_MESH_BYTES, "an image")
                .map_err(|e| format!("cannot load image `{}`: {e}", path.display()))?;
            let img = crate::texture::decode_image(&bytes)
                .map_err(|e| format!("cannot load image `{}`: {e}", path.display()))?
                .to_rgb32f();
            let rgb = img.as_raw().iter().map(|&c| crate::texture::srgb_to_linear(c)).collect();
            RgbImage { width: img.width(), height: img.height(), rgb }
        };
        let img = Arc::new(img);
        if let Ok(mut c) = self.images.lock() {
            c.insert(path.to_path_buf(), img.clone());
        }
        Ok(img)
    }

    /// The texture in image file `path`, decoded once per (file, decoding, wrap).
    pub fn texture(&self, path: &Path, decode: Decode, wrap: [Wrap; 2]) -> Result<Arc<Texture>, String> {
        let key = (path.to_path_buf(), decode, wrap);
        if let Some(t) = self.textures.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return Ok(t);
        }
        let t = Arc::new(Texture::load(path, decode, wrap)?);
        if let Ok(mut c) = self.textures.lock() {
            c.insert(key, t.clone());
        }
        Ok(t)
    }
}

/// Whether `path` names a glTF file.
#[must_use]
pub fn is_gltf(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// Whether `path` names a model file that can be opened as a scene of its own.
#[must_use]
pub fn is_model(path: &Path) -> bool {
    is_gltf(path) || path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj"))
}

/// The 1-based line of `text` whose first word is `keyword` and that contains `value`.
fn line_of(text: &str, keyword: &str, value: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.split_whitespace().next() == Some(keyword) && l.contains(value)
        })
        .map(|i| i + 1)
}

/// An OBJ file with its MTL materials and their textures. Every file is read through
/// [`crate::fsio`]: regular files only, within a stated size.
fn load_obj(path: &Path, cache: &MeshCache) -> Result<LoadedMesh, String> {
    let bytes = read_bounded(path, MAX_MESH_BYTES, "a mesh")
        .map_err(|e| format!("cannot load OBJ `{}`: {e}", path.display()))?;
    let text = String::from_utf8_lossy(&bytes);
    let dir = path.parent().unwrap_or(Path::new("."));
    let opts = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    let load_mtl = |name: &Path| match read_bounded(&dir.join(name), MAX_SCENE_BYTES, "a material library") {
        Ok(b) => tobj::load_mtl_buf(&mut std::io::Cursor::new(b)),
        Err(_) => Err(tobj::LoadError::OpenFileFailed),
    };
    let (models, materials) = tobj::load_obj_buf(&mut std::io::Cursor::new(&bytes), &opts, load_mtl)
        .map_err(|e| format!("cannot load OBJ `{}`: {e}", path.display()))?;
    let mtl_name = text.lines().find_map(|l| l.trim_start().strip_prefix("mtllib ").map(|n| n.trim().to_string()));
    let materials = match (materials, &mtl_name) {
        (Ok(m), _) => m,
        (Err(e), Some(name)) => {
            let line = line_of(&text, "mtllib", name).unwrap_or(0);
            return Err(format!(
                "{}:{line}: mtllib `{name}`: cannot load `{}`: {e}",
                path.display(),
                dir.join(name).display()
            ));
        }
        (Err(_), None) => Vec::new(),
    };
    let mut mesh = LoadedMesh::default();
    let mtl_path = mtl_name.as_ref().map(|n| dir.join(n));
    let mtl_text = mtl_path
        .as_ref()
        .and_then(|p| read_text_bounded(p, MAX_SCENE_BYTES, "a material library").ok())
        .unwrap_or_default();
    mesh.dependencies.extend(mtl_path.clone().filter(|_| !materials.is_empty()));
    for m in &materials {
        let mtl = mtl_path.as_deref().unwrap_or(path);
        let file_mat = mtl_material(m, mtl, &mtl_text, cache, &mut mesh.textures, &mut mesh.dependencies)?;
        mesh.materials.push(file_mat);
    }
    for (i, l) in text.lines().enumerate() {
        if let Some(name) = l.trim_start().strip_prefix("usemtl ") {
            let name = name.trim();
            if !materials.iter().any(|m| m.name == name) {
                mesh.warnings.push(format!(
                    "{}:{}: usemtl `{name}`: no such material in {}; its faces get the default grey diffuse",
                    path.display(),
                    i + 1,
                    mtl_name.as_deref().unwrap_or("the file (no mtllib)")
                ));
            }
        }
    }
    add_obj_geometry(&mut mesh, &models).map_err(|e| format!("OBJ `{}`: {e}", path.display()))?;
    Ok(mesh)
}

impl MeshCache {
    /// The triangles of OBJ text with no material libraries (what the fuzz harness drives).
    pub fn parse_obj(bytes: &[u8]) -> Result<LoadedMesh, String> {
        let opts = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
        let no_materials = |_: &Path| Ok((Vec::new(), Default::default()));
        let (models, _) =
            tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &opts, no_materials).map_err(|e| e.to_string())?;
        let mut mesh = LoadedMesh::default();
        add_obj_geometry(&mut mesh, &models)?;
        Ok(mesh)
    }
}

/// Appends the triangles of tobj's models to `mesh`. A file without faces is refused: an empty
/// file, or text that is not OBJ at all, would otherwise be an invisible mesh.
fn add_obj_geometry(mesh: &mut LoadedMesh, models: &[tobj::Model]) -> Result<(), String> {
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let (mut all_normals, mut any_uvs) = (true, false);
    for m in models {
        let mesh_in = &m.mesh;
        let has_n = mesh_in.normals.len() == mesh_in.positions.len();
        let has_uv = 2 * mesh_in.positions.len() == 3 * mesh_in.texcoords.len();
        all_normals &= has_n;
        any_uvs |= has_uv;
        let mat = mesh_in.material_id.map_or(u32::MAX, |i| i as u32);
        for &i in &mesh_in.indices {
            let i = i as usize;
            let Some(p) = mesh_in.positions.get(3 * i..3 * i + 3) else {
                return Err(format!("face index {i} is past the {} vertices", mesh_in.positions.len() / 3));
            };
            let p = Vec3A::new(p[0], p[1], p[2]);
            if !p.is_finite() {
                return Err("a vertex is not a finite number".into());
            }
            mesh.positions.push(p);
            if has_n {
                normals.push(Vec3A::new(
                    mesh_in.normals[3 * i],
                    mesh_in.normals[3 * i + 1],
                    mesh_in.normals[3 * i + 2],
                ));
            }
            // OBJ's v grows upwards; the textures' grows down (glTF).
            uvs.push(if has_uv {
                Vec2::new(mesh_in.texcoords[2 * i], 1.0 - mesh_in.texcoords[2 * i + 1])
            } else {
                Vec2::ZERO
            });
        }
        mesh.material_of.extend(std::iter::repeat_n(mat, mesh_in.indices.len() / 3));
    }
    mesh.normals = (all_normals && !normals.is_empty()).then_some(normals);
    mesh.uvs = any_uvs.then_some(uvs);
    if mesh.positions.is_empty() {
        return Err("no faces (an empty file, or not OBJ text)".into());
    }
    Ok(())
}

/// An MTL material in Penumbra's terms (the mapping is documented in `docs/scene-format.md`).
fn mtl_material(
    m: &tobj::Material,
    mtl: &Path,
    mtl_text: &str,
    cache: &MeshCache,
    textures: &mut Vec<Arc<Texture>>,
    dependencies: &mut Vec<PathBuf>,
) -> Result<FileMaterial, String> {
    let clean = |c: [f32; 3]| c.map(|x| if x.is_finite() { x.max(0.0) } else { 0.0 });
    let max3 = |c: [f32; 3]| c[0].max(c[1]).max(c[2]);
    let illum = m.illumination_model.unwrap_or(2);
    let mut kd = clean(m.diffuse.unwrap_or([0.8; 3]));
    let ks = if illum <= 1 { [0.0; 3] } else { clean(m.specular.unwrap_or([0.0; 3])) };
    let tr = m.unknown_param.get("Tr").and_then(|t| t.trim().parse::<f32>().ok());
    let transparency = m.dissolve.map(|d| 1.0 - d).or(tr).unwrap_or(0.0).clamp(0.0, 1.0);
    let mut desc = MaterialDesc::default();
    // Phong exponent Ns -> gloss N = 4·Ns: the gloss lobe at N is about as wide as Phong N/4.
    let gloss_n = Some(4.0 * m.shininess.unwrap_or(32.0).clamp(1.0, 1e6));
    if transparency > 0.0 {
        // A dielectric: Fresnel splits reflection and refraction; illum 3..=7 ask for
        // ray-traced reflection, else the specular colour weights it.
        desc.k_transmitted = Some(Weight::Scalar(transparency));
        desc.k_reflected = Some(if (3..=7).contains(&illum) { Weight::Scalar(1.0) } else { Weight::Rgb(ks) });
        desc.ior = Some(m.optical_density.filter(|n| n.is_finite() && *n > 0.0).unwrap_or(1.5));
        desc.fresnel = true;
        kd = kd.map(|x| x * (1.0 - transparency));
    } else if max3(ks) > 0.0 {
        desc.k_reflected = Some(Weight::Rgb(ks));
        desc.gloss_n = if illum == 3 { None } else { gloss_n };
        // Keep k_d + k_r <= 1: exporters write Kd and Ks that sum past one.
        let room = (1.0 - max3(ks)).max(0.0);
        if max3(kd) > room {
            kd = kd.map(|x| x * room / max3(kd).max(1e-6));
        }
    }
    let mut texture = |key: &str, file: &str, textures: &mut Vec<Arc<Texture>>| -> Result<usize, String> {
        // Options (`-s 1 1 1 name.png`) come first; the file name is the last word then.
        let name = if file.starts_with('-') { file.split_whitespace().last().unwrap_or(file) } else { file.trim() };
        let full = mtl.parent().unwrap_or(Path::new(".")).join(name);
        let t = cache.texture(&full, Decode::Srgb, [Wrap::Repeat; 2]).map_err(|e| {
            let line = line_of(mtl_text, key, name).unwrap_or(0);
            format!("{}:{line}: {key} `{name}`: {e}", mtl.display())
        })?;
        textures.push(t);
        dependencies.push(full);
        Ok(textures.len() - 1)
    };
    let diffuse_texture = match &m.diffuse_texture {
        Some(f) => {
            if m.diffuse.is_none() {
                kd = [1.0; 3];
            }
            Some(texture("map_Kd", f, textures)?)
        }
        None => None,
    };
    let ke = m.emissive.map(clean).unwrap_or([0.0; 3]);
    let emission_texture = match m.unknown_param.get("map_Ke") {
        Some(f) => Some(texture("map_Ke", f, textures)?),
        None => None,
    };
    let ke = if emission_texture.is_some() && m.emissive.is_none() { [1.0; 3] } else { ke };
    desc.diffuse = Some(kd);
    desc.emission = (max3(ke) > 0.0).then_some(ke);
    Ok(FileMaterial {
        name: m.name.clone(),
        desc,
        diffuse_texture,
        emission_texture,
        pbr: None,
        alpha: None,
        normal_map: None,
        vertex_colors: false,
    })
}

/// The scene of a model file opened on its own: the model, its camera `camera` (a name or an
/// index; `None`: the first, else one framing its bounds) and its lights (else one sphere
/// light above the camera's shoulder), with notes for the log saying which defaults were
/// taken. An unknown camera is an error listing the file's.
pub fn model_scene_desc(
    path: &Path,
    mesh: &LoadedMesh,
    camera: Option<&str>,
) -> Result<(SceneDesc, Vec<String>), String> {
    let mut notes = Vec::new();
    let file =
        path.file_name().map_or_else(|| path.to_string_lossy().into_owned(), |f| f.to_string_lossy().into_owned());
    let (lo, hi) = mesh.bounds();
    let (center, radius) = if lo.is_finite() && hi.is_finite() {
        ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1e-3))
    } else {
        (Vec3A::ZERO, 1.0)
    };
    let chosen = match camera {
        None => mesh.cameras.first(),
        Some(sel) => Some(mesh.camera(sel)?),
    };
    let camera = match chosen {
        Some(c) => {
            notes.push(format!("{file}: camera `{}` of the file", c.name));
            let mut desc = default_camera(center, radius);
            c.place(&Transform::default(), center, radius, &mut desc);
            desc
        }
        None => {
            let c = default_camera(center, radius);
            notes.push(format!(
                "{file}: no camera in the file; default camera at {:?} looking at the centre of the bounds {:?}",
                c.position, c.look_at
            ));
            c
        }
    };
    // The image takes the camera's aspect (glTF's aspectRatio: Blender writes its output's),
    // at the default height, so the file's framing is kept.
    let mut render = RenderDesc::default();
    if let Some(a) = chosen.and_then(|c| c.aspect) {
        render.width = (render.height as f32 * a).round().clamp(1.0, 16384.0) as u32;
        notes.push(format!("{file}: image {} x {}, the camera's aspect ratio {a:.4}", render.width, render.height));
    }
    let emissive = mesh.materials.iter().any(|m| m.desc.emission.is_some());
    let mut lights = Vec::new();
    if mesh.lights.is_empty() && !emissive {
        let eye = Vec3A::from_array(camera.position);
        let back = (eye - center).normalize_or(Vec3A::Z);
        let right = back.cross(Vec3A::Y).normalize_or(Vec3A::X);
        let position = center + (back + Vec3A::Y * 1.2 - right * 0.6).normalize() * (3.0 * radius);
        // Irradiance π at the centre: a white diffuse surface facing the light has radiance 1.
        let d2 = (position - center).length_squared();
        let power = 4.0 * std::f32::consts::PI * std::f32::consts::PI * d2;
        notes.push(format!(
            "{file}: no lights in the file; default sphere light at {:?}, radius {:.3}, {power:.1} W",
            position.to_array(),
            0.25 * radius
        ));
        lights.push(LightDesc::Sphere {
            center: position.to_array(),
            radius: 0.25 * radius,
            radiance: None,
            color: None,
            power: Some(power),
        });
    }
    let object = ObjectDesc::Mesh {
        file,
        material: None,
        normals: NormalMode::Auto,
        scale: None,
        rotate: None,
        translate: None,
        velocity: None,
        file_lights: true,
        lights: std::collections::BTreeMap::new(),
        camera: None,
    };
    let desc = SceneDesc {
        name: path.file_stem().map(|s| s.to_string_lossy().into_owned()),
        render,
        camera,
        background: None,
        environment: None,
        materials: std::collections::BTreeMap::new(),
        objects: vec![object],
        lights,
        bookmarks: Vec::new(),
    };
    Ok((desc, notes))
}

/// A camera in front of (+z), a little right of and above the bounds' centre, seeing the
/// whole bounding sphere in its 40° field of view.
fn default_camera(center: Vec3A, radius: f32) -> CameraDesc {
    let vfov: f32 = 40.0;
    let dist = 1.1 * radius / (0.5 * vfov).to_radians().sin();
    let dir = Vec3A::new(0.45, 0.35, 1.0).normalize();
    CameraDesc {
        position: (center + dir * dist).to_array(),
        look_at: center.to_array(),
        up: [0.0, 1.0, 0.0],
        vfov_deg: vfov,
        aperture_radius: None,
        f_number: None,
        focus_distance: None,
        aperture_blades: None,
        aperture_rotation_deg: None,
        shutter_open: 0.0,
        shutter_close: 0.0,
    }
}
