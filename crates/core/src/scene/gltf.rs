//! glTF 2.0 (`.gltf` with `.bin`, and `.glb`) through the `gltf` crate: the default scene's
//! node tree with TRS and matrix transforms flattened into world-space triangles, perspective
//! cameras, `KHR_lights_punctual` point, spot and directional lights, and materials mapped onto Penumbra's model
//! (the mapping and its reasons are in `docs/scene-format.md`).

use super::asset::{FileAlpha, FileCamera, FileLight, FileLightKind, FileMaterial, LoadedMesh, MeshCache};
use super::desc::{MaterialDesc, Weight};
use super::transform::Transform;
use crate::material::Pbr;
use crate::texture::{Decode, Texture, Wrap};
use glam::{Affine3A, Mat4, Vec2, Vec3A, Vec4};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// Luminous efficacy used to turn photometric glTF intensities (candela) into W/sr.
const LUMENS_PER_WATT: f32 = 683.0;

/// Loads a glTF file.
pub(super) fn load(path: &Path, cache: &MeshCache) -> Result<LoadedMesh, String> {
    let name = path.display();
    let bytes = crate::fsio::read_bounded(path, crate::fsio::MAX_MESH_BYTES, "a model")
        .map_err(|e| format!("cannot load glTF `{name}`: {e}"))?;
    let g = gltf::Gltf::from_slice(&bytes).map_err(|e| match unsupported_required(&bytes) {
        Some(ext) => format!(
            "cannot load glTF `{name}`: it requires the extension `{ext}`, which Penumbra does not read{}",
            if ext == "KHR_draco_mesh_compression" { " (export it without Draco compression)" } else { "" }
        ),
        None => format!("cannot load glTF `{name}`: {e}"),
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut mesh = LoadedMesh::default();
    for b in g.document.buffers() {
        if let gltf::buffer::Source::Uri(uri) = b.source()
            && !uri.starts_with("data:")
        {
            mesh.dependencies.push(dir.join(uri_path(uri).map_err(|e| format!("glTF `{name}`: buffer {e}"))?));
        }
    }
    // (After the URIs are known to decode: the crate's own decoding panics on bad UTF-8.)
    let buffers = gltf::import_buffers(&g.document, Some(dir), g.blob.clone())
        .map_err(|e| format!("glTF `{name}`: cannot load its buffers: {e}"))?;
    for i in g.document.images() {
        if let gltf::image::Source::Uri { uri, .. } = i.source()
            && !uri.starts_with("data:")
        {
            mesh.dependencies.push(dir.join(uri_path(uri).map_err(|e| format!("glTF `{name}`: image {e}"))?));
        }
    }
    let mut images = Images { path, dir, cache, buffers: &buffers, loaded: HashMap::new() };
    let mut uv_transforms = Vec::new();
    for m in g.document.materials() {
        let (fm, uvt) = material(&m, &mut images, &mut mesh.textures, &mut mesh.warnings)
            .map_err(|e| format!("glTF `{name}`: material `{}`: {e}", m.name().unwrap_or("")))?;
        mesh.materials.push(fm);
        uv_transforms.push(uvt);
    }
    // COLOR_0 multiplies the base colour of the primitive's material (glTF 2.0, 3.7.2.1).
    let mut uncoloured = false;
    for p in g.document.meshes().flat_map(|m| m.primitives()) {
        if p.get(&gltf::Semantic::Colors(0)).is_some() {
            match p.material().index().and_then(|i| mesh.materials.get_mut(i)) {
                Some(fm) => fm.vertex_colors = true,
                None => uncoloured = true,
            }
        }
    }
    if uncoloured {
        mesh.warnings.push(format!(
            "glTF `{name}`: vertex colours (COLOR_0) of primitives without a material are not read (the default grey is used)"
        ));
    }
    if g.document.skins().len() > 0 || g.document.animations().len() > 0 {
        mesh.warnings
            .push(format!("glTF `{name}`: skins and animations are not applied; meshes are drawn in their rest pose"));
    }
    let scene = g
        .document
        .default_scene()
        .or_else(|| g.document.scenes().next())
        .ok_or_else(|| format!("glTF `{name}` has no scene"))?;
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let mut flags = (false, false);
    // Meshes of more than one node are stored once in their own space and placed by each node.
    let mut uses: HashMap<usize, usize> = HashMap::new();
    let mut walk: Vec<gltf::Node<'_>> = scene.nodes().collect();
    while let Some(n) = walk.pop() {
        if let Some(m) = n.mesh() {
            *uses.entry(m.index()).or_default() += 1;
        }
        walk.extend(n.children());
    }
    let mut shared_of: HashMap<usize, usize> = HashMap::new();
    let mut stack: Vec<(gltf::Node<'_>, Transform)> = scene.nodes().map(|n| (n, Transform::default())).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent.after(&Transform::from_affine(Affine3A::from_mat4(local)));
        if world.m.matrix3.determinant() == 0.0 || !world.m.is_finite() {
            mesh.warnings.push(format!("glTF `{name}`: node `{}` has a singular transform; skipped", node_name(&node)));
            continue;
        }
        if let Some(m) = node.mesh()
            && uses.get(&m.index()).is_some_and(|&n| n > 1)
        {
            let k = match shared_of.get(&m.index()) {
                Some(&k) => k,
                None => {
                    let mut part = super::asset::SharedMesh::default();
                    shared_mesh(
                        &m,
                        &buffers,
                        &uv_transforms,
                        &mut part.geometry,
                        &mut mesh.warnings,
                        &name.to_string(),
                    );
                    mesh.shared.push(part);
                    shared_of.insert(m.index(), mesh.shared.len() - 1);
                    mesh.shared.len() - 1
                }
            };
            mesh.shared[k].placements.push(world);
        } else if let Some(m) = node.mesh() {
            for prim in m.primitives() {
                let ok =
                    primitive(&prim, &world, &buffers, &uv_transforms, &mut mesh, &mut normals, &mut uvs, &mut flags);
                if let Err(e) = ok {
                    mesh.warnings.push(format!("glTF `{name}`: mesh `{}`: {e}; skipped", m.name().unwrap_or("")));
                }
            }
        }
        if let Some(c) = node.camera() {
            match c.projection() {
                gltf::camera::Projection::Perspective(p) => mesh.cameras.push(FileCamera {
                    name: c.name().or(node.name()).unwrap_or("").to_string(),
                    index: c.index(),
                    position: world.point(Vec3A::ZERO),
                    forward: world.vector(-Vec3A::Z).normalize(),
                    up: world.vector(Vec3A::Y).normalize(),
                    vfov_deg: p.yfov().to_degrees(),
                    aspect: p.aspect_ratio().filter(|a| a.is_finite() && *a > 0.0),
                }),
                gltf::camera::Projection::Orthographic(_) => mesh.warnings.push(format!(
                    "glTF `{name}`: camera `{}` is orthographic, which Penumbra does not have (only perspective \
                     cameras); ignored",
                    node_name(&node)
                )),
            }
        }
        if let Some(l) = node.light() {
            light(&l, &node, &world, name.to_string(), &mut mesh);
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    // A file whose every mesh was refused would be an invisible model: say why instead.
    if mesh.positions.is_empty() && mesh.shared.is_empty() && !mesh.warnings.is_empty() && g.document.meshes().len() > 0
    {
        return Err(format!("no triangles left: {}", mesh.warnings.join("; ")));
    }
    // In the file's order, not the tree's.
    mesh.cameras.sort_by_key(|c| c.index);
    let (has_normals, has_uvs) = flags;
    mesh.normals = has_normals.then_some(normals);
    mesh.uvs = has_uvs.then_some(uvs);
    Ok(mesh)
}

/// The triangles of glTF mesh `m` in its own space, into `geometry`.
fn shared_mesh(
    m: &gltf::Mesh<'_>,
    buffers: &[gltf::buffer::Data],
    uv_transforms: &[Option<UvTransform>],
    geometry: &mut LoadedMesh,
    warnings: &mut Vec<String>,
    file: &str,
) {
    let (mut normals, mut uvs, mut flags) = (Vec::new(), Vec::new(), (false, false));
    for prim in m.primitives() {
        let placed = Transform::default();
        if let Err(e) = primitive(&prim, &placed, buffers, uv_transforms, geometry, &mut normals, &mut uvs, &mut flags)
        {
            warnings.push(format!("glTF `{file}`: mesh `{}`: {e}; skipped", m.name().unwrap_or("")));
        }
    }
    geometry.normals = flags.0.then_some(normals);
    geometry.uvs = flags.1.then_some(uvs);
}

/// The file path a relative URI names: percent escapes decoded (Blender writes a texture
/// `wood grain.png` as `wood%20grain.png`).
fn uri_path(uri: &str) -> Result<String, String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            let b = hex
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("URI `{uri}`: a bad % escape"))?;
            out.push(b);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("URI `{uri}`: not UTF-8 once decoded"))
}

/// The first extension a file requires that the `gltf` crate, as built here, does not read
/// (for an error that names it rather than the crate's list of fields it could not check).
fn unsupported_required(bytes: &[u8]) -> Option<String> {
    let g = gltf::Gltf::from_slice_without_validation(bytes).ok()?;
    g.document
        .extensions_required()
        .find(|e| !gltf::json::extensions::ENABLED_EXTENSIONS.contains(e))
        .map(str::to_string)
}

/// `KHR_texture_transform`: uv' = offset + R·(scale ⊙ uv), R = [[cos r, sin r], [−sin r, cos r]]
/// (rows), which turns the image clockwise by r; the inverse of Blender's conversion of its
/// Mapping node (`io_scene_gltf2/blender/com/conversion.py`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct UvTransform {
    offset: Vec2,
    rotation: f32,
    scale: Vec2,
}

