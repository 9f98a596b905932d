//! Headless UI tests (egui_kittest, accessibility queries only: no GPU, no display).
//!
//! The renderer refines on worker threads and requests a repaint per pass, so the harness is
//! stepped with `run_steps` / `step` (never `run`, which waits for the UI to go idle).

use egui::{Modifiers, Pos2, Role};
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use penumbra_core::image_io::{read_exr, read_exr_attributes, read_png_text};
use penumbra_viewer::app::{Options, Source, ViewerApp};
use penumbra_viewer::compare::Mode;
use penumbra_viewer::edit::{ColorParam, Param};
use penumbra_viewer::inspect::ViewMode;
use penumbra_viewer::state::Command;
use penumbra_viewer::ui::IMAGE_LABEL;
use penumbra_viewer::ui::convergence::PLOT_LABEL;
use penumbra_viewer::ui::inspect::{HISTOGRAM_LABEL, PROBE_PREFIX};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const TIMEOUT: Duration = Duration::from_secs(60);

fn options() -> Options {
    Options { threads: 2, resolution_scale: 0.15, ..Options::default() }
}

fn harness(source: Option<Source>) -> Harness<'static, ViewerApp> {
    let app = ViewerApp::new(source, options()).expect("scene loads");
    let mut h =
        // Tall enough for every control without scrolling (the layout at 1280x720 has its own test).
        Harness::builder().with_size([1280.0, 1700.0]).build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    h.run_steps(2);
    h
}

/// Steps the UI until `done` holds (the renderer works meanwhile on its own threads).
fn step_until(h: &mut Harness<'_, ViewerApp>, what: &str, done: impl Fn(&ViewerApp) -> bool) {
    let t0 = Instant::now();
    while !done(h.state()) {
        assert!(t0.elapsed() < TIMEOUT, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
        h.step();
    }
}

/// Waits until no render worker holds claimed work (paused, or at the target, nothing is
/// claimed after that), then steps the UI so the last published frame is on screen, and checks
/// that everything accumulated is shown.
fn settle_idle(h: &mut Harness<'_, ViewerApp>, what: &str) -> u32 {
    assert!(h.state().renderer().wait_idle(TIMEOUT), "{what}: the workers did not go idle");
    h.run_steps(3);
    let spp = h.state().shown_spp();
    assert_eq!(h.state().renderer().film().1, spp, "{what}: accumulated samples are not on screen");
    spp
}

/// Writes `text` to `path` with a modification time a second after the file's current one, so
/// the viewer's mtime watch sees the change however coarse the file system's clock is.
fn write_newer(path: &Path, text: &str) {
    let before = std::fs::metadata(path).and_then(|m| m.modified()).unwrap();
    std::fs::write(path, text).unwrap();
    let f = std::fs::File::options().write(true).open(path).unwrap();
    f.set_modified(before + Duration::from_secs(1)).unwrap();
}

/// Waits for a full-resolution pass of the current epoch on screen; returns its pixels.
fn settled(h: &mut Harness<'_, ViewerApp>) -> Vec<f32> {
    step_until(h, "a full pass", |a| a.shown_spp() >= 1);
    h.state().shown().unwrap().rgb.clone()
}

fn mean_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.len() as f32
}

