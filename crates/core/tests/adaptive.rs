//! Per-pixel adaptive sampling: the image is exactly the render of each pixel's indices
//! [0, n_p) on any thread count and across a farm-style split by tiles and rounds through
//! partial files, mismatched and overlapping adaptive partials are refused, the half-buffer
//! estimate tracks the true error, and at equal samples it beats uniform sampling where the
//! error sits in a few pixels (a light in frame) and is no worse where the error is the same
//! everywhere.

use crate::common;

use glam::Vec3A;
use penumbra_core::adaptive::{
    AdaptiveState, AdaptiveTarget, Next, RoundPart, Stop, TileSpec, render_adaptive, render_round, tile_count,
};
use penumbra_core::partial::{MergeError, Merger, Partial, PartialHeader, SampleSet};
use penumbra_core::render::render_sample;
use penumbra_core::sampling::PixelSampler;
use penumbra_core::{Film, RenderSettings, Scene, Stats, render_range};
use std::time::Instant;

/// A diffuse room corner with a sphere light in the frame, pierced by a thin bar: the bar's
/// outline against the light carries most of the error of a uniform render (the light's own
/// outline, and those of what hides it apart from it, are subtracted as a control variate,
/// `light_silhouette`; a shape that meets the light is not).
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
        [[objects]]
        type = "quad"
        corner = [-0.1, 1.55, 2.2]
        edge_u = [2, 0, -4]
        edge_v = [0, 0.1, 0]
        material = "white"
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
/// the reference's own noise taken out, as the peers kit's `rel_rmse_c`.
fn rel_rmse(film: &Film, reference: &Reference) -> f64 {
    let (mut se, mut var, mut mean) = (0f64, 0f64, 0f64);
    for i in 0..film.len() {
        let (a, b) = (film.mean(i), reference.mean[i]);
        se += f64::from((a - b).length_squared());
        var += f64::from(reference.var[i].element_sum());
        mean += f64::from(b.element_sum());
    }
    ((se - var).max(0.0) / (3 * film.len()) as f64).sqrt() / (mean / (3 * film.len()) as f64)
}

/// Per pixel, a reference's mean and the variance of that mean.
struct Reference {
    mean: Vec<Vec3A>,
    var: Vec<Vec3A>,
}

/// The mean of eight Sobol' renders of 1024 samples with their own seeds, whose spread gives
/// an unbiased variance of that mean (a single render's sample variance overstates Sobol's
/// error; independent samples would need many times more to settle the edge).
fn reference(scene: &Scene, s: &RenderSettings) -> Reference {
    let films: Vec<Film> =
        (0..8).map(|k| render_range(scene, &RenderSettings { seed: 99 + k, ..*s }, 0..1024, 2, None).0).collect();
    let (mut mean, mut var) = (Vec::new(), Vec::new());
    for i in 0..films[0].len() {
        let m = films.iter().map(|f| f.mean(i)).sum::<Vec3A>() / 8.0;
        var.push(films.iter().map(|f| (f.mean(i) - m) * (f.mean(i) - m)).sum::<Vec3A>() / (7.0 * 8.0));
        mean.push(m);
    }
    Reference { mean, var }
}

#[test]
fn adaptive_images_are_the_render_of_each_pixels_own_indices_on_any_thread_count() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let one = render_adaptive(&sc, &s, &target(0.02, 256), 1);
    let three = render_adaptive(&sc, &s, &target(0.02, 256), 3);
    assert!(one.state == three.state, "the thread count changed the image");
    let counts = &one.state.film.count;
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
    assert!(one.state.film == direct, "adaptive film differs from a direct render of indices [0, n_p)");
}

#[test]
fn the_estimate_tracks_the_true_error() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let reference = reference(&sc, &s);
    for goal in [0.05, 0.02] {
        let r = render_adaptive(&sc, &s, &target(goal, 4096), 2);
        assert_eq!(r.stop, Stop::Target, "goal {goal}");
        let truth = rel_rmse(&r.state.film, &reference);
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
    let film = &r.state.film;
    let total: u64 = film.count.iter().map(|&c| u64::from(c)).sum();
    let spp = u32::try_from(total.div_ceil(film.len() as u64)).unwrap();
    let (uniform, _) = render_range(&sc, &s, 0..spp, 2, None);
    let (a, u) = (rel_rmse(film, &reference), rel_rmse(&uniform, &reference));
    assert!(a < 0.8 * u, "adaptive {a} vs uniform {u} at {spp} spp on average");
}

