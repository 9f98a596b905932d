//! Sphere lights seen through the lens, also sampled from the lights (`lens_light`): the bokeh
//! of a small light against its closed form, the same image as uniform lens sampling where
//! the light is partly hidden, and no cost where no light can be seen.

mod common;

use common::{render, scene};
use penumbra_core::SamplerKind;

/// A camera at the origin looking down −z with a lens of radius 0.2 focused at 2, and a light
/// of radius `r` and radiance 100 at depth 20 on the axis; `extra` adds objects.
fn bokeh_scene(width: u32, height: u32, vfov: f32, aperture: &str, r: f32, extra: &str) -> penumbra_core::Scene {
    scene(&format!(
        r#"
        [render]
        width = {width}
        height = {height}
        [camera]
        position = [0, 0, 0]
        look_at = [0, 0, -1]
        vfov_deg = {vfov}
        aperture_radius = 0.2
        focus_distance = 2
        {aperture}
        [materials.grey]
        diffuse = [0.5, 0.5, 0.5]
        {extra}
        [[lights]]
        type = "sphere"
        center = [0, 0, -20]
        radius = {r}
        radiance = [100, 100, 100]
        "#
    ))
}

#[test]
fn the_bokeh_of_a_small_light_has_its_closed_form_value() {
    // A narrow view (0.5°) deep inside the bokeh disc: from every focal point F the light
    // subtends a cone of half-angle θ with sin θ = r/18, which meets the lens plane (2 in front
    // of F) in a disc of radius 2·tan θ, so a pixel sees the light from the fraction
    // (2·tan θ / 0.2)² ≈ 1.2 % of the lens: L times that. Uniform lens points alone would find
    // it in about 64 of these 5184 samples.
    let sc = bokeh_scene(9, 9, 0.5, "", 0.2, "");
    assert_eq!(sc.lens_lights, vec![0]);
    let (film, stats) = render(&sc, 64, SamplerKind::Sobol, 2);
    let tan = 0.2f64 / (18.0f64 * 18.0 - 0.04).sqrt();
    let expect = 100.0 * (2.0 * tan / 0.2).powi(2);
    let mean = (0..81).map(|i| f64::from(film.mean(i).x)).sum::<f64>() / 81.0;
    assert!((mean / expect - 1.0).abs() < 0.01, "bokeh {mean} against {expect}");
    // Every pixel, not just the mean: the light technique leaves little noise.
    for i in 0..81 {
        let v = f64::from(film.mean(i).x);
        assert!((v / expect - 1.0).abs() < 0.05, "pixel {i}: {v} against {expect}");
    }
    assert!(stats.camera_rays > stats.samples, "the light technique traced no rays");
}

#[test]
fn with_the_light_partly_hidden_the_image_is_that_of_uniform_lens_sampling() {
    // A sphere halfway to the light hides part of it from part of the lens (its edge crosses
    // the view's axis). The round lens (lights sampled through the lens too) against a
    // 32-blade polygon, which takes no part (uniform lens points only). In this narrow view
    // every pixel sees the light through a region well inside both apertures, so the images
    // differ only by the uniform density: the polygon's is higher by the ratio of the areas.
    // Compared on 3x3 tiles. (The same lens with and without the light technique agreed
    // within 0.1 % on every tile at 4096 spp when this was written.)
    let extra = r#"
        [[objects]]
        type = "sphere"
        center = [0.6, 0, -10]
        radius = 0.6
        material = "grey"
        "#;
    let round = bokeh_scene(9, 9, 0.5, "", 1.0, extra);
    let polygon = bokeh_scene(9, 9, 0.5, "aperture_blades = 32", 1.0, extra);
    assert_eq!(round.lens_lights, vec![0]);
    assert!(polygon.lens_lights.is_empty());
    let (a, _) = render(&round, 256, SamplerKind::Sobol, 2);
    let (b, _) = render(&polygon, 8192, SamplerKind::Sobol, 2);
    let n = 32.0f64;
    let areas = std::f64::consts::PI / (n / 2.0 * (std::f64::consts::TAU / n).sin());
    let tile = |f: &penumbra_core::Film, tx: u32, ty: u32| -> f64 {
        let mut s = 0.0;
        for y in ty * 3..ty * 3 + 3 {
            for x in tx * 3..tx * 3 + 3 {
                s += f64::from(f.mean((y * 9 + x) as usize).x);
            }
        }
        s / 9.0
    };
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for ty in 0..3 {
        for tx in 0..3 {
            let (ta, tb) = (tile(&a, tx, ty), tile(&b, tx, ty) / areas);
            assert!((ta / tb - 1.0).abs() < 0.01, "tile ({tx}, {ty}): {ta} against {tb}");
            (lo, hi) = (lo.min(ta), hi.max(ta));
        }
    }
    // The sphere hides part of the light: unhidden, a pixel would read L·(2·tan θ / 0.2)² with
    // sin θ = 1/18 (as in the closed-form test).
    let tan = 1.0f64 / (18.0f64 * 18.0 - 1.0).sqrt();
    let open = 100.0 * (2.0 * tan / 0.2).powi(2);
    assert!(lo > 0.2 * open && hi < 0.8 * open, "tiles from {lo} to {hi} of {open}: the sphere hides none or all");
}

#[test]
fn a_light_out_of_view_or_a_pinhole_takes_no_part() {
    // Behind the camera, far beside the view, or seen through a pinhole: no light technique.
    let behind = scene(
        r#"
        [camera]
        position = [0, 0, 0]
        look_at = [0, 0, -1]
        aperture_radius = 0.1
        focus_distance = 3
        [[lights]]
        type = "sphere"
        center = [0, 0, 5]
        radius = 1
        radiance = [1, 1, 1]
        [[lights]]
        type = "sphere"
        center = [400, 0, -5]
        radius = 1
        radiance = [1, 1, 1]
        [[lights]]
        type = "sphere"
        center = [0, 0, -5]
        radius = 1
        radiance = [1, 1, 1]
        "#,
    );
    assert_eq!(behind.lens_lights, vec![2], "only the light in front, in view");
    let pinhole = bokeh_scene(8, 8, 20.0, "", 0.2, "").desc;
    let mut desc = pinhole.clone();
    desc.camera.aperture_radius = Some(0.0);
    let sc = penumbra_core::Scene::build(desc, std::path::Path::new("test.toml"), &penumbra_core::MeshCache::default())
        .unwrap();
    assert!(sc.lens_lights.is_empty());
    // The viewer's default scene: a thin lens, its light above and behind the view.
    let scene1 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scene1.toml");
    assert!(penumbra_core::Scene::load(&scene1).unwrap().lens_lights.is_empty());
    // V8 of the variants shows its small light, far out of focus, in the frame.
    let v8 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bench/variants/V8_bokeh_light.json");
    assert_eq!(penumbra_core::Scene::load(&v8).unwrap().lens_lights, vec![1]);
}
