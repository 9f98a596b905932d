//! Sphere lights seen through a pinhole: their silhouettes as a control variate. A bright light
//! partly in the frame puts nearly all of an image's error into the pixels its outline crosses
//! (on `bench/variants` V7, 99 % of the squared error in 0.3 % of the pixels): there a camera
//! sample either sees the light or not, and a few hundred samples estimate the covered fraction
//! of the pixel only to a few per cent of a radiance far above the rest of the image.
//!
//! That fraction is known exactly. Seen from the eye, a sphere light fills a circular cone,
//! which the image plane cuts in an ellipse; the area of the ellipse within a pixel's square
//! ([`coverage`]: an affine map takes the ellipse to the unit disc and the square to a
//! parallelogram, whose intersection with the disc has a closed form) times the light's
//! radiance is the integral of c(x) = L·[the ray through x meets the sphere], occluders
//! ignored. Each camera sample of such a pixel then counts f(x) − c(x) + ∫c instead of f(x):
//! the same expectation for any f, so the image stays unbiased, and where the light is not
//! hidden f = c on the light and the outline's noise is gone. What is left is the noise of
//! what the light does not cover, and of occluders in front of it (there f − c jumps by as
//! much as f did, so such edges keep the noise they had; a sample can then be negative).
//!
//! Where an occluder hides the outline itself, f is smooth across it and c is not: the
//! variate would add the noise it removes elsewhere. So a pixel takes a light's variate only
//! if rays just inside the outline, at the middle of each arc of it within the pixel, see
//! that light first ([`pixel`]: a ray or a few per pixel and pass; any such rule keeps the
//! image unbiased, since it depends on the pixel and the scene alone).
//!
//! Only pinhole cameras take part (through a lens a light's outline is a blur, which
//! [`crate::lens_light`] samples), only sphere lights of non-zero radiance whose cone lies
//! wholly in front of the eye (else the plane cuts it in a parabola or hyperbola), and only
//! pixels the outline crosses: a pixel wholly inside the ellipse has c = ∫c everywhere.

use crate::accel::Owner;
use crate::camera::{Camera, Raster};
use crate::light::{Light, SphereLight};
use crate::scene::Scene;
use crate::stats::Stats;
use glam::{DVec2, DVec3, Vec3A};

/// A sphere light whose outline camera rays may see, as an ellipse on the image plane at unit
/// distance (coordinates u along `right`, v along `up`, as [`Camera::raster`] maps pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Silhouette {
    /// Index of the light in the scene.
    light: u32,
    /// Radiance of the light.
    radiance: Vec3A,
    /// Centre of the light relative to the eye.
    to_center: DVec3,
    /// cos² of the cone's half-angle: a direction d meets the sphere iff d·v > 0 and
    /// (d·v)² ≥ cos²·|d|²·|v|² (v = `to_center`).
    cos2: f64,
    /// Centre of the ellipse.
    center: DVec2,
    /// z = (a·w.x + b·w.y, c·w.y) maps w = (u, v) − centre into the unit disc.
    map: [f64; 3],
    /// Half extents of the ellipse along u and v.
    half: DVec2,
    /// The largest half extent along v of the scene's silhouettes (see [`candidates`]).
    reach: f64,
}

/// Most outlines one pixel subtracts (pixels crossed by more count the first ones only, which
/// is as unbiased).
const MAX_PER_PIXEL: usize = 4;

/// The silhouettes of `lights` seen by `camera` (see the module comment); empty for a lens.
#[must_use]
pub fn candidates(camera: &Camera, lights: &[Light]) -> Vec<Silhouette> {
    if camera.has_lens() {
        return Vec::new();
    }
    let mut list: Vec<Silhouette> = lights
        .iter()
        .enumerate()
        .filter_map(|(i, l)| match l {
            Light::Sphere(s) if s.radiance.max_element() > 0.0 => silhouette(camera, i as u32, s),
            _ => None,
        })
        .filter(|s| in_view(camera, s))
        .collect();
    // In order of the ellipses' centres along v, each knowing the largest half extent along
    // v of all, so that a pixel finds those that can reach it by two binary searches.
    list.sort_by(|a, b| a.center.y.total_cmp(&b.center.y));
    let reach = list.iter().map(|s| s.half.y).fold(0.0, f64::max);
    list.iter_mut().for_each(|s| s.reach = reach);
    list
}

