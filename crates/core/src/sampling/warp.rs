//! Warps from uniform numbers to directions and points, each with its pdf.
//!
//! Directions are returned in a local frame whose +z axis is the lobe axis; callers rotate
//! them with [`crate::math::Frame`]. Every formula avoids `acos` of numbers near 1 and keeps
//! `1 - cos` in a cancellation-free form, so exponents up to 1e9 and lights subtending
//! 1e-12 sr stay exact.

use glam::{Vec2, Vec3A, Vec4};
use std::f32::consts::{FRAC_PI_4, PI, TAU};
use std::ops::{Add, Div, Mul, Sub};

/// Concentric square-to-disk map (Shirley and Chiu 1997): u in [0,1)^2 to the unit disk,
/// uniform in area, continuous, no rejection.
#[inline]
#[must_use]
pub fn concentric_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    // Polar angle π/4·(y/x) in the left and right wedges, π/2 - π/4·(x/y) in the others
    // (sin and cos swapped there). Written with selects: the wedge is a coin flip per sample,
    // which a branch would mispredict half the time.
    let x_major = o.x.abs() > o.y.abs();
    let (r, num) = if x_major { (o.x, o.y) } else { (o.y, o.x) };
    let ratio = if r == 0.0 { 0.0 } else { num / r };
    let (s, c) = sin_cos_octant(FRAC_PI_4 * ratio);
    let (a, b) = if x_major { (c, s) } else { (s, c) };
    Vec2::new(r * a, r * b)
}

/// Uniform point of the regular `blades`-gon inscribed in the unit circle, with a vertex at
/// angle `rotation` (radians from +x): the aperture of a lens with straight blades.
///
/// The polygon is `blades` equal triangles (centre, vertex k, vertex k+1): `u.x` picks the
/// triangle and, rescaled, the distance from the centre (√, because a triangle's width grows
/// linearly with it); `u.y` the position along the edge. Each triangle has area 1/blades of the
/// whole, so the point is uniform in area (density blades / (blades·sin(2π/blades)/2)).
#[inline]
#[must_use]
pub fn regular_polygon(blades: u32, rotation: f32, u: Vec2) -> Vec2 {
    let n = blades.max(3) as f32;
    let t = u.x * n;
    let k = t.floor().min(n - 1.0);
    let s = (t - k).clamp(0.0, 1.0).sqrt();
    let step = std::f32::consts::TAU / n;
    let (a0, a1) = (rotation + k * step, rotation + (k + 1.0) * step);
    let v0 = Vec2::new(a0.cos(), a0.sin());
    let v1 = Vec2::new(a1.cos(), a1.sin());
    s * (v0 + u.y * (v1 - v0))
}

/// [`sin_cos_turns`] of four numbers at once (the same operations lane by lane).
#[inline]
#[must_use]
pub fn sin_cos_turns4(t: Vec4) -> (Vec4, Vec4) {
    let e = (t * 8.0).clamp(Vec4::ZERO, Vec4::splat(7.999_999_5));
    let o = e.trunc();
    let f = e - o;
    let half = (o * 0.5).trunc();
    let odd = (o - 2.0 * half).cmpgt(Vec4::splat(0.5));
    let (sn, cs) = sin_cos_octant(FRAC_PI_4 * Vec4::select(odd, Vec4::ONE - f, f));
    let (sn, cs) = (Vec4::select(odd, cs, sn), Vec4::select(odd, sn, cs));
    let q1 = (half - 2.0 * (half * 0.5).trunc()).cmpgt(Vec4::splat(0.5));
    let (sn, cs) = (Vec4::select(q1, cs, sn), Vec4::select(q1, -sn, cs));
    let q2 = half.cmpgt(Vec4::splat(1.5));
    (Vec4::select(q2, -sn, sn), Vec4::select(q2, -cs, cs))
}

/// sin and cos of `x` in [-π/4, π/4] by Taylor polynomials (errors below 3·10⁻⁸, under half
/// an f32 ulp of 1), several times cheaper than `f32::sin_cos`; for `f32` and, lane by lane
/// with the same operations, `Vec4`.
#[inline]
fn sin_cos_octant<T>(x: T) -> (T, T)
where
    T: Copy + Mul<Output = T> + Mul<f32, Output = T> + Div<f32, Output = T>,
    f32: Add<T, Output = T> + Sub<T, Output = T>,
{
    let x2 = x * x;
    let s = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0)))));
    let c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0 - x2 / 3_628_800.0))));
    (s, c)
}

