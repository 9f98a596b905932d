//! The pilot that decides an automatic light-sample count: one sample where the noise is a
//! bright edge in the frame that shadow rays cannot touch, the rule's count where soft shadows
//! make it, the same choice on any thread count, and no pilot where the count is given.

use crate::common;

use penumbra_core::pilot;
use penumbra_core::{RenderSettings, Scene};

/// A wall and floor lit by a large, bright sphere light in the frame, crossed by a bar in
/// front of it (reaching back beyond it): the noise is the bar's outline against the light.
fn light_in_frame() -> Scene {
    common::scene(include_str!("../../../tests/data/scenes/bright-light-in-frame.toml"))
}

/// A sphere on the floor under a light out of the frame: the noise is its soft shadow.
fn soft_shadow() -> Scene {
    common::scene(
        r#"
        [render]
        width = 96
        height = 64
        [camera]
        position = [0, 2.5, 4]
        look_at = [0, 0.3, 0]
        vfov_deg = 45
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
        type = "sphere"
        center = [0, 0.5, 0]
        radius = 0.5
        material = "red"
        [[lights]]
        type = "sphere"
        center = [1.0, 3.0, -1.0]
        radius = 0.8
        radiance = [20, 20, 20]
        "#,
    )
}

#[test]
fn a_bright_edge_in_the_frame_takes_one_sample_and_soft_shadows_keep_the_rule() {
    let edge = light_in_frame();
    let s = RenderSettings::from_scene(&edge);
    assert_eq!(s.light_samples, 4, "the rule's count of a flat scene with one sphere light");
    assert!(pilot::applies(&edge, &s, true));
    let p = pilot::measure(&edge, &s, 2);
    println!("light in frame: {p:?}");
    assert_eq!(p.light_samples, 1, "{p:?}");
    // Four samples remove almost nothing there.
    assert!(p.variance[0] < 1.05 * p.variance[1], "{p:?}");

    let shadow = soft_shadow();
    let s = RenderSettings::from_scene(&shadow);
    let p = pilot::measure(&shadow, &s, 2);
    println!("soft shadow: {p:?}");
    assert_eq!(p.light_samples, 4, "{p:?}");
    // The shadow's noise falls by more than half with four samples.
    assert!(p.variance[0] > 2.0 * p.variance[1], "{p:?}");
}

#[test]
fn the_pilot_is_the_same_on_any_thread_count() {
    for scene in [light_in_frame(), soft_shadow()] {
        let s = RenderSettings::from_scene(&scene);
        let one = pilot::measure(&scene, &s, 1);
        for threads in [2, 3, 7] {
            assert_eq!(pilot::measure(&scene, &s, threads), one, "{threads} threads");
        }
    }
}

#[test]
fn a_given_count_or_another_integrator_takes_no_pilot() {
    let scene = light_in_frame();
    let s = RenderSettings::from_scene(&scene);
    assert!(!pilot::applies(&scene, &s, false), "the count was given");
    let (kept, p) = pilot::resolve(&scene, s, false, 2);
    assert_eq!((kept.light_samples, p), (4, None));
    let path = RenderSettings { integrator: penumbra_core::IntegratorKind::Path, light_samples: 1, ..s };
    assert!(!pilot::applies(&scene, &path, true), "the path tracer takes one sample");
    let photon = RenderSettings { integrator: penumbra_core::IntegratorKind::Photon, ..s };
    assert!(!pilot::applies(&scene, &photon, true), "the photon integrator keeps the rule");
    let one = RenderSettings { light_samples: 1, ..s };
    assert!(!pilot::applies(&scene, &one, true), "a rule of one leaves nothing to lower");
}
