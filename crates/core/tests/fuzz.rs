//! Bounded fuzzing of every parser of untrusted input (issue 15): the scene parser, the peers
//! JSON parser, the OBJ loader and the partial decoder get mutated and generated inputs and
//! must answer each with a value or an error, never a panic, and never allocate more than
//! [`MAX_ALLOCATION`] at once. The corpus is fixed in size ([`CASES`] per parser, 10,000
//! inputs in all, from a fixed seed: the same inputs on every run) and runs in about half
//! a second on 2 cores, in every `cargo test`.
//!
//! The allocation bound is checked by a counting global allocator: the largest single request
//! any thread of this test binary makes. Before the partial decoder checked lengths against
//! the file size, one flipped byte asked for 26 GB.

use penumbra_core::adaptive::{AdaptiveTarget, render_adaptive};
use penumbra_core::partial::{Partial, PartialHeader, SampleSet};
use penumbra_core::scene::peers;
use penumbra_core::{MeshCache, RenderSettings, Scene, render_range};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::LazyLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The largest single allocation any input of this corpus (all under 64 KiB) may cause.
const MAX_ALLOCATION: usize = 64 << 20;

/// Inputs per parser (4 parsers: 10,000 inputs in all).
const CASES: u32 = 2500;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, recording the largest request.
struct Counting;

// SAFETY: every call is forwarded unchanged to `System`; only a size is recorded.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract is `System`'s.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn assert_allocations_bounded() -> Result<(), TestCaseError> {
    let largest = LARGEST.load(Ordering::Relaxed);
    prop_assert!(largest <= MAX_ALLOCATION, "an allocation of {largest} bytes (limit {MAX_ALLOCATION})");
    Ok(())
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(path)
}

/// Applies `edits` (position, token, bytes deleted) to `text`, on character boundaries.
fn mutate(text: &str, edits: &[(usize, usize, usize)], tokens: &[&str]) -> String {
    let mut text = text.to_string();
    for &(pos, tok, del) in edits {
        let mut p = pos % (text.len() + 1);
        while !text.is_char_boundary(p) {
            p -= 1;
        }
        let mut end = (p + del).min(text.len());
        while !text.is_char_boundary(end) {
            end += 1;
        }
        text.replace_range(p..end, tokens[tok % tokens.len()]);
    }
    text
}

/// Hostile values for numbers, strings and structure.
const TOKENS: [&str; 20] = [
    "nan",
    "-1",
    "0",
    "1e39",
    "-inf",
    "1e20",
    "1e-19",
    "1e-45",
    "4294967296",
    "18446744073709551615",
    "]",
    "[",
    "\"",
    "=",
    "\n",
    "\u{0}",
    "場景",
    "radius = 0",
    "{",
    "}",
];

/// Whatever builds must render a few pixels (distributed integrator, small and fast).
fn render_small(scene: &Scene) -> Result<(), TestCaseError> {
    let mut s = RenderSettings::from_scene(scene);
    s.width = 4;
    s.height = 3;
    s.integrator = penumbra_core::IntegratorKind::Distributed;
    let (film, _) = render_range(scene, &s, 0..1, 1, None);
    prop_assert!(film.to_rgb().iter().all(|v| v.is_finite()));
    Ok(())
}

static MESH_SCENE: LazyLock<(PathBuf, String)> = LazyLock::new(|| {
    let path = repo("tests/identity/scenes/many-lights-mesh.toml");
    let text = std::fs::read_to_string(&path).expect("identity scene");
    (path, text)
});

static PEERS: LazyLock<(PathBuf, String)> = LazyLock::new(|| {
    let path = repo("bench/variants/V3_two_lights.json");
    let text = std::fs::read_to_string(&path).expect("peers variant");
    (path, text)
});

/// A valid partial of a small render, the seed of the decoder's corpus.
static PARTIAL: LazyLock<Vec<u8>> = LazyLock::new(|| {
    let scene = Scene::load(&repo("assets/scene3.toml")).expect("scene3");
    let mut s = RenderSettings::from_scene(&scene);
    s.width = 12;
    s.height = 8;
    let (film, _) = render_range(&scene, &s, 0..2, 1, None);
    Partial::new(PartialHeader::new(&scene, &s, None, SampleSet::from_range(0..2)), film).encode().expect("encode")
});

