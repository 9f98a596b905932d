//! The path tracer's light paths to the camera (`integrator::light_tracer`): unbiased against
//! the path tracer without them, lower error on caustics, bit-identical across threads, sample
//! ranges and adaptive rounds, and traced only where they apply.

use crate::common;

use common::{block_means, box_obj_in, mean_and_se};
use penumbra_core::adaptive::{AdaptiveTarget, render_adaptive};
use penumbra_core::integrator::light_tracer::{DECAY_AFTER, LightPaths};
use penumbra_core::render::{blocks, render_block};
use penumbra_core::scene::{LightDesc, ObjectDesc};
use penumbra_core::{Film, IntegratorKind, MeshCache, RenderSettings, Scene, Stats, render_range};
use std::path::Path;

fn asset(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(name)
}

/// The caustic scene (glass sphere on a floor under a small light) at `w × h`, path traced,
/// with the light's radius set to `radius`; `edit` changes the description first.
fn caustic(w: u32, h: u32, radius: f32, edit: impl FnOnce(&mut penumbra_core::SceneDesc)) -> (Scene, RenderSettings) {
    let mut desc = Scene::load(&asset("caustic.toml")).expect("caustic.toml loads").desc;
    (desc.render.width, desc.render.height) = (w, h);
    let LightDesc::Sphere { radius: r, .. } = &mut desc.lights[0] else {
        panic!("the caustic scene's light is a sphere")
    };
    *r = radius;
    edit(&mut desc);
    let scene = Scene::build(desc, &asset("caustic.toml"), &MeshCache::default()).expect("scene builds");
    let s = RenderSettings { integrator: IntegratorKind::Path, ..RenderSettings::from_scene(&scene) };
    (scene, s)
}

/// The image without light paths: blocks rendered without the pass's data, so the path
/// tracer's strategies count in full.
fn without_light_paths(scene: &Scene, s: &RenderSettings, spp: u32) -> Film {
    let mut film = Film::new(s.width, s.height);
    for b in blocks(s.width, s.height) {
        let f = render_block(scene, s, b, 0..spp, &mut Stats::default(), &|| false).expect("not cancelled");
        film.merge_block(b.x0, b.y0, &f);
    }
    film
}

/// Per 12x8-pixel block, the means of 16 seeds' renders with and without light paths agree
/// within their standard errors (|z| < 5 in all 16 blocks), and the spread of the block means
/// falls: through the glass sphere, which focuses the light, through a glass box in its
/// place, whose flat faces shift it (a mesh, aimed at through its bounding sphere), and through
/// the sphere seen by a thin lens.
#[test]
fn light_paths_are_unbiased_and_lower_the_error() {
    for case in ["glass sphere", "glass box mesh", "glass sphere through a lens"] {
        let dir = std::env::temp_dir().join(format!("penumbra-light-paths-box-{}", std::process::id()));
        let (scene, s) = caustic(48, 32, 0.3, |d| {
            if case == "glass sphere through a lens" {
                // In focus at the sphere, the caustic on the floor beside it blurred.
                (d.camera.aperture_radius, d.camera.focus_distance) = (Some(0.15), Some(6.5));
            }
            if case == "glass box mesh" {
                let sphere = d.objects.iter().position(|o| matches!(o, ObjectDesc::Sphere { .. })).expect("a sphere");
                let mesh = format!("type = \"mesh\"\nfile = {:?}\nmaterial = \"glass\"\n", box_obj_in(&dir));
                d.objects[sphere] = toml::from_str(&mesh).expect("a mesh object");
            }
        });
        let _ = std::fs::remove_dir_all(&dir);
        let spp = 128;
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for seed in 1..=16u64 {
            let s = RenderSettings { seed, ..s };
            let (film, stats) = render_range(&scene, &s, 0..spp, 2, None);
            assert!(stats.light_paths > 0, "{case}: light paths traced");
            with.push(block_means(&film, 12, 8));
            without.push(block_means(&without_light_paths(&scene, &s, spp), 12, 8));
        }
        let (mut worst, mut v_with, mut v_without) = (0f64, 0f64, 0f64);
        for k in 0..with[0].len() {
            let (m1, se1) = mean_and_se(with.iter().map(|b| b[k]));
            let (m0, se0) = mean_and_se(without.iter().map(|b| b[k]));
            worst = worst.max((m1 - m0).abs() / (se1 * se1 + se0 * se0).sqrt());
            (v_with, v_without) = (v_with + se1 * se1, v_without + se0 * se0);
        }
        eprintln!(
            "{case}: largest |z| {worst:.2}; variance of the block means with / without {v_with:.3e} / {v_without:.3e}"
        );
        assert!(worst < 5.0, "{case}: light paths moved a block mean by {worst} standard errors");
        assert!(v_with < 0.7 * v_without, "{case}: light paths did not lower the error: {v_with} vs {v_without}");
    }
}

