//! The progressive renderer: epochs, restarts, whole-pass frames, targets.

use penumbra_core::render::Block;
use penumbra_core::{RenderSettings, Renderer, Scene, Target, render_range};
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

fn scene(name: &str) -> Arc<Scene> {
    Arc::new(Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(name)).unwrap())
}

fn small(sc: &Scene) -> RenderSettings {
    RenderSettings { width: 48, height: 27, ..RenderSettings::from_scene(sc) }
}

#[test]
fn progressive_film_equals_a_direct_render_of_the_same_samples() {
    let sc = scene("scene1.toml");
    let s = small(&sc);
    // The target is set before any worker starts, so no pass past it can be claimed.
    let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(11), rel_error: None }, false);
    let f = r.wait_for_spp(11, Duration::from_secs(60)).expect("renderer reached 11 spp");
    assert_eq!(f.spp, 11, "the target stops refinement exactly");
    assert!(!f.preview);
    let (epoch, spp, film) = r.film();
    assert_eq!((epoch, spp), (r.epoch(), 11));
    let (direct, _) = render_range(&sc, &s, 0..11, 1, None);
    assert!(film == direct, "progressive passes differ from a direct render of samples 0..11");
    assert_eq!(f.rgb, direct.to_rgb());
    // The frame at the target is published after the epoch is marked finished.
    assert!(r.finished());
    assert!(r.wait_idle(Duration::from_secs(60)));
    assert_eq!(r.current().unwrap().spp, 11, "nothing renders past the target");
}

