//! Lights behind one interface: what a shading point needs to sample them (`seen_from`,
//! `sample_li`, `pdf_li`), what photon tracing needs (`sample_emission`, `power`), and whether
//! they can be hit (`is_delta`, `shape`). One file per kind; a new kind adds a variant here.

mod directional;
mod environment;
mod mesh;
mod point;
mod selection;
mod sphere;
mod spot;

pub use directional::DirectionalLight;
pub use environment::{EnvironmentFrom, EnvironmentLight};
pub use mesh::{EmitTriangle, MeshFrom, MeshLight};
pub use point::PointLight;
pub use selection::{LightSelection, MANY_LIGHTS, PICKS_PER_SPLIT, Pick};
pub use sphere::{SphereFrom, SphereLight};
pub use spot::SpotLight;

use crate::shape::Shape;
use glam::{Vec2, Vec3A, Vec4};

/// A light.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    /// A point (radius 0): a delta light, reached only by shadow rays.
    Point(PointLight),
    /// An emitting sphere, sampled by the cone it subtends.
    Sphere(SphereLight),
    /// The emitting triangles of one material, sampled by area.
    Mesh(MeshLight),
    /// An environment map at infinity, sampled by importance.
    Environment(EnvironmentLight),
    /// A point whose intensity falls off over a cone: a delta light.
    Spot(SpotLight),
    /// Parallel light from infinitely far away: a delta light.
    Directional(DirectionalLight),
}

/// A direction towards a light with what arrives along it.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the shading point.
    pub wi: Vec3A,
    /// Distance to the light's surface (or point).
    pub dist: f32,
    /// Radiance divided by the pdf (area lights), or irradiance at normal incidence I/d²
    /// (delta lights).
    pub weight: Vec3A,
    /// Solid-angle density of `wi`, for lights whose density varies with the sampled point
    /// (mesh lights); `None` where [`Light::pdf_li`] gives it.
    pub pdf: Option<f32>,
}

impl Light {
    /// Whether the light is a delta light (cannot be hit; one sample is exact).
    #[inline]
    #[must_use]
    pub fn is_delta(&self) -> bool {
        matches!(self, Self::Point(_) | Self::Spot(_) | Self::Directional(_))
    }

    /// Power in watts per channel.
    #[must_use]
    pub fn power(&self) -> Vec3A {
        match self {
            Self::Point(l) => l.power(),
            Self::Sphere(l) => l.power(),
            Self::Mesh(l) => l.power(),
            Self::Environment(l) => l.power(),
            Self::Spot(l) => l.power(),
            Self::Directional(l) => l.power(),
        }
    }

    /// Radiance leaving the light's surface towards a ray that hits it as the light (zero for
    /// delta lights, and for mesh lights, whose triangles rays hit as surfaces).
    #[inline]
    #[must_use]
    pub fn radiance(&self) -> Vec3A {
        match self {
            Self::Point(_) | Self::Mesh(_) | Self::Environment(_) | Self::Spot(_) | Self::Directional(_) => Vec3A::ZERO,
            Self::Sphere(l) => l.radiance,
        }
    }

    /// The shape rays can hit, if any (it goes into the BVH, owned by the light).
    #[must_use]
    pub fn shape(&self) -> Option<Shape> {
        match self {
            Self::Point(_) | Self::Mesh(_) | Self::Environment(_) | Self::Spot(_) | Self::Directional(_) => None,
            Self::Sphere(l) => Some(Shape::Sphere { center: l.center, radius: l.radius }),
        }
    }

    /// Bounds of what the light occupies (a point for point lights).
    #[must_use]
    pub fn bounds(&self) -> (Vec3A, Vec3A) {
        match self {
            Self::Point(l) => (l.position, l.position),
            Self::Spot(l) => (l.position, l.position),
            Self::Sphere(l) => (l.center - Vec3A::splat(l.radius), l.center + Vec3A::splat(l.radius)),
            Self::Mesh(l) => l.bounds(),
            // At infinity: an empty box (adds nothing to the scene's extent).
            Self::Environment(_) | Self::Directional(_) => (Vec3A::INFINITY, Vec3A::NEG_INFINITY),
        }
    }