/// The ellipse of light `l`, if its cone lies wholly in front of the eye.
fn silhouette(camera: &Camera, light: u32, l: &SphereLight) -> Option<Silhouette> {
    let v = l.center.as_dvec3() - camera.position.as_dvec3();
    let (r, dist2) = (f64::from(l.radius), v.length_squared());
    if dist2 <= r * r * (1.0 + 1e-6) {
        return None;
    }
    let cos2 = 1.0 - r * r / dist2;
    // Camera rays go along p = F + u·R + v·U with the camera's f32 vectors, which are unit and
    // orthogonal only to f32 precision: their Gram matrix G stands in for the identity, or
    // the ellipse would be off by that much relative to its small half-angle (1e-4 of it at
    // a light of 2°, a bias of 0.1 % of the light's radiance on the outline).
    let basis = [camera.right, camera.up, camera.forward].map(Vec3A::as_dvec3);
    let g = |i: usize, j: usize| basis[i].dot(basis[j]);
    let [cx, cy, cz] = basis.map(|b| b.dot(v) / dist2.sqrt());
    // The cone is in front when its axis is within 90° − α of the view axis; a margin keeps
    // the ellipse well-conditioned (a nearly parabolic one reaches far beyond any image).
    if cz <= 0.0 || cx * cx + cy * cy >= cos2 * (1.0 - 1e-6) {
        return None;
    }
    // Q(u, v) = qᵀ(ĉĉᵀ − cos²·G)q with q = (u, v, 1) is ≥ 0 where the ray meets the sphere.
    let (a, b, c) = (cx * cx - cos2 * g(0, 0), cx * cy - cos2 * g(0, 1), cy * cy - cos2 * g(1, 1));
    let (d, e, f) = (cx * cz - cos2 * g(0, 2), cy * cz - cos2 * g(1, 2), cz * cz - cos2 * g(2, 2));
    let det = a * c - b * b;
    let center = DVec2::new((b * e - c * d) / det, (b * d - a * e) / det);
    let k = d * center.x + e * center.y + f;
    if !(det > 0.0 && a < 0.0 && k > 0.0) {
        return None;
    }
    // wᵀNw ≤ 1 with N = −S/k, S = [[a, b], [b, c]]; N = LLᵀ (Cholesky), z = Lᵀw.
    let (na, nb, nc) = (-a / k, -b / k, -c / k);
    let l11 = na.sqrt();
    let l21 = nb / l11;
    let l22 = (nc - l21 * l21).sqrt();
    let ndet = na * nc - nb * nb;
    let half = DVec2::new((nc / ndet).sqrt(), (na / ndet).sqrt());
    let s =
        Silhouette { light, radiance: l.radiance, to_center: v, cos2, center, map: [l11, l21, l22], half, reach: 0.0 };
    s.map.iter().chain([half.x, half.y, center.x, center.y].iter()).all(|x| x.is_finite()).then_some(s)
}

/// Whether the ellipse reaches into the view of an image of any aspect up to
/// [`crate::lens_light::MAX_ASPECT`].
fn in_view(camera: &Camera, s: &Silhouette) -> bool {
    let tv = f64::from(camera.tan_half_vfov);
    let tu = tv * f64::from(crate::lens_light::MAX_ASPECT);
    (s.center.x.abs() - s.half.x) < tu && (s.center.y.abs() - s.half.y) < tv
}