/// Light paths are a function of the seed and the sample index: the image is the same on one
/// thread and two, split into sample ranges and merged, and adaptive on one thread and two.
#[test]
fn light_paths_are_bit_identical_across_threads_and_splits() {
    let (scene, s) = caustic(40, 24, 0.1, |_| {});
    let (one, stats) = render_range(&scene, &s, 0..6, 1, None);
    assert!(stats.light_paths > 0);
    let (two, _) = render_range(&scene, &s, 0..6, 2, None);
    assert!(one == two, "one thread and two differ");
    let (mut split, _) = render_range(&scene, &s, 0..2, 2, None);
    split.merge(&render_range(&scene, &s, 2..6, 1, None).0);
    assert!(one == split, "a split render differs");
    let target = AdaptiveTarget { rel_error: 0.05, min_spp: 4, max_spp: 24, deadline: None };
    let (a1, a2) = (render_adaptive(&scene, &s, &target, 1), render_adaptive(&scene, &s, &target, 2));
    assert!(a1.stats.light_paths > 0);
    assert!(a1.state == a2.state, "adaptive renders on one thread and two differ");
}

/// Only where they can add something: not for the distributed tracer, not with connections
/// off, not without mirror or glass (through a lens too); adaptive rounds trace each index's
/// once, fewer of them at late indices.
#[test]
fn light_paths_only_where_they_apply() {
    let traced = |scene: &Scene, s: &RenderSettings| render_range(scene, s, 0..2, 2, None).1.light_paths;
    let (scene, s) = caustic(32, 16, 0.1, |_| {});
    assert!(traced(&scene, &s) > 0);
    assert_eq!(traced(&scene, &RenderSettings { integrator: IntegratorKind::Distributed, ..s }), 0);
    assert_eq!(traced(&scene, &RenderSettings { specular_sampling: false, ..s }), 0);
    let (lens, s_lens) = caustic(32, 16, 0.1, |d| d.camera.aperture_radius = Some(0.05));
    assert!(traced(&lens, &s_lens) > 0, "a lens");
    let (matte, s_matte) = caustic(32, 16, 0.1, |d| {
        let glass = d.materials.get_mut("glass").expect("the caustic scene has a glass");
        (glass.k_reflected, glass.k_transmitted, glass.diffuse) = (None, None, Some([0.5; 3]));
    });
    assert_eq!(traced(&matte, &s_matte), 0, "no mirror or glass");
    // An adaptive render to a tight target: some pixels go far past the first indices, whose
    // light paths alone are traced, each index's once however many rounds take it.
    let target = AdaptiveTarget { rel_error: 0.0005, min_spp: 4, max_spp: 2048, deadline: None };
    let r = render_adaptive(&scene, &s, &target, 2);
    let most = r.state.film.count.iter().max().copied().unwrap_or(0);
    let rounds = LightPaths::new(&scene, &s).expect("light paths").for_rounds();
    assert!(most > 2 * DECAY_AFTER && r.state.round > 4, "{most} {}", r.state.round);
    let once: u64 = (0..most.min(rounds.index_limit())).map(|i| u64::from(rounds.count_at(i))).sum();
    assert_eq!(r.stats.light_paths, once);
    assert!(rounds.count_at(2 * DECAY_AFTER) < rounds.count / 3 * 2);
}

