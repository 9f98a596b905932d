//! Shared helpers of the core's integration tests: a chi-square goodness-of-fit harness and
//! small scene builders.
#![allow(dead_code)]

use penumbra_core::sampling::{PixelSampler, SamplerKind};

/// Upper regularised incomplete gamma Q(a, x) (Numerical Recipes §6.2: series for x < a+1,
/// Lentz continued fraction otherwise).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - gln).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - gln).exp() * h
    }
}

/// ln Γ(x) (Lanczos, g = 7).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Pearson's chi-square test of observed counts against expected probabilities, pooling
/// cells whose expected count is below 5 (as Mitsuba's chi2.py does). Returns the p-value.
pub fn chi2_p_value(observed: &[u64], expected_prob: &[f64], n: u64) -> (f64, f64, usize) {
    assert_eq!(observed.len(), expected_prob.len());
    let mut cells: Vec<(f64, f64)> =
        observed.iter().zip(expected_prob).map(|(&o, &p)| (o as f64, p * n as f64)).collect();
    cells.sort_by(|a, b| a.1.partial_cmp(&b.1).unwrap());
    let (mut pooled_o, mut pooled_e) = (0.0, 0.0);
    let mut stat = 0.0;
    let mut dof = 0usize;
    for (o, e) in cells {
        if e < 5.0 || pooled_e > 0.0 && pooled_e < 5.0 {
            pooled_o += o;
            pooled_e += e;
            if pooled_e >= 5.0 {
                stat += (pooled_o - pooled_e).powi(2) / pooled_e;
                dof += 1;
                pooled_o = 0.0;
                pooled_e = 0.0;
            }
            continue;
        }
        if e == 0.0 {
            assert!(o == 0.0, "a sample fell into a cell of probability 0");
            continue;
        }
        stat += (o - e).powi(2) / e;
        dof += 1;
    }
    if pooled_e > 0.0 {
        stat += (pooled_o - pooled_e).powi(2) / pooled_e.max(1e-300);
        dof += 1;
    }
    let dof = dof.saturating_sub(1).max(1);
    (gamma_q(dof as f64 / 2.0, stat / 2.0), stat, dof)
}

/// Number of chi-square tests in the suite, for the Bonferroni-corrected significance.
pub const CHI2_TESTS: f64 = 18.0;
/// Family-wise significance level.
pub const ALPHA: f64 = 0.01;

/// Simpson integration of `f` over [a, b] with `n` (even) intervals, in f64.
pub fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let n = n + n % 2;
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// Draws `n` pairs of independent uniforms from the PCG sampler with a fixed seed.
pub fn uniforms(seed: u64, n: usize) -> impl Iterator<Item = glam::Vec2> {
    let mut s = PixelSampler::new(SamplerKind::Independent, seed);
    (0..n).map(move |i| {
        s.start((i / 65_536) as u32, (i % 65_536) as u32);
        s.get_2d()
    })
}

/// A chi-square test of a rotationally symmetric direction sampler around +z.
///
/// `density(θ)` is the pdf per steradian written independently in f64 (from the formula);
/// cells are `n_theta` equal θ bins on [0, θmax] times `n_phi` φ bins, plus one cell for
/// θ > θmax. Also checks that the density integrates to 1 over the sphere.
pub fn chi2_symmetric_lobe(
    name: &str,
    sample: impl Fn(glam::Vec2) -> glam::Vec3A,
    density: impl Fn(f64) -> f64 + Copy,
    theta_max: f64,
    n_samples: usize,
) {
    let (n_theta, n_phi) = (40usize, 12usize);
    let total = simpson(|t| density(t) * 2.0 * std::f64::consts::PI * t.sin(), 0.0, std::f64::consts::PI, 200_000);
    assert!((total - 1.0).abs() < 1e-4, "{name}: the pdf integrates to {total}, not 1");
    let mut probs = Vec::with_capacity(n_theta * n_phi + 1);
    let dt = theta_max / n_theta as f64;
    let mut inside = 0.0;
    for i in 0..n_theta {
        let p =
            simpson(|t| density(t) * 2.0 * std::f64::consts::PI * t.sin(), i as f64 * dt, (i + 1) as f64 * dt, 2000);
        inside += p;
        probs.extend(std::iter::repeat_n(p / n_phi as f64, n_phi));
    }
    probs.push((1.0 - inside).max(0.0));
    let mut counts = vec![0u64; probs.len()];
    for u in uniforms(0x5eed ^ name.len() as u64, n_samples) {
        let w = sample(u);
        assert!(w.is_finite(), "{name}: non-finite direction for u = {u}");
        let (x, y, z) = (f64::from(w.x), f64::from(w.y), f64::from(w.z));
        let theta = (x * x + y * y).sqrt().atan2(z);
        let phi = y.atan2(x).rem_euclid(2.0 * std::f64::consts::PI);
        let cell = if theta >= theta_max {
            probs.len() - 1
        } else {
            let ti = ((theta / dt) as usize).min(n_theta - 1);
            let pi = ((phi / (2.0 * std::f64::consts::PI) * n_phi as f64) as usize).min(n_phi - 1);
            ti * n_phi + pi
        };
        counts[cell] += 1;
    }
    let (p, stat, dof) = chi2_p_value(&counts, &probs, n_samples as u64);
    let threshold = ALPHA / CHI2_TESTS;
    assert!(
        p > threshold,
        "{name}: chi-square rejects the sampler: statistic {stat:.1} on {dof} dof, p = {p:.2e} < {threshold:.1e}"
    );
}

