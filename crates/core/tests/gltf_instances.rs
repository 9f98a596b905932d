//! A glTF mesh referenced by several nodes is stored once and placed by instances, and it is
//! seen as if each node had its own copy: the same hits (within float rounding) and the same
//! image as a file that duplicates the mesh.

use glam::{Quat, Vec3A};
use penumbra_core::accel::Owner;
use penumbra_core::interaction::Ray;
use penumbra_core::{Scene, Stats};
use std::path::PathBuf;
use tempfile::TempDir;

/// A tetrahedron with vertex normals on a floor, placed by three nodes (one moved, one turned,
/// one scaled and mirrored): `shared` makes the nodes use one mesh, else each its own copy.
/// (Under a non-uniform scale the two differ by more than rounding in their shading normals: a
/// copy normalises each vertex normal after the transform, an instance interpolates first.)
/// The files live in the returned scratch folder, removed when it is dropped.
fn tetras(shared: bool) -> (TempDir, PathBuf) {
    let name = if shared { "shared" } else { "copies" };
    let scratch = tempfile::Builder::new().prefix(&format!("penumbra-gltf-inst-{name}-")).tempdir().unwrap();
    let dir = scratch.path();
    let v = [[0.0f32, 1.0, 0.0], [-0.8, 0.0, 0.5], [0.8, 0.0, 0.5], [0.0, 0.0, -0.9]];
    let mut bin = Vec::new();
    for p in v {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for p in v {
        let n = (Vec3A::from_array(p) - Vec3A::new(0.0, 0.3, 0.0)).normalize();
        n.to_array().iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3, 0, 3, 1, 1, 3, 2] {
        bin.extend(i.to_le_bytes());
    }
    // The floor: a separate mesh of one node.
    for p in [[-4.0f32, 0.0, -4.0], [4.0, 0.0, -4.0], [4.0, 0.0, 4.0], [-4.0, 0.0, 4.0]] {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 2, 1, 0, 3, 2] {
        bin.extend(i.to_le_bytes());
    }
    std::fs::write(dir.join("tetras.bin"), &bin).unwrap();
    let q = Quat::from_rotation_y(0.7) * Quat::from_rotation_x(0.2);
    let nodes = format!(
        r#"{{"mesh": 0, "translation": [-2, 0, 0]}},
           {{"mesh": {}, "translation": [0, 0.1, -0.5], "rotation": [{}, {}, {}, {}]}},
           {{"mesh": {}, "translation": [2, 0, 0.3], "scale": [1.2, 1.2, -1.2]}},
           {{"mesh": 3}}"#,
        if shared { 0 } else { 1 },
        q.x,
        q.y,
        q.z,
        q.w,
        if shared { 0 } else { 2 }
    );
    let tetra = r#"{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0}]}"#;
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0, "scenes": [{{"nodes": [0, 1, 2, 3]}}], "nodes": [{nodes}],
  "meshes": [{tetra}, {tetra}, {tetra}, {{"primitives": [{{"attributes": {{"POSITION": 3}}, "indices": 4, "material": 1}}]}}],
  "materials": [{{"name": "red", "pbrMetallicRoughness": {{"baseColorFactor": [0.8, 0.2, 0.1, 1], "roughnessFactor": 0.4, "metallicFactor": 0}}}},
                {{"name": "floor", "pbrMetallicRoughness": {{"baseColorFactor": [0.7, 0.7, 0.7, 1], "metallicFactor": 0}},
                  "extensions": {{"KHR_materials_specular": {{"specularFactor": 0}}}}}}],
  "extensionsUsed": ["KHR_materials_specular"],
  "buffers": [{{"uri": "tetras.bin", "byteLength": {len}}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 48}},
                  {{"buffer": 0, "byteOffset": 96, "byteLength": 24}}, {{"buffer": 0, "byteOffset": 120, "byteLength": 48}},
                  {{"buffer": 0, "byteOffset": 168, "byteLength": 12}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-0.8, 0, -0.9], "max": [0.8, 1, 0.5]}},
    {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"}},
    {{"bufferView": 2, "componentType": 5123, "count": 12, "type": "SCALAR"}},
    {{"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-4, 0, -4], "max": [4, 0, 4]}},
    {{"bufferView": 4, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ]
}}"#,
        len = bin.len()
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).unwrap();
    (scratch, path)
}

#[test]
fn a_mesh_of_several_nodes_is_stored_once_and_seen_as_copies() {
    let ((_shared_dir, shared_gltf), (_copies_dir, copies_gltf)) = (tetras(true), tetras(false));
    let shared = Scene::load(&shared_gltf).expect("shared");
    let copies = Scene::load(&copies_gltf).expect("copies");
    let (instances, blases) = shared.accel.instances();
    assert_eq!((instances.len(), blases.len()), (3, 1), "one mesh, three placements");
    assert!(copies.accel.instances().0.is_empty(), "meshes of one node each are copied into world space");
    // The same default camera and light: the bounds are the same.
    assert_eq!(shared.desc.camera, copies.desc.camera);
    assert_eq!(shared.desc.lights, copies.desc.lights);
    // Rays over the whole view hit the same surfaces at the same places.
    let cam = shared.camera;
    let (mut hits, mut tetra_hits) = (0, 0);
    for y in 0..48u32 {
        for x in 0..64u32 {
            let d = cam.pinhole_dir(x as f32 + 0.5, y as f32 + 0.5, 64, 48);
            let ray = Ray::new(cam.position, d, 0.0);
            let a = shared.accel.intersect_ray(&ray, &mut Stats::default());
            let b = copies.accel.intersect_ray(&ray, &mut Stats::default());
            match (a, b) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    hits += 1;
                    let (Owner::Surface(ma), Owner::Surface(mb)) = (a.owner, b.owner) else { continue };
                    let same = |u: Vec3A, v: Vec3A| (u - v).length() < 1e-4;
                    assert_eq!(shared.materials[ma as usize], copies.materials[mb as usize], "pixel ({x}, {y})");
                    assert!((a.surface.t - b.surface.t).abs() < 1e-4 * b.surface.t, "pixel ({x}, {y}): t");
                    assert!(
                        same(a.surface.ng, b.surface.ng) && same(a.surface.ns, b.surface.ns),
                        "pixel ({x}, {y}): {:?} vs {:?}",
                        a.surface,
                        b.surface
                    );
                    tetra_hits += usize::from(a.sub != u32::MAX);
                }
                (a, b) => panic!("pixel ({x}, {y}): {a:?} vs {b:?}"),
            }
        }
    }
    assert!(hits > 200 && tetra_hits > 30, "{hits} hits, {tetra_hits} on the tetrahedra");
    // And the images agree.
    let render = |s: &Scene| {
        let mut settings = penumbra_core::RenderSettings::from_scene(s);
        (settings.width, settings.height) = (32, 24);
        let (film, _) = penumbra_core::render_range(s, &settings, 0..16, 2, None);
        (0..32 * 24).map(|i| f64::from(film.mean(i).element_sum())).sum::<f64>()
    };
    let (a, b) = (render(&shared), render(&copies));
    assert!((a - b).abs() < 1e-3 * b, "image sums: shared {a}, copies {b}");
}