/// Density of [`concentric_disk`] with respect to area on the unit disk.
#[must_use]
pub fn concentric_disk_pdf(p: Vec2) -> f32 {
    if p.length_squared() <= 1.0 { 1.0 / PI } else { 0.0 }
}

/// Builds a unit vector from `cos θ`, `sin θ` and φ around +z.
#[inline]
fn spherical(cos_theta: f32, sin_theta: f32, turns: f32) -> Vec3A {
    let (sp, cp) = sin_cos_turns(turns);
    Vec3A::new(sin_theta * cp, sin_theta * sp, cos_theta)
}

/// sin and cos of 2π·`t` for `t` in [0, 1): reduced to an octant, where the polynomials of
/// [`sin_cos_octant`] hold, and mapped back by symmetry without branches.
#[inline]
fn sin_cos_turns(t: f32) -> (f32, f32) {
    let e = (t * 8.0).clamp(0.0, 7.999_999_5);
    let o = e as u32; // octant 0..7
    let f = e - o as f32;
    // Within an octant the angle from the nearest multiple of π/2 is f·π/4 (even octants)
    // or (1 - f)·π/4 (odd octants, sin and cos swapped).
    let odd = o & 1 == 1;
    let (s, c) = sin_cos_octant(FRAC_PI_4 * if odd { 1.0 - f } else { f });
    let (s, c) = if odd { (c, s) } else { (s, c) };
    // Rotate by the quadrant q·π/2: (s, c) → (c, -s) → (-s, -c) → (-c, s).
    let q = o >> 1;
    let (s, c) = if q & 1 == 1 { (c, -s) } else { (s, c) };
    if q & 2 == 2 { (-s, -c) } else { (s, c) }
}

/// The seed's gloss lobe (Shirley): pdf (N+2)/(8π)·cos^N(θ/2) over the whole sphere, θ the
/// angle to the mirror direction (+z). Inverse CDF: cos(θ/2) = (1-u₁)^(1/(N+2)), φ = 2πu₂.
///
/// Stable for N up to 1e9: sin²(θ/2) = -expm1(2·ln(1-u₁)/(N+2)) has no cancellation.
/// Near the axis it behaves like a Phong lobe cos^(N/4) θ (cos^N(θ/2) ≈ exp(-Nθ²/8)).
/// Returns the direction and its density, the latter from the exact sampled angle
/// (cos^N(θ/2) = exp(N/2·ln cos²(θ/2))), which the inverse CDF has at hand: one logarithm
/// fewer than [`gloss_lobe_pdf`] of the direction.
#[inline]
#[must_use]
pub fn gloss_lobe(n: f32, u: Vec2) -> (Vec3A, f32) {
    let n = f64::from(n);
    let ln_c2 = 2.0 * (-f64::from(u.x)).ln_1p() / (n + 2.0); // ln cos²(θ/2)
    let s2 = -ln_c2.exp_m1(); // sin²(θ/2)
    let c2 = 1.0 - s2;
    let cos_theta = (c2 - s2) as f32; // cos θ = cos² - sin²
    let sin_theta = (2.0 * (s2 * c2).sqrt()) as f32; // sin θ = 2 sin cos (of θ/2)
    let pdf = (n + 2.0) / (8.0 * std::f64::consts::PI) * (0.5 * n * ln_c2).exp();
    (spherical(cos_theta, sin_theta, u.y), pdf as f32)
}

/// Density of [`gloss_lobe`] (per steradian) at a local direction `w` (unit, axis +z).
///
/// sin²(θ/2) = (1 - cos θ)/2 is taken from the tangential components, (x² + y²)/(2(1 + z)),
/// so lobes of exponent 1e6 and beyond keep their precision near the axis.
#[must_use]
pub fn gloss_lobe_pdf(n: f32, w: Vec3A) -> f32 {
    let n = f64::from(n);
    let (x, y, z) = (f64::from(w.x), f64::from(w.y), f64::from(w.z));
    let s2 = if z > 0.0 { (x * x + y * y) / (2.0 * (1.0 + z)) } else { 0.5 * (1.0 - z) }.clamp(0.0, 1.0);
    if s2 >= 1.0 {
        return if n == 0.0 { (1.0 / (4.0 * std::f64::consts::PI)) as f32 } else { 0.0 };
    }
    // cos^N(θ/2) = exp(N/2 · ln(1 - sin²(θ/2))).
    ((n + 2.0) / (8.0 * std::f64::consts::PI) * (0.5 * n * (-s2).ln_1p()).exp()) as f32
}

