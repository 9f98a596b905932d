//! Saves frames of the progressive [`Renderer`] as it refines a scene, as the viewer would
//! show them: `progressive_frames SCENE INTEGRATOR OUT_PREFIX [W H] [SPP...]` writes
//! `OUT_PREFIX-<spp>.png` for each listed spp (default 1 4 16 64).
//!
//! `cargo run --release -p penumbra-core --example progressive_frames -- assets/caustic.toml photon /tmp/c 240 160`
use penumbra_core::{Display, IntegratorKind, RenderSettings, Renderer, Scene, Target, ToneMap};
use std::sync::Arc;
use std::time::Duration;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = Arc::new(Scene::load(std::path::Path::new(&a[1])).expect("scene"));
    let mut s = RenderSettings::from_scene(&scene);
    s.integrator = IntegratorKind::from_name(&a[2]).expect("integrator name");
    if a.len() > 5 {
        s.width = a[4].parse().expect("width");
        s.height = a[5].parse().expect("height");
    }
    let mut stops: Vec<u32> = a.iter().skip(6).map(|x| x.parse().expect("spp")).collect();
    if stops.is_empty() {
        stops = vec![1, 4, 16, 64];
    }
    let r = Renderer::new(scene, s, penumbra_core::default_threads());
    r.set_target(Target { spp: stops.last().copied(), rel_error: None });
    for &spp in &stops {
        // Pass sizes are 1, 1, 2, 4, 8, 8, ...: wait for the first frame with at least `spp`.
        let f = r.wait_for_spp(spp, Duration::from_secs(600)).expect("frame");
        let rgba = Display { exposure: 0.0, tonemap: ToneMap::Clamp }.apply(&f.rgb);
        let path = format!("{}-{spp}.png", a[3]);
        penumbra_core::image_io::write_png(std::path::Path::new(&path), f.width, f.height, &rgba, &[])
            .expect("write png");
        println!("{path}: {} spp after {:.2} s, {} photons", f.spp, f.elapsed.as_secs_f64(), f.stats.photons);
    }
}
