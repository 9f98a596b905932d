//! Per-pixel adaptive sampling: the image is exactly the render of each pixel's indices
//! [0, n_p) on any thread count, the half-buffer estimate tracks the true error, and at equal
//! samples it beats uniform sampling where the error sits in a few pixels (a light in frame).

mod common;

use penumbra_core::adaptive::{AdaptiveTarget, Stop, render_adaptive};
use penumbra_core::render::render_sample;
use penumbra_core::sampling::{PixelSampler, SamplerKind};
use penumbra_core::{Film, RenderSettings, Scene, Stats, render_range};
use std::time::Instant;

/// A diffuse room corner with a sphere light in the frame: its silhouette carries most of the
/// error of a uniform render.
fn light_in_frame() -> Scene {
    common::scene(
        r#"
        [render]
        width = 48
        height = 32
        [camera]
        position = [0, 1, 4]
        look_at = [0, 0.8, 0]
        vfov_deg = 50
        [materials.white]
        diffuse = [0.7, 0.7, 0.7]
        [materials.red]
        diffuse = [0.7, 0.2, 0.1]
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "white"
        [[objects]]
        type = "quad"
        corner = [-3, 0, -1.5]
        edge_u = [6, 0, 0]
        edge_v = [0, 4, 0]
        material = "white"
        [[objects]]
        type = "sphere"
        center = [-0.6, 0.5, 0]
        radius = 0.5
        material = "red"
        [[lights]]
        type = "sphere"
        center = [0.9, 1.6, 0.2]
        radius = 0.25
        radiance = [40, 40, 40]
        "#,
    )
}

fn target(rel_error: f64, max_spp: u32) -> AdaptiveTarget {
    AdaptiveTarget { rel_error, min_spp: 8, max_spp, deadline: None }
}

/// Relative RMSE of `film` against `reference` (RMSE over pixels and channels / mean), with
/// the reference's own noise taken out (its variance of the mean is unbiased: independent
/// samples), as the peers kit's `rel_rmse_c`.
fn rel_rmse(film: &Film, reference: &Film) -> f64 {
    let (mut se, mut var, mut mean) = (0f64, 0f64, 0f64);
    for i in 0..film.len() {
        let (a, b) = (film.mean(i), reference.mean(i));
        se += f64::from((a - b).length_squared());
        var += f64::from(reference.variance_of_mean(i).element_sum());
        mean += f64::from(b.element_sum());
    }
    ((se - var).max(0.0) / (3 * film.len()) as f64).sqrt() / (mean / (3 * film.len()) as f64)
}

fn reference(scene: &Scene, s: &RenderSettings) -> Film {
    let rs = RenderSettings { sampler: SamplerKind::Independent, seed: 99, ..*s };
    render_range(scene, &rs, 0..4096, 2, None).0
}

#[test]
fn adaptive_images_are_the_render_of_each_pixels_own_indices_on_any_thread_count() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let one = render_adaptive(&sc, &s, &target(0.02, 256), 1);
    let three = render_adaptive(&sc, &s, &target(0.02, 256), 3);
    assert!(one.film == three.film, "the thread count changed the image");
    assert_eq!(one.rounds, three.rounds);
    let counts = &one.film.count;
    assert!(counts.iter().min() < counts.iter().max(), "some pixels must get more samples: {counts:?}");
    let mut direct = Film::new(s.width, s.height);
    let mut sampler = PixelSampler::new(s.sampler, s.seed);
    let mut stats = Stats::default();
    for y in 0..s.height {
        for x in 0..s.width {
            let p = y * s.width + x;
            for index in 0..counts[p as usize] {
                sampler.start(p, index);
                direct.add(p as usize, render_sample(&sc, &s, &mut sampler, x, y, &mut stats));
            }
        }
    }
    assert!(one.film == direct, "adaptive film differs from a direct render of indices [0, n_p)");
}

#[test]
fn the_estimate_tracks_the_true_error() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let reference = reference(&sc, &s);
    for goal in [0.05, 0.02] {
        let r = render_adaptive(&sc, &s, &target(goal, 4096), 2);
        assert_eq!(r.stop, Stop::Target, "goal {goal}");
        let truth = rel_rmse(&r.film, &reference);
        let ratio = r.rel_error / truth;
        assert!((0.5..=3.0).contains(&ratio), "goal {goal}: estimate {} vs true {truth}", r.rel_error);
        assert!(truth <= goal * 1.5, "goal {goal}: true error {truth}");
    }
}

#[test]
fn at_equal_samples_adaptive_beats_uniform_with_a_light_in_frame() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let reference = reference(&sc, &s);
    let r = render_adaptive(&sc, &s, &target(0.01, 4096), 2);
    let total: u64 = r.film.count.iter().map(|&c| u64::from(c)).sum();
    let spp = u32::try_from(total.div_ceil(r.film.len() as u64)).unwrap();
    let (uniform, _) = render_range(&sc, &s, 0..spp, 2, None);
    let (a, u) = (rel_rmse(&r.film, &reference), rel_rmse(&uniform, &reference));
    assert!(a < 0.8 * u, "adaptive {a} vs uniform {u} at {spp} spp on average");
}

#[test]
fn a_spent_time_budget_stops_after_whole_rounds() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let goal = AdaptiveTarget { deadline: Some(Instant::now()), ..target(1e-9, 4096) };
    let r = render_adaptive(&sc, &s, &goal, 2);
    assert_eq!((r.stop, r.rounds), (Stop::Time, 2), "the first two rounds (both halves of min_spp) always run");
    assert!(r.film.count.iter().all(|&c| c == 8));
    let capped = render_adaptive(&sc, &s, &target(1e-9, 32), 2);
    assert_eq!(capped.stop, Stop::MaxSpp);
    assert!(capped.film.count.iter().all(|&c| c <= 32));
}