impl UvTransform {
    /// The transform of a texture reference, `None` for the identity.
    fn of(info: &gltf::texture::Info<'_>) -> Result<Option<Self>, String> {
        let Some(t) = info.texture_transform() else { return Ok(None) };
        if t.tex_coord().is_some_and(|c| c != 0) {
            return Err("texture coordinates other than TEXCOORD_0 are not supported".into());
        }
        let u =
            Self { offset: Vec2::from_array(t.offset()), rotation: t.rotation(), scale: Vec2::from_array(t.scale()) };
        if !(u.offset.is_finite() && u.rotation.is_finite() && u.scale.is_finite()) {
            return Err("KHR_texture_transform has a value that is not a finite number".into());
        }
        Ok((u != Self { offset: Vec2::ZERO, rotation: 0.0, scale: Vec2::ONE }).then_some(u))
    }

    fn apply(&self, uv: Vec2) -> Vec2 {
        let (s, c) = self.rotation.sin_cos();
        let p = uv * self.scale;
        self.offset + Vec2::new(c * p.x + s * p.y, -s * p.x + c * p.y)
    }
}

fn node_name(n: &gltf::Node<'_>) -> String {
    n.name().map_or_else(|| format!("#{}", n.index()), str::to_string)
}

/// A `KHR_lights_punctual` light: intensities in candela (point, spot) or lux (directional)
/// become W/sr or W/m² through 683 lm/W; spots and suns shine along the node's −z. `range` is
/// ignored (lights fall off as 1/d² to infinity, as glTF allows), with a warning.
fn light(
    l: &gltf::khr_lights_punctual::Light<'_>,
    node: &gltf::Node<'_>,
    world: &Transform,
    file: String,
    mesh: &mut LoadedMesh,
) {
    use gltf::khr_lights_punctual::Kind;
    let label = l.name().map_or_else(|| node_name(node), str::to_string);
    let intensity = Vec3A::from_array(l.color()).max(Vec3A::ZERO) * (l.intensity().max(0.0) / LUMENS_PER_WATT);
    let axis = world.vector(-Vec3A::Z).normalize_or_zero();
    if l.range().is_some() {
        mesh.warnings.push(format!("glTF `{file}`: light `{label}`: `range` is ignored (no cut-off)"));
    }
    let kind = match l.kind() {
        Kind::Point => FileLightKind::Point,
        Kind::Directional => FileLightKind::Directional { direction: axis },
        Kind::Spot { inner_cone_angle, outer_cone_angle } => {
            // glTF: 0 <= inner < outer <= π/2; clamp what a file gets wrong instead of failing.
            let outer = outer_cone_angle.clamp(0.0, std::f32::consts::FRAC_PI_2);
            let inner = inner_cone_angle.clamp(0.0, outer);
            FileLightKind::Spot { direction: axis, cos_inner: inner.cos(), cos_outer: outer.cos() }
        }
    };
    mesh.lights.push(FileLight { name: label, position: world.point(Vec3A::ZERO), intensity, kind });
}