/// A fresh folder under the system temp dir, removed when the test ends.
struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn temp_dir(name: &str) -> TempDir {
    let d = std::env::temp_dir().join(format!("penumbra-ui-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

/// Sets the slider `label` to `value` and checks the renderer restarted (epoch bumped, spp back
/// to 0 on screen) and that the new image differs from the old one.
fn check_slider_restarts(h: &mut Harness<'_, ViewerApp>, label: &str, value: f64) {
    let before = settled(h);
    let epoch = h.state().epoch();
    h.get_by_role_and_label(Role::Slider, label).set_value_accesskit(value);
    h.step();
    assert!(h.state().epoch() > epoch, "{label}: epoch did not bump");
    assert_eq!(h.state().shown_spp(), 0, "{label}: spp did not go back to 0");
    let after = settled(h);
    let d = mean_abs_diff(&before, &after);
    assert!(d > 1e-4, "{label}: image did not change (mean abs diff {d})");
    assert!(after.iter().all(|c| c.is_finite()), "{label}: non-finite pixels");
}

#[test]
fn every_scene1_slider_restarts_and_changes_the_image() {
    let mut h = harness(None);
    for (label, value) in [
        ("Aperture", 0.5),
        ("Focus distance", 2.0),
        ("Gloss N", 3.0),
        ("Translucency N", 3.0),
        ("Light x", 8.0),
        ("Light y", 2.5),
        ("Light z", -6.0),
        ("Light radius", 4.0),
        ("Light power", 3000.0),
        ("IOR", 2.2),
        ("f-number", 1.0),
        ("Aperture blades", 5.0),
        ("Blade rotation", 30.0),
        ("Light samples per hit", 1.0),
    ] {
        check_slider_restarts(&mut h, label, value);
    }
    assert_eq!(h.state().settings().light_samples, 1, "the slider sets render.light_samples");
}

#[test]
fn shutter_slider_restarts_on_a_moving_scene() {
    let mut h = harness(Some(Source::Builtin(5)));
    assert!(h.state().scene().name().contains("motion"));
    check_slider_restarts(&mut h, "Shutter", 0.1);
}

#[test]
fn sliders_at_their_extremes_render_finite_images() {
    let mut h = harness(None);
    for label in ["Aperture", "Focus distance", "Gloss N", "Translucency N", "Light y", "Light radius"] {
        for value in [-1e9, 1e9] {
            h.get_by_role_and_label(Role::Slider, label).set_value_accesskit(value);
            h.step();
            let rgb = settled(&mut h);
            assert!(rgb.iter().all(|c| c.is_finite() && *c >= 0.0), "{label}={value}: bad pixels");
        }
    }
}

#[test]
fn display_only_changes_do_not_restart() {
    let mut h = harness(None);
    settled(&mut h);
    step_until(&mut h, "2 spp", |a| a.shown_spp() >= 2);
    let epoch = h.state().epoch();
    let spp = h.state().shown_spp();
    h.get_by_role_and_label(Role::Slider, "Exposure").set_value_accesskit(2.0);
    h.step();
    assert_eq!(h.state().state.display.exposure, 2.0);
    h.get_by_label("Reinhard tonemap").click();
    h.step();
    assert_eq!(h.state().state.display.tonemap, penumbra_core::ToneMap::Reinhard);
    assert_eq!(h.state().epoch(), epoch, "a display change restarted the render");
    assert!(h.state().shown_spp() >= spp, "accumulation was lost");
}

/// Clicks image point (u, v) ∈ [0, 1]² of the image widget.
fn click_image(h: &mut Harness<'_, ViewerApp>, u: f32, v: f32) {
    let r = h.get_by_label(IMAGE_LABEL).rect();
    let p = Pos2::new(r.min.x + u * r.width(), r.min.y + v * r.height());
    h.event(egui::Event::PointerMoved(p));
    for pressed in [true, false] {
        h.event(egui::Event::PointerButton {
            pos: p,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Modifiers::default(),
        });
    }
    h.step();
}

#[test]
fn click_on_the_image_focuses_on_the_hit_depth() {
    let mut h = harness(None);
    settled(&mut h);
    // scene1: camera at (0, 1.3, 6.5) looking at (0, 0.9, 0); the image centre's ray is the view
    // axis and hits the unit sphere at (0, 1, 0): solve |o + t d - c|² = 1 with t the depth.
    let o = glam::Vec3::new(0.0, 1.3, 6.5);
    let d = (glam::Vec3::new(0.0, 0.9, 0.0) - o).normalize();
    let oc = o - glam::Vec3::new(0.0, 1.0, 0.0);
    let b = oc.dot(d);
    let expected = -b - (b * b - (oc.length_squared() - 1.0)).sqrt();
    let epoch = h.state().epoch();
    click_image(&mut h, 0.5, 0.5);
    let focus = h.state().scene().camera.focus_distance;
    assert!((focus - expected).abs() < 2e-3, "focus {focus}, expected {expected}");
    assert!(h.state().epoch() > epoch, "focusing did not restart");

    // Lower in the image, the ray hits the ground plane y = 0: depth = t·(d·forward).
    let cam = h.state().scene().camera;
    let s = *h.state().settings();
    let (u, v) = (0.5, 0.95);
    let dir = cam.pinhole_dir(u * s.width as f32, v * s.height as f32, s.width, s.height).normalize();
    let t = -cam.position.y / dir.y;
    let expected = t * dir.dot(cam.forward);
    click_image(&mut h, u, v);
    let focus = h.state().scene().camera.focus_distance;
    assert!((focus - expected).abs() < 2e-2 * expected, "ground focus {focus}, expected {expected}");
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

fn get<'a>(meta: &'a [(String, String)], key: &str) -> &'a str {
    meta.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str()).unwrap_or_else(|| panic!("no {key} in {meta:?}"))
}

fn exported(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    v.sort();
    v
}

#[test]
fn export_writes_png_and_exr_with_metadata() {
    let mut h = harness(None);
    let dir = temp_dir("export");
    h.state_mut().state.export_dir = dir.display().to_string();
    settled(&mut h);
    h.get_by_role_and_label(Role::Button, "Pause").click();
    h.step();
    // Passes in flight when pausing still land; wait for them, so the frame stays put.
    settle_idle(&mut h, "pause before export");
    let frame = h.state().shown().unwrap().clone();
    h.get_by_label("Export PNG + EXR (Ctrl+S)").click();
    h.step();
    step_until(&mut h, "the export", |a| a.exports_running() == 0);
    let pngs = exported(&dir, "png");
    let exrs = exported(&dir, "exr");
    assert_eq!((pngs.len(), exrs.len()), (1, 1), "{:?}", h.state().state.message);
    assert_eq!(png_size(&pngs[0]), (frame.width, frame.height));
    let meta = read_png_text(&pngs[0]).unwrap();
    assert_eq!(get(&meta, "penumbra.spp"), frame.spp.to_string());
    assert_eq!(get(&meta, "penumbra.seed"), "0");
    assert!(get(&meta, "penumbra.scene").starts_with("scene1"));
    for key in ["aperture_radius", "focus_distance", "gloss_n", "translucency_n", "light_x", "light_y", "light_z"] {
        get(&meta, &format!("penumbra.{key}"));
    }
    assert_eq!(get(&meta, "penumbra.light_radius"), "1.2");
    assert_eq!(get(&meta, "penumbra.tonemap"), "clamp");
    let exr = read_exr(&exrs[0]).unwrap();
    assert_eq!((exr.width, exr.height), (frame.width, frame.height));
    assert_eq!(exr.rgb, frame.rgb, "the EXR is not the displayed frame");
    let attrs = read_exr_attributes(&exrs[0]).unwrap();
    assert!(attrs.iter().any(|(k, v)| k.contains("penumbra.spp") && v.contains(&frame.spp.to_string())), "{attrs:?}");
    // No temporary files left behind by the atomic writes.
    assert_eq!(std::fs::read_dir(&*dir).unwrap().count(), 2);

    // The shortcut exports too.
    let dir2 = temp_dir("export-shortcut");
    h.state_mut().state.export_dir = dir2.display().to_string();
    h.key_press_modifiers(Modifiers::COMMAND, egui::Key::S);
    h.step();
    step_until(&mut h, "the export", |a| a.exports_running() == 0);
    assert_eq!(exported(&dir2, "png").len(), 1, "{:?}", h.state().state.message);
    assert_eq!(exported(&dir2, "exr").len(), 1);
}

#[test]
fn save_scene_as_round_trips() {
    let mut h = harness(None);
    let dir = temp_dir("save");
    h.get_by_role_and_label(Role::Slider, "Aperture").set_value_accesskit(0.3);
    h.step();
    let path = dir.join("edited.toml");
    h.state_mut().state.save_path = path.display().to_string();
    h.get_by_role_and_label(Role::Button, "Save scene as").click();
    h.step();
    let back = penumbra_core::Scene::load(&path).unwrap();
    assert_eq!(back.desc, h.state().scene().desc);
    assert_eq!(back.camera.aperture_radius, 0.3);
}

#[test]
fn pause_resume_and_target_spp() {
    let mut h = harness(None);
    h.get_by_role_and_label(Role::Slider, "Target spp").set_value_accesskit(2.0);
    h.step();
    // Passes already handed out when the target drops still land, and how many there are is
    // up to the scheduler; after a restart every pass is claimed under the target, which is
    // then met exactly.
    let epoch = h.state().epoch();
    h.get_by_role_and_label(Role::Slider, "Aperture").set_value_accesskit(0.2);
    h.step();
    assert!(h.state().epoch() > epoch, "the aperture did not restart the renderer");
    step_until(&mut h, "the target", |a| a.finished() && a.shown_spp() >= 2);
    let spp = settle_idle(&mut h, "the target");
    // At the target nothing is claimed: still idle, and the same frame, after more UI frames.
    h.run_steps(3);
    assert!(h.state().renderer().wait_idle(Duration::ZERO), "work was claimed after the target");
    assert_eq!(h.state().shown_spp(), spp, "refinement went on after the target");
    assert_eq!(spp, 2, "{spp} spp for a target of 2");
    h.get_by_role_and_label(Role::Slider, "Target spp").set_value_accesskit(0.0);
    h.step();
    h.get_by_role_and_label(Role::Button, "Pause").click();
    h.step();
    assert!(h.state().state.paused);
    assert!(h.state().renderer().paused(), "the renderer was not paused");
    let spp = h.state().shown_spp();
    // At most the passes in flight when pausing complete.
    let paused_spp = settle_idle(&mut h, "pause");
    h.run_steps(3);
    assert!(h.state().renderer().wait_idle(Duration::ZERO), "work was claimed while paused");
    assert_eq!(h.state().shown_spp(), paused_spp, "refinement continued while paused (from {spp})");
    h.get_by_role_and_label(Role::Button, "Resume").click();
    h.step();
    step_until(&mut h, "refinement after resume", |a| a.shown_spp() > paused_spp);
}

#[test]
fn reload_on_change_keeps_the_last_good_scene() {
    let dir = temp_dir("reload");
    let path = dir.join("scene.toml");
    let text = penumbra_viewer::scenes::BUILTIN[0].toml;
    std::fs::write(&path, text).unwrap();
    let mut h = harness(Some(Source::File(path.clone())));
    settled(&mut h);
    let epoch = h.state().epoch();
    write_newer(&path, "[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, -1]\nbogus = 1\n");
    step_until(&mut h, "the reload error", |a| a.state.scene_error.is_some());
    let err = h.state().state.scene_error.clone().unwrap();
    assert!(err.contains("bogus"), "{err}");
    assert_eq!(h.state().epoch(), epoch, "an invalid file replaced the scene");
    assert!(h.state().scene().name().starts_with("scene1"));
    write_newer(&path, &text.replace("aperture_radius = 0.12", "aperture_radius = 0.3"));
    step_until(&mut h, "the reload", |a| a.epoch() > epoch);
    assert!(h.state().state.scene_error.is_none());
    assert_eq!(h.state().scene().camera.aperture_radius, 0.3);
}

#[test]
fn scene_menu_lists_and_opens_every_assets_scene() {
    let mut h = harness(None);
    for (i, b) in penumbra_viewer::scenes::BUILTIN.iter().enumerate() {
        if h.query_by_label(b.file).is_none() {
            h.get_by_label("Scene").click();
            h.run_steps(3);
        }
        h.get_by_label(b.file).click();
        h.run_steps(2);
        assert_eq!(*h.state().source(), Source::Builtin(i));
    }
}

#[test]
fn camera_controls_restart_and_reset() {
    let mut h = harness(None);
    settled(&mut h);
    let home = h.state().scene().desc.camera.clone();
    let r = h.get_by_label(IMAGE_LABEL).rect();
    let epoch = h.state().epoch();
    // Drag: orbit.
    let p0 = r.center();
    h.event(egui::Event::PointerMoved(p0));
    h.event(egui::Event::PointerButton {
        pos: p0,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: Modifiers::default(),
    });
    for k in 1..=5 {
        h.event(egui::Event::PointerMoved(p0 + egui::vec2(20.0 * k as f32, 0.0)));
    }
    h.event(egui::Event::PointerButton {
        pos: p0 + egui::vec2(100.0, 0.0),
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: Modifiers::default(),
    });
    h.step();
    assert!(h.state().epoch() > epoch);
    assert_ne!(h.state().scene().desc.camera.position, home.position, "drag did not orbit");
    assert_eq!(h.state().scene().desc.camera.focus_distance, home.focus_distance, "a drag must not focus");
    // Scroll: zoom.
    let before = h.state().scene().desc.camera.position;
    h.event(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, 50.0),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Wheel,
        modifiers: Modifiers::default(),
    });
    h.run_steps(10);
    assert_ne!(h.state().scene().desc.camera.position, before, "scroll did not zoom");
    h.get_by_role_and_label(Role::Button, "Reset camera").click();
    h.step();
    assert_eq!(h.state().scene().desc.camera, home);
}

