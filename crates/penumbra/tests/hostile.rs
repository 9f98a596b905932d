//! Hostile inputs against the real binary (issue 15), one test per class of defect found: each
//! asserts the exit code and the message, and that no input, output or temporary file was
//! changed or left behind. Every test works in its own temporary folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// A fresh folder with a small scene (`s.toml`, scene 3) and a mesh scene (`m.toml` + `m.obj`).
struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("penumbra-hostile-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::copy(repo("assets/scene3.toml"), d.join("s.toml")).unwrap();
        std::fs::copy(repo("tests/data/tetra.obj"), d.join("m.obj")).unwrap();
        let mesh = std::fs::read_to_string(repo("assets/scene3.toml")).unwrap()
            + "\n[[objects]]\ntype = \"mesh\"\nfile = \"m.obj\"\nmaterial = \"floor\"\n";
        std::fs::write(d.join("m.toml"), mesh).unwrap();
        Self(d)
    }

    fn p(&self, name: &str) -> String {
        self.0.join(name).to_str().unwrap().to_string()
    }

    /// Every file of the folder (name → bytes), to show that a refused command changed none.
    fn snapshot(&self) -> BTreeMap<String, Vec<u8>> {
        std::fs::read_dir(&self.0)
            .unwrap()
            .filter_map(Result::ok)
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
            .collect()
    }

    fn no_temp_files(&self) {
        let temps: Vec<String> = self.snapshot().into_keys().filter(|n| n.ends_with(".tmp")).collect();
        assert!(temps.is_empty(), "temporary files left behind: {temps:?}");
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_penumbra")).args(args).output().unwrap()
}

const SMALL: [&str; 5] = ["--width", "8", "--height", "6", "--quiet"];

/// `penumbra render` of 8x6 pixels (1 spp unless `extra` gives `--samples`).
fn render(scene: &str, extra: &[&str]) -> Output {
    let mut a = vec!["render", scene];
    a.extend(SMALL);
    if !extra.contains(&"--samples") {
        a.extend(["--spp", "1"]);
    }
    a.extend(extra);
    run(&a)
}

/// Asserts exit status 1 (an error, not a panic: 101, nor an abort: 134) and that stderr is
/// one `error:` message containing every word.
fn refused(out: &Output, words: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "exit {:?}: {err}", out.status);
    assert!(err.starts_with("error: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for w in words {
        assert!(err.contains(w), "`{err}` does not mention `{w}`");
    }
    assert!(!String::from_utf8_lossy(&out.stdout).contains("rendered"), "work was done before the refusal");
    err
}

fn v(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| (*a).to_string()).collect()
}