/// Appends the triangles of one primitive in world space.
fn primitive(
    prim: &gltf::Primitive<'_>,
    world: &Transform,
    buffers: &[gltf::buffer::Data],
    uv_transforms: &[Option<UvTransform>],
    mesh: &mut LoadedMesh,
    normals: &mut Vec<Vec3A>,
    uvs: &mut Vec<Vec2>,
    (has_normals, has_uvs): &mut (bool, bool),
) -> Result<(), String> {
    if prim.mode() != gltf::mesh::Mode::Triangles {
        return Err(format!("primitive mode {:?} is not triangles", prim.mode()));
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let pos: Vec<Vec3A> =
        reader.read_positions().ok_or("a primitive has no positions")?.map(Vec3A::from_array).collect();
    let nrm: Option<Vec<Vec3A>> = reader.read_normals().map(|n| n.map(Vec3A::from_array).collect());
    let tex: Option<Vec<Vec2>> = reader.read_tex_coords(0).map(|t| t.into_f32().map(Vec2::from_array).collect());
    let tan: Option<Vec<Vec4>> = reader.read_tangents().map(|t| t.map(Vec4::from_array).collect());
    if tan.is_some() && mesh.tangents.is_none() {
        mesh.tangents = Some(vec![Vec4::ZERO; mesh.positions.len()]);
    }
    let col: Option<Vec<Vec3A>> = reader.read_colors(0).map(|c| c.into_rgb_f32().map(Vec3A::from_array).collect());
    if col.is_some() && mesh.colors.is_none() {
        mesh.colors = Some(vec![Vec3A::ONE; mesh.positions.len()]);
    }
    let idx: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..pos.len() as u32).collect(),
    };
    if let Some(bad) = idx.iter().find(|&&i| i as usize >= pos.len()) {
        return Err(format!("index {bad} is past the {} vertices", pos.len()));
    }
    let mat = prim.material().index().map_or(u32::MAX, |i| i as u32);
    let uvt = prim.material().index().and_then(|i| uv_transforms.get(i).copied().flatten());
    // Mirroring transforms flip the winding: swap two corners to keep the outside out.
    let order = if world.mirrors() { [0, 2, 1] } else { [0, 1, 2] };
    let start_tris = mesh.material_of.len();
    for tri in idx.chunks_exact(3) {
        let corners = order.map(|k| tri[k] as usize);
        let p = corners.map(|i| world.point(pos[i]));
        if !p.iter().all(|v| v.is_finite()) {
            return Err("a vertex is not finite".into());
        }
        mesh.positions.extend(p);
        let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        match &nrm {
            Some(n) => normals.extend(corners.map(|i| world.normal(n[i]).normalize_or_zero())),
            None => normals.extend([face; 3]),
        }
        match &tex {
            Some(t) => uvs.extend(corners.map(|i| uvt.map_or(t[i], |u| u.apply(t[i])))),
            None => uvs.extend([Vec2::ZERO; 3]),
        }
        if let Some(out) = &mut mesh.tangents {
            // A mirroring transform turns the bitangent the other way: flip the handedness.
            let hand = if world.mirrors() { -1.0 } else { 1.0 };
            out.extend(corners.map(|i| {
                tan.as_ref().and_then(|t| t.get(i)).map_or(Vec4::ZERO, |t| {
                    let xyz = world.vector(t.truncate().into()).normalize_or_zero();
                    if xyz == Vec3A::ZERO || !t.w.is_finite() { Vec4::ZERO } else { xyz.extend(hand * t.w.signum()) }
                })
            }));
        }
        if let Some(out) = &mut mesh.colors {
            out.extend(corners.map(|i| {
                col.as_ref()
                    .and_then(|c| c.get(i))
                    .map_or(Vec3A::ONE, |&c| if c.is_finite() { c.max(Vec3A::ZERO) } else { Vec3A::ONE })
            }));
        }
        mesh.material_of.push(mat);
    }
    *has_normals |= nrm.is_some() && mesh.material_of.len() > start_tris;
    *has_uvs |= tex.is_some();
    Ok(())
}

