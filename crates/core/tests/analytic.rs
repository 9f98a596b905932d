//! Closed-form checks: irradiance from a sphere light, the thin-lens blur circle, furnaces.

use crate::common;

use common::{render, scene};
use penumbra_core::{RenderSettings, SamplerKind, render_range};

#[test]
fn sphere_light_irradiance_on_a_diffuse_plane_matches_the_closed_form() {
    // A diffuse plane of albedo a under a sphere light fully above its tangent plane shows
    // a·L·(r/d)²·cos θ (E = L·π·(r/d)²·cos θ). The camera looks straight down with a 2° field,
    // so every pixel sees a point near the origin.
    let (a, l, r) = (0.8f64, 10.0f64, 0.5f64);
    let sc = scene(&format!(
        r#"
        [render]
        width = 8
        height = 8
        [camera]
        position = [0, 1, 0]
        look_at = [0, 0, 0]
        up = [0, 0, -1]
        vfov_deg = 2
        [materials.white]
        diffuse = [{a}, {a}, {a}]
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "white"
        [[lights]]
        type = "sphere"
        center = [1.5, 2.0, 0.5]
        radius = {r}
        radiance = [{l}, {l}, {l}]
        "#
    ));
    // One light sample per camera sample, the scene's automatic split (4 here), and a split
    // that is no power of two: each is unbiased.
    for k in [1, sc.auto_light_samples(penumbra_core::IntegratorKind::Distributed), 7] {
        let mut s = RenderSettings::from_scene(&sc);
        s.light_samples = k;
        let (film, _) = render_range(&sc, &s, 0..256, 2, None);
        let worst = worst_irradiance_error(&sc, &film, a, l, r);
        assert!(worst < 0.005, "light_samples = {k}: irradiance off by {:.3}% at worst", worst * 100.0);
    }
    assert_eq!(sc.auto_light_samples(penumbra_core::IntegratorKind::Distributed), 4);
}

fn worst_irradiance_error(sc: &penumbra_core::Scene, film: &penumbra_core::Film, a: f64, l: f64, r: f64) -> f64 {
    let cam = sc.camera;
    let mut worst = 0.0f64;
    for y in 0..8u32 {
        for x in 0..8u32 {
            // Pixel centre on the plane y = 0.
            let d = cam.pinhole_dir(x as f32 + 0.5, y as f32 + 0.5, 8, 8);
            let t = cam.position.y / -d.y;
            let p = cam.position + d * t;
            let to_l = glam::DVec3::new(1.5 - f64::from(p.x), 2.0 - f64::from(p.y), 0.5 - f64::from(p.z));
            let dist = to_l.length();
            let expected = a * l * (r / dist).powi(2) * (to_l.y / dist);
            let got = f64::from(film.mean((y * 8 + x) as usize).x);
            worst = worst.max((got - expected).abs() / expected);
        }
    }
    worst
}

#[test]
fn blur_circle_of_an_out_of_focus_point_matches_the_thin_lens_formula() {
    // A small sphere light at depth z, camera focused at f: its image is its own disc
    // convolved with a blur disc of radius A·|1 - f/z| (focal-plane units), i.e.
    // A·|1-f/z|·H/(2 f tan(vfov/2)) pixels. Second moments add under convolution:
    // E[r²] = R_blur²/2 + R_sphere²/2 + 1/6 (box filter).
    let (h, vfov, aperture, focus, z, rad) = (128u32, 20.0f64, 0.2f64, 4.0f64, 2.0f64, 0.05f64);
    let sc = scene(&format!(
        r#"
        [render]
        width = {h}
        height = {h}
        [camera]
        position = [0, 0, 0]
        look_at = [0, 0, -1]
        vfov_deg = {vfov}
        aperture_radius = {aperture}
        focus_distance = {focus}
        [[lights]]
        type = "sphere"
        center = [0, 0, -{z}]
        radius = {rad}
        radiance = [1, 1, 1]
        "#
    ));
    let (film, stats) = render(&sc, 64, SamplerKind::Sobol, 2);
    assert_eq!(stats.lens_samples, stats.samples);
    let c = f64::from(h) / 2.0;
    let (mut w, mut m2) = (0.0f64, 0.0f64);
    for y in 0..h {
        for x in 0..h {
            let v = f64::from(film.mean((y * h + x) as usize).x);
            let (dx, dy) = (f64::from(x) + 0.5 - c, f64::from(y) + 0.5 - c);
            w += v;
            m2 += v * (dx * dx + dy * dy);
        }
    }
    let tan = (vfov.to_radians() / 2.0).tan();
    let px_per_unit_at = |depth: f64| f64::from(h) / (2.0 * depth * tan);
    let blur = aperture * (1.0 - focus / z).abs() * px_per_unit_at(focus);
    // Angular radius of the sphere, projected.
    let sphere = (rad / (z * z - rad * rad).sqrt()) * f64::from(h) / (2.0 * tan);
    let measured = (2.0 * (m2 / w - 1.0 / 6.0) - sphere * sphere).sqrt();
    assert!((measured - blur).abs() / blur < 0.02, "blur radius {measured:.2} px, thin-lens formula {blur:.2} px");
}

