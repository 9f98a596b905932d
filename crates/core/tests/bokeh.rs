//! Polygonal apertures: the polygon sampler against the exact area of each cell it covers
//! (chi-square), and the bokeh of a small light far out of focus having the aperture's corners.

use crate::common;

use common::{ALPHA, chi2_p_value, scene, uniforms};
use glam::Vec2;
use penumbra_core::sampling::warp::regular_polygon;
use std::f64::consts::TAU;

fn polygon(blades: u32, rotation: f64) -> Vec<(f64, f64)> {
    (0..blades)
        .map(|k| {
            let a = rotation + TAU * f64::from(k) / f64::from(blades);
            (a.cos(), a.sin())
        })
        .collect()
}

/// Area of a polygon (shoelace formula).
fn area(p: &[(f64, f64)]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].0 * p[(i + 1) % n].1 - p[(i + 1) % n].0 * p[i].1).sum::<f64>().abs() / 2.0
}

/// Sutherland-Hodgman clip of a convex polygon to the half plane `keep(p) >= 0` (linear).
fn clip(p: &[(f64, f64)], keep: impl Fn((f64, f64)) -> f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for i in 0..p.len() {
        let (a, b) = (p[i], p[(i + 1) % p.len()]);
        let (ka, kb) = (keep(a), keep(b));
        if ka >= 0.0 {
            out.push(a);
        }
        if (ka >= 0.0) != (kb >= 0.0) {
            let t = ka / (ka - kb);
            out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
        }
    }
    out
}

/// Probability of each cell of a `cells × cells` grid on [-1, 1]² under the uniform density on
/// the polygon: the area of their intersection over the polygon's.
fn cell_probabilities(poly: &[(f64, f64)], cells: usize) -> Vec<f64> {
    let total = area(poly);
    let w = 2.0 / cells as f64;
    let mut out = Vec::with_capacity(cells * cells);
    for j in 0..cells {
        for i in 0..cells {
            let (x0, y0) = (-1.0 + i as f64 * w, -1.0 + j as f64 * w);
            let mut c = clip(poly, |p| p.0 - x0);
            c = clip(&c, |p| x0 + w - p.0);
            c = clip(&c, |p| p.1 - y0);
            c = clip(&c, |p| y0 + w - p.1);
            out.push(if c.len() >= 3 { area(&c) / total } else { 0.0 });
        }
    }
    out
}

/// Chi-square p-value of `blades`-gon samples at `rotation` against the polygon `claimed`.
fn p_value(blades: u32, rotation: f32, claimed: &[(f64, f64)]) -> f64 {
    let (cells, n) = (24usize, 300_000usize);
    let mut counts = vec![0u64; cells * cells];
    for u in uniforms(7 + u64::from(blades), n) {
        let p = regular_polygon(blades, rotation, u);
        assert!(p.length() <= 1.0 + 1e-5, "{blades} blades: {p} outside the lens circle");
        let i = (((f64::from(p.x) + 1.0) / 2.0 * cells as f64) as usize).min(cells - 1);
        let j = (((f64::from(p.y) + 1.0) / 2.0 * cells as f64) as usize).min(cells - 1);
        counts[j * cells + i] += 1;
    }
    chi2_p_value(&counts, &cell_probabilities(claimed, cells), n as u64).0
}

/// Tests of this file, for the Bonferroni-corrected significance.
const TESTS: f64 = 6.0;

#[test]
fn polygon_sampler_is_uniform_on_the_polygon() {
    for (blades, rotation) in [(3u32, 0.0f32), (5, 0.3), (6, 1.0), (9, -0.2), (32, 0.1)] {
        let p = p_value(blades, rotation, &polygon(blades, f64::from(rotation)));
        assert!(p > ALPHA / TESTS, "{blades} blades, rotation {rotation}: p = {p:.2e}");
    }
}

#[test]
fn the_polygon_test_rejects_a_wrong_rotation() {
    // Hexagon samples against the hexagon turned by 15°: the test can fail.
    let p = p_value(6, 0.0, &polygon(6, 15f64.to_radians()));
    assert!(p < 1e-6, "a wrong polygon passed: p = {p:.2e}");
}

#[test]
fn polygon_ends_are_corners_and_the_centre() {
    let v = regular_polygon(5, 0.0, Vec2::new(0.999_999, 0.0));
    assert!((v.length() - 1.0).abs() < 1e-3, "{v}");
    assert_eq!(regular_polygon(5, 0.0, Vec2::new(0.0, 0.5)), Vec2::ZERO);
}

