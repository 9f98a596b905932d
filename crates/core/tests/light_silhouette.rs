//! Sphere lights seen through a pinhole, their outlines subtracted as a control variate
//! (`light_silhouette`): a light on black is exact at one sample and covers each pixel by the
//! fraction a fine grid of rays finds; with ground, shadows, a sphere and a mesh in front of the
//! light and a quad hiding part of its outline, the image is the one without the variate
//! (chi-square over tiles) and the noise of the outline and of the sphere's and the mesh's edges
//! over the light is gone; lenses, lights behind the eye and an eye inside a light take no part.

use crate::common;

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

/// What the camera rays of pixel (x, y) see first, over an n × n grid of them.
#[derive(Default)]
struct Seen {
    light: u32,
    sphere: u32,
    mesh: u32,
    quad: u32,
    /// Thin quads (an edge shorter than 0.1).
    bar: u32,
}

fn first_hits(sc: &penumbra_core::Scene, x: u32, y: u32, n: u32) -> Seen {
    use penumbra_core::accel::Owner;
    use penumbra_core::shape::Shape;
    let cam = &sc.camera;
    let mut seen = Seen::default();
    let mut stats = penumbra_core::Stats::default();
    for i in 0..n {
        for j in 0..n {
            let (px, py) = (x as f32 + (i as f32 + 0.5) / n as f32, y as f32 + (j as f32 + 0.5) / n as f32);
            let d = cam.pinhole_dir(px, py, 48, 36).normalize();
            let Some(h) = sc.accel.intersect(cam.position, d, 0.0, f32::INFINITY, 0.0, &mut stats) else { continue };
            match (h.owner, sc.accel.primitives().get(h.prim as usize).map(|p| p.shape)) {
                (Owner::Light(_), _) => seen.light += 1,
                (_, Some(Shape::Sphere { .. })) => seen.sphere += 1,
                (_, Some(Shape::Triangle { .. })) => seen.mesh += 1,
                (_, Some(Shape::Quad { edge_u, edge_v, .. })) if edge_u.length().min(edge_v.length()) < 0.1 => {
                    seen.bar += 1
                }
                (_, Some(Shape::Quad { .. })) => seen.quad += 1,
                _ => {}
            }
        }
    }
    seen
}