#[test]
fn tiny_and_huge_windows_stay_responsive() {
    let mut h = harness(None);
    for size in [[1.0, 1.0], [40.0, 30.0], [5000.0, 3000.0], [1100.0, 700.0]] {
        h.set_size(egui::vec2(size[0], size[1]));
        let t0 = Instant::now();
        h.run_steps(5);
        assert!(t0.elapsed() < Duration::from_secs(5), "{size:?}: UI frames took {:?}", t0.elapsed());
    }
    let rgb = settled(&mut h);
    assert!(rgb.iter().all(|c| c.is_finite()));
}

#[derive(Debug)]
struct Dropped(PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

#[test]
fn dropping_a_scene_file_opens_it_and_file_open_too() {
    let dir = temp_dir("drop");
    let path = dir.join("dropped.toml");
    std::fs::write(&path, penumbra_viewer::scenes::BUILTIN[1].toml).unwrap();
    let mut h = harness(None);
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(path.clone())));
    h.step();
    assert_eq!(*h.state().source(), Source::File(path.clone()));
    assert!(h.state().scene().name().starts_with("scene2"));

    // A dropped file that is not a scene is refused with a message.
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(dir.join("notes.txt"))));
    h.step();
    assert_eq!(*h.state().source(), Source::File(path));

    // File > Open… with a typed path.
    let other = dir.join("typed.toml");
    std::fs::write(&other, penumbra_viewer::scenes::BUILTIN[5].toml).unwrap();
    h.get_by_label("File").click();
    h.run_steps(3);
    h.get_by_label("Open…").click();
    h.run_steps(3);
    h.state_mut().state.open_path = other.display().to_string();
    h.get_by_role_and_label(Role::Button, "Open").click();
    h.run_steps(2);
    assert_eq!(*h.state().source(), Source::File(other));
    assert!(h.state().scene().name().contains("motion"));
}

#[test]
fn an_invalid_file_at_start_shows_its_error_and_loads_once_fixed() {
    let dir = temp_dir("start-invalid");
    let path = dir.join("broken.toml");
    std::fs::write(&path, "this is not toml [").unwrap();
    let mut h = harness(Some(Source::File(path.clone())));
    assert!(h.state().state.scene_error.is_some());
    assert!(h.state().scene().name().starts_with("scene1"), "the default scene is shown");
    write_newer(&path, penumbra_viewer::scenes::BUILTIN[1].toml);
    step_until(&mut h, "the fixed file", |a| a.scene().name().starts_with("scene2"));
    assert!(h.state().state.scene_error.is_none());
    assert!(ViewerApp::new(Some(Source::File(dir.join("missing.toml"))), options()).is_err());
}