/// Decodes the images a file's materials use, once per (image, colour space, sampler).
struct Images<'a> {
    path: &'a Path,
    dir: &'a Path,
    cache: &'a MeshCache,
    buffers: &'a [gltf::buffer::Data],
    loaded: HashMap<(usize, Decode, [Wrap; 2]), Arc<Texture>>,
}

impl Images<'_> {
    fn texture(&mut self, info: &gltf::texture::Info<'_>, decode: Decode) -> Result<Arc<Texture>, String> {
        if info.tex_coord() != 0 {
            return Err("texture coordinates other than TEXCOORD_0 are not supported".into());
        }
        self.view(info.texture(), decode)
    }

    /// The image of texture `t` with its sampler's wrap modes.
    fn view(&mut self, t: gltf::texture::Texture<'_>, decode: Decode) -> Result<Arc<Texture>, String> {
        let wrap = [t.sampler().wrap_s(), t.sampler().wrap_t()].map(|w| match w {
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        });
        let image = t.source();
        let key = (image.index(), decode, wrap);
        if let Some(t) = self.loaded.get(&key) {
            return Ok(t.clone());
        }
        let tex = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let data = &self.buffers[view.buffer().index()].0;
                let bytes = data.get(view.offset()..view.offset() + view.length()).ok_or("image view out of range")?;
                let img = crate::texture::decode_image(bytes)
                    .map_err(|e| format!("image {} in `{}`: {e}", image.index(), self.path.display()))?;
                Arc::new(Texture::from_image(&img, decode, wrap))
            }
            gltf::image::Source::Uri { uri, .. } if uri.starts_with("data:") => {
                return Err(format!("image {} is a data URI (not supported; use a .glb or a file)", image.index()));
            }
            gltf::image::Source::Uri { uri, .. } => self.cache.texture(&self.dir.join(uri_path(uri)?), decode, wrap)?,
        };
        self.loaded.insert(key, tex.clone());
        Ok(tex)
    }
}

