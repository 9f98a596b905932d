//! glTF cut-outs (`alphaMode` `MASK`, and `BLEND` drawn as one): closest-hit and shadow rays
//! pass where the coverage is below the cutoff and stop where it is not; a material cut away
//! everywhere loses its triangles; scenes without cut-outs keep their meshes in world space.

use glam::Vec3A;
use penumbra_core::accel::Owner;
use penumbra_core::interaction::Ray;
use penumbra_core::shape::Shape;
use penumbra_core::{Scene, Stats};
use std::path::PathBuf;
use tempfile::TempDir;

/// A glTF file of a floor (y = 0) under a leaf (y = 1), both 2 × 2 with u along x, the leaf of
/// material `leaf` (JSON), beside `leaf.png`: RGBA, alpha 0 in the left texel, 1 in the right.
/// The files live in the returned scratch folder, removed when it is dropped.
fn leaf_over_floor(name: &str, leaf: &str) -> (TempDir, PathBuf) {
    let scratch = tempfile::Builder::new().prefix(&format!("penumbra-alpha-{name}-")).tempdir().expect("temp dir");
    let dir = scratch.path();
    let mut img = image::RgbaImage::new(2, 1);
    img.put_pixel(0, 0, image::Rgba([40, 200, 40, 0]));
    img.put_pixel(1, 0, image::Rgba([40, 200, 40, 255]));
    img.save(dir.join("leaf.png")).expect("png");
    let mut bin = Vec::new();
    for y in [0.0f32, 1.0] {
        for p in [[-1.0f32, y, -1.0], [1.0, y, -1.0], [1.0, y, 1.0], [-1.0, y, 1.0]] {
            p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
        }
    }
    for uv in [[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
        uv.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 2, 1, 0, 3, 2] {
        bin.extend(i.to_le_bytes());
    }
    std::fs::write(dir.join("quads.bin"), &bin).expect("bin");
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0, "scenes": [{{"nodes": [0, 1]}}], "nodes": [{{"mesh": 0}}, {{"mesh": 1}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 3, "material": 0}}]}},
             {{"primitives": [{{"attributes": {{"POSITION": 1, "TEXCOORD_0": 2}}, "indices": 3, "material": 1}}]}}],
  "materials": [{{"name": "floor"}}, {leaf}],
  "images": [{{"uri": "leaf.png"}}],
  "samplers": [{{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}}],
  "textures": [{{"source": 0, "sampler": 0}}],
  "buffers": [{{"uri": "quads.bin", "byteLength": {len}}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 48}},
                  {{"buffer": 0, "byteOffset": 96, "byteLength": 32}}, {{"buffer": 0, "byteOffset": 128, "byteLength": 12}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, 0, -1], "max": [1, 0, 1]}},
    {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, 1, -1], "max": [1, 1, 1]}},
    {{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}},
    {{"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ]
}}"#,
        len = bin.len()
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).expect("gltf");
    (scratch, path)
}

/// Height of the first surface a ray straight down at x meets, if any.
fn first_hit_height(scene: &Scene, x: f32) -> Option<f32> {
    let ray = Ray::new(Vec3A::new(x, 2.0, 0.1), Vec3A::NEG_Y, 0.0);
    let hit = scene.accel.intersect_ray(&ray, &mut Stats::default())?;
    assert!(matches!(hit.owner, Owner::Surface(_)));
    Some(ray.at(hit.surface.t).y)
}

/// Whether a shadow ray from the floor at x straight up is blocked below y = 2.
fn shadowed(scene: &Scene, x: f32) -> bool {
    scene.accel.occluded(Vec3A::new(x, 1e-3, 0.1), Vec3A::Y, 0.0, 2.0, 0.0, &mut Stats::default())
}

const TEXTURED: &str = r#"{"name": "leaf", "alphaMode": "MASK", "alphaCutoff": 0.5,
    "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}"#;

#[test]
fn rays_pass_through_a_cut_out_and_stop_where_it_is_covered() {
    let (_dir, gltf) = leaf_over_floor("mask", TEXTURED);
    let scene = Scene::load(&gltf).expect("scene");
    // Left of the middle, the leaf's coverage is below ½: the floor is seen and lit.
    assert_eq!(first_hit_height(&scene, -0.9), Some(0.0));
    assert!(!shadowed(&scene, -0.9));
    // Right of it the leaf is there, for camera and shadow rays alike.
    assert_eq!(first_hit_height(&scene, 0.9), Some(1.0));
    assert!(shadowed(&scene, 0.9));
    // The coverage is bilinear: the edge lies where it crosses the cutoff, at u = ½.
    assert_eq!(first_hit_height(&scene, -0.05), Some(0.0));
    assert_eq!(first_hit_height(&scene, 0.05), Some(1.0));
}

