//! The BVH against brute force: random triangles, spheres and quads, empty and degenerate sets.

use glam::Vec3A;
use penumbra_core::accel::{Accel, Owner, Primitive};
use penumbra_core::sampling::{PixelSampler, SamplerKind};
use penumbra_core::shape::Shape;
use penumbra_core::stats::Stats;

struct Rng(PixelSampler, u32);
impl Rng {
    fn new(seed: u64) -> Self {
        Self(PixelSampler::new(SamplerKind::Independent, seed), 0)
    }
    fn f(&mut self) -> f32 {
        if self.1.is_multiple_of(64) {
            self.0.start(self.1 / 64, 0);
        }
        self.1 += 1;
        self.0.get_1d()
    }
    fn v(&mut self, s: f32) -> Vec3A {
        Vec3A::new(self.f() - 0.5, self.f() - 0.5, self.f() - 0.5) * s
    }
}

fn random_prims(rng: &mut Rng, n: usize, degenerate: bool, moving: bool) -> Vec<Primitive> {
    (0..n)
        .map(|i| {
            let c = rng.v(20.0);
            let shape = match i % 3 {
                0 => {
                    let (a, b) = (rng.v(2.0), if degenerate && i % 2 == 0 { Vec3A::ZERO } else { rng.v(2.0) });
                    Shape::Triangle { v0: c, e1: a, e2: b, normals: u32::MAX, uvs: u32::MAX }
                }
                1 => Shape::Sphere { center: c, radius: 0.05 + rng.f() },
                _ => {
                    let (u, v) = (rng.v(3.0), rng.v(3.0));
                    Shape::Quad { corner: c, edge_u: u, edge_v: v, normal: u.cross(v).normalize_or_zero() }
                }
            };
            let velocity = if moving { rng.v(4.0) } else { Vec3A::ZERO };
            Primitive { shape, velocity, owner: Owner::Surface(i as u32) }
        })
        .collect()
}

/// `n` random triangles (static unless `moving`), then one sphere and one quad: a small mesh
/// beside other shapes.
fn mesh_and_shapes(rng: &mut Rng, n: usize, moving: bool) -> Vec<Primitive> {
    let mut prims: Vec<Primitive> = (0..n)
        .map(|i| {
            let (v0, e1, e2) = (rng.v(8.0), rng.v(4.0), rng.v(4.0));
            let velocity = if moving && i % 2 == 0 { rng.v(2.0) } else { Vec3A::ZERO };
            Primitive {
                shape: Shape::Triangle { v0, e1, e2, normals: u32::MAX, uvs: u32::MAX },
                velocity,
                owner: Owner::Surface(i as u32),
            }
        })
        .collect();
    let mut rest = random_prims(rng, 3, false, false);
    prims.extend(rest.drain(1..));
    prims
}

fn check(accel: &Accel, rng: &mut Rng, rays: usize, moving: bool) {
    let mut stats = Stats::default();
    for _ in 0..rays {
        let o = rng.v(40.0);
        let d = (rng.v(2.0) + Vec3A::splat(1e-3)).normalize();
        let time = if moving { rng.f() } else { 0.0 };
        let bvh = accel.intersect(o, d, 0.0, f32::INFINITY, time, &mut stats).map(|h| h.surface.t);
        let brute = accel.intersect_brute_force(o, d, 0.0, f32::INFINITY, time).map(|(t, _)| t);
        match (bvh, brute) {
            (None, None) => {}
            (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-4 * b.max(1.0), "closest hit {a} vs brute force {b}"),
            other => panic!("BVH and brute force disagree: {other:?} for o={o} d={d}"),
        }
        let tmax = brute.unwrap_or(50.0) * 0.999;
        let occl = accel.occluded(o, d, 0.0, tmax, time, &mut stats);
        let brute_occl = accel.intersect_brute_force(o, d, 0.0, tmax, time).is_some();
        assert_eq!(occl, brute_occl, "occlusion differs for o={o} d={d} tmax={tmax}");
    }
}

#[test]
fn bvh_matches_brute_force_on_random_primitives() {
    let mut rng = Rng::new(1);
    for n in [1usize, 2, 3, 7, 100, 2000] {
        let accel = Accel::build(random_prims(&mut rng, n, false, false), vec![], vec![], 0.0, 0.0);
        check(&accel, &mut rng, 2000, false);
    }
}

/// A small mesh is tested four triangles at a time in the flat loop (no BVH) and finds exactly
/// what testing every primitive finds; a few more triangles take the BVH.
#[test]
fn small_meshes_take_the_flat_loop_and_match_brute_force() {
    let mut rng = Rng::new(5);
    for (n, moving, flat) in [
        (1usize, false, true),
        (5, false, true),
        (12, false, true),
        (24, false, true),
        (32, false, true),
        (33, false, false),
        (6, true, true),
    ] {
        let accel = Accel::build(mesh_and_shapes(&mut rng, n, moving), vec![], vec![], 0.0, 1.0);
        assert_eq!(accel.is_flat(), flat, "{n} triangles");
        check(&accel, &mut rng, 3000, moving);
    }
}

#[test]
fn bvh_bounds_cover_motion() {
    let mut rng = Rng::new(2);
    let accel = Accel::build(random_prims(&mut rng, 500, false, true), vec![], vec![], 0.0, 1.0);
    check(&accel, &mut rng, 3000, true);
}