/// What a pixel crossed by outlines adds to each of its samples: ∫c over the pixel, less the
/// radiance of every listed light the sample's ray meets ([`PixelRim::correction`]).
#[derive(Clone, Copy, Debug)]
pub struct PixelRim {
    /// Σ radiance × covered fraction of the pixel.
    offset: Vec3A,
    /// Indices into the scene's silhouettes.
    lights: [u16; MAX_PER_PIXEL],
    /// How many of `lights` are used.
    n: u8,
}

/// The control variate of pixel `(x, y)` of the image with raster map `raster`, or `None` if
/// no outline crosses it where it can be seen (see the module comment).
#[must_use]
pub fn pixel(scene: &Scene, raster: &Raster, x: u32, y: u32, stats: &mut Stats) -> Option<PixelRim> {
    let silhouettes = &scene.silhouettes;
    if silhouettes.is_empty() {
        return None;
    }
    let (x0, y0) = raster.image_plane(f64::from(x), f64::from(y));
    let (x1, y1) = raster.image_plane(f64::from(x) + 1.0, f64::from(y) + 1.0);
    let (lo, hi) = (DVec2::new(x0.min(x1), y0.min(y1)), DVec2::new(x0.max(x1), y0.max(y1)));
    let mut rim = PixelRim { offset: Vec3A::ZERO, lights: [0; MAX_PER_PIXEL], n: 0 };
    let reach = silhouettes[0].reach;
    let first = silhouettes.partition_point(|s| s.center.y < lo.y - reach);
    let end = silhouettes.partition_point(|s| s.center.y <= hi.y + reach).min(usize::from(u16::MAX));
    for (i, s) in silhouettes.iter().enumerate().take(end).skip(first) {
        if (rim.n as usize) == MAX_PER_PIXEL {
            break;
        }
        if hi.x < s.center.x - s.half.x
            || lo.x > s.center.x + s.half.x
            || hi.y < s.center.y - s.half.y
            || lo.y > s.center.y + s.half.y
        {
            continue;
        }
        let corners = [(lo.x, lo.y), (hi.x, lo.y), (hi.x, hi.y), (lo.x, hi.y)].map(|(u, v)| s.disc_point(u, v));
        if corners.iter().all(|z| z.length_squared() <= 1.0) {
            continue; // wholly inside: c = ∫c
        }
        let f = coverage(&corners);
        if f > 0.0 && s.outline_seen(scene, &corners, stats) {
            rim.offset += s.radiance * f as f32;
            rim.lights[rim.n as usize] = i as u16;
            rim.n += 1;
        }
    }
    (rim.n > 0).then_some(rim)
}

impl Silhouette {
    /// Image-plane point (u, v) in the coordinates where the ellipse is the unit disc.
    fn disc_point(&self, u: f64, v: f64) -> DVec2 {
        let w = DVec2::new(u, v) - self.center;
        let [a, b, c] = self.map;
        DVec2::new(a * w.x + b * w.y, c * w.y)
    }

    /// Unit-disc point `z` back on the image plane.
    fn plane_point(&self, z: DVec2) -> DVec2 {
        let [a, b, c] = self.map;
        let wy = z.y / c;
        DVec2::new((z.x - b * wy) / a, wy) + self.center
    }

