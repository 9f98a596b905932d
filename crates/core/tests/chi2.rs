//! Chi-square goodness-of-fit tests of every sampled distribution against its pdf.
//! Densities are written here from the formulas (in f64), independently of the library.

use crate::common;

use common::{ALPHA, CHI2_TESTS, chi2_p_value, chi2_symmetric_lobe, uniforms};
use glam::{Vec2, Vec3A};
use penumbra_core::sampling::warp::{
    Cone, concentric_disk, cosine_power_lobe, cosine_power_lobe_pdf, gloss_lobe, gloss_lobe_pdf,
};
use std::f64::consts::PI;

/// The seed's gloss pdf: (N+2)/(8π)·cos^N(θ/2) over the whole sphere.
fn gloss_density(n: f64) -> impl Fn(f64) -> f64 + Copy {
    move |theta: f64| (n + 2.0) / (8.0 * PI) * (n * (theta / 2.0).cos().ln()).exp()
}

/// The seed's translucency pdf: (N+1)/(2π)·cos^N θ on the hemisphere.
fn translucency_density(n: f64) -> impl Fn(f64) -> f64 + Copy {
    move |theta: f64| if theta >= PI / 2.0 { 0.0 } else { (n + 1.0) / (2.0 * PI) * (n * theta.cos().ln()).exp() }
}

/// A θ range that holds all but e^-40 of a lobe of this width scale.
fn theta_range(scale: f64) -> f64 {
    (7.0 * scale).min(PI)
}

#[test]
fn gloss_lobe_matches_its_pdf_at_every_exponent() {
    for n in [0.0f32, 1.0, 10.0, 1e3, 1e6] {
        let nf = f64::from(n);
        // cos^N(θ/2) ≈ exp(-(N+2)θ²/8): width scale sqrt(8/(N+2)).
        let theta_max = theta_range((8.0 / (nf + 2.0)).sqrt());
        chi2_symmetric_lobe(&format!("gloss N={n}"), |u| gloss_lobe(n, u).0, gloss_density(nf), theta_max, 400_000);
    }
}

#[test]
fn the_density_a_gloss_sample_carries_is_that_of_its_direction() {
    for n in [0.0f32, 1.0, 10.0, 400.0, 1e3, 1e6, 1e9] {
        for i in 0..64 {
            for j in 0..8 {
                let u = Vec2::new((i as f32 + 0.5) / 64.0, (j as f32 + 0.5) / 8.0);
                let (w, pdf) = gloss_lobe(n, u);
                let of_w = gloss_lobe_pdf(n, w);
                assert!(
                    (pdf - of_w).abs() <= 1e-4 * of_w.max(pdf) + 1e-30,
                    "N={n} u={u}: {pdf} carried, {of_w} at the direction"
                );
            }
        }
    }
}

#[test]
fn gloss_pdf_function_agrees_with_the_formula() {
    for n in [0.0f32, 1.0, 10.0, 1e3, 1e6] {
        let f = gloss_density(f64::from(n));
        for theta in [0.0f64, 1e-3, 0.01, 0.3, 1.0, 2.5, 3.1] {
            let w = Vec3A::new(theta.sin() as f32, 0.0, theta.cos() as f32);
            let (lib, exact) = (f64::from(gloss_lobe_pdf(n, w)), f(theta));
            assert!((lib - exact).abs() <= 1e-3 * exact + 1e-30, "N={n} θ={theta}: {lib} vs {exact}");
        }
    }
}

#[test]
fn translucency_lobe_matches_its_pdf() {
    for n in [0.0f32, 1.0, 10.0, 1e3, 1e6] {
        let nf = f64::from(n);
        let theta_max = theta_range((2.0 / (nf + 1.0)).sqrt()).min(PI / 2.0);
        chi2_symmetric_lobe(
            &format!("translucency N={n}"),
            |u| cosine_power_lobe(n, u),
            translucency_density(nf),
            theta_max,
            400_000,
        );
        let w = Vec3A::new(0.3f32.sin(), 0.0, 0.3f32.cos());
        let (lib, exact) = (f64::from(cosine_power_lobe_pdf(n, w)), translucency_density(nf)(0.3));
        assert!((lib - exact).abs() <= 1e-3 * exact + 1e-30, "N={n}: {lib} vs {exact}");
    }
}

