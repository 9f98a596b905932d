//! Sphere lights seen through a pinhole, their outlines subtracted as a control variate
//! (`light_silhouette`): a light on black is exact at one sample and covers each pixel by the
//! fraction a fine grid of rays finds; with ground, shadows, a sphere in front of the light and
//! a quad hiding part of its outline, the image is the one without the variate (chi-square over
//! tiles) and the noise of the outline and of the sphere's edge over the light is gone; lenses,
//! lights behind the eye and an eye inside a light take no part.

mod common;

use common::{render, scene, tile_chi_square};
use penumbra_core::SamplerKind;
use penumbra_core::light_silhouette;

/// A 48x36 image of a light of radius `r` and radiance 50 at `center`; `extra` adds objects,
/// `camera` camera keys (without a position: from the origin down −z, vfov 30°).
fn light_scene(center: [f32; 3], r: f32, camera: &str, extra: &str) -> penumbra_core::Scene {
    let camera = if camera.contains("position") {
        camera.to_string()
    } else {
        format!("position = [0, 0, 0]\nlook_at = [0, 0, -1]\nvfov_deg = 30\n{camera}")
    };
    let [x, y, z] = center;
    scene(&format!(
        r#"
        [render]
        width = 48
        height = 36
        [camera]
        {camera}
        [materials.grey]
        diffuse = [0.6, 0.6, 0.6]
        {extra}
        [[lights]]
        type = "sphere"
        center = [{x}, {y}, {z}]
        radius = {r}
        radiance = [50, 50, 50]
        "#
    ))
}

/// The fraction of pixel (x, y) whose camera rays meet the sphere (`center`, `r`), from an
/// n × n grid of the scene's own pinhole directions.
fn grid_coverage(sc: &penumbra_core::Scene, x: u32, y: u32, center: [f32; 3], r: f32, n: u32) -> f64 {
    let cam = &sc.camera;
    let v = (glam::Vec3A::from(center).as_dvec3() - cam.position.as_dvec3()).to_array();
    let (vv, rr) = (v.iter().map(|c| c * c).sum::<f64>(), f64::from(r) * f64::from(r));
    let mut hits = 0u64;
    for i in 0..n {
        for j in 0..n {
            let px = x as f32 + (i as f32 + 0.5) / n as f32;
            let py = y as f32 + (j as f32 + 0.5) / n as f32;
            let d = cam.pinhole_dir(px, py, 48, 36).normalize().as_dvec3().to_array();
            let dd: f64 = d.iter().map(|c| c * c).sum();
            let dv: f64 = d.iter().zip(&v).map(|(a, b)| a * b).sum();
            hits += u64::from(dv > 0.0 && dv * dv >= dd * (vv - rr));
        }
    }
    hits as f64 / f64::from(n * n)
}

#[test]
fn a_light_on_black_is_exact_at_one_sample_and_covers_each_pixel_as_rays_do() {
    // Nothing but the light: partly cut by the right edge of the image; and a small, distant
    // one through a tilted, narrow view (1.5°), where an ellipse computed as if the camera's
    // f32 vectors were exactly orthonormal would be off by about a per cent.
    let tilted = "position = [0.2, 0.1, 0]\nlook_at = [0.21, 0.106, -1]\nup = [0.3, 1, 0.2]\nvfov_deg = 1.5";
    for (center, r, camera) in [([1.55f32, 0.3, -6.0], 0.9, ""), ([0.6, 0.345, -40.0], 0.1, tilted)] {
        let sc = light_scene(center, r, camera, "");
        assert_eq!(sc.silhouettes.len(), 1);
        let (one, _) = render(&sc, 1, SamplerKind::Sobol, 2);
        let (many, _) = render(&sc, 64, SamplerKind::Sobol, 1);
        let mut outline = 0;
        for y in 0..36 {
            for x in 0..48 {
                let i = (y * 48 + x) as usize;
                let (a, b) = (f64::from(one.mean(i).x), f64::from(many.mean(i).x));
                // Every sample of a pixel is ∫c: one sample is as good as 64.
                assert!((a - b).abs() <= 1e-4 * (1.0 + b), "pixel ({x}, {y}): {a} at 1 spp, {b} at 64");
                if a > 0.0 && a < 50.0 {
                    // A 1024 × 1024 grid of rays finds the fraction to about ±0.1 %.
                    let grid = 50.0 * grid_coverage(&sc, x, y, center, r, 1024);
                    assert!((a - grid).abs() <= 50.0 * 2e-3, "{camera}: pixel ({x}, {y}): {a}, a grid of rays {grid}");
                    outline += 1;
                } else {
                    assert_eq!(a, 50.0 * grid_coverage(&sc, x, y, center, r, 8), "pixel ({x}, {y})");
                }
            }
        }
        assert!(outline > 20, "{camera}: only {outline} pixels on the outline");
    }
}

/// Over an n × n grid of pixel (x, y)'s camera rays, how many meet the light (`center`, `r`)
/// but not the sphere `occ`, and how many meet both.
fn grid_hidden(
    sc: &penumbra_core::Scene,
    x: u32,
    y: u32,
    light: ([f32; 3], f32),
    occ: ([f32; 3], f32),
    n: u32,
) -> (u32, u32) {
    let cam = &sc.camera;
    let meets = |d: glam::DVec3, (c, r): ([f32; 3], f32)| {
        let v = glam::Vec3A::from(c).as_dvec3() - cam.position.as_dvec3();
        let dv = d.dot(v);
        dv > 0.0 && dv * dv >= d.length_squared() * (v.length_squared() - f64::from(r) * f64::from(r))
    };
    let (mut seen, mut hidden) = (0, 0);
    for i in 0..n {
        for j in 0..n {
            let px = x as f32 + (i as f32 + 0.5) / n as f32;
            let py = y as f32 + (j as f32 + 0.5) / n as f32;
            let d = cam.pinhole_dir(px, py, 48, 36).normalize().as_dvec3();
            if meets(d, light) {
                if meets(d, occ) { hidden += 1 } else { seen += 1 }
            }
        }
    }
    (seen, hidden)
}