/// A floor between two white walls under a light out of the frame, path traced: the noise of
/// the bounced light is about the same in every pixel.
fn even_error() -> Scene {
    common::scene(
        r#"
        [render]
        width = 40
        height = 30
        integrator = "path"
        max_depth = 4
        [camera]
        position = [0, 3, 0.01]
        look_at = [0, 0, 0]
        vfov_deg = 40
        [materials.white]
        diffuse = [0.7, 0.7, 0.7]
        [[objects]]
        type = "plane"
        point = [0, 0, 0]
        normal = [0, 1, 0]
        material = "white"
        [[objects]]
        type = "plane"
        point = [0, 4, 0]
        normal = [0, -1, 0]
        material = "white"
        [[lights]]
        type = "sphere"
        center = [5, 2, 0]
        radius = 0.5
        radiance = [20, 20, 20]
        "#,
    )
}

#[test]
fn where_the_error_is_the_same_everywhere_adaptive_is_no_worse_than_uniform() {
    let sc = even_error();
    let s = RenderSettings::from_scene(&sc);
    let reference = reference(&sc, &s);
    for goal in [0.04, 0.02] {
        let r = render_adaptive(&sc, &s, &target(goal, 4096), 2);
        let film = &r.state.film;
        let total: u64 = film.count.iter().map(|&c| u64::from(c)).sum();
        let spp = u32::try_from(total.div_ceil(film.len() as u64)).unwrap();
        let (uniform, _) = render_range(&sc, &s, 0..spp, 2, None);
        let (a, u) = (rel_rmse(film, &reference), rel_rmse(&uniform, &reference));
        // Measured: 1.020 and 0.997 of the uniform error.
        assert!(a <= 1.15 * u, "goal {goal}: adaptive {a} vs uniform {u} at {spp} spp on average");
    }
}

#[test]
fn a_spent_time_budget_stops_after_whole_rounds() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let goal = AdaptiveTarget { deadline: Some(Instant::now()), ..target(1e-9, 4096) };
    let r = render_adaptive(&sc, &s, &goal, 2);
    assert_eq!((r.stop, r.state.round), (Stop::Time, 2), "the first two rounds (both halves of min_spp) always run");
    assert!(r.state.film.count.iter().all(|&c| c == 8));
    let capped = render_adaptive(&sc, &s, &target(1e-9, 32), 2);
    assert_eq!(capped.stop, Stop::MaxSpp);
    assert!(capped.state.film.count.iter().all(|&c| c <= 32));
}

/// An encoded and decoded partial (what a worker hands back).
fn through_file(p: &Partial) -> Partial {
    Partial::decode(&p.encode().expect("encode")).expect("decode")
}

/// Round `state.round + 1`'s part of `spec`, rendered on `threads` threads, as a partial file.
fn part(
    sc: &Scene,
    s: &RenderSettings,
    state: &AdaptiveState,
    t: &AdaptiveTarget,
    spec: &str,
    threads: usize,
) -> Partial {
    let Next::Round(want) = state.next(t).0 else { panic!("the render is finished") };
    let tiles = TileSpec::parse(spec).unwrap().resolve(s.width, s.height, &state.film.count, &want).unwrap();
    let (part, _) = render_round(sc, s, state, &want, &tiles, threads);
    through_file(&part.to_partial(&header(sc, s), t))
}

fn header(sc: &Scene, s: &RenderSettings) -> PartialHeader {
    PartialHeader::new(sc, s, None, SampleSet::default())
}

fn merge(parts: Vec<Partial>) -> Result<Partial, MergeError> {
    let mut m = Merger::new();
    for p in parts {
        m.add(p)?;
    }
    m.finish()
}