#[test]
fn big_frames_are_tonemapped_off_the_ui_thread() {
    // 960x540 is above the synchronous tonemapping limit.
    let app = ViewerApp::new(None, Options { resolution_scale: 1.5, ..options() }).unwrap();
    let mut h =
        // Tall enough for every control without scrolling (the layout at 1280x720 has its own test).
        Harness::builder().with_size([1280.0, 1700.0]).build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    assert_eq!((h.state().settings().width, h.state().settings().height), (960, 540));
    step_until(&mut h, "the coarse preview", |a| a.shown().is_some());
    let shown = h.state().shown().unwrap().clone();
    assert_eq!(shown.epoch, h.state().epoch());
    assert_eq!((shown.width, shown.height), (960, 540));
    h.get_by_role_and_label(Role::Slider, "Exposure").set_value_accesskit(-1.0);
    h.step();
    step_until(&mut h, "the re-tonemapped frame", |a| a.shown_display().exposure == -1.0);
    // A restart while a job may be in flight: the stale result is dropped, never shown.
    h.get_by_role_and_label(Role::Slider, "Aperture").set_value_accesskit(0.3);
    h.step();
    let epoch = h.state().epoch();
    step_until(&mut h, "a frame of the new epoch", |a| a.shown().is_some());
    assert_eq!(h.state().shown().unwrap().epoch, epoch);
}

/// A harness whose renderer stops at exactly `spp` (the target is set, then a restart makes
/// every pass claimed under it), settled there.
fn harness_at(source: Option<Source>, spp: u32) -> Harness<'static, ViewerApp> {
    let mut h = harness(source);
    h.state_mut().state.target_spp = spp;
    h.state_mut().apply(Command::UpdateTarget);
    let a = h.state().scene().camera.aperture_radius;
    h.state_mut().apply(Command::Set(Param::Aperture, a + 0.01));
    step_until(&mut h, "the target", |a| a.finished() && a.shown_spp() >= spp);
    assert_eq!(settle_idle(&mut h, "the target"), spp);
    h
}

/// Moves the pointer over image point (u, v) ∈ [0, 1]² (no click: a click also focuses).
fn hover_image(h: &mut Harness<'_, ViewerApp>, u: f32, v: f32) {
    let r = h.get_by_label(IMAGE_LABEL).rect();
    h.event(egui::Event::PointerMoved(Pos2::new(r.min.x + u * r.width(), r.min.y + v * r.height())));
    h.run_steps(2);
}

#[test]
fn pixel_inspector_reports_the_film_under_the_cursor() {
    let mut h = harness_at(None, 8);
    hover_image(&mut h, 0.3, 0.6);
    let (_, _, film) = h.state().renderer().film();
    let (x, y) = h.state().state.probe.expect("the click set the probe");
    let s = h.state().settings();
    assert_eq!((x, y), ((0.3 * s.width as f32) as u32, (0.6 * s.height as f32) as u32));
    let i = (y * film.width + x) as usize;
    let m = film.mean(i);
    let node = h.get_by_label_contains(PROBE_PREFIX);
    let text = node.accesskit_node().label().filter(|l| !l.is_empty()).or_else(|| node.value()).unwrap_or_default();
    let expected = format!("pixel ({x}, {y}): RGB {:.4} {:.4} {:.4}", m.x, m.y, m.z);
    assert!(text.starts_with(&expected), "inspector shows {text:?}, the film has {expected:?}");
    assert!(text.contains(&format!("{} spp", film.count[i])), "{text}");
}

#[test]
fn inspect_views_redraw_without_restarting() {
    let mut h = harness_at(None, 4);
    let epoch = h.state().epoch();
    h.get_by_label(HISTOGRAM_LABEL);
    for mode in ViewMode::ALL.into_iter().rev() {
        h.get_by_label(mode.label()).click();
        h.run_steps(2);
        assert_eq!(h.state().shown_look().view, mode, "{mode:?} is not on screen");
    }
    assert_eq!(h.state().epoch(), epoch, "changing the view restarted the render");
    assert_eq!(h.state().shown_spp(), 4);
}

#[test]
fn convergence_panel_plots_estimated_and_true_error() {
    let mut h = harness_at(None, 4);
    h.get_by_label(PLOT_LABEL);
    let dir = temp_dir("reference");
    let f = h.state().shown().unwrap().clone();
    let path = dir.join("ref.exr");
    penumbra_core::image_io::write_exr(&path, f.width, f.height, &f.rgb, &[]).unwrap();
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Load reference…").click();
    h.run_steps(2);
    h.state_mut().state.reference_path = path.display().to_string();
    h.get_by_role_and_label(Role::Button, "Load").click();
    step_until(&mut h, "the reference, read off the UI thread", |a| {
        a.state.message.as_ref().is_some_and(|(m, _)| m.starts_with("reference ref.exr"))
    });
    h.run_steps(2);
    assert!(h.query_by_label_contains("true, against ref.exr").is_some(), "{:?}", h.state().state.message);
    h.state_mut().state.target_spp = 32;
    h.state_mut().apply(Command::UpdateTarget);
    step_until(&mut h, "32 spp", |a| a.finished() && a.shown_spp() >= 32);
    settle_idle(&mut h, "32 spp");
    let hist = h.state().history();
    let last = *hist.points.last().unwrap();
    assert_eq!(last.spp, 32);
    let shown = h.state().shown().unwrap();
    let expected = penumbra_core::metrics::compare(&shown.rgb, &f.rgb, None).rel_rmse;
    assert_eq!(last.true_error, Some(expected), "true error of the last frame");
    assert!(expected > 0.0 && last.estimated == shown.rel_error);
    for p in &hist.points {
        assert_eq!(p.true_error.is_some(), p.spp > 4, "only frames after the reference was loaded have a true error");
    }
    let b = hist.slope().expect("a slope from 8, 16, 24, 32 spp");
    assert!(b < 0.0, "the error falls with time (slope {b})");
    // A restart starts a new curve; a reference of another size is refused by name.
    h.state_mut().apply(Command::Set(Param::Aperture, 0.3));
    assert!(h.state().history().points.is_empty());
    let small = dir.join("small.exr");
    penumbra_core::image_io::write_exr(&small, 2, 2, &[0.5; 12], &[]).unwrap();
    h.state_mut().apply(Command::LoadReference(small));
    step_until(&mut h, "the small reference", |a| {
        a.state.message.as_ref().is_some_and(|(m, _)| m.starts_with("reference small.exr"))
    });
    step_until(&mut h, "a frame", |a| !a.history().points.is_empty());
    h.run_steps(2);
    assert!(h.query_by_label_contains("small.exr is 2x2, not the render's size").is_some());
    h.state_mut().apply(Command::LoadReference(dir.join("missing.exr")));
    step_until(&mut h, "the missing reference's error", |a| a.state.message.as_ref().is_some_and(|(_, e)| *e));
    let (m, is_error) = h.state().state.message.clone().unwrap();
    assert!(is_error && m.contains("missing.exr"), "{m}");
}

