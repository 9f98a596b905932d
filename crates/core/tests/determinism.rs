//! Images are functions of (seed, pixel, sample index, dimension): the same on any number of
//! threads, and sample ranges rendered apart merge into exactly the image rendered at once.

use penumbra_core::{Film, RenderSettings, SamplerKind, Scene, render_range};
use std::path::Path;

fn small(path: &str) -> (Scene, RenderSettings) {
    let scene = Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(path)).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.width = 40;
    s.height = 24;
    (scene, s)
}

#[test]
fn image_is_bit_identical_on_any_thread_count() {
    for scene in ["scene1.toml", "scene2.toml", "scene4.toml"] {
        let (sc, mut s) = small(scene);
        for sampler in SamplerKind::ALL {
            s.sampler = sampler;
            let (a, sa) = render_range(&sc, &s, 0..6, 1, None);
            let (b, sb) = render_range(&sc, &s, 0..6, 3, None);
            assert!(a == b, "{scene} {sampler}: 1 and 3 threads differ");
            assert_eq!(sa, sb, "{scene} {sampler}: work counters differ");
        }
    }
}

#[test]
fn split_sample_ranges_merge_into_the_single_render() {
    for scene in ["scene1.toml", "scene4.toml"] {
        let (sc, mut s) = small(scene);
        for sampler in SamplerKind::ALL {
            s.sampler = sampler;
            let (whole, _) = render_range(&sc, &s, 0..9, 2, None);
            let mut merged = Film::new(s.width, s.height);
            for r in [0..2, 2..3, 3..9] {
                merged.merge(&render_range(&sc, &s, r, 2, None).0);
            }
            assert!(merged == whole, "{scene} {sampler}: merged ranges differ from the single render");
            assert_eq!(merged.to_rgb(), whole.to_rgb());
        }
    }
}

/// The path tracer's caustic connections draw a variable number of dimensions per sample (one
/// chain per diffuse hit, as long as it stays on glass); the image still depends only on each
/// sample's own indices.
#[test]
fn path_traced_caustics_are_the_same_on_any_thread_count_and_merge() {
    let (sc, mut s) = small("caustic.toml");
    s.integrator = penumbra_core::IntegratorKind::Path;
    assert!(s.specular_sampling && !sc.caustic_targets.is_empty(), "connections on, to the glass ball");
    for sampler in SamplerKind::ALL {
        s.sampler = sampler;
        let (whole, stats) = render_range(&sc, &s, 0..9, 1, None);
        let (threaded, threaded_stats) = render_range(&sc, &s, 0..9, 3, None);
        assert!(whole == threaded, "{sampler}: 1 and 3 threads differ");
        assert_eq!(stats, threaded_stats, "{sampler}: work counters differ");
        let mut merged = Film::new(s.width, s.height);
        for r in [0..4, 4..5, 5..9] {
            merged.merge(&render_range(&sc, &s, r, 2, None).0);
        }
        assert!(merged == whole, "{sampler}: merged ranges differ from the single render");
    }
}

#[test]
fn different_seeds_give_different_noise() {
    let (sc, mut s) = small("scene3.toml");
    let (a, _) = render_range(&sc, &s, 0..2, 2, None);
    s.seed = 1;
    let (b, _) = render_range(&sc, &s, 0..2, 2, None);
    assert!(a != b);
}

/// The renderer makes the camera rays of several samples before tracing them (resuming the
/// sampler at the traced dimension); each sample must equal the one rendered on its own.
#[test]
fn batched_camera_rays_equal_samples_rendered_one_by_one() {
    use penumbra_core::Stats;
    use penumbra_core::render::render_sample;
    use penumbra_core::sampling::PixelSampler;
    // scene1: thin lens (4D pixel and lens points), scene4: motion blur (time dimension).
    for scene in ["scene1.toml", "scene4.toml"] {
        let (sc, mut s) = small(scene);
        for sampler in SamplerKind::ALL {
            s.sampler = sampler;
            let (film, _) = render_range(&sc, &s, 0..11, 1, None);
            let mut one = Film::new(s.width, s.height);
            let mut ps = PixelSampler::new(s.sampler, s.seed);
            let mut stats = Stats::default();
            for (x, y) in [(0u32, 0u32), (17, 9), (39, 23)] {
                let pixel = y * s.width + x;
                for index in 0..11 {
                    ps.start(pixel, index);
                    one.add(pixel as usize, render_sample(&sc, &s, &mut ps, x, y, &mut stats));
                }
                let i = pixel as usize;
                assert_eq!(
                    (film.sum[i], film.sum_sq[i], film.count[i]),
                    (one.sum[i], one.sum_sq[i], one.count[i]),
                    "{scene} {sampler} pixel ({x}, {y})"
                );
            }
        }
    }
}
