//! Sphere lights seen through the lens, also sampled from the lights (`lens_light`): the bokeh
//! of a small light against its closed form, a partly hidden light against the lens integral
//! by quadrature (round and hexagonal apertures), and no cost where no light can be seen.

use crate::common;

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
    // A hexagonal aperture of the same radius: the same disc of lens points over the hexagon's
    // smaller area.
    let hex = bokeh_scene(9, 9, 0.5, "aperture_blades = 6", 0.2, "");
    assert_eq!(hex.lens_lights, vec![0]);
    let (film, _) = render(&hex, 64, SamplerKind::Sobol, 2);
    let hexagon = 3.0 * (std::f64::consts::PI / 3.0).sin() * 0.04;
    let expect = 100.0 * std::f64::consts::PI * (2.0 * tan).powi(2) / hexagon;
    for i in 0..81 {
        let v = f64::from(film.mean(i).x);
        assert!((v / expect - 1.0).abs() < 0.05, "hexagon, pixel {i}: {v} against {expect}");
    }
}

/// Whether the line from `a` towards `f` meets the sphere (`c`, `r`) in front of `a`, and at
/// what distance (f64, for the quadrature below).
fn hits(a: [f64; 3], f: [f64; 3], c: [f64; 3], r: f64) -> Option<f64> {
    let d = [f[0] - a[0], f[1] - a[1], f[2] - a[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let d = d.map(|x| x / len);
    let oc = [a[0] - c[0], a[1] - c[1], a[2] - c[2]];
    let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
    let disc = b * b - (oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r);
    (disc > 0.0 && -b - disc.sqrt() > 0.0).then(|| -b - disc.sqrt())
}

#[test]
fn with_the_light_partly_hidden_the_image_is_the_lens_integral() {
    // A sphere halfway to the light hides part of it from part of the lens (its edge crosses
    // the view's axis). Each pixel's value is L times the fraction of the lens (and of the
    // pixel) from which the ray through the focal point meets the light before the sphere:
    // computed here by quadrature (2x2 points per pixel, a 400x400 grid over the lens) and
    // compared on 3x3 tiles, for the round lens and a hexagon.
    let extra = r#"
        [[objects]]
        type = "sphere"
        center = [0.6, 0, -10]
        radius = 0.6
        material = "grey"
        "#;
    let tan_half = (0.25f64).to_radians().tan();
    for blades in [0u32, 6] {
        let aperture = if blades == 0 { String::new() } else { format!("aperture_blades = {blades}") };
        let sc = bokeh_scene(9, 9, 0.5, &aperture, 1.0, extra);
        assert_eq!(sc.lens_lights, vec![0]);
        let (film, _) = render(&sc, 256, SamplerKind::Sobol, 2);
        let cam = sc.camera;
        let mut expect = [0.0f64; 81];
        for (i, e) in expect.iter_mut().enumerate() {
            let (px, py) = ((i % 9) as f64, (i / 9) as f64);
            let (mut seen, mut on_lens) = (0u64, 0u64);
            for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                // The focal point of image point (px + sx, py + sy), 2 along −z.
                let x = (2.0 * (px + sx) / 9.0 - 1.0) * tan_half * 2.0;
                let y = (1.0 - 2.0 * (py + sy) / 9.0) * tan_half * 2.0;
                let f = [x, y, -2.0];
                for gy in 0..400 {
                    for gx in 0..400 {
                        let l = glam::Vec2::new(
                            (gx as f32 + 0.5) / 400.0 * 0.4 - 0.2,
                            (gy as f32 + 0.5) / 400.0 * 0.4 - 0.2,
                        );
                        if !cam.lens_contains(l) {
                            continue;
                        }
                        on_lens += 1;
                        let a = [f64::from(l.x), f64::from(l.y), 0.0];
                        if let Some(t) = hits(a, f, [0.0, 0.0, -20.0], 1.0)
                            && hits(a, f, [0.6, 0.0, -10.0], 0.6).is_none_or(|u| u > t)
                        {
                            seen += 1;
                        }
                    }
                }
            }
            *e = 100.0 * seen as f64 / on_lens as f64;
        }
        let tile = |v: &dyn Fn(usize) -> f64, tx: usize, ty: usize| -> f64 {
            (ty * 3..ty * 3 + 3).flat_map(|y| (tx * 3..tx * 3 + 3).map(move |x| y * 9 + x)).map(v).sum::<f64>() / 9.0
        };
        let open = 100.0 * (2.0 / (18.0f64 * 18.0 - 1.0).sqrt() / 0.2).powi(2);
        for ty in 0..3 {
            for tx in 0..3 {
                let got = tile(&|i| f64::from(film.mean(i).x), tx, ty);
                let want = tile(&|i| expect[i], tx, ty);
                assert!((got / want - 1.0).abs() < 0.01, "blades {blades}, tile ({tx}, {ty}): {got} against {want}");
                if blades == 0 {
                    // The sphere hides part of the light: unhidden, L·(2·tan θ / 0.2)².
                    assert!(want > 0.2 * open && want < 0.8 * open, "tile ({tx}, {ty}): {want} of {open}");
                }
            }
        }
    }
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
    let candidates = penumbra_core::lens_light::candidates(&behind.camera, &behind.lights);
    assert_eq!(candidates, vec![2], "only the light in front, in view");
    // That light is near focus (blur 0.017 of an image radius 0.2) with nothing before it: the
    // lens outline's variate takes it instead.
    assert!(behind.lens_lights.is_empty());
    assert_eq!(behind.lens_outlines.iter().map(|o| o.light).collect::<Vec<_>>(), vec![2]);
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
