//! Scenes from other tools: transforms of objects, OBJ + MTL materials and textures, glTF
//! node trees, cameras, lights and materials, models opened on their own, and the errors of
//! broken ones. The models are written by `tests/data/models/make_models.py`.

use glam::{Vec2, Vec3A};
use penumbra_core::accel::Owner;
use penumbra_core::interaction::Ray;
use penumbra_core::light::Light;
use penumbra_core::scene::ObjectDesc;
use penumbra_core::scene::gloss_n_of_roughness;
use penumbra_core::shape::Shape;
use penumbra_core::{MeshCache, Scene, Stats};
use std::path::{Path, PathBuf};

fn model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models").join(name)
}

/// A test's scratch folder, removed when it is dropped.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("penumbra-{name}-")).tempdir().unwrap()
}

fn toml_scene(text: &str) -> Result<Scene, penumbra_core::SceneError> {
    Scene::from_toml(text, &model("inline.toml"), &MeshCache::default())
}

const HEAD: &str = "[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n[materials.w]\ndiffuse = [0.5, 0.5, 0.5]\n";

/// Bounds of the triangles whose material is `m`.
fn bounds_of(scene: &Scene, m: u32) -> (Vec3A, Vec3A) {
    let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
    for p in scene.accel.primitives() {
        if let (Shape::Triangle { v0, e1, e2, .. }, Owner::Surface(k)) = (p.shape, p.owner)
            && k == m
        {
            for v in [v0, v0 + e1, v0 + e2] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    (lo, hi)
}

fn close(a: Vec3A, b: Vec3A, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

#[test]
fn objects_take_translate_rotate_and_scale() {
    let s = toml_scene(&format!(
        "{HEAD}[[objects]]\ntype = \"sphere\"\ncenter = [1, 0, 0]\nradius = 0.5\nmaterial = \"w\"\n\
         scale = 2\nrotate = [0, 0, 90]\ntranslate = [0, 0, -1]\n\
         [[objects]]\ntype = \"quad\"\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [0, 1, 0]\nmaterial = \"w\"\n\
         rotate = {{ axis = [0, 1, 0], angle = 90 }}\n\
         [[objects]]\ntype = \"plane\"\npoint = [0, 0, 0]\nnormal = [1, -1, 0]\nmaterial = \"w\"\nscale = [2, 1, 1]\n"
    ))
    .expect("scene");
    let prims = scene_prims(&s);
    // Scaled (1, 0, 0) -> (2, 0, 0), turned 90° about z -> (0, 2, 0), moved to (0, 2, -1).
    let Shape::Sphere { center, radius } = prims[0] else { panic!() };
    assert!(close(center, Vec3A::new(0.0, 2.0, -1.0), 1e-5) && (radius - 1.0).abs() < 1e-6, "{center} {radius}");
    // The quad turned about y: edge_u (1, 0, 0) -> (0, 0, -1), its normal +z -> +x.
    let Shape::Quad { edge_u, normal, .. } = prims[1] else { panic!() };
    assert!(close(edge_u, Vec3A::new(0.0, 0.0, -1.0), 1e-6) && close(normal, Vec3A::X, 1e-6), "{edge_u} {normal}");
    // Normals take the inverse transpose: the plane x = y stretched along x is x = 2y.
    let n = s.accel.planes()[0].normal;
    assert!(n.dot(Vec3A::new(2.0, 1.0, 0.0)).abs() < 1e-6, "{n}");
    let e = toml_scene(&format!(
        "{HEAD}[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"w\"\nscale = [1, 2, 1]\n"
    ))
    .err()
    .expect("an ellipsoid is an error");
    assert!(e.to_string().contains("objects[0].scale") && e.to_string().contains("uniform"), "{e}");
}

fn scene_prims(s: &Scene) -> Vec<Shape> {
    // Flat scenes keep the file's order.
    s.accel.primitives().iter().map(|p| p.shape).collect()
}

#[test]
fn meshes_turn_and_mirror_with_the_outside_kept_out() {
    let text =
        |extra: &str| format!("{HEAD}[[objects]]\ntype = \"mesh\"\nfile = \"crate.obj\"\nmaterial = \"w\"\n{extra}");
    let plain = toml_scene(&text("")).unwrap();
    let turned = toml_scene(&text("rotate = [0, 90, 0]\ntranslate = [5, 0, 0]\nscale = [-1, 1, 1]")).unwrap();
    assert_eq!(plain.accel.primitive_count(), turned.accel.primitive_count());
    let (lo, hi) = bounds_of(&turned, 0);
    // The crate spans y in [0, 2.2] (panel included) and x, z in [-2, 2] (plinth); turned and
    // moved 5 along x.
    assert!(close(lo, Vec3A::new(3.0, 0.0, -2.0), 1e-5) && close(hi, Vec3A::new(7.0, 2.2, 2.0), 1e-5), "{lo} {hi}");
    // Winding: the top face of the cube still has its geometric normal up.
    let mut stats = Stats::default();
    // (Below the emissive panel, which hangs at y = 2.2.)
    let ray = Ray::new(Vec3A::new(5.2, 2.0, 0.1), -Vec3A::Y, 0.0);
    let hit = turned.accel.intersect_ray(&ray, &mut stats).expect("hits the crate's top");
    assert!((hit.surface.t - 1.0).abs() < 1e-5 && hit.surface.ng.y > 0.99, "{:?}", hit.surface);
}

#[test]
fn obj_materials_map_onto_penumbra_and_textures_are_looked_up_bilinearly() {
    let s = Scene::load(&model("crate.obj")).expect("crate.obj");
    assert_eq!(s.textures.len(), 2, "checker and glow, each loaded once");
    let notes = s.notes.join("\n");
    assert!(notes.contains("no camera") && !notes.contains("no lights"), "{notes}");
    assert!(matches!(s.lights[..], [Light::Mesh(_)]), "the emissive panel lights the scene; no default light");
    let crate_m = s.materials.iter().find(|m| m.diffuse_texture.is_some()).expect("textured crate");
    assert_eq!(crate_m.kd, Vec3A::ONE);
    let plinth = s.materials.iter().find(|m| m.kr.x > 0.0).expect("glossy plinth");
    // Ns 200 -> N = 800; Kd 0.55 + Ks 0.3 <= 1 needs no scaling.
    assert_eq!(plinth.reflection, penumbra_core::bsdf::Reflection::from_exponent(Some(800.0)));
    assert_eq!(plinth.kd, Vec3A::new(0.5, 0.5, 0.55));
    let panel = s.materials.iter().find(|m| m.emission_texture.is_some()).expect("panel");
    assert_eq!(panel.emission, Vec3A::splat(6.0));
    // The crate's front face (z = 0.5) at its centre: uv (0.5, 0.5), the middle of a 4x4
    // checker, where bilinear filtering averages two red and two white texels. (The ray runs
    // exactly along −z: its −0 components once made the BVH miss everything.)
    let mut stats = Stats::default();
    let ray = Ray::new(Vec3A::new(0.0, 0.5, 3.0), -Vec3A::Z, 0.0);
    let hit = s.accel.intersect_ray(&ray, &mut stats).expect("hit");
    let Owner::Surface(m) = hit.owner else { panic!() };
    let kd = s.material_at(m, &hit, &ray).kd;
    let red = Vec3A::new(200.0, 30.0, 30.0) / 255.0;
    let lin = |c: Vec3A| Vec3A::new(srgb(c.x), srgb(c.y), srgb(c.z));
    let expect = (lin(red) + Vec3A::ONE) * 0.5;
    assert!(close(kd, expect, 1e-4), "{kd} vs {expect}");
    // A quarter of the way in: the centre of a texel, no filtering.
    let ray = Ray::new(Vec3A::new(-0.375, 0.875, 3.0), -Vec3A::Z, 0.0);
    let hit = s.accel.intersect_ray(&ray, &mut stats).expect("hit");
    assert!(close(s.material_at(m, &hit, &ray).kd, lin(red), 1e-4));
}

fn srgb(c: f32) -> f32 {
    penumbra_core::texture::srgb_to_linear(c)
}

#[test]
fn broken_obj_files_name_the_file_and_line() {
    let e = Scene::load(&model("missing_mtl.obj")).err().expect("missing MTL").to_string();
    assert!(e.contains("missing_mtl.obj:1: mtllib `nowhere.mtl`"), "{e}");
    let e = Scene::load(&model("missing_tex.obj")).err().expect("missing texture").to_string();
    assert!(e.contains("missing_tex.mtl:4: map_Kd `no_such_image.png`"), "{e}");
    let e = toml_scene(&format!("{HEAD}[[objects]]\ntype = \"mesh\"\nfile = \"missing_tex.obj\"\n"))
        .err()
        .expect("through a scene too")
        .to_string();
    assert!(e.contains("inline.toml") && e.contains("objects[0].file") && e.contains("missing_tex.mtl:4"), "{e}");
}

#[test]
fn gltf_nodes_cameras_lights_and_materials() {
    let glb = Scene::load(&model("lamp.glb")).expect("lamp.glb");
    let gltf = Scene::load(&model("lamp.gltf")).expect("lamp.gltf");
    assert_eq!(glb.accel.primitive_count(), gltf.accel.primitive_count());
    assert_eq!(glb.desc.camera, gltf.desc.camera);
    // The file's camera: at (0, 1.6, 5.5), tilted 15° down, 35° field of view.
    let c = &glb.camera;
    assert!(close(c.position, Vec3A::new(0.0, 1.6, 5.5), 1e-5));
    assert!((c.forward.y + 15f32.to_radians().sin()).abs() < 1e-5, "{}", c.forward);
    assert!((c.tan_half_vfov - 17.5f32.to_radians().tan()).abs() < 1e-5);
    // One point light of 683·40/(4π) cd = 40/(4π) W/sr, and the emissive panel.
    let [Light::Point(l), Light::Mesh(_)] = &glb.lights[..] else { panic!("{:?}", glb.lights) };
    assert!(close(l.intensity, Vec3A::splat(40.0 / (4.0 * std::f32::consts::PI)), 1e-4));
    assert!(close(l.position, Vec3A::new(2.0, 3.0, 2.0), 1e-6));
    // The gold cube: in `group` (translation (0, 0.5, 0), 30° about y) by a matrix
    // (translation (1.2, -0.2, 0), scale 0.6): centre (1.2 cos 30°, 0.3, -1.2 sin 30°).
    let gold = glb.materials.iter().position(|m| m.kr == Vec3A::new(1.0, 0.78, 0.34)).expect("gold") as u32;
    let (lo, hi) = bounds_of(&glb, gold);
    let centre = (lo + hi) * 0.5;
    let want = Vec3A::new(1.2 * 30f32.to_radians().cos(), 0.3, -1.2 * 30f32.to_radians().sin());
    assert!(close(centre, want, 1e-5), "{centre} vs {want}");
    let m = &glb.materials[gold as usize];
    assert_eq!(m.reflection, penumbra_core::bsdf::Reflection::from_exponent(gloss_n_of_roughness(0.3)));
    // Glass: transmission with Fresnel at ior 1.5; the floor has no specular layer.
    assert!(glb.materials.iter().any(|m| m.kt == Vec3A::ONE && m.fresnel && m.ior == 1.5));
    assert!(glb.materials.iter().any(|m| m.kd == Vec3A::new(0.6, 0.6, 0.65) && m.kr == Vec3A::ZERO));
    assert!(glb.materials.iter().any(|m| close(m.emission, Vec3A::new(4.0, 3.6, 3.2), 1e-6)));
    assert_eq!(glb.textures.len(), 1);
    // The sampler clamps t and repeats s.
    let t = &glb.textures[0];
    assert_eq!(t.sample(Vec2::new(0.125, -5.0)), t.sample(Vec2::new(1.125, 0.125)));
}

#[test]
fn a_model_is_seen_through_the_camera_chosen_by_name_or_index() {
    let cache = MeshCache::default();
    let top = Scene::load_model(&model("lamp.glb"), &cache, Some("Top")).unwrap();
    assert!(top.camera.forward.y < -0.999 && (top.camera.position.y - 8.0).abs() < 1e-5, "{:?}", top.camera);
    let by_index = Scene::load_model(&model("lamp.glb"), &cache, Some("1")).unwrap();
    assert_eq!(by_index.desc.camera, top.desc.camera);
    let e = Scene::load_model(&model("lamp.glb"), &cache, Some("Side")).err().unwrap().to_string();
    assert!(e.contains("lamp.glb") && e.contains("no camera `Side`") && e.contains("1: `Top`"), "{e}");
}

#[test]
fn roughness_maps_to_gloss_n_by_matching_lobe_widths() {
    assert_eq!(gloss_n_of_roughness(0.0), None);
    assert_eq!(gloss_n_of_roughness(1.0), Some(2.0));
    assert!((gloss_n_of_roughness(0.5).unwrap() - 32.0).abs() < 1e-4);
}

#[test]
fn a_scene_includes_a_gltf_file_and_overrides_materials_and_lights_by_name() {
    let text = "[camera]\nposition = [0, 2, 8]\nlook_at = [0, 0.5, 0]\nf_number = 2.8\n\
        [materials.crate]\ndiffuse = [0.1, 0.2, 0.9]\n\
        [[objects]]\ntype = \"mesh\"\nfile = \"lamp.glb\"\nfile_lights = false\nrotate = [0, 45, 0]\n\
        [[lights]]\ntype = \"sphere\"\ncenter = [0, 5, 0]\nradius = 0.5\npower = 100\n";
    let s = toml_scene(text).expect("scene");
    assert!(s.camera.aperture_radius > 0.0);
    // The file's lamp is left out; the scene's sphere light and the file's emissive panel are in.
    assert!(matches!(s.lights[..], [Light::Sphere(_), Light::Mesh(_)]), "{:?}", s.lights);
    let crate_m = s.materials.iter().filter(|m| m.kd == Vec3A::new(0.1, 0.2, 0.9)).count();
    assert_eq!(crate_m, 1, "the scene's `crate` replaces the file's");
    assert!(s.materials.iter().all(|m| m.diffuse_texture.is_none()), "so the checker is not used");
    assert!(s.textures.is_empty());
}

#[test]
fn a_scene_without_textures_does_no_texture_work() {
    let s = toml_scene(&format!("{HEAD}[[objects]]\ntype = \"mesh\"\nfile = \"../tetra.obj\"\nmaterial = \"w\"\n"))
        .unwrap();
    assert!(s.textures.is_empty() && s.materials.iter().all(|m| !m.is_textured()));
    assert!(s.accel.primitives().iter().all(|p| !matches!(p.shape, Shape::Triangle { uvs, .. } if uvs != u32::MAX)));
}

/// A scene placing `crate.obj` (emissive panel included) three times, turned, mirrored and
/// scaled, under the names `files` (the same name thrice: instanced, stored once; three
/// names of the same file: three copies in world space).
fn three_crates(files: [&str; 3]) -> Scene {
    toml_scene(&format!(
        "{HEAD}[[objects]]\ntype = \"mesh\"\nfile = \"{}\"\nrotate = [10, 30, 0]\n\
         [[objects]]\ntype = \"mesh\"\nfile = \"{}\"\n\
         scale = [1.5, -0.7, 1.2]\nrotate = {{ axis = [1, 1, 0], angle = 40 }}\ntranslate = [3, 1, -2]\n\
         [[objects]]\ntype = \"mesh\"\nfile = \"{}\"\nscale = 0.5\ntranslate = [-3, 0, 0]\n",
        files[0], files[1], files[2]
    ))
    .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_mesh_placed_many_times_is_stored_once_and_hit_as_if_copied() {
    let copies = three_crates(["crate.obj", "./crate.obj", "../models/crate.obj"]);
    let inst = three_crates(["crate.obj"; 3]);
    let (placements, meshes) = inst.accel.instances();
    assert_eq!((placements.len(), meshes.len()), (3, 1));
    assert_eq!(inst.accel.primitive_count(), 3);
    assert!(copies.accel.instances().1.is_empty());
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut stats = Stats::default();
    let (mut hits, mut same, mut same_material) = (0, 0, 0);
    let look = |s: &Scene, h: &penumbra_core::accel::Hit, ray: &Ray| match h.owner {
        Owner::Surface(m) => {
            let m = s.material_at(m, h, ray);
            (m.kd, m.emission)
        }
        Owner::Light(_) => (Vec3A::ZERO, Vec3A::ZERO),
    };
    for _ in 0..20_000 {
        let o = Vec3A::new(next() * 12.0 - 6.0, next() * 6.0 - 1.0, 8.0);
        let target = Vec3A::new(next() * 10.0 - 5.0, next() * 3.0, next() * 4.0 - 2.0);
        let ray = Ray::new(o, (target - o).normalize(), 0.0);
        match (copies.accel.intersect_ray(&ray, &mut stats), inst.accel.intersect_ray(&ray, &mut stats)) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                hits += 1;
                let close_t = (a.surface.t - b.surface.t).abs() < 1e-4 * a.surface.t;
                if close_t && a.surface.ng.dot(b.surface.ng).abs() > 0.9999 {
                    same += 1;
                }
                let (ka, ea) = look(&copies, &a, &ray);
                let (kb, eb) = look(&inst, &b, &ray);
                if a.surface.ng.dot(b.surface.ng) > 0.9999 && (ka - kb).length() < 1e-3 && ea == eb {
                    same_material += 1;
                }
            }
            (a, b) => panic!("one hits, one misses: {:?} vs {:?}", a.map(|h| h.surface), b.map(|h| h.surface)),
        }
    }
    // Same places and planes (rays through shared edges may pick either neighbour); the same
    // surface and texture value but where the crate's bottom lies in the plinth's plane and
    // either may be hit.
    assert!(hits > 5_000 && same as f64 >= 0.999 * hits as f64, "{same} of {hits}");
    assert!(same_material as f64 >= 0.95 * hits as f64, "{same_material} of {hits}");
    // The emissive panels of all three placements light the scene.
    let area = |s: &Scene| s.lights.iter().map(|l| if let Light::Mesh(m) = l { m.area() } else { 0.0 }).sum::<f32>();
    assert!((area(&inst) - area(&copies)).abs() < 1e-4 * area(&copies), "{} vs {}", area(&inst), area(&copies));
}

#[test]
fn a_changed_texture_changes_the_scene_hash() {
    let tmp = scratch("assets-hash");
    let dir = tmp.path();
    for f in ["crate.obj", "crate.mtl", "checker.png", "glow.png"] {
        std::fs::copy(model(f), dir.join(f)).unwrap();
    }
    let hash = || {
        let s = Scene::load(&dir.join("crate.obj")).unwrap();
        assert!(
            s.dependencies.iter().any(|d| d.ends_with("checker.png"))
                && s.dependencies.iter().any(|d| d.ends_with("crate.mtl"))
        );
        penumbra_core::partial::scene_hash(&s, &penumbra_core::RenderSettings::from_scene(&s).photons)
    };
    let before = hash();
    assert_eq!(before, hash(), "the hash is a function of the files");
    std::fs::copy(model("glow.png"), dir.join("checker.png")).unwrap();
    assert_ne!(before, hash(), "partials of the old texture must not merge with the new");
}

#[test]
fn jpeg_textures_and_environment_maps_are_decoded_from_srgb() {
    let tmp = scratch("jpeg");
    let dir = tmp.path();
    // A uniform colour survives JPEG's compression to within a level or two.
    let (r, g, b) = (200u8, 120u8, 40u8);
    image::RgbImage::from_pixel(16, 16, image::Rgb([r, g, b])).save(dir.join("paint.jpg")).unwrap();
    image::RgbImage::from_pixel(32, 16, image::Rgb([g, g, b])).save(dir.join("sky.jpg")).unwrap();
    std::fs::write(dir.join("panel.mtl"), "newmtl paint\nKd 1 1 1\nmap_Kd paint.jpg\n").unwrap();
    std::fs::write(
        dir.join("panel.obj"),
        "mtllib panel.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
         usemtl paint\nf 1/1 3/3 2/2\nf 1/1 4/4 3/3\n",
    )
    .unwrap();
    let text = "[camera]\nposition = [0, 3, 0.1]\nlook_at = [0, 0, 0]\n\
        [environment]\nfile = \"sky.jpg\"\n[[objects]]\ntype = \"mesh\"\nfile = \"panel.obj\"\n";
    let scene = Scene::from_toml(text, &dir.join("jpeg.toml"), &MeshCache::default()).unwrap_or_else(|e| panic!("{e}"));
    let ray = Ray::new(Vec3A::new(0.2, 1.0, 0.3), Vec3A::NEG_Y, 0.0);
    let hit = scene.accel.intersect_ray(&ray, &mut Stats::default()).expect("the panel");
    let Owner::Surface(m) = hit.owner else { panic!() };
    let kd = scene.material_at(m, &hit, &ray).kd;
    let want = Vec3A::new(srgb(f32::from(r) / 255.0), srgb(f32::from(g) / 255.0), srgb(f32::from(b) / 255.0));
    assert!((kd - want).abs().max_element() < 0.01, "JPEG texture: {kd} vs {want}");
    let Some(Light::Environment(env)) = scene.environment.map(|i| &scene.lights[i as usize]) else { panic!() };
    let sky = env.radiance(Vec3A::new(0.3, 0.5, -0.2).normalize());
    let want = Vec3A::new(want.y, want.y, want.z);
    assert!((sky - want).abs().max_element() < 0.01, "JPEG environment: {sky} vs {want}");
}

#[test]
fn a_scene_changes_a_gltf_files_lights_by_name() {
    let with = |edit: &str| {
        toml_scene(&format!(
            "[camera]\nposition = [0, 2, 8]\nlook_at = [0, 0.5, 0]\n\
             [[objects]]\ntype = \"mesh\"\nfile = \"lamp.glb\"\ntranslate = [1, 0, 0]\n{edit}"
        ))
    };
    // Brighter and warmer, where the file put it (moved with its object).
    let s = with("[objects.lights.Lamp]\nscale = 2\ncolor = [1, 0.5, 0.25]\n").expect("scene");
    let [Light::Point(l), Light::Mesh(_)] = &s.lights[..] else { panic!("{:?}", s.lights) };
    let i = 2.0 * 40.0 / (4.0 * std::f32::consts::PI);
    assert!(close(l.intensity, Vec3A::new(i, 0.5 * i, 0.25 * i), 1e-4), "{}", l.intensity);
    assert!(close(l.position, Vec3A::new(3.0, 3.0, 2.0), 1e-6), "{}", l.position);
    // The viewer saves it back as it was read.
    let saved = toml::to_string(&s.desc).expect("serialise");
    assert_eq!(penumbra_core::scene::parse_toml(&saved, Path::new("saved.toml")).expect(&saved), s.desc);
    // Switched off: only the emissive panel is left.
    let s = with("[objects.lights.Lamp]\nenabled = false\n").expect("scene");
    assert!(matches!(s.lights[..], [Light::Mesh(_)]), "{:?}", s.lights);
    // A name the file does not have, and a bad value, are errors naming file, line and field.
    let e = with("[objects.lights.Lantern]\nscale = 2\n").err().expect("unknown light").to_string();
    assert!(
        e.contains("inline.toml:") && e.contains("objects[0].lights.Lantern") && e.contains("its lights: `Lamp`"),
        "{e}"
    );
    let e = with("[objects.lights.Lamp]\nscale = -1\n").err().expect("negative scale").to_string();
    assert!(e.contains("objects[0].lights.Lamp.scale") && e.contains(">= 0"), "{e}");
}

/// CRC-32 (ISO 3309), for PNG chunks.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn broken_gltf_files_and_huge_textures_are_clear_errors() {
    let tmp = scratch("broken-gltf");
    let dir = tmp.path();
    // A truncated GLB.
    let glb = std::fs::read(model("lamp.glb")).unwrap();
    std::fs::write(dir.join("cut.glb"), &glb[..200]).unwrap();
    let e = Scene::load(&dir.join("cut.glb")).err().expect("truncated").to_string();
    assert!(e.contains("cut.glb") && e.contains("cannot load glTF"), "{e}");
    // One triangle with an index past its vertices, or a position that is not a number.
    let gltf = |name: &str, x: f32, last: u16| {
        let mut bin = Vec::new();
        [0.0f32, 0.0, 0.0, x, 0.0, 0.0, 0.0, 1.0, 0.0].iter().for_each(|c| bin.extend(c.to_le_bytes()));
        [0u16, 1, last, 0].iter().for_each(|i| bin.extend(i.to_le_bytes()));
        std::fs::write(dir.join(format!("{name}.bin")), &bin).unwrap();
        let json = format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
              "meshes": [{{"name": "tri", "primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
              "buffers": [{{"uri": "{name}.bin", "byteLength": 44}}],
              "bufferViews": [{{"buffer": 0, "byteLength": 36}}, {{"buffer": 0, "byteOffset": 36, "byteLength": 6}}],
              "accessors": [{{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
                            {{"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}}]}}"#
        );
        let path = dir.join(format!("{name}.gltf"));
        std::fs::write(&path, json).unwrap();
        Scene::load(&path).err().map(|e| e.to_string())
    };
    let e = gltf("oob", 1.0, 7).expect("index out of range");
    assert!(e.contains("oob.gltf") && e.contains("mesh `tri`") && e.contains("index 7 is past the 3 vertices"), "{e}");
    let e = gltf("nan", f32::NAN, 2).expect("NaN position");
    assert!(e.contains("nan.gltf") && e.contains("mesh `tri`") && e.contains("not finite"), "{e}");
    assert!(gltf("fine", 1.0, 2).is_none(), "the same triangle, valid, loads");
    // A PNG that declares 16384 × 16384 texels is refused from its header, before decoding.
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(16384u32.to_be_bytes());
    ihdr.extend(16384u32.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(13u32.to_be_bytes());
    png.extend(&ihdr);
    png.extend(crc32(&ihdr).to_be_bytes());
    for kind in [b"IDAT", b"IEND"] {
        png.extend(0u32.to_be_bytes());
        png.extend(kind);
        png.extend(crc32(kind).to_be_bytes());
    }
    std::fs::write(dir.join("huge.png"), &png).unwrap();
    std::fs::write(dir.join("huge.mtl"), "newmtl m\nmap_Kd huge.png\n").unwrap();
    std::fs::write(dir.join("huge.obj"), "mtllib huge.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n").unwrap();
    let e = Scene::load(&dir.join("huge.obj")).err().expect("huge texture").to_string();
    assert!(e.contains("huge.mtl:2") && e.contains("huge.png") && e.contains("16384 × 16384 texels"), "{e}");
}

#[test]
fn a_scene_takes_an_included_models_camera_by_name_or_index() {
    let alone = Scene::load_model(&model("lamp.glb"), &MeshCache::default(), Some("Top")).unwrap();
    // No `[camera]` at all: the file's camera `Top`, moved with the object.
    let obj = "[[objects]]\ntype = \"mesh\"\nfile = \"lamp.glb\"\ncamera = \"Top\"\ntranslate = [1, 0, 0]\n";
    let s = toml_scene(obj).expect("a scene without [camera]");
    assert!(close(s.camera.position, alone.camera.position + Vec3A::X, 1e-5), "{:?}", s.camera.position);
    assert!(close(s.camera.forward, alone.camera.forward, 1e-6));
    assert!((s.camera.tan_half_vfov - alone.camera.tan_half_vfov).abs() < 1e-6);
    assert!(s.notes.iter().any(|n| n.contains("camera `Top` of `lamp.glb`")), "{:?}", s.notes);
    // The built description is an ordinary one: its camera written out, the object's key gone.
    let ObjectDesc::Mesh { camera, .. } = &s.desc.objects[0] else { panic!() };
    assert!(camera.is_none());
    assert_eq!(s.desc.camera.position, s.camera.position.to_array());
    // By index, with `[camera]` giving only the lens: the lens is kept.
    let by_index = toml_scene(&format!("[camera]\nf_number = 2.0\n\n{}", obj.replace("\"Top\"", "\"1\""))).unwrap();
    assert_eq!(by_index.desc.camera.position, s.desc.camera.position);
    assert_eq!(by_index.desc.camera.f_number, Some(2.0));
    assert!(by_index.camera.has_lens());
    // An unknown camera names the field, its line and the file's cameras.
    let e = toml_scene(&obj.replace("\"Top\"", "\"Side\"")).err().unwrap().to_string();
    assert!(e.contains("inline.toml:4") && e.contains("objects[0].camera") && e.contains("1: `Top`"), "{e}");
    // Other errors still point at their own lines, after the camera's placeholders too.
    let typo = format!("[camera]\nf_number = 2.0\n\n{obj}bogus = 1\n");
    let e = toml_scene(&typo).err().unwrap().to_string();
    assert!(e.contains("inline.toml:9") && e.contains("bogus"), "{e}");
    // Without a model's camera, `[camera]` is required as before.
    let e = toml_scene("[[objects]]\ntype = \"mesh\"\nfile = \"lamp.glb\"\n").err().unwrap().to_string();
    assert!(e.contains("missing field `camera`"), "{e}");
}
