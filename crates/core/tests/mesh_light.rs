//! Emissive meshes as lights: the sampler's directions against its solid-angle pdf
//! (chi-square), irradiance under a square emitter against Lambert's closed form, and the
//! scenes that make them.

use crate::common;

use common::{ALPHA, CHI2_TESTS, chi2_p_value, uniforms};
use glam::{DVec3, Vec2, Vec3A};
use penumbra_core::Scene;
use penumbra_core::light::{EmitTriangle, Light, MeshLight};
use std::f64::consts::PI;

fn tri(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> EmitTriangle {
    let (a, b, c) = (Vec3A::from_array(a), Vec3A::from_array(b), Vec3A::from_array(c));
    EmitTriangle { v0: a, e1: b - a, e2: c - a, uv: [Vec2::ZERO; 3] }
}

/// A square of side 2 at height `h`, facing down, as two triangles.
fn square(h: f32) -> MeshLight {
    let t =
        vec![tri([-1.0, -1.0, h], [1.0, 1.0, h], [1.0, -1.0, h]), tri([-1.0, -1.0, h], [-1.0, 1.0, h], [1.0, 1.0, h])];
    MeshLight::new(t, Vec3A::ONE, None, None).expect("light")
}

#[test]
fn sampled_directions_follow_the_solid_angle_pdf() {
    // Two triangles of different sizes, tilted against each other, above and beside the point:
    // the triangle choice by area and the conversion to solid angle both show in the counts.
    let light = MeshLight::new(
        vec![
            tri([-1.0, -0.5, 1.0], [1.0, -0.5, 1.5], [0.0, 1.0, 1.2]),
            tri([0.5, 0.5, 0.4], [1.2, 0.5, 0.6], [0.8, 1.2, 0.5]),
        ],
        Vec3A::ONE,
        None,
        None,
    )
    .unwrap();
    let Some(from) = light.seen_from(Vec3A::ZERO) else { panic!() };
    // Cells in (cos θ, φ) about +z over the upper hemisphere (every triangle is above).
    let (nc, np) = (24usize, 48usize);
    let n = 400_000u64;
    let mut counts = vec![0u64; nc * np];
    for u in uniforms(7, n as usize) {
        let s = from.sample(u);
        let w = s.wi;
        assert!(w.z > 0.0);
        let c = ((w.z as f64) * nc as f64).min(nc as f64 - 1.0) as usize;
        let phi = (w.y as f64).atan2(w.x as f64).rem_euclid(2.0 * PI);
        let p = (phi / (2.0 * PI) * np as f64).min(np as f64 - 1.0) as usize;
        counts[c * np + p] += 1;
    }
    // Expected: the library's pdf integrated over each cell on a 40×40 midpoint grid.
    let sub = 40;
    let mut expect = vec![0.0f64; nc * np];
    for (k, e) in expect.iter_mut().enumerate() {
        let (c, p) = (k / np, k % np);
        let (dc, dp) = (1.0 / nc as f64 / sub as f64, 2.0 * PI / np as f64 / sub as f64);
        for i in 0..sub {
            for j in 0..sub {
                let cos = (c as f64 + (i as f64 + 0.5) / sub as f64) / nc as f64;
                let phi = (p as f64 + (j as f64 + 0.5) / sub as f64) * 2.0 * PI / np as f64;
                let sin = (1.0 - cos * cos).sqrt();
                let w = Vec3A::new((sin * phi.cos()) as f32, (sin * phi.sin()) as f32, cos as f32);
                *e += f64::from(light.pdf_li(Vec3A::ZERO, w)) * dc * dp;
            }
        }
    }
    let total: f64 = expect.iter().sum();
    assert!((total - 1.0).abs() < 2e-3, "the pdf integrates to {total}");
    // Cells cut by a triangle's edge carry the grid's integration error; at this count it is
    // well below the statistical one.
    let (pv, stat, dof) = chi2_p_value(&counts, &expect, n);
    assert!(pv > ALPHA / CHI2_TESTS, "mesh light: statistic {stat:.1} on {dof} dof, p = {pv:.2e}");
}

/// Irradiance at the origin (normal +z) from a polygon of radiance 1 (Lambert: E = ½ Σ θᵢ
/// n·γᵢ over its edges, γᵢ the unit normal of the plane through the point and the edge).
fn lambert_irradiance(poly: &[DVec3]) -> f64 {
    let n = DVec3::Z;
    let mut e = 0.0;
    for i in 0..poly.len() {
        let (a, b) = (poly[i].normalize(), poly[(i + 1) % poly.len()].normalize());
        let theta = a.dot(b).clamp(-1.0, 1.0).acos();
        e += theta * n.dot(a.cross(b).normalize());
    }
    0.5 * e.abs()
}

#[test]
fn irradiance_under_a_square_emitter_matches_lamberts_formula() {
    for h in [0.3f32, 1.0, 4.0] {
        let light = square(h);
        let Some(from) = light.seen_from(Vec3A::ZERO) else { panic!() };
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for u in uniforms(11, n) {
            let s = from.sample(u);
            let v = f64::from(s.weight.x * s.wi.z.max(0.0));
            sum += v;
            sum2 += v * v;
        }
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
        let h = f64::from(h);
        let exact = lambert_irradiance(&[
            DVec3::new(-1.0, -1.0, h),
            DVec3::new(1.0, -1.0, h),
            DVec3::new(1.0, 1.0, h),
            DVec3::new(-1.0, 1.0, h),
        ]);
        assert!((mean - exact).abs() < 4.0 * se + 1e-4 * exact, "h = {h}: {mean} ± {se} vs {exact}");
    }
}

#[test]
fn mesh_light_power_and_emission_cover_both_sides() {
    let light = square(1.0);
    assert!((light.area() - 4.0).abs() < 1e-6);
    // Φ = 2·π·A·L for a two-sided emitter.
    assert!((light.power().x - 8.0 * std::f32::consts::PI).abs() < 1e-4);
    // Photons leave from the square, to either side, in proportion.
    let mut up = 0;
    for u in uniforms(3, 10_000).zip(uniforms(4, 10_000)) {
        let (o, d, _) = light.sample_emission(u.0, u.1);
        assert!((o.z - 1.0).abs() < 1e-3 && o.x.abs() <= 1.0 && o.y.abs() <= 1.0);
        up += usize::from(d.z > 0.0);
    }
    assert!((4_700..5_300).contains(&up), "{up} of 10000 upwards");
}

#[test]
fn emissive_triangles_of_a_model_become_one_light_per_material() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models/crate.obj");
    let s = Scene::load(&path).unwrap();
    let meshes: Vec<_> = s.lights.iter().filter_map(|l| if let Light::Mesh(m) = l { Some(m) } else { None }).collect();
    assert_eq!(meshes.len(), 1);
    assert!((meshes[0].area() - 1.44).abs() < 1e-5 && meshes[0].triangles().len() == 2);
    assert!(s.features.area_lights);
    let panel = s.materials.iter().position(|m| m.emission.x > 0.0).unwrap();
    assert_eq!(s.emitter_of[panel], 0);
}