fn furnace(material: &str, integrator: &str) -> (f64, f64, f64) {
    // A sphere under a uniform white background (radiance 1) that also lights it: no
    // material with k_d + k_r + k_t <= 1 may return more than 1.
    let sc = scene(&format!(
        r#"
        background = [1, 1, 1]
        [render]
        width = 24
        height = 24
        integrator = "{integrator}"
        [camera]
        position = [0, 0, 3]
        look_at = [0, 0, 0]
        vfov_deg = 30
        [materials.m]
        {material}
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 1
        material = "m"
        "#
    ));
    let (film, _) = render(&sc, 64, SamplerKind::Sobol, 2);
    let (mut lo, mut hi, mut sum) = (f64::INFINITY, 0.0f64, 0.0f64);
    for i in 0..film.len() {
        let v = film.mean(i);
        for c in 0..3 {
            lo = lo.min(f64::from(v[c]));
            hi = hi.max(f64::from(v[c]));
            sum += f64::from(v[c]);
        }
    }
    (lo, hi, sum / (3 * film.len()) as f64)
}

#[test]
fn furnace_creates_no_energy() {
    for integrator in ["distributed", "path"] {
        // Convex sphere: diffuse and mirror parts see only the background, so the sum is exact.
        for m in ["diffuse = [1, 1, 1]", "k_reflected = 1", "diffuse = [0.5, 0.5, 0.5]\nk_reflected = 0.5"] {
            let (lo, hi, _) = furnace(m, integrator);
            assert!(lo > 0.995 && hi < 1.005, "{integrator} `{m}`: pixels in [{lo}, {hi}], expected 1");
        }
        for m in [
            "k_reflected = 1\ngloss_n = 3",
            "k_reflected = 1\ngloss_n = 0",
            "diffuse = [0.4, 0.4, 0.4]\nk_reflected = 0.3\nk_transmitted = 0.3\nior = 1.5",
            "k_reflected = 1\nk_transmitted = 1\nior = 1.5\nfresnel = true",
            "k_transmitted = 1\nior = 1.33\ntranslucency_n = 2",
        ] {
            let (_, hi, mean) = furnace(m, integrator);
            // The path tracer's Russian roulette (survivors weighted by 1/0.95 per step) lets
            // single pixels of long glass paths exceed 1 by noise; the image mean may not.
            let bound = if integrator == "path" { 1.06 } else { 1.02 };
            assert!(hi < bound, "{integrator} `{m}`: a pixel reached {hi} > 1");
            assert!(mean < 1.005, "{integrator} `{m}`: image mean {mean} > 1");
        }
    }
}

