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
//! what the light does not cover.
//!
//! An occluder's edge in front of the light is as noisy (V5 of `bench/variants`: a diffuse
//! sphere half hiding a light held all but 0.02 % of the image's squared error in its
//! outline's pixels). For static spheres wholly nearer the eye than the light, c leaves out
//! what they hide: c(x) = L·[x meets the light and none of them], whose integral over a pixel
//! (the light's ellipse less theirs) is the integral over v of the length of that set along
//! the line (`Silhouette::visible_fraction`, Gauss–Legendre between the places the length
//! is not smooth). Other occluders (planes, quads, meshes, moving spheres) keep their edges'
//! noise, f − c jumping there by as much as f did; a sample can be negative.
//!
//! Where an unlisted occluder hides the outline itself, f is smooth across it and c is not:
//! the variate would add the noise it removes elsewhere. So a pixel takes a light's variate
//! only if the eye sees what c says just inside and outside the edges of the light's visible
//! part at the middle of each arc of them within the pixel ([`pixel`]: a few rays per pixel
//! and pass; any such rule keeps the image unbiased, since it depends on the pixel and the
//! scene alone).
//!
//! Only pinhole cameras take part (through a lens a light's outline is a blur, which
//! [`crate::lens_light`] samples), only sphere lights of non-zero radiance whose cone lies
//! wholly in front of the eye (else the plane cuts it in a parabola or hyperbola), and only
//! pixels that the outline of the light or of an occluder over it crosses: elsewhere c is
//! constant over the pixel, c = ∫c.

use crate::accel::{Hit, Owner, Primitive};
use crate::camera::{Camera, Raster};
use crate::light::Light;
use crate::scene::Scene;
use crate::shape::Shape;
use crate::stats::Stats;
use glam::{DVec2, DVec3, Vec3A};

/// A sphere seen from the eye: the cone of directions that meet it, and the ellipse the cone
/// cuts in the image plane at unit distance (coordinates u along `right`, v along `up`, as
/// [`Camera::raster`] maps pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Outline {
    /// Centre of the sphere relative to the eye.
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
}

/// A sphere light whose outline camera rays may see.
#[derive(Clone, Debug, PartialEq)]
pub struct Silhouette {
    /// Index of the light in the scene.
    light: u32,
    /// Radiance of the light.
    radiance: Vec3A,
    outline: Outline,
    /// Static spheres wholly nearer the eye than the light whose outlines overlap its own:
    /// c leaves out what they hide, so that their edges in front of the light lose their noise
    /// too.
    occluders: Vec<Occluder>,
    /// The largest half extent along v of the scene's silhouettes (see [`candidates`]).
    reach: f64,
}

/// A sphere in front of a light (see [`Silhouette::occluders`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Occluder {
    outline: Outline,
    /// Its primitive in the scene's accel ([`Hit::prim`]).
    prim: u32,
}

/// Most outlines one pixel subtracts (pixels crossed by more count the first ones only, which
/// is as unbiased).
const MAX_PER_PIXEL: usize = 4;

/// Most occluder outlines a pixel's variate follows; a light whose occluders cross a pixel
/// more often than that takes no variate there.
const MAX_HIDING: usize = 4;

/// Most occluders listed per light, the largest outlines first.
const MAX_OCCLUDERS: usize = 64;

/// The silhouettes of `lights` seen by `camera`, with the spheres among `prims` (the scene's
/// primitives, in its accel's order) in front of each (see the module comment); empty for a
/// lens.
#[must_use]
pub fn candidates(camera: &Camera, lights: &[Light], prims: &[Primitive]) -> Vec<Silhouette> {
    if camera.has_lens() {
        return Vec::new();
    }
    let mut list: Vec<Silhouette> = lights
        .iter()
        .enumerate()
        .filter_map(|(i, l)| match l {
            Light::Sphere(s) if s.radiance.max_element() > 0.0 => {
                let outline = Outline::new(camera, s.center, s.radius)?;
                in_view(camera, &outline).then(|| Silhouette {
                    light: i as u32,
                    radiance: s.radiance,
                    outline,
                    occluders: occluders(camera, &outline, f64::from(s.radius), prims),
                    reach: 0.0,
                })
            }
            _ => None,
        })
        .collect();
    // In order of the ellipses' centres along v, each knowing the largest half extent along
    // v of all, so that a pixel finds those that can reach it by two binary searches.
    list.sort_by(|a, b| a.outline.center.y.total_cmp(&b.outline.center.y));
    let reach = list.iter().map(|s| s.outline.half.y).fold(0.0, f64::max);
    list.iter_mut().for_each(|s| s.reach = reach);
    list
}