/// The image on screen, recomposed from the frame and look on screen (the texture itself lives
/// on the GPU; `compose` is what filled it).
fn on_screen(h: &Harness<'_, ViewerApp>) -> Vec<u8> {
    let a = h.state();
    penumbra_viewer::look::compose(a.shown().unwrap(), &a.shown_look()).as_raw().to_vec()
}

#[test]
fn ab_snapshot_then_edit_flip_split_and_difference() {
    let mut h = harness_at(None, 8);
    h.get_by_label("Keep as A").click();
    h.run_steps(2);
    let a = h.state().state.slots[0].clone().expect("A kept").frame;
    h.state_mut().apply(Command::Set(Param::LightX, 6.0));
    step_until(&mut h, "B at the target", |a| a.finished() && a.shown_spp() >= 8);
    settle_idle(&mut h, "B");
    let b = h.state().shown().unwrap().clone();
    let differ: Vec<bool> = a.rgb.chunks(3).zip(b.rgb.chunks(3)).map(|(x, y)| x != y).collect();
    assert!(differ.iter().any(|&d| d), "A == B after moving the light");

    h.get_by_label("Difference").click();
    h.run_steps(2);
    let rgba = on_screen(&h);
    for (i, (p, &d)) in rgba.chunks(4).zip(&differ).enumerate() {
        assert_eq!(p[..3] != [0, 0, 0], d, "pixel {i}: difference view {:?}, A and B differ: {d}", &p[..3]);
    }

    h.get_by_label("Flip").click();
    h.run_steps(2);
    let look = h.state().shown_look();
    let view_a = penumbra_viewer::inspect::view_rgba(&a, look.view, look.display);
    assert_eq!(on_screen(&h), view_a, "flip shows A first");
    h.key_press(egui::Key::Space);
    h.run_steps(2);
    assert_eq!(on_screen(&h), penumbra_viewer::inspect::view_rgba(&b, look.view, look.display), "space flips to B");

    // Split: a drag that starts on the line moves it (and does not orbit the camera).
    h.get_by_label("Split").click();
    h.run_steps(2);
    let epoch = h.state().epoch();
    let r = h.get_by_label(IMAGE_LABEL).rect();
    let y = r.center().y;
    let (from, to) = (Pos2::new(r.center().x, y), Pos2::new(r.min.x + 0.25 * r.width(), y));
    h.event(egui::Event::PointerMoved(from));
    h.event(egui::Event::PointerButton {
        pos: from,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: Modifiers::default(),
    });
    h.step();
    for k in 1..=5 {
        h.event(egui::Event::PointerMoved(from + (to - from) * (k as f32 / 5.0)));
        h.step();
    }
    h.event(egui::Event::PointerButton {
        pos: to,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: Modifiers::default(),
    });
    h.run_steps(2);
    let Mode::Split(at) = h.state().state.compare else { panic!("not split") };
    assert!((at - 0.25).abs() < 0.02, "split at {at}");
    assert_eq!(h.state().epoch(), epoch, "dragging the split line moved the camera");
    let w = b.width as usize;
    let cut = (at * w as f32).round() as usize;
    let shown = on_screen(&h);
    let va = penumbra_viewer::inspect::view_rgba(&a, look.view, look.display);
    let vb = penumbra_viewer::inspect::view_rgba(&b, look.view, look.display);
    for (row, ((s, ra), rb)) in shown.chunks(4 * w).zip(va.chunks(4 * w)).zip(vb.chunks(4 * w)).enumerate() {
        assert_eq!(&s[..4 * cut], &ra[..4 * cut], "row {row}: left of the line is A");
        assert_eq!(&s[4 * cut..], &rb[4 * cut..], "row {row}: right of the line is B");
    }
    // Keeping B too lists the settings that differ.
    h.get_by_label("Keep as B").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("Settings that differ (").is_some());
    let d = penumbra_viewer::compare::differing_settings(
        &h.state().state.slots[0].as_ref().unwrap().meta,
        &h.state().state.slots[1].as_ref().unwrap().meta,
    );
    assert!(d.iter().any(|(k, _, _)| k == "penumbra.light_x"), "{d:?}");
}

#[test]
fn undo_and_redo_restore_the_scene_description_exactly() {
    let mut h = harness(None);
    settled(&mut h);
    let (d0, r0) = (h.state().scene().desc.clone(), h.state().render_desc().clone());
    h.get_by_role_and_label(Role::Slider, "Light x").set_value_accesskit(7.0);
    h.step();
    let d1 = h.state().scene().desc.clone();
    assert_ne!(d1, d0);
    h.state_mut().apply(Command::SetColor(ColorParam::Diffuse, [0.1, 0.9, 0.2]));
    h.state_mut().apply(Command::SetIntegrator(penumbra_core::IntegratorKind::Path));
    let (d2, r2) = (h.state().scene().desc.clone(), h.state().render_desc().clone());
    assert_ne!(d2, d1);
    assert_ne!(r2, r0);
    // Undo walks back one edit at a time (the integrator, the colour, the light), each a restart.
    let mut expect = vec![(d2.clone(), r0.clone()), (d1.clone(), r0.clone()), (d0.clone(), r0.clone())];
    for (k, (d, r)) in expect.drain(..).enumerate() {
        let epoch = h.state().epoch();
        h.key_press_modifiers(Modifiers::COMMAND, egui::Key::Z);
        h.run_steps(2);
        assert_eq!(h.state().scene().desc, d, "undo {k}: scene description");
        assert_eq!(*h.state().render_desc(), r, "undo {k}: [render]");
        assert!(h.state().epoch() > epoch, "undo {k} did not restart");
    }
    h.key_press_modifiers(Modifiers::COMMAND, egui::Key::Z);
    h.run_steps(2);
    assert_eq!(h.state().scene().desc, d0, "nothing left to undo");
    for _ in 0..3 {
        h.key_press_modifiers(Modifiers::COMMAND | Modifiers::SHIFT, egui::Key::Z);
        h.run_steps(2);
    }
    assert_eq!((&h.state().scene().desc, h.state().render_desc()), (&d2, &r2), "redo returns to the last edit");
    assert_eq!(h.state().settings().integrator, penumbra_core::IntegratorKind::Path);
    let rgb = settled(&mut h);
    assert!(rgb.iter().all(|c| c.is_finite()));
}