/// Mean red value of a render of `text` with `integrator`.
fn mean_of(text: &str, integrator: &str, spp: u32) -> f64 {
    let text = text.replace("INTEGRATOR", integrator);
    let scene = Scene::from_toml(&text, &common_models().join("inline.toml"), &penumbra_core::MeshCache::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let (film, _) = common::render(&scene, spp, penumbra_core::SamplerKind::Sobol, 2);
    let n = (scene.desc.render.width * scene.desc.render.height) as usize;
    (0..n).map(|i| f64::from(film.mean(i).x)).sum::<f64>() / n as f64
}

fn common_models() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models")
}

#[test]
fn distributed_and_path_tracers_agree_on_light_from_an_emissive_mesh() {
    // A floor (diffuse, then diffuse + gloss) under a down-facing emissive panel, which the
    // camera also sees: the path tracer must not count the panel again after diffuse bounces,
    // and both weigh it against light sampling after gloss bounces.
    for floor in ["diffuse = [0.5, 0.5, 0.5]", "diffuse = [0.4, 0.4, 0.4]\nk_reflected = 0.4\ngloss_n = 30"] {
        let text = format!(
            "[render]\nwidth = 16\nheight = 12\nintegrator = \"INTEGRATOR\"\nmax_depth = 3\n\
             [camera]\nposition = [0, 1.5, 3]\nlook_at = [0, 0.3, 0]\n\
             [materials.floor]\n{floor}\n[materials.glow]\nemission = [3, 3, 3]\n\
             [[objects]]\ntype = \"quad\"\ncorner = [-3, 0, 3]\nedge_u = [6, 0, 0]\nedge_v = [0, 0, -6]\nmaterial = \"floor\"\n\
             [[objects]]\ntype = \"mesh\"\nfile = \"panel.obj\"\nmaterial = \"glow\"\n"
        );
        let d = mean_of(&text, "distributed", 512);
        let p = mean_of(&text, "path", 512);
        assert!((d - p).abs() < 0.01 * d, "{floor}: distributed {d} vs path {p}");
        assert!(d > 0.12, "the panel lights the floor, not only the camera (0.085 alone): {d}");
    }
}