#[test]
fn a_split_by_tiles_and_rounds_through_partial_files_is_the_one_process_render_bit_for_bit() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let t = target(0.02, 256);
    let whole = render_adaptive(&sc, &s, &t, 2);
    assert!(whole.state.round >= 4, "several adaptive rounds expected, got {}", whole.state.round);
    // Rounds of three workers each (on 1, 2 and 3 threads), their parts merged in turns of
    // order, with the state they continue first, last or in between.
    let mut state = AdaptiveState::new(s.width, s.height);
    let mut rounds = 0;
    loop {
        let (next, _) = state.next(&t);
        if let Next::Stop(stop) = next {
            assert_eq!(stop, whole.stop);
            break;
        }
        let mut parts: Vec<Partial> =
            (0..3).map(|k| part(&sc, &s, &state, &t, &format!("{k}/3"), k as usize + 1)).collect();
        parts.rotate_left(rounds % 3);
        if state.round > 0 {
            parts.insert(rounds % 4 % (parts.len() + 1), state.to_partial(&header(&sc, &s), &t));
        }
        let merged = through_file(&merge(parts).expect("merge"));
        state = AdaptiveState::from_partial(&merged).expect("a whole state");
        rounds += 1;
    }
    assert_eq!(state.round, whole.state.round);
    assert!(state == whole.state, "the split render differs from the one-process render");
    let a = state.to_partial(&header(&sc, &s), &t).encode().unwrap();
    assert_eq!(a, whole.state.to_partial(&header(&sc, &s), &t).encode().unwrap(), "state files differ");
}

#[test]
fn shares_of_tiles_cover_the_image_once_and_ranges_are_checked() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let t = target(0.02, 256);
    let r2 = render_adaptive(&sc, &s, &AdaptiveTarget { max_spp: 8, ..t }, 1).state;
    let Next::Round(want) = AdaptiveState { round: 2, ..r2.clone() }.next(&t).0 else { panic!("a round") };
    let all = tile_count(s.width, s.height);
    // Work everywhere, or only in the first pixel (the tiles after it have none).
    let mut first_only = r2.film.count.clone();
    first_only[0] *= 2;
    for (want, n) in [&want, &first_only].into_iter().flat_map(|w| [1, 2, 3, 5, 6, 9].map(|n| (w, n))) {
        // Planned samples per tile; a share holds at most its part of them and one tile more.
        let mut work = vec![0u32; all as usize];
        for (p, (&w, &h)) in want.iter().zip(&r2.film.count).enumerate() {
            let (x, y) = (p as u32 % s.width, p as u32 / s.width);
            work[((y / 16) * s.width.div_ceil(16) + x / 16) as usize] += w - h;
        }
        let (total, most) = (work.iter().sum::<u32>(), *work.iter().max().unwrap());
        let mut union = SampleSet::default();
        for k in 0..n {
            let share = TileSpec::Share { k, n }.resolve(s.width, s.height, &r2.film.count, want).unwrap();
            assert!(share.ranges().len() <= 1, "share {k}/{n} is contiguous: {share}");
            let got: u32 = share.ranges().iter().flat_map(Clone::clone).map(|t| work[t as usize]).sum();
            assert!(got <= total / n + most, "share {k}/{n} holds {got} of {total} planned samples");
            assert!(union.overlap(&share).is_none(), "share {k}/{n} overlaps");
            union = union.union(&share);
        }
        assert_eq!(union.as_prefix(), Some(all), "{n} shares");
    }
    let err = TileSpec::Range(0..all + 1).resolve(s.width, s.height, &r2.film.count, &want).unwrap_err();
    assert!(err.contains(&format!("tiles 0..{all}")), "{err}");
    for bad in ["3/3", "1/0", "a/2", "4..2", "x"] {
        assert!(TileSpec::parse(bad).is_err(), "{bad}");
    }
}

#[test]
fn pixels_below_their_share_of_the_target_get_no_more_samples_in_a_round() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let t = target(0.01, 4096);
    let mut state = AdaptiveState::new(s.width, s.height);
    let all = SampleSet::from_range(0..tile_count(s.width, s.height));
    let mut resting = 0;
    while let (Next::Round(want), _) = state.next(&t) {
        let (part, _): (RoundPart, _) = render_round(&sc, &s, &state, &want, &all, 2);
        for (i, &w) in want.iter().enumerate() {
            let have = state.film.count[i];
            assert_eq!(part.film.count[i], w - have, "pixel {i} gets exactly its planned samples");
            if state.round >= 2 && w == have {
                resting += 1;
            }
        }
        state.absorb(&part);
    }
    assert!(resting > 0, "some pixels must rest in some round");
    // Samples go where the error is: pixels of the light's silhouette get many times those of
    // the flat wall.
    let (lo, hi) = (state.film.count.iter().min().unwrap(), state.film.count.iter().max().unwrap());
    assert!(hi / lo >= 8, "counts {lo}..={hi}");
}

