//! Photon mapping: convergence to the path tracer, energy, furnace, determinism, and the
//! progressive renderer with per-pass photon maps.

use crate::common;

use common::{block_means, box_obj_in, mean_and_se};
use penumbra_core::photon::{PhotonMap, PhotonSetup};
use penumbra_core::scene::{LightDesc, ObjectDesc};
use penumbra_core::{
    Film, IntegratorKind, MeshCache, RenderSettings, Renderer, Scene, SceneDesc, Target, render_range,
};
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

fn asset(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(name)
}

fn build(desc: SceneDesc) -> Scene {
    Scene::build(desc, &asset("caustic.toml"), &MeshCache::default()).expect("scene builds")
}

/// The caustic scene at `w × h`, with the light's radius set to `light_radius`.
fn caustic(w: u32, h: u32, light_radius: f32) -> Scene {
    let mut desc = Scene::load(&asset("caustic.toml")).expect("caustic.toml loads").desc;
    desc.render.width = w;
    desc.render.height = h;
    let LightDesc::Sphere { radius, .. } = &mut desc.lights[0] else { panic!("the caustic scene's light is a sphere") };
    *radius = light_radius;
    build(desc)
}

fn settings(scene: &Scene, integrator: IntegratorKind) -> RenderSettings {
    RenderSettings { integrator, ..RenderSettings::from_scene(scene) }
}

/// Relative RMSE of `film` against `reference` over `tile × tile` pixel means (per channel),
/// divided by the reference's mean: tiles average out the reference's own noise.
fn tile_error(film: &Film, reference: &Film, tile: u32) -> f64 {
    let (w, h) = (film.width, film.height);
    let (mut se, mut mean, mut n) = (0f64, 0f64, 0f64);
    for ty in 0..h / tile {
        for tx in 0..w / tile {
            for c in 0..3 {
                let (mut a, mut b) = (0f64, 0f64);
                for y in ty * tile..(ty + 1) * tile {
                    for x in tx * tile..(tx + 1) * tile {
                        let i = (y * w + x) as usize;
                        a += f64::from(film.mean(i)[c]);
                        b += f64::from(reference.mean(i)[c]);
                    }
                }
                let k = f64::from(tile * tile);
                se += (a / k - b / k).powi(2);
                mean += b / k;
                n += 1.0;
            }
        }
    }
    (se / n).sqrt() / (mean / n)
}

#[test]
fn photon_integrator_converges_to_the_path_tracer_on_the_caustic_scene() {
    // A larger light (radius 0.3) lets the path tracer resolve the caustic in a few seconds;
    // it still casts a sharp caustic beside the sphere, which distributed ray tracing misses.
    let scene = caustic(48, 32, 0.3);
    let path = settings(&scene, IntegratorKind::Path);
    let (reference, _) = render_range(&scene, &path, 0..2048, 2, None);
    let photon = settings(&scene, IntegratorKind::Photon);
    let mut film = Film::new(48, 32);
    let mut errors = Vec::new();
    let mut start = 0;
    for end in [4u32, 16, 64, 256] {
        let (f, stats) = render_range(&scene, &photon, start..end, 2, None);
        assert!(stats.photons > 0, "the caustic scene needs photon maps");
        film.merge(&f);
        start = end;
        errors.push((end, tile_error(&film, &reference, 4)));
    }
    let (distributed, _) = render_range(&scene, &settings(&scene, IntegratorKind::Distributed), 0..256, 2, None);
    let cook = tile_error(&distributed, &reference, 4);
    eprintln!("photon vs path (4x4 tiles, relative RMSE): {errors:?}; distributed at 256 spp: {cook:.4}");
    for w in errors.windows(2) {
        assert!(w[1].1 < w[0].1, "error must fall as passes accumulate: {errors:?}");
    }
    let last = errors.last().expect("errors").1;
    assert!(last < 0.05, "photon vs path at 256 spp: relative tile RMSE {last:.4} >= 0.05");
    assert!(cook > 3.0 * last, "distributed ({cook:.4}) should miss what photons add ({last:.4})");
}

