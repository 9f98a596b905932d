//! glTF metallic-roughness and transmission textures: the lobes a hit gets where the texture
//! reads metal or dielectric, rough or smooth, transmitting or not, against the mapping of
//! the same factors without textures; and that materials without them stay borrowed (no work
//! per hit); normal maps in the tangent frame of the texture coordinates.

use glam::Vec3A;
use penumbra_core::accel::Owner;
use penumbra_core::bsdf::{Reflection, Transmission};
use penumbra_core::interaction::Ray;
use penumbra_core::material::Material;
use penumbra_core::scene::gloss_n_of_roughness;
use penumbra_core::{Scene, Stats};
use std::borrow::Cow;
use std::path::PathBuf;
use tempfile::TempDir;

/// A 2 × 1 linear PNG: the left texel `left`, the right one `right`.
fn png(path: &std::path::Path, left: [u8; 3], right: [u8; 3]) {
    let mut img = image::RgbImage::new(2, 1);
    img.put_pixel(0, 0, image::Rgb(left));
    img.put_pixel(1, 0, image::Rgb(right));
    img.save(path).expect("png");
}

/// A glTF file of a 2 × 2 floor (y = 0, u along x from 0 at x = −1 to 1 at x = 1) with the
/// material JSON `material`, beside `mr.png` and `tr.png`, in the returned scratch folder
/// (removed when it is dropped).
fn floor(name: &str, material: &str) -> (TempDir, PathBuf) {
    floor_with(name, material, None)
}

/// [`floor`], with every vertex's `TANGENT` set to `tangent` if given.
fn floor_with(name: &str, material: &str, tangent: Option<[f32; 4]>) -> (TempDir, PathBuf) {
    let scratch = tempfile::Builder::new().prefix(&format!("penumbra-pbr-{name}-")).tempdir().expect("temp dir");
    let dir = scratch.path();
    // Left texel: metal (B = 1) of roughness 0.5 (G); right: dielectric of roughness 1.
    png(&dir.join("mr.png"), [0, 128, 255], [0, 255, 0]);
    // Left texel transmits, the right one does not.
    png(&dir.join("tr.png"), [255, 0, 0], [0, 0, 0]);
    // Normals turned 30° towards +u (left texel) and towards the image's up (right texel).
    png(&dir.join("nm.png"), [191, 128, 238], [128, 191, 238]);
    let mut bin = Vec::new();
    for p in [[-1.0f32, 0.0, -1.0], [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]] {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for uv in [[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
        uv.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 2, 1, 0, 3, 2] {
        bin.extend(i.to_le_bytes());
    }
    // (After the indices' 12 bytes, 4-aligned at 92.)
    let (tan_attr, tan_view, tan_acc) = match tangent {
        None => (String::new(), String::new(), String::new()),
        Some(t) => {
            for _ in 0..4 {
                t.iter().for_each(|c| bin.extend(c.to_le_bytes()));
            }
            (
                r#", "TANGENT": 3"#.to_string(),
                r#", {"buffer": 0, "byteOffset": 92, "byteLength": 64}"#.to_string(),
                r#", {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC4"}"#.to_string(),
            )
        }
    };
    std::fs::write(dir.join("floor.bin"), &bin).expect("bin");
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "extensionsUsed": ["KHR_materials_transmission"],
  "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0, "TEXCOORD_0": 1{tan_attr}}}, "indices": 2, "material": 0}}]}}],
  "materials": [{material}],
  "images": [{{"uri": "mr.png"}}, {{"uri": "tr.png"}}, {{"uri": "nm.png"}}],
  "samplers": [{{"wrapS": 33071, "wrapT": 33071}}, {{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}}],
  "textures": [{{"source": 0, "sampler": 0}}, {{"source": 1, "sampler": 0}}, {{"source": 2, "sampler": 1}}],
  "buffers": [{{"uri": "floor.bin", "byteLength": {len}}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 32}},
                  {{"buffer": 0, "byteOffset": 80, "byteLength": 12}}{tan_view}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, 0, -1], "max": [1, 0, 1]}},
    {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"}},
    {{"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}}{tan_acc}
  ]
}}"#,
        len = bin.len()
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).expect("gltf");
    (scratch, path)
}