fn ok(out: &Output) {
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

#[test]
fn outputs_never_replace_inputs_devices_links_or_each_other() {
    let d = Dir::new("outputs");
    ok(&render(&d.p("s.toml"), &["--samples", "0..1", "--partial", &d.p("a.exr")]));
    ok(&render(&d.p("s.toml"), &["--samples", "1..2", "--partial", &d.p("b.exr")]));
    std::fs::write(d.0.join("peers.json"), std::fs::read(repo("bench/variants/V1_focus_wide.json")).unwrap()).unwrap();
    std::fs::write(d.0.join("ro.png"), b"keep").unwrap();
    let mut perm = std::fs::metadata(d.0.join("ro.png")).unwrap().permissions();
    perm.set_readonly(true);
    std::fs::set_permissions(d.0.join("ro.png"), perm).unwrap();
    std::os::unix::fs::symlink(d.0.join("s.toml"), d.0.join("link.png")).unwrap();
    std::fs::create_dir(d.0.join("sub")).unwrap();
    let before = d.snapshot();
    let (s, m) = (d.p("s.toml"), d.p("m.toml"));
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (v(&["render", &s, "--out", &s]), vec!["--out", "is also an input"]),
        (v(&["render", &s, "--exr", &s]), vec!["--exr", "is also an input"]),
        (
            v(&["render", &m, "--samples", "0..1", "--partial", &d.0.join("m.obj").to_string_lossy()]),
            vec!["--partial", "m.obj", "is also an input"],
        ),
        (v(&["render", &m, "--out", &d.0.join("./m.obj").to_string_lossy()]), vec!["is also an input"]),
        (v(&["render", &s, "--out", &d.p("x.png"), "--exr", &d.p("x.png")]), vec!["--out and --exr are both"]),
        (v(&["render", &s, "--out", "/dev/null"]), vec!["/dev/null", "not a regular file"]),
        (v(&["render", &s, "--out", &d.p("ro.png")]), vec!["ro.png", "read-only"]),
        (v(&["render", &s, "--out", &d.p("link.png")]), vec!["link.png", "symbolic link"]),
        (v(&["render", &s, "--out", &d.p("sub")]), vec!["sub", "is a directory"]),
        (v(&["render", &s, "--out", &d.p("missing/x.png")]), vec!["missing", "cannot be used"]),
        (v(&["render", &s, "--reference", &d.p("a.exr"), "--exr", &d.p("a.exr")]), vec!["--exr", "is also an input"]),
        (
            v(&["merge", &d.p("a.exr"), &d.p("b.exr"), "--exr", &d.p("b.exr")]),
            vec!["--exr", "b.exr", "is also an input"],
        ),
        (
            v(&["merge", &d.p("a.exr"), &d.p("b.exr"), "--partial", &d.p("a.exr")]),
            vec!["--partial", "is also an input"],
        ),
        (v(&["import-peers", &d.p("peers.json"), "--out", &d.p("peers.json")]), vec!["--out", "is also an input"]),
    ];
    for (args, words) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = if args[0] == "render" { render(args[1], &args[2..]) } else { run(&args) };
        refused(&out, &words);
        assert_eq!(d.snapshot(), before, "{args:?} changed a file");
    }
    assert!(std::fs::symlink_metadata(d.0.join("link.png")).unwrap().file_type().is_symlink());
    assert!(std::fs::metadata("/dev/null").is_ok_and(|m| !m.is_file()), "/dev/null is no longer a device");
    d.no_temp_files();
}

#[test]
fn header_text_beyond_latin1_is_written_and_nul_refused() {
    let d = Dir::new("names");
    let text = std::fs::read_to_string(d.0.join("s.toml")).unwrap();
    for (i, name) in ["場景", "Lichtstudie – Würfel"].into_iter().enumerate() {
        let scene = d.p(&format!("u{i}.toml"));
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let at = lines.iter().position(|l| l.starts_with("name = ")).unwrap();
        lines[at] = format!("name = \"{name}\"");
        std::fs::write(&scene, lines.join("\n")).unwrap();
        let (png, exr, part) = (d.p(&format!("u{i}.png")), d.p(&format!("u{i}.exr")), d.p(&format!("u{i}p.exr")));
        ok(&render(&scene, &["--out", &png, "--exr", &exr]));
        ok(&render(&scene, &["--samples", "0..1", "--partial", &part]));
        let png_text = penumbra_core::image_io::read_png_text(Path::new(&png)).unwrap();
        assert!(png_text.iter().any(|(_, v)| v == name), "{png_text:?}");
        let exr_text = penumbra_core::image_io::read_exr_attributes(Path::new(&exr)).unwrap();
        assert!(exr_text.iter().any(|(_, v)| v == name), "{exr_text:?}");
        let v = run(&["verify", &part]);
        ok(&v);
        assert!(String::from_utf8_lossy(&v.stdout).contains(name));
    }
    std::fs::write(d.0.join("nul.toml"), text.replacen("name = \"", "name = \"a\\u0000", 1)).unwrap();
    let before = d.snapshot();
    refused(&render(&d.p("nul.toml"), &["--out", &d.p("nul.png")]), &["nul.toml", "field `name`", "control"]);
    assert_eq!(d.snapshot(), before);
    d.no_temp_files();
}

