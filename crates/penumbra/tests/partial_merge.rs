//! `penumbra render --samples A..B --partial`, `penumbra merge` and `penumbra verify`, run as
//! the real binary on small images.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_penumbra");

fn assets(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(name)
}

/// A fresh scratch folder per test, removed when the test ends.
fn scratch(test: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("penumbra-merge-{test}-")).tempdir().expect("scratch dir")
}

fn run<A: AsRef<std::ffi::OsStr>>(args: &[A]) -> Output {
    Command::new(BIN).args(args).output().expect("run penumbra")
}

fn ok<A: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[A]) {
    let o = run(args);
    assert!(o.status.success(), "penumbra {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// Runs a command that must fail; returns its stderr.
fn fails<A: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[A]) -> String {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        !o.status.success(),
        "penumbra {args:?} should have failed; stdout: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(err.starts_with("error: "), "one clear error line expected, got: {err}");
    err
}

const SIZE: [&str; 6] = ["--width", "37", "--height", "21", "--quiet", "--threads"];

/// Renders `samples` to a partial at the test size (`--width` in `extra` replaces the width,
/// `--threads` the thread count).
fn render_partial(scene: &Path, samples: &str, out: &Path, extra: &[&str]) {
    let mut args = vec!["render", scene.to_str().unwrap(), "--samples", samples, "--partial", out.to_str().unwrap()];
    if !extra.contains(&"--width") {
        args.extend_from_slice(&SIZE[..2]);
    }
    args.extend_from_slice(&SIZE[2..5]);
    if !extra.contains(&"--threads") {
        args.extend_from_slice(&["--threads", "2"]);
    }
    args.extend_from_slice(extra);
    ok(&args);
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn merge_of_split_ranges_equals_a_single_render_bit_for_bit() {
    let scratch = scratch("split");
    let d = scratch.path();
    let scene = assets("scene4.toml"); // motion blur, area lights: lens, time and light dimensions
    let mut args = vec!["render", s(&scene), "--spp", "13", "--out"];
    let (png, exr) = (d.join("single.png"), d.join("single.exr"));
    args.extend_from_slice(&[s(&png), "--exr", s(&exr)]);
    args.extend_from_slice(&SIZE);
    args.push("2");
    ok(&args);
    let parts = [("0..3", "p0.exr"), ("3..4", "p1.exr"), ("4..11", "p2.exr"), ("11..13", "p3.exr")];
    for (r, f) in parts {
        render_partial(&scene, r, &d.join(f), &[]);
    }
    // Any order on the command line; a one-thread render gives the same partial.
    render_partial(&scene, "3..4", &d.join("p1-1thread.exr"), &["--threads", "1"]);
    assert_eq!(std::fs::read(d.join("p1.exr")).unwrap(), std::fs::read(d.join("p1-1thread.exr")).unwrap());
    let (mpng, mexr) = (d.join("merged.png"), d.join("merged.exr"));
    ok(&[
        "merge",
        s(&d.join("p2.exr")),
        s(&d.join("p0.exr")),
        s(&d.join("p3.exr")),
        s(&d.join("p1.exr")),
        "--out",
        s(&mpng),
        "--exr",
        s(&mexr),
    ]);
    assert_eq!(std::fs::read(&png).unwrap(), std::fs::read(&mpng).unwrap(), "PNG bytes differ");
    assert_eq!(std::fs::read(&exr).unwrap(), std::fs::read(&mexr).unwrap(), "EXR bytes differ");

    // Merging in two steps through an intermediate partial gives the same bytes too.
    let (ab, cd) = (d.join("ab.exr"), d.join("cd.exr"));
    ok(&["merge", s(&d.join("p0.exr")), s(&d.join("p2.exr")), "--partial", s(&ab), "--quiet"]);
    ok(&["merge", s(&d.join("p1.exr")), s(&d.join("p3.exr")), "--partial", s(&cd), "--quiet"]);
    let v = run(&["verify", s(&ab), "--json"]);
    assert!(v.status.success());
    assert!(String::from_utf8_lossy(&v.stdout).contains(r#""samples":"0..3,4..11""#));
    let m2 = d.join("merged2.exr");
    ok(&["merge", s(&cd), s(&ab), "--exr", s(&m2)]);
    assert_eq!(std::fs::read(&exr).unwrap(), std::fs::read(&m2).unwrap());
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn shutter_override_renders_one_frame_and_merges_exactly() {
    let scratch = scratch("shutter");
    let d = scratch.path();
    let scene = assets("scene4.toml");
    let exr = d.join("single.exr");
    let mut args = vec!["render", s(&scene), "--spp", "6", "--shutter", "0.5..0.75", "--exr", s(&exr)];
    args.extend_from_slice(&SIZE);
    args.push("2");
    ok(&args);
    render_partial(&scene, "0..2", &d.join("a.exr"), &["--shutter", "0.5..0.75"]);
    render_partial(&scene, "2..6", &d.join("b.exr"), &["--shutter", "0.5..0.75"]);
    let m = d.join("merged.exr");
    ok(&["merge", s(&d.join("a.exr")), s(&d.join("b.exr")), "--exr", s(&m)]);
    assert_eq!(std::fs::read(&exr).unwrap(), std::fs::read(&m).unwrap());
    // Another shutter interval is another image, and is refused.
    render_partial(&scene, "2..6", &d.join("other.exr"), &["--shutter", "0.75..1"]);
    let err = fails(&["merge", s(&d.join("a.exr")), s(&d.join("other.exr")), "--exr", s(&m)]);
    assert!(err.contains("other.exr") && err.contains("shutter"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn merge_refuses_mismatched_partials() {
    let scratch = scratch("mismatch");
    let d = scratch.path();
    let scene = assets("scene4.toml");
    let base = d.join("base.exr");
    render_partial(&scene, "0..2", &base, &[]);
    let cases: [(&str, Vec<&str>, &str); 6] = [
        ("seed.exr", vec!["--seed", "7"], "seed"),
        ("sampler.exr", vec!["--sampler", "independent"], "sampler"),
        ("integrator.exr", vec!["--integrator", "path"], "integrator"),
        ("depth.exr", vec!["--max-depth", "3"], "max_depth"),
        ("split.exr", vec!["--light-samples", "3"], "light_samples"),
        ("size.exr", vec!["--width", "36"], "resolution"),
    ];
    for (file, extra, what) in &cases {
        render_partial(&scene, "2..4", &d.join(file), extra);
        let err = fails(&["merge", s(&base), s(&d.join(file)), "--out", s(&d.join("x.png"))]);
        assert!(err.contains(file) && err.contains(what), "{file}: {err}");
    }
    // Another scene (same settings).
    let other = d.join("scene1.exr");
    render_partial(&assets("scene1.toml"), "2..4", &other, &[]);
    let err = fails(&["merge", s(&base), s(&other), "--out", s(&d.join("x.png"))]);
    assert!(err.contains("scene1.exr") && err.contains("scene"), "{err}");
    assert!(!d.join("x.png").exists(), "nothing is written on refusal");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn merge_refuses_overlapping_partials() {
    let scratch = scratch("overlap");
    let d = scratch.path();
    let scene = assets("scene4.toml");
    render_partial(&scene, "0..4", &d.join("a.exr"), &[]);
    render_partial(&scene, "3..6", &d.join("b.exr"), &[]);
    let err = fails(&["merge", s(&d.join("a.exr")), s(&d.join("b.exr")), "--out", s(&d.join("x.png"))]);
    assert!(err.contains("a.exr") && err.contains("b.exr") && err.contains("3..4"), "{err}");
    // The same file twice overlaps with itself.
    let err = fails(&["merge", s(&d.join("a.exr")), s(&d.join("a.exr")), "--partial", s(&d.join("x.exr"))]);
    assert!(err.contains("0..4"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn merge_refuses_missing_ranges() {
    let scratch = scratch("missing");
    let d = scratch.path();
    let scene = assets("scene4.toml");
    render_partial(&scene, "0..2", &d.join("a.exr"), &[]);
    render_partial(&scene, "3..5", &d.join("b.exr"), &[]);
    render_partial(&scene, "2..3", &d.join("c.exr"), &[]);
    let err = fails(&["merge", s(&d.join("a.exr")), s(&d.join("b.exr")), "--out", s(&d.join("x.png"))]);
    assert!(err.contains("2..3") && err.contains("missing"), "{err}");
    // Not starting at 0.
    let err = fails(&["merge", s(&d.join("b.exr")), s(&d.join("c.exr")), "--exr", s(&d.join("x.exr"))]);
    assert!(err.contains("0..2") && err.contains("missing"), "{err}");
    // A partial output may have gaps; the finished image from it and the rest is complete.
    ok(&["merge", s(&d.join("a.exr")), s(&d.join("b.exr")), "--partial", s(&d.join("ab.exr")), "--quiet"]);
    ok(&["merge", s(&d.join("ab.exr")), s(&d.join("c.exr")), "--out", s(&d.join("x.png")), "--quiet"]);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn merge_and_verify_refuse_corrupt_and_truncated_partials() {
    let scratch = scratch("corrupt");
    let d = scratch.path();
    let scene = assets("scene4.toml");
    let (a, b) = (d.join("a.exr"), d.join("b.exr"));
    render_partial(&scene, "0..2", &a, &[]);
    render_partial(&scene, "2..4", &b, &[]);
    let bytes = std::fs::read(&b).unwrap();
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x01;
    std::fs::write(d.join("flipped.exr"), &flipped).unwrap();
    std::fs::write(d.join("truncated.exr"), &bytes[..bytes.len() * 2 / 3]).unwrap();
    // A header value edited in place (same length) fails the checksum.
    let at = bytes.windows(4).position(|w| w == b"2..4").expect("samples attribute");
    let mut edited = bytes.clone();
    edited[at..at + 4].copy_from_slice(b"2..5");
    std::fs::write(d.join("edited.exr"), &edited).unwrap();
    std::fs::write(d.join("empty.exr"), b"").unwrap();
    for bad in ["flipped.exr", "truncated.exr", "edited.exr", "empty.exr"] {
        let p = d.join(bad);
        let err = fails(&["merge", s(&a), s(&p), "--out", s(&d.join("x.png"))]);
        assert!(err.contains(bad), "{bad}: {err}");
        let v = run(&["verify", s(&p), "--json"]);
        assert!(!v.status.success(), "{bad} verified");
        assert!(String::from_utf8_lossy(&v.stdout).contains(r#""ok":false"#), "{bad}");
    }
    let err = fails(&["merge", s(&a), s(&d.join("edited.exr")), "--out", s(&d.join("x.png"))]);
    assert!(err.contains("checksum"), "{err}");
    assert!(!d.join("x.png").exists());
    ok(&["verify", s(&a), s(&b)]);
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn render_rejects_bad_sample_ranges() {
    let scene = assets("scene4.toml");
    let scratch = scratch("badrange");
    let d = scratch.path();
    let p = d.join("p.exr");
    for r in ["4..4", "5..2", "x..3", "7"] {
        let err = fails(&["render", s(&scene), "--samples", r, "--partial", s(&p), "--quiet"]);
        assert!(err.contains("--samples"), "{r}: {err}");
    }
    let o = run(&["render", s(&scene), "--samples", "0..2", "--spp", "2", "--partial", s(&p)]);
    assert!(!o.status.success(), "--samples with --spp is ambiguous");
    let err = fails(&["render", s(&scene), "--samples", "0..2", "--shutter", "1..0", "--partial", s(&p)]);
    assert!(err.contains("--shutter"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}

/// `penumbra verify --json`'s value of `key` (a number, bool, null or string, unquoted).
fn json_field(file: &Path, key: &str) -> String {
    let o = run(&["verify", "--json", s(file)]);
    assert!(o.status.success(), "verify {}: {}", file.display(), String::from_utf8_lossy(&o.stdout));
    let line = String::from_utf8_lossy(&o.stdout).into_owned();
    let at = line.find(&format!("\"{key}\":")).unwrap_or_else(|| panic!("no `{key}` in {line}")) + key.len() + 3;
    line[at..].split([',', '}']).next().unwrap().trim_matches('"').to_string()
}

#[test]
fn adaptive_rounds_split_by_tiles_merge_into_the_one_process_render_bit_for_bit() {
    let scratch = scratch("adaptive");
    let d = scratch.path();
    let scene = assets("scene3.toml"); // a soft shadow: its edge needs more samples than the floor
    let opts = ["--noise", "0.02", "--spp", "256", "--width", "40", "--height", "24", "--quiet", "--threads", "2"];
    let base: Vec<String> = ["render", s(&scene)].iter().chain(&opts).map(|a| a.to_string()).collect();
    let with =
        |extra: &[&str]| -> Vec<String> { base.iter().cloned().chain(extra.iter().map(|a| a.to_string())).collect() };
    let (png, exr, state) = (d.join("one.png"), d.join("one.exr"), d.join("one-state.exr"));
    ok(&with(&["--out", s(&png), "--exr", s(&exr), "--partial", s(&state)]));
    // Round by round, three workers per round (tiles by share, or by range), merged with the
    // state each continues; the coordinator stops when `verify` says the render is finished.
    let mut prev: Option<PathBuf> = None;
    for round in 1.. {
        assert!(round < 20, "the split render does not finish");
        let mut merge = vec!["merge".to_string()];
        if let Some(p) = &prev {
            if json_field(p, "finished") != "null" {
                break;
            }
            merge.push(s(p).into());
        }
        for k in 0..3 {
            let part = d.join(format!("r{round}-{k}.exr"));
            let spec = if round == 1 { ["0..2", "2..3", "3..6"][k].to_string() } else { format!("{k}/3") };
            let mut args = with(&["--tiles", &spec, "--partial", s(&part)]);
            if let Some(p) = &prev {
                args.extend(["--resume".to_string(), s(p).to_string()]);
            }
            ok(&args);
            assert_eq!(json_field(&part, "state"), "false", "a round's part is not a state");
            merge.push(s(&part).into());
        }
        let next = d.join(format!("state-{round}.exr"));
        merge.extend(["--partial".into(), s(&next).into(), "--quiet".into()]);
        ok(&merge);
        assert_eq!(json_field(&next, "round"), round.to_string());
        prev = Some(next);
    }
    let last = prev.unwrap();
    assert_eq!(json_field(&last, "finished"), "target");
    assert_eq!(std::fs::read(&last).unwrap(), std::fs::read(&state).unwrap(), "state files differ");
    let (mpng, mexr) = (d.join("merged.png"), d.join("merged.exr"));
    ok(&["merge", s(&last), "--out", s(&mpng), "--exr", s(&mexr), "--quiet"]);
    assert_eq!(std::fs::read(&png).unwrap(), std::fs::read(&mpng).unwrap(), "PNG bytes differ");
    assert_eq!(std::fs::read(&exr).unwrap(), std::fs::read(&mexr).unwrap(), "EXR bytes differ");
    // Resuming a finished render without --tiles renders nothing more: the same image.
    let again = d.join("again.exr");
    ok(&with(&["--resume", s(&last), "--exr", s(&again)]));
    assert_eq!(std::fs::read(&exr).unwrap(), std::fs::read(&again).unwrap());

    // Refusals name the file and what is wrong.
    let err = fails(&with(&["--resume", s(&last), "--tiles", "0/2", "--partial", s(&d.join("x.exr"))]));
    assert!(err.contains("finished after round") && err.contains("reached the target"), "{err}");
    let s1 = d.join("state-1.exr");
    let mut other = with(&["--resume", s(&s1), "--tiles", "0/2", "--partial", s(&d.join("x.exr"))]);
    other[3] = "0.03".into();
    let err = fails(&other);
    assert!(err.contains("state-1.exr") && err.contains("noise 0.02 vs 0.03"), "{err}");
    let err = fails(&with(&["--resume", s(&d.join("r2-0.exr")), "--tiles", "0/2", "--partial", s(&d.join("x.exr"))]));
    assert!(err.contains("r2-0.exr") && err.contains("tiles"), "{err}");
    for (spec, what) in [("2/2", "K < N"), ("0..99", "tiles 0..6"), ("x", "tiles A..B")] {
        let err = fails(&with(&["--resume", s(&s1), "--tiles", spec, "--partial", s(&d.join("x.exr"))]));
        assert!(err.contains("--tiles") && err.contains(what), "{spec}: {err}");
    }
    let err = fails(&with(&["--tiles", "0/2", "--partial", s(&d.join("x.exr")), "--exr", s(&d.join("y.exr"))]));
    assert!(err.contains("--tiles renders one round"), "{err}");
    let (p2, p3) = (s(&d.join("state-2.exr")).to_string(), s(&d.join("r3-0.exr")).to_string());
    let err = fails(&["merge", &p2, &p3, &p3, "--partial", s(&d.join("x.exr"))]);
    assert!(err.contains("r3-0.exr") && err.contains("both hold tiles"), "{err}");
    let err = fails(&["merge", s(&s1), &p3, "--partial", s(&d.join("x.exr"))]);
    assert!(err.contains("r3-0.exr") && err.contains("round 3"), "{err}");
    let err = fails(&["merge", &p2, &p3, "--exr", s(&d.join("x.exr"))]);
    assert!(err.contains("not a whole adaptive state") && err.contains("missing"), "{err}");
    let uniform = d.join("uniform.exr");
    ok(&[
        "render",
        s(&scene),
        "--width",
        "40",
        "--height",
        "24",
        "--samples",
        "0..2",
        "--partial",
        s(&uniform),
        "--quiet",
    ]);
    let err = fails(&["merge", &p2, s(&uniform), "--partial", s(&d.join("x.exr"))]);
    assert!(err.contains("uniform.exr") && err.contains("uniform"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}