/// The material a ray straight down onto the floor at x gets.
fn material_at(scene: &Scene, x: f32) -> Cow<'_, Material> {
    let ray = Ray::new(Vec3A::new(x, 1.0, 0.1), Vec3A::NEG_Y, 0.0);
    let hit = scene.accel.intersect_ray(&ray, &mut Stats::default()).expect("the floor");
    let Owner::Surface(m) = hit.owner else { panic!("not a surface") };
    scene.material_at(m, &hit, &ray)
}

fn close(a: Vec3A, b: Vec3A) -> bool {
    (a - b).abs().max_element() < 1e-5
}

#[test]
fn metallic_roughness_textures_shape_the_lobes_per_hit() {
    let (_dir, file) = floor(
        "mr",
        r#"{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1], "metallicFactor": 1, "roughnessFactor": 1,
            "metallicRoughnessTexture": {"index": 0}}}"#,
    );
    let scene = Scene::load(&file).expect("floor");
    assert_eq!(scene.pbr.len(), 1);
    assert!(scene.features.hit_lookups);
    let base = Vec3A::new(0.8, 0.6, 0.4);
    // Left: metal, k_r = base colour, roughness 128/255.
    let metal = material_at(&scene, -0.9);
    assert!(close(metal.kd, Vec3A::ZERO) && close(metal.kr, base), "{metal:?}");
    assert_eq!(metal.reflection, Reflection::from_exponent(gloss_n_of_roughness(128.0 / 255.0)));
    // Right: a dielectric of roughness 1 (the F0 = 0.04 specular layer).
    let plastic = material_at(&scene, 0.9);
    assert!(close(plastic.kd, base * 0.96) && close(plastic.kr, Vec3A::splat(0.04)), "{plastic:?}");
    assert_eq!(plastic.reflection, Reflection::Gloss(2.0));
    // Halfway, the bilinear blend: metallic ½, roughness between.
    let mid = material_at(&scene, 0.0);
    assert!(close(mid.kr, Vec3A::splat(0.04) * 0.5 + base * 0.5), "{mid:?}");
}

#[test]
fn a_transmission_texture_makes_glass_where_it_reads_one() {
    let (_dir, file) = floor(
        "tr",
        r#"{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0, "roughnessFactor": 0},
            "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1, "transmissionTexture": {"index": 1}}}}"#,
    );
    let scene = Scene::load(&file).expect("floor");
    let glass = material_at(&scene, -0.9);
    assert!(close(glass.kt, Vec3A::ONE) && close(glass.kd, Vec3A::ZERO) && glass.fresnel, "{glass:?}");
    assert_eq!((glass.reflection, glass.transmission), (Reflection::Mirror, Transmission::Clear));
    // Where the texture reads 0, the same dielectric's diffuse base shows under its Fresnel coat.
    let opaque = material_at(&scene, 0.9);
    assert!(close(opaque.kt, Vec3A::ZERO) && close(opaque.kd, Vec3A::splat(0.96)), "{opaque:?}");
}

#[test]
fn factors_without_textures_map_as_before_and_cost_nothing_per_hit() {
    // The same material without its texture: lobes from the factors at load, nothing per hit.
    let (_dir, file) = floor(
        "plain",
        r#"{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1], "metallicFactor": 1, "roughnessFactor": 0.5}}"#,
    );
    let scene = Scene::load(&file).expect("floor");
    assert!(scene.pbr.is_empty() && scene.textures.is_empty() && !scene.features.hit_lookups);
    let m = material_at(&scene, 0.3);
    assert!(matches!(m, Cow::Borrowed(_)), "a material without textures is not copied per hit");
    assert!(close(m.kr, Vec3A::new(0.8, 0.6, 0.4)) && close(m.kd, Vec3A::ZERO));
    assert_eq!(m.reflection, Reflection::from_exponent(gloss_n_of_roughness(0.5)));
}