#[test]
fn with_occluders_the_image_is_unbiased_and_the_edges_over_the_light_lose_their_noise() {
    // Ground lit by the light; in front of it a grey sphere hides its left part, a small box
    // mesh its upper right and a wall reaching back beyond the light, apart from it, its lower
    // right (their edges over the light take the variate); a bar piercing the light crosses
    // its top, outline included (a shape that meets the light takes no part, and where it
    // hides the outline the variate must not be taken).
    let dir = std::env::temp_dir().join(format!("penumbra-silhouette-box-{}", std::process::id()));
    let box_obj = common::box_obj_in(&dir);
    let objects = format!(
        r#"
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
        type = "mesh"
        file = {:?}
        scale = 0.25
        translate = [0.9, 0.4, -3.5]
        material = "grey"
        [[objects]]
        type = "quad"
        corner = [0.78, -0.5, -3.0]
        edge_u = [3, 0, -6]
        edge_v = [0, 0.8, 0]
        material = "grey"
        [[objects]]
        type = "quad"
        corner = [0.2, 0.93, -5.0]
        edge_u = [2.0, 0, -2.0]
        edge_v = [0, 0.06, 0]
        material = "grey"
        "#,
        box_obj
    );
    let center = [1.2f32, 0.6, -6.0];
    let with = light_scene(center, 0.6, "", &objects);
    let mut without = light_scene(center, 0.6, "", &objects);
    let _ = std::fs::remove_dir_all(&dir);
    without.silhouettes.clear();
    let (fa, _) = render(&with, 256, SamplerKind::Sobol, 2);
    // Without the variate: independent samples (an unbiased variance estimate), another seed.
    let mut s = penumbra_core::RenderSettings::from_scene(&without);
    (s.sampler, s.seed) = (SamplerKind::Independent, 7);
    let (fb, _) = penumbra_core::render_range(&without, &s, 0..1024, 2, None);

    // The pixels that take the variate; those where the sphere's, the mesh's or the wall's
    // edge crosses the light (rays see both, not the bar), which must; those the light's
    // outline crosses that do not.
    let raster = with.camera.raster(48, 36);
    let mut stats = penumbra_core::Stats::default();
    let (mut taken, mut sphere_edge, mut mesh_edge, mut wall_edge, mut refused) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 0);
    for y in 0..36 {
        for x in 0..48 {
            let i = (y * 48 + x) as usize;
            let rim = light_silhouette::pixel(&with, &raster, x, y, &mut stats);
            if rim.is_some() {
                taken.push(i);
            }
            let seen = first_hits(&with, x, y, 16);
            if seen.light > 8 && seen.bar == 0 {
                for (edge, n, name) in [
                    (&mut sphere_edge, seen.sphere, "sphere"),
                    (&mut mesh_edge, seen.mesh, "mesh"),
                    (&mut wall_edge, seen.quad, "wall"),
                ] {
                    if n > 8 {
                        edge.push(i);
                        assert!(rim.is_some(), "pixel ({x}, {y}) on the {name}'s edge over the light takes no variate");
                    }
                }
            }
            let cov = grid_coverage(&with, x, y, center, 0.6, 16);
            if rim.is_none() && cov > 0.05 && cov < 0.95 {
                refused += 1;
            }
        }
    }
    let counts = (taken.len(), sphere_edge.len(), mesh_edge.len(), wall_edge.len(), refused);
    assert!(
        counts.0 > 20 && counts.1 > 4 && counts.2 > 4 && counts.3 > 4 && counts.4 > 3,
        "taken, on edges, refused: {counts:?}"
    );

    // Same expectation: 4x4 tiles, chi-square of the differences by their variances (Sobol's
    // is pessimistic, so the statistic runs low; a wrong offset on the outline, tens of the
    // tile's standard deviations, would not).
    let (chi2, dof, p) = tile_chi_square(&fa, &fb, 48, 0);
    assert!(p > 1e-4, "tiles differ: chi2 {chi2} over {dof} tiles, p = {p}");

    // Where taken, and on each occluder's edge alone, the noise falls by far more than ten
    // times (the same samples without it).
    let (fc, _) = render(&without, 256, SamplerKind::Sobol, 2);
    let var =
        |f: &penumbra_core::Film, px: &[usize]| px.iter().map(|&i| f64::from(f.variance_of_mean(i).x)).sum::<f64>();
    for (name, px) in
        [("outline", &taken), ("sphere's edge", &sphere_edge), ("mesh's edge", &mesh_edge), ("wall's edge", &wall_edge)]
    {
        let (va, vc) = (var(&fa, px), var(&fc, px));
        assert!(va * 20.0 < vc, "variance on the {name} {va} with the variate, {vc} without");
    }
}

