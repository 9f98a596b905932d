//! Bad scene files: every error names the file, the line and column, and the field; none panics.

use penumbra_core::{MeshCache, Scene, SceneError};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data").join(name)
}

fn load_err(name: &str) -> SceneError {
    match Scene::load(&data(name)) {
        Ok(_) => panic!("{name} loaded, but it is invalid"),
        Err(e) => e,
    }
}

fn assert_error(name: &str, line: usize, field: &str, words: &[&str]) {
    let e = load_err(name);
    let text = e.to_string();
    assert!(text.contains(Path::new(name).file_name().unwrap().to_str().unwrap()), "no file name in `{text}`");
    assert_eq!(e.location.as_ref().map(|l| l.line), Some(line), "wrong line in `{text}`");
    assert_eq!(e.field.as_deref(), Some(field), "wrong field in `{text}`");
    for w in words {
        assert!(text.contains(w), "`{text}` does not mention `{w}`");
    }
}

#[test]
fn malformed_toml() {
    let e = load_err("bad/malformed.toml");
    assert!(e.location.is_some(), "{e}");
    assert!(e.to_string().contains("malformed.toml:"), "{e}");
}

#[test]
fn unknown_key() {
    assert_error("bad/unknown_key.toml", 11, "objects[0].radus", &["unknown field", "radus"]);
}

#[test]
fn missing_field() {
    assert_error("bad/missing_field.toml", 8, "objects[0]", &["missing field", "radius"]);
}

#[test]
fn nan_value() {
    assert_error("bad/nan.toml", 4, "camera.vfov_deg", &["finite", "NaN"]);
}

#[test]
fn negative_radius() {
    assert_error("bad/negative_radius.toml", 11, "objects[0].radius", &["> 0", "-1"]);
}

#[test]
fn zero_light_samples() {
    assert_error("bad/zero_light_samples.toml", 4, "render.light_samples", &["1..=256", "got 0"]);
}

#[test]
fn negative_exponent() {
    assert_error("bad/negative_n.toml", 7, "materials.shiny.gloss_n", &[">= 0", "-3"]);
}

#[test]
fn non_positive_ior() {
    assert_error("bad/zero_ior.toml", 7, "materials.glass.ior", &["> 0"]);
}

#[test]
fn missing_obj_file() {
    assert_error("bad/missing_obj.toml", 10, "objects[0].file", &["no-such-mesh.obj"]);
}

#[test]
fn missing_scene_file() {
    let e = Scene::load(Path::new("/nonexistent/scene.toml")).err().unwrap();
    assert!(e.to_string().contains("/nonexistent/scene.toml"), "{e}");
}

#[test]
fn unknown_material_lists_the_defined_ones() {
    let text = "[camera]\nposition = [0,0,5]\nlook_at = [0,0,0]\n[materials.a]\n[[objects]]\ntype = \"sphere\"\ncenter = [0,0,0]\nradius = 1\nmaterial = \"b\"\n";
    let e = Scene::from_toml(text, Path::new("inline.toml"), &MeshCache::default()).err().unwrap();
    assert_eq!(e.field.as_deref(), Some("objects[0].material"));
    assert_eq!(e.location.as_ref().map(|l| l.line), Some(9));
    assert!(e.to_string().contains("unknown material `b`") && e.to_string().contains("a"), "{e}");
}

#[test]
fn meshes_load_relative_to_the_scene() {
    let tmp = tempfile::Builder::new().prefix("penumbra-mesh-").tempdir().unwrap();
    let dir = tmp.path();
    std::fs::copy(data("tetra.obj"), dir.join("tetra.obj")).unwrap();
    let text = "[camera]\nposition = [0,0,5]\nlook_at = [0,0,0]\n[materials.g]\ndiffuse = [0.5,0.5,0.5]\n[[objects]]\ntype = \"mesh\"\nfile = \"tetra.obj\"\nmaterial = \"g\"\nscale = 2\n";
    let sc = Scene::from_toml(text, &dir.join("s.toml"), &MeshCache::default()).unwrap();
    assert_eq!(sc.accel.primitive_count(), 4);
    assert!(sc.features.triangles);
}

const VALID: &str = include_str!("../../../assets/scene1.toml");

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn random_text_never_panics(text in "\\PC{0,400}") {
        let _ = Scene::from_toml(&text, Path::new("fuzz.toml"), &MeshCache::default());
    }

    #[test]
    fn mutated_scene_files_never_panic(edits in proptest::collection::vec((0usize..4000, 0usize..12, 0usize..8), 1..6)) {
        const TOKENS: [&str; 12] = ["nan", "-1", "0", "1e39", "-inf", "]", "[", "\"", "=", "\n", "1e-45", "radius = 0"];
        let mut text = VALID.to_string();
        for (pos, tok, del) in edits {
            let mut p = pos % (text.len() + 1);
            while !text.is_char_boundary(p) { p -= 1; }
            let mut end = (p + del).min(text.len());
            while !text.is_char_boundary(end) { end += 1; }
            text.replace_range(p..end, TOKENS[tok]);
        }
        match Scene::from_toml(&text, Path::new("mutated.toml"), &MeshCache::default()) {
            Ok(scene) => {
                // Whatever loads must also render without panicking or producing NaN.
                let mut s = penumbra_core::RenderSettings::from_scene(&scene);
                s.width = 8;
                s.height = 6;
                let (film, _) = penumbra_core::render_range(&scene, &s, 0..1, 1, None);
                prop_assert!(film.to_rgb().iter().all(|v| v.is_finite()));
            }
            Err(e) => prop_assert!(e.to_string().starts_with("mutated.toml")),
        }
    }
}

#[test]
fn bad_integers_name_their_field() {
    // Issue 15: `spp = -1` was refused as "invalid value: integer `-1`, expected u32" with no field.
    for (value, words) in [("-1", "-1"), ("99999999999", "99999999999"), ("1.5", "1.5")] {
        let text = VALID.replacen("spp = ", &format!("spp = {value} #"), 1);
        let e = Scene::from_toml(&text, Path::new("ints.toml"), &MeshCache::default()).err().expect("refused");
        assert_eq!(e.field.as_deref(), Some("render.spp"), "{e}");
        assert!(e.to_string().contains(words), "{e}");
    }
}
