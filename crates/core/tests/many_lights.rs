//! Scenes of many lights choose a few per diffuse hit (`light::selection`): the image is the
//! one that samples every light (chi-square over tiles, distributed and path integrators), at a
//! fraction of the shadow rays.

use crate::common;

use common::{scene, tile_chi_square};
use penumbra_core::{RenderSettings, SamplerKind, render_range};

/// A floor and a sphere under 30 lights (sphere lights of several sizes and point lights).
fn many_lights(integrator: &str) -> penumbra_core::Scene {
    let mut text = format!(
        r#"
        [render]
        width = 32
        height = 24
        integrator = "{integrator}"
        max_depth = 3
        [camera]
        position = [0, 2.5, 6]
        look_at = [0, 0.5, 0]
        vfov_deg = 45
        [materials.white]
        diffuse = [0.7, 0.7, 0.7]
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "white"
        [[objects]]
        type = "sphere"
        center = [0, 0.6, 0]
        radius = 0.6
        material = "white"
        "#
    );
    for i in 0..30 {
        let f = i as f32;
        let (x, y, z) = ((f * 1.7).sin() * 3.0, 1.5 + (f * 0.9).cos().abs() * 2.0, (f * 2.3).cos() * 3.0 - 1.0);
        let r = if i % 4 == 0 { 0.0 } else { 0.05 + 0.01 * f };
        text += &format!(
            "[[lights]]\ntype = \"sphere\"\ncenter = [{x}, {y}, {z}]\nradius = {r}\npower = {}\n",
            20.0 + 5.0 * f
        );
    }
    scene(&text)
}

#[test]
fn choosing_among_many_lights_keeps_the_image_of_sampling_them_all() {
    for integrator in ["distributed", "path"] {
        let chosen = many_lights(integrator);
        assert!(chosen.light_selection.is_some());
        let mut all = many_lights(integrator);
        all.light_selection = None;
        let s = RenderSettings { sampler: SamplerKind::Independent, ..RenderSettings::from_scene(&chosen) };
        let (fa, sa) = render_range(&chosen, &RenderSettings { seed: 1, ..s }, 0..512, 2, None);
        let (fb, sb) = render_range(&all, &RenderSettings { seed: 2, ..s }, 0..128, 2, None);
        let (chi2, dof, p) = tile_chi_square(&fa, &fb, 32, 1);
        assert!(p > 1e-4 && dof > 40, "{integrator}: chi2 {chi2} over {dof} tiles, p = {p}");
        // Per sample, a few shadow rays instead of one per light.
        let per = |st: &penumbra_core::Stats| st.shadow_rays as f64 / st.samples as f64;
        assert!(per(&sa) * 4.0 < per(&sb), "{integrator}: {} vs {} shadow rays a sample", per(&sa), per(&sb));
    }
}