#[test]
fn restart_bumps_the_epoch_and_never_shows_stale_frames() {
    let sc = scene("scene3.toml");
    let s = small(&sc);
    let r = Renderer::new(sc.clone(), s, 2);
    r.wait_for_spp(4, Duration::from_secs(60)).unwrap();
    let e0 = r.epoch();
    let moved = {
        let mut d = sc.desc.clone();
        let penumbra_core::scene::LightDesc::Sphere { center, .. } = &mut d.lights[0] else {
            panic!("scene3's light is a sphere")
        };
        center[1] = 2.0;
        Arc::new(sc.rebuild(d, &Default::default()).unwrap())
    };
    let e1 = r.restart(moved.clone(), s);
    assert_eq!(e1, e0 + 1);
    // Right after a restart, no frame of the old epoch is offered as current.
    assert!(r.current().is_none_or(|f| f.epoch == e1));
    // The first frame of the new epoch may be the coarse preview; whole passes follow.
    let mut saw_preview_or_full = false;
    for _ in 0..2000 {
        if let Some(f) = r.current() {
            assert_eq!(f.epoch, e1);
            assert_eq!(f.rgb.len(), (s.width * s.height * 3) as usize);
            saw_preview_or_full = true;
            if f.spp >= 2 {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(saw_preview_or_full);
    let f = r.wait_for_spp(2, Duration::from_secs(60)).unwrap();
    let (direct, _) = render_range(&moved, &s, 0..f.spp, 1, None);
    assert_eq!(f.rgb, direct.to_rgb(), "frame after restart holds whole passes of the new scene only");
}

#[test]
fn pause_stops_refinement_and_resume_continues() {
    let sc = scene("scene4.toml");
    // Started paused: no worker ever claims work, so nothing is published.
    let r = Renderer::start(sc.clone(), small(&sc), 2, Target::default(), true);
    assert!(r.wait_idle(Duration::from_secs(60)));
    std::thread::sleep(Duration::from_millis(50));
    assert!(r.current().is_none(), "a paused renderer rendered");
    r.set_paused(false);
    r.wait_for_spp(1, Duration::from_secs(60)).unwrap();
    r.set_paused(true);
    // Once the work claimed before the pause is done, the film stays as it is.
    assert!(r.wait_idle(Duration::from_secs(60)), "workers never went idle");
    let c = r.film().1;
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(c, r.film().1, "still refining while paused");
    r.set_paused(false);
    assert!(r.wait_for_spp(c + 1, Duration::from_secs(60)).is_some());
}

#[test]
fn noise_target_stops_refinement() {
    let sc = scene("scene3.toml");
    let r = Renderer::new(sc.clone(), small(&sc), 2);
    r.set_target(Target { spp: None, rel_error: Some(0.05) });
    for _ in 0..30_000 {
        if r.finished() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(r.finished(), "never reached 5% relative error");
    let f = r.current().unwrap();
    assert!(f.rel_error <= 0.05, "{}", f.rel_error);
}

#[test]
fn changing_the_target_mid_render_keeps_frames_a_prefix_of_samples() {
    let sc = scene("scene2.toml");
    let s = small(&sc);
    let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(5), rel_error: None }, false);
    let f = r.wait_for_spp(5, Duration::from_secs(60)).unwrap();
    assert_eq!(f.spp, 5, "the target stops refinement exactly");
    assert!(r.finished());
    // Lowering the target below what is accumulated finishes at once.
    r.set_target(Target { spp: Some(2), rel_error: None });
    assert!(r.finished());
    // Raising it continues from sample 5, with no gap in the sample indices.
    r.set_target(Target { spp: Some(13), rel_error: None });
    let f = r.wait_for_spp(13, Duration::from_secs(60)).unwrap();
    assert_eq!(f.spp, 13);
    let (direct, _) = render_range(&sc, &s, 0..13, 2, None);
    assert_eq!(f.rgb, direct.to_rgb());
}

#[test]
fn films_and_frames_taken_mid_pass_hold_whole_passes_only() {
    // Blocks go into the accumulation as they finish; a film or frame taken at any moment must
    // still be exactly samples [0, spp) (whenever the snapshots fall, which does not matter).
    let sc = scene("scene1.toml");
    let s = RenderSettings { width: 96, height: 54, ..RenderSettings::from_scene(&sc) };
    let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(40), rel_error: None }, false);
    let mut checked = 0;
    while !r.finished() && checked < 12 {
        let (epoch, spp, film) = r.film();
        assert_eq!(epoch, r.epoch());
        if spp > 0 {
            let (direct, _) = render_range(&sc, &s, 0..spp, 1, None);
            assert!(film == direct, "the film at {spp} spp differs from a render of samples 0..{spp}");
            checked += 1;
        }
        if let Some(f) = r.current().filter(|f| !f.preview) {
            let (direct, _) = render_range(&sc, &s, 0..f.spp, 1, None);
            assert_eq!(f.rgb, direct.to_rgb(), "the frame at {} spp is not samples 0..{}", f.spp, f.spp);
        }
    }
    let f = r.wait_for_spp(40, Duration::from_secs(120)).expect("renderer reached 40 spp");
    let (direct, _) = render_range(&sc, &s, 0..40, 1, None);
    assert_eq!(f.rgb, direct.to_rgb());
}

#[test]
fn a_region_refines_only_inside_and_clearing_it_resumes_the_whole_frame() {
    let sc = scene("scene1.toml");
    let s = small(&sc);
    let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(4), rel_error: None }, false);
    r.wait_for_spp(4, Duration::from_secs(60)).expect("4 spp");
    assert!(r.wait_idle(Duration::from_secs(60)));
    let (_, _, before) = r.film();
    let region = Block { x0: 9, y0: 5, w: 20, h: 11 };
    assert!(r.set_region(Some(region)));
    assert!(!r.set_region(Some(Block { x0: 48, y0: 0, w: 4, h: 4 })), "a region outside the image");
    assert_eq!(r.region(), Some(region));
    r.set_target(Target { spp: Some(13), rel_error: None });
    let f = r.wait_for_spp(13, Duration::from_secs(60)).expect("the region reached 13 spp");
    assert!(r.wait_idle(Duration::from_secs(60)));
    assert!(r.finished());
    let (_, spp, film) = r.film();
    assert_eq!((spp, f.count.len()), (13, 48 * 27));
    for y in 0..s.height {
        for x in 0..s.width {
            let i = (y * s.width + x) as usize;
            if region.contains(x, y) {
                assert_eq!(film.count[i], 13, "({x}, {y}) inside");
            } else {
                assert_eq!(
                    (film.sum[i], film.sum_sq[i], film.count[i]),
                    (before.sum[i], before.sum_sq[i], before.count[i]),
                    "({x}, {y}) outside changed"
                );
            }
        }
    }
    // Cleared: the rest catches up, and the image is exactly the one of samples 0..13.
    assert!(r.set_region(None));
    let t0 = std::time::Instant::now();
    while !r.current().is_some_and(|f| f.count.iter().all(|&n| n == 13)) {
        assert!(t0.elapsed() < Duration::from_secs(60), "the whole frame did not reach 13 spp");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(r.wait_idle(Duration::from_secs(60)));
    let (_, spp, film) = r.film();
    assert_eq!(spp, 13);
    let (direct, _) = render_range(&sc, &s, 0..13, 1, None);
    assert!(film == direct, "region passes and the catch-up differ from a direct render of 0..13");
    assert_eq!(r.current().unwrap().rgb, direct.to_rgb());
}

