//! Stability at the extremes of every parameter, and "model only what the scene requires".

use crate::common;

use common::scene;
use penumbra_core::{IntegratorKind, RenderSettings, SamplerKind, Scene, Stats, render_range};

/// A scene exercising every effect, with parameters substituted in.
fn template(aperture: &str, focus: &str, gloss: &str, transl: &str, ior: &str, offset: f32, radius: &str) -> String {
    let o = |v: f32| v + offset;
    format!(
        r#"
        background = [0.1, 0.1, 0.12]
        [render]
        width = 24
        height = 16
        [camera]
        position = [{}, 1.5, {}]
        look_at = [{}, 0.5, {}]
        vfov_deg = 40
        aperture_radius = {aperture}
        focus_distance = {focus}
        shutter_close = 1
        [materials.floor]
        diffuse = [0.7, 0.7, 0.7]
        [materials.gloss]
        k_reflected = 0.8
        gloss_n = {gloss}
        [materials.transl]
        k_reflected = 0.1
        k_transmitted = 0.8
        ior = {ior}
        translucency_n = {transl}
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "floor"
        [[objects]]
        type = "sphere"
        center = [{}, 0.5, {}]
        radius = 0.5
        material = "gloss"
        velocity = [0.3, 0, 0]
        [[objects]]
        type = "sphere"
        center = [{}, 0.5, {}]
        radius = 0.5
        material = "transl"
        [[lights]]
        type = "sphere"
        center = [{}, 3, {}]
        radius = {radius}
        power = 500
        "#,
        o(0.0),
        o(5.0),
        o(0.0),
        o(0.0),
        o(-0.6),
        o(0.0),
        o(0.6),
        o(0.3),
        o(1.0),
        o(2.0)
    )
}

fn assert_finite(sc: &Scene, label: &str) -> Stats {
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        let mut s = RenderSettings::from_scene(sc);
        s.sampler = sampler;
        let (film, stats) = render_range(sc, &s, 0..4, 2, None);
        let rgb = film.to_rgb();
        assert!(rgb.iter().all(|v| v.is_finite() && *v >= 0.0), "{label}: non-finite or negative pixel");
        assert_eq!(stats.nonfinite_samples, 0, "{label}: {} non-finite samples", stats.nonfinite_samples);
        assert!(rgb.iter().any(|v| *v > 0.0), "{label}: black image");
    }
    let s = RenderSettings::from_scene(sc);
    render_range(sc, &s, 0..4, 2, None).1
}

#[test]
fn every_parameter_at_its_extremes_renders_finite_pixels() {
    let base = ("0.05", "5", "100", "50", "1.5", 0.0f32, "0.3");
    let variants: Vec<(&str, (&str, &str, &str, &str, &str, f32, &str))> = vec![
        ("aperture 0", ("0", base.1, base.2, base.3, base.4, base.5, base.6)),
        ("aperture huge", ("1e3", base.1, base.2, base.3, base.4, base.5, base.6)),
        ("focus tiny", (base.0, "1e-6", base.2, base.3, base.4, base.5, base.6)),
        ("focus huge", (base.0, "1e9", base.2, base.3, base.4, base.5, base.6)),
        ("focus at its limit", (base.0, "1e12", base.2, base.3, base.4, base.5, base.6)),
        ("N = 0", (base.0, base.1, "0", "0", base.4, base.5, base.6)),
        ("N = 1e9", (base.0, base.1, "1e9", "1e9", base.4, base.5, base.6)),
        ("N = 3e38", (base.0, base.1, "3e38", "3e38", base.4, base.5, base.6)),
        ("ior = 1", (base.0, base.1, base.2, base.3, "1", base.5, base.6)),
        ("ior tiny", (base.0, base.1, base.2, base.3, "1e-6", base.5, base.6)),
        ("ior huge", (base.0, base.1, base.2, base.3, "1e6", base.5, base.6)),
        ("point light", (base.0, base.1, base.2, base.3, base.4, base.5, "0")),
        ("tiny light", (base.0, base.1, base.2, base.3, base.4, base.5, "1e-7")),
        ("light at its smallest radius", (base.0, base.1, base.2, base.3, base.4, base.5, "1e-9")),
        ("large coordinates", (base.0, base.1, base.2, base.3, base.4, 1e5, base.6)),
    ];
    for (label, v) in variants {
        let sc = scene(&template(v.0, v.1, v.2, v.3, v.4, v.5, v.6));
        assert_finite(&sc, label);
    }
}

#[test]
fn grazing_and_distant_lights_stay_finite() {
    // A camera skimming the floor and a light far away.
    let sc = scene(
        r#"
        [render]
        width = 32
        height = 8
        [camera]
        position = [0, 1e-4, 10]
        look_at = [0, 0, 0]
        vfov_deg = 1
        [materials.floor]
        diffuse = [0.7, 0.7, 0.7]
        k_reflected = 0.2
        gloss_n = 10
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "floor"
        [[lights]]
        type = "sphere"
        center = [0, 1e6, 0]
        radius = 1
        power = 1e16
        "#,
    );
    assert_finite(&sc, "grazing");
}

