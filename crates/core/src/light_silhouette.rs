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
//! outline's pixels). For what hides the light wherever a ray meets both (static spheres,
//! whose outlines are ellipses, and triangles and quads, which project to convex polygons,
//! that lie wholly nearer the eye than the light or apart from it and in front of it: see
//! [`polygon_cover`]; a wall or floor running past the eye is cut just in front of it), c
//! leaves out what they hide: c(x) = L·[x meets the light and none of them], whose integral
//! over a pixel (the light's ellipse less their covers) is the integral over v of the length
//! of that set along the line (`Silhouette::visible_fraction`, Gauss–Legendre between the
//! places the length is not smooth). A light's occluders are binned in a grid over its
//! ellipse, so that a mesh in front of it costs a pixel only its triangles there. Other
//! occluders (planes, placed meshes, moving shapes, shapes that meet the light, spheres
//! reaching behind the eye) keep their edges' noise, f − c jumping there by as much as f did;
//! a sample can be negative.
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
use glam::{DMat3, DVec2, DVec3, Vec3A};

/// A sphere seen from the eye: the cone of directions that meet it, and the ellipse the cone
/// cuts in the image plane at unit distance (coordinates u along `right`, v along `up`, as
/// [`Camera::raster`] maps pixels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Outline {
    /// Centre of the sphere relative to the eye.
    to_center: DVec3,
    /// cos² of the cone's half-angle: a direction d meets the sphere iff d·v > 0 and
    /// (d·v)² ≥ cos²·|d|²·|v|² (v = `to_center`).
    cos2: f64,
    /// Centre of the ellipse.
    pub(crate) center: DVec2,
    /// z = (a·w.x + b·w.y, c·w.y) maps w = (u, v) − centre into the unit disc.
    map: [f64; 3],
    /// Half extents of the ellipse along u and v.
    pub(crate) half: DVec2,
}

/// A sphere light whose outline camera rays may see.
#[derive(Clone, Debug, PartialEq)]
pub struct Silhouette {
    /// Index of the light in the scene.
    light: u32,
    /// Radiance of the light.
    radiance: Vec3A,
    outline: Outline,
    /// What hides the light wherever both are seen and overlaps its outline (static spheres,
    /// triangles and quads): c leaves out what they hide, so that their edges in front of the
    /// light lose their noise too.
    occluders: Vec<Occluder>,
    /// The occluders by the cells of a grid over the outline's box.
    grid: Grid,
    /// World directions to the image plane: q = M·d, (u, v) = (q.x, q.y) / q.z.
    to_plane: DMat3,
    /// The largest half extent along v of the scene's silhouettes (see [`candidates`]).
    reach: f64,
}

/// Something in front of a light (see [`Silhouette::occluders`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Occluder {
    cover: Cover,
    /// Its primitive in the scene's accel ([`Hit::prim`]).
    prim: u32,
}

/// What an occluder covers of the image plane.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Cover {
    /// A sphere's outline.
    Disc(Outline),
    /// A triangle's or quad's corners.
    Polygon(Polygon),
}

/// A convex polygon of three to five corners on the image plane, counter-clockwise (a quad
/// cut by a plane in front of the eye has five).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Polygon {
    corners: [DVec2; 5],
    /// How many of `corners` are used.
    n: usize,
    /// Its box.
    lo: DVec2,
    hi: DVec2,
}

/// A light's occluders binned by the cells of an n × n grid over its outline's box, so that a
/// pixel tests only those whose boxes share a cell with it (a mesh in front of a light lists
/// thousands of triangles).
#[derive(Clone, Debug, PartialEq)]
struct Grid {
    lo: DVec2,
    /// Cells per unit of u and v.
    scale: DVec2,
    n: u32,
    /// Cell c holds `items[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    items: Vec<u16>,
}

/// Most outlines one pixel subtracts (pixels crossed by more count the first ones only, which
/// is as unbiased).
const MAX_PER_PIXEL: usize = 4;

/// Most occluder edges a pixel's variate follows; a light whose occluders cross a pixel more
/// often than that takes no variate there.
const MAX_HIDING: usize = 48;

/// Most occluders listed per light (in the accel's order).
const MAX_OCCLUDERS: usize = u16::MAX as usize;

/// Most occluders listed over all lights (about 110 bytes each).
const MAX_LISTED: usize = 1 << 18;

/// Most primitive tests over all lights (lights in view × primitives).
const OCCLUDER_TESTS: usize = 1 << 24;