#[test]
fn a_noise_target_renders_the_adaptive_rounds_of_render_noise_exactly() {
    use penumbra_core::adaptive::{AdaptiveTarget, DEFAULT_MIN_SPP, Stop, render_adaptive};
    let sc = scene("scene1.toml");
    let s = small(&sc);
    let (goal, cap) = (0.05, 4096);
    let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(cap), rel_error: Some(goal) }, false);
    let t0 = std::time::Instant::now();
    while !r.finished() {
        assert!(t0.elapsed() < Duration::from_secs(120), "the noise target was not reached");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(r.wait_idle(Duration::from_secs(60)));
    let (_, spp, film) = r.film();
    let cli = render_adaptive(
        &sc,
        &s,
        &AdaptiveTarget { rel_error: goal, min_spp: DEFAULT_MIN_SPP, max_spp: cap, deadline: None },
        1,
    );
    assert!(film == cli.state.film, "the viewer's adaptive rounds differ from render --noise's");
    let (lo, hi) = (film.count.iter().min().copied().unwrap(), film.count.iter().max().copied().unwrap());
    assert!(hi > lo, "adaptive rounds gave every pixel the same count ({lo})");
    assert_eq!(spp, lo);
    let f = r.current().unwrap();
    assert_eq!((f.rel_error, f.count.clone()), (cli.rel_error, film.count.clone()));
    assert_eq!(cli.stop, Stop::Target);
    assert!(f.rel_error <= goal);
}

#[test]
fn the_noise_figure_is_within_a_factor_of_two_of_the_true_error() {
    // The frame's estimate (half-difference of power-of-two counts) against the error from a
    // reference of 64x the samples with another seed; the sample variance, which Sobol' means
    // beat, overstated this error about 3x.
    for name in ["scene1.toml", "scene2.toml"] {
        let sc = scene(name);
        let s = RenderSettings { width: 64, height: 36, ..RenderSettings::from_scene(&sc) };
        let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(40), rel_error: None }, false);
        let f = r.wait_for_spp(40, Duration::from_secs(120)).expect("renderer reached 40 spp");
        // Exactly the halves of the last power of two (32 = 16 + 16), scaled to 40 spp.
        let (half, _) = render_range(&sc, &s, 0..16, 1, None);
        let (whole, _) = render_range(&sc, &s, 0..32, 1, None);
        // (Summed block by block as blocks go into the accumulation: equal up to rounding.)
        let halves = whole.half_difference_error(&half) * (32.0f64 / 40.0).sqrt();
        assert!((f.rel_error / halves - 1.0).abs() < 1e-12, "{} vs {halves}", f.rel_error);
        let (reference, _) = render_range(&sc, &RenderSettings { seed: s.seed ^ 0x5eed, ..s }, 0..2560, 2, None);
        let reference = reference.to_rgb();
        let mse = f.rgb.iter().zip(&reference).map(|(a, b)| f64::from(a - b).powi(2)).sum::<f64>() / f.rgb.len() as f64;
        let mean = reference.iter().map(|&v| f64::from(v)).sum::<f64>() / reference.len() as f64;
        let truth = mse.sqrt() / mean;
        let ratio = truth / f.rel_error;
        assert!((0.5..=2.0).contains(&ratio), "{name}: estimate {} vs true {truth}", f.rel_error);
    }
}