/// The static spheres among `prims` wholly nearer the eye than the light of outline `light`
/// and radius `radius` whose outlines reach into its outline's box.
fn occluders(camera: &Camera, light: &Outline, radius: f64, prims: &[Primitive]) -> Vec<Occluder> {
    let dist = light.to_center.length();
    let (near, axis) = (dist - radius, light.to_center / dist);
    let (sin_l, cos_l) = (radius / dist, light.cos2.sqrt());
    let (lo, hi) = (light.center - light.half, light.center + light.half);
    let mut list: Vec<Occluder> = prims
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let Shape::Sphere { center, radius } = p.shape else { return None };
            let v = center.as_dvec3() - camera.position.as_dvec3();
            let (d, r) = (v.length(), f64::from(radius));
            if p.velocity != Vec3A::ZERO || d + r >= near {
                return None;
            }
            // The two cones overlap iff the angle between their axes is below the sum of
            // their half-angles: a cheap cull before the ellipse.
            let (sin_o, cos_axes) = (r / d, v.dot(axis) / d);
            let cos_o = (1.0 - sin_o * sin_o).max(0.0).sqrt();
            if cos_axes < cos_l * cos_o - sin_l * sin_o {
                return None;
            }
            let outline = Outline::new(camera, center, radius)?;
            outline.overlaps(lo, hi).then_some(Occluder { outline, prim: i as u32 })
        })
        .collect();
    list.sort_by(|a, b| (b.outline.half.x * b.outline.half.y).total_cmp(&(a.outline.half.x * a.outline.half.y)));
    list.truncate(MAX_OCCLUDERS);
    list
}

/// Whether the ellipse reaches into the view of an image of any aspect up to
/// [`crate::lens_light::MAX_ASPECT`].
fn in_view(camera: &Camera, s: &Outline) -> bool {
    let tv = f64::from(camera.tan_half_vfov);
    let tu = tv * f64::from(crate::lens_light::MAX_ASPECT);
    (s.center.x.abs() - s.half.x) < tu && (s.center.y.abs() - s.half.y) < tv
}

