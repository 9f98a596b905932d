//! Environment maps: the importance sampler against its pdf (chi-square over texels), the
//! density integrating to one, irradiance under a constant map (π·L), and the distributed and
//! path tracers agreeing on a floor lit by a map.

use crate::common;

use common::{ALPHA, CHI2_TESTS, chi2_p_value, uniforms};
use glam::Vec3A;
use penumbra_core::Scene;
use penumbra_core::light::EnvironmentLight;

/// A 16×8 map with a bright 2-texel sun and a dim sky, in linear values.
fn sunny() -> EnvironmentLight {
    let (w, h) = (16, 8);
    let mut rgb = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let v = if y == 2 && (x == 5 || x == 6) {
                50.0
            } else if y < 4 {
                0.3 + 0.05 * x as f32
            } else {
                0.1
            };
            rgb.extend([v, v * 0.9, v * 0.8]);
        }
    }
    EnvironmentLight::new(w, h, &rgb, 1.0, 25.0).unwrap()
}

#[test]
fn sampled_directions_follow_the_map_and_its_density() {
    let env = sunny();
    // Cells: 24×40 in (θ, φ), not aligned with the texels (16×8, turned by 25°), so the
    // distribution within texels is tested too.
    let (nc, np) = (24usize, 40usize);
    let cell = |w: Vec3A| {
        let c = ((w.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI * nc as f32) as usize).min(nc - 1);
        let phi = (w.x.atan2(-w.z)).rem_euclid(std::f32::consts::TAU);
        let p = ((phi / std::f32::consts::TAU * np as f32) as usize).min(np - 1);
        c * np + p
    };
    let n = 400_000u64;
    let mut counts = vec![0u64; nc * np];
    for u in uniforms(5, n as usize) {
        let (w, pdf, _) = env.sample(u);
        assert!((w.length() - 1.0).abs() < 1e-4 && pdf > 0.0, "{u} {w} {pdf}");
        counts[cell(w)] += 1;
    }
    // Expected: the pdf integrated over each cell on a 24×24 grid in θ and φ (dω = sin θ dθ dφ).
    let sub = 24;
    let mut expect = vec![0.0f64; nc * np];
    for (k, e) in expect.iter_mut().enumerate() {
        let (c, p) = (k / np, k % np);
        for i in 0..sub {
            for j in 0..sub {
                let theta = (c as f64 + (i as f64 + 0.5) / sub as f64) / nc as f64 * std::f64::consts::PI;
                let phi = (p as f64 + (j as f64 + 0.5) / sub as f64) / np as f64 * std::f64::consts::TAU;
                let (s, y) = theta.sin_cos();
                let w = Vec3A::new((s * phi.sin()) as f32, y as f32, (-s * phi.cos()) as f32);
                let d_omega =
                    s * (std::f64::consts::PI / (nc * sub) as f64) * (std::f64::consts::TAU / (np * sub) as f64);
                *e += f64::from(env.pdf(w)) * d_omega;
            }
        }
    }
    let total: f64 = expect.iter().sum();
    assert!((total - 1.0).abs() < 2e-3, "the pdf integrates to {total}");
    let (pv, stat, dof) = chi2_p_value(&counts, &expect, n);
    assert!(pv > ALPHA / CHI2_TESTS, "environment: statistic {stat:.1} on {dof} dof, p = {pv:.2e}");
}

#[test]
fn a_constant_map_gives_irradiance_pi_l() {
    let env = EnvironmentLight::new(8, 4, &[2.0; 8 * 4 * 3], 1.0, 0.0).unwrap();
    let from = penumbra_core::light::Light::Environment(env);
    let f = from.seen_from(Vec3A::ZERO).unwrap();
    let n = Vec3A::new(0.3, 0.8, 0.2).normalize();
    let (mut sum, mut sum2, count) = (0.0f64, 0.0f64, 200_000);
    for u in uniforms(9, count) {
        let s = f.sample(u);
        let v = f64::from(s.weight.x * s.wi.dot(n).max(0.0));
        sum += v;
        sum2 += v * v;
    }
    let mean = sum / count as f64;
    let se = ((sum2 / count as f64 - mean * mean) / count as f64).sqrt();
    let exact = std::f64::consts::PI * 2.0;
    assert!((mean - exact).abs() < 4.0 * se, "{mean} ± {se} vs {exact}");
}