#[test]
fn camera_bookmarks_recall_and_are_saved_with_the_scene() {
    let mut h = harness(None);
    let home = h.state().scene().desc.camera.clone();
    h.state_mut().state.bookmark_name = "front".into();
    h.run_steps(1);
    h.get_by_role_and_label(Role::Button, "Save view").click();
    h.run_steps(2);
    assert_eq!(h.state().bookmarks().len(), 1);
    h.state_mut().apply(Command::Orbit(0.8, 0.2));
    assert_ne!(h.state().scene().desc.camera, home);
    h.run_steps(1);
    let epoch = h.state().epoch();
    h.get_by_role_and_label(Role::Button, "View front").click();
    h.run_steps(2);
    assert_eq!(h.state().scene().desc.camera, home, "the bookmark restores the camera");
    assert!(h.state().epoch() > epoch);
    let dir = temp_dir("bookmarks");
    let path = dir.join("with-bookmarks.toml");
    h.state_mut().apply(Command::SaveSceneAs(path.clone()));
    let saved = penumbra_core::Scene::load(&path).unwrap();
    assert_eq!(saved.desc.bookmarks.len(), 1);
    assert_eq!(saved.desc.bookmarks[0].name, "front");
    assert_eq!(saved.desc.bookmarks[0].camera, home);
    // Opening the saved file lists its bookmarks; deleting one is an edit undo brings back.
    h.state_mut().apply(Command::Open(path));
    assert_eq!(h.state().bookmarks().len(), 1);
    h.run_steps(1);
    h.get_by_role_and_label(Role::Button, "Delete front").click();
    h.run_steps(2);
    assert!(h.state().bookmarks().is_empty());
    h.state_mut().apply(Command::Undo);
    assert_eq!(h.state().bookmarks().len(), 1);
}

/// Drags with the primary button from image point `a` to `b` (fractions of the image).
fn drag_image(h: &mut Harness<'_, ViewerApp>, a: (f32, f32), b: (f32, f32)) {
    let r = h.get_by_label(IMAGE_LABEL).rect();
    let at = |(u, v): (f32, f32)| Pos2::new(r.min.x + u * r.width(), r.min.y + v * r.height());
    let (from, to) = (at(a), at(b));
    h.event(egui::Event::PointerMoved(from));
    h.event(egui::Event::PointerButton {
        pos: from,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: Modifiers::default(),
    });
    h.step();
    for k in 1..=5 {
        h.event(egui::Event::PointerMoved(from + (to - from) * (k as f32 / 5.0)));
        h.step();
    }
    h.event(egui::Event::PointerButton {
        pos: to,
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: Modifiers::default(),
    });
    h.run_steps(2);
}

#[test]
fn a_drawn_region_refines_only_inside_and_clearing_resumes_the_frame() {
    let mut h = harness_at(None, 4);
    let (_, _, before) = h.state().renderer().film();
    let epoch = h.state().epoch();
    h.get_by_label("Draw region").click();
    h.run_steps(1);
    drag_image(&mut h, (0.2, 0.3), (0.6, 0.7));
    assert_eq!(h.state().epoch(), epoch, "drawing a region moved the camera");
    let region = h.state().renderer().region().expect("the drag set a region");
    let s = *h.state().settings();
    let px = |f: f32, n: u32| (f * n as f32) as u32;
    assert_eq!((region.x0, region.y0), (px(0.2, s.width), px(0.3, s.height)));
    assert_eq!((region.x0 + region.w - 1, region.y0 + region.h - 1), (px(0.6, s.width), px(0.7, s.height)));
    h.state_mut().state.target_spp = 12;
    h.state_mut().apply(Command::UpdateTarget);
    step_until(&mut h, "the region at 12 spp", |a| a.finished() && a.shown_spp() >= 12);
    settle_idle(&mut h, "the region");
    let (_, _, film) = h.state().renderer().film();
    for y in 0..s.height {
        for x in 0..s.width {
            let i = (y * s.width + x) as usize;
            if region.contains(x, y) {
                assert_eq!(film.count[i], 12, "({x}, {y}) inside");
            } else {
                assert_eq!(
                    (film.sum[i], film.count[i]),
                    (before.sum[i], before.count[i]),
                    "({x}, {y}) outside changed"
                );
            }
        }
    }
    // The samples view shows the two counts.
    assert_eq!(penumbra_viewer::inspect::sample_range(h.state().shown().unwrap()), (4, 12));
    h.get_by_label("Clear region").click();
    h.run_steps(1);
    assert!(h.state().renderer().region().is_none());
    step_until(&mut h, "the whole frame at 12 spp", |a| a.shown().is_some_and(|f| f.count.iter().all(|&n| n == 12)));
    settle_idle(&mut h, "the whole frame");
    let (_, _, film) = h.state().renderer().film();
    let (direct, _) = penumbra_core::render_range(h.state().scene(), &s, 0..12, 1, None);
    assert!(film == direct, "the image after a region and its catch-up differs from samples 0..12 rendered at once");
}

