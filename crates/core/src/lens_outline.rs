//! Sphere lights seen through a thin lens near focus: their outlines, per lens point, as a
//! control variate. Through a lens, a light in the frame that is nearly in focus keeps the
//! antialiasing noise of its outline that [`crate::light_silhouette`] removes for a pinhole
//! (`bench/variants` V4 seen through a lens of radius 0.1 was at 0.66 of Mitsuba's time to
//! 1 %, against 0.00 through a pinhole), and sampling the lens from the light
//! ([`crate::lens_light`]) does not help: nearly the whole lens sees such a light.
//!
//! For one lens point a, the camera rays of a pixel all leave from a and cross the focal plane
//! at points that are affine in the image-plane point w: the ray through w goes from a along
//! forward + (w − l/f)·(right, up), l being a's offset on the lens and f the focus distance. So
//! seen from a, the light is the ellipse of [`Outline::seen_from`] shifted by l/f, and the
//! fraction of the pixel whose rays meet the light has the closed form of
//! [`light_silhouette::coverage`]. Each sample of a pixel near the outline counts
//! f(x, a) − c(x, a) + C(a), with c = L·[the ray meets the light] and C(a) the pixel's mean of c
//! for that lens point: C(a) is c's expectation over the pixel position given a, so the sum has
//! f's expectation (each sample's pixel and lens points are uniform, whatever couples them),
//! and only the variation of C over the lens is left of the outline's noise, small where the
//! light is in focus and smooth in a (not a step) anywhere.
//!
//! c = f on the light only where nothing hides it. A light takes part if its blur is below its
//! own image radius (a bokeh disc, where a small part of the lens sees the light, is
//! [`crate::lens_light`]'s), if no plane cuts the hull of the lens and the light, and if at
//! most [`MAX_OBSTACLES`] other shapes reach into that hull ([`candidates`]: shapes tested by
//! their planes or bounding spheres; a miss only costs variance). A pixel then takes part
//! unless the rays from the whole lens through it may meet one of those shapes before the
//! light (`LensOutline::obstructed`). A point of the light at depth z moves on the image plane
//! by l·(1/f − 1/z) between lens points, at most `blur`: a pixel whose box, widened by `blur`,
//! lies wholly inside or wholly outside the ellipse seen from the lens centre has constant c
//! and takes no part.

use crate::accel::{Owner, Plane, Primitive};
use crate::camera::{Camera, Raster};
use crate::light::Light;
use crate::light_silhouette::{Outline, coverage};
use crate::scene::Scene;
use crate::shape::Shape;
use glam::{DVec2, DVec3, Vec3A};

/// Most lens outlines one pixel subtracts.
const MAX_PER_PIXEL: usize = 4;

/// Most shape tests over all lights (lights in view × shapes); past it, lights do not take
/// part.
const CLEAR_TESTS: usize = 1 << 22;

/// Most shapes reaching into the hull of the lens and a light that still takes part.
const MAX_OBSTACLES: usize = 16;

/// A sphere light in view of the lens near focus.
#[derive(Clone, Debug, PartialEq)]
pub struct LensOutline {
    /// Index of the light in the scene.
    pub light: u32,
    center: DVec3,
    radius: f64,
    radiance: Vec3A,
    /// The light seen from the lens centre.
    outline: Outline,
    /// How far any point of the light's image moves between lens points (image-plane units).
    blur: f64,
    /// Balls around the shapes that reach into the hull of the lens and the light: pixels
    /// whose rays may meet one take no part.
    obstacles: Vec<(DVec3, f64)>,
}