/// The shading normal a ray straight down onto the floor at x sees.
fn shading_normal_at(scene: &Scene, x: f32) -> Vec3A {
    let ray = Ray::new(Vec3A::new(x, 1.0, 0.1), Vec3A::NEG_Y, 0.0);
    scene.accel.intersect_ray(&ray, &mut Stats::default()).expect("the floor").surface.ns
}

#[test]
fn a_normal_map_turns_the_shading_normal_in_the_tangent_frame() {
    let (_dir, file) = floor(
        "nm",
        r#"{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1]}, "normalTexture": {"index": 2}}"#,
    );
    let scene = Scene::load(&file).expect("floor");
    let (s30, c30) = (0.5f32, 0.75f32.sqrt());
    // Red: towards +u, which grows along +x.
    let n = shading_normal_at(&scene, -0.9);
    assert!((n - Vec3A::new(s30, c30, 0.0)).length() < 0.01, "{n}");
    // Green: towards the image's up, v shrinking, which is −z here.
    let n = shading_normal_at(&scene, 0.9);
    assert!((n - Vec3A::new(0.0, c30, -s30)).length() < 0.01, "{n}");
    // The geometric normal stays; the model is an instance (its own BVH applies the map).
    let ray = Ray::new(Vec3A::new(0.9, 1.0, 0.1), Vec3A::NEG_Y, 0.0);
    let hit = scene.accel.intersect_ray(&ray, &mut Stats::default()).unwrap();
    assert!((hit.surface.ng - Vec3A::Y).length() < 1e-6);
    assert_eq!(scene.accel.instances().0.len(), 1);
    // Its scale shrinks the tilt: scale 0 is the unmapped normal.
    let (_flat_dir, flat) = floor(
        "nm0",
        r#"{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1]}, "normalTexture": {"index": 2, "scale": 0}}"#,
    );
    let n = shading_normal_at(&Scene::load(&flat).expect("floor"), -0.9);
    assert!((n - Vec3A::Y).length() < 1e-6, "{n}");
}

#[test]
fn a_normal_map_uses_the_files_tangents_where_it_has_them() {
    let nm = r#"{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1]}, "normalTexture": {"index": 2}}"#;
    let (s30, c30) = (0.5f32, 0.75f32.sqrt());
    // Tangents along +x with w = 1: the frame the triangles' coordinates give (B = N × T = −z).
    let (_same_dir, same_gltf) = floor_with("tan-x", nm, Some([1.0, 0.0, 0.0, 1.0]));
    let same = Scene::load(&same_gltf).expect("floor");
    let (_own_dir, own_gltf) = floor("tan-none", nm);
    let own = Scene::load(&own_gltf).expect("floor");
    for x in [-0.9, 0.9] {
        assert!((shading_normal_at(&same, x) - shading_normal_at(&own, x)).length() < 1e-5);
    }
    // Tangents along +z: red (towards T) turns the normal towards +z, green (towards
    // B = N × T = +x) towards +x; w = −1 turns B over.
    let (_turned_dir, turned_gltf) = floor_with("tan-z", nm, Some([0.0, 0.0, 1.0, 1.0]));
    let turned = Scene::load(&turned_gltf).expect("floor");
    let n = shading_normal_at(&turned, -0.9);
    assert!((n - Vec3A::new(0.0, c30, s30)).length() < 0.01, "{n}");
    let n = shading_normal_at(&turned, 0.9);
    assert!((n - Vec3A::new(s30, c30, 0.0)).length() < 0.01, "{n}");
    let (_flipped_dir, flipped_gltf) = floor_with("tan-zw", nm, Some([0.0, 0.0, 1.0, -1.0]));
    let flipped = Scene::load(&flipped_gltf).expect("floor");
    let n = shading_normal_at(&flipped, 0.9);
    assert!((n - Vec3A::new(-s30, c30, 0.0)).length() < 0.01, "{n}");
}