#[test]
fn empty_and_degenerate_inputs() {
    let mut stats = Stats::default();
    let empty = Accel::build(vec![], vec![], vec![], 0.0, 0.0);
    assert!(empty.intersect(Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY, 0.0, &mut stats).is_none());
    assert!(!empty.occluded(Vec3A::ZERO, Vec3A::Z, 0.0, f32::INFINITY, 0.0, &mut stats));
    let mut rng = Rng::new(3);
    // Zero-area triangles never report hits, and do not break the build.
    let accel = Accel::build(random_prims(&mut rng, 300, true, false), vec![], vec![], 0.0, 0.0);
    check(&accel, &mut rng, 2000, false);
    // All primitives at one point.
    let same: Vec<Primitive> = (0..50)
        .map(|i| Primitive {
            shape: Shape::Sphere { center: Vec3A::new(1.0, 2.0, 3.0), radius: 0.5 },
            velocity: Vec3A::ZERO,
            owner: Owner::Surface(i),
        })
        .collect();
    let accel = Accel::build(same, vec![], vec![], 0.0, 0.0);
    let h = accel.intersect(Vec3A::new(1.0, 2.0, -3.0), Vec3A::Z, 0.0, f32::INFINITY, 0.0, &mut stats).unwrap();
    assert!((h.surface.t - 5.5).abs() < 1e-5);
}

/// Four shadow rays at once (`Accel::occluded4`, used for split light samples) answer as four
/// single rays (`Accel::occluded_from`), lane by lane, for flat scenes (spheres four wide) and
/// BVH scenes, with inactive lanes, an ignored owner and a skipped primitive. Rays whose
/// distances are within rounding of a surface may legitimately differ; they are counted and
/// must stay rare.
#[test]
fn four_ray_occlusion_matches_single_rays() {
    use glam::{BVec4A, Vec4};
    use penumbra_core::accel::NO_PRIM;
    let mut rng = Rng::new(41);
    let mut stats = Stats::default();
    for (n, moving, mesh) in
        [(6usize, false, false), (8, false, false), (7, true, false), (300, false, false), (14, false, true)]
    {
        let prims = if mesh { mesh_and_shapes(&mut rng, n, moving) } else { random_prims(&mut rng, n, false, moving) };
        let targets: Vec<Vec3A> = prims
            .iter()
            .map(|p| match p.shape {
                Shape::Sphere { center, .. } => center,
                Shape::Quad { corner, edge_u, edge_v, .. } => corner + 0.5 * (edge_u + edge_v),
                Shape::Triangle { v0, e1, e2, .. } => v0 + (e1 + e2) / 3.0,
                Shape::Instance { lo, hi, .. } => (lo + hi) * 0.5,
            })
            .collect();
        let accel = Accel::build(prims, Vec::new(), Vec::new(), 0.0, 1.0);
        let (mut tested, mut near_ties, mut blocked) = (0, 0, 0);
        for r in 0..2000 {
            let o = rng.v(30.0);
            // Half the rays aimed near a primitive, so that many are blocked.
            let dirs: Vec<Vec3A> = (0..4)
                .map(|_| {
                    let t = targets[((rng.f() * targets.len() as f32) as usize).min(targets.len() - 1)];
                    let aim = if rng.f() < 0.5 { t - o + rng.v(1.0) } else { rng.v(2.0) };
                    (aim + Vec3A::splat(1e-3)).normalize()
                })
                .collect();
            let tmax = Vec4::new(rng.f() * 40.0, rng.f() * 40.0, 1e-3, 60.0);
            let active = BVec4A::new(true, r % 3 != 0, true, r % 5 != 0);
            let ignore = (r % 2 == 0).then_some(Owner::Surface(1));
            let from = if r % 4 == 0 { 2 } else { NO_PRIM };
            let time = if moving { rng.f() } else { 0.0 };
            let d = [0, 1, 2].map(|c| Vec4::new(dirs[0][c], dirs[1][c], dirs[2][c], dirs[3][c]));
            let four = accel.occluded4(o, d, tmax, active, time, ignore, from, &mut stats).bitmask();
            for l in 0..4 {
                let one = active.bitmask() & (1 << l) != 0
                    && accel.occluded_from(o, dirs[l], 0.0, tmax[l], time, ignore, from, &mut stats);
                tested += 1;
                blocked += usize::from(one);
                if (four & (1 << l) != 0) != one {
                    // Allowed only at a hit within rounding of tmax.
                    let t = accel
                        .intersect_brute_force(o, dirs[l], 0.0, f32::INFINITY, time)
                        .map_or(f32::INFINITY, |h| h.0);
                    assert!(
                        (t - tmax[l]).abs() <= 1e-3 * tmax[l].max(1.0),
                        "lane {l}: {} vs {one}, o={o} d={}",
                        four & (1 << l) != 0,
                        dirs[l]
                    );
                    near_ties += 1;
                }
            }
        }
        assert!(near_ties * 1000 < tested, "{near_ties} of {tested} lanes differ");
        assert!(blocked > tested / 50 && blocked < tested / 2, "{n} prims: {blocked} of {tested} lanes blocked");
    }
}