#[test]
fn emitted_photon_power_sums_to_the_lights_power() {
    // Two coloured sphere lights and a point light, with a photon count that does not split
    // evenly: each light's photons carry Φ_light / N_light, so the sums are exact.
    let text = r#"
        [render]
        integrator = "photon"
        photons = 1001
        [camera]
        position = [0, 1, 5]
        look_at = [0, 0, 0]
        [materials.white]
        diffuse = [0.8, 0.8, 0.8]
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "white"
        [[lights]]
        type = "sphere"
        center = [0, 3, 0]
        radius = 0.5
        power = 100
        color = [1.0, 0.5, 0.25]
        [[lights]]
        type = "sphere"
        center = [2, 2, 0]
        radius = 0.1
        radiance = [30, 60, 90]
        [[lights]]
        type = "sphere"
        center = [-2, 2, 0]
        power = 7
    "#;
    let scene = Scene::from_toml(text, Path::new("energy.toml"), &MeshCache::default()).expect("scene");
    let s = RenderSettings::from_scene(&scene);
    let setup = PhotonSetup::new(&scene, &s).expect("a diffuse plane under lights needs indirect photons");
    assert!((1000..=1003).contains(&setup.count), "{}", setup.count);
    let power: glam::Vec3A = scene.lights.iter().map(|l| l.power()).sum();
    for (index, threads) in [(0, 1), (5, 2)] {
        let mut stats = penumbra_core::Stats::default();
        let map = PhotonMap::build(&scene, &setup, index, threads, &mut stats);
        assert_eq!(stats.photons, u64::from(setup.count));
        assert_eq!(map.emitted_count, setup.count);
        for c in 0..3 {
            let rel = (map.emitted[c] - f64::from(power[c])).abs() / f64::from(power[c]);
            assert!(rel < 1e-5, "channel {c}: emitted {} W, lights {} W", map.emitted[c], power[c]);
        }
        // Stored photons never carry more than was emitted in total (albedo < 1, no gain).
        let stored: f64 = map.photons.iter().filter(|p| p.segments == 1).map(|p| f64::from(p.power.x)).sum();
        assert!(stored > 0.0 && stored < map.emitted[0], "direct photons on the plane: {stored}");
    }
}

/// A closed diffuse sphere of radius 1 and albedo `a` with a sphere light of radius `r` and
/// power Φ at its centre, seen from inside.
fn furnace(a: f32, r: f32, extra: &str) -> Scene {
    let text = format!(
        r#"
        [render]
        width = 24
        height = 24
        max_depth = 64
        {extra}
        [camera]
        position = [0, 0, -0.4]
        look_at = [0.3, 0.2, -1]
        vfov_deg = 70
        [materials.wall]
        diffuse = [{a}, {a}, {a}]
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 1
        material = "wall"
        [[lights]]
        type = "sphere"
        center = [0, 0, 0]
        radius = {r}
        power = 100
    "#
    );
    Scene::from_toml(&text, Path::new("furnace.toml"), &MeshCache::default()).expect("furnace scene")
}

/// Radiance of the furnace's wall: direct irradiance E₀ = Φ/(4πR²) everywhere, and each bounce
/// sees the whole sphere but the light (a fraction f = (r/R)² of the irradiance it would get),
/// so the radiosity is B = a·E₀ / (1 - a(1 - f)) and L = B/π.
fn furnace_radiance(a: f64, r: f64) -> f64 {
    let e0 = 100.0 / (4.0 * std::f64::consts::PI);
    a * e0 / (1.0 - a * (1.0 - r * r)) / std::f64::consts::PI
}

fn film_mean(f: &Film) -> f64 {
    (0..f.len()).map(|i| f64::from(f.mean(i).element_sum()) / 3.0).sum::<f64>() / f.len() as f64
}

#[test]
fn furnace_reaches_the_analytic_radiance_with_the_path_tracer() {
    for (a, r) in [(0.5f32, 0.05f32), (0.8, 0.2)] {
        let scene = furnace(a, r, "");
        let (film, _) = render_range(&scene, &settings(&scene, IntegratorKind::Path), 0..256, 2, None);
        let (got, want) = (film_mean(&film), furnace_radiance(f64::from(a), f64::from(r)));
        eprintln!("furnace a = {a}, r = {r}: path {got:.5}, analytic {want:.5}");
        assert!((got - want).abs() / want < 0.01, "a = {a}, r = {r}: path tracer {got}, analytic {want}");
        // Every pixel too, within its own noise.
        for i in 0..film.len() {
            let v = f64::from(film.mean(i).x);
            assert!((v - want).abs() / want < 0.15, "pixel {i}: {v} vs {want}");
        }
    }
}