/// What a pixel crossed by outlines adds to each of its samples: ∫c over the pixel, less the
/// radiance of every listed light the sample's ray meets and no listed occluder of it hides
/// ([`PixelRim::correction`]).
#[derive(Clone, Copy, Debug)]
pub struct PixelRim {
    /// Σ radiance × visible fraction of the pixel.
    offset: Vec3A,
    /// Indices into the scene's silhouettes.
    lights: [u16; MAX_PER_PIXEL],
    /// How many of `lights` are used.
    n: u8,
    /// The occluders whose outlines cross the pixel: (place in `lights`, index among that
    /// silhouette's occluders).
    hides: [(u8, u16); MAX_HIDING],
    /// How many of `hides` are used.
    n_hides: u8,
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
    let mut rim =
        PixelRim { offset: Vec3A::ZERO, lights: [0; MAX_PER_PIXEL], n: 0, hides: [(0, 0); MAX_HIDING], n_hides: 0 };
    let reach = silhouettes[0].reach;
    let first = silhouettes.partition_point(|s| s.outline.center.y < lo.y - reach);
    let end = silhouettes.partition_point(|s| s.outline.center.y <= hi.y + reach).min(usize::from(u16::MAX));
    for (i, s) in silhouettes.iter().enumerate().take(end).skip(first) {
        if (rim.n as usize) == MAX_PER_PIXEL {
            break;
        }
        if !s.outline.overlaps(lo, hi) {
            continue;
        }
        let corners = s.outline.disc_corners(lo, hi);
        let inside = corners.iter().all(|z| z.length_squared() <= 1.0);
        // The occluders whose outlines cross the pixel; one that covers it hides the light
        // there (c = 0 = ∫c).
        let mut crossing = [0u16; MAX_HIDING];
        let (mut m, mut hidden, mut crowded) = (0, false, false);
        for (j, o) in s.occluders.iter().enumerate() {
            if !o.outline.overlaps(lo, hi) {
                continue;
            }
            let q = o.outline.disc_corners(lo, hi);
            if q.iter().all(|z| z.length_squared() <= 1.0) {
                hidden = true;
                break;
            }
            if coverage(&q) > 0.0 {
                if m + rim.n_hides as usize == MAX_HIDING {
                    crowded = true;
                    break;
                }
                crossing[m] = j as u16;
                m += 1;
            }
        }
        if hidden || crowded || (inside && m == 0) {
            continue; // inside and unhidden: c = ∫c
        }
        let crossing = &crossing[..m];
        let f = if m == 0 { coverage(&corners) } else { s.visible_fraction(lo, hi, crossing) };
        if f > 0.0 && s.outline_seen(scene, lo, hi, crossing, stats) {
            rim.offset += s.radiance * f as f32;
            for &j in crossing {
                rim.hides[rim.n_hides as usize] = (rim.n, j);
                rim.n_hides += 1;
            }
            rim.lights[rim.n as usize] = i as u16;
            rim.n += 1;
        }
    }
    (rim.n > 0).then_some(rim)
}

impl Outline {
    /// The outline of the sphere (`center`, `radius`), if its cone lies wholly in front of the
    /// eye.
    fn new(camera: &Camera, center: Vec3A, radius: f32) -> Option<Self> {
        let v = center.as_dvec3() - camera.position.as_dvec3();
        let (r, dist2) = (f64::from(radius), v.length_squared());
        if dist2 <= r * r * (1.0 + 1e-6) {
            return None;
        }
        let cos2 = 1.0 - r * r / dist2;
        // Camera rays go along p = F + u·R + v·U with the camera's f32 vectors, which are unit
        // and orthogonal only to f32 precision: their Gram matrix G stands in for the identity,
        // or the ellipse would be off by that much relative to its small half-angle (1e-4 of it
        // at a light of 2°, a bias of 0.1 % of the light's radiance on the outline).
        let basis = [camera.right, camera.up, camera.forward].map(Vec3A::as_dvec3);
        let g = |i: usize, j: usize| basis[i].dot(basis[j]);
        let [cx, cy, cz] = basis.map(|b| b.dot(v) / dist2.sqrt());
        // The cone is in front when its axis is within 90° − α of the view axis; a margin
        // keeps the ellipse well-conditioned (a nearly parabolic one reaches far beyond any
        // image).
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
        let s = Self { to_center: v, cos2, center, map: [l11, l21, l22], half };
        s.map.iter().chain([half.x, half.y, center.x, center.y].iter()).all(|x| x.is_finite()).then_some(s)
    }

    /// Whether the ellipse's box meets the box [`lo`, `hi`].
    fn overlaps(&self, lo: DVec2, hi: DVec2) -> bool {
        !(hi.x < self.center.x - self.half.x
            || lo.x > self.center.x + self.half.x
            || hi.y < self.center.y - self.half.y
            || lo.y > self.center.y + self.half.y)
    }

    /// Image-plane point (u, v) in the coordinates where the ellipse is the unit disc.
    fn disc_point(&self, u: f64, v: f64) -> DVec2 {
        let w = DVec2::new(u, v) - self.center;
        let [a, b, c] = self.map;
        DVec2::new(a * w.x + b * w.y, c * w.y)
    }