#[test]
fn heavy_scenes_build_off_the_ui_thread_and_newer_edits_supersede() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models/crates.toml");
    let mut h = harness(None);
    h.state_mut().apply(Command::Open(path.clone()));
    // The model loads on the helper thread; the default scene stays on screen meanwhile.
    step_until(&mut h, "the crates scene", |a| *a.source() == Source::File(path.clone()));
    settled(&mut h);
    let (epoch, d0) = (h.state().epoch(), h.state().scene().desc.clone());
    // Two edits before the UI polls: the second applies on top of the first and supersedes
    // its build, so only one scene is installed.
    h.state_mut().apply(Command::Set(Param::Aperture, 0.2));
    h.state_mut().apply(Command::Set(Param::FocusDistance, 3.0));
    assert_eq!(h.state().epoch(), epoch, "a heavy edit restarted before its scene was built");
    assert!(h.state().shown().is_some(), "the last frame left the screen during the build");
    step_until(&mut h, "the edited scene", |a| a.epoch() > epoch);
    h.run_steps(2);
    assert_eq!(h.state().epoch(), epoch + 1, "the superseded build was installed too");
    let c = &h.state().scene().desc.camera;
    assert_eq!((c.aperture_radius, c.focus_distance), (Some(0.2), Some(3.0)));
    let rgb = settled(&mut h);
    assert!(rgb.iter().all(|c| c.is_finite()));
    // Undo and redo build off the UI thread too, and restore the descriptions exactly.
    let (builds, d1) = (h.state().metrics.ui_thread_builds, h.state().scene().desc.clone());
    let epoch = h.state().epoch();
    h.state_mut().apply(Command::Undo);
    assert_eq!(h.state().epoch(), epoch, "the undo built its scene on the UI thread");
    assert!(h.state().shown().is_some(), "the last frame left the screen during the undo's build");
    step_until(&mut h, "the undone scene", |a| a.epoch() > epoch);
    assert_eq!(h.state().scene().desc, d0, "undo restores the scene before both edits");
    let epoch = h.state().epoch();
    h.state_mut().apply(Command::Redo);
    step_until(&mut h, "the redone scene", |a| a.epoch() > epoch);
    assert_eq!(h.state().scene().desc, d1, "redo restores the edited scene");
    // An undo during the redo's build supersedes it: back to d0, and the redo stays redoable.
    let epoch = h.state().epoch();
    h.state_mut().apply(Command::Undo);
    h.state_mut().apply(Command::Redo);
    h.state_mut().apply(Command::Undo);
    step_until(&mut h, "the last undo", |a| a.epoch() > epoch && a.scene().desc == d0);
    h.run_steps(3);
    assert_eq!(h.state().scene().desc, d0);
    assert_eq!(h.state().metrics.ui_thread_builds, builds, "a model scene was built on the UI thread");
}

#[test]
fn an_undo_during_an_edits_build_undoes_that_edit() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models/crates.toml");
    let mut h = harness(Some(Source::File(path)));
    settled(&mut h);
    h.state_mut().apply(Command::Set(Param::Aperture, 0.2));
    step_until(&mut h, "the first edit", |a| a.scene().desc.camera.aperture_radius == Some(0.2));
    let (d1, epoch) = (h.state().scene().desc.clone(), h.state().epoch());
    h.state_mut().apply(Command::Set(Param::FocusDistance, 3.0));
    // Still building: the undo cancels it (the scene on screen is d1 already: no build, no restart).
    h.state_mut().apply(Command::Undo);
    h.run_steps(2);
    assert_eq!(h.state().scene().desc, d1);
    assert_eq!(h.state().epoch(), epoch, "undoing a pending edit rebuilt the scene");
    // Redo gets the cancelled edit back.
    h.state_mut().apply(Command::Redo);
    step_until(&mut h, "the redone edit", |a| a.epoch() > epoch);
    assert_eq!(h.state().scene().desc.camera.focus_distance, Some(3.0));
    assert_eq!(h.state().scene().desc.camera.aperture_radius, Some(0.2));
    // A redo while an edit builds has nothing to redo (the edit cleared the stack): it lets the
    // edit land.
    let epoch = h.state().epoch();
    h.state_mut().apply(Command::Set(Param::Aperture, 0.3));
    h.state_mut().apply(Command::Redo);
    step_until(&mut h, "the edit after the redo", |a| a.epoch() > epoch);
    assert_eq!(h.state().scene().desc.camera.aperture_radius, Some(0.3));
}

#[test]
fn a_changed_model_scene_reloads_off_the_ui_thread() {
    let dir = temp_dir("reload-heavy");
    let path = dir.join("scene.toml");
    let obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models/crate.obj").canonicalize().unwrap();
    let text = format!(
        "{}\n[[objects]]\ntype = \"mesh\"\nfile = \"{}\"\nscale = 0.3\n",
        penumbra_viewer::scenes::BUILTIN[0].toml,
        obj.display()
    );
    std::fs::write(&path, &text).unwrap();
    let mut h = harness(Some(Source::File(path.clone())));
    settled(&mut h);
    let (epoch, builds) = (h.state().epoch(), h.state().metrics.ui_thread_builds);
    write_newer(&path, &text.replace("scale = 0.3", "scale = 0.5"));
    step_until(&mut h, "the reload", |a| a.epoch() > epoch);
    assert_eq!(h.state().metrics.ui_thread_builds, builds, "the reload built on the UI thread");
    assert!(h.state().scene().desc.objects.iter().any(|o| format!("{o:?}").contains("0.5")));
    // A broken version keeps the last good scene, with the error shown.
    let epoch = h.state().epoch();
    write_newer(&path, &text.replace("scale = 0.3", "scale = \"big\""));
    step_until(&mut h, "the reload error", |a| a.state.scene_error.is_some());
    assert_eq!(h.state().epoch(), epoch);
}

#[test]
fn at_1280x720_sections_collapse_and_the_image_keeps_its_aspect() {
    let app = ViewerApp::new(None, options()).expect("scene loads");
    let mut h = Harness::builder().with_size([1280.0, 720.0]).build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
    h.run_steps(3);
    let left = ["Camera", "Material", "Light", "Integrator", "Display (no restart)", "Refinement", "Files"];
    let header =
        |h: &Harness<'_, ViewerApp>, name: &str| h.get_by_role_and_label(Role::DisclosureTriangle, name).rect();
    // Open, the sections are taller than the window (the panel scrolls); collapsing those in
    // view brings the rest up, until every header is in the window.
    for name in left {
        if header(&h, name).max.y <= 720.0 {
            h.get_by_role_and_label(Role::DisclosureTriangle, name).click();
            h.run_steps(2);
        }
    }
    for name in left.iter().chain(&["Convergence", "A/B", "Inspect"]) {
        let r = header(&h, name);
        assert!(r.min.y >= 0.0 && r.max.y <= 720.0, "{name} header out of the window: {r:?}");
    }
    // Opened again, a section's first control is in reach.
    h.get_by_role_and_label(Role::DisclosureTriangle, "Files").click();
    h.run_steps(2);
    let r = h.get_by_role_and_label(Role::Button, "Export PNG + EXR (Ctrl+S)").rect();
    assert!(r.max.y <= 720.0, "Export is out of the window: {r:?}");
    let img = h.get_by_label(IMAGE_LABEL).rect();
    let s = *h.state().settings();
    let aspect = s.width as f32 / s.height as f32;
    assert!((img.width() / img.height() - aspect).abs() < 0.02, "image {img:?} lost the aspect {aspect}");
    assert!(img.width() > 400.0, "the image is too small at 1280x720: {img:?}");
    assert!(img.max.y <= 720.0 && img.min.y >= 0.0);
}