/// A point light beside a plane mirror lights the floor as itself and its mirror image do,
/// I·cos/d² each, and the floor leaves k_d/π times their sum. No camera path reaches a point
/// light through the mirror: without light paths the image holds the direct part alone.
#[test]
fn a_point_light_in_a_plane_mirror_lights_the_floor_as_its_mirror_image() {
    let text = r#"
[render]
width = 32
height = 32
spp = 1024
max_depth = 3
integrator = "path"
[camera]
position = [-0.5, 4.0, 0.0]
look_at = [-0.5, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
vfov_deg = 28
[materials.floor]
diffuse = [0.5, 0.5, 0.5]
[materials.mirror]
k_reflected = 1
[[objects]]
type = "quad"
corner = [-3.0, 0.0, 3.0]
edge_u = [6.0, 0.0, 0.0]
edge_v = [0.0, 0.0, -6.0]
material = "floor"
[[objects]]
type = "quad"
corner = [1.0, 0.0, -1.0]
edge_u = [0.0, 0.0, 2.0]
edge_v = [0.0, 1.0, 0.0]
material = "mirror"
[[lights]]
type = "sphere"
center = [-0.5, 1.0, 0.0]
power = 12.566370614359172
"#;
    let scene = common::scene(text);
    let s = RenderSettings::from_scene(&scene);
    // Irradiance I/d³ (I = 1, the light 1 above the floor) from the light and its image at x = 2.5.
    let (light, image) = (glam::Vec3A::new(-0.5, 1.0, 0.0), glam::Vec3A::new(2.5, 1.0, 0.0));
    let expected = |x: u32, y: u32| -> (f64, f64) {
        let d = scene.camera.pinhole_dir(x as f32 + 0.5, y as f32 + 0.5, s.width, s.height);
        let p = scene.camera.position + d * (-scene.camera.position.y / d.y);
        let e = |l: glam::Vec3A| f64::from(l.distance(p)).powi(-3);
        let k = 0.5 / std::f64::consts::PI;
        (k * e(light), k * e(image))
    };
    let (with, stats) = render_range(&scene, &s, 0..1024, 2, None);
    assert!(stats.light_paths > 0);
    let without = without_light_paths(&scene, &s, 64);
    // Per 16x16 block, and over the image: the mirror's part within 3 % and 1.5 %; without
    // light paths, none of it.
    let (mut sum, mut sum_expected, mut missing) = (0f64, 0f64, 0f64);
    for (bx, by) in [(0, 0), (16, 0), (0, 16), (16, 16)] {
        let (mut got, mut want) = (0f64, 0f64);
        for y in by..by + 16 {
            for x in bx..bx + 16 {
                let i = (y * s.width + x) as usize;
                let (direct, mirrored) = expected(x, y);
                got += f64::from(with.mean(i).y) - direct;
                want += mirrored;
                missing += (f64::from(without.mean(i).y) - direct).abs();
            }
        }
        assert!((got / want - 1.0).abs() < 0.03, "block ({bx}, {by}): mirror image {got} against {want}");
        (sum, sum_expected) = (sum + got, sum_expected + want);
    }
    eprintln!(
        "the mirror image's light: {:.5} of the expected; the direct part alone without light paths: off by {:.2e}",
        sum / sum_expected,
        missing / sum_expected
    );
    assert!((sum / sum_expected - 1.0).abs() < 0.015, "{sum} against {sum_expected}");
    assert!(missing < 0.01 * sum_expected, "without light paths the image is the direct light's: {missing}");
}