#[test]
fn furnace_reaches_the_analytic_radiance_with_photon_mapping() {
    // Indirect light here is all final gather into the photon map: its density estimate of a
    // uniform radiosity is exact up to the curvature of the wall within the radius.
    let (a, r) = (0.5f32, 0.05f32);
    let scene = furnace(a, r, "photons = 4000\nphoton_radius = 0.1");
    let (film, stats) = render_range(&scene, &settings(&scene, IntegratorKind::Photon), 0..64, 2, None);
    assert_eq!(stats.photons, 64 * 4000);
    let (got, want) = (film_mean(&film), furnace_radiance(f64::from(a), f64::from(r)));
    eprintln!("furnace a = {a}: photon {got:.5}, analytic {want:.5}");
    assert!((got - want).abs() / want < 0.02, "photon mapping {got}, analytic {want}");
}

#[test]
fn same_seed_gives_the_same_image_on_1_and_2_threads_for_each_integrator() {
    let scene = caustic(40, 24, 0.1);
    for kind in IntegratorKind::ALL {
        let s = settings(&scene, kind);
        let (one, st1) = render_range(&scene, &s, 0..6, 1, None);
        let (two, st2) = render_range(&scene, &s, 0..6, 2, None);
        assert_eq!(one, two, "{}: 1 and 2 threads differ", kind.name());
        assert_eq!(st1, st2, "{}: work counters differ", kind.name());
        // Split sample ranges merge into exactly the whole range (photon map i goes with
        // sample index i wherever it is rendered).
        let (mut a, _) = render_range(&scene, &s, 0..2, 2, None);
        let (b, _) = render_range(&scene, &s, 2..6, 1, None);
        a.merge(&b);
        assert_eq!(a, one, "{}: split ranges differ", kind.name());
    }
    let (p, _) = render_range(&scene, &settings(&scene, IntegratorKind::Photon), 0..6, 2, None);
    let (d, _) = render_range(&scene, &settings(&scene, IntegratorKind::Distributed), 0..6, 2, None);
    assert_ne!(p, d, "photon maps must add light to the caustic scene");
}

#[test]
fn progressive_renderer_builds_photon_maps_per_pass_and_matches_render_range() {
    let scene = Arc::new(caustic(40, 24, 0.1));
    let s = settings(&scene, IntegratorKind::Photon);
    let r = Renderer::start(scene.clone(), s, 2, Target { spp: Some(8), rel_error: None }, false);
    let frame = r.wait_for_spp(8, Duration::from_secs(120)).expect("8 spp within two minutes");
    assert_eq!(frame.spp, 8);
    assert!(frame.stats.photons >= 8 * 16_384, "photons traced: {}", frame.stats.photons);
    let (_, spp, film) = r.film();
    assert_eq!(spp, 8);
    let (expected, _) = render_range(&scene, &s, 0..8, 1, None);
    assert_eq!(film, expected, "progressive passes differ from one render of samples 0..8");
}

#[test]
fn no_photon_pass_when_nothing_needs_one() {
    // Diffuse only, indirect off: photons could only map direct light, which shadow rays give.
    let mut desc = Scene::load(&asset("caustic.toml")).expect("caustic.toml").desc;
    desc.render.width = 16;
    desc.render.height = 12;
    desc.render.photon_indirect = false;
    desc.objects.retain(|o| !matches!(o, ObjectDesc::Sphere { .. }));
    let scene = build(desc.clone());
    let s = settings(&scene, IntegratorKind::Photon);
    assert!(PhotonSetup::new(&scene, &s).is_none());
    let (film, stats) = render_range(&scene, &s, 0..2, 2, None);
    assert_eq!(stats.photons, 0);
    let (cook, _) = render_range(&scene, &settings(&scene, IntegratorKind::Distributed), 0..2, 2, None);
    assert_eq!(film, cook, "without photon maps, photon renders as distributed");
    // Indirect on: a map of indirect light is needed even without glass...
    desc.render.photon_indirect = true;
    let scene = build(desc.clone());
    assert!(PhotonSetup::new(&scene, &settings(&scene, IntegratorKind::Photon)).is_some());
    // ...and with glass but indirect off, a caustics-only map.
    let scene = caustic(16, 12, 0.1);
    let mut d = scene.desc.clone();
    d.render.photon_indirect = false;
    let scene = build(d);
    let setup = PhotonSetup::new(&scene, &settings(&scene, IntegratorKind::Photon)).expect("caustics need photons");
    assert!(!setup.indirect);
    // Other integrators never trace photons.
    assert!(PhotonSetup::new(&scene, &settings(&scene, IntegratorKind::Path)).is_none());
}

