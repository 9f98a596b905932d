//! Environment maps: an equirectangular image of the radiance arriving from infinitely far
//! away, importance sampled. A texel is drawn in proportion to its luminance times sin θ (its
//! solid angle), from a marginal distribution over rows and a conditional one over columns,
//! then a uniform point within it; the solid-angle density is p_texel · W·H / (2π² sin θ).
//! Radiance is the texel's value (piecewise constant, exactly the density's support, so light
//! sampling alone is unbiased).
//!
//! Directions: +y is up (θ = 0 at the top row), the image's left edge looks along −z and its
//! centre column along +z, u growing with the angle φ = atan2(x, −z) (towards +x first);
//! Blender's maps are this turned by −90° (`docs/scene-format.md`).

use super::{LightFrom, LightSample};
use crate::bsdf::luminance;
use glam::{Vec2, Vec3A};
use std::f32::consts::PI;
use std::sync::Arc;

/// An importance-sampled environment map.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentLight {
    width: usize,
    height: usize,
    /// Linear RGB radiance per texel, row 0 at the top (+y).
    texels: Arc<[Vec3A]>,
    /// Per row, the normalised cumulative weight of its columns (`width` each).
    conditional: Arc<[f32]>,
    /// Normalised cumulative weight of the rows.
    marginal: Arc<[f32]>,
    /// Per texel, its probability.
    prob: Arc<[f32]>,
    /// Rotation about +y, radians (turns the map, not the scene).
    rotation: f32,
    /// ∫L dω over the sphere per channel, as the sampler sees it (Σ L·2π² sin θ / (W·H)).
    radiant_sum: Vec3A,
    /// Centre and radius of the sphere bounding the scene, which photons cover (radius 0:
    /// no photons).
    scene: (Vec3A, f32),
}

/// An environment seen from a point (it is the same from everywhere).
#[derive(Clone, Copy, Debug)]
pub struct EnvironmentFrom<'a> {
    light: &'a EnvironmentLight,
}

/// Index of the first cumulative value above `u` (the bin `u` falls in), and the position in it.
fn pick(cdf: &[f32], u: f32) -> (usize, f32) {
    let i = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
    let lo = if i == 0 { 0.0 } else { cdf[i - 1] };
    (i, ((u - lo) / (cdf[i] - lo).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0 - f32::EPSILON / 2.0))
}

impl EnvironmentLight {
    /// A map of `width × height` linear RGB texels (row 0 on top), scaled by `scale`, turned by
    /// `rotation_deg` about +y. `None` if it is black or empty.
    #[must_use]
    pub fn new(width: usize, height: usize, rgb: &[f32], scale: f32, rotation_deg: f32) -> Option<Self> {
        if width == 0 || height == 0 || rgb.len() != 3 * width * height {
            return None;
        }
        let texels: Vec<Vec3A> =
            rgb.chunks_exact(3).map(|c| Vec3A::new(c[0], c[1], c[2]).max(Vec3A::ZERO) * scale).collect();
        let mut weights = vec![0.0f64; width * height];
        for y in 0..height {
            let sin = ((y as f64 + 0.5) / height as f64 * std::f64::consts::PI).sin();
            for x in 0..width {
                weights[y * width + x] = f64::from(luminance(texels[y * width + x])).max(0.0) * sin;
            }
        }
        let total: f64 = weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut conditional = vec![0.0f32; width * height];
        let mut marginal = vec![0.0f32; height];
        let mut rows = 0.0f64;
        for y in 0..height {
            let row: f64 = weights[y * width..(y + 1) * width].iter().sum();
            let mut acc = 0.0f64;
            for x in 0..width {
                acc += weights[y * width + x];
                // A black row never gets picked; keep its CDF well formed anyway.
                conditional[y * width + x] = if row > 0.0 { (acc / row) as f32 } else { (x + 1) as f32 / width as f32 };
            }
            rows += row;
            marginal[y] = (rows / total) as f32;
        }
        let prob = weights.iter().map(|w| (w / total) as f32).collect::<Vec<_>>();
        let mut sum = [0.0f64; 3];
        for y in 0..height {
            let sin = ((y as f64 + 0.5) / height as f64 * std::f64::consts::PI).sin();
            for t in &texels[y * width..(y + 1) * width] {
                for (c, s) in sum.iter_mut().enumerate() {
                    *s += f64::from(t[c]) * sin;
                }
            }
        }
        let texel_solid_angle = 2.0 * std::f64::consts::PI * std::f64::consts::PI / (width * height) as f64;
        let radiant_sum = Vec3A::from_array(sum.map(|s| (s * texel_solid_angle) as f32));
        Some(Self {
            width,
            height,
            texels: texels.into(),
            conditional: conditional.into(),
            marginal: marginal.into(),
            prob: prob.into(),
            rotation: rotation_deg.to_radians(),
            radiant_sum,
            scene: (Vec3A::ZERO, 0.0),
        })
    }

