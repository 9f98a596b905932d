//! Sphere lights seen through a thin lens near focus, their outlines per lens point subtracted
//! as a control variate (`lens_outline`): the image is the one without the variate (chi-square
//! over tiles) and the outline's noise falls by far more than ten times; pixels whose rays may
//! meet a shape before the light take no part, nor do lights behind a plane or many shapes, a
//! light blurred into a bokeh disc, a pinhole and a light reaching behind the lens.

use crate::common;

use common::{render, scene, tile_chi_square};
use penumbra_core::SamplerKind;
use penumbra_core::lens_outline;

/// A 48x36 image through a lens of radius `aperture` focused at `focus`, from the origin down
/// −z (vfov 30°), of a light of radius `r` and radiance 50 at `center` above a lit ground;
/// `extra` adds objects.
fn lens_scene(center: [f32; 3], r: f32, aperture: f32, focus: f32, extra: &str) -> penumbra_core::Scene {
    let [x, y, z] = center;
    scene(&format!(
        r#"
        [render]
        width = 48
        height = 36
        [camera]
        position = [0, 0, 0]
        look_at = [0, 0, -1]
        vfov_deg = 30
        aperture_radius = {aperture}
        focus_distance = {focus}
        [materials.grey]
        diffuse = [0.6, 0.6, 0.6]
        [[objects]]
        type = "plane"
        point = [0, -1.2, 0]
        normal = [0, 1, 0]
        material = "grey"
        [[objects]]
        type = "sphere"
        center = [-1.0, -0.8, -4.0]
        radius = 0.4
        material = "grey"
        {extra}
        [[lights]]
        type = "sphere"
        center = [{x}, {y}, {z}]
        radius = {r}
        radiance = [50, 50, 50]
        "#
    ))
}

/// Asserts that `with` (the variate) and `without` have the same expectation (chi-square over
/// tiles against 1024 independent samples of `without`) and that over `pixels` the variance of
/// 256-spp means falls by more than `gain` times with the variate.
fn unbiased_and_quieter(
    with: &penumbra_core::Scene,
    without: &penumbra_core::Scene,
    pixels: &[usize],
    gain: f64,
    what: &str,
) {
    let (fa, _) = render(with, 256, SamplerKind::Sobol, 2);
    let (fc, _) = render(without, 256, SamplerKind::Sobol, 2);
    let mut s = penumbra_core::RenderSettings::from_scene(without);
    (s.sampler, s.seed) = (SamplerKind::Independent, 7);
    let (fb, _) = penumbra_core::render_range(without, &s, 0..1024, 2, None);
    let (chi2, dof, p) = tile_chi_square(&fa, &fb, 48, 0);
    assert!(p > 1e-4, "{what}: tiles differ: chi2 {chi2} over {dof} tiles, p = {p}");
    let var = |f: &penumbra_core::Film| pixels.iter().map(|&i| f64::from(f.variance_of_mean(i).x)).sum::<f64>();
    let (va, vc) = (var(&fa), var(&fc));
    assert!(va * gain < vc, "{what}: variance {va} with the variate, {vc} without");
}

#[test]
fn a_light_near_focus_through_a_lens_is_unbiased_and_its_outline_loses_its_noise() {
    // In focus, and 1.5 nearer: the light's image then moves by up to a quarter of a pixel
    // between lens points, so the variate leaves more of the noise.
    for (focus, gain) in [(6.0, 20.0), (4.5, 4.0)] {
        let with = lens_scene([1.2, 0.5, -6.0], 0.6, 0.1, focus, "");
        assert_eq!(with.lens_outlines.len(), 1, "focus {focus}");
        assert!(with.lens_lights.is_empty(), "focus {focus}: the light is the variate's, not lens_light's");
        let mut without = lens_scene([1.2, 0.5, -6.0], 0.6, 0.1, focus, "");
        without.lens_outlines.clear();
        let raster = with.camera.raster(48, 36);
        let band: Vec<usize> = (0..36u32)
            .flat_map(|y| (0..48u32).map(move |x| (x, y)))
            .filter(|&(x, y)| lens_outline::pixel(&with, &raster, x, y).is_some())
            .map(|(x, y)| (y * 48 + x) as usize)
            .collect();
        assert!(band.len() > 20 && band.len() < 300, "focus {focus}: {} pixels in the band", band.len());
        unbiased_and_quieter(&with, &without, &band, gain, &format!("focus {focus}"));
    }
}