#[test]
fn photon_options_are_validated_with_their_field() {
    let base = std::fs::read_to_string(asset("caustic.toml")).expect("caustic.toml");
    for (line, field, words) in [
        ("photon_radius = 0.0", "render.photon_radius", "must be > 0"),
        ("photon_radius = -1.0", "render.photon_radius", "must be > 0"),
        ("photon_alpha = 1.0", "render.photon_alpha", "(0, 1)"),
        ("photons = 100000000", "render.photons", "at most"),
    ] {
        let text = base.replacen("[render]\n", &format!("[render]\n{line}\n"), 1);
        let e = Scene::from_toml(&text, &asset("caustic.toml"), &MeshCache::default())
            .err()
            .unwrap_or_else(|| panic!("`{line}` must be rejected"));
        let msg = e.to_string();
        assert!(msg.contains(field) && msg.contains(words), "`{line}`: {msg}");
    }
    let text = base.replacen("[render]\n", "[render]\nphotons = 5000\nphoton_radius = 0.02\n", 1);
    let scene = Scene::from_toml(&text, &asset("caustic.toml"), &MeshCache::default()).expect("valid options");
    let setup = PhotonSetup::new(&scene, &settings(&scene, IntegratorKind::Photon)).expect("setup");
    assert_eq!((setup.count, setup.radius), (5000, 0.02));
    assert!(setup.radius_at(63) < 0.02 * 0.6);
}

#[test]
fn emissive_surfaces_light_diffuse_ones_through_the_final_gather() {
    // Emissive surfaces emit no photons; the final gather sees them, as the path tracer's
    // diffuse bounces do (one bounce: the floor is the only diffuse surface).
    let text = r#"
        [render]
        width = 24
        height = 16
        [camera]
        position = [0, 1, 3]
        look_at = [0, 0, 0]
        [materials.floor]
        diffuse = [0.5, 0.5, 0.5]
        [materials.panel]
        emission = [2.0, 1.5, 1.0]
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "floor"
        [[objects]]
        type = "quad"
        corner = [-2, 1.5, -2]
        edge_u = [0, 0, 4]
        edge_v = [4, 0, 0]
        material = "panel"
        [[lights]]
        type = "sphere"
        center = [0, 1, 0]
        radius = 0.1
        power = 1
    "#;
    let scene = Scene::from_toml(text, Path::new("panel.toml"), &MeshCache::default()).expect("scene");
    let (path, _) = render_range(&scene, &settings(&scene, IntegratorKind::Path), 0..256, 2, None);
    let (photon, _) = render_range(&scene, &settings(&scene, IntegratorKind::Photon), 0..256, 2, None);
    let (cook, _) = render_range(&scene, &settings(&scene, IntegratorKind::Distributed), 0..16, 2, None);
    let (p, t, d) = (film_mean(&photon), film_mean(&path), film_mean(&cook));
    eprintln!("emissive panel: photon {p:.4}, path {t:.4}, distributed {d:.4}");
    assert!((p - t).abs() / t < 0.02, "photon {p} vs path {t}");
    assert!(d < 0.8 * t, "distributed ({d}) leaves the panel's light out");
}