/// A glTF material in Penumbra's terms: its factors mapped by [`Pbr::lobes`]; with a
/// metallic-roughness or transmission texture, also the [`Pbr`] parameters that map them per
/// hit (the base colour texture then goes with them). With it, the `KHR_texture_transform` its
/// triangles' coordinates take: that of its base colour texture (else of its first transformed
/// one), applied when the triangles are loaded, so textures of one material with different
/// transforms get a warning.
fn material(
    m: &gltf::Material<'_>,
    images: &mut Images<'_>,
    textures: &mut Vec<Arc<Texture>>,
    warnings: &mut Vec<String>,
) -> Result<(FileMaterial, Option<UvTransform>), String> {
    let pbr = m.pbr_metallic_roughness();
    let [r, g, b, alpha] = pbr.base_color_factor();
    // KHR_materials_specular: the dielectric reflectance F0 = 0.04 (ior 1.5) scaled by the
    // factor and colour; factor 0 means no specular layer at all.
    let (spec_factor, spec_color) =
        m.specular().map_or((1.0, Vec3A::ONE), |s| (s.specular_factor(), Vec3A::from_array(s.specular_color_factor())));
    let ior = m.ior().unwrap_or(1.5);
    let f0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
    let spec_factor = spec_factor.clamp(0.0, 1.0);
    let factors = Pbr {
        base: Vec3A::new(r, g, b).max(Vec3A::ZERO),
        metallic: pbr.metallic_factor().clamp(0.0, 1.0),
        roughness: pbr.roughness_factor(),
        transmission: m.transmission().map_or(0.0, |t| t.transmission_factor()).clamp(0.0, 1.0),
        dielectric_spec: spec_color * (f0 * spec_factor),
        spec_factor,
        base_texture: None,
        metallic_roughness_texture: None,
        transmission_texture: None,
    };
    let lobes = factors.lobes(Vec3A::ONE, 1.0, 1.0, 1.0);
    let mut desc = MaterialDesc { diffuse: Some(lobes.kd.to_array()), ..MaterialDesc::default() };
    if factors.transmits() {
        desc.k_transmitted = Some(Weight::Rgb(lobes.kt.to_array()));
        desc.k_reflected = Some(Weight::Scalar(spec_factor));
        desc.fresnel = true;
        desc.ior = Some(ior.max(1e-3));
        desc.gloss_n = lobes.gloss_n;
        desc.translucency_n = lobes.translucency_n;
    } else if lobes.kr.max_element() > 0.0 {
        desc.k_reflected = Some(Weight::Rgb(lobes.kr.to_array()));
        desc.gloss_n = lobes.gloss_n;
    }
    let strength = m.emissive_strength().unwrap_or(1.0).max(0.0);
    let emission = Vec3A::from_array(m.emissive_factor()).max(Vec3A::ZERO) * strength;
    desc.emission = (emission.max_element() > 0.0).then(|| emission.to_array());
    let mut slot = |info: Option<gltf::texture::Info<'_>>, decode: Decode| -> Result<Option<usize>, String> {
        let Some(info) = info else { return Ok(None) };
        textures.push(images.texture(&info, decode)?);
        Ok(Some(textures.len() - 1))
    };
    let base_texture = slot(pbr.base_color_texture(), Decode::Srgb)?;
    let emission_texture = if desc.emission.is_some() { slot(m.emissive_texture(), Decode::Srgb)? } else { None };
    // Metallic and roughness only matter where there is a metal or a lobe to shape; a
    // transmission texture only where the factor transmits.
    let mr = if lobes.kr.max_element() > 0.0 || factors.metallic > 0.0 {
        slot(pbr.metallic_roughness_texture(), Decode::Linear)?
    } else {
        None
    };
    let tr = if factors.transmits() {
        slot(m.transmission().and_then(|t| t.transmission_texture()), Decode::Linear)?
    } else {
        None
    };
    let (diffuse_texture, per_hit) = if mr.is_some() || tr.is_some() {
        let idx = |t: Option<usize>| t.map(|t| t as u32);
        let p = Pbr {
            base_texture: idx(base_texture),
            metallic_roughness_texture: idx(mr),
            transmission_texture: idx(tr),
            ..factors
        };
        (None, Some(p))
    } else {
        (base_texture, None)
    };
    let name = m.name().map_or_else(|| format!("material#{}", m.index().unwrap_or(0)), str::to_string);
    let infos = [
        pbr.base_color_texture(),
        m.emissive_texture(),
        pbr.metallic_roughness_texture(),
        m.transmission().and_then(|t| t.transmission_texture()),
    ];
    let mut uvt: Option<Option<UvTransform>> = None;
    for info in infos.iter().flatten() {
        let t = UvTransform::of(info)?;
        match uvt {
            None => uvt = Some(t),
            Some(first) if first != t => {
                warnings.push(format!(
                    "material `{name}`: its textures have different KHR_texture_transforms; all take the first's"
                ));
                break;
            }
            Some(_) => {}
        }
    }
    let cutoff = match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => None,
        gltf::material::AlphaMode::Mask => Some(m.alpha_cutoff().unwrap_or(0.5)),
        gltf::material::AlphaMode::Blend => {
            warnings.push(format!("material `{name}`: alphaMode BLEND is drawn as MASK with cutoff 0.5"));
            Some(0.5)
        }
    };
    let alpha = match cutoff {
        None => None,
        Some(cutoff) => {
            let texture = match pbr.base_color_texture() {
                Some(info) => {
                    textures.push(images.texture(&info, Decode::Alpha)?);
                    Some(textures.len() - 1)
                }
                None => None,
            };
            Some(FileAlpha { factor: alpha.clamp(0.0, 1.0), texture, cutoff })
        }
    };
    let normal_map = match m.normal_texture() {
        Some(n) => {
            if n.tex_coord() != 0 {
                return Err("texture coordinates other than TEXCOORD_0 are not supported".into());
            }
            let tex = images.view(n.texture(), Decode::Linear)?;
            textures.push(tex);
            Some((textures.len() - 1, n.scale()))
        }
        None => None,
    };
    let fm = FileMaterial {
        name,
        desc,
        diffuse_texture,
        emission_texture,
        pbr: per_hit,
        alpha,
        normal_map,
        vertex_colors: false,
    };
    Ok((fm, uvt.flatten()))
}