#[test]
fn mismatched_overlapping_and_out_of_turn_adaptive_partials_are_refused() {
    let sc = light_in_frame();
    let s = RenderSettings::from_scene(&sc);
    let t = target(0.02, 256);
    let h = header(&sc, &s);
    let s1 = AdaptiveState::from_partial(
        &merge(vec![part(&sc, &s, &AdaptiveState::new(s.width, s.height), &t, "0/1", 2)]).unwrap(),
    )
    .unwrap();
    let s1p = s1.to_partial(&h, &t);
    let (a, b) = (part(&sc, &s, &s1, &t, "0/2", 2), part(&sc, &s, &s1, &t, "1/2", 2));
    let s2 = AdaptiveState::from_partial(&merge(vec![s1p.clone(), a.clone(), b.clone()]).unwrap()).unwrap();
    let c = part(&sc, &s, &s2, &t, "0/2", 2);
    // Another target, seed or a uniform partial.
    let other = part(&sc, &s, &s1, &AdaptiveTarget { rel_error: 0.03, ..t }, "0/2", 2);
    let err = merge(vec![s1p.clone(), other]).unwrap_err();
    assert!(
        matches!(&err, MergeError::Mismatch { file: 1, what, .. } if what.contains("noise 0.03 vs 0.02")),
        "{err:?}"
    );
    let mut seed = a.clone();
    seed.header.settings.seed = 5;
    assert!(
        matches!(merge(vec![s1p.clone(), seed]), Err(MergeError::Mismatch { file: 1, what, .. }) if what.contains("seed"))
    );
    let (uniform, _) = render_range(&sc, &s, 0..2, 1, None);
    let uniform = Partial::new(PartialHeader::new(&sc, &s, None, SampleSet::from_range(0..2)), uniform);
    assert!(
        matches!(merge(vec![s1p.clone(), uniform]), Err(MergeError::Mismatch { what, .. }) if what.contains("uniform"))
    );
    // The same tiles twice, the same state twice.
    assert!(matches!(
        merge(vec![s1p.clone(), a.clone(), a.clone()]),
        Err(MergeError::TileOverlap { file: 2, other: 1, round: 2, .. })
    ));
    assert!(matches!(merge(vec![a.clone(), s1p.clone(), s1p.clone()]), Err(MergeError::Pixel { file: 2, .. })));
    // A round skipped, a round continued before it is whole, a part without its state.
    assert!(matches!(merge(vec![s1p.clone(), c.clone()]), Err(MergeError::Round { file: 1, round: 3, held: 1, .. })));
    let half = merge(vec![s1p.clone(), a.clone()]).unwrap();
    assert!(
        matches!(merge(vec![half.clone(), c.clone()]), Err(MergeError::Round { file: 1, why, .. }) if why.contains("missing"))
    );
    let err = AdaptiveState::from_partial(&half).unwrap_err();
    assert!(err.contains("tiles") && err.contains("missing"), "{err}");
    let err = AdaptiveState::from_partial(&merge(vec![a.clone(), b.clone()]).unwrap()).unwrap_err();
    assert!(err.contains("merge them"), "{err}");
    // Pixels of a round part whose state is another one (a part of round 2 over round 1's
    // pixels again) are refused where their ranges do not continue.
    let mut shifted = c.clone();
    shifted.header.adaptive.as_mut().unwrap().round = 2;
    assert!(matches!(
        merge(vec![s1p, shifted]),
        Err(MergeError::Pixel { file: 1, .. } | MergeError::TileOverlap { .. })
    ));
    // A flipped bit anywhere in an adaptive file's data is caught by its checksum.
    let mut bytes = c.encode().unwrap();
    let at = bytes.len() * 3 / 4;
    bytes[at] ^= 0x20;
    assert!(Partial::decode(&bytes).is_err());
}