/// Caustic connections (diffuse hits send extra rays towards the scene's mirror and glass
/// objects, followed through delta lobes to a light; combined with the path's own bounce by the
/// balance heuristic) change no expected value and lower the error at equal spp: through the
/// glass sphere of the caustic scene, the same sphere made a mirror, and a glass box mesh in
/// its place (aimed at through its bounding sphere). The light is large here so that cosine
/// bounces alone find the caustic often enough to be a reference.
#[test]
fn caustic_connections_are_unbiased_and_lower_the_error() {
    for case in ["glass sphere", "mirror sphere", "glass box mesh"] {
        let mut desc = caustic(48, 32, 1.0).desc;
        let dir = std::env::temp_dir().join(format!("penumbra-caustic-box-{}", std::process::id()));
        match case {
            "mirror sphere" => {
                let glass = desc.materials.get_mut("glass").expect("the caustic scene has a glass");
                (glass.k_transmitted, glass.fresnel) = (None, false);
            }
            "glass box mesh" => {
                let sphere =
                    desc.objects.iter().position(|o| matches!(o, ObjectDesc::Sphere { .. })).expect("a sphere");
                let mesh = format!("type = \"mesh\"\nfile = {:?}\nmaterial = \"glass\"\n", box_obj_in(&dir));
                desc.objects[sphere] = toml::from_str(&mesh).expect("a mesh object");
            }
            _ => {}
        }
        let scene = build(desc);
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(scene.caustic_targets.len(), 1, "{case}: one caustic target");
        if case == "glass box mesh" {
            let (c, r) = scene.caustic_targets[0];
            assert!(
                c.distance(glam::Vec3A::new(0.0, 0.8, 0.0)) < 1e-5 && (r - 0.8 * 3f32.sqrt()).abs() < 1e-4,
                "{c} {r}"
            );
        }
        let on = settings(&scene, IntegratorKind::Path);
        assert!(on.specular_sampling, "on by default");
        let off = RenderSettings { specular_sampling: false, ..on };
        // Unbiased: per 12x8-pixel block, the means of 16 independent renders with and without
        // connections agree within their standard errors: |z| below 5 in all 16 blocks. (It is
        // 1.7, 4.1 and 1.7 here, the largest where cosine bounces alone still leave rare bright
        // samples, so that their standard error is underestimated; counting a light reached
        // through the sphere fully after a connection, a double count, gives 80.)
        let blocks = |s: &RenderSettings| -> Vec<Vec<f64>> {
            (1..=16u64)
                .map(|seed| {
                    block_means(&render_range(&scene, &RenderSettings { seed, ..*s }, 0..256, 2, None).0, 12, 8)
                })
                .collect()
        };
        let (b_on, b_off) = (blocks(&on), blocks(&off));
        let mut worst = 0f64;
        for k in 0..b_on[0].len() {
            let (m_on, se_on) = mean_and_se(b_on.iter().map(|b| b[k]));
            let (m_off, se_off) = mean_and_se(b_off.iter().map(|b| b[k]));
            let z = (m_on - m_off).abs() / (se_on * se_on + se_off * se_off).sqrt();
            worst = worst.max(z);
        }
        // Lower error: the spread between the seeds' renders, summed over the blocks.
        let spread =
            |b: &[Vec<f64>]| (0..b[0].len()).map(|k| mean_and_se(b.iter().map(|x| x[k])).1.powi(2)).sum::<f64>();
        let (v_on, v_off) = (spread(&b_on), spread(&b_off));
        eprintln!(
            "{case}: largest |z| of a block {worst:.2}; variance of the block means with / without connections {v_on:.3e} / {v_off:.3e}"
        );
        assert!(worst < 5.0, "{case}: connections moved a block mean by {worst} standard errors");
        // (0.29x and 0.15x through the spheres, which focus the light; 0.88x through the box,
        // whose flat faces only shift it.)
        let most = if case == "glass box mesh" { 0.95 } else { 0.8 };
        assert!(v_on < most * v_off, "{case}: connections did not lower the error: {v_on} vs {v_off}");
    }
}

/// Smooth glass in a uniform environment of radiance 1 (a furnace): glass loses nothing, so
/// every pixel shows exactly 1 whatever the path, as long as paths are not cut short. Camera
/// rays on glass follow both the Fresnel-weighted reflection and refraction in the path tracer,
/// deeper vertices choose one at random: both must conserve energy exactly in expectation.
#[test]
fn glass_in_a_white_environment_shows_the_environment_with_the_path_tracer() {
    let text = r#"
        background = [1, 1, 1]
        [render]
        width = 24
        height = 24
        max_depth = 64
        [camera]
        position = [0, 0, -3]
        look_at = [0, 0, 0]
        vfov_deg = 40
        [materials.glass]
        k_transmitted = [1, 1, 1]
        k_reflected = [1, 1, 1]
        ior = 1.5
        fresnel = true
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 1
        material = "glass"
        [[objects]]
        type = "sphere"
        center = [1.1, 0.7, -0.9]
        radius = 0.3
        material = "glass"
    "#;
    let scene = Scene::from_toml(text, Path::new("glass-furnace.toml"), &MeshCache::default()).expect("scene");
    let (film, stats) = render_range(&scene, &settings(&scene, IntegratorKind::Path), 0..64, 2, None);
    let mean = film_mean(&film);
    eprintln!("glass furnace: mean {mean:.5}, {} secondary rays", stats.secondary_rays);
    assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
    for i in 0..film.len() {
        let v = f64::from(film.mean(i).x);
        assert!((v - 1.0).abs() < 0.05, "pixel {i}: {v}");
    }
}