/// Renders a small emitter (9 pixels in radius through a pinhole) far behind the focal plane through a `blades`-bladed lens; returns
/// the number of corners of its bokeh, from the blob's radius against the angle about its
/// centroid, and how many times the power of that symmetry exceeds the next one's.
fn bokeh_corners(blades: u32) -> (usize, f64) {
    let s = scene(&format!(
        r#"
[render]
width = 128
height = 128
[camera]
position = [0, 0, 0]
look_at = [0, 0, -1]
vfov_deg = 40
aperture_radius = 0.12
aperture_blades = {blades}
aperture_rotation_deg = 10
focus_distance = 0.5
[materials.light]
emission = [10, 10, 10]
[[objects]]
type = "sphere"
center = [0, 0, -10]
radius = 0.6
material = "light"
"#
    ));
    let (film, _) = common::render(&s, 256, penumbra_core::SamplerKind::Sobol, 2);
    let rgb = film.to_rgb();
    let raw: Vec<f32> = rgb.chunks(3).map(|p| p[0]).collect();
    // About 6 % of a blob pixel's lens samples reach the emitter: the 3x3 mean of each pixel,
    // thresholded at half the mean of the lit pixels, separates the blob from the black
    // background despite that noise.
    let lum: Vec<f32> = (0..128 * 128)
        .map(|i| {
            let (x, y) = ((i % 128) as i32, (i / 128) as i32);
            let mut sum = 0.0;
            for (dx, dy) in (-1..=1).flat_map(|dx| (-1..=1).map(move |dy| (dx, dy))) {
                let (u, v) = ((x + dx).clamp(0, 127), (y + dy).clamp(0, 127));
                sum += raw[(v * 128 + u) as usize];
            }
            sum / 9.0
        })
        .collect();
    let lit: Vec<f32> = lum.iter().copied().filter(|&l| l > 0.0).collect();
    let level = lit.iter().sum::<f32>() / lit.len().max(1) as f32;
    let inside: Vec<(f64, f64)> = (0..128 * 128)
        .filter(|&i| lum[i] > 0.5 * level)
        .map(|i| ((i % 128) as f64 + 0.5, (i / 128) as f64 + 0.5))
        .collect();
    assert!(inside.len() > 1000, "the bokeh is too small to measure: {} pixels", inside.len());
    let n = inside.len() as f64;
    let c = (inside.iter().map(|p| p.0).sum::<f64>() / n, inside.iter().map(|p| p.1).sum::<f64>() / n);
    // The blob's radius at each angle about its centroid: where the bilinearly interpolated
    // image first falls below the threshold, marching out in tenths of a pixel.
    let at = |x: f64, y: f64| -> f64 {
        let (x, y) = ((x - 0.5).clamp(0.0, 126.999), (y - 0.5).clamp(0.0, 126.999));
        let (i, j) = (x as usize, y as usize);
        let (fx, fy) = (x - i as f64, y - j as f64);
        let v = |u: usize, w: usize| f64::from(lum[w * 128 + u]);
        (v(i, j) * (1.0 - fx) + v(i + 1, j) * fx) * (1.0 - fy) + (v(i, j + 1) * (1.0 - fx) + v(i + 1, j + 1) * fx) * fy
    };
    let bins = 180;
    let r: Vec<f64> = (0..bins)
        .map(|k| {
            let (sin, cos) = ((k as f64 + 0.5) / bins as f64 * TAU).sin_cos();
            (1..640)
                .map(|s| s as f64 * 0.1)
                .find(|&d| at(c.0 + d * cos, c.1 + d * sin) < 0.5 * f64::from(level))
                .unwrap_or(64.0)
        })
        .collect();
    // A regular n-gon's radius about its centre repeats n times a turn: the angular frequency
    // with the most power (2-12; 1 would be an off-centre circle) counts the corners, and how
    // far it stands above the next says whether the blob has corners at all.
    let mean = r.iter().sum::<f64>() / bins as f64;
    let power: Vec<(usize, f64)> = (2..=12)
        .map(|m| {
            let (mut re, mut im) = (0.0, 0.0);
            for (k, rk) in r.iter().enumerate() {
                let (sin, cos) = ((m * k) as f64 / bins as f64 * TAU).sin_cos();
                (re, im) = (re + (rk - mean) * cos, im + (rk - mean) * sin);
            }
            (m, re * re + im * im)
        })
        .collect();
    let (corners, top) = power.iter().copied().fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let next = power.iter().filter(|p| p.0 != corners).map(|p| p.1).fold(0.0, f64::max);
    (corners, top / next)
}

#[test]
fn bokeh_of_a_point_light_has_the_apertures_corners() {
    for blades in [3u32, 5, 6, 7] {
        let (corners, dominance) = bokeh_corners(blades);
        assert_eq!(corners, blades as usize, "{blades} blades");
        assert!(dominance > 4.0, "{blades} blades: the {corners}-fold symmetry only {dominance:.1}x the next");
    }
}

#[test]
fn blades_are_checked_by_name() {
    for (v, msg) in [("2", "aperture_blades"), ("33", "aperture_blades"), ("nan", "aperture_rotation_deg")] {
        let key = if msg == "aperture_blades" { "aperture_blades" } else { "aperture_rotation_deg" };
        let text =
            format!("[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, -1]\naperture_radius = 0.1\n{key} = {v}\n");
        let e = penumbra_core::Scene::from_toml(
            &text,
            std::path::Path::new("t.toml"),
            &penumbra_core::MeshCache::default(),
        )
        .err()
        .unwrap_or_else(|| panic!("{key} = {v} was accepted"));
        assert!(e.to_string().contains(&format!("camera.{msg}")), "{e}");
    }
    let text = "[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, -1]\n[[bookmarks]]\nname = \"\"\n[bookmarks.camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, 0]\n";
    let e = penumbra_core::Scene::from_toml(text, std::path::Path::new("t.toml"), &penumbra_core::MeshCache::default())
        .err()
        .expect("an empty bookmark name was accepted");
    assert!(e.to_string().contains("bookmarks[0].name"), "{e}");
    let e = penumbra_core::Scene::from_toml(
        &text.replace("\"\"", "\"x\""),
        std::path::Path::new("t.toml"),
        &penumbra_core::MeshCache::default(),
    )
    .err()
    .expect("a degenerate bookmark camera was accepted");
    assert!(e.to_string().contains("bookmarks[0].camera.look_at"), "{e}");
}