    /// Whether the eye sees this light just inside its outline at the middle of every arc of
    /// the outline within the quadrilateral `q` (a pixel, in disc coordinates; an outline
    /// wholly inside it is probed at four points).
    fn outline_seen(&self, scene: &Scene, q: &[DVec2; 4], stats: &mut Stats) -> bool {
        let mut angles = [0.0f64; 8];
        let mut n = 0;
        for i in 0..4 {
            let (a, b) = (q[i], q[(i + 1) % 4]);
            for t in circle_crossings(a, b) {
                let p = a + (b - a) * t;
                angles[n] = p.y.atan2(p.x);
                n += 1;
            }
        }
        let mut probes = [0.0f64; 8];
        let m = if n == 0 {
            probes[..4].copy_from_slice(&[0.0, 0.5, 1.0, 1.5].map(|k| k * std::f64::consts::PI));
            4
        } else {
            let angles = &mut angles[..n];
            angles.sort_by(f64::total_cmp);
            let mut m = 0;
            for k in 0..n {
                let next = if k + 1 < n { angles[k + 1] } else { angles[0] + std::f64::consts::TAU };
                let mid = 0.5 * (angles[k] + next);
                if convex_contains(q, DVec2::new(mid.cos(), mid.sin())) {
                    probes[m] = mid;
                    m += 1;
                }
            }
            m
        };
        // Half a pixel inside the outline, and at most 5 % of the radius.
        let pixel = (0.5 * (q[0] - q[2]).perp_dot(q[1] - q[3])).abs().sqrt();
        let inset = 1.0 - (0.5 * pixel).min(0.05);
        let cam = &scene.camera;
        probes[..m].iter().all(|&phi| {
            let w = self.plane_point(DVec2::new(phi.cos(), phi.sin()) * inset);
            let d = (cam.forward + w.x as f32 * cam.right + w.y as f32 * cam.up).normalize();
            stats.camera_rays += 1;
            scene
                .accel
                .intersect(cam.position, d, 0.0, f32::INFINITY, cam.shutter_open, stats)
                .is_some_and(|h| h.owner == Owner::Light(self.light))
        })
    }

    /// Whether the ray from the eye along `d` meets the light's sphere (occluders ignored).
    #[inline]
    fn meets(&self, d: Vec3A) -> bool {
        let d = d.as_dvec3();
        let dv = d.dot(self.to_center);
        dv > 0.0 && dv * dv >= self.cos2 * d.length_squared() * self.to_center.length_squared()
    }
}

impl PixelRim {
    /// What a sample of this pixel whose camera ray goes from the eye along `d` adds to its
    /// radiance: ∫c − c(d).
    #[inline]
    #[must_use]
    pub fn correction(&self, silhouettes: &[Silhouette], d: Vec3A) -> Vec3A {
        let mut v = self.offset;
        for &i in &self.lights[..self.n as usize] {
            let s = &silhouettes[i as usize];
            if s.meets(d) {
                v -= s.radiance;
            }
        }
        v
    }
}

/// The fraction of the convex quadrilateral `q` (either orientation) inside the unit disc.
#[must_use]
pub fn coverage(q: &[DVec2; 4]) -> f64 {
    let (mut inside, mut total) = (0.0, 0.0);
    for i in 0..4 {
        let (a, b) = (q[i], q[(i + 1) % 4]);
        inside += disc_triangle(a, b);
        total += a.perp_dot(b) / 2.0;
    }
    if total == 0.0 { 0.0 } else { (inside / total).clamp(0.0, 1.0) }
}

/// Parameters t in (0, 1) where the segment a + t·(b − a) crosses the unit circle.
fn circle_crossings(a: DVec2, b: DVec2) -> impl Iterator<Item = f64> {
    let d = b - a;
    let (qa, qb, qc) = (d.length_squared(), a.dot(d), a.length_squared() - 1.0);
    let disc = qb * qb - qa * qc;
    let roots = if qa > 0.0 && disc > 0.0 {
        let s = disc.sqrt();
        [(-qb - s) / qa, (-qb + s) / qa]
    } else {
        [-1.0, -1.0]
    };
    roots.into_iter().filter(|t| *t > 0.0 && *t < 1.0)
}

/// Whether point `p` lies in the convex quadrilateral `q` (either orientation).
fn convex_contains(q: &[DVec2; 4], p: DVec2) -> bool {
    let side = |i: usize| (q[(i + 1) % 4] - q[i]).perp_dot(p - q[i]);
    let s: [f64; 4] = std::array::from_fn(side);
    s.iter().all(|&v| v >= 0.0) || s.iter().all(|&v| v <= 0.0)
}