#[test]
fn with_occluders_the_image_is_unbiased_and_the_edges_over_the_light_lose_their_noise() {
    // Ground lit by the light; a grey sphere in front hides its left part (the sphere's edge
    // over it takes the variate), a quad its lower right, outline included (where the variate
    // must not be taken).
    let objects = r#"
        [[objects]]
        type = "plane"
        point = [0, -1.2, 0]
        normal = [0, 1, 0]
        material = "grey"
        [[objects]]
        type = "sphere"
        center = [0.4, 0.4, -4.0]
        radius = 0.3
        material = "grey"
        [[objects]]
        type = "quad"
        corner = [0.78, -0.5, -3.0]
        edge_u = [2, 0, 0]
        edge_v = [0, 0.8, 0]
        material = "grey"
    "#;
    let (center, occ) = ([1.2f32, 0.6, -6.0], ([0.4f32, 0.4, -4.0], 0.3f32));
    let with = light_scene(center, 0.6, "", objects);
    let mut without = light_scene(center, 0.6, "", objects);
    without.silhouettes.clear();
    let (fa, _) = render(&with, 256, SamplerKind::Sobol, 2);
    // Without the variate: independent samples (an unbiased variance estimate), another seed.
    let mut s = penumbra_core::RenderSettings::from_scene(&without);
    (s.sampler, s.seed) = (SamplerKind::Independent, 7);
    let (fb, _) = penumbra_core::render_range(&without, &s, 0..1024, 2, None);

    // The pixels that take the variate; those the sphere's edge crosses over the light; those
    // the light's outline crosses, left of the sphere and right of the quad, that do not.
    let raster = with.camera.raster(48, 36);
    let mut stats = penumbra_core::Stats::default();
    let (mut taken, mut edge, mut refused) = (Vec::new(), Vec::new(), 0);
    for y in 0..36 {
        for x in 0..48 {
            let i = (y * 48 + x) as usize;
            let rim = light_silhouette::pixel(&with, &raster, x, y, &mut stats);
            if rim.is_some() {
                taken.push(i);
            }
            let (seen, hidden) = grid_hidden(&with, x, y, (center, 0.6), occ, 16);
            let (u, v) = raster.image_plane(f64::from(x) + 0.5, f64::from(y) + 0.5);
            let behind_quad = u > 0.25 && v < 0.11;
            if seen > 8 && hidden > 8 && !behind_quad {
                edge.push(i);
                assert!(rim.is_some(), "pixel ({x}, {y}) on the sphere's edge over the light takes no variate");
            }
            let cov = grid_coverage(&with, x, y, center, 0.6, 16);
            if rim.is_none() && cov > 0.05 && cov < 0.95 {
                refused += 1;
            }
        }
    }
    assert!(
        taken.len() > 20 && edge.len() > 4 && refused > 3,
        "{} pixels take the variate, {} on the sphere's edge, {refused} refuse",
        taken.len(),
        edge.len()
    );

    // Same expectation: 4x4 tiles, chi-square of the differences by their variances (Sobol's
    // is pessimistic, so the statistic runs low; a wrong offset on the outline, tens of the
    // tile's standard deviations, would not).
    let (chi2, dof, p) = tile_chi_square(&fa, &fb, 48, 0);
    assert!(p > 1e-4, "tiles differ: chi2 {chi2} over {dof} tiles, p = {p}");

    // Where taken, and on the sphere's edge alone, the noise falls by far more than ten
    // times (the same samples without it).
    let (fc, _) = render(&without, 256, SamplerKind::Sobol, 2);
    let var =
        |f: &penumbra_core::Film, px: &[usize]| px.iter().map(|&i| f64::from(f.variance_of_mean(i).x)).sum::<f64>();
    for (name, px) in [("outline", &taken), ("sphere's edge", &edge)] {
        let (va, vc) = (var(&fa, px), var(&fc, px));
        assert!(va * 20.0 < vc, "variance on the {name} {va} with the variate, {vc} without");
    }
}

#[test]
fn lenses_lights_behind_and_an_eye_inside_a_light_take_no_part() {
    let lens = light_scene([0.5, 0.0, -6.0], 0.9, "aperture_radius = 0.1\nfocus_distance = 6", "");
    assert!(lens.silhouettes.is_empty(), "a lens blurs the outline: lens_light's part");
    assert!(light_scene([0.0, 0.0, 6.0], 0.9, "", "").silhouettes.is_empty(), "behind the eye");
    assert!(light_scene([0.0, 0.0, -0.5], 0.9, "", "").silhouettes.is_empty(), "eye inside");
    // Beside the eye, its cone reaching behind it: the plane cuts no ellipse.
    assert!(light_scene([3.0, 0.0, -0.2], 0.9, "", "").silhouettes.is_empty(), "beside");
    assert_eq!(light_scene([0.5, 0.0, -6.0], 0.9, "", "").silhouettes.len(), 1);
}