#[test]
fn a_light_on_black_behind_black_occluders_is_exact_at_one_sample() {
    // Black occluders in front of the light: a sphere, a tilted quad, a small box mesh, a
    // sphere whose far side reaches back beyond the light's nearest point (apart from the
    // light, so in front of it wherever both are seen), and shapes that take no part (a strip
    // reaching behind the eye, one piercing the light). Where only listed shapes cross a pixel,
    // f = c for every sample, so one sample is ∫c, which a fine grid of the camera's own rays
    // must find; where the others do, the pixel keeps plain samples (86 pixels on edges are
    // exact when only what lies wholly nearer than the light is listed, 108 with the sphere).
    let dir = std::env::temp_dir().join(format!("penumbra-silhouette-black-{}", std::process::id()));
    let box_obj = common::box_obj_in(&dir);
    let objects = format!(
        r#"
        [materials.black]
        diffuse = [0, 0, 0]
        [[objects]]
        type = "sphere"
        center = [0.25, 0.15, -3.0]
        radius = 0.2
        material = "black"
        [[objects]]
        type = "quad"
        corner = [0.55, -0.5, -4.0]
        edge_u = [0.5, 0.1, 0.2]
        edge_v = [0.1, 0.45, -0.1]
        material = "black"
        [[objects]]
        type = "mesh"
        file = {:?}
        scale = 0.15
        translate = [0.7, 0.35, -3.5]
        material = "black"
        [[objects]]
        type = "quad"
        corner = [0.0, -0.3, 1.0]
        edge_u = [0, 0, -4.0]
        edge_v = [0.05, 0, 0]
        material = "black"
        [[objects]]
        type = "quad"
        corner = [0.35, -0.2, -2.0]
        edge_u = [0, 0, -8]
        edge_v = [0, 0.05, 0]
        material = "black"
        [[objects]]
        type = "sphere"
        center = [0.0, -0.05, -4.7]
        radius = 0.42
        material = "black"
        "#,
        box_obj
    );
    let center = [0.3f32, 0.05, -6.0];
    let sc = light_scene(center, 0.9, "", &objects);
    let _ = std::fs::remove_dir_all(&dir);
    let (one, _) = render(&sc, 1, SamplerKind::Sobol, 2);
    let (many, _) = render(&sc, 64, SamplerKind::Sobol, 1);
    let cam = &sc.camera;
    let mut stats = penumbra_core::Stats::default();
    let (mut exact, mut edges, mut plain) = (0, 0, 0);
    for y in 0..36 {
        for x in 0..48 {
            let i = (y * 48 + x) as usize;
            let (a, b) = (f64::from(one.mean(i).x), f64::from(many.mean(i).x));
            assert!(a.is_finite() && b.is_finite(), "pixel ({x}, {y})");
            if (a - b).abs() > 1e-4 * (1.0 + b) {
                plain += 1; // an unlisted shape's edge
                continue;
            }
            exact += 1;
            if a > 0.5 && a < 49.5 {
                // The light's share of a 128 × 128 grid of the pixel's rays.
                let n = 128;
                let mut lit = 0u32;
                for k in 0..n * n {
                    let px = x as f32 + ((k % n) as f32 + 0.5) / n as f32;
                    let py = y as f32 + ((k / n) as f32 + 0.5) / n as f32;
                    let d = cam.pinhole_dir(px, py, 48, 36).normalize();
                    let hit = sc.accel.intersect(cam.position, d, 0.0, f32::INFINITY, 0.0, &mut stats);
                    lit += u32::from(hit.is_some_and(|h| matches!(h.owner, penumbra_core::accel::Owner::Light(_))));
                }
                let grid = 50.0 * f64::from(lit) / f64::from(n * n);
                assert!((a - grid).abs() <= 50.0 * 4e-3, "pixel ({x}, {y}): {a}, a grid of rays {grid}");
                edges += 1;
            }
        }
    }
    assert!(edges > 100 && plain > 10, "{exact} pixels exact at one sample, {edges} of them on edges; {plain} plain");
}

#[test]
fn lenses_lights_behind_and_an_eye_inside_a_light_take_no_part() {
    let lens = light_scene([0.5, 0.0, -6.0], 0.9, "aperture_radius = 0.1\nfocus_distance = 6", "");
    assert!(lens.silhouettes.is_empty(), "a lens blurs the outline: lens_outline's part");
    assert!(light_scene([0.0, 0.0, 6.0], 0.9, "", "").silhouettes.is_empty(), "behind the eye");
    assert!(light_scene([0.0, 0.0, -0.5], 0.9, "", "").silhouettes.is_empty(), "eye inside");
    // Beside the eye, its cone reaching behind it: the plane cuts no ellipse.
    assert!(light_scene([3.0, 0.0, -0.2], 0.9, "", "").silhouettes.is_empty(), "beside");
    assert_eq!(light_scene([0.5, 0.0, -6.0], 0.9, "", "").silhouettes.len(), 1);
}
