//! glTF `KHR_lights_punctual` spot and directional lights: the irradiance they give a diffuse
//! floor against the closed forms, the spot's photon directions by chi-square against its
//! falloff, and the power their photons carry.

use crate::common;

use glam::{Mat4, Quat, Vec3A};
use penumbra_core::light::{Light, SpotLight};
use penumbra_core::photon::{PhotonMap, PhotonSetup};
use penumbra_core::{MeshCache, RenderSettings, SamplerKind, Scene, render_range};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use tempfile::TempDir;

/// Spot: 683·10 cd at (0, 2, 0) pointing down, cones of 20° and 40°.
const SPOT_I: f64 = 10.0;
const SPOT_H: f64 = 2.0;
const INNER_DEG: f64 = 20.0;
const OUTER_DEG: f64 = 40.0;
/// Sun: 683·2 lux, 30° from straight down, towards +x.
const SUN_E: f64 = 2.0;
const SUN_DEG: f32 = 30.0;
/// The floor's albedo.
const KD: f64 = 0.8;

/// Writes a glTF file of an 8 × 8 floor (y = 0, no specular layer) and the lights asked for
/// into a fresh scratch folder, and returns the folder (removed when it is dropped) and the path.
fn write_gltf(name: &str, spot: bool, sun: bool) -> (TempDir, PathBuf) {
    let scratch = tempfile::Builder::new().prefix(&format!("penumbra-punctual-{name}-")).tempdir().expect("temp dir");
    let dir = scratch.path();
    let mut bin = Vec::new();
    for p in [[-4.0f32, 0.0, -4.0], [4.0, 0.0, -4.0], [4.0, 0.0, 4.0], [-4.0, 0.0, 4.0]] {
        for c in p {
            bin.extend(c.to_le_bytes());
        }
    }
    for i in [0u16, 2, 1, 0, 3, 2] {
        bin.extend(i.to_le_bytes());
    }
    std::fs::write(dir.join("floor.bin"), &bin).expect("bin");
    let down = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    let sun_matrix = Mat4::from_quat(Quat::from_rotation_z(SUN_DEG.to_radians()) * down).to_cols_array();
    let (mut nodes, mut lights) = (vec![r#"{"mesh": 0}"#.to_string()], Vec::new());
    if spot {
        nodes.push(format!(
            r#"{{"name": "SpotNode", "translation": [0, {SPOT_H}, 0], "rotation": [{}, 0, 0, {}],
                "extensions": {{"KHR_lights_punctual": {{"light": {}}}}}}}"#,
            down.x,
            down.w,
            lights.len()
        ));
        lights.push(format!(
            r#"{{"type": "spot", "name": "Spot", "intensity": {}, "spot": {{"innerConeAngle": {}, "outerConeAngle": {}}}}}"#,
            683.0 * SPOT_I,
            INNER_DEG.to_radians(),
            OUTER_DEG.to_radians()
        ));
    }
    if sun {
        nodes.push(format!(
            r#"{{"name": "SunNode", "matrix": {sun_matrix:?}, "extensions": {{"KHR_lights_punctual": {{"light": {}}}}}}}"#,
            lights.len()
        ));
        lights.push(format!(r#"{{"type": "directional", "name": "Sun", "intensity": {}}}"#, 683.0 * SUN_E));
    }
    let roots: Vec<String> = (0..nodes.len()).map(|i| i.to_string()).collect();
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_specular"],
  "extensions": {{"KHR_lights_punctual": {{"lights": [{lights}]}}}},
  "scene": 0,
  "scenes": [{{"nodes": [{roots}]}}],
  "nodes": [{nodes}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "material": 0}}]}}],
  "materials": [{{"pbrMetallicRoughness": {{"baseColorFactor": [{KD}, {KD}, {KD}, 1], "metallicFactor": 0, "roughnessFactor": 1}},
                  "extensions": {{"KHR_materials_specular": {{"specularFactor": 0}}}}}}],
  "buffers": [{{"uri": "floor.bin", "byteLength": {len}}}],
  "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-4, 0, -4], "max": [4, 0, 4]}},
    {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ]
}}"#,
        lights = lights.join(", "),
        roots = roots.join(", "),
        nodes = nodes.join(", "),
        len = bin.len()
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).expect("gltf");
    (scratch, path)
}

