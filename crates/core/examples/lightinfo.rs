fn main() {
    let p0 = std::env::args().nth(1).unwrap();
    let sc = penumbra_core::Scene::load(std::path::Path::new(&p0)).unwrap();
    let s = penumbra_core::RenderSettings::from_scene(&sc);
    let (f, _) = penumbra_core::render_range(&sc, &s, 0..16, 2, None);
    let m: f32 = (0..f.len()).map(|i| f.mean(i).x).sum::<f32>() / f.len() as f32;
    println!("mean {m} px0 {:?}", f.mean(0));
    let p = std::env::args().nth(1).unwrap();
    let scene = penumbra_core::Scene::load(std::path::Path::new(&p)).unwrap();
    for l in &scene.lights {
        println!("{l:?} power {:?}", l.power());
        let s = l
            .sample(glam::Vec3A::new(0.0, 0.0, -1.0), glam::Vec2::new(0.3, 0.6))
            .unwrap();
        println!("{s:?}");
    }
}
#[allow(dead_code)]
fn unused() {}