/// A valid adaptive partial (the state after two rounds), the decoder's second seed.
static ADAPTIVE_PARTIAL: LazyLock<Vec<u8>> = LazyLock::new(|| {
    let scene = Scene::load(&repo("assets/scene3.toml")).expect("scene3");
    let mut s = RenderSettings::from_scene(&scene);
    s.width = 12;
    s.height = 8;
    let t = AdaptiveTarget { rel_error: 0.01, min_spp: 4, max_spp: 4, deadline: None };
    let r = render_adaptive(&scene, &s, &t, 1);
    r.state.to_partial(&PartialHeader::new(&scene, &s, None, SampleSet::default()), &t).encode().expect("encode")
});

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, rng_seed: RngSeed::Fixed(15), ..ProptestConfig::default() })]

    #[test]
    fn scene_parser(edits in proptest::collection::vec((0usize..6000, 0usize..20, 0usize..12), 1..8)) {
        let (path, text) = &*MESH_SCENE;
        let text = mutate(text, &edits, &TOKENS);
        match Scene::from_toml(&text, path, &MeshCache::default()) {
            Ok(scene) => render_small(&scene)?,
            Err(e) => prop_assert!(e.to_string().contains("many-lights-mesh.toml"), "{e}"),
        }
        assert_allocations_bounded()?;
    }

    #[test]
    fn peers_parser(edits in proptest::collection::vec((0usize..3000, 0usize..20, 0usize..12), 1..8)) {
        let (path, text) = &*PEERS;
        let text = mutate(text, &edits, &TOKENS);
        if let Ok(p) = peers::parse(&text, path) {
            match p.to_desc(path).and_then(|d| Scene::build(d, path, &MeshCache::default())) {
                Ok(scene) => render_small(&scene)?,
                Err(e) => prop_assert!(e.to_string().contains("V3_two_lights.json"), "{e}"),
            }
        }
        assert_allocations_bounded()?;
    }

    #[test]
    fn obj_loader(lines in proptest::collection::vec(
        prop_oneof![
            (any::<f32>(), any::<f32>(), any::<f32>()).prop_map(|(x, y, z)| format!("v {x} {y} {z}")),
            (-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0).prop_map(|(x, y, z)| format!("v {x} {y} {z}")),
            (-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0).prop_map(|(x, y, z)| format!("vn {x} {y} {z}")),
            proptest::collection::vec(-12i64..12, 0..6)
                .prop_map(|ix| format!("f {}", ix.iter().map(i64::to_string).collect::<Vec<_>>().join(" "))),
            (-12i64..12, -12i64..12, -12i64..12).prop_map(|(a, b, c)| format!("f {a}//{a} {b}//{b} {c}/{c}/{c}")),
            Just("f 1 2 99999999999".to_string()),
            Just("mtllib /etc/passwd".to_string()),
            Just("usemtl x".to_string()),
            Just("o obj".to_string()),
            "\\PC{0,40}",
        ],
        0..40,
    )) {
        let text = lines.join("\n");
        match MeshCache::parse_obj(text.as_bytes()) {
            Ok(mesh) => prop_assert!(mesh.triangles() > 0),
            Err(e) => prop_assert!(!e.is_empty()),
        }
        assert_allocations_bounded()?;
    }

    #[test]
    fn partial_decoder(
        flips in proptest::collection::vec((0usize..1 << 20, 0u8..=255), 1..6),
        words in proptest::collection::vec((0usize..1 << 20, any::<u32>()), 0..3),
        cut in proptest::option::of(0usize..1 << 20),
        adaptive in proptest::bool::ANY,
    ) {
        let seed = if adaptive { &*ADAPTIVE_PARTIAL } else { &*PARTIAL };
        let mut bytes = seed.clone();
        for (at, x) in flips {
            let n = bytes.len();
            bytes[at % n] ^= x.max(1);
        }
        for (at, w) in words {
            let at = at % (bytes.len() - 4);
            bytes[at..at + 4].copy_from_slice(&w.to_le_bytes());
        }
        if let Some(c) = cut {
            let n = bytes.len();
            bytes.truncate(c % n);
        }
        // A corrupted partial must be refused (the checksum covers header and pixels); a flip
        // the format cannot see (padding) may still decode, and then to the same samples.
        if let Ok(p) = Partial::decode(&bytes) {
            let original = Partial::decode(seed).expect("the seed decodes");
            prop_assert_eq!(p.header.canonical(), original.header.canonical());
            prop_assert!(p == original, "a corrupted partial decoded to other samples");
        }
        assert_allocations_bounded()?;
    }
}

#[test]
fn the_seed_partial_decodes() {
    let p = Partial::decode(&PARTIAL).expect("decode");
    assert_eq!(p.header.samples, SampleSet::from_range(0..2));
    let a = Partial::decode(&ADAPTIVE_PARTIAL).expect("decode the adaptive seed");
    assert_eq!(a.header.adaptive.as_ref().map(|h| h.round), Some(2));
    assert!(LARGEST.load(Ordering::Relaxed) <= MAX_ALLOCATION);
}
