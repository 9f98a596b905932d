//! Render settings in the viewer: the integrator, light samples and photon options restart the
//! renderer on the same scene (no rebuild, no new BVH), out-of-range values are refused with the
//! setting named, and a saved scene keeps them.

use penumbra_core::{IntegratorKind, MeshCache, Scene};
use penumbra_viewer::app::{Options, ViewerApp};
use penumbra_viewer::state::Command;
use std::sync::Arc;

fn app() -> ViewerApp {
    let opts = Options { threads: 1, resolution_scale: 0.1, ..Options::default() };
    ViewerApp::new(None, opts).expect("the built-in scene loads")
}

#[test]
fn render_settings_restart_without_rebuilding_the_scene() {
    let mut app = app();
    let scene = app.scene().clone();
    let e0 = app.epoch();
    app.apply(Command::SetIntegrator(IntegratorKind::Photon));
    app.apply(Command::SetLightSamples(Some(3)));
    app.apply(Command::SetPhotons(Some(5000)));
    app.apply(Command::SetPhotonRadius(Some(0.02)));
    assert!(Arc::ptr_eq(&scene, app.scene()), "a render setting rebuilt the scene");
    assert_eq!(app.epoch(), e0 + 4, "each change restarts accumulation");
    let s = app.settings();
    assert_eq!((s.integrator, s.light_samples), (IntegratorKind::Photon, 3));
    assert_eq!((s.photons.count, s.photons.radius), (Some(5000), Some(0.02)));
    // Back to automatic light samples: the scene decides again.
    app.apply(Command::SetLightSamples(None));
    assert_eq!(app.settings().light_samples, scene.auto_light_samples(IntegratorKind::Photon));
}

#[test]
fn out_of_range_settings_are_refused_with_their_name() {
    let mut app = app();
    let before = *app.settings();
    let e0 = app.epoch();
    app.apply(Command::SetLightSamples(Some(0)));
    app.apply(Command::SetPhotonRadius(Some(-1.0)));
    assert_eq!(*app.settings(), before);
    assert_eq!(app.epoch(), e0, "a refused value must not restart");
    let (text, is_error) = app.state.message.clone().expect("a message");
    assert!(is_error && text.contains("render.photon_radius"), "{text}");
}

#[test]
fn a_saved_scene_keeps_the_render_settings() {
    let mut app = app();
    app.apply(Command::SetIntegrator(IntegratorKind::Path));
    app.apply(Command::SetLightSamples(Some(2)));
    // Removed when dropped, even if the save or the load fails.
    let dir = tempfile::Builder::new().prefix("penumbra-render-settings-").tempdir().unwrap();
    let path = dir.path().join("saved.toml");
    app.apply(Command::SaveSceneAs(path.clone()));
    let saved = Scene::load_with(&path, &MeshCache::default()).expect("the saved scene loads");
    assert_eq!(saved.desc.render.integrator, IntegratorKind::Path);
    assert_eq!(saved.desc.render.light_samples, Some(2));
}