    /// The corners of the pixel [`lo`, `hi`] in disc coordinates, in order around it.
    fn disc_corners(&self, lo: DVec2, hi: DVec2) -> [DVec2; 4] {
        [(lo.x, lo.y), (hi.x, lo.y), (hi.x, hi.y), (lo.x, hi.y)].map(|(u, v)| self.disc_point(u, v))
    }

    /// Unit-disc point `z` back on the image plane.
    fn plane_point(&self, z: DVec2) -> DVec2 {
        let [a, b, c] = self.map;
        let wy = z.y / c;
        DVec2::new((z.x - b * wy) / a, wy) + self.center
    }

    /// Whether image-plane point `w` lies inside the ellipse.
    fn contains(&self, w: DVec2) -> bool {
        self.disc_point(w.x, w.y).length_squared() <= 1.0
    }

    /// The ellipse's chord along the line v = `v`: its ends' u, if it meets the line.
    fn chord(&self, v: f64) -> Option<(f64, f64)> {
        let [a, b, c] = self.map;
        let wy = v - self.center.y;
        let r = 1.0 - (c * wy) * (c * wy);
        (r > 0.0).then(|| {
            let s = r.sqrt();
            (self.center.x + (-b * wy - s) / a, self.center.x + (-b * wy + s) / a)
        })
    }

    /// The v where the outline crosses the line u = `u`.
    fn crossings_of_column(&self, u: f64) -> impl Iterator<Item = f64> + use<> {
        let [a, b, c] = self.map;
        let wx = u - self.center.x;
        // (a·wx + b·wy)² + (c·wy)² = 1, a quadratic in wy.
        let (qa, qb, qc) = (b * b + c * c, a * b * wx, a * a * wx * wx - 1.0);
        let disc = qb * qb - qa * qc;
        let cy = self.center.y;
        let roots = if disc > 0.0 {
            let s = disc.sqrt();
            [cy + (-qb - s) / qa, cy + (-qb + s) / qa]
        } else {
            [f64::NAN; 2]
        };
        roots.into_iter().filter(|v| v.is_finite())
    }

    /// Points to probe at the middle of every arc of the outline within the pixel
    /// [`lo`, `hi`] (an outline wholly inside it at four): (on the outline, half a pixel and at
    /// most 5 % of the radius inside, as far outside), on the image plane.
    fn arc_probes(&self, lo: DVec2, hi: DVec2) -> ([(DVec2, DVec2, DVec2); 8], usize) {
        let q = self.disc_corners(lo, hi);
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
        let mut mids = [0.0f64; 8];
        let m = if n == 0 {
            mids[..4].copy_from_slice(&[0.0, 0.5, 1.0, 1.5].map(|k| k * std::f64::consts::PI));
            4
        } else {
            let angles = &mut angles[..n];
            angles.sort_by(f64::total_cmp);
            let mut m = 0;
            for k in 0..n {
                let next = if k + 1 < n { angles[k + 1] } else { angles[0] + std::f64::consts::TAU };
                let mid = 0.5 * (angles[k] + next);
                if convex_contains(&q, DVec2::new(mid.cos(), mid.sin())) {
                    mids[m] = mid;
                    m += 1;
                }
            }
            m
        };
        let pixel = (0.5 * (q[0] - q[2]).perp_dot(q[1] - q[3])).abs().sqrt();
        let inset = 1.0 - (0.5 * pixel).min(0.05);
        let mut probes = [(DVec2::ZERO, DVec2::ZERO, DVec2::ZERO); 8];
        for (p, &phi) in probes.iter_mut().zip(&mids[..m]) {
            let z = DVec2::new(phi.cos(), phi.sin());
            *p = (self.plane_point(z), self.plane_point(z * inset), self.plane_point(z * (2.0 - inset)));
        }
        (probes, m)
    }

    /// Whether the ray from the eye along `d` meets the sphere.
    #[inline]
    fn meets(&self, d: Vec3A) -> bool {
        let d = d.as_dvec3();
        let dv = d.dot(self.to_center);
        dv > 0.0 && dv * dv >= self.cos2 * d.length_squared() * self.to_center.length_squared()
    }
}