#[test]
fn corrupt_partials_are_refused_naming_the_file() {
    let d = Dir::new("corrupt");
    ok(&render(&d.p("s.toml"), &["--samples", "0..1", "--partial", &d.p("a.exr")]));
    ok(&render(&d.p("s.toml"), &["--samples", "1..2", "--partial", &d.p("b.exr")]));
    let good = std::fs::read(d.0.join("b.exr")).unwrap();
    // Flips across the header (where the data window lives) and a spread over the pixels.
    let offsets: Vec<usize> = (0..400).chain((400..good.len()).step_by(97)).collect();
    for at in offsets {
        let mut bad = good.clone();
        bad[at] ^= 0x5a;
        std::fs::write(d.0.join("bad.exr"), &bad).unwrap();
        let v = run(&["verify", &d.p("bad.exr")]);
        if v.status.success() {
            continue; // a byte the format ignores (padding); the checksum saw no change
        }
        let err = String::from_utf8_lossy(&v.stderr);
        assert_eq!(v.status.code(), Some(1), "flip at {at}: exit {:?}: {err}", v.status);
        assert!(err.contains("bad.exr"), "flip at {at}: {err}");
    }
    let mut bad = good.clone();
    bad[200] ^= 0x5a;
    std::fs::write(d.0.join("bad.exr"), &bad).unwrap();
    refused(&run(&["merge", &d.p("a.exr"), &d.p("bad.exr"), "--out", &d.p("x.png")]), &["bad.exr"]);
    assert!(!d.0.join("x.png").exists());
    d.no_temp_files();
}

#[test]
fn devices_and_endless_files_are_refused_as_inputs() {
    let d = Dir::new("devices");
    ok(&render(&d.p("s.toml"), &["--samples", "0..1", "--partial", &d.p("a.exr")]));
    std::fs::write(
        d.0.join("z.toml"),
        std::fs::read_to_string(d.0.join("s.toml")).unwrap()
            + "\n[[objects]]\ntype = \"mesh\"\nfile = \"/dev/zero\"\nmaterial = \"floor\"\n",
    )
    .unwrap();
    let before = d.snapshot();
    refused(&render("/dev/zero", &["--out", &d.p("x.png")]), &["/dev/zero", "not a regular file"]);
    refused(&render(&d.p("z.toml"), &["--out", &d.p("x.png")]), &["z.toml", "/dev/zero", "not a regular file"]);
    refused(
        &run(&["merge", &d.p("a.exr"), "/dev/zero", "--partial", &d.p("x.exr")]),
        &["/dev/zero", "not a regular file"],
    );
    refused(&render(&d.p("s.toml"), &["--out", &d.p("x.png"), "--reference", "/dev/zero"]), &["/dev/zero"]);
    refused(&render(&d.p("sub-that-is-missing.toml"), &["--out", &d.p("x.png")]), &["sub-that-is-missing.toml"]);
    assert_eq!(d.snapshot(), before);
}

#[test]
fn option_values_are_checked_by_name() {
    let d = Dir::new("options");
    let before = d.snapshot();
    let s = d.p("s.toml");
    let png = d.p("x.png");
    refused(&render(&s, &["--out", &png, "--threads", "18446744073709551615"]), &["--threads", "1..=1024"]);
    refused(&render(&s, &["--out", &png, "--threads", "0"]), &["--threads"]);
    let bench_out = d.p("bench");
    for (opt, value) in [
        ("--ref-spp", "0"),
        ("--seconds", "nan"),
        ("--seconds", "0"),
        ("--ladder", "4,0"),
        ("--threads", "0"),
        ("--peers-noise", "0"),
        ("--peers-noise-path", "nan"),
    ] {
        refused(&run(&["bench", &s, "--out", &bench_out, opt, value]), &[opt]);
    }
    assert!(!Path::new(&bench_out).exists(), "bench created its folder before checking its options");
    assert_eq!(d.snapshot(), before);
}

