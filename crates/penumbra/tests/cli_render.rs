//! The `penumbra render` command end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_penumbra"))
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// A test's scratch folder, removed when the test ends.
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("penumbra-cli-").tempdir().unwrap()
}

fn tmp(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

#[test]
fn render_writes_png_and_linear_exr_and_reports_speed() {
    let dir = scratch();
    let (png, exr) = (tmp(&dir, "s1.png"), tmp(&dir, "s1.exr"));
    let out = bin()
        .args(["render", repo("assets/scene1.toml").to_str().unwrap(), "--spp", "2", "--width", "32", "--height", "18"])
        .args(["--out", png.to_str().unwrap(), "--exr", exr.to_str().unwrap(), "--quiet", "--threads", "2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("samples/s") && stdout.contains("rays/s"), "{stdout}");
    let img = penumbra_core::image_io::read_exr(&exr).unwrap();
    assert_eq!((img.width, img.height), (32, 18));
    assert!(img.rgb.iter().all(|v| v.is_finite()) && img.rgb.iter().any(|v| *v > 0.0));
    let text = penumbra_core::image_io::read_png_text(&png).unwrap();
    assert!(text.iter().any(|(k, v)| k == "penumbra.spp" && v == "2"), "{text:?}");
    // No temporary files are left next to the outputs.
    let leftovers: Vec<_> = std::fs::read_dir(png.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn reference_comparison_of_an_image_with_itself_is_zero() {
    let dir = scratch();
    let exr = tmp(&dir, "ref.exr");
    let scene = repo("assets/scene3.toml");
    let args = ["render", scene.to_str().unwrap(), "--spp", "1", "--width", "16", "--height", "9"];
    assert!(bin().args(args).args(["--exr", exr.to_str().unwrap(), "-q"]).status().unwrap().success());
    let out = bin().args(args).args(["--reference", exr.to_str().unwrap(), "-q"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && stdout.contains("rmse 0.000000e0"), "{stdout}");
}

#[test]
fn bad_scenes_exit_nonzero_with_a_located_message_and_no_panic() {
    let dir = scratch();
    for (file, needle) in [
        ("tests/data/bad/negative_radius.toml", "negative_radius.toml:11:"),
        ("tests/data/bad/unknown_key.toml", "unknown_key.toml:11:"),
        ("tests/data/bad/malformed.toml", "malformed.toml:"),
        ("tests/data/bad/missing_obj.toml", "no-such-mesh.obj"),
        ("no/such/scene.toml", "no/such/scene.toml"),
    ] {
        let out = bin()
            .args(["render", repo(file).to_str().unwrap(), "--out", tmp(&dir, "x.png").to_str().unwrap()])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{file}: {stderr}");
        assert!(stderr.contains(needle), "{file}: `{stderr}` lacks `{needle}`");
        assert!(!stderr.contains("panicked"), "{file}: {stderr}");
    }
    let out = bin()
        .args(["render", repo("assets/scene1.toml").to_str().unwrap(), "--out", "x.png", "--sampler", "bogus"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown sampler `bogus`"));
}

#[test]
fn photon_integrator_and_photon_options_from_the_command_line() {
    let dir = scratch();
    let exr = tmp(&dir, "caustic.exr");
    let scene = repo("assets/caustic.toml");
    let out = bin()
        .args(["render", scene.to_str().unwrap(), "--spp", "2", "--width", "24", "--height", "16", "--threads", "2"])
        .args(["--integrator", "photon", "--photons", "3000", "--photon-radius", "0.05", "--exr"])
        .arg(&exr)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        stdout.contains("photon integrator") && stdout.contains("photons: 6000 emitted (3000 per sample index)"),
        "{stdout}"
    );
    for (flag, value, needle) in [
        ("--integrator", "ppmx", "expected distributed, photon or path"),
        ("--photon-radius=-1", "", "--photon-radius"),
    ] {
        let out = bin()
            .args(["render", scene.to_str().unwrap(), "--spp", "1", "--width", "8", "--height", "8", flag])
            .args((!value.is_empty()).then_some(value))
            .arg("--exr")
            .arg(&exr)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains(needle), "{flag} {value}: {stderr}");
    }
}

#[test]
fn render_opens_models_directly_and_notes_its_defaults() {
    let dir = scratch();
    for (model, note) in
        [("lamp.glb", "camera `Camera` of the file"), ("crate.obj", "no camera in the file; default camera")]
    {
        let png = tmp(&dir, &format!("{model}.png"));
        let path = repo(&format!("tests/data/models/{model}"));
        let out = bin()
            .args(["render", path.to_str().unwrap(), "--spp", "2", "--width", "32", "--height", "18"])
            .args(["--out", png.to_str().unwrap(), "--quiet", "--threads", "2"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        assert!(stderr.contains(note), "{model}: {stderr}");
        assert!(png.is_file());
    }
    // Another camera of the file, by name; a scene file has no cameras to choose from.
    let glb = repo("tests/data/models/lamp.glb");
    let png = tmp(&dir, "top.png");
    let out = bin()
        .args(["render", glb.to_str().unwrap(), "--camera", "Top", "--spp", "1", "--width", "16", "--height", "9"])
        .args(["--out", png.to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    assert!(out.status.success() && String::from_utf8_lossy(&out.stderr).contains("camera `Top`"));
    let toml = repo("assets/scene1.toml");
    let out = bin()
        .args(["render", toml.to_str().unwrap(), "--camera", "0", "--out", png.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--camera chooses"));
    // A broken model is an error naming the file and line, not a panic.
    let bad = repo("tests/data/models/missing_tex.obj");
    let png = tmp(&dir, "bad.png");
    let out = bin()
        .args(["render", bad.to_str().unwrap(), "--spp", "1", "-q", "--out", png.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("missing_tex.mtl:4: map_Kd"), "{stderr}");
}

#[test]
fn a_closed_stdout_ends_the_command_without_a_panic() {
    let dir = scratch();
    // As in `penumbra render … | head -0`: the reader is gone before the first line is printed.
    let exr = tmp(&dir, "pipe.exr");
    let mut child = bin()
        .args(["render", repo("assets/scene3.toml").to_str().unwrap(), "--spp", "1", "--width", "16", "--height", "9"])
        .args(["--exr", exr.to_str().unwrap(), "--quiet"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked") && out.status.code() != Some(101), "{:?} {stderr}", out.status);
    assert!(penumbra_core::image_io::read_exr(&exr).is_ok(), "the image is written before the report");
}

#[test]
fn the_peers_bench_puts_adaptive_rows_beside_the_uniform_ladder() {
    // A one-scene kit: a public-kit-style scene at 64x48 and a reference rendered here.
    let dir = scratch();
    let kit = tmp(&dir, "kit");
    std::fs::create_dir_all(kit.join("scenes")).unwrap();
    std::fs::create_dir_all(kit.join("refs")).unwrap();
    let scene = std::fs::read_to_string(repo("bench/variants/V2_small_light.json"))
        .unwrap()
        .replacen("\"width\": 320", "\"width\": 64", 1)
        .replacen("\"height\": 240", "\"height\": 48", 1);
    assert!(scene.contains("\"width\": 64") && scene.contains("\"height\": 48"));
    let scene_path = kit.join("scenes/V2.json");
    std::fs::write(&scene_path, scene).unwrap();
    let reference = kit.join("refs/V2_ref.exr");
    let status = bin()
        .args(["render", scene_path.to_str().unwrap(), "--spp", "256", "--seed", "99", "-q"])
        .args(["--exr", reference.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(status.success());
    let zeros = vec![0.0f32; 64 * 48 * 3];
    penumbra_core::image_io::write_exr(&kit.join("refs/V2_ref_var.exr"), 64, 48, &zeros, &[]).unwrap();

    let out = tmp(&dir, "out");
    let run = bin()
        .args(["bench", "--peers", kit.to_str().unwrap(), "--peers-spp", "4,16", "--peers-noise", "0.05"])
        .args(["--threads", "2", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("penumbra_peers.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    let configs: Vec<(&str, f64)> =
        rows.iter().map(|r| (r["config"].as_str().unwrap(), r["spp"].as_f64().unwrap())).collect();
    assert_eq!(
        configs[..2],
        [("penumbra:sobol", 4.0), ("penumbra:sobol", 16.0)],
        "the uniform ladder comes first, at exactly its spp: {configs:?}"
    );
    assert_eq!(configs.len(), 3, "{configs:?}");
    let (config, mean_spp) = configs[2];
    assert_eq!(config, "penumbra:sobol:adaptive:0.05");
    // The first adaptive round gives every pixel 16 samples; later rounds only add.
    assert!(mean_spp >= 16.0, "mean spp {mean_spp}");
    for r in rows {
        let e = r["rel_rmse_c"].as_f64().unwrap();
        assert!(e.is_finite() && e > 0.0 && e < 1.0, "{r}");
        assert!(r["t_to_1pct"].as_f64().unwrap() > 0.0, "{r}");
    }
    assert!(out.join("V2_penumbra_sobol_16.exr").is_file());
    assert!(std::fs::read_dir(&out).unwrap().any(|e| {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        name.starts_with("V2_penumbra_sobol_adaptive_0.05_") && name.ends_with(".exr")
    }));
}

#[test]
fn a_uniform_render_measures_its_light_sample_count_and_partials_record_it() {
    let dir = scratch();
    // A bright light's silhouette makes the noise there, which shadow rays do not touch.
    let scene = repo("tests/data/scenes/bright-light-in-frame.toml");
    let render = |extra: &[&str]| {
        let out =
            bin().args(["render", scene.to_str().unwrap(), "--quiet", "--threads", "2"]).args(extra).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let exr = tmp(&dir, "e.exr");
    let exr = exr.to_str().unwrap();
    let stdout = render(&["--spp", "4", "--exr", exr]);
    assert!(stdout.contains("light samples: 1 per area light, chosen by a pilot"), "{stdout}");
    // A given count, and an adaptive render, take no pilot.
    assert!(!render(&["--spp", "4", "--exr", exr, "--light-samples", "4"]).contains("pilot"));
    assert!(!render(&["--noise", "0.2", "--spp", "64", "--exr", exr]).contains("pilot"));
    // A farm's partial carries the measured count, so every part of a job agrees.
    let part = tmp(&dir, "p.exr");
    render(&["--samples", "2..4", "--partial", part.to_str().unwrap()]);
    let v = bin().args(["verify", part.to_str().unwrap(), "--json"]).output().unwrap();
    let json = String::from_utf8_lossy(&v.stdout);
    assert!(json.contains("\"light_samples\":1"), "{json}");
}