impl Silhouette {
    /// Whether the eye sees what c says just inside and outside the edges of the part of the
    /// light seen in the pixel [`lo`, `hi`] (its occluders `crossing`, indices into
    /// `occluders`): the light just inside its outline at the middle of every arc of it within
    /// the pixel that no occluder hides, and at every arc of an occluder's outline over the
    /// light, that occluder just inside it and the light just outside.
    fn outline_seen(&self, scene: &Scene, lo: DVec2, hi: DVec2, crossing: &[u16], stats: &mut Stats) -> bool {
        let cam = &scene.camera;
        let mut first_hit = |w: DVec2| -> Option<Hit> {
            let d = (cam.forward + w.x as f32 * cam.right + w.y as f32 * cam.up).normalize();
            stats.camera_rays += 1;
            scene.accel.intersect(cam.position, d, 0.0, f32::INFINITY, cam.shutter_open, stats)
        };
        let hidden = |w: DVec2, except: usize| {
            crossing.iter().any(|&j| j as usize != except && self.occluders[j as usize].outline.contains(w))
        };
        let light = Owner::Light(self.light);
        let (probes, m) = self.outline.arc_probes(lo, hi);
        for &(_, inner, _) in &probes[..m] {
            if !hidden(inner, usize::MAX) && first_hit(inner).is_none_or(|h| h.owner != light) {
                return false;
            }
        }
        for &j in crossing {
            let o = &self.occluders[j as usize];
            let (probes, m) = o.outline.arc_probes(lo, hi);
            for &(edge, inner, outer) in &probes[..m] {
                if !self.outline.contains(edge) || hidden(edge, j as usize) {
                    continue;
                }
                if first_hit(inner).is_none_or(|h| h.prim != o.prim) {
                    return false;
                }
                if self.outline.contains(outer)
                    && !hidden(outer, j as usize)
                    && first_hit(outer).is_none_or(|h| h.owner != light)
                {
                    return false;
                }
            }
        }
        true
    }

    /// The fraction of the pixel [`lo`, `hi`] inside the light's outline and outside those of
    /// its occluders `crossing`: the integral over v of the length of that set along the
    /// line, between the v where it is not smooth.
    fn visible_fraction(&self, lo: DVec2, hi: DVec2, crossing: &[u16]) -> f64 {
        let occ = |k: usize| &self.occluders[crossing[k] as usize].outline;
        let length = |v: f64| {
            let Some((a, b)) = self.outline.chord(v) else { return 0.0 };
            let (a, b) = (a.max(lo.x), b.min(hi.x));
            if b <= a {
                return 0.0;
            }
            // The occluders' chords within [a, b], merged in order of their starts.
            let mut hid = [(0.0f64, 0.0f64); MAX_HIDING];
            let mut n = 0;
            for k in 0..crossing.len() {
                if let Some((c, d)) = occ(k).chord(v)
                    && d.min(b) > c.max(a)
                {
                    hid[n] = (c.max(a), d.min(b));
                    n += 1;
                }
            }
            let hid = &mut hid[..n];
            hid.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (mut covered, mut end) = (0.0, a);
            for &(c, d) in hid.iter() {
                let c = c.max(end);
                if d > c {
                    covered += d - c;
                    end = d;
                }
            }
            (b - a) - covered
        };
        // Where the length is not smooth: at the outlines' tops and bottoms and where they
        // cross the pixel's sides (where two outlines cross, the recursion finds the kink).
        let mut cuts = [0.0f64; 2 + 6 * (1 + MAX_HIDING)];
        cuts[..2].copy_from_slice(&[lo.y, hi.y]);
        let mut n = 2;
        for k in 0..=crossing.len() {
            let e = if k == 0 { &self.outline } else { occ(k - 1) };
            let ends = [e.center.y - e.half.y, e.center.y + e.half.y];
            for v in ends.into_iter().chain(e.crossings_of_column(lo.x)).chain(e.crossings_of_column(hi.x)) {
                if v > lo.y && v < hi.y {
                    cuts[n] = v;
                    n += 1;
                }
            }
        }
        let cuts = &mut cuts[..n];
        cuts.sort_by(f64::total_cmp);
        let area_px = (hi.x - lo.x) * (hi.y - lo.y);
        let tol = 1e-13 * area_px;
        let area: f64 =
            cuts.windows(2).filter(|w| w[1] > w[0]).map(|w| smooth_integral(&length, w[0], w[1], tol)).sum();
        (area / area_px).clamp(0.0, 1.0)
    }
}