/// The seed's translucency lobe (Lawrence): pdf (N+1)/(2π)·cos^N θ over the hemisphere
/// around +z. Inverse CDF: cos θ = u₁^(1/(N+1)), φ = 2πu₂; sin²θ = -expm1(2·ln u₁/(N+1)).
#[inline]
#[must_use]
pub fn cosine_power_lobe(n: f32, u: Vec2) -> Vec3A {
    let n = f64::from(n);
    // Use 1-u₁ so that u₁ = 0 maps to the axis and ln never sees 0.
    let ln_c2 = 2.0 * (-f64::from(u.x)).ln_1p() / (n + 1.0);
    let s2 = -ln_c2.exp_m1();
    let cos_theta = (1.0 - s2).sqrt() as f32;
    let sin_theta = s2.sqrt() as f32;
    spherical(cos_theta, sin_theta, u.y)
}

/// Density of [`cosine_power_lobe`] at a local direction `w` (cos^N θ = exp(N/2·ln(1 - sin²θ))).
#[must_use]
pub fn cosine_power_lobe_pdf(n: f32, w: Vec3A) -> f32 {
    if w.z <= 0.0 {
        return 0.0;
    }
    let n = f64::from(n);
    let sin2 = (f64::from(w.x).powi(2) + f64::from(w.y).powi(2)).min(1.0);
    if sin2 >= 1.0 {
        // At the horizon (by rounding, with z > 0): cos^0 = 1, else 0 (ln 0 · 0 would be NaN).
        return if n == 0.0 { (1.0 / (2.0 * std::f64::consts::PI)) as f32 } else { 0.0 };
    }
    ((n + 1.0) / (2.0 * std::f64::consts::PI) * (0.5 * n * (-sin2).ln_1p()).exp()) as f32
}

/// Cosine-weighted hemisphere around +z (Malley's method on the concentric disk).
#[inline]
#[must_use]
pub fn cosine_hemisphere(u: Vec2) -> Vec3A {
    let d = concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3A::new(d.x, d.y, z)
}

/// Density of [`cosine_hemisphere`].
#[must_use]
pub fn cosine_hemisphere_pdf(w: Vec3A) -> f32 {
    w.z.max(0.0) / PI
}

/// Uniform direction on the unit sphere.
#[inline]
#[must_use]
pub fn uniform_sphere(u: Vec2) -> Vec3A {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    spherical(z, r, u.y)
}

/// A cone of directions around +z with half-angle θmax, stored without cancellation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    /// cos θmax.
    pub cos_max: f32,
    /// 1 - cos θmax, computed as sin²θmax / (1 + cos θmax) for tiny cones.
    pub one_minus_cos_max: f32,
}

impl Cone {
    /// The cone a sphere of radius `r` subtends from distance `d` > `r` to its centre.
    #[must_use]
    pub fn subtended_by_sphere(r: f32, d: f32) -> Self {
        let sin2 = ((r / d) * (r / d)).min(1.0);
        let cos_max = (1.0 - sin2).max(0.0).sqrt();
        Self { cos_max, one_minus_cos_max: sin2 / (1.0 + cos_max) }
    }

    /// Solid angle of the cone, 2π(1 - cos θmax).
    #[must_use]
    pub fn solid_angle(&self) -> f32 {
        TAU * self.one_minus_cos_max
    }

    /// Uniform direction in the cone: 1 - cos θ = u₁·(1 - cos θmax).
    #[inline(always)]
    #[must_use]
    pub fn sample(&self, u: Vec2) -> Vec3A {
        let one_minus_cos = u.x * self.one_minus_cos_max;
        let cos_theta = 1.0 - one_minus_cos;
        let sin_theta = (one_minus_cos * (2.0 - one_minus_cos)).max(0.0).sqrt();
        spherical(cos_theta, sin_theta, u.y)
    }

    /// [`Cone::sample`] of four points (`ux`, `uy` their coordinates), as local x, y, z.
    #[inline(always)]
    #[must_use]
    pub fn sample4(&self, ux: Vec4, uy: Vec4) -> [Vec4; 3] {
        let one_minus_cos = ux * self.one_minus_cos_max;
        let cos_theta = Vec4::ONE - one_minus_cos;
        let sin_theta = (one_minus_cos * (Vec4::splat(2.0) - one_minus_cos)).max(Vec4::ZERO).sqrt();
        let (sp, cp) = sin_cos_turns4(uy);
        [sin_theta * cp, sin_theta * sp, cos_theta]
    }