#[test]
fn sphere_light_cone_is_uniform_in_solid_angle() {
    // near (light of radius 1 at distance 1.05), far (distance 50) and tiny (distance 1e4).
    for (label, d) in [("near", 1.05f32), ("far", 50.0), ("tiny", 1e4)] {
        let cone = Cone::subtended_by_sphere(1.0, d);
        let sin_max = 1.0 / f64::from(d);
        let cos_max = (1.0 - sin_max * sin_max).sqrt();
        let solid = 2.0 * PI * sin_max * sin_max / (1.0 + cos_max);
        assert!((f64::from(cone.solid_angle()) - solid).abs() < 1e-5 * solid, "{label}");
        let theta_max = sin_max.asin();
        let density = move |t: f64| if t <= theta_max { 1.0 / solid } else { 0.0 };
        // Bin up to θmax itself (the overflow cell must stay empty).
        chi2_symmetric_lobe_exact(&format!("cone {label}"), |u| cone.sample(u), density, theta_max, solid);
    }
}

/// Like `chi2_symmetric_lobe` but for a density with compact support, where the sphere-wide
/// normalisation check is replaced by the closed-form solid angle.
fn chi2_symmetric_lobe_exact(
    name: &str,
    sample: impl Fn(Vec2) -> Vec3A,
    _density: impl Fn(f64) -> f64,
    theta_max: f64,
    solid: f64,
) {
    let (n_theta, n_phi, n) = (30usize, 12usize, 300_000usize);
    // Uniform in solid angle: the mass in [θa, θb] is 2π(cos θa - cos θb)/Ω; written with
    // 2 sin² halves to keep tiny cones exact.
    let one_minus_cos = |t: f64| 2.0 * (t / 2.0).sin().powi(2);
    let dt = theta_max / n_theta as f64;
    let mut probs = Vec::new();
    for i in 0..n_theta {
        let p = 2.0 * PI * (one_minus_cos((i + 1) as f64 * dt) - one_minus_cos(i as f64 * dt)) / solid;
        probs.extend(std::iter::repeat_n(p / n_phi as f64, n_phi));
    }
    let mut counts = vec![0u64; probs.len()];
    for u in uniforms(17, n) {
        let w = sample(u);
        let (x, y, z) = (f64::from(w.x), f64::from(w.y), f64::from(w.z));
        let theta = (x * x + y * y).sqrt().atan2(z);
        assert!(
            theta <= theta_max * (1.0 + 1e-4) + 1e-7,
            "{name}: direction outside the cone: θ = {theta} > {theta_max}"
        );
        let phi = y.atan2(x).rem_euclid(2.0 * PI);
        let ti = ((theta / dt) as usize).min(n_theta - 1);
        let pi = ((phi / (2.0 * PI) * n_phi as f64) as usize).min(n_phi - 1);
        counts[ti * n_phi + pi] += 1;
    }
    let (p, stat, dof) = chi2_p_value(&counts, &probs, n as u64);
    let threshold = ALPHA / CHI2_TESTS;
    assert!(p > threshold, "{name}: statistic {stat:.1} on {dof} dof, p = {p:.2e}");
}

#[test]
fn lens_disk_is_uniform_in_area() {
    // Cells equal in area: 10 rings equal in r² times 16 sectors.
    let (rings, sectors, n) = (10usize, 16usize, 320_000usize);
    let mut counts = vec![0u64; rings * sectors];
    for u in uniforms(99, n) {
        let p = concentric_disk(u);
        let r2 = f64::from(p.length_squared());
        assert!(r2 <= 1.0 + 1e-6);
        let phi = f64::from(p.y).atan2(f64::from(p.x)).rem_euclid(2.0 * PI);
        let ri = ((r2 * rings as f64) as usize).min(rings - 1);
        let si = ((phi / (2.0 * PI) * sectors as f64) as usize).min(sectors - 1);
        counts[ri * sectors + si] += 1;
    }
    let probs = vec![1.0 / (rings * sectors) as f64; rings * sectors];
    let (p, stat, dof) = chi2_p_value(&counts, &probs, n as u64);
    assert!(p > ALPHA / CHI2_TESTS, "lens disk: statistic {stat:.1} on {dof} dof, p = {p:.2e}");
}

#[test]
fn the_harness_rejects_a_wrong_sampler() {
    // Sampling N = 10 but claiming N = 12 must fail: the test can fail.
    let nf = 12.0;
    let res = std::panic::catch_unwind(|| {
        chi2_symmetric_lobe(
            "wrong",
            |u| gloss_lobe(10.0, u).0,
            gloss_density(nf),
            theta_range((8.0 / (nf + 2.0)).sqrt()),
            400_000,
        )
    });
    assert!(res.is_err(), "the chi-square harness accepted a mismatched pdf");
}