/// ∫ f over [a, b] to about `tol` per piece, for an f smooth inside but for kinks and growing
/// like √(v − a), √(b − v) at the ends (a chord's length at an outline's top or bottom):
/// under v = a + (b − a)·(3t² − 2t³) those ends are smooth, and Gauss–Legendre halves the
/// pieces until their estimates agree.
fn smooth_integral(f: &impl Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    let g = |t: f64| f(a + (b - a) * t * t * (3.0 - 2.0 * t)) * (b - a) * 6.0 * t * (1.0 - t);
    adaptive_gauss(&g, 0.0, 1.0, gauss8(&g, 0.0, 1.0), tol, 40)
}

fn adaptive_gauss(g: &impl Fn(f64) -> f64, a: f64, b: f64, whole: f64, tol: f64, depth: u32) -> f64 {
    let m = 0.5 * (a + b);
    let (l, r) = (gauss8(g, a, m), gauss8(g, m, b));
    if depth == 0 || (l + r - whole).abs() <= tol {
        l + r
    } else {
        adaptive_gauss(g, a, m, l, tol, depth - 1) + adaptive_gauss(g, m, b, r, tol, depth - 1)
    }
}

/// Eight-point Gauss–Legendre rule over [a, b].
fn gauss8(g: &impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    const X: [f64; 4] =
        [0.183_434_642_495_649_8, 0.525_532_409_916_329, 0.796_666_477_413_626_7, 0.960_289_856_497_536_3];
    const W: [f64; 4] =
        [0.362_683_783_378_362, 0.313_706_645_877_887_3, 0.222_381_034_453_374_5, 0.101_228_536_290_376_3];
    let (c, h) = (0.5 * (a + b), 0.5 * (b - a));
    h * X.iter().zip(&W).map(|(&x, &w)| w * (g(c - h * x) + g(c + h * x))).sum::<f64>()
}

