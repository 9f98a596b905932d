//! Sphere lights seen out of focus, sampled from the lights. A small bright light far from the
//! focal plane spreads into a bokeh disc, inside which a pixel sees the light from only a small
//! part of the lens (about 2 % of it for a light of radius 0.12 at three times the focus
//! distance behind a lens of radius 0.35), so uniform lens points find it rarely: the disc is
//! a cloud of fireflies that takes tens of thousands of samples to settle.
//!
//! So each camera sample of a scene with such a light also draws a lens point from a light:
//! a direction from the sample's focal point F, uniform in the cone the sphere subtends from
//! there, continued back to the lens plane. Every ray from a lens point a through F that hits
//! the light lies on such a line, so the two techniques cover the same direct views of the
//! light, and the balance heuristic (Veach 1997) weighs them: with p_u = 1/(πA²) the uniform
//! density on a round lens of radius A (one over the area of a polygonal one), and
//! p_l(a) = q·cos θ / (|a − F|²·Ω) the cone's density carried to the lens plane (θ between the line and the lens axis, Ω the cone's solid angle,
//! q the probability of choosing that light), a view of the light counts L·p_u/(p_u + p_l)
//! from either technique. Only direct views of these lights are weighted; everything else the
//! camera ray sees counts in full, and the light technique's ray counts only if its first hit
//! is the light it aimed at.
//!
//! Which lights take part is decided once per scene ([`candidates`]): sphere lights in front of
//! the lens and near the view frustum widened by the lens blur. Leaving a light out only costs
//! variance (its views then count in full from the uniform technique), so the test can be
//! loose. A polygonal aperture works the same way with its own area and edges
//! ([`Camera::lens_area`], [`Camera::lens_contains`]).

use crate::accel::Owner;
use crate::camera::Camera;
use crate::light::{Light, SphereLight};
use crate::math::Frame;
use crate::sampling::warp::Cone;
use crate::scene::Scene;
use crate::stats::Stats;
use glam::{Vec2, Vec3A};

/// The largest image aspect (width / height) the frustum test allows for: a light beside a
/// wider image is left out (which only costs variance).
pub(crate) const MAX_ASPECT: f32 = 16.0;

/// The sphere lights of `lights` that camera rays through the lens may see directly (see the
/// module comment); empty for a pinhole.
#[must_use]
pub fn candidates(camera: &Camera, lights: &[Light]) -> Vec<u32> {
    if !camera.has_lens() {
        return Vec::new();
    }
    let (a, f, tv) = (camera.aperture_radius, camera.focus_distance, camera.tan_half_vfov);
    let th = tv * MAX_ASPECT;
    let seen = |l: &SphereLight| {
        let v = l.center - camera.position;
        let (x, y, z) = (v.dot(camera.right), v.dot(camera.up), v.dot(camera.forward));
        let far = z + l.radius;
        if far <= 0.0 {
            return false;
        }
        // At depth z' camera rays cover the frustum's section widened by the lens blur
        // A·|1 − z'/f|; over the sphere's depths, bounded by A·(1 + far/f), plus the radius
        // (also across the slant of the frustum's side).
        let blur = a * (1.0 + far / f);
        x.abs() <= far * th + blur + l.radius * (1.0 + th) && y.abs() <= far * tv + blur + l.radius * (1.0 + tv)
    };
    lights
        .iter()
        .enumerate()
        .filter_map(|(i, l)| match l {
            Light::Sphere(s) if s.radiance.max_element() > 0.0 && seen(s) => Some(i as u32),
            _ => None,
        })
        .collect()
}

/// The sphere light `li` of `scene`, as a candidate.
#[inline]
fn sphere(scene: &Scene, li: u32) -> &SphereLight {
    match &scene.lights[li as usize] {
        Light::Sphere(s) => s,
        _ => unreachable!("lens lights are sphere lights"),
    }
}

/// The cone light `l` subtends from focal point `focus` (`None` if the point is inside it),
/// with the unit axis towards its centre.
#[inline]
fn cone_from(l: &SphereLight, focus: Vec3A) -> Option<(Cone, Vec3A)> {
    let to_c = l.center - focus;
    let d = to_c.length();
    (d > l.radius * (1.0 + 1e-6)).then(|| (Cone::subtended_by_sphere(l.radius, d), to_c / d))
}

/// The uniform lens density p_u.
#[inline]
fn uniform_pdf(camera: &Camera) -> f32 {
    1.0 / camera.lens_area()
}

/// The weight of a direct view of light `li` by the camera ray from lens point `o` along unit
/// `d` through focal point `focus`: p_u/(p_u + p_l(o)), or 1 if the light takes no part.
#[must_use]
pub fn view_weight(scene: &Scene, li: u32, focus: Vec3A, o: Vec3A, d: Vec3A) -> f32 {
    if !scene.lens_lights.contains(&li) {
        return 1.0;
    }
    let Some((cone, _)) = cone_from(sphere(scene, li), focus) else { return 1.0 };
    let q = 1.0 / scene.lens_lights.len() as f32;
    let dist2 = (o - focus).length_squared();
    let pl = q * d.dot(scene.camera.forward).abs() / (dist2 * cone.solid_angle());
    let pu = uniform_pdf(&scene.camera);
    if pl.is_finite() { pu / (pu + pl) } else { 0.0 }
}

/// The light technique's part of a camera sample with focal point `focus` at `time`, from
/// sample `u`: a lens point drawn from one of the lights (chosen by `u.x`), and the light's
/// radiance times p_u/(p_u + p_l) if the ray from it through `focus` sees that light first.
#[must_use]
pub fn sample(scene: &Scene, focus: Vec3A, u: Vec2, time: f32, stats: &mut Stats) -> Vec3A {
    let n = scene.lens_lights.len();
    let pick = ((u.x * n as f32) as usize).min(n - 1);
    let u = Vec2::new(u.x * n as f32 - pick as f32, u.y);
    let li = scene.lens_lights[pick];
    let light = sphere(scene, li);
    let Some((cone, axis)) = cone_from(light, focus) else { return Vec3A::ZERO };
    let cam = &scene.camera;
    let w = Frame::from_z(axis).to_world(cone.sample(u));
    // The line focus + t·w meets the lens plane at t = −f/(w·forward) (the focal point lies
    // at depth f); behind the focal point (t < 0) the ray goes along w, else against it.
    let cos = w.dot(cam.forward);
    let t = -(focus - cam.position).dot(cam.forward) / cos;
    let a = focus + w * t;
    let l = a - cam.position;
    if !t.is_finite() || !cam.lens_contains(Vec2::new(l.dot(cam.right), l.dot(cam.up))) {
        return Vec3A::ZERO;
    }
    let d = if t < 0.0 { w } else { -w };
    stats.camera_rays += 1;
    let Some(hit) = scene.accel.intersect(a, d, 0.0, f32::INFINITY, time, stats) else { return Vec3A::ZERO };
    if hit.owner != Owner::Light(li) || d.dot(hit.surface.ng) >= 0.0 {
        return Vec3A::ZERO;
    }
    let pl = cos.abs() / (n as f32 * t * t * cone.solid_angle());
    let pu = uniform_pdf(cam);
    if !pl.is_finite() {
        return Vec3A::ZERO;
    }
    light.radiance * (pu / (pu + pl))
}