/// The film of exactly pixel p's samples [0, counts[p]), rendered directly.
fn render_counts(sc: &Scene, s: &RenderSettings, counts: &[u32]) -> penumbra_core::Film {
    use penumbra_core::adaptive::{AdaptiveState, render_round, tile_count};
    use penumbra_core::partial::SampleSet;
    let all = SampleSet::from_range(0..tile_count(s.width, s.height));
    render_round(sc, s, &AdaptiveState::new(s.width, s.height), counts, &all, 1).0.film
}

fn wait_finished(r: &Renderer, what: &str) {
    let t0 = std::time::Instant::now();
    while !r.finished() {
        assert!(t0.elapsed() < Duration::from_secs(120), "{what}: the noise target was not reached");
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(r.wait_idle(Duration::from_secs(60)));
}

#[test]
fn a_region_with_a_noise_target_runs_rounds_inside_only_and_clearing_it_resumes_the_whole_frame() {
    let sc = scene("scene1.toml");
    let s = small(&sc);
    let region = Block { x0: 9, y0: 5, w: 20, h: 11 };
    let goal = 0.05;
    let run = |threads: usize| {
        // The region is set before any worker claims work: every round is the region's.
        let r = Renderer::start(sc.clone(), s, threads, Target { spp: Some(4096), rel_error: Some(goal) }, true);
        assert!(r.set_region(Some(region)));
        r.set_paused(false);
        wait_finished(&r, "region");
        let (_, spp, inside) = r.film();
        let f = r.current().unwrap();
        assert!(f.rel_error <= goal, "the region's estimate {} is above the target", f.rel_error);
        assert_eq!(spp, f.spp);
        let mut counts_inside = Vec::new();
        for y in 0..s.height {
            for x in 0..s.width {
                let i = (y * s.width + x) as usize;
                if region.contains(x, y) {
                    assert!(inside.count[i] >= 16, "({x}, {y}) inside has {} samples", inside.count[i]);
                    counts_inside.push(inside.count[i]);
                } else {
                    assert_eq!((inside.sum[i], inside.count[i]), ([0; 3], 0), "({x}, {y}) outside was rendered");
                }
            }
        }
        let (lo, hi) = (counts_inside.iter().min().unwrap(), counts_inside.iter().max().unwrap());
        assert!(hi > lo, "the region's rounds gave every pixel {lo} samples");
        assert!(inside == render_counts(&sc, &s, &inside.count), "the region's pixels are not their samples [0, n)");
        // Cleared: the rest of the image catches up (its two uniform rounds), then rounds go
        // on over the whole image until its estimate reaches the target.
        assert!(r.set_region(None));
        wait_finished(&r, "whole frame");
        let (_, _, whole) = r.film();
        let f = r.current().unwrap();
        assert!(f.rel_error <= goal, "the image's estimate {} is above the target", f.rel_error);
        assert!(whole.count.iter().all(|&n| n >= 16));
        for i in 0..whole.len() {
            assert!(whole.count[i] >= inside.count[i], "pixel {i} lost samples");
        }
        assert!(whole == render_counts(&sc, &s, &whole.count), "the image is not each pixel's samples [0, n)");
        (inside, whole)
    };
    let one = run(1);
    let two = run(2);
    assert!(one.0 == two.0 && one.1 == two.1, "the rounds depend on the thread count");
}

#[test]
fn the_per_pixel_error_map_is_on_the_safe_side_of_the_true_error() {
    // The frame's per-pixel variance (half-difference, 3×3-averaged) against each pixel's
    // squared error (over the same 3×3 neighbourhood) from a reference of 128x the samples with
    // another seed: over all pixels, and over groups of pixels ranked by estimate that each
    // hold a quarter of the estimated error (a map that puts the error in the wrong pixels
    // fails there). Measured: 0.6-0.75 over all pixels, 0.4-0.55 in the quarters that carry
    // the most (Sobol' halves are anticorrelated, so their difference is on the safe side), the
    // sample variance 0.47-0.52 over all pixels.
    for (name, spp) in [("scene1.toml", 32u32), ("scene1.toml", 40), ("scene2.toml", 32), ("scene2.toml", 40)] {
        let sc = scene(name);
        let s = RenderSettings { width: 64, height: 36, ..RenderSettings::from_scene(&sc) };
        let r = Renderer::start(sc.clone(), s, 2, Target { spp: Some(spp), rel_error: None }, false);
        let f = r.wait_for_spp(spp, Duration::from_secs(120)).expect("renderer reached the target");
        let (reference, _) = render_range(&sc, &RenderSettings { seed: s.seed ^ 0x5eed, ..s }, 0..4096, 2, None);
        let reference = reference.to_rgb();
        let err2: Vec<f64> = (0..f.count.len())
            .map(|i| (0..3).map(|c| f64::from(f.rgb[3 * i + c] - reference[3 * i + c]).powi(2)).sum::<f64>() / 3.0)
            .collect();
        // The map's resolution: its 3×3 neighbourhoods.
        let (w, h) = (s.width as usize, s.height as usize);
        let truth: Vec<f64> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let near: Vec<f64> = (y.saturating_sub(1)..(y + 2).min(h))
                    .flat_map(|yy| (x.saturating_sub(1)..(x + 2).min(w)).map(move |xx| yy * w + xx))
                    .map(|j| err2[j])
                    .collect();
                near.iter().sum::<f64>() / near.len() as f64
            })
            .collect();
        let film = r.film().2;
        let sample_var: Vec<f64> =
            (0..film.len()).map(|i| f64::from(film.variance_of_mean(i).element_sum()) / 3.0).collect();
        let ratio_of = |px: &[usize], est: &dyn Fn(usize) -> f64| {
            let t: f64 = px.iter().map(|&i| truth[i]).sum();
            let e: f64 = px.iter().map(|&i| est(i)).sum();
            (t / e).sqrt()
        };
        let ratio = |px: &[usize]| ratio_of(px, &|i| f64::from(f.var[i]));
        // (Pixels with no variance at all, where the samples agree: the sky, the light.)
        let mut ranked: Vec<usize> = (0..f.count.len()).filter(|&i| f.var[i] > 0.0).collect();
        let unseen = (0..f.count.len()).filter(|&i| f.var[i] == 0.0).map(|i| truth[i]).sum::<f64>();
        ranked.sort_by(|&a, &b| f.var[b].total_cmp(&f.var[a]));
        let total: f64 = f.var.iter().map(|&v| f64::from(v)).sum();
        let (mut groups, mut plain_groups, mut start, mut acc) = (Vec::new(), Vec::new(), 0, 0.0);
        for (k, &i) in ranked.iter().enumerate() {
            acc += f64::from(f.var[i]);
            if (groups.len() < 3 && acc >= total * (groups.len() + 1) as f64 / 4.0) || k + 1 == ranked.len() {
                groups.push(ratio(&ranked[start..=k]));
                plain_groups.push(ratio_of(&ranked[start..=k], &|i| sample_var[i]));
                start = k + 1;
            }
        }
        let every: Vec<usize> = (0..f.count.len()).collect();
        let (all, plain) = (ratio(&every), ratio_of(&every, &|i| sample_var[i]));
        println!(
            "{name} at {spp} spp: true/estimated error {all:.2}, by quarters of the estimate (most first) {groups:.2?}; with the sample variance {plain:.2}, {plain_groups:.2?}"
        );
        assert!((0.5..=2.0).contains(&all), "{name}: {all}");
        // Never far below the truth where the map shows error; above it (on the safe side)
        // as far as 20x on a mirror's highlight of the light (scene2).
        for g in groups {
            assert!(g <= 3.0, "{name}: a quarter's true/estimated error is {g}");
        }
        assert!(unseen < 1e-3 * truth.iter().sum::<f64>(), "{name}: error where the map shows none");
    }
}