/// The lights of `lights` that take part (see the module comment), given the scene's
/// primitives and planes; empty for a pinhole.
#[must_use]
pub fn candidates(camera: &Camera, lights: &[Light], prims: &[Primitive], planes: &[Plane]) -> Vec<LensOutline> {
    if !camera.has_lens() {
        return Vec::new();
    }
    let eye = camera.position.as_dvec3();
    let forward = camera.forward.as_dvec3();
    let (a, f) = (f64::from(camera.aperture_radius), f64::from(camera.focus_distance));
    let mut tests = 0usize;
    lights
        .iter()
        .enumerate()
        .filter_map(|(i, l)| {
            let Light::Sphere(s) = l else { return None };
            if s.radiance.max_element() <= 0.0 {
                return None;
            }
            let (center, radius) = (s.center.as_dvec3(), f64::from(s.radius));
            let z = (center - eye).dot(forward);
            // Wholly in front of the lens plane: every lens point then sees an ellipse.
            if z - radius <= 1e-3 * z.abs().max(radius) {
                return None;
            }
            let outline = Outline::new(camera, s.center, s.radius)?;
            let blur = a * (1.0 / f - 1.0 / (z - radius)).abs().max((1.0 / f - 1.0 / (z + radius)).abs());
            // In view of an image of any aspect up to lens_light's bound, and no bokeh disc.
            let (tv, half) = (f64::from(camera.tan_half_vfov), outline.half + DVec2::splat(blur));
            let tu = tv * f64::from(crate::lens_light::MAX_ASPECT);
            if outline.center.x.abs() - half.x >= tu || outline.center.y.abs() - half.y >= tv {
                return None;
            }
            if blur > outline.half.min_element() {
                return None;
            }
            tests += prims.len() + planes.len();
            let hull = Hull { eye, forward, lens: a, center, radius };
            let beside =
                |p: &Plane| p.velocity == Vec3A::ZERO && hull.beside_plane(p.point.as_dvec3(), p.normal.as_dvec3());
            if tests > CLEAR_TESTS || !planes.iter().all(beside) {
                return None;
            }
            let shutter = (camera.shutter_open, camera.shutter_close);
            let mut obstacles = Vec::new();
            for p in prims {
                if p.owner == Owner::Light(i as u32) || hull.misses(p, shutter) {
                    continue;
                }
                if obstacles.len() == MAX_OBSTACLES {
                    return None;
                }
                obstacles.push(bounding_ball(p, shutter));
            }
            Some(LensOutline { light: i as u32, center, radius, radiance: s.radiance, outline, blur, obstacles })
        })
        .collect()
}

/// The convex hull of the lens disc (centre `eye`, radius `lens`, facing `forward`) and a
/// sphere light: every camera ray that reaches the light runs inside it.
struct Hull {
    eye: DVec3,
    forward: DVec3,
    lens: f64,
    center: DVec3,
    radius: f64,
}

impl Hull {
    /// Whether the hull lies wholly on one side of the plane through `point` with unit normal
    /// `n`.
    fn beside_plane(&self, point: DVec3, n: DVec3) -> bool {
        let (de, ds) = ((self.eye - point).dot(n), (self.center - point).dot(n));
        // The lens disc's distances to the plane range over de ± lens·|n × forward|.
        let spread = self.lens * n.cross(self.forward).length();
        (de > spread && ds > self.radius) || (de < -spread && ds < -self.radius)
    }

    /// Whether primitive `p` (a moving one over the `shutter` interval) surely stays out of the
    /// hull.
    fn misses(&self, p: &Primitive, shutter: (f32, f32)) -> bool {
        if p.velocity != Vec3A::ZERO {
            let (c, r) = bounding_ball(p, shutter);
            return self.ball_misses(c, r);
        }
        // Boxes apart first: most of a large mesh's triangles are rejected without a root.
        let (lo, hi) = p.shape.bounds();
        let (hull_lo, hull_hi) = (
            (self.eye - DVec3::splat(self.lens)).min(self.center - DVec3::splat(self.radius)),
            (self.eye + DVec3::splat(self.lens)).max(self.center + DVec3::splat(self.radius)),
        );
        if lo.as_dvec3().cmpgt(hull_hi).any() || hi.as_dvec3().cmplt(hull_lo).any() {
            return true;
        }
        match p.shape {
            Shape::Sphere { center, radius } => self.ball_misses(center.as_dvec3(), f64::from(radius)),
            Shape::Triangle { v0, e1, e2, .. } => self.polygon_misses(&[v0, v0 + e1, v0 + e2]),
            Shape::Quad { corner, edge_u, edge_v, .. } => {
                self.polygon_misses(&[corner, corner + edge_u, corner + edge_u + edge_v, corner + edge_v])
            }
            Shape::Instance { lo, hi, .. } => {
                let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
                self.ball_misses(0.5 * (lo + hi), 0.5 * (hi - lo).length())
            }
        }
    }

    fn polygon_misses(&self, points: &[Vec3A]) -> bool {
        let mut p = [DVec3::ZERO; 4];
        for (q, v) in p.iter_mut().zip(points) {
            *q = v.as_dvec3();
        }
        let p = &p[..points.len()];
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        if n != DVec3::ZERO && self.beside_plane(p[0], n) {
            return true;
        }
        let mid = p.iter().copied().sum::<DVec3>() / p.len() as f64;
        self.ball_misses(mid, p.iter().map(|q| q.distance(mid)).fold(0.0, f64::max))
    }