#[test]
fn import_peers_validates_before_writing_and_names_its_input() {
    let d = Dir::new("peers");
    let good = std::fs::read_to_string(repo("bench/variants/V1_focus_wide.json")).unwrap();
    let bad = good.replacen("\"vfov_deg\":", "\"vfov_deg\": 500, \"x_vfov\":", 1);
    assert_ne!(bad, good);
    std::fs::write(d.0.join("bad.json"), bad).unwrap();
    std::fs::write(d.0.join("out.toml"), "# keep me\n").unwrap();
    let before = d.snapshot();
    let err = refused(&run(&["import-peers", &d.p("bad.json"), "--out", &d.p("out.toml")]), &["bad.json"]);
    assert!(!err.contains("out.toml"), "the error blames the output: {err}");
    assert_eq!(d.snapshot(), before, "the output was written before validation");
    std::fs::write(d.0.join("good.json"), &good).unwrap();
    ok(&run(&["import-peers", &d.p("good.json"), "--out", &d.p("out.toml")]));
    ok(&render(&d.p("out.toml"), &["--out", &d.p("imported.png")]));
    d.no_temp_files();
}

#[test]
fn nonsense_lengths_are_refused_with_the_reason() {
    let d = Dir::new("nonsense");
    let text = std::fs::read_to_string(d.0.join("s.toml")).unwrap();
    let light = text.find("[[lights]]").unwrap();
    let radius = light + text[light..].find("radius = ").unwrap();
    let end = radius + text[radius..].find('\n').unwrap();
    let tiny_light = format!("{}radius = 1e-19{}", &text[..radius], &text[end..]);
    let sphere = text.find("type = \"sphere\"").unwrap();
    let r = sphere + text[sphere..].find("radius = ").unwrap();
    let r_end = r + text[r..].find('\n').unwrap();
    let huge_sphere = format!("{}radius = 1e20{}", &text[..r], &text[r_end..]);
    let focus = text.replacen("[camera]", "[camera]\nfocus_distance = 1e20\naperture_radius = 0.1", 1);
    for (name, t, words) in [
        ("light.toml", tiny_light, vec!["light.toml", "lights[0].radius", "1e-19"]),
        ("sphere.toml", huge_sphere, vec!["sphere.toml", ".radius", "1e20"]),
        ("focus.toml", focus, vec!["focus.toml", "camera.focus_distance", "1e20"]),
    ] {
        std::fs::write(d.0.join(name), t).unwrap();
        refused(&render(&d.p(name), &["--out", &d.p("x.png")]), &words);
    }
    assert!(!d.0.join("x.png").exists());
}