#[test]
fn distributed_and_path_tracers_agree_under_an_environment_map() {
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/models");
    let mean = |integrator: &str, floor: &str| {
        let text = format!(
            "[render]\nwidth = 16\nheight = 12\nintegrator = \"{integrator}\"\nmax_depth = 2\n\
             [camera]\nposition = [0, 1.5, 3]\nlook_at = [0, 0.3, 0]\n\
             [environment]\nfile = \"sky.png\"\nscale = 2\nrotate = 30\n\
             [materials.floor]\n{floor}\n\
             [[objects]]\ntype = \"quad\"\ncorner = [-3, 0, 3]\nedge_u = [6, 0, 0]\nedge_v = [0, 0, -6]\nmaterial = \"floor\"\n"
        );
        let scene = Scene::from_toml(&text, &models.join("inline.toml"), &penumbra_core::MeshCache::default())
            .unwrap_or_else(|e| panic!("{e}"));
        let (film, _) = common::render(&scene, 512, penumbra_core::SamplerKind::Sobol, 2);
        let n = 16 * 12;
        (0..n).map(|i| f64::from(film.mean(i).x)).sum::<f64>() / n as f64
    };
    for floor in ["diffuse = [0.5, 0.5, 0.5]", "diffuse = [0.4, 0.4, 0.4]\nk_reflected = 0.4\ngloss_n = 30"] {
        let (d, p) = (mean("distributed", floor), mean("path", floor));
        assert!((d - p).abs() < 0.01 * d, "{floor}: distributed {d} vs path {p}");
    }
}

/// A 16×8 map of coloured texels (a reddish sun, a bluish sky, a brown ground).
fn coloured() -> (usize, usize, Vec<f32>) {
    let (w, h) = (16, 8);
    let mut rgb = Vec::new();
    for y in 0..h {
        for x in 0..w {
            rgb.extend(if y == 2 && (x == 5 || x == 6) {
                [40.0, 20.0, 8.0]
            } else if y < 4 {
                [0.2, 0.3 + 0.02 * x as f32, 0.6]
            } else {
                [0.15, 0.1, 0.05]
            });
        }
    }
    (w, h, rgb)
}

#[test]
fn environment_photons_carry_its_power_in_expectation() {
    let (w, h, rgb) = coloured();
    let (center, r) = (Vec3A::new(0.5, 0.0, -1.0), 2.0f32);
    let env = EnvironmentLight::new(w, h, &rgb, 1.0, 40.0).unwrap().around(center, r);
    // Φ = πR²·∫L dω, the integral with each texel's exact solid angle (2π/W)(cos θ₀ − cos θ₁).
    let mut exact = [0.0f64; 3];
    for y in 0..h {
        let (t0, t1) = (y as f64 / h as f64 * std::f64::consts::PI, (y + 1) as f64 / h as f64 * std::f64::consts::PI);
        let d_omega = std::f64::consts::TAU / w as f64 * (t0.cos() - t1.cos());
        for x in 0..w {
            for c in 0..3 {
                exact[c] += f64::from(rgb[3 * (y * w + x) + c]) * d_omega * std::f64::consts::PI * f64::from(r * r);
            }
        }
    }
    let power = env.power();
    for c in 0..3 {
        // The sampler's sin θ per row is the midpoint rule of the exact solid angle.
        assert!((f64::from(power[c]) - exact[c]).abs() < 0.01 * exact[c], "channel {c}: {} vs {}", power[c], exact[c]);
    }
    // n photons of flux Φ/n × tint sum to Φ within noise, from the disk facing their direction.
    let n = 200_000;
    let mut sum = [0.0f64; 3];
    let us: Vec<_> = uniforms(21, 2 * n).collect();
    for k in 0..n {
        let (o, d, tint) = env.sample_emission(us[2 * k], us[2 * k + 1]);
        assert!((d.length() - 1.0).abs() < 1e-5);
        let along = (o - center).dot(-d);
        let across = (o - center + d * along).length();
        assert!((along - r).abs() < 1e-4 * r && across <= r * (1.0 + 1e-5), "origin {o}, direction {d}");
        for c in 0..3 {
            sum[c] += f64::from(power[c] * tint[c]) / n as f64;
        }
    }
    for c in 0..3 {
        let p = f64::from(power[c]);
        assert!((sum[c] - p).abs() < 0.01 * p, "channel {c}: photons carry {} W, the map {p} W", sum[c]);
    }
    // Before it knows the scene's bounds, a map has no power (and no photons).
    assert_eq!(EnvironmentLight::new(w, h, &rgb, 1.0, 0.0).unwrap().power(), Vec3A::ZERO);
}

