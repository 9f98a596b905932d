//! Viewer screenshots start with the metadata `penumbra render` writes. The viewer does not
//! depend on the headless commands, so each writes these keys itself; this checks they agree.
#![cfg(feature = "viewer")]

use penumbra_core::{Display, MeshCache, RenderSettings, Renderer, Scene};
use penumbra_viewer::edit::Selection;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

#[test]
fn viewer_exports_start_with_the_render_commands_metadata() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scene1.toml");
    let scene = Arc::new(Scene::load_with(&path, &MeshCache::default()).unwrap());
    let s = RenderSettings { width: 16, height: 9, ..RenderSettings::from_scene(&scene) };
    let frame = Renderer::new(scene.clone(), s, 1).wait_for_spp(1, Duration::from_secs(60)).expect("a first pass");
    let viewer = penumbra_viewer::export::metadata(&scene, &s, &frame, Display::default(), &Selection::default());
    let render = penumbra_cli::metadata_for(&scene.name(), &s, frame.spp, None);
    assert!(viewer.len() > render.len(), "{viewer:?}");
    assert_eq!(viewer[..render.len()], render[..]);
}