    /// Whether the ball (`c`, `r`) stays out of the hull. A point of the hull is within
    /// lens + λ·(radius − lens) of eye + λ·(centre − eye) for some λ in [0, 1].
    fn ball_misses(&self, c: DVec3, r: f64) -> bool {
        let axis = self.center - self.eye;
        let margin = r * (1.0 + 1e-9) + 1e-9 * axis.length();
        // Far from the axis segment by more than the larger radius: no search needed (a large
        // mesh's triangles away from the light cost a few operations each).
        let t = ((c - self.eye).dot(axis) / axis.length_squared()).clamp(0.0, 1.0);
        if c.distance(self.eye + axis * t) - self.lens.max(self.radius) > margin {
            return true;
        }
        least_gap(c, (self.eye, self.center), (self.lens, self.radius), (0.0, 1.0)) > margin
    }
}

/// The least over t in `span` of |c − (a + t·(b − a))| − (ra + t·(rb − ra)): a distance less a
/// linear radius, convex in t, so a ternary search finds it.
fn least_gap(c: DVec3, (a, b): (DVec3, DVec3), (ra, rb): (f64, f64), (t0, t1): (f64, f64)) -> f64 {
    let gap = |t: f64| c.distance(a + (b - a) * t) - (ra + (rb - ra) * t);
    let (mut lo, mut hi) = (t0, t1);
    for _ in 0..60 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if gap(m1) <= gap(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    gap(0.5 * (lo + hi))
}

/// A ball around primitive `p` over the `shutter` interval.
fn bounding_ball(p: &Primitive, (t0, t1): (f32, f32)) -> (DVec3, f64) {
    let (lo, hi) = p.shape.bounds();
    let (m0, m1) = (p.velocity * t0, p.velocity * t1);
    let (lo, hi) = ((lo + m0.min(m1)).as_dvec3(), (hi + m0.max(m1)).as_dvec3());
    (0.5 * (lo + hi), 0.5 * (hi - lo).length())
}

impl LensOutline {
    /// Whether a camera ray of the pixel [`lo`, `hi`] may meet one of the obstacles before the
    /// light's far side. The ray from lens point a through focal-plane point F is, at depth
    /// t·f, (1 − t)·a + t·F: within A·|1 − t| + t·h of (1 − t)·eye + t·Fc, with Fc the centre
    /// of the pixel's focal-plane square and h its half-diagonal (a radius linear in t on
    /// either side of the focal plane).
    fn obstructed(&self, camera: &Camera, lo: DVec2, hi: DVec2) -> bool {
        let eye = camera.position.as_dvec3();
        let f = f64::from(camera.focus_distance);
        let [right, up, forward] = [camera.right, camera.up, camera.forward].map(Vec3A::as_dvec3);
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        let fc = eye + (forward + right * mid.x + up * mid.y) * f;
        let h = f * half.length();
        let a = f64::from(camera.aperture_radius);
        let far = ((self.center - eye).dot(forward) + self.radius) / f;
        let (axis, widest) = ((fc - eye) * far, a.max(h).max(a * (far - 1.0).abs() + far * h));
        self.obstacles.iter().any(|&(c, r)| {
            let margin = r * (1.0 + 1e-9) + 1e-9 * f;
            let t = ((c - eye).dot(axis) / axis.length_squared()).clamp(0.0, 1.0);
            if c.distance(eye + axis * t) - widest > margin {
                return false;
            }
            least_gap(c, (eye, fc), (a, h), (0.0, far.min(1.0))) <= margin
                || far > 1.0 && least_gap(c, (eye, fc), (-a, h), (1.0, far)) <= margin
        })
    }
}

/// The lens outlines crossing one pixel: its box on the image plane and the lights.
#[derive(Clone, Copy, Debug)]
pub struct LensRim {
    lo: DVec2,
    hi: DVec2,
    /// Indices into the scene's lens outlines.
    lights: [u16; MAX_PER_PIXEL],
    n: u8,
}

/// The lens outlines whose band of blur crosses pixel `(x, y)` of the image with raster map
/// `raster`, or `None`.
#[must_use]
pub fn pixel(scene: &Scene, raster: &Raster, x: u32, y: u32) -> Option<LensRim> {
    let outlines = &scene.lens_outlines;
    if outlines.is_empty() {
        return None;
    }
    let (lo, hi) = raster.pixel_box(x, y);
    let mut rim = LensRim { lo, hi, lights: [0; MAX_PER_PIXEL], n: 0 };
    for (i, o) in outlines.iter().enumerate().take(usize::from(u16::MAX)) {
        if rim.n as usize == MAX_PER_PIXEL {
            break;
        }
        let (wlo, whi) = (lo - DVec2::splat(o.blur), hi + DVec2::splat(o.blur));
        if !o.outline.overlaps(wlo, whi) {
            continue;
        }
        let corners = o.outline.disc_corners(wlo, whi);
        if corners.iter().all(|z| z.length_squared() <= 1.0) || coverage(&corners) == 0.0 {
            continue;
        }
        if !o.obstacles.is_empty() && o.obstructed(&scene.camera, lo, hi) {
            continue;
        }
        rim.lights[rim.n as usize] = i as u16;
        rim.n += 1;
    }
    (rim.n > 0).then_some(rim)
}

impl LensRim {
    /// What a sample of this pixel whose camera ray leaves lens point `o` along `d` adds to its
    /// radiance: C(a) − c(x, a) for each light.
    #[must_use]
    pub fn correction(&self, outlines: &[LensOutline], camera: &Camera, o: Vec3A, d: Vec3A) -> Vec3A {
        let eye = o.as_dvec3();
        let l = eye - camera.position.as_dvec3();
        let f = f64::from(camera.focus_distance);
        let shift = DVec2::new(l.dot(camera.right.as_dvec3()), l.dot(camera.up.as_dvec3())) / f;
        let (lo, hi) = (self.lo - shift, self.hi - shift);
        let mut v = Vec3A::ZERO;
        for &i in &self.lights[..self.n as usize] {
            let s = &outlines[i as usize];
            // C(a) and c from the same ellipse; where none is found (a degenerate lens point)
            // the sample takes neither, which leaves its expectation given a unchanged.
            let Some(seen) = Outline::seen_from(camera, eye, s.center, s.radius) else { continue };
            let mut k = coverage(&seen.disc_corners(lo, hi)) as f32;
            if seen.meets(d) {
                k -= 1.0;
            }
            v += s.radiance * k;
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::sampling::test_uniforms as uniforms;

    /// A point of the cube [−s, s]³.
    fn r3(u: &mut impl FnMut() -> f64, s: f64) -> DVec3 {
        DVec3::new(2.0 * u() - 1.0, 2.0 * u() - 1.0, 2.0 * u() - 1.0) * s
    }

    #[test]
    fn balls_and_planes_said_to_miss_the_hull_miss_every_point_of_it() {
        // Random hulls of a lens and a light, random balls and planes: none said to miss holds
        // any of 4000 points of the hull (a point of the lens disc and one of the light's ball,
        // mixed); of those no point meets, most are said to miss (the test is loose only
        // where the interpolated radius exceeds the hull's).
        let mut u = uniforms(29);
        let (mut balls_missed, mut balls_clear, mut planes_missed, mut planes_clear) = (0, 0, 0, 0);
        for case in 0..400 {
            let (eye, center) = (r3(&mut u, 1.0), r3(&mut u, 1.0) + DVec3::new(0.0, 0.0, -6.0));
            let forward = (r3(&mut u, 0.2) + DVec3::NEG_Z).normalize();
            let hull = Hull { eye, forward, lens: 0.05 + 0.3 * u(), center, radius: 0.1 + 0.9 * u() };
            let (side, up) = (forward.any_orthonormal_pair().0, forward.any_orthonormal_pair().1);
            let points: Vec<DVec3> = (0..4000)
                .map(|_| {
                    let (rho, phi) = (u().sqrt() * hull.lens, std::f64::consts::TAU * u());
                    let on_lens = eye + (side * phi.cos() + up * phi.sin()) * rho;
                    let in_ball = loop {
                        let p = DVec3::new(2.0 * u() - 1.0, 2.0 * u() - 1.0, 2.0 * u() - 1.0);
                        if p.length_squared() <= 1.0 {
                            break center + p * hull.radius;
                        }
                    };
                    let t = u();
                    on_lens * (1.0 - t) + in_ball * t
                })
                .collect();
            let ball_c = eye + (center - eye) * (1.4 * u() - 0.2) + r3(&mut u, 1.5);
            let ball_r = 0.05 + 0.6 * u();
            let hit = points.iter().any(|p| p.distance(ball_c) <= ball_r);
            if hull.ball_misses(ball_c, ball_r) {
                assert!(!hit, "case {case}: a ball said to miss holds a point of the hull");
                balls_missed += 1;
            }
            balls_clear += usize::from(!hit);
            let n = r3(&mut u, 1.0).normalize();
            let point = eye + (center - eye) * (1.6 * u() - 0.3) + r3(&mut u, 0.8);
            let crossed =
                points.iter().any(|p| (p - point).dot(n) > 0.0) && points.iter().any(|p| (p - point).dot(n) < 0.0);
            if hull.beside_plane(point, n) {
                assert!(!crossed, "case {case}: a plane said to miss cuts the hull");
                planes_missed += 1;
            }
            planes_clear += usize::from(!crossed);
        }
        assert!(
            balls_missed * 10 > balls_clear * 7 && balls_missed > 100,
            "{balls_missed} of {balls_clear} clear balls said to miss"
        );
        assert!(
            planes_missed * 10 > planes_clear * 9 && planes_missed > 50,
            "{planes_missed} of {planes_clear} clear planes said to miss"
        );
    }
}