impl PixelRim {
    /// What a sample of this pixel whose camera ray goes from the eye along `d` adds to its
    /// radiance: ∫c − c(d).
    #[inline]
    #[must_use]
    pub fn correction(&self, silhouettes: &[Silhouette], d: Vec3A) -> Vec3A {
        let mut v = self.offset;
        for (k, &i) in self.lights[..self.n as usize].iter().enumerate() {
            let s = &silhouettes[i as usize];
            if s.outline.meets(d)
                && !self.hides[..self.n_hides as usize]
                    .iter()
                    .any(|&(slot, j)| usize::from(slot) == k && s.occluders[j as usize].outline.meets(d))
            {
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

    /// The ellipse z = Lᵀ(w − centre) ∈ unit disc, L = [[l11, 0], [l21, l22]].
    fn ellipse(center: DVec2, l11: f64, l21: f64, l22: f64) -> Outline {
        let (na, nb, nc) = (l11 * l11, l11 * l21, l21 * l21 + l22 * l22);
        let ndet = na * nc - nb * nb;
        let half = DVec2::new((nc / ndet).sqrt(), (na / ndet).sqrt());
        Outline { to_center: DVec3::Z, cos2: 0.5, center, map: [l11, l21, l22], half }
    }

    fn light_with(outline: Outline, occluders: &[Outline]) -> Silhouette {
        let occluders = occluders.iter().map(|&outline| Occluder { outline, prim: 0 }).collect();
        Silhouette { light: 0, radiance: Vec3A::ONE, outline, occluders, reach: 0.0 }
    }

    /// The fraction of [lo, hi] in the light's ellipse and outside its occluders', by the
    /// centres of an n × n grid.
    fn grid_visible(s: &Silhouette, lo: DVec2, hi: DVec2, n: u32) -> f64 {
        let mut inside = 0u64;
        for i in 0..n {
            for j in 0..n {
                let w = lo
                    + (hi - lo) * DVec2::new((f64::from(i) + 0.5) / f64::from(n), (f64::from(j) + 0.5) / f64::from(n));
                inside += u64::from(s.outline.contains(w) && !s.occluders.iter().any(|o| o.outline.contains(w)));
            }
        }
        inside as f64 / f64::from(n * n)
    }

    #[test]
    fn visible_fraction_without_occluders_is_the_closed_form_coverage() {
        let light = light_with(ellipse(DVec2::new(0.1, -0.05), 9.0, 2.5, 7.0), &[]);
        let mut h = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            h = crate::sampling::mix64(h);
            (h >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut crossed = 0;
        for _ in 0..300 {
            let side = 0.002 + 0.05 * next();
            let lo = light.outline.center + (DVec2::new(next(), next()) * 2.0 - 1.0) * (light.outline.half + side);
            let hi = lo + DVec2::splat(side);
            let exact = coverage(&light.outline.disc_corners(lo, hi));
            let numeric = light.visible_fraction(lo, hi, &[]);
            assert!(
                (exact - numeric).abs() < 1e-9,
                "pixel at {lo} side {side}: {exact} closed form, {numeric} integrated"
            );
            crossed += usize::from(exact > 0.0 && exact < 1.0);
        }
        assert!(crossed > 50, "only {crossed} pixels on the outline");
    }

    #[test]
    fn visible_fraction_with_occluders_matches_a_fine_grid_and_the_ellipse_areas() {
        // An occluder wholly inside the pixel and the light: the light's coverage less the
        // occluder's area (π/(l11·l22)).
        let light = ellipse(DVec2::ZERO, 4.0, 0.5, 3.0);
        let small = ellipse(DVec2::new(0.02, 0.01), 60.0, -10.0, 45.0);
        let s = light_with(light, &[small]);
        let (lo, hi) = (DVec2::new(-0.05, -0.04), DVec2::new(0.08, 0.07));
        let area = (hi.x - lo.x) * (hi.y - lo.y);
        let want = 1.0 - std::f64::consts::PI / (60.0 * 45.0) / area;
        let got = s.visible_fraction(lo, hi, &[0]);
        assert!((got - want).abs() < 1e-9, "{got} against {want}");

        // Random pixels where one or two occluders cross the light's outline and each other.
        let mut h = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            h = crate::sampling::mix64(h);
            (h >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut partial = 0;
        for k in 0..60 {
            let light = ellipse(DVec2::ZERO, 8.0 + 4.0 * next(), 3.0 * next() - 1.5, 8.0 + 4.0 * next());
            let occ: Vec<Outline> = (0..1 + k % 2)
                .map(|_| {
                    let c = DVec2::new(next() - 0.5, next() - 0.5) * 0.2;
                    ellipse(c, 10.0 + 20.0 * next(), 6.0 * next() - 3.0, 10.0 + 20.0 * next())
                })
                .collect();
            let s = light_with(light, &occ);
            // A pixel on the first occluder's outline.
            let (phi, side) = (std::f64::consts::TAU * next(), 0.005 + 0.02 * next());
            let lo = occ[0].plane_point(DVec2::new(phi.cos(), phi.sin())) - DVec2::splat(side / 2.0);
            let hi = lo + DVec2::splat(side);
            let all: Vec<u16> = (0..occ.len() as u16).collect();
            let (got, grid) = (s.visible_fraction(lo, hi, &all), grid_visible(&s, lo, hi, 1000));
            assert!((got - grid).abs() < 3e-3, "case {k}: {got} integrated, {grid} by the grid");
            partial += usize::from(got > 0.01 && got < 0.99);
        }
        assert!(partial > 20, "only {partial} pixels partly visible");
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