    /// The map around a scene bounded by the sphere of `center` and `radius`, which its
    /// photons cover.
    #[must_use]
    pub fn around(mut self, center: Vec3A, radius: f32) -> Self {
        self.scene = (center, radius);
        self
    }

    /// The texel seen in direction `w` (unit).
    #[inline]
    fn texel_of(&self, w: Vec3A) -> usize {
        let theta = w.y.clamp(-1.0, 1.0).acos();
        let phi = (w.x.atan2(-w.z) - self.rotation).rem_euclid(2.0 * PI);
        let x = ((phi / (2.0 * PI) * self.width as f32) as usize).min(self.width - 1);
        let y = ((theta / PI * self.height as f32) as usize).min(self.height - 1);
        y * self.width + x
    }

    /// Radiance arriving from direction `w` (unit, pointing away from the scene).
    #[inline]
    #[must_use]
    pub fn radiance(&self, w: Vec3A) -> Vec3A {
        self.texels[self.texel_of(w)]
    }

    /// Solid-angle density of drawing `w`.
    #[inline]
    #[must_use]
    pub fn pdf(&self, w: Vec3A) -> f32 {
        // (From x and z: near the poles 1 − y² has no digits left.)
        let sin = (w.x * w.x + w.z * w.z).sqrt();
        if sin <= 0.0 {
            return 0.0;
        }
        self.prob[self.texel_of(w)] * (self.width * self.height) as f32 / (2.0 * PI * PI * sin)
    }

    /// Power through the scene's bounding disk: πR²·∫L dω (zero before [`Self::around`]).
    #[must_use]
    pub fn power(&self) -> Vec3A {
        self.radiant_sum * (PI * self.scene.1 * self.scene.1)
    }

    /// A photon: a direction `w` by importance (from `u_dir`), leaving a uniform point of the
    /// disk of radius R facing it one radius out from the scene's centre (from `u_pos`),
    /// travelling along −w. Its flux is L(w)/pdf(w)·πR²/n, which is Φ/n times the returned
    /// tint: importance follows luminance, so every photon carries the same luminance and
    /// only its colour varies (the tint is one for a grey map).
    #[must_use]
    pub fn sample_emission(&self, u_pos: Vec2, u_dir: Vec2) -> (Vec3A, Vec3A, Vec3A) {
        let (w, pdf, radiance) = self.sample(u_dir);
        let (center, r) = self.scene;
        let frame = crate::math::Frame::from_z(w);
        let p = crate::sampling::warp::concentric_disk(u_pos) * r;
        let o = center + w * r + frame.s * p.x + frame.t * p.y;
        let power = self.power();
        let tint = if pdf > 0.0 {
            let flux = radiance / pdf * (PI * r * r);
            Vec3A::select(power.cmpgt(Vec3A::ZERO), flux / power, Vec3A::ZERO)
        } else {
            Vec3A::ZERO
        };
        (o, -w, tint)
    }

    /// The same from everywhere.
    #[inline]
    #[must_use]
    pub fn seen_from(&self) -> Option<LightFrom<'_>> {
        Some(LightFrom::Environment(EnvironmentFrom { light: self }))
    }

    /// A direction by importance (the texel, then a uniform point in it), its density and the
    /// radiance from it (both of the texel drawn, whatever rounding does at its edges).
    #[must_use]
    pub fn sample(&self, u: Vec2) -> (Vec3A, f32, Vec3A) {
        let (y, fy) = pick(&self.marginal, u.y);
        let (x, fx) = pick(&self.conditional[y * self.width..(y + 1) * self.width], u.x);
        let theta = (y as f32 + fy) / self.height as f32 * PI;
        let phi = (x as f32 + fx) / self.width as f32 * 2.0 * PI + self.rotation;
        let (st, ct) = theta.sin_cos();
        let w = Vec3A::new(st * phi.sin(), ct, -st * phi.cos());
        let k = y * self.width + x;
        let pdf = if st > 0.0 { self.prob[k] * (self.width * self.height) as f32 / (2.0 * PI * PI * st) } else { 0.0 };
        (w, pdf, self.texels[k])
    }
}

impl EnvironmentFrom<'_> {
    /// One direction by importance: radiance / pdf, infinitely far.
    #[inline]
    #[must_use]
    pub fn sample(&self, u: Vec2) -> LightSample {
        let (wi, pdf, radiance) = self.light.sample(u);
        let weight = if pdf > 0.0 { radiance / pdf } else { Vec3A::ZERO };
        LightSample { wi, dist: f32::INFINITY, weight, pdf: Some(pdf) }
    }
}