/// A scene of a floor and a wall under the coloured map, written as an EXR beside it in `dir`.
fn room_under_exr_map(dir: &std::path::Path, integrator: &str) -> Scene {
    let (w, h, rgb) = coloured();
    penumbra_core::image_io::write_exr(&dir.join("sky.exr"), w as u32, h as u32, &rgb, &[]).unwrap();
    let text = format!(
        "[render]\nwidth = 16\nheight = 12\nintegrator = \"{integrator}\"\nmax_depth = 3\nphotons = 20000\n\
         [camera]\nposition = [0, 1.5, 3]\nlook_at = [0, 0.3, 0]\n\
         [environment]\nfile = \"sky.exr\"\nrotate = 40\n\
         [materials.white]\ndiffuse = [0.7, 0.7, 0.7]\n\
         [[objects]]\ntype = \"quad\"\ncorner = [-2, 0, 2]\nedge_u = [4, 0, 0]\nedge_v = [0, 0, -4]\nmaterial = \"white\"\n\
         [[objects]]\ntype = \"quad\"\ncorner = [-2, 0, -1]\nedge_u = [4, 0, 0]\nedge_v = [0, 2, 0]\nmaterial = \"white\"\n"
    );
    Scene::from_toml(&text, &dir.join("room.toml"), &penumbra_core::MeshCache::default())
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn an_exr_map_emits_photons_and_the_photon_integrator_sees_its_indirect_light() {
    use penumbra_core::photon::{PhotonMap, PhotonSetup};
    // The maps' scratch folder, removed at the end of the test.
    let tmp = tempfile::Builder::new().prefix("penumbra-env-exr-").tempdir().unwrap();
    let scene = room_under_exr_map(tmp.path(), "photon");
    let env = scene.environment.map(|i| &scene.lights[i as usize]).expect("the map is a light");
    let power = env.power();
    let s = penumbra_core::RenderSettings::from_scene(&scene);
    let setup = PhotonSetup::new(&scene, &s).expect("a map over diffuse surfaces makes photons");
    let map = PhotonMap::build(&scene, &setup, 0, 2, &mut penumbra_core::Stats::default());
    for c in 0..3 {
        let p = f64::from(power[c]);
        assert!((map.emitted[c] - p).abs() < 0.02 * p, "channel {c}: emitted {} W, the map {p} W", map.emitted[c]);
    }
    // The light between floor and wall: photons (final gather) against the path tracer.
    let mean = |scene: &Scene, spp: u32| {
        let (film, _) = common::render(scene, spp, penumbra_core::SamplerKind::Sobol, 2);
        (0..16 * 12).map(|i| f64::from(film.mean(i).y)).sum::<f64>() / (16.0 * 12.0)
    };
    let (photon, path) = (mean(&scene, 64), mean(&room_under_exr_map(tmp.path(), "path"), 512));
    let direct_only = mean(&room_under_exr_map(tmp.path(), "distributed"), 64);
    eprintln!("room under an EXR map, mean green: photon {photon:.5}, path {path:.5}, distributed {direct_only:.5}");
    assert!((photon - path).abs() < 0.02 * path, "photon {photon} vs path {path}");
    assert!(path - direct_only > 0.05 * path, "the scene has indirect light: {direct_only} vs {path}");
}