/// The silhouettes of `lights` seen by `camera`, with what among `prims` (the scene's
/// primitives, in its accel's order) lies in front of each (see the module comment); empty for
/// a lens.
#[must_use]
pub fn candidates(camera: &Camera, lights: &[Light], prims: &[Primitive]) -> Vec<Silhouette> {
    if camera.has_lens() {
        return Vec::new();
    }
    let from_plane = DMat3::from_cols(camera.right.as_dvec3(), camera.up.as_dvec3(), camera.forward.as_dvec3());
    let to_plane = from_plane.inverse();
    if !to_plane.is_finite() {
        return Vec::new();
    }
    // Every light in view looks at every primitive: past a budget of such tests, or of
    // occluders listed, the remaining lights list none (a scene of hundreds of lights in the
    // frame over a large mesh builds in milliseconds, not seconds).
    let (mut tests, mut listed) = (0usize, 0usize);
    let mut list: Vec<Silhouette> = lights
        .iter()
        .enumerate()
        .filter_map(|(i, l)| match l {
            Light::Sphere(s) if s.radiance.max_element() > 0.0 => {
                let outline = Outline::new(camera, s.center, s.radius)?;
                if !in_view(camera, &outline) {
                    return None;
                }
                tests += prims.len();
                let occluders = if tests <= OCCLUDER_TESTS && listed < MAX_LISTED {
                    occluders(
                        camera,
                        &outline,
                        f64::from(s.radius),
                        (&to_plane, &from_plane),
                        prims,
                        MAX_LISTED - listed,
                    )
                } else {
                    Vec::new()
                };
                listed += occluders.len();
                let grid = Grid::new(&outline, &occluders);
                Some(Silhouette {
                    light: i as u32,
                    radiance: s.radiance,
                    outline,
                    occluders,
                    grid,
                    to_plane,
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

/// The static spheres, triangles and quads among `prims` that hide the light of outline
/// `light` and radius `radius` wherever a ray meets both (see [`in_front`]) and whose covers
/// reach into its outline's box, at most `budget` of them. `from_plane` maps image-plane
/// points (u, v, 1) to world directions.
fn occluders(
    camera: &Camera,
    light: &Outline,
    radius: f64,
    (to_plane, from_plane): (&DMat3, &DMat3),
    prims: &[Primitive],
    budget: usize,
) -> Vec<Occluder> {
    let eye = camera.position.as_dvec3();
    let dist = light.to_center.length();
    let (near, axis) = (dist - radius, light.to_center / dist);
    let (sin_l, cos_l) = (radius / dist, light.cos2.sqrt());
    let (lo, hi) = (light.center - light.half, light.center + light.half);
    let ball = (eye + light.to_center, radius);
    let mut list = Vec::new();
    for (i, p) in prims.iter().enumerate() {
        if list.len() == MAX_OCCLUDERS.min(budget) {
            break;
        }
        if p.velocity != Vec3A::ZERO {
            continue;
        }
        let cover = match p.shape {
            Shape::Sphere { center, radius } => {
                let v = center.as_dvec3() - eye;
                let (d, r) = (v.length(), f64::from(radius));
                // The two cones overlap iff the angle between their axes is below the sum of
                // their half-angles: a cheap cull before the ellipse.
                let (sin_o, cos_axes) = (r / d, v.dot(axis) / d);
                let cos_o = (1.0 - sin_o * sin_o).max(0.0).sqrt();
                if cos_axes < cos_l * cos_o - sin_l * sin_o {
                    continue;
                }
                disc_cover(camera, center, radius, near, light, ball)
            }
            Shape::Triangle { v0, e1, e2, .. } => {
                polygon_cover(&[v0, v0 + e1, v0 + e2], eye, near, (to_plane, from_plane), light, ball)
            }
            Shape::Quad { corner, edge_u, edge_v, .. } => polygon_cover(
                &[corner, corner + edge_u, corner + edge_u + edge_v, corner + edge_v],
                eye,
                near,
                (to_plane, from_plane),
                light,
                ball,
            ),
            Shape::Instance { .. } => None,
        };
        if let Some(cover) = cover
            && cover.overlaps(lo, hi)
        {
            list.push(Occluder { cover, prim: i as u32 });
        }
    }
    list
}

/// The cover of the static sphere (`center`, `radius`) if it hides the light (outline
/// `light`, `ball` its centre and radius) wherever a ray meets both, as [`polygon_cover`]
/// decides for polygons (two disjoint balls are convex too).
fn disc_cover(
    camera: &Camera,
    center: Vec3A,
    radius: f32,
    near: f64,
    light: &Outline,
    ball: (DVec3, f64),
) -> Option<Cover> {
    let o = Outline::new(camera, center, radius)?;
    let (c, r) = (center.as_dvec3(), f64::from(radius));
    let in_front = c.distance(camera.position.as_dvec3()) + r < near
        || c.distance(ball.0) > (ball.1 + r) * (1.0 + 1e-9)
            && cones_common_direction(&o, light)
                .is_some_and(|dir| matches!((o.entry(dir), light.entry(dir)), (Some(a), Some(b)) if a < b));
    in_front.then_some(Cover::Disc(o))
}

/// The cover of the convex polygon `points` if it hides the light (outline `light`, `ball` its
/// centre and radius) wherever a ray meets both: it lies wholly nearer the eye than the light's
/// nearest point `near`, or it is apart from the light and in front of it along one ray
/// through both. The rays through both form the intersection of two convex cones, which is
/// connected, and along each of them the polygon's point and the sphere's chord are disjoint:
/// which comes first cannot change from one such ray to another, so one ray decides (a wall
/// reaching back beyond the light, a mesh's triangles at the light's depth).
fn polygon_cover(
    points: &[Vec3A],
    eye: DVec3,
    near: f64,
    (to_plane, from_plane): (&DMat3, &DMat3),
    light: &Outline,
    ball: (DVec3, f64),
) -> Option<Cover> {
    // A polygon reaching behind the eye (a wall or floor running past the camera) is cut at
    // a depth of a thousandth of the light's: its part nearer than that lies beyond the cut's
    // image, which must then leave the light's ellipse on the side of the rest.
    let (poly, cut) = Polygon::project(points, eye, to_plane, 1e-3 * near)?;
    if let Some((a, b)) = cut {
        let side = |w: DVec2| (b - a).perp_dot(w - a);
        let inner = side(poly.centroid());
        let (lo, hi) = (light.center - light.half, light.center + light.half);
        let box_corners = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
        if !box_corners.iter().all(|&w| side(w) * inner > 0.0) {
            return None;
        }
    }
    let mut corners = [DVec3::ZERO; 4];
    for (c, q) in corners.iter_mut().zip(points) {
        *c = q.as_dvec3();
    }
    let p = &corners[..points.len()];
    if p.iter().all(|q| q.distance(eye) < near) {
        return Some(Cover::Polygon(poly));
    }
    let (center, radius) = ball;
    let apart = (1..p.len() - 1)
        .all(|k| closest_on_triangle(center, p[0], p[k], p[k + 1]).distance(center) > radius * (1.0 + 1e-9));
    if !apart {
        return None;
    }
    let w = poly.common_point(light)?;
    let dir = *from_plane * DVec3::new(w.x, w.y, 1.0);
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    let t_poly = n.dot(p[0] - eye) / n.dot(dir);
    let t_light = light.entry(dir)?;
    (t_poly > 0.0 && t_poly < t_light).then_some(Cover::Polygon(poly))
}

/// A direction inside both the cone of `a` and that of `b` (which overlap), on the great
/// circle through their axes: the middle of the arc they share there.
fn cones_common_direction(a: &Outline, b: &Outline) -> Option<DVec3> {
    let (x, y) = (a.to_center.normalize(), b.to_center.normalize());
    let half_angle = |o: &Outline| o.cos2.sqrt().clamp(-1.0, 1.0).acos();
    let theta = x.dot(y).clamp(-1.0, 1.0).acos();
    if theta < 1e-12 {
        return Some(x);
    }
    let phi = (0.5 * (theta + half_angle(a) - half_angle(b))).clamp(0.0, theta);
    let d = (x * (theta - phi).sin() + y * phi.sin()) / theta.sin();
    d.is_finite().then_some(d)
}

/// The point of triangle (`a`, `b`, `c`) nearest `p` (Ericson, Real-Time Collision Detection
/// §5.1.5: by the Voronoi region of `p`).
fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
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
    /// The occluders whose edges cross the pixel: (place in `lights`, index among that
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
    let (lo, hi) = raster.pixel_box(x, y);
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
        // The occluders whose edges cross the pixel; one that covers it hides the light there
        // (c = 0 = ∫c).
        let mut crossing = [0u16; MAX_HIDING];
        let (mut m, mut hidden, mut crowded) = (0, false, false);
        let room = MAX_HIDING - rim.n_hides as usize;
        s.grid.visit(&s.occluders, lo, hi, |j| {
            let c = &s.occluders[j].cover;
            if !c.overlaps(lo, hi) {
                return true;
            }
            if c.covers(lo, hi) {
                hidden = true;
                return false;
            }
            if c.crosses(lo, hi) {
                if m == room {
                    crowded = true;
                    return false;
                }
                crossing[m] = j as u16;
                m += 1;
            }
            true
        });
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
    pub(crate) fn new(camera: &Camera, center: Vec3A, radius: f32) -> Option<Self> {
        Self::seen_from(camera, camera.position.as_dvec3(), center.as_dvec3(), f64::from(radius))
    }

    /// [`Outline::new`] from eye point `eye` with the camera's axes (a point on its lens).
    pub(crate) fn seen_from(camera: &Camera, eye: DVec3, center: DVec3, r: f64) -> Option<Self> {
        let v = center - eye;
        let dist2 = v.length_squared();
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
    pub(crate) fn overlaps(&self, lo: DVec2, hi: DVec2) -> bool {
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
    pub(crate) fn disc_corners(&self, lo: DVec2, hi: DVec2) -> [DVec2; 4] {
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
    /// [`lo`, `hi`] (an outline wholly inside it at four, none in a pixel wholly inside it):
    /// (on the outline, half a pixel and at most 5 % of the radius inside, as far outside), on
    /// the image plane.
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
        let m = if n == 0 && q.iter().all(|z| z.length_squared() <= 1.0) {
            0 // the pixel is inside: no outline in it
        } else if n == 0 {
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

    /// Where the ray from the eye along `d` enters the sphere, in units of |d|.
    fn entry(&self, d: DVec3) -> Option<f64> {
        let (b, dd, vv) = (d.dot(self.to_center), d.length_squared(), self.to_center.length_squared());
        let disc = b * b - dd * vv * self.cos2;
        (b > 0.0 && disc >= 0.0).then(|| (b - disc.sqrt()) / dd)
    }

    /// Whether the ray from the eye along `d` meets the sphere.
    #[inline]
    pub(crate) fn meets(&self, d: Vec3A) -> bool {
        let d = d.as_dvec3();
        let dv = d.dot(self.to_center);
        dv > 0.0 && dv * dv >= self.cos2 * d.length_squared() * self.to_center.length_squared()
    }
}

impl Polygon {
    /// The corners of `points` (a triangle's or a quad's, in order around it) on the image
    /// plane; `None` for a polygon seen edge on or wholly behind the eye. A polygon with a
    /// corner at or behind the eye is cut at depth `cut_depth` (along the view axis): then
    /// also the image of the cut, whose far side holds the image of the part cut off.
    #[allow(clippy::type_complexity)]
    fn project(
        points: &[Vec3A],
        eye: DVec3,
        to_plane: &DMat3,
        cut_depth: f64,
    ) -> Option<(Self, Option<(DVec2, DVec2)>)> {
        let mut view = [DVec3::ZERO; 4];
        let mut behind = false;
        for (q, p) in view.iter_mut().zip(points) {
            let w = p.as_dvec3() - eye;
            *q = *to_plane * w;
            behind |= q.z <= 1e-9 * w.length();
        }
        let view = &view[..points.len()];
        let mut corners = [DVec2::ZERO; 5];
        let (n, cut) = if behind {
            // Sutherland–Hodgman against depth ≥ cut_depth: a convex polygon stays convex and
            // gains at most one corner.
            let (mut n, mut cut) = (0, [DVec2::ZERO; 2]);
            let mut n_cut = 0;
            for (k, &a) in view.iter().enumerate() {
                let b = view[(k + 1) % view.len()];
                if a.z >= cut_depth {
                    corners[n] = DVec2::new(a.x / a.z, a.y / a.z);
                    n += 1;
                }
                if (a.z >= cut_depth) != (b.z >= cut_depth) {
                    let q = a + (b - a) * ((cut_depth - a.z) / (b.z - a.z));
                    let c = DVec2::new(q.x / cut_depth, q.y / cut_depth);
                    corners[n] = c;
                    n += 1;
                    if n_cut < 2 {
                        cut[n_cut] = c;
                    }
                    n_cut += 1;
                }
            }
            if n < 3 || n_cut != 2 {
                return None;
            }
            (n, Some((cut[0], cut[1])))
        } else {
            for (c, q) in corners.iter_mut().zip(view) {
                *c = DVec2::new(q.x / q.z, q.y / q.z);
            }
            (view.len(), None)
        };
        let twice_area: f64 = (0..n).map(|k| corners[k].perp_dot(corners[(k + 1) % n])).sum();
        if !corners.iter().all(|c| c.is_finite()) || twice_area == 0.0 {
            return None;
        }
        if twice_area < 0.0 {
            corners[..n].reverse();
        }
        let lo = corners[..n].iter().fold(DVec2::INFINITY, |a, &c| a.min(c));
        let hi = corners[..n].iter().fold(DVec2::NEG_INFINITY, |a, &c| a.max(c));
        Some((Self { corners, n, lo, hi }, cut))
    }

    /// The mean of its corners: a point inside it.
    fn centroid(&self) -> DVec2 {
        self.corners[..self.n].iter().sum::<DVec2>() / self.n as f64
    }

    fn edges(&self) -> impl Iterator<Item = (DVec2, DVec2)> + '_ {
        (0..self.n).map(|k| (self.corners[k], self.corners[(k + 1) % self.n]))
    }

    fn contains(&self, w: DVec2) -> bool {
        self.edges().all(|(a, b)| (b - a).perp_dot(w - a) >= 0.0)
    }

    /// A point inside both the polygon and the ellipse `o`, if they overlap by more than a
    /// touch: the ellipse's centre, or the middle of an edge's part inside the ellipse.
    fn common_point(&self, o: &Outline) -> Option<DVec2> {
        if self.contains(o.center) {
            return Some(o.center);
        }
        self.edges().find_map(|(a, b)| {
            let (za, zb) = (o.disc_point(a.x, a.y), o.disc_point(b.x, b.y));
            let e = zb - za;
            let (qa, qb, qc) = (e.length_squared(), za.dot(e), za.length_squared() - 1.0);
            let disc = qb * qb - qa * qc;
            if !(qa > 0.0 && disc > 0.0) {
                return None;
            }
            let s = disc.sqrt();
            let (t0, t1) = (((-qb - s) / qa).max(0.0), ((-qb + s) / qa).min(1.0));
            (t0 < t1).then(|| a + (b - a) * (0.5 * (t0 + t1)))
        })
    }
}

impl Cover {
    /// The box of what it covers.
    fn bounds(&self) -> (DVec2, DVec2) {
        match self {
            Cover::Disc(o) => (o.center - o.half, o.center + o.half),
            Cover::Polygon(p) => (p.lo, p.hi),
        }
    }

    /// Whether its box meets the box [`lo`, `hi`].
    fn overlaps(&self, lo: DVec2, hi: DVec2) -> bool {
        let (a, b) = self.bounds();
        !(hi.x < a.x || lo.x > b.x || hi.y < a.y || lo.y > b.y)
    }

    fn contains(&self, w: DVec2) -> bool {
        match self {
            Cover::Disc(o) => o.contains(w),
            Cover::Polygon(p) => p.contains(w),
        }
    }

    /// Whether it covers the whole pixel [`lo`, `hi`] (both are convex: its corners do).
    fn covers(&self, lo: DVec2, hi: DVec2) -> bool {
        [(lo.x, lo.y), (hi.x, lo.y), (hi.x, hi.y), (lo.x, hi.y)].iter().all(|&(u, v)| self.contains(DVec2::new(u, v)))
    }

    /// Whether it covers some of the pixel [`lo`, `hi`], whose box it overlaps.
    fn crosses(&self, lo: DVec2, hi: DVec2) -> bool {
        match self {
            Cover::Disc(o) => coverage(&o.disc_corners(lo, hi)) > 0.0,
            // Apart only if one edge has all four corners of the pixel outside it.
            Cover::Polygon(p) => !p.edges().any(|(a, b)| {
                [(lo.x, lo.y), (hi.x, lo.y), (hi.x, hi.y), (lo.x, hi.y)]
                    .iter()
                    .all(|&(u, v)| (b - a).perp_dot(DVec2::new(u, v) - a) < 0.0)
            }),
        }
    }

    /// Its chord along the line v = `v`: the ends' u, if it meets the line.
    fn chord(&self, v: f64) -> Option<(f64, f64)> {
        match self {
            Cover::Disc(o) => o.chord(v),
            Cover::Polygon(p) => {
                let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
                for (s, t) in p.edges() {
                    if (s.y <= v) != (t.y <= v) {
                        let u = s.x + (v - s.y) * (t.x - s.x) / (t.y - s.y);
                        (a, b) = (a.min(u), b.max(u));
                    }
                }
                (b > a).then_some((a, b))
            }
        }
    }

    /// Calls `cut` with the v where its chord's length within u in [`lo.x`, `hi.x`] may
    /// not be smooth: its top and bottom (corners), and where it crosses those two sides.
    fn cuts(&self, lo: DVec2, hi: DVec2, mut cut: impl FnMut(f64)) {
        match self {
            Cover::Disc(o) => {
                let ends = [o.center.y - o.half.y, o.center.y + o.half.y];
                ends.into_iter().chain(o.crossings_of_column(lo.x)).chain(o.crossings_of_column(hi.x)).for_each(cut);
            }
            Cover::Polygon(p) => {
                for (s, t) in p.edges() {
                    cut(s.y);
                    for u in [lo.x, hi.x] {
                        if (s.x <= u) != (t.x <= u) {
                            cut(s.y + (u - s.x) * (t.y - s.y) / (t.x - s.x));
                        }
                    }
                }
            }
        }
    }

    /// Points to probe at the middle of every piece of its edge within the pixel [`lo`,
    /// `hi`]: (on the edge, a little inside, as far outside), on the image plane.
    fn probes(&self, lo: DVec2, hi: DVec2) -> ([(DVec2, DVec2, DVec2); 8], usize) {
        match self {
            Cover::Disc(o) => o.arc_probes(lo, hi),
            Cover::Polygon(p) => {
                let size = (p.hi - p.lo).min_element();
                let step = (0.25 * (hi - lo).min_element()).min(0.05 * size);
                let mut probes = [(DVec2::ZERO, DVec2::ZERO, DVec2::ZERO); 8];
                let mut m = 0;
                for (s, t) in p.edges() {
                    if let Some((t0, t1)) = clip_to_box(s, t, lo, hi) {
                        let mid = s + (t - s) * (0.5 * (t0 + t1));
                        let inward = (t - s).perp().normalize_or_zero() * step;
                        probes[m] = (mid, mid + inward, mid - inward);
                        m += 1;
                    }
                }
                (probes, m)
            }
        }
    }

    /// Whether the ray from the eye along `d` meets it (`to_plane` as [`Silhouette::to_plane`]).
    #[inline]
    fn meets(&self, d: Vec3A, to_plane: &DMat3) -> bool {
        match self {
            Cover::Disc(o) => o.meets(d),
            Cover::Polygon(p) => {
                let q = *to_plane * d.as_dvec3();
                q.z > 0.0 && p.contains(DVec2::new(q.x / q.z, q.y / q.z))
            }
        }
    }
}

/// The parameters [t0, t1] of the part of segment a + t·(b − a), t in [0, 1], within the box
/// [`lo`, `hi`], if any (Liang–Barsky).
fn clip_to_box(a: DVec2, b: DVec2, lo: DVec2, hi: DVec2) -> Option<(f64, f64)> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-d.x, a.x - lo.x), (d.x, hi.x - a.x), (-d.y, a.y - lo.y), (d.y, hi.y - a.y)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 < t1).then_some((t0, t1))
}

impl Grid {
    /// `occluders` binned over the box of `outline`.
    fn new(outline: &Outline, occluders: &[Occluder]) -> Self {
        let lo = outline.center - outline.half;
        let n = ((occluders.len() as f64).sqrt().ceil() as u32).clamp(1, 64);
        let scale = DVec2::splat(f64::from(n)) / (2.0 * outline.half);
        let mut grid = Self { lo, scale, n, start: vec![0; (n * n + 1) as usize], items: Vec::new() };
        let cells_of = |g: &Self, o: &Occluder| {
            let (a, b) = o.cover.bounds();
            g.cells(a, b)
        };
        for o in occluders {
            let (x0, y0, x1, y1) = cells_of(&grid, o);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    grid.start[(y * n + x + 1) as usize] += 1;
                }
            }
        }
        for c in 1..grid.start.len() {
            grid.start[c] += grid.start[c - 1];
        }
        let mut fill = grid.start.clone();
        grid.items = vec![0; grid.start[(n * n) as usize] as usize];
        for (j, o) in occluders.iter().enumerate() {
            let (x0, y0, x1, y1) = cells_of(&grid, o);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let c = (y * n + x) as usize;
                    grid.items[fill[c] as usize] = j as u16;
                    fill[c] += 1;
                }
            }
        }
        grid
    }

    /// The cells (x0, y0, x1, y1), inclusive, that the box [`a`, `b`] overlaps.
    fn cells(&self, a: DVec2, b: DVec2) -> (u32, u32, u32, u32) {
        let top = f64::from(self.n - 1);
        let cell = |w: DVec2| ((w - self.lo) * self.scale).clamp(DVec2::ZERO, DVec2::splat(top));
        let (p, q) = (cell(a), cell(b));
        (p.x as u32, p.y as u32, q.x as u32, q.y as u32)
    }

    /// Calls `f` once with each occluder whose box shares a cell with the box [`lo`, `hi`],
    /// until it returns false.
    fn visit(&self, occluders: &[Occluder], lo: DVec2, hi: DVec2, mut f: impl FnMut(usize) -> bool) {
        let (x0, y0, x1, y1) = self.cells(lo, hi);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let c = (y * self.n + x) as usize;
                for &j in &self.items[self.start[c] as usize..self.start[c + 1] as usize] {
                    // Once: in the first cell of the two boxes' common ones.
                    let (a, b) = occluders[j as usize].cover.bounds();
                    let (ox, oy, _, _) = self.cells(a, b);
                    if x == x0.max(ox) && y == y0.max(oy) && !f(j as usize) {
                        return;
                    }
                }
            }
        }
    }
}

