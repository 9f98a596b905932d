fn main() {
    let p = std::env::args().nth(1).unwrap();
    let scene = penumbra_core::Scene::load(std::path::Path::new(&p)).unwrap();
    let mut st = penumbra_core::Stats::default();
    let x = glam::Vec3A::new(0.0, 0.0, -1.0);
    let origin = x + glam::Vec3A::Z * 1e-3;
    let mut occ = 0;
    for i in 0..20 {
        let u = glam::Vec2::new((i as f32 + 0.5) / 20.0, 0.3);
        let ls = scene.lights[0].sample(x, u).unwrap();
        let tmax = ls.dist * (1.0 - 1e-5) - 1e-3;
        let o = scene.accel.occluded(origin, ls.wi, 0.0, tmax, 0.0, &mut st);
        let h = scene
            .accel
            .intersect(origin, ls.wi, 0.0, f32::INFINITY, 0.0, &mut st);
        if o {
            occ += 1;
        }
        println!(
            "u {:.3} dist {:.4} occluded {o} hit t {:?} owner {:?}",
            u.x,
            ls.dist,
            h.map(|h| h.surface.t),
            h.map(|h| h.owner)
        );
    }
    println!("{occ}/20");
}