/// Signed area of the unit disc's intersection with the triangle (0, a, b): the segment ab is
/// cut where it crosses the circle; pieces inside count as triangles, pieces outside as the
/// circular sectors they subtend.
fn disc_triangle(a: DVec2, b: DVec2) -> f64 {
    let d = b - a;
    let (qa, qb, qc) = (d.length_squared(), a.dot(d), a.length_squared() - 1.0);
    if qa == 0.0 {
        return 0.0;
    }
    let mut ts = [0.0, 1.0, 1.0, 1.0];
    let disc = qb * qb - qa * qc;
    if disc > 0.0 {
        let s = disc.sqrt();
        ts[1] = ((-qb - s) / qa).clamp(0.0, 1.0);
        ts[2] = ((-qb + s) / qa).clamp(0.0, 1.0);
    }
    let mut area = 0.0;
    for k in 0..3 {
        let (p, q) = (a + d * ts[k], a + d * ts[k + 1]);
        if ts[k + 1] <= ts[k] {
            continue;
        }
        let m = (p + q) * 0.5;
        area += if m.length_squared() <= 1.0 { p.perp_dot(q) / 2.0 } else { p.perp_dot(q).atan2(p.dot(q)) / 2.0 };
    }
    area
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> [DVec2; 4] {
        [DVec2::new(x0, y0), DVec2::new(x1, y0), DVec2::new(x1, y1), DVec2::new(x0, y1)]
    }

    /// The covered fraction by counting the centres of a `n × n` grid over the quadrilateral's
    /// bounding box (an axis-aligned rectangle here).
    fn grid_fraction(q: &[DVec2; 4], n: u32) -> f64 {
        let (lo, hi) = (q[0], q[2]);
        let mut inside = 0u64;
        for i in 0..n {
            for j in 0..n {
                let p = lo
                    + (hi - lo) * DVec2::new((f64::from(i) + 0.5) / f64::from(n), (f64::from(j) + 0.5) / f64::from(n));
                inside += u64::from(p.length_squared() <= 1.0);
            }
        }
        inside as f64 / f64::from(n * n)
    }

    #[test]
    fn coverage_of_closed_form_cases() {
        let pi = std::f64::consts::PI;
        assert!((coverage(&square(-2.0, -2.0, 2.0, 2.0)) - pi / 16.0).abs() < 1e-12, "disc inside");
        assert!((coverage(&square(-0.5, -0.5, 0.5, 0.5)) - 1.0).abs() < 1e-12, "square inside");
        assert!((coverage(&square(-1.0, 0.0, 1.0, 2.0)) - pi / 8.0).abs() < 1e-12, "upper half");
        assert_eq!(coverage(&square(2.0, 2.0, 3.0, 3.0)), 0.0, "apart");
        // Reversed orientation gives the same fraction.
        let mut q = square(-1.0, 0.0, 1.0, 2.0);
        q.reverse();
        assert!((coverage(&q) - pi / 8.0).abs() < 1e-12);
    }

    #[test]
    fn coverage_of_pixels_on_the_outline_matches_a_fine_grid() {
        // Small squares at many places across the circle, against 1000 × 1000 grid points.
        let mut h = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            h = crate::sampling::mix64(h);
            (h >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut crossed = 0;
        for _ in 0..200 {
            let (a, r, side) = (next() * std::f64::consts::TAU, 0.8 + 0.4 * next(), 0.02 + 0.3 * next());
            let c = DVec2::new(a.cos(), a.sin()) * r;
            let q = square(c.x - side / 2.0, c.y - side / 2.0, c.x + side / 2.0, c.y + side / 2.0);
            let (exact, grid) = (coverage(&q), grid_fraction(&q, 1000));
            assert!((exact - grid).abs() < 3e-3, "square at {c} side {side}: {exact} vs grid {grid}");
            crossed += usize::from(exact > 0.0 && exact < 1.0);
        }
        assert!(crossed > 100, "only {crossed} squares on the outline");
    }
}