#[test]
fn pixels_whose_rays_may_meet_a_shape_before_the_light_take_no_part() {
    // A small sphere and a thin quad between the lens and the light, over its outline: the
    // light keeps the variate in the rest of its band; no pixel that takes it has a ray (over
    // a grid of pixel and lens points) that meets the light's sphere and first hits anything
    // else; the image is unbiased and the band's noise still falls.
    let extra = "[[objects]]\ntype = \"sphere\"\ncenter = [0.66, 0.55, -3.0]\nradius = 0.06\nmaterial = \"grey\"\n\
                 [[objects]]\ntype = \"quad\"\ncorner = [0.45, -0.2, -4.0]\nedge_u = [0, 0, -0.2]\nedge_v = [0.02, 0.5, 0]\nmaterial = \"grey\"";
    let light = [1.2f32, 0.5, -6.0];
    let with = lens_scene(light, 0.6, 0.1, 6.0, extra);
    assert_eq!(with.lens_outlines.len(), 1);
    let without = {
        let mut sc = lens_scene(light, 0.6, 0.1, 6.0, extra);
        sc.lens_outlines.clear();
        sc
    };
    let raster = with.camera.raster(48, 36);
    let cam = &with.camera;
    let mut stats = penumbra_core::Stats::default();
    let (c, r) = (glam::Vec3A::from(light), 0.6f32);
    let (mut taken, mut refused) = (Vec::new(), 0);
    for y in 0..36u32 {
        for x in 0..48u32 {
            let rim = lens_outline::pixel(&with, &raster, x, y);
            // Rays of this pixel that meet the light's sphere, and how many hit something else first.
            let (mut meet, mut hidden) = (0, 0);
            for k in 0..16 * 16 * 16 {
                let (i, j, l) = (k % 16, (k / 16) % 16, k / 256);
                let (px, py) = (x as f32 + (i as f32 + 0.5) / 16.0, y as f32 + (j as f32 + 0.5) / 16.0);
                let u = glam::Vec2::new(((l % 4) as f32 + 0.5) / 4.0, ((l / 4) as f32 + 0.5) / 4.0);
                let (o, d) = cam.ray_through(&raster, px, py, u);
                let oc = c - o;
                let b = oc.dot(d);
                if b <= 0.0 || oc.length_squared() - b * b > r * r {
                    continue;
                }
                meet += 1;
                let hit = with.accel.intersect(o, d, 0.0, f32::INFINITY, 0.0, &mut stats);
                hidden += u32::from(!hit.is_some_and(|h| matches!(h.owner, penumbra_core::accel::Owner::Light(0))));
            }
            if rim.is_some() {
                assert_eq!(
                    hidden, 0,
                    "pixel ({x}, {y}) takes the variate, yet {hidden} of its {meet} rays to the light are hidden"
                );
                taken.push((y * 48 + x) as usize);
            } else if hidden > 0 && meet > hidden {
                refused += 1;
            }
        }
    }
    assert!(
        taken.len() > 20 && refused > 3,
        "{} pixels take the variate, {refused} on the shapes' edges do not",
        taken.len()
    );
    unbiased_and_quieter(&with, &without, &taken, 20.0, "obstacles");
}

#[test]
fn what_stands_between_lens_and_light_or_blurs_it_into_a_disc_takes_no_part() {
    let light = [1.2f32, 0.5, -6.0];
    // Behind the light, beside the lens and the light, or below: no obstacle.
    let wall = "[[objects]]\ntype = \"quad\"\ncorner = [-5, -2, -9]\nedge_u = [10, 0, 0]\nedge_v = [0, 6, 0]\nmaterial = \"grey\"";
    assert_eq!(lens_scene(light, 0.6, 0.1, 6.0, wall).lens_outlines.len(), 1, "a wall behind the light");
    // A plane through the hull, or more than 16 shapes in it.
    let plane = "[[objects]]\ntype = \"plane\"\npoint = [0.3, 0, 0]\nnormal = [1, 0, 0.1]\nmaterial = \"grey\"";
    let many: String = (0..17)
        .map(|k| {
            // Along the line of sight to the light's centre.
            let t = 0.3 + 0.03 * f64::from(k);
            let (x, y, z) = (1.2 * t, 0.5 * t, -6.0 * t);
            format!("[[objects]]\ntype = \"sphere\"\ncenter = [{x}, {y}, {z}]\nradius = 0.02\nmaterial = \"grey\"\n")
        })
        .collect();
    for (what, extra) in [("a plane", plane), ("17 spheres", many.as_str())] {
        let sc = lens_scene(light, 0.6, 0.1, 6.0, extra);
        assert!(sc.lens_outlines.is_empty(), "{what} between the lens and the light");
        assert_eq!(sc.lens_lights, vec![0], "{what}: the light is sampled through the lens instead");
    }
    // A small light far behind the focal plane of a wide lens: a bokeh disc, lens_light's part.
    let bokeh = lens_scene([0.5, 0.2, -30.0], 0.1, 0.3, 3.0, "");
    assert!(bokeh.lens_outlines.is_empty());
    assert_eq!(bokeh.lens_lights, vec![0]);
    // A pinhole (light_silhouette's part) and a light reaching behind the lens plane.
    assert!(lens_scene(light, 0.6, 0.0, 6.0, "").lens_outlines.is_empty());
    assert!(lens_scene([1.2, 0.5, -0.3], 0.6, 0.1, 6.0, "").lens_outlines.is_empty());
}