/// A scene looking straight down at the floor of `file` (a 4 × 4 patch around the origin).
fn scene_of(file: &Path, integrator: &str) -> Scene {
    let text = format!(
        "[render]\nwidth = 16\nheight = 16\nintegrator = \"{integrator}\"\nphotons = 20000\n\
         [camera]\nposition = [0, 5, 0]\nlook_at = [0, 0, 0]\nup = [0, 0, -1]\nvfov_deg = {}\n\
         [[objects]]\ntype = \"mesh\"\nfile = \"{}\"\n",
        2.0 * 0.4f64.atan().to_degrees(),
        file.file_name().unwrap().to_string_lossy()
    );
    Scene::from_toml(&text, &file.with_file_name("scene.toml"), &MeshCache::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// glTF's spot falloff, written from the specification in f64.
fn falloff(cos: f64) -> f64 {
    let (ci, co) = (INNER_DEG.to_radians().cos(), OUTER_DEG.to_radians().cos());
    ((cos - co) / (ci - co)).clamp(0.0, 1.0).powi(2)
}

/// The mean over pixel (x, y) of `radiance(point on the floor)`, by a 16 × 16 midpoint rule.
fn pixel_mean(scene: &Scene, x: u32, y: u32, radiance: impl Fn(f64, f64) -> f64) -> f64 {
    let mut sum = 0.0;
    for j in 0..16 {
        for i in 0..16 {
            let d = scene.camera.pinhole_dir(
                x as f32 + (i as f32 + 0.5) / 16.0,
                y as f32 + (j as f32 + 0.5) / 16.0,
                16,
                16,
            );
            let t = scene.camera.position.y / -d.y;
            let p = scene.camera.position + d * t;
            sum += radiance(f64::from(p.x), f64::from(p.z));
        }
    }
    sum / 256.0
}

#[test]
fn a_gltf_spot_light_lights_a_floor_as_the_closed_form_says() {
    let (_dir, file) = write_gltf("spot", true, false);
    let scene = scene_of(&file, "distributed");
    let [Light::Spot(spot)] = &scene.lights[..] else { panic!("{:?}", scene.lights) };
    assert!((spot.direction - Vec3A::NEG_Y).length() < 1e-6, "{}", spot.direction);
    assert!((f64::from(spot.intensity.x) - SPOT_I).abs() < 1e-4);
    // L = k_d/π · I·f(cos θ)·cos θ/d², θ both from the axis and from the floor's normal.
    let expected = |x: f64, z: f64| {
        let d2 = x * x + z * z + SPOT_H * SPOT_H;
        let cos = SPOT_H / d2.sqrt();
        KD / PI * SPOT_I * falloff(cos) * cos / d2
    };
    let mut s = RenderSettings::from_scene(&scene);
    s.sampler = SamplerKind::Sobol;
    let (film, _) = render_range(&scene, &s, 0..64, 2, None);
    let peak = expected(0.0, 0.0);
    let (mut lit, mut dark) = (0, 0);
    for y in 0..16 {
        for x in 0..16 {
            let want = pixel_mean(&scene, x, y, expected);
            let got = f64::from(film.mean((y * 16 + x) as usize).x);
            assert!(
                (got - want).abs() <= 0.01 * want + 1e-4 * peak,
                "pixel ({x}, {y}): {got} vs the closed form {want}"
            );
            if want > 0.5 * peak {
                lit += 1;
            } else if want == 0.0 {
                dark += 1;
            }
        }
    }
    // The patch shows the inner cone, the ramp and the dark outside.
    assert!(lit > 10 && dark > 10, "lit {lit}, dark {dark}");
}

#[test]
fn a_gltf_directional_light_gives_e_cos_theta_everywhere_in_every_integrator() {
    let (_dir, file) = write_gltf("sun", false, true);
    for integrator in ["distributed", "path", "photon"] {
        let scene = scene_of(&file, integrator);
        let [Light::Directional(sun)] = &scene.lights[..] else { panic!("{:?}", scene.lights) };
        let want_dir = Vec3A::new(SUN_DEG.to_radians().sin(), -SUN_DEG.to_radians().cos(), 0.0);
        assert!((sun.direction - want_dir).length() < 1e-6, "{}", sun.direction);
        let s = RenderSettings::from_scene(&scene);
        let (film, _) = render_range(&scene, &s, 0..4, 2, None);
        let want = KD / PI * SUN_E * f64::from(SUN_DEG.to_radians().cos());
        for i in 0..256 {
            let got = f64::from(film.mean(i).x);
            // The photon integrator adds nothing here: one floor, no indirect light.
            assert!((got - want).abs() < 1e-5 * want, "{integrator}: pixel {i}: {got} vs {want}");
        }
    }
}

#[test]
fn spot_photons_leave_in_proportion_to_the_falloff() {
    let (ci, co) = (INNER_DEG.to_radians().cos(), OUTER_DEG.to_radians().cos());
    let spot = SpotLight {
        position: Vec3A::ZERO,
        direction: Vec3A::Z,
        intensity: Vec3A::ONE,
        cos_inner: ci as f32,
        cos_outer: co as f32,
    };
    // ∫f dω = 2π[(1 − cos θ_i) + (cos θ_i − cos θ_o)/3].
    let integral = 2.0 * PI * ((1.0 - ci) + (ci - co) / 3.0);
    assert!((f64::from(spot.power().x) - integral).abs() < 1e-5 * integral);
    let quadrature = common::simpson(|t| falloff(t.cos()) * 2.0 * PI * t.sin(), 0.0, PI, 100_000);
    assert!((quadrature - integral).abs() < 1e-6 * integral, "{quadrature} vs {integral}");
    common::chi2_symmetric_lobe(
        "spot emission",
        |u| spot.sample_emission(u).1,
        |t| falloff(t.cos()) / integral,
        OUTER_DEG.to_radians(),
        400_000,
    );
    // Cones that meet make a hard edge: uniform in the cone.
    let hard = SpotLight { cos_inner: co as f32, ..spot };
    let cap = 2.0 * PI * (1.0 - co);
    assert!((f64::from(hard.power().x) - cap).abs() < 1e-5 * cap);
    common::chi2_symmetric_lobe(
        "hard spot emission",
        |u| hard.sample_emission(u).1,
        |t| if t.cos() >= co { 1.0 / cap } else { 0.0 },
        OUTER_DEG.to_radians(),
        100_000,
    );
}

#[test]
fn photons_of_spot_and_directional_lights_carry_their_power() {
    let (_dir, file) = write_gltf("both", true, true);
    let scene = scene_of(&file, "photon");
    let spot = scene.lights.iter().find_map(|l| if let Light::Spot(s) = l { Some(s) } else { None }).expect("spot");
    let sun =
        scene.lights.iter().find_map(|l| if let Light::Directional(s) = l { Some(s) } else { None }).expect("sun");
    // The sun's photons cross the floor's bounding sphere (radius √32): Φ = E·πR².
    assert!((sun.scene_radius - 32f32.sqrt()).abs() < 1e-5, "{}", sun.scene_radius);
    let sun_power = SUN_E * PI * 32.0;
    assert!((f64::from(sun.power().x) - sun_power).abs() < 1e-5 * sun_power);
    let s = RenderSettings::from_scene(&scene);
    let setup = PhotonSetup::new(&scene, &s).expect("a lit diffuse floor needs photons");
    let mut stats = penumbra_core::Stats::default();
    let map = PhotonMap::build(&scene, &setup, 0, 2, &mut stats);
    let total = f64::from(spot.power().x) + sun_power;
    assert!((map.emitted[0] - total).abs() < 1e-5 * total, "emitted {} W, lights {total} W", map.emitted[0]);
    // Photons that land straight on the floor: all the spot's (its cone is inside the floor),
    // and the sun's flux through the floor, E·cos θ·A.
    let direct: f64 = map.photons.iter().filter(|p| p.segments == 1).map(|p| f64::from(p.power.x)).sum();
    let want = f64::from(spot.power().x) + SUN_E * f64::from(SUN_DEG.to_radians().cos()) * 64.0;
    assert!((direct - want).abs() < 0.03 * want, "direct photons {direct} W vs {want} W");
}