#[test]
fn glossy_reflection_of_a_sphere_light_matches_quadrature() {
    // A gloss plane (k_r = 1) reflecting a sphere light: L_o = L·∫_cone p_g(ω) dω. The
    // integral is computed here by a 400x400 midpoint rule over the cone; the renderer combines
    // lobe sampling and light sampling (MIS), and must agree within 1% for both integrators.
    use glam::{Vec2, Vec3A};
    use penumbra_core::light::SphereLight;
    use penumbra_core::math::{Frame, reflect};
    use penumbra_core::sampling::warp::{Cone, gloss_lobe_pdf};
    for n in [2.0f32, 20.0, 200.0] {
        for integrator in ["distributed", "path"] {
            let sc = scene(&format!(
                r#"
                [render]
                width = 4
                height = 4
                integrator = "{integrator}"
                [camera]
                position = [0, 1, 1]
                look_at = [0, 0, 0]
                vfov_deg = 0.5
                [materials.gloss]
                k_reflected = 1
                gloss_n = {n}
                [[objects]]
                type = "plane"
                point = [0, 0, 0]
                normal = [0, 1, 0]
                material = "gloss"
                [[lights]]
                type = "sphere"
                center = [0.3, 1.6, -1.8]
                radius = 0.4
                radiance = [5, 5, 5]
                "#
            ));
            let (film, stats) = render(&sc, 1024, SamplerKind::Sobol, 2);
            assert!(stats.cone_samples > 0, "light sampling at gloss hits");
            let got: f64 = (0..16).map(|i| f64::from(film.mean(i).x)).sum::<f64>() / 16.0;
            // Quadrature at the image centre.
            let p = Vec3A::ZERO;
            let r = reflect(Vec3A::new(0.0, -1.0, -1.0).normalize(), Vec3A::Y);
            let light = SphereLight { center: Vec3A::new(0.3, 1.6, -1.8), radius: 0.4, radiance: Vec3A::splat(5.0) };
            let cone = Cone::subtended_by_sphere(light.radius, (light.center - p).length());
            let axis = Frame::from_z((light.center - p).normalize());
            let lobe = Frame::from_z(r);
            let k = 400;
            let mut sum = 0.0f64;
            for i in 0..k {
                for j in 0..k {
                    let u = Vec2::new((i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32);
                    let w = axis.to_world(cone.sample(u));
                    if w.y > 0.0 {
                        sum += f64::from(gloss_lobe_pdf(n, lobe.to_local(w)));
                    }
                }
            }
            let expected = 5.0 * sum / (k * k) as f64 * f64::from(cone.solid_angle());
            assert!((got - expected).abs() / expected < 0.01, "{integrator} N={n}: {got} vs quadrature {expected}");
        }
    }
}

#[test]
fn inside_a_closed_sphere_only_lights_within_it_count_and_no_shadow_ray_leaves_it() {
    // The camera sits at the centre of a diffuse sphere of radius 10 and looks at its far wall
    // (0, 0, -10), whose inward normal is +z. A sphere light inside lights it like a light
    // over a plane: a·L·(r/d)²·cos θ. The same light outside the sphere cannot reach the
    // inside: the image is black, and no shadow ray is traced (the sphere separates the
    // wall from the light), for the diffuse wall and for a glossy one (light sampling
    // through the lobe).
    let (a, l, r) = (0.8f64, 10.0f64, 0.5f64);
    let make = |light_y: f32, gloss: &str| {
        scene(&format!(
            r#"
            [render]
            width = 8
            height = 8
            [camera]
            position = [0, 0, 0]
            look_at = [0, 0, -1]
            vfov_deg = 1
            [materials.wall]
            diffuse = [{a}, {a}, {a}]
            {gloss}
            [[objects]]
            type = "sphere"
            center = [0, 0, 0]
            radius = 10
            material = "wall"
            [[lights]]
            type = "sphere"
            center = [0, {light_y}, 0]
            radius = {r}
            radiance = [{l}, {l}, {l}]
            "#
        ))
    };
    let (film, _) = render(&make(3.0, ""), 256, SamplerKind::Sobol, 2);
    let (d2, cos) = (109.0f64, 10.0 / 109.0f64.sqrt());
    let expect = a * l * r * r / d2 * cos;
    let mean = (0..64).map(|i| f64::from(film.mean(i).x)).sum::<f64>() / 64.0;
    assert!((mean / expect - 1.0).abs() < 0.01, "inside: {mean} vs {expect}");
    for gloss in ["", "k_reflected = 0.5\n            gloss_n = 3"] {
        let (film, stats) = render(&make(30.0, gloss), 16, SamplerKind::Sobol, 2);
        assert!((0..64).all(|i| film.mean(i) == glam::Vec3A::ZERO), "outside, {gloss:?}: light leaked in");
        assert_eq!(stats.shadow_rays, 0, "outside, {gloss:?}: shadow rays traced");
        assert!(stats.cone_samples > 0);
    }
}

#[test]
fn a_light_of_zero_radiance_is_a_black_sphere_that_takes_no_shadow_rays() {
    // A black sphere between a lit floor and the camera, given once as a light of radiance 0
    // and once as an object of a black material: the same image, sample for sample, and no
    // shadow ray aimed at the black one (it would be a ray per diffuse hit spent on nothing).
    let make = |black: &str| {
        scene(&format!(
            r#"
            [render]
            width = 12
            height = 8
            [camera]
            position = [0, 2, 6]
            look_at = [0, 0, 0]
            [materials.floor]
            diffuse = [0.7, 0.7, 0.7]
            [materials.black]
            [[objects]]
            type = "plane"
            point = [0, 0, 0]
            normal = [0, 1, 0]
            material = "floor"
            {black}
            [[lights]]
            type = "sphere"
            center = [1, 4, 1]
            radius = 0.5
            radiance = [20, 20, 20]
            "#
        ))
    };
    let as_light = make(
        "[[lights]]\n            type = \"sphere\"\n            center = [0, 1, 0]\n            radius = 0.6\n            radiance = [0, 0, 0]",
    );
    let as_object = make(
        "[[objects]]\n            type = \"sphere\"\n            center = [0, 1, 0]\n            radius = 0.6\n            material = \"black\"",
    );
    assert_eq!(as_light.lights.len(), 1, "the black light is not a light");
    assert!(as_light.notes.iter().any(|n| n.contains("lights[0] emits nothing")), "{:?}", as_light.notes);
    let (a, sa) = render(&as_light, 16, SamplerKind::Sobol, 2);
    let (b, sb) = render(&as_object, 16, SamplerKind::Sobol, 2);
    assert!((0..96).all(|i| a.mean(i) == b.mean(i)), "the images differ");
    assert_eq!(sa.shadow_rays, sb.shadow_rays);
    // It is there: some pixel sees it (black) where the floor behind it is lit.
    assert!((0..96).any(|i| a.mean(i) == glam::Vec3A::ZERO));
}