impl Silhouette {
    /// Whether the eye sees what c says just inside and outside the edges of the part of the
    /// light seen in the pixel [`lo`, `hi`] (its occluders `crossing`, indices into
    /// `occluders`): the light just inside its outline at the middle of every arc of it within
    /// the pixel that no occluder hides, and at every edge of an occluder over the light, an
    /// occluder just inside it and the light just outside.
    fn outline_seen(&self, scene: &Scene, lo: DVec2, hi: DVec2, crossing: &[u16], stats: &mut Stats) -> bool {
        let cam = &scene.camera;
        let mut first_hit = |w: DVec2| -> Option<Hit> {
            let d = (cam.forward + w.x as f32 * cam.right + w.y as f32 * cam.up).normalize();
            stats.camera_rays += 1;
            scene.accel.intersect(cam.position, d, 0.0, f32::INFINITY, cam.shutter_open, stats)
        };
        let hidden = |w: DVec2, except: usize| {
            crossing.iter().any(|&j| j as usize != except && self.occluders[j as usize].cover.contains(w))
        };
        let listed = |h: &Hit| crossing.iter().any(|&j| self.occluders[j as usize].prim == h.prim);
        let light = Owner::Light(self.light);
        let (probes, m) = self.outline.arc_probes(lo, hi);
        for &(_, inner, _) in &probes[..m] {
            if !hidden(inner, usize::MAX) && first_hit(inner).is_none_or(|h| h.owner != light) {
                return false;
            }
        }
        for &j in crossing {
            let (probes, m) = self.occluders[j as usize].cover.probes(lo, hi);
            for &(edge, inner, outer) in &probes[..m] {
                // Edges inside another occluder (a mesh's between its triangles) are no edge
                // of what is seen.
                if !self.outline.contains(edge) || hidden(edge, j as usize) {
                    continue;
                }
                if first_hit(inner).is_none_or(|h| !listed(&h)) {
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

    /// The fraction of the pixel [`lo`, `hi`] inside the light's outline and outside the
    /// covers of its occluders `crossing`: the integral over v of the length of that set along
    /// the line, between the v where it is not smooth.
    fn visible_fraction(&self, lo: DVec2, hi: DVec2, crossing: &[u16]) -> f64 {
        let occ = |k: usize| &self.occluders[crossing[k] as usize].cover;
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
        // Where the length is not smooth: at the outlines' tops and bottoms, the polygons'
        // corners and where they all cross the pixel's sides (where two edges cross, the
        // recursion finds the kink).
        let mut cuts = [0.0f64; 2 + 15 * (1 + MAX_HIDING)];
        cuts[..2].copy_from_slice(&[lo.y, hi.y]);
        let mut n = 2;
        let mut cut = |v: f64| {
            if v > lo.y && v < hi.y {
                cuts[n] = v;
                n += 1;
            }
        };
        Cover::Disc(self.outline).cuts(lo, hi, &mut cut);
        for k in 0..crossing.len() {
            occ(k).cuts(lo, hi, &mut cut);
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
                    .any(|&(slot, j)| usize::from(slot) == k && s.occluders[j as usize].cover.meets(d, &s.to_plane))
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

    use crate::sampling::test_uniforms as uniforms;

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

    fn light_with(outline: Outline, covers: &[Cover]) -> Silhouette {
        let occluders: Vec<Occluder> = covers.iter().map(|&cover| Occluder { cover, prim: 0 }).collect();
        let grid = Grid::new(&outline, &occluders);
        Silhouette { light: 0, radiance: Vec3A::ONE, outline, occluders, grid, to_plane: DMat3::IDENTITY, reach: 0.0 }
    }

    /// A polygon of corners `c` (in either order) on the image plane.
    fn polygon(c: &[DVec2]) -> Cover {
        let points: Vec<Vec3A> = c.iter().map(|p| Vec3A::new(p.x as f32, p.y as f32, 1.0)).collect();
        Cover::Polygon(Polygon::project(&points, DVec3::ZERO, &DMat3::IDENTITY, 1e-3).expect("a polygon in front").0)
    }

    /// The fraction of [lo, hi] in the light's ellipse and outside its occluders', by the
    /// centres of an n × n grid.
    fn grid_visible(s: &Silhouette, lo: DVec2, hi: DVec2, n: u32) -> f64 {
        let mut inside = 0u64;
        for i in 0..n {
            for j in 0..n {
                let w = lo
                    + (hi - lo) * DVec2::new((f64::from(i) + 0.5) / f64::from(n), (f64::from(j) + 0.5) / f64::from(n));
                inside += u64::from(s.outline.contains(w) && !s.occluders.iter().any(|o| o.cover.contains(w)));
            }
        }
        inside as f64 / f64::from(n * n)
    }

    #[test]
    fn visible_fraction_without_occluders_is_the_closed_form_coverage() {
        let light = light_with(ellipse(DVec2::new(0.1, -0.05), 9.0, 2.5, 7.0), &[]);
        let mut next = uniforms(0x2545_f491_4f6c_dd1du64);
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
    fn visible_fraction_with_occluders_matches_a_fine_grid_and_the_closed_forms() {
        // An occluder wholly inside the pixel and the light: the light's coverage less the
        // occluder's area (π/(l11·l22)).
        let light = ellipse(DVec2::ZERO, 4.0, 0.5, 3.0);
        let small = ellipse(DVec2::new(0.02, 0.01), 60.0, -10.0, 45.0);
        let s = light_with(light, &[Cover::Disc(small)]);
        let (lo, hi) = (DVec2::new(-0.05, -0.04), DVec2::new(0.08, 0.07));
        let area = (hi.x - lo.x) * (hi.y - lo.y);
        let want = 1.0 - std::f64::consts::PI / (60.0 * 45.0) / area;
        let got = s.visible_fraction(lo, hi, &[0]);
        assert!((got - want).abs() < 1e-9, "{got} against {want}");
        // A triangle inside, and a quad over the pixel's left half and part of the triangle:
        // half the pixel less the triangle's part right of the middle (to 1e-7: `polygon`
        // rounds the corners to f32).
        let tri = polygon(&[DVec2::new(0.0, 0.0), DVec2::new(0.04, 0.01), DVec2::new(0.0, 0.03)]);
        let s = light_with(light, &[tri]);
        let want = 1.0 - 0.5 * 0.04 * 0.03 / area;
        let got = s.visible_fraction(lo, hi, &[0]);
        assert!((got - want).abs() < 1e-7, "triangle: {got} against {want}");
        let mid = 0.5 * (lo.x + hi.x);
        let left =
            polygon(&[DVec2::new(-1.0, -1.0), DVec2::new(mid, -1.0), DVec2::new(mid, 1.0), DVec2::new(-1.0, 1.0)]);
        let s = light_with(light, &[tri, left]);
        // The triangle right of u = mid (0.015): a smaller triangle similar to its part there.
        let right = 0.5 * 0.04 * 0.03 * ((0.04 - mid) / 0.04f64).powi(2);
        let want = 0.5 - right / area;
        let got = s.visible_fraction(lo, hi, &[0, 1]);
        assert!((got - want).abs() < 1e-7, "triangle and quad: {got} against {want}");

        // Random pixels where one or two occluders cross the light's outline and each other.
        let mut next = uniforms(0x9e37_79b9_7f4a_7c15u64);
        let mut partial = 0;
        for k in 0..120 {
            let light = ellipse(DVec2::ZERO, 8.0 + 4.0 * next(), 3.0 * next() - 1.5, 8.0 + 4.0 * next());
            // Discs, triangles and quads, two of them every other case.
            let occ: Vec<Cover> = (0..1 + k % 2)
                .map(|i| {
                    let c = DVec2::new(next() - 0.5, next() - 0.5) * 0.2;
                    let mut corner = || c + DVec2::new(next() - 0.5, next() - 0.5) * 0.15;
                    match (k / 2 + i) % 3 {
                        0 => Cover::Disc(ellipse(c, 10.0 + 20.0 * next(), 6.0 * next() - 3.0, 10.0 + 20.0 * next())),
                        1 => polygon(&[corner(), corner(), corner()]),
                        _ => {
                            let (a, b) = (
                                DVec2::new(0.05 + 0.1 * next(), 0.03 * next()),
                                DVec2::new(0.02 * next(), 0.05 + 0.1 * next()),
                            );
                            polygon(&[c, c + a, c + a + b, c + b])
                        }
                    }
                })
                .collect();
            let s = light_with(light, &occ);
            // A pixel on the first occluder's edge.
            let (t, side) = (next(), 0.005 + 0.02 * next());
            let on_edge = match occ[0] {
                Cover::Disc(o) => {
                    o.plane_point(DVec2::new((std::f64::consts::TAU * t).cos(), (std::f64::consts::TAU * t).sin()))
                }
                Cover::Polygon(p) => p.corners[0] + (p.corners[1] - p.corners[0]) * t,
            };
            let lo = on_edge - DVec2::splat(side / 2.0);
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
        let mut next = uniforms(0x9e37_79b9_7f4a_7c15u64);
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

    /// Where the ray from the origin along `d` meets triangle (`a`, `b`, `c`), if it does.
    fn triangle_hit(d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
        let (e1, e2) = (b - a, c - a);
        let p = d.cross(e2);
        let det = e1.dot(p);
        let s = -a;
        let (u, q) = (s.dot(p) / det, s.cross(e1));
        let (v, t) = (d.dot(q) / det, e2.dot(q) / det);
        (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0).then_some(t)
    }

    /// A pinhole at the origin looking down −z, and its maps from world directions to the image
    /// plane and back.
    fn eye_at_origin() -> (Camera, DMat3, DMat3) {
        let camera = Camera {
            position: Vec3A::ZERO,
            forward: Vec3A::NEG_Z,
            right: Vec3A::X,
            up: Vec3A::Y,
            tan_half_vfov: 0.5,
            aperture_radius: 0.0,
            aperture_blades: 0,
            aperture_rotation: 0.0,
            focus_distance: 1.0,
            shutter_open: 0.0,
            shutter_close: 0.0,
        };
        let from_plane = DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::NEG_Z);
        (camera, from_plane.inverse(), from_plane)
    }

    #[test]
    fn listed_occluders_hide_the_light_wherever_both_are_seen() {
        // Random lights, and triangles, quads and spheres about the lines of sight to them at
        // depths from in front to behind: a shape apart from the light is listed iff rays
        // meeting both meet it first, which 3000 rays per case check; a shape meeting the light
        // is not.
        let (camera, to_plane, from_plane) = eye_at_origin();
        let mut u = uniforms(17);
        let (mut listed, mut beyond_near, mut refused_apart, mut meeting) = (0, 0, 0, 0);
        for case in 0..1500 {
            let lc = DVec3::new(2.0 * u() - 1.0, 2.0 * u() - 1.0, -4.0 - 4.0 * u());
            let lr = 0.3 + 0.7 * u();
            let light = Outline::new(&camera, lc.as_vec3a(), lr as f32).expect("in front");
            let ball = (lc, lr);
            let near = lc.length() - lr;
            // A point near the line of sight to the light, at a depth from 0.3 to 1.7 of it.
            let mut around = |spread: f64| {
                let k = 0.6 + 0.8 * u();
                lc * k + DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * spread
            };
            let kind = case % 3;
            type Hit = Box<dyn Fn(DVec3) -> Option<f64>>;
            let (cover, apart, reaches_back, hit): (Option<Cover>, bool, bool, Hit) = if kind == 2 {
                let (c, r) = (around(1.5), 0.2 + 0.6 * u());
                let Some(_) = Outline::new(&camera, c.as_vec3a(), r as f32) else { continue };
                let o = disc_cover(&camera, c.as_vec3a(), r as f32, near, &light, ball);
                let (c32, r32) = (c.as_vec3a().as_dvec3(), f64::from(r as f32));
                let hit = move |d: DVec3| {
                    let (b, cc) = (d.dot(c32), c32.length_squared() - r32 * r32);
                    let disc = b * b - d.length_squared() * cc;
                    (disc >= 0.0 && b > 0.0).then(|| (b - disc.sqrt()) / d.length_squared())
                };
                (o, c32.distance(lc) > lr + r32, c32.length() + r32 >= near, Box::new(hit))
            } else {
                let a = around(1.0);
                let (e1, e2) = (
                    DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 2.0,
                    DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 2.0,
                );
                let pts: Vec<Vec3A> = if kind == 0 {
                    vec![a, a + e1, a + e2].into_iter().map(DVec3::as_vec3a).collect()
                } else {
                    vec![a, a + e1, a + e1 + e2, a + e2].into_iter().map(DVec3::as_vec3a).collect()
                };
                let p: Vec<DVec3> = pts.iter().map(|q| q.as_dvec3()).collect();
                let o = polygon_cover(&pts, DVec3::ZERO, near, (&to_plane, &from_plane), &light, ball);
                let apart = (1..p.len() - 1).all(|k| closest_on_triangle(lc, p[0], p[k], p[k + 1]).distance(lc) > lr);
                let reaches_back = p.iter().any(|q| q.length() >= near);
                let hit = move |d: DVec3| {
                    triangle_hit(d, p[0], p[1], p[2])
                        .or_else(|| (p.len() == 4).then(|| triangle_hit(d, p[0], p[2], p[3])).flatten())
                };
                (o, apart, reaches_back, Box::new(hit))
            };
            // Rays through the light's ellipse: which of the two does each meet first?
            let (mut first, mut second) = (0, 0);
            for _ in 0..3000 {
                let w = light.center + light.half * DVec2::new(2.0 * u() - 1.0, 2.0 * u() - 1.0);
                let d = from_plane * DVec3::new(w.x, w.y, 1.0);
                let (Some(tl), Some(to)) = (light.entry(d), hit(d)) else { continue };
                if to < tl { first += 1 } else { second += 1 }
            }
            if !apart {
                assert!(cover.is_none(), "case {case}: listed, yet it meets the light");
                meeting += 1;
                continue;
            }
            assert!(
                first == 0 || second == 0,
                "case {case}: apart, yet in front on {first} rays and behind on {second}"
            );
            if first + second == 0 {
                continue;
            }
            assert_eq!(
                cover.is_some(),
                first > 0,
                "case {case}: listed {}, first on {first} of {} rays",
                cover.is_some(),
                first + second
            );
            if cover.is_some() {
                listed += 1;
                beyond_near += usize::from(reaches_back);
            } else {
                refused_apart += 1;
            }
        }
        assert!(
            listed > 250 && beyond_near > 60 && refused_apart > 300 && meeting > 300,
            "{listed} listed ({beyond_near} reaching back beyond the light's nearest point), {refused_apart} apart behind it, {meeting} meeting it"
        );
    }

    #[test]
    fn polygons_reaching_behind_the_eye_cover_exactly_what_they_hide() {
        // Random lights, and walls (quads) and triangles from behind the eye to beside the
        // line of sight at 0.3-1.5 of the light's depth: where one is listed, each of 3000 rays
        // through the light's ellipse box that meets the light is said to be hidden iff it
        // meets the shape in front of the eye (the part cut off near the eye included).
        let (camera, to_plane, from_plane) = eye_at_origin();
        let mut u = uniforms(29);
        let (mut listed, mut hidden_rays) = (0, 0);
        for case in 0..1500 {
            let lc = DVec3::new(2.0 * u() - 1.0, 2.0 * u() - 1.0, -4.0 - 4.0 * u());
            let lr = 0.3 + 0.7 * u();
            let light = Outline::new(&camera, lc.as_vec3a(), lr as f32).expect("in front");
            let near = lc.length() - lr;
            // From a point behind the eye (depth -0.2 to -3) to one beside the line of sight.
            let behind = DVec3::new(u() - 0.5, u() - 0.5, 0.2 + 2.8 * u()) * DVec3::new(3.0, 3.0, 1.0);
            let ahead = lc * (0.3 + 1.2 * u()) + DVec3::new(u() - 0.5, u() - 0.5, 0.0) * 2.0 * lr;
            let side = DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 3.0;
            let p: Vec<DVec3> = if case % 2 == 0 {
                vec![behind, ahead, ahead + side, behind + side]
            } else {
                vec![behind, ahead, ahead + side]
            };
            let pts: Vec<Vec3A> = p.iter().map(|q| q.as_vec3a()).collect();
            let p: Vec<DVec3> = pts.iter().map(|q| q.as_dvec3()).collect();
            let Some(cover) = polygon_cover(&pts, DVec3::ZERO, near, (&to_plane, &from_plane), &light, (lc, lr)) else {
                continue;
            };
            listed += 1;
            for _ in 0..3000 {
                let w = light.center + light.half * DVec2::new(2.0 * u() - 1.0, 2.0 * u() - 1.0);
                let d = from_plane * DVec3::new(w.x, w.y, 1.0);
                if light.entry(d).is_none() {
                    continue;
                }
                let meets = triangle_hit(d, p[0], p[1], p[2])
                    .or_else(|| (p.len() == 4).then(|| triangle_hit(d, p[0], p[2], p[3])).flatten())
                    .is_some_and(|t| t > 0.0);
                hidden_rays += usize::from(meets);
                assert_eq!(cover.meets(d.as_vec3a(), &to_plane), meets, "case {case}: ray {d}");
            }
        }
        assert!(listed > 500 && hidden_rays > 300_000, "{listed} listed, {hidden_rays} hidden rays");
    }

    #[test]
    fn the_nearest_point_of_a_triangle_is_no_farther_than_any_of_a_fine_grid_of_its_points() {
        let mut u = uniforms(23);
        let mut r = || DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 4.0;
        for case in 0..300 {
            let (p, a, b, c) = (r(), r(), r(), r());
            let q = closest_on_triangle(p, a, b, c);
            let n = 150;
            let grid = (0..=n)
                .flat_map(|i| (0..=n - i).map(move |j| (f64::from(i) / f64::from(n), f64::from(j) / f64::from(n))))
                .map(|(s, t)| p.distance(a + (b - a) * s + (c - a) * t))
                .fold(f64::INFINITY, f64::min);
            let edge = (b - a).length().max((c - a).length());
            assert!(p.distance(q) <= grid + 1e-12, "case {case}: {} beyond the grid's {grid}", p.distance(q));
            assert!(
                grid - p.distance(q) <= edge / f64::from(n),
                "case {case}: {} far below the grid's {grid}",
                p.distance(q)
            );
            // On the triangle: barycentric coordinates in [0, 1].
            let m = DMat3::from_cols(b - a, c - a, (b - a).cross(c - a));
            let w = m.inverse() * (q - a);
            assert!(w.x >= -1e-9 && w.y >= -1e-9 && w.x + w.y <= 1.0 + 1e-9 && w.z.abs() < 1e-9, "case {case}: {w}");
        }
    }
}