/// Builds a scene from TOML text (named `test.toml` in errors).
pub fn scene(text: &str) -> penumbra_core::Scene {
    penumbra_core::Scene::from_toml(text, std::path::Path::new("test.toml"), &penumbra_core::MeshCache::default())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Renders `spp` samples of a scene at its `[render]` size with the given sampler.
pub fn render(
    scene: &penumbra_core::Scene,
    spp: u32,
    sampler: SamplerKind,
    threads: usize,
) -> (penumbra_core::Film, penumbra_core::Stats) {
    let mut s = penumbra_core::RenderSettings::from_scene(scene);
    s.sampler = sampler;
    penumbra_core::render_range(scene, &s, 0..spp, threads, None)
}

/// Whether two films of `width` pixels a row have the same expectation: the chi-square of
/// their differences over 4x4 tiles (channel `c`), each by the sum of both films' variances
/// of the mean; returns (chi-square, tiles with a variance, p-value).
pub fn tile_chi_square(a: &penumbra_core::Film, b: &penumbra_core::Film, width: usize, c: usize) -> (f64, u32, f64) {
    let height = a.len() / width;
    let (mut chi2, mut dof) = (0.0, 0);
    for ty in 0..height / 4 {
        for tx in 0..width / 4 {
            let (mut d, mut v) = (0.0, 0.0);
            for y in ty * 4..ty * 4 + 4 {
                for x in tx * 4..tx * 4 + 4 {
                    let i = y * width + x;
                    d += f64::from(a.mean(i)[c] - b.mean(i)[c]);
                    v += f64::from(a.variance_of_mean(i)[c] + b.variance_of_mean(i)[c]);
                }
            }
            if v > 0.0 {
                chi2 += d * d / v;
                dof += 1;
            }
        }
    }
    (chi2, dof, gamma_q(f64::from(dof) / 2.0, chi2 / 2.0))
}

/// Means of `bw × bh` pixel blocks of `f` (all channels), row by row.
pub fn block_means(f: &penumbra_core::Film, bw: u32, bh: u32) -> Vec<f64> {
    let mut out = Vec::new();
    for by in 0..f.height / bh {
        for bx in 0..f.width / bw {
            let mut sum = 0f64;
            for y in by * bh..(by + 1) * bh {
                for x in bx * bw..(bx + 1) * bw {
                    sum += f64::from(f.mean((y * f.width + x) as usize).element_sum());
                }
            }
            out.push(sum / f64::from(3 * bw * bh));
        }
    }
    out
}

/// Mean of `xs` and the standard error of that mean.
pub fn mean_and_se(xs: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = xs.clone().count() as f64;
    let m = xs.clone().sum::<f64>() / n;
    let var = xs.map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// A glass box 1.6 wide and deep, 1.6 tall, standing on the floor at the origin, faces wound
/// outwards.
pub const BOX_OBJ: &str = "v -0.8 0 -0.8\nv 0.8 0 -0.8\nv 0.8 0 0.8\nv -0.8 0 0.8\n\
v -0.8 1.6 -0.8\nv 0.8 1.6 -0.8\nv 0.8 1.6 0.8\nv -0.8 1.6 0.8\n\
f 1 2 3\nf 1 3 4\nf 5 8 7\nf 5 7 6\nf 4 3 7\nf 4 7 8\nf 1 5 6\nf 1 6 2\nf 2 6 7\nf 2 7 3\nf 1 4 8\nf 1 8 5\n";

/// Writes [`BOX_OBJ`] as `box.obj` in folder `dir` (made if missing; the caller removes it)
/// and returns the file's path, for scenes that place the box.
pub fn box_obj_in(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).expect("temp dir");
    let file = dir.join("box.obj");
    std::fs::write(&file, BOX_OBJ).expect("box.obj written");
    file
}
