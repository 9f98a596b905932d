//! Rays and surface interactions: what integrators trace and where they hit, and the one place
//! that decides how far a spawned ray starts off its surface.

use crate::accel::{Accel, Hit, NO_PRIM};
use crate::math::offset_scale;
use glam::Vec3A;

/// Shadow rays stop this fraction short of the light they aim at, so that they never hit the
/// light's own surface (or a surface touching it) through rounding.
pub const SHADOW_EPSILON: f32 = 1e-4;

/// A ray `o + t·d` for `t` in (`t_min`, `t_max`) at shutter time `time`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub o: Vec3A,
    /// Direction (unit for every ray the integrators trace).
    pub d: Vec3A,
    /// Shutter time.
    pub time: f32,
    /// Nearest parameter counted as a hit (exclusive).
    pub t_min: f32,
    /// Farthest parameter counted as a hit (exclusive).
    pub t_max: f32,
}

impl Ray {
    /// An unbounded ray from `o` along `d` at `time`.
    #[inline]
    #[must_use]
    pub fn new(o: Vec3A, d: Vec3A, time: f32) -> Self {
        Self { o, d, time, t_min: 0.0, t_max: f32::INFINITY }
    }

    /// The point at parameter `t`.
    #[inline]
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3A {
        self.o + self.d * t
    }
}

/// A surface hit as the integrators see it: normals turned towards the incoming ray.
#[derive(Clone, Copy, Debug)]
pub struct Interaction {
    /// Position.
    pub p: Vec3A,
    /// Shading normal on the side of the incoming ray.
    pub n: Vec3A,
    /// Geometric normal on the side of the incoming ray.
    pub ng: Vec3A,
    /// Whether the ray arrived on the outside (the geometric normal's side).
    pub front: bool,
    /// Distance spawned rays start off the surface, scaled to the position's magnitude.
    eps: f32,
    /// The primitive hit, when rays leaving the surface cannot hit it again (flat, or a sphere
    /// left from outside), else [`NO_PRIM`]: shadow rays skip it.
    pub from: u32,
    /// The static sphere hit from inside, else [`NO_PRIM`]: it blocks every ray that leaves on
    /// the incoming side for a point outside it (see [`Accel::sphere_separates`]).
    pub inside: u32,
}

impl Interaction {
    /// The interaction of `ray` with its closest hit `hit` in `accel`.
    #[inline]
    #[must_use]
    pub fn new(accel: &Accel, ray: &Ray, hit: &Hit) -> Self {
        let p = ray.at(hit.surface.t);
        let (ng, ns) = (hit.surface.ng, hit.surface.ns);
        let front = ray.d.dot(ng) < 0.0;
        let (n, ng) = if front { (ns, ng) } else { (-ns, -ng) };
        // A placed mesh can block rays leaving one of its triangles: never skipped.
        let from = if hit.sub == u32::MAX && (front || accel.is_flat_primitive(hit.prim)) { hit.prim } else { NO_PRIM };
        let inside = if !front && hit.sub == u32::MAX && accel.is_static_sphere(hit.prim) { hit.prim } else { NO_PRIM };
        Self { p, n, ng, front, eps: offset_scale(p), from, inside }
    }

    /// The origin of a ray leaving towards `w`: offset along the geometric normal to the side
    /// `w` leaves on.
    #[inline]
    #[must_use]
    pub fn spawn_origin(&self, w: Vec3A) -> Vec3A {
        self.p + if w.dot(self.ng) > 0.0 { self.ng } else { -self.ng } * self.eps
    }

    /// The origin of rays leaving on the incoming side (shadow rays of lights above it).
    #[inline]
    #[must_use]
    pub fn above(&self) -> Vec3A {
        self.p + self.ng * self.eps
    }

    /// An unbounded ray leaving towards `w` at `time`.
    #[inline]
    #[must_use]
    pub fn spawn(&self, w: Vec3A, time: f32) -> Ray {
        Ray::new(self.spawn_origin(w), w, time)
    }

    /// An unbounded ray leaving towards `w` on the incoming side, which the caller knows it
    /// does (reflected and diffuse directions, checked against `ng` by the BSDF): the same
    /// ray as [`Interaction::spawn`] without testing the side.
    #[inline]
    #[must_use]
    pub fn spawn_above(&self, w: Vec3A, time: f32) -> Ray {
        debug_assert!(w.dot(self.ng) > 0.0);
        Ray::new(self.above(), w, time)
    }

    /// The offset distance of spawned rays.
    #[inline]
    #[must_use]
    pub fn offset(&self) -> f32 {
        self.eps
    }
}