#[test]
fn blend_is_drawn_as_a_mask_with_a_note() {
    let blend = TEXTURED.replace(r#""alphaMode": "MASK", "alphaCutoff": 0.5"#, r#""alphaMode": "BLEND""#);
    let (_dir, gltf) = leaf_over_floor("blend", &blend);
    let scene = Scene::load(&gltf).expect("scene");
    assert_eq!(first_hit_height(&scene, -0.9), Some(0.0));
    assert_eq!(first_hit_height(&scene, 0.9), Some(1.0));
    assert!(scene.notes.iter().any(|n| n.contains("BLEND") && n.contains("MASK")), "{:?}", scene.notes);
}

#[test]
fn a_material_cut_away_everywhere_has_no_triangles_and_opaque_ones_cost_nothing() {
    let gone = r#"{"name": "leaf", "alphaMode": "MASK", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.2]}}"#;
    let (_gone_dir, gltf) = leaf_over_floor("gone", gone);
    let scene = Scene::load(&gltf).expect("scene");
    let triangles = scene.accel.primitives().iter().filter(|p| matches!(p.shape, Shape::Triangle { .. })).count();
    assert_eq!(triangles, 2, "the floor's two triangles only");
    assert_eq!(first_hit_height(&scene, 0.9), Some(0.0));
    // Opaque (the default mode): the leaf's texture is a colour, the mesh stays in world space.
    let opaque = r#"{"name": "leaf", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}"#;
    let (_opaque_dir, gltf) = leaf_over_floor("opaque", opaque);
    let scene = Scene::load(&gltf).expect("scene");
    assert!(scene.accel.instances().0.is_empty());
    assert_eq!(first_hit_height(&scene, -0.9), Some(1.0));
}

/// An emissive leaf, cut out or not (`mode`), with the scratch folder its files are in.
fn glowing_leaf(name: &str, mode: &str) -> (TempDir, Scene) {
    let leaf = format!(
        r#"{{"name": "leaf", {mode} "emissiveFactor": [1, 1, 1],
            "pbrMetallicRoughness": {{"baseColorTexture": {{"index": 0}}}}}}"#
    );
    let (dir, gltf) = leaf_over_floor(name, &leaf);
    (dir, Scene::load(&gltf).expect("scene"))
}

fn mesh_light(scene: &Scene) -> &penumbra_core::light::MeshLight {
    match &scene.lights[..] {
        [penumbra_core::light::Light::Mesh(l)] => l,
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_emitter_emits_only_where_its_cut_out_leaves_it() {
    use penumbra_core::light::LightFrom;
    let (_cut_dir, cut) = glowing_leaf("glow-cut", r#""alphaMode": "MASK", "alphaCutoff": 0.5,"#);
    let (_whole_dir, whole) = glowing_leaf("glow-whole", "");
    let (lc, lw) = (mesh_light(&cut), mesh_light(&whole));
    // The left half is cut out (coverage crosses ½ at x = 0): half the power, for light
    // selection and photon counts.
    let ratio = lc.power().x / lw.power().x;
    assert!((ratio - 0.5).abs() < 0.01, "power ratio {ratio}");
    // Light sampling: the same points as the whole leaf's, carrying nothing where x < 0, the
    // same where x > 0; so the estimate is of the right half's irradiance, unbiased.
    let p = Vec3A::new(-0.3, 0.0, 0.2);
    let (Some(LightFrom::Mesh(fc)), Some(LightFrom::Mesh(fw))) = (lc.seen_from(p), lw.seen_from(p)) else { panic!() };
    let n = 64;
    let (mut on_cut, mut right) = (0u32, 0u32);
    for k in 0..n * n {
        let u = glam::Vec2::new((k % n) as f32 + 0.5, (k / n) as f32 + 0.5) / n as f32;
        let (sc, sw) = (fc.sample(u), fw.sample(u));
        assert_eq!((sc.wi, sc.pdf), (sw.wi, sw.pdf), "the cut-out does not move the samples");
        let x = p.x + sw.wi.x * sw.dist;
        if x < -1e-3 {
            assert_eq!(sc.weight, Vec3A::ZERO, "a point on the cut-out at x = {x} emits nothing");
            on_cut += 1;
        } else if x > 1e-3 {
            assert_eq!(sc.weight, sw.weight);
            right += 1;
        }
    }
    assert!(on_cut > 1000 && right > 1000, "{on_cut} {right}");
    // Photons: none from the cut-out; the others carry 1/coverage, so the mean tint is the
    // true covered fraction over the estimated one: 1 here.
    let mut tint = 0.0f64;
    for k in 0..n * n {
        let u = glam::Vec2::new((k % n) as f32 + 0.5, (k / n) as f32 + 0.5) / n as f32;
        let (o, _, t) = lc.sample_emission(u, glam::Vec2::new(0.3, 0.6));
        if o.x < -1e-3 {
            assert_eq!(t, Vec3A::ZERO);
        }
        tint += f64::from(t.x);
    }
    let mean = tint / (n * n) as f64;
    assert!((mean - 1.0).abs() < 0.01, "mean photon tint {mean}");
    // Without a cut-out nothing changes: every photon's tint is one.
    assert_eq!(lw.sample_emission(glam::Vec2::new(0.1, 0.2), glam::Vec2::new(0.3, 0.6)).2, Vec3A::ONE);
}
