//! What Blender's glTF exporter writes that hand-made files rarely do: texture file names
//! with percent escapes, `KHR_texture_transform` (from a Mapping node), a camera's aspect
//! ratio and orthographic cameras, and required extensions Penumbra does not read (Draco).
//! The files are made here, small and synthetic, in the shapes `bench/cycles/exports.py`
//! finds Blender 4.5 writing.

use glam::{Vec2, Vec3A};
use penumbra_core::accel::Owner;
use penumbra_core::interaction::Ray;
use penumbra_core::{MeshCache, Scene, Stats};
use std::path::{Path, PathBuf};

/// A test's scratch folder, removed when it is dropped.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("penumbra-blender-{name}-")).tempdir().unwrap()
}

/// A unit quad in z = 0 (x, y in [0, 1]), facing +z, with uv = (x, 1 − y) and a material whose
/// base colour is the image `image_uri` (a 4 × 4 PNG of distinct texels, written as
/// `image_file`) under the texture-info extensions `info_ext`; a perspective camera of
/// aspect 0.75 and an orthographic one. Extra top-level JSON goes in `extra`.
fn quad_file(d: &Path, image_file: &str, image_uri: &str, info_ext: &str, extra: &str) -> PathBuf {
    let mut img = image::RgbImage::new(4, 4);
    for (x, y, p) in img.enumerate_pixels_mut() {
        *p = image::Rgb([(x * 60 + 20) as u8, (y * 60 + 20) as u8, 128]);
    }
    img.save(d.join(image_file)).unwrap();
    let mut bin = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for t in [[0.0f32, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]] {
        t.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend(i.to_le_bytes());
    }
    std::fs::write(d.join("quad.bin"), &bin).unwrap();
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0, 1, 2]}}],
  "nodes": [{{"mesh": 0}}, {{"camera": 0, "translation": [0.5, 0.5, 3]}}, {{"camera": 1, "name": "flat", "translation": [0.5, 0.5, 3]}}],
  "cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.6, "aspectRatio": 0.75, "znear": 0.1}}}},
              {{"type": "orthographic", "orthographic": {{"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}}}],
  "meshes": [{{"name": "quad", "primitives": [{{"attributes": {{"POSITION": 0, "TEXCOORD_0": 1}}, "indices": 2, "material": 0}}]}}],
  "materials": [{{"name": "mapped", "pbrMetallicRoughness": {{"baseColorTexture": {{"index": 0 {info_ext}}}, "metallicFactor": 0}},
                 "extensions": {{"KHR_materials_specular": {{"specularFactor": 0}}}}}}],
  "textures": [{{"source": 0, "sampler": 0}}], "samplers": [{{"magFilter": 9729, "wrapS": 10497, "wrapT": 10497}}],
  "images": [{{"uri": "{image_uri}"}}],
  "buffers": [{{"uri": "quad.bin", "byteLength": {len}}}],
  "bufferViews": [{{"buffer": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 32}},
                  {{"buffer": 0, "byteOffset": 80, "byteLength": 12}}],
  "accessors": [{{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
                {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"}},
                {{"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}}]
  {extra}}}"#,
        len = bin.len()
    );
    let path = d.join("quad.gltf");
    std::fs::write(&path, json).unwrap();
    path
}

/// The diffuse albedo where a ray down −z hits the quad at (x, y).
fn albedo_at(s: &Scene, x: f32, y: f32) -> Vec3A {
    let ray = Ray::new(Vec3A::new(x, y, 2.0), -Vec3A::Z, 0.0);
    let hit = s.accel.intersect_ray(&ray, &mut Stats::default()).expect("the quad");
    let Owner::Surface(m) = hit.owner else { panic!("{:?}", hit.owner) };
    s.material_at(m, &hit, &ray).kd
}

#[test]
fn texture_names_with_percent_escapes_load_and_bad_escapes_are_errors() {
    let tmp = scratch("uri");
    let d = tmp.path();
    let path = quad_file(d, "wood grain.png", "wood%20grain.png", "", "");
    let s = Scene::load(&path).expect("a texture named with %20 loads");
    assert_eq!(s.textures.len(), 1);
    for bad in ["wood%2", "wood%zz.png", "wood%FF.png"] {
        let path = quad_file(d, "plain.png", bad, "", "");
        let e = Scene::load(&path).err().expect(bad).to_string();
        assert!(e.contains("quad.gltf") && e.contains(&format!("URI `{bad}`")), "{e}");
    }
}

#[test]
fn khr_texture_transform_moves_the_coordinates_as_blender_means_it() {
    let tmp = scratch("uvt");
    let d = tmp.path();
    let plain = Scene::load(&quad_file(d, "t.png", "t.png", "", "")).unwrap();
    let t = &plain.textures[0];
    // Texel centres: uv (x, 1 − y) on the quad; without a transform the hit's texel is uv's.
    let (x, y) = (0.125, 0.625);
    assert_eq!(albedo_at(&plain, x, y), t.sample(Vec2::new(x, 1.0 - y)));
    // uv' = offset + R·(scale ⊙ uv), R = [[cos r, sin r], [−sin r, cos r]]: Blender's Mapping
    // node of rotation r (its exporter's conversion, inverted).
    for (offset, r, scale) in
        [([0.25f32, 0.0f32], 0.0f32, [0.5f32, 0.5f32]), ([0.0, 1.0], std::f32::consts::FRAC_PI_2, [1.0, 1.0])]
    {
        let ext = format!(
            r#", "extensions": {{"KHR_texture_transform": {{"offset": [{}, {}], "rotation": {r}, "scale": [{}, {}]}}}}"#,
            offset[0], offset[1], scale[0], scale[1]
        );
        let used = r#", "extensionsUsed": ["KHR_texture_transform", "KHR_materials_specular"]"#;
        let s = Scene::load(&quad_file(d, "t.png", "t.png", &ext, used)).unwrap();
        let uv = Vec2::new(x, 1.0 - y) * Vec2::from_array(scale);
        let (sn, c) = r.sin_cos();
        let want = Vec2::from_array(offset) + Vec2::new(c * uv.x + sn * uv.y, -sn * uv.x + c * uv.y);
        let got = albedo_at(&s, x, y);
        assert!((got - t.sample(want)).abs().max_element() < 1e-5, "{got} vs {} at {want}", t.sample(want));
        assert!((got - t.sample(Vec2::new(x, 1.0 - y))).abs().max_element() > 0.05, "the transform moved the texel");
    }
}

#[test]
fn a_models_camera_gives_the_image_its_aspect_and_orthographic_cameras_are_named() {
    let tmp = scratch("cam");
    let d = tmp.path();
    let path = quad_file(d, "t.png", "t.png", "", "");
    let s = Scene::load_model(&path, &MeshCache::default(), None).unwrap();
    assert_eq!((s.desc.render.width, s.desc.render.height), (270, 360), "aspect 0.75 at the default height");
    let notes = s.notes.join("\n");
    assert!(notes.contains("camera `flat` is orthographic") && notes.contains("ignored"), "{notes}");
}

#[test]
fn a_required_extension_penumbra_does_not_read_is_named() {
    let tmp = scratch("draco");
    let d = tmp.path();
    let used =
        r#", "extensionsUsed": ["KHR_draco_mesh_compression"], "extensionsRequired": ["KHR_draco_mesh_compression"]"#;
    let e = Scene::load(&quad_file(d, "t.png", "t.png", "", used)).err().expect("Draco").to_string();
    assert!(e.contains("quad.gltf") && e.contains("requires the extension `KHR_draco_mesh_compression`"), "{e}");
    assert!(e.contains("without Draco compression"), "{e}");
}

/// A unit quad in z = 0 facing +z whose corners (0,0), (1,0), (1,1), (0,1) are red, green,
/// blue and white (glTF `COLOR_0`, as Blender writes a Color Attribute: unsigned shorts,
/// normalised, RGBA), with a grey base colour; placed by one node, or by two (`shared`).
fn coloured_quad(d: &Path, colours: bool, shared: bool) -> PathBuf {
    let mut bin = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for c in [[65535u16, 0, 0, 65535], [0, 65535, 0, 65535], [0, 0, 65535, 65535], [65535; 4]] {
        c.iter().for_each(|v| bin.extend(v.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend(i.to_le_bytes());
    }
    let name = format!("coloured-{colours}-{shared}");
    std::fs::write(d.join(format!("{name}.bin")), &bin).unwrap();
    let attributes = if colours { r#"{"POSITION": 0, "COLOR_0": 1}"# } else { r#"{"POSITION": 0}"# };
    let nodes = if shared { r#"[{"mesh": 0}, {"mesh": 0, "translation": [5, 0, 0]}]"# } else { r#"[{"mesh": 0}]"# };
    let roots = if shared { "[0, 1]" } else { "[0]" };
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": {roots}}}], "nodes": {nodes},
  "meshes": [{{"primitives": [{{"attributes": {attributes}, "indices": 2, "material": 0}}]}}],
  "materials": [{{"name": "painted", "pbrMetallicRoughness": {{"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0}},
                 "extensions": {{"KHR_materials_specular": {{"specularFactor": 0}}}}}}],
  "buffers": [{{"uri": "{name}.bin", "byteLength": {len}}}],
  "bufferViews": [{{"buffer": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 32}},
                  {{"buffer": 0, "byteOffset": 80, "byteLength": 12}}],
  "accessors": [{{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
                {{"bufferView": 1, "componentType": 5123, "normalized": true, "count": 4, "type": "VEC4"}},
                {{"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}}]}}"#,
        len = bin.len()
    );
    let path = d.join(format!("{name}.gltf"));
    std::fs::write(&path, json).unwrap();
    path
}

#[test]
fn vertex_colours_multiply_the_base_colour_where_they_are_interpolated() {
    let tmp = scratch("colours");
    let d = tmp.path();
    let plain = Scene::load(&coloured_quad(d, false, false)).unwrap();
    assert!(!plain.features.hit_lookups, "a file without colours or textures looks nothing up per hit");
    for shared in [false, true] {
        let s = Scene::load(&coloured_quad(d, true, shared)).unwrap();
        assert!(s.notes.iter().all(|n| !n.contains("COLOR_0")), "{:?}", s.notes);
        // Barycentric weights of the first triangle (corners 0, 1, 2) at these points.
        for (x, y, w) in [(0.75, 0.25, [0.25, 0.5, 0.25]), (0.9, 0.1, [0.1, 0.8, 0.1]), (0.5, 0.4, [0.5, 0.1, 0.4])] {
            let want = Vec3A::new(w[0], w[1], w[2]) * albedo_at(&plain, x, y);
            let got = albedo_at(&s, x, y);
            assert!((got - want).abs().max_element() < 1e-4, "at ({x}, {y}), shared {shared}: {got} vs {want}");
            if shared {
                let second = albedo_at(&s, x + 5.0, y);
                assert!((second - want).abs().max_element() < 1e-4, "the second placement: {second} vs {want}");
            }
        }
        // The white corner of the second triangle keeps the base colour.
        let near_white = albedo_at(&s, 0.02, 0.97);
        assert!((near_white - albedo_at(&plain, 0.02, 0.97)).abs().max_element() < 0.03, "{near_white}");
    }
}