#[test]
fn target_noise_refines_by_the_adaptive_rounds_of_render_noise() {
    use penumbra_core::adaptive::{AdaptiveTarget, DEFAULT_MIN_SPP, render_adaptive};
    let mut h = harness(None);
    h.get_by_role_and_label(Role::Slider, "Target noise").set_value_accesskit(0.05);
    h.step();
    let epoch = h.state().epoch();
    assert!(epoch > 1, "a noise target restarts (the rounds are a function of it)");
    step_until(&mut h, "the noise target", |a| a.finished() && a.shown().is_some_and(|f| !f.preview));
    settle_idle(&mut h, "the noise target");
    assert_eq!(h.state().epoch(), epoch);
    let (_, _, film) = h.state().renderer().film();
    let s = *h.state().settings();
    let goal = AdaptiveTarget { rel_error: 0.05, min_spp: DEFAULT_MIN_SPP, max_spp: 1024, deadline: None };
    let cli = render_adaptive(h.state().scene(), &s, &goal, 1);
    assert!(film == cli.state.film, "the viewer's image differs from render --noise 0.05 --spp 1024");
    let (lo, hi) = penumbra_viewer::inspect::sample_range(h.state().shown().unwrap());
    assert!(hi > lo, "every pixel got {lo} samples");
    assert!(h.query_by_label_contains("(adaptive rounds)").is_some());
    // Dropping the noise target goes back to uniform passes (a restart).
    h.get_by_role_and_label(Role::Slider, "Target noise").set_value_accesskit(0.0);
    h.step();
    assert!(h.state().epoch() > epoch);
}

#[test]
fn equal_time_gives_both_sides_the_same_render_time_within_a_turn() {
    use penumbra_viewer::compare::Slot;
    use penumbra_viewer::equal_time::Variant;
    use penumbra_viewer::ui::equal_time::{IMAGE_LABELS, PLOT_LABEL as ET_PLOT};
    let mut h = harness(None);
    settled(&mut h);
    // B takes 4 shadow rays per light sample: costlier passes, so fewer turns.
    h.state_mut().state.equal_time = [Variant::default(), Variant { light_samples: Some(4), ..Variant::default() }];
    h.state_mut().state.equal_seconds = 1.5;
    h.get_by_role_and_label(Role::DisclosureTriangle, "Equal time").click();
    h.run_steps(2);
    h.get_by_role_and_label(Role::Button, "Start equal time").click();
    h.run_steps(2);
    assert!(h.state().renderer().paused(), "the live render keeps running beside the comparison");
    assert!(h.query_by_label(IMAGE_LABELS[0]).is_some() && h.query_by_label(IMAGE_LABELS[1]).is_some());
    assert!(h.query_by_label(IMAGE_LABEL).is_none(), "the live image is shown instead of the two sides");
    step_until(&mut h, "the comparison to end", |a| a.equal_time().is_some_and(|(_, p)| !p.running));
    h.run_steps(2);
    let (run, p) = h.state().equal_time().unwrap();
    let s = &p.schedule;
    assert!(s.time.iter().all(|t| *t >= s.budget), "a side stopped before its time: {s:?}");
    // The schedule's guarantee, whatever the machine's load did to single turns.
    assert!(s.time[0].abs_diff(s.time[1]) <= s.bound(), "{s:?}");
    assert!(s.turns.iter().all(|&n| n >= 1), "{s:?}");
    for (i, side) in [Slot::A, Slot::B].into_iter().enumerate() {
        let f = p.frames[i].as_ref().expect("a frame of each side");
        assert!(!p.history[i].points.is_empty(), "side {i}: no error curve");
        // Pausing between turns changes no image: each side's film is a plain render of its samples.
        let r = run.renderer(side);
        assert!(r.wait_idle(TIMEOUT));
        let (_, spp, film) = r.film();
        assert!(spp >= f.spp && spp >= 1);
        let (direct, _) = penumbra_core::render_range(h.state().scene(), &run.sides[i].settings, 0..spp, 1, None);
        assert!(film == direct, "side {i}: the alternated film differs from samples 0..{spp} rendered at once");
    }
    assert_eq!(run.sides[1].settings.light_samples, 4);
    assert!(h.query_by_label(ET_PLOT).is_some());
    assert!(h.query_by_label_contains("at most the longest turn").is_some());
    h.get_by_role_and_label(Role::Button, "Back to the live render").click();
    h.run_steps(2);
    assert!(h.state().equal_time().is_none());
    assert!(!h.state().renderer().paused(), "the live render did not resume");
    assert!(h.query_by_label(IMAGE_LABEL).is_some());
}

#[test]
fn without_native_dialogs_the_path_fields_stay_and_say_why() {
    let mut h = harness(None);
    h.get_by_label("File").click();
    h.run_steps(3);
    h.get_by_label("Open…").click();
    h.run_steps(3);
    assert!(h.state().state.show_open, "the path window did not open");
    assert!(h.query_by_label_contains("native dialogs are off: type the path").is_some());
    assert!(h.query_by_label("Browse…").is_none(), "a dialog button where no dialog can open");
    // Asking for a dialog anyway is refused at once with the reason, and nothing hangs.
    h.state_mut().apply(Command::Browse(penumbra_viewer::dialog::Purpose::Open));
    let (m, is_error) = h.state().state.message.clone().unwrap();
    assert!(is_error && m.contains("type the path"), "{m}");
}

#[test]
fn stopping_equal_time_ends_the_turns_and_keeps_the_bound() {
    let mut h = harness(None);
    settled(&mut h);
    h.state_mut().state.equal_seconds = 600.0;
    h.state_mut().apply(Command::StartEqualTime);
    step_until(&mut h, "a frame of each side", |a| {
        a.equal_time().is_some_and(|(_, p)| p.frames.iter().all(Option::is_some))
    });
    h.run_steps(2);
    h.get_by_role_and_label(Role::Button, "Stop").click();
    h.run_steps(1);
    step_until(&mut h, "the turns to end", |a| a.equal_time().is_some_and(|(_, p)| !p.running));
    let s = h.state().equal_time().unwrap().1.schedule.clone();
    assert!(s.time.iter().all(|t| *t < s.budget), "{s:?}");
    assert!(s.time[0].abs_diff(s.time[1]) <= s.bound(), "{s:?}");
    // The images stay until the comparison is closed.
    assert!(h.query_by_label(penumbra_viewer::ui::equal_time::IMAGE_LABELS[1]).is_some());
}