    /// What sampling this light from `p` needs, computed once for several samples. `None` if
    /// nothing reaches `p` from it (inside a sphere light, or on a point light).
    #[inline]
    #[must_use]
    pub fn seen_from(&self, p: Vec3A) -> Option<LightFrom<'_>> {
        match self {
            Self::Point(l) => l.seen_from(p),
            Self::Sphere(l) => l.seen_from(p),
            Self::Mesh(l) => l.seen_from(p),
            Self::Environment(l) => l.seen_from(),
            Self::Spot(l) => l.seen_from(p),
            Self::Directional(l) => l.seen_from(),
        }
    }

    /// The point a shading point at `p`, whose shadow rays leave from `origin` (offset off its
    /// surface), samples this light from: `p`, except for mesh lights, whose triangles can
    /// block their own shadow rays (a sphere light's surface is skipped): a ray from `origin`
    /// aimed at a point drawn from `p` would meet the triangle's plane short of that point.
    #[inline]
    #[must_use]
    pub fn sample_origin(&self, p: Vec3A, origin: Vec3A) -> Vec3A {
        if matches!(self, Self::Mesh(_)) { origin } else { p }
    }

    /// One direction towards the light from `p` (`u` ignored by delta lights).
    #[inline]
    #[must_use]
    pub fn sample_li(&self, p: Vec3A, u: Vec2) -> Option<LightSample> {
        Some(self.seen_from(p)?.sample(u))
    }

    /// Solid-angle density with which [`Light::sample_li`] draws direction `wi` from `o`
    /// (0 for delta lights, and inside a sphere light).
    #[inline]
    #[must_use]
    pub fn pdf_li(&self, o: Vec3A, wi: Vec3A) -> f32 {
        match self {
            Self::Point(_) | Self::Spot(_) | Self::Directional(_) => 0.0,
            Self::Sphere(l) => l.pdf_li(o, wi),
            Self::Mesh(l) => l.pdf_li(o, wi),
            Self::Environment(l) => l.pdf(wi),
        }
    }

    /// A photon's origin and direction from two pairs of uniform numbers (position, direction),
    /// distributed as the light emits, and its tint: its flux is [`Light::power`] / photon
    /// count times the tint, which is one except for environment maps (see
    /// [`EnvironmentLight::sample_emission`]) and cut-out mesh lights ([`MeshLight::sample_emission`]).
    #[must_use]
    pub fn sample_emission(&self, u_pos: Vec2, u_dir: Vec2) -> (Vec3A, Vec3A, Vec3A) {
        let (o, d) = match self {
            Self::Point(l) => l.sample_emission(u_pos),
            Self::Sphere(l) => l.sample_emission(u_pos, u_dir),
            Self::Mesh(l) => return l.sample_emission(u_pos, u_dir),
            Self::Spot(l) => l.sample_emission(u_dir),
            Self::Directional(l) => l.sample_emission(u_pos),
            Self::Environment(l) => return l.sample_emission(u_pos, u_dir),
        };
        (o, d, Vec3A::ONE)
    }
}

/// A light as seen from one shading point (see [`Light::seen_from`]): what its samples from
/// there share, computed once for several.
#[derive(Clone, Copy, Debug)]
pub enum LightFrom<'a> {
    /// A delta light: its one direction.
    Delta(LightSample),
    /// A sphere light: the cone it subtends.
    Sphere(SphereFrom),
    /// A mesh light: its triangles, and the point.
    Mesh(MeshFrom<'a>),
    /// An environment map.
    Environment(EnvironmentFrom<'a>),
}

/// Four directions towards a light, structure of arrays (see [`LightFrom::sample4`]).
#[derive(Clone, Copy, Debug)]
pub struct LightSamples4 {
    /// Unit directions, x, y and z components.
    pub wi: [Vec4; 3],
    /// Distances to the light's near surface.
    pub dist: Vec4,
    /// What each sample carries (the same for all four: radiance / pdf).
    pub weight: Vec3A,
}

impl LightFrom<'_> {
    /// One direction (`u` ignored by delta lights). Always inlined: it is the inner loop of
    /// direct lighting, and a call per shadow ray costs more than its body.
    #[inline(always)]
    #[must_use]
    pub fn sample(&self, u: Vec2) -> LightSample {
        match self {
            Self::Delta(s) => *s,
            Self::Sphere(f) => f.sample(u),
            Self::Mesh(f) => f.sample(u),
            Self::Environment(f) => f.sample(u),
        }
    }

    /// [`LightFrom::sample`] of four points at once (`ux`, `uy` their coordinates), the same
    /// operations lane by lane; `None` for mesh lights, whose samples differ in weight (the
    /// caller takes them one by one).
    #[inline(always)]
    #[must_use]
    pub fn sample4(&self, ux: Vec4, uy: Vec4) -> Option<LightSamples4> {
        match self {
            Self::Delta(s) => Some(LightSamples4 {
                wi: [Vec4::splat(s.wi.x), Vec4::splat(s.wi.y), Vec4::splat(s.wi.z)],
                dist: Vec4::splat(s.dist),
                weight: s.weight,
            }),
            Self::Sphere(f) => Some(f.sample4(ux, uy)),
            Self::Mesh(_) | Self::Environment(_) => None,
        }
    }
}