#[test]
fn a_scene_pays_only_for_what_it_uses() {
    // Pinhole, static, point light, mirror without N, no mesh: none of the extra samples.
    let plain = scene(
        r#"
        [render]
        width = 16
        height = 16
        [camera]
        position = [0, 1, 5]
        look_at = [0, 0.5, 0]
        shutter_close = 1
        [materials.floor]
        diffuse = [0.7, 0.7, 0.7]
        [materials.mirror]
        k_reflected = 0.9
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "floor"
        [[objects]]
        type = "sphere"
        center = [0, 0.5, 0]
        radius = 0.5
        material = "mirror"
        [[lights]]
        type = "sphere"
        center = [1, 3, 1]
        radius = 0
        power = 100
        "#,
    );
    let f = plain.features;
    assert!(!f.thin_lens && !f.motion && !f.area_lights && !f.lobes_see_delta_lights && !f.triangles, "{f:?}");
    let st = assert_finite(&plain, "plain");
    assert_eq!(
        (st.lens_samples, st.time_samples, st.cone_samples, st.lobe_samples, st.triangle_tests),
        (0, 0, 0, 0, 0)
    );
    assert!(st.secondary_rays > 0 && st.shadow_rays > 0);

    // Each effect switched on costs its samples and no extra rays per sample for the lens/time.
    let fancy = scene(&template("0.05", "5", "100", "50", "1.5", 0.0, "0.3"));
    let st2 = assert_finite(&fancy, "fancy");
    assert_eq!(st2.lens_samples, st2.samples);
    assert_eq!(st2.time_samples, st2.samples);
    assert!(st2.cone_samples > 0 && st2.lobe_samples > 0);
    assert_eq!(st2.camera_rays, st2.samples, "one camera ray per sample whatever the effects");
}

#[test]
fn lengths_beyond_single_precision_are_refused_with_the_reason() {
    // Issue 15: each of these rendered black or lost its object silently.
    let cases = [
        ("1e-19 light", template("0.05", "5", "100", "50", "1.5", 0.0, "1e-19"), "lights[0].radius", "point light"),
        ("1e20 focus", template("0.05", "1e20", "100", "50", "1.5", 0.0, "0.3"), "camera.focus_distance", "at most"),
        (
            "1e20 sphere",
            template("0.05", "5", "100", "50", "1.5", 0.0, "0.3").replacen("radius = 0.5", "radius = 1e20", 1),
            "objects[1].radius",
            "at most",
        ),
    ];
    for (label, text, field, words) in cases {
        let e = match penumbra_core::Scene::from_toml(
            &text,
            std::path::Path::new("t.toml"),
            &penumbra_core::MeshCache::default(),
        ) {
            Ok(_) => panic!("{label}: accepted"),
            Err(e) => e,
        };
        assert_eq!(e.field.as_deref(), Some(field), "{label}: {e}");
        assert!(e.to_string().contains(words), "{label}: {e}");
    }
}

#[test]
fn a_ray_tree_of_materials_reflecting_and_transmitting_everything_stays_bounded() {
    // k_r = k_t = 1 inside a mirror sphere: every hit of every branch could split again,
    // 2^63 rays per sample at the deepest tree allowed. The tree splits at most 16 times per
    // sample, so a sample traces at most 17 chains of at most max_depth rays.
    let sc = scene(
        r#"
        [render]
        width = 4
        height = 4
        max_depth = 64
        [camera]
        position = [0, 0, 0.5]
        look_at = [0, 0, -1]
        [materials.both]
        k_reflected = 1
        k_transmitted = 1
        ior = 1.5
        [materials.mirror]
        k_reflected = 1
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 1
        material = "both"
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 3
        material = "mirror"
        [[lights]]
        type = "sphere"
        center = [0, 0.5, 0]
        radius = 0
        power = 10
        "#,
    );
    for integrator in [IntegratorKind::Distributed, IntegratorKind::Path] {
        let mut s = RenderSettings::from_scene(&sc);
        s.integrator = integrator;
        let (film, stats) = render_range(&sc, &s, 0..1, 1, None);
        assert!(film.to_rgb().iter().all(|v| v.is_finite()));
        let rays = stats.secondary_rays;
        assert!(rays > 16 * 64, "{integrator:?}: the tree did not branch: {rays}");
        assert!(rays <= 16 * 17 * 64, "{integrator:?}: {rays} secondary rays for 16 samples");
    }
}

#[test]
fn caustic_connections_in_a_hall_of_mirrors_stay_bounded() {
    // A diffuse ball beside a sphere reflecting and transmitting everything, inside a mirror
    // sphere, at the deepest paths allowed: each diffuse hit's connection may bounce between
    // them up to max_depth times, and every branch of the tree may make one.
    let sc = scene(
        r#"
        [render]
        width = 4
        height = 4
        max_depth = 64
        integrator = "path"
        [camera]
        position = [0, 0, 2.5]
        look_at = [0, 0, 0]
        [materials.both]
        k_reflected = 1
        k_transmitted = 1
        ior = 1.5
        [materials.mirror]
        k_reflected = 1
        [materials.white]
        diffuse = [1, 1, 1]
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 0.8
        material = "both"
        [[objects]]
        type = "sphere"
        center = [0, -1.6, 0]
        radius = 0.6
        material = "white"
        [[objects]]
        type = "sphere"
        center = [0, 0, 0]
        radius = 3
        material = "mirror"
        [[lights]]
        type = "sphere"
        center = [0, 1.6, 0]
        radius = 0.2
        power = 10
        "#,
    );
    assert_eq!(sc.caustic_targets.len(), 2, "the inner sphere and the mirror are delta specular");
    let s = RenderSettings::from_scene(&sc);
    let (film, on) = render_range(&sc, &s, 0..4, 1, None);
    let (_, off) = render_range(&sc, &RenderSettings { specular_sampling: false, ..s }, 0..4, 1, None);
    assert!(film.to_rgb().iter().all(|v| v.is_finite()));
    assert!(
        on.secondary_rays > off.secondary_rays,
        "no connection was made: {} vs {}",
        on.secondary_rays,
        off.secondary_rays
    );
    // 64 samples, at most 17 chains of 64 hits each, each hit with a connection of 64 rays.
    assert!(on.secondary_rays <= 64 * 17 * 64 * 65, "{} secondary rays for 64 samples", on.secondary_rays);
}