    /// Density (per steradian) of [`Cone::sample`]: constant inside the cone.
    #[must_use]
    pub fn pdf(&self) -> f32 {
        1.0 / self.solid_angle()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_lane_sin_cos_and_cone_equal_the_scalar_ones() {
        let cone = Cone::subtended_by_sphere(0.8, 3.0);
        for i in 0..2500 {
            let t = Vec4::new(i as f32, i as f32 + 0.25, i as f32 + 0.5, i as f32 + 0.75) / 2500.0;
            let u = Vec4::new(0.3, 0.77, 0.001, 0.999_999) * (i as f32 / 2500.0);
            let (s4, c4) = sin_cos_turns4(t);
            let l4 = cone.sample4(u, t);
            for lane in 0..4 {
                assert_eq!((s4[lane], c4[lane]), sin_cos_turns(t[lane]), "t = {}", t[lane]);
                let l = cone.sample(Vec2::new(u[lane], t[lane]));
                assert_eq!([l4[0][lane], l4[1][lane], l4[2][lane]], l.to_array(), "u = {} {}", u[lane], t[lane]);
            }
        }
    }

    #[test]
    fn sin_cos_of_turns_matches_the_library() {
        for i in 0..100_000 {
            let t = i as f32 / 100_000.0;
            let (s, c) = sin_cos_turns(t);
            let (s0, c0) = (std::f64::consts::TAU * f64::from(t)).sin_cos();
            assert!((f64::from(s) - s0).abs() < 2.5e-7 && (f64::from(c) - c0).abs() < 2.5e-7, "t = {t}: {s} {c}");
        }
        let (s, c) = sin_cos_turns(1.0 - f32::EPSILON / 2.0);
        assert!(s <= 0.0 && s > -1e-6 && (c - 1.0).abs() < 1e-6);
    }

    #[test]
    fn octant_sin_cos_matches_the_library() {
        for i in -1000..=1000 {
            let x = FRAC_PI_4 * i as f32 / 1000.0;
            let (s, c) = sin_cos_octant(x);
            let (s0, c0) = f64::from(x).sin_cos();
            assert!((f64::from(s) - s0).abs() < 1.2e-7 && (f64::from(c) - c0).abs() < 1.2e-7, "x = {x}: {s} {c}");
        }
    }

    #[test]
    fn concentric_disk_stays_on_disk_and_hits_the_centre() {
        assert_eq!(concentric_disk(Vec2::splat(0.5)), Vec2::ZERO);
        for i in 0..33 {
            for j in 0..33 {
                let p = concentric_disk(Vec2::new(i as f32 / 32.0, j as f32 / 32.0));
                assert!(p.length() <= 1.0 + 1e-6, "{p}");
            }
        }
    }

    #[test]
    fn lobes_are_finite_at_extreme_exponents() {
        for n in [0.0, 1e-6, 1.0, 1e3, 1e6, 1e9, f32::MAX / 4.0] {
            for u in [Vec2::ZERO, Vec2::new(0.999_999_9, 0.3), Vec2::new(0.5, 0.99)] {
                let (g, _) = gloss_lobe(n, u);
                let t = cosine_power_lobe(n, u);
                assert!(g.is_finite() && (g.length() - 1.0).abs() < 1e-5, "gloss n={n} u={u} {g}");
                assert!(t.is_finite() && (t.length() - 1.0).abs() < 1e-5 && t.z >= 0.0, "{t}");
                assert!(gloss_lobe_pdf(n, g).is_finite());
            }
        }
        assert!((gloss_lobe_pdf(0.0, Vec3A::Z) - 1.0 / (4.0 * PI)).abs() < 1e-7);
        assert!((gloss_lobe_pdf(0.0, -Vec3A::Z) - 1.0 / (4.0 * PI)).abs() < 1e-7);
    }

    #[test]
    fn tiny_cone_keeps_its_solid_angle() {
        // A sphere of radius 1 at distance 1e6 subtends π·1e-12 sr; the naive 1 - cos gives 0.
        let c = Cone::subtended_by_sphere(1.0, 1e6);
        let exact = PI * 1e-12;
        assert!((c.solid_angle() - exact).abs() / exact < 1e-5, "{}", c.solid_angle());
        let w = c.sample(Vec2::new(0.999, 0.25));
        assert!(w.is_finite() && w.z > 0.0);
    }
}