#[test]
fn smaller_defects() {
    let d = Dir::new("smaller");
    // An empty file or a text file is no mesh.
    std::fs::write(d.0.join("m.obj"), "").unwrap();
    refused(&render(&d.p("m.toml"), &["--out", &d.p("x.png")]), &["m.toml", "m.obj", "no faces"]);
    std::fs::copy("/etc/passwd", d.0.join("m.obj")).unwrap();
    refused(&render(&d.p("m.toml"), &["--out", &d.p("x.png")]), &["m.obj"]);
    // An OS error is printed once.
    let err = refused(&run(&["verify", &d.p("none.exr")]), &["none.exr"]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let err = refused(&run(&["merge", &d.p("none.exr"), "--out", &d.p("x.png")]), &["none.exr"]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    // A temporary file of a killed writer (a process id no process can have) is cleaned up.
    let stale = d.0.join(".x.png.4294967295.tmp");
    std::fs::write(&stale, b"half a png").unwrap();
    ok(&render(&d.p("s.toml"), &["--out", &d.p("x.png")]));
    assert!(!stale.exists(), "the stale temporary file is still there");
    d.no_temp_files();
    // Bad integers in a scene name their field.
    let text = std::fs::read_to_string(d.0.join("s.toml")).unwrap();
    std::fs::write(d.0.join("neg.toml"), text.replacen("spp = ", "spp = -1 #", 1)).unwrap();
    refused(&render(&d.p("neg.toml"), &["--out", &d.p("y.png")]), &["neg.toml", "field `render.spp`", "-1"]);
}

#[test]
fn a_full_disk_fails_the_write_cleanly() {
    // A file size limit of one block (SIGXFSZ ignored) makes the partial's write fail as on a
    // full disk: the error names the file and no temporary file is left.
    let d = Dir::new("disk-full");
    let before = d.snapshot();
    let script = format!(
        "trap '' XFSZ; ulimit -f 1; exec '{}' render '{}' --samples 0..2 --width 64 --height 64 --quiet --partial '{}'",
        env!("CARGO_BIN_EXE_penumbra"),
        d.p("s.toml"),
        d.p("p.exr")
    );
    let out = Command::new("bash").args(["-c", &script]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("p.exr") && err.contains("File too large"), "{err}");
    assert_eq!(d.snapshot(), before);
    d.no_temp_files();
}

#[test]
fn adaptive_states_and_tile_specs_are_checked_before_work() {
    let d = Dir::new("adaptive");
    let s = d.p("s.toml");
    fn with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
        [&["--noise", "0.05"][..], extra].concat()
    }
    ok(&render(&s, &with(&["--tiles", "0/2", "--partial", &d.p("r1a.exr")])));
    ok(&render(&s, &with(&["--tiles", "1/2", "--partial", &d.p("r1b.exr")])));
    ok(&run(&["merge", &d.p("r1a.exr"), &d.p("r1b.exr"), "--partial", &d.p("state.exr"), "--quiet"]));
    ok(&render(&s, &with(&["--resume", &d.p("state.exr"), "--tiles", "0/1", "--partial", &d.p("r2.exr")])));
    let mut bad = std::fs::read(d.0.join("state.exr")).unwrap();
    let at = bad.len() - 40;
    bad[at] ^= 0x5a;
    std::fs::write(d.0.join("bad.exr"), &bad).unwrap();
    let before = d.snapshot();
    let part = d.p("part.exr");
    refused(&render(&s, &with(&["--resume", &d.p("bad.exr"), "--tiles", "0/2", "--partial", &part])), &["bad.exr"]);
    refused(&render(&s, &with(&["--resume", "/dev/zero", "--tiles", "0/2", "--partial", &part])), &["/dev/zero"]);
    refused(
        &render(&s, &with(&["--resume", &d.p("state.exr"), "--partial", &d.p("state.exr")])),
        &["--partial", "state.exr"],
    );
    refused(
        &render(&s, &with(&["--resume", &d.p("r2.exr"), "--tiles", "0/2", "--partial", &part])),
        &["r2.exr", "merge them"],
    );
    refused(&render(&s, &["--resume", &d.p("state.exr"), "--partial", &part]), &["--resume", "--noise"]);
    for spec in ["2/2", "0/0", "1..1", "a/2", "9..99999"] {
        refused(
            &render(&s, &with(&["--resume", &d.p("state.exr"), "--tiles", spec, "--partial", &part])),
            &["--tiles"],
        );
    }
    // (The 8x6 image is one tile, which share 1 of 2 holds: its work's midpoint is at 1/2.)
    refused(&run(&["merge", &d.p("r1b.exr"), &d.p("r1b.exr"), "--partial", &part]), &["r1b.exr", "both hold tiles"]);
    refused(&run(&["merge", &d.p("r2.exr"), "--out", &d.p("x.png")]), &["not a whole adaptive state", "merge them"]);
    assert_eq!(d.snapshot(), before);
    d.no_temp_files();
}
