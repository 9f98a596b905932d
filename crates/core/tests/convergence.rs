//! Convergence against a reference (issue 4): the error falls with spp for every sampler, the
//! independent sampler's error falls like spp^-1/2, and noise-driven stopping stops where its
//! estimate says with a true error of the same order. Small images, fixed seeds, no timing.

use penumbra_core::metrics::{block_bias, compare, log_log_slope};
use penumbra_core::{Film, MeshCache, RenderSettings, SamplerKind, Scene, render_range, render_to_noise};
use std::path::Path;
use std::sync::OnceLock;

const DIFFUSE: &str = r#"
name = "small diffuse"
[render]
width = 32
height = 24
[camera]
position = [0, 2.5, 7]
look_at = [0, 0.6, 0]
vfov_deg = 45
[materials.ground]
diffuse = [0.75, 0.75, 0.75]
[materials.green]
diffuse = [0.2, 0.6, 0.25]
[[objects]]
type = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]
material = "ground"
[[objects]]
type = "sphere"
center = [-0.8, 0.7, 0]
radius = 0.7
material = "green"
[[objects]]
type = "sphere"
center = [0.9, 0.4, 0.9]
radius = 0.4
material = "ground"
[[lights]]
type = "sphere"
center = [1.5, 4.5, 1.0]
radius = 0.8
radiance = [12, 12, 12]
"#;

fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::from_toml(DIFFUSE, Path::new("<memory>"), &MeshCache::default()).expect("scene"))
}

/// Reference (independent sampler, its own seed) and its per-pixel variance of the mean.
fn reference() -> &'static (Vec<f32>, Vec<f32>) {
    static R: OnceLock<(Vec<f32>, Vec<f32>)> = OnceLock::new();
    R.get_or_init(|| {
        let s = RenderSettings { sampler: SamplerKind::Independent, seed: 99, ..RenderSettings::from_scene(scene()) };
        let (film, _) = render_range(scene(), &s, 0..8192, 2, None);
        let var = (0..film.len()).flat_map(|i| film.variance_of_mean(i).to_array()).collect();
        (film.to_rgb(), var)
    })
}

/// Noise-corrected relative RMSE of each rung of `ladder` (rungs extend one another).
fn ladder(sampler: SamplerKind, ladder: &[u32]) -> Vec<f64> {
    let (r, var) = reference();
    let s = RenderSettings { sampler, seed: 1, ..RenderSettings::from_scene(scene()) };
    let mut film = Film::new(s.width, s.height);
    let mut done = 0;
    ladder
        .iter()
        .map(|&spp| {
            let (f, _) = render_range(scene(), &s, done..spp, 2, None);
            film.merge(&f);
            done = spp;
            compare(&film.to_rgb(), r, Some(var)).rel_rmse_c
        })
        .collect()
}

#[test]
fn error_falls_as_spp_grows_for_every_sampler() {
    for sampler in SamplerKind::ALL {
        let e = ladder(sampler, &[4, 16, 64, 256]);
        for w in e.windows(2) {
            // 4x the samples halves the error of an unbiased estimator (or better); 0.8 leaves
            // room for noise in the error estimate itself.
            assert!(w[1] < 0.8 * w[0], "{sampler}: error did not fall: {e:?}");
        }
    }
}

#[test]
fn independent_sampling_error_falls_like_one_over_sqrt_spp() {
    let spp = [4u32, 8, 16, 32, 64, 128, 256];
    let e = ladder(SamplerKind::Independent, &spp);
    let pts: Vec<(f64, f64)> = spp.iter().zip(&e).map(|(&n, &e)| (f64::from(n), e)).collect();
    let slope = log_log_slope(&pts).expect("slope");
    assert!((-0.65..=-0.35).contains(&slope), "slope {slope}, errors {e:?}");
}

#[test]
fn noise_target_stops_below_it_with_a_true_error_of_the_same_order() {
    let (r, var) = reference();
    for (sampler, target) in [(SamplerKind::Independent, 0.03), (SamplerKind::Sobol, 0.03)] {
        let s = RenderSettings { sampler, seed: 5, ..RenderSettings::from_scene(scene()) };
        let out = render_to_noise(scene(), &s, target, 4, 1 << 16, 2);
        assert!(out.rel_error <= target, "{sampler}: estimate {} above target {target}", out.rel_error);
        let truth = compare(&out.film.to_rgb(), r, Some(var)).rel_rmse_c;
        if sampler == SamplerKind::Independent {
            // The sample variance is an unbiased estimate of the squared error here.
            assert!(truth > 0.5 * out.rel_error && truth < 2.0 * out.rel_error, "true {truth}, est {}", out.rel_error);
        } else {
            // Low-discrepancy samples are not independent: the variance estimate is conservative.
            assert!(truth < 2.0 * target, "{sampler}: true {truth} vs target {target}");
        }
        assert!(out.spp >= 4 && out.film.min_count() == out.spp);
    }
}

/// The public peers scenes (kept outside the repo, beside it in `shared/peers`): a short render
/// must match Mitsuba's converged reference up to noise, in every 16x16 block.
#[test]
fn peers_scenes_agree_with_the_references() {
    let kit = [Path::new("../../../shared/peers"), Path::new("/work/shared/peers")]
        .into_iter()
        .find(|p| p.join("scenes/P1_shadows.json").exists());
    let Some(kit) = kit else {
        eprintln!("shared/peers not found: agreement check skipped");
        return;
    };
    for name in ["P1_shadows", "P2_focus", "P3_icosphere"] {
        let scene = Scene::load(&kit.join(format!("scenes/{name}.json"))).expect("peers scene");
        let s = RenderSettings::from_scene(&scene);
        let (film, _) = render_range(&scene, &s, 0..16, 2, None);
        let reference = penumbra_core::image_io::read_exr(&kit.join(format!("refs/{name}_ref.exr"))).expect("ref");
        let rgb = film.to_rgb();
        let b = block_bias(&rgb, &reference.rgb, s.width, s.height, 16);
        assert!((b.image_mean_ratio - 1.0).abs() < 0.01, "{name}: {b:?}");
        assert!(b.rel_diff_max_abs < 0.05, "{name}: {b:?}");
        let m = compare(&rgb, &reference.rgb, None);
        assert!(m.rel_rmse < 0.05, "{name}: {m:?}");
    }
}

/// Shadow-ray splitting (`light_samples`): k light samples per camera sample lower the error
/// at equal spp where the penumbra dominates it, and stay unbiased (the error keeps falling).
#[test]
fn light_splitting_lowers_the_error_at_equal_spp() {
    let (r, var) = reference();
    for sampler in [SamplerKind::Independent, SamplerKind::Sobol] {
        let e: Vec<f64> = [1u32, 4, 16]
            .iter()
            .map(|&k| {
                let s = RenderSettings { sampler, seed: 3, light_samples: k, ..RenderSettings::from_scene(scene()) };
                let (film, _) = render_range(scene(), &s, 0..16, 2, None);
                compare(&film.to_rgb(), r, Some(var)).rel_rmse_c
            })
            .collect();
        eprintln!("{sampler}: rel_rmse_c at 16 spp for k = 1, 4, 16: {e:?}");
        assert!(e[1] < 0.9 * e[0] && e[2] < e[1], "{sampler}: {e:?}");
    }
}
