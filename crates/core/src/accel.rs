//! The scene's acceleration structure: an eight-wide BVH ([`crate::bvh`]) over all bounded
//! primitives (a flat SIMD loop for a handful), plus a short list of infinite planes tested on
//! their own.

use crate::bvh::{Bvh, Leaf};
use crate::shape::{Shape, SurfaceHit, Triangles4, intersect_plane};
use crate::stats::Stats;
use crate::texture::Texture;
use glam::{Affine3A, BVec4A, Mat3A, Vec2, Vec3A, Vec4};
use obvhs::Boundable;
use obvhs::aabb::Aabb;
use std::sync::Arc;

/// What a primitive is part of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    /// A surface with the material of this index.
    Surface(u32),
    /// The sphere of the light of this index.
    Light(u32),
}

/// A bounded primitive.
#[derive(Clone, Copy, Debug)]
pub struct Primitive {
    /// Geometry at time 0.
    pub shape: Shape,
    /// Linear velocity (zero for static primitives).
    pub velocity: Vec3A,
    /// What it belongs to.
    pub owner: Owner,
}

/// An infinite plane.
#[derive(Clone, Copy, Debug)]
pub struct Plane {
    /// A point at time 0.
    pub point: Vec3A,
    /// Unit normal.
    pub normal: Vec3A,
    /// Velocity.
    pub velocity: Vec3A,
    /// Material index.
    pub material: u32,
}

/// A closest hit.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Surface data.
    pub surface: SurfaceHit,
    /// What was hit.
    pub owner: Owner,
    /// Which primitive (for [`Accel::occluded_from`]): its index, or [`PLANE`] | plane index.
    pub prim: u32,
    /// For an instance, the primitive of its mesh that was hit; else `u32::MAX`.
    pub sub: u32,
}

/// A mesh stored once in object space with its own BVH, placed by [`Instance`]s.
pub struct Blas {
    bvh: Option<Bvh>,
    /// Per leaf of the BVH, its triangles four lanes wide (see [`Accel`]'s).
    leaf_tris: Vec<Option<Triangles4>>,
    prims: Vec<Primitive>,
    normals: Vec<Vec3A>,
    uvs: Vec<Vec2>,
    /// Vertex colours, one per texture coordinate in `uvs` (empty: none, white).
    colors: Vec<Vec3A>,
    /// Per scene material, its cut-out, if any (empty: the mesh has none, and pays nothing).
    alpha: Vec<Option<AlphaCut>>,
    /// Per scene material, its normal map, if any (empty: none, and nothing to pay).
    normal_maps: Vec<Option<NormalMap>>,
    /// The file's tangents (xyz, handedness w), one per texture coordinate in `uvs` (empty:
    /// none; a zero tangent: the triangle's own frame).
    tangents: Vec<Vec4>,
}

/// A material's tangent-space normal map (glTF `normalTexture`): the shading normal becomes
/// T·x + B·y + N·z for the texel's (x, y, z) = 2·c − 1, x and y times `scale`. T is the
/// direction of growing u on the triangle, B that of shrinking v (the image's up, glTF's +y),
/// both taken from the triangle's texture coordinates and made orthogonal to N; or, where the
/// mesh has the file's tangents ([`Blas::with_tangents`]), T interpolated from them and
/// B = N × T · w (glTF's `TANGENT`).
#[derive(Clone, Debug)]
pub struct NormalMap {
    /// Linear texels.
    pub texture: Arc<Texture>,
    /// Scales the tangent-plane components.
    pub scale: f32,
}

/// A material's cut-out (glTF `alphaMode` `MASK`): where `factor` × the coverage texture is
/// below `cutoff`, its triangles are not there, for every ray.
#[derive(Clone, Debug, PartialEq)]
pub struct AlphaCut {
    /// Coverage (alpha) in every channel, looked up at the hit's texture coordinates.
    pub texture: Arc<Texture>,
    /// Multiplies the texture (glTF's base colour factor's alpha).
    pub factor: f32,
    /// Coverage below which there is no surface.
    pub cutoff: f32,
}

impl AlphaCut {
    /// Whether the surface is there (not cut out) at texture coordinates `uv`.
    #[inline]
    #[must_use]
    pub fn covers(&self, uv: Vec2) -> bool {
        self.factor * self.texture.sample(uv).x >= self.cutoff
    }
}

/// One placement of a [`Blas`].
#[derive(Clone, Copy, Debug)]
pub struct Instance {
    /// Index in the accel's mesh table.
    pub blas: u32,
    /// World to object space.
    pub to_object: Affine3A,
    /// Object-space normals to world space (inverse transpose of the placement).
    pub normal_to_world: Mat3A,
}

impl Blas {
    /// A mesh of object-space triangles (normal and coordinate indices into `normals` and
    /// `uvs`), with a BVH unless it is a handful.
    #[must_use]
    pub fn new(prims: Vec<Primitive>, normals: Vec<Vec3A>, uvs: Vec<Vec2>) -> Self {
        let (bvh, prims) = if prims.len() <= LINEAR_MAX {
            (None, prims)
        } else {
            let (bvh, prims) = build_bvh(&prims, 0.0, 0.0);
            (Some(bvh), prims)
        };
        Self {
            leaf_tris: bvh.as_ref().map_or_else(Vec::new, |b| leaf_triangles_of(b, &prims)),
            bvh,
            prims,
            normals,
            uvs,
            colors: Vec::new(),
            alpha: Vec::new(),
            normal_maps: Vec::new(),
            tangents: Vec::new(),
        }
    }

    /// Gives the triangles vertex colours (one per texture coordinate).
    #[must_use]
    pub fn with_colors(mut self, colors: Vec<Vec3A>) -> Self {
        self.colors = colors;
        self
    }

    /// Gives the mesh cut-outs, per scene material (see [`AlphaCut`]).
    #[must_use]
    pub fn with_alpha(mut self, alpha: Vec<Option<AlphaCut>>) -> Self {
        self.alpha = alpha;
        self
    }

    /// Gives the mesh normal maps, per scene material (see [`NormalMap`]).
    #[must_use]
    pub fn with_normal_maps(mut self, maps: Vec<Option<NormalMap>>) -> Self {
        self.normal_maps = maps;
        self
    }

    /// Gives the normal maps the file's tangents (one per texture coordinate).
    #[must_use]
    pub fn with_tangents(mut self, tangents: Vec<Vec4>) -> Self {
        self.tangents = tangents;
        self
    }

    /// The shading normal `ns` at the hit of `o + t·d` (t > `tmin`) on primitive `p`, through
    /// its material's normal map if it has one (object space).
    #[inline]
    fn shading_normal(&self, p: &Primitive, o: Vec3A, d: Vec3A, tmin: f32, ns: Vec3A) -> Vec3A {
        if self.normal_maps.is_empty() { ns } else { self.mapped_normal(p, o, d, tmin, ns) }
    }

    #[inline(never)]
    fn mapped_normal(&self, p: &Primitive, o: Vec3A, d: Vec3A, tmin: f32, ns: Vec3A) -> Vec3A {
        let (Owner::Surface(m), Shape::Triangle { v0, e1, e2, uvs: k, .. }) = (p.owner, p.shape) else { return ns };
        let Some(Some(map)) = self.normal_maps.get(m as usize) else { return ns };
        if k == u32::MAX {
            return ns;
        }
        let s = k as usize;
        // The hit's barycentrics once, for the texel and the file's tangent.
        let (_, b1, b2) = crate::shape::intersect_triangle(v0, e1, e2, o, d, tmin, f32::INFINITY);
        let uv = &self.uvs[s..s + 3];
        let c = map.texture.sample(uv[0] * (1.0 - b1 - b2) + uv[1] * b1 + uv[2] * b2) * 2.0 - Vec3A::ONE;
        let c = Vec3A::new(c.x * map.scale, c.y * map.scale, c.z);
        // The file's tangent frame where it has one: B = cross(N, T)·w (glTF).
        if let Some(tg) = self.tangents.get(s..s + 3) {
            let g = tg[0] * (1.0 - b1 - b2) + tg[1] * b1 + tg[2] * b2;
            let t = Vec3A::from(g.truncate());
            if let Some(t) = (t - ns * ns.dot(t)).try_normalize() {
                let b = ns.cross(t) * if tg[0].w < 0.0 { -1.0 } else { 1.0 };
                return (t * c.x + b * c.y + ns * c.z).try_normalize().unwrap_or(ns);
            }
        }
        let (duv1, duv2) = (uv[1] - uv[0], uv[2] - uv[0]);
        let det = duv1.x * duv2.y - duv1.y * duv2.x;
        if det == 0.0 {
            return ns;
        }
        // ∂p/∂u and ∂p/∂v from the edges and their coordinate differences.
        let dpdu = (e1 * duv2.y - e2 * duv1.y) / det;
        let dpdv = (e2 * duv1.x - e1 * duv2.x) / det;
        let Some(t) = (dpdu - ns * ns.dot(dpdu)).try_normalize() else { return ns };
        let b = ns.cross(t);
        // The image's up is v shrinking: B points along −∂p/∂v (a mirrored layout flips it).
        let b = if b.dot(dpdv) > 0.0 { -b } else { b };
        (t * c.x + b * c.y + ns * c.z).try_normalize().unwrap_or(ns)
    }

    /// Whether the hit of `o + t·d` (t > `tmin`) on primitive `p` falls in a cut-out.
    #[inline(never)]
    fn cut(&self, p: &Primitive, o: Vec3A, d: Vec3A, tmin: f32) -> bool {
        let Owner::Surface(m) = p.owner else { return false };
        let Some(Some(a)) = self.alpha.get(m as usize) else { return false };
        !a.covers(p.shape.uv_at(o, d, tmin, &self.uvs))
    }

    /// Object-space bounds.
    #[must_use]
    pub fn bounds(&self) -> (Vec3A, Vec3A) {
        self.prims.iter().fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), p| {
            let (a, b) = p.shape.bounds();
            (lo.min(a), hi.max(b))
        })
    }

    /// The triangles, in object space.
    #[must_use]
    pub fn primitives(&self) -> &[Primitive] {
        &self.prims
    }

    /// The texture coordinates its triangles' `uvs` indices point into.
    #[must_use]
    pub fn uvs(&self) -> &[Vec2] {
        &self.uvs
    }

    /// The cut-out of scene material `m` in this mesh, if it has one.
    #[must_use]
    pub fn alpha_of(&self, m: u32) -> Option<&AlphaCut> {
        self.alpha.get(m as usize).and_then(Option::as_ref)
    }

    /// Nearest hit of the object-space ray `o + t·d` in (tmin, tmax): (t, primitive), or
    /// infinity. The same parameter t as the world ray's, since `d` is not renormalised.
    fn closest(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, stats: &mut Stats) -> (f32, u32) {
        // Meshes without cut-outs keep a loop without their test.
        if self.alpha.is_empty() {
            self.closest_in::<false>(o, d, tmin, tmax, stats)
        } else {
            self.closest_in::<true>(o, d, tmin, tmax, stats)
        }
    }

    /// [`Blas::closest`], with or without cut-outs among the materials.
    #[inline(always)]
    fn closest_in<const CUTS: bool>(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, stats: &mut Stats) -> (f32, u32) {
        let prim_t = |p: &Primitive, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32| {
            let t = p.shape.intersect(o, d, tmin, tmax);
            if CUTS && t < tmax && self.cut(p, o, d, tmin) { f32::INFINITY } else { t }
        };
        let mut best = (tmax, u32::MAX);
        match &self.bvh {
            None => {
                for (i, p) in self.prims.iter().enumerate() {
                    stats.triangle_tests += 1;
                    let t = prim_t(p, o, d, tmin, best.0);
                    if t < best.0 {
                        best = (t, i as u32);
                    }
                }
            }
            // Cut-outs need each hit's texel: the four-lane test is for meshes without them.
            Some(bvh) if !CUTS => {
                if let Some(hit) = bvh.closest_leaves(o, d, tmin, tmax, |leaf, far| {
                    let Leaf { first, count } = bvh.leaves()[leaf];
                    stats.triangle_tests += u64::from(count);
                    match &self.leaf_tris[leaf] {
                        Some(tris) => nearest_lane(tris.hits(o, d, tmin, far), far, first),
                        None => (first..first + count)
                            .map(|id| (prim_t(&self.prims[id as usize], o, d, tmin, far), id))
                            .filter(|h| h.0 < far)
                            .min_by(|a, b| a.0.total_cmp(&b.0)),
                    }
                }) {
                    best = hit;
                }
            }
            Some(bvh) => {
                if let Some(hit) = bvh.closest(o, d, tmin, tmax, |id, far| {
                    stats.triangle_tests += 1;
                    prim_t(&self.prims[id], o, d, tmin, far)
                }) {
                    best = hit;
                }
            }
        }
        if best.1 == u32::MAX { (f32::INFINITY, u32::MAX) } else { best }
    }
}

/// Flag of plane indices in [`Hit::prim`].
pub const PLANE: u32 = 1 << 31;

/// No primitive to skip in [`Accel::occluded_from`].
pub const NO_PRIM: u32 = u32::MAX;

struct Bounded<'a>(&'a Primitive, f32, f32);

impl Boundable for Bounded<'_> {
    fn aabb(&self) -> Aabb {
        let b0 = shape_bounds(&self.0.shape, self.0.velocity * self.1);
        let b1 = shape_bounds(&self.0.shape, self.0.velocity * self.2);
        b0.union(&b1)
    }
}

fn shape_bounds(shape: &Shape, offset: Vec3A) -> Aabb {
    let (min, max) = shape.bounds();
    // Pad flat boxes so axis-aligned quads and triangles keep a volume.
    let pad = Vec3A::splat(1e-5) * (1.0 + min.abs().max(max.abs()).max_element());
    Aabb::new(min + offset - pad, max + offset + pad)
}

/// Scenes of at most this many bounded primitives other than static triangles, and at most
/// this many lanes of four static triangles, are tested one after the other instead of
/// through the BVH: for a handful of spheres and quads a flat loop beats the walk (P1, P2 of
/// the peers scenes: about a quarter of the render time went to traversal), and so it does for
/// small meshes, whose lanes a ray skips by their box (a glass cube: three lanes; three cubes,
/// nine lanes: 10-15 % faster than the BVH; an 80-triangle icosphere, twenty lanes: slower).
const LINEAR_MAX: usize = 8;

/// Whether a flat loop tests `prims` (see [`LINEAR_MAX`]).
fn is_flat_set(prims: &[Primitive]) -> bool {
    let tris = prims.iter().filter(|p| is_static_triangle(p)).count();
    prims.len() - tris <= LINEAR_MAX && tris.div_ceil(4) <= LINEAR_MAX
}

fn is_static_triangle(p: &Primitive) -> bool {
    matches!(p.shape, Shape::Triangle { .. }) && p.velocity == Vec3A::ZERO
}

/// A lane mask from the low four bits of `bits`.
#[inline]
fn mask4(bits: u32) -> BVec4A {
    BVec4A::new(bits & 1 != 0, bits & 2 != 0, bits & 4 != 0, bits & 8 != 0)
}

/// A BVH over `prims` (bounds covering their motion over `[t0, t1]`) and the primitives in
/// its leaf order.
fn build_bvh(prims: &[Primitive], t0: f32, t1: f32) -> (Bvh, Vec<Primitive>) {
    let bounded: Vec<Bounded<'_>> = prims.iter().map(|p| Bounded(p, t0, t1)).collect();
    let (bvh, order) = Bvh::build(&bounded);
    let ordered = order.iter().map(|&i| prims[i as usize]).collect();
    (bvh, ordered)
}

/// The flat loop's lists of a handful of primitives: static spheres and static triangles in
/// lanes of four, and the indices of the rest.
fn flat_lists(prims: &[Primitive]) -> (Vec<Spheres4>, Vec<FlatTriangles>, Vec<u32>) {
    let mut spheres4 = Vec::new();
    let mut others = Vec::new();
    let mut lanes: Vec<u32> = Vec::new();
    let mut tri_lanes: Vec<u32> = Vec::new();
    for (i, p) in prims.iter().enumerate() {
        match p.shape {
            Shape::Sphere { .. } if p.velocity == Vec3A::ZERO => lanes.push(i as u32),
            _ if is_static_triangle(p) => tri_lanes.push(i as u32),
            _ => others.push(i as u32),
        }
    }
    for chunk in lanes.chunks(4) {
        let mut c = [Vec4::ZERO; 4];
        let mut r2 = Vec4::splat(-1.0);
        let mut prim = [u32::MAX; 4];
        for (lane, &i) in chunk.iter().enumerate() {
            if let Shape::Sphere { center, radius } = prims[i as usize].shape {
                c[0][lane] = center.x;
                c[1][lane] = center.y;
                c[2][lane] = center.z;
                r2[lane] = radius * radius;
                prim[lane] = i;
            }
        }
        spheres4.push(Spheres4 { cx: c[0], cy: c[1], cz: c[2], r2, prim });
    }
    let tris4 = tri_lanes
        .chunks(4)
        .map(|chunk| {
            let leaf: Vec<Primitive> = chunk.iter().map(|&i| prims[i as usize]).collect();
            let tris = leaf_triangles(&leaf).expect("static triangles only");
            let prim = std::array::from_fn(|k| chunk.get(k).copied().unwrap_or(u32::MAX));
            let (lo, hi) = leaf.iter().fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), p| {
                let b = shape_bounds(&p.shape, Vec3A::ZERO);
                (lo.min(b.min.into()), hi.max(b.max.into()))
            });
            FlatTriangles { tris, prim, len: chunk.len() as u64, lo, hi }
        })
        .collect();
    (spheres4, tris4, others)
}

/// Up to four static triangles of a flat scene tested together.
#[derive(Clone, Copy, Debug)]
struct FlatTriangles {
    tris: Triangles4,
    /// Index in `Accel::prims` of each lane (`u32::MAX` for unused lanes).
    prim: [u32; 4],
    /// Lanes used.
    len: u64,
    /// Bounds of the four (padded as the BVH pads them).
    lo: Vec3A,
    hi: Vec3A,
}

impl FlatTriangles {
    /// Whether `o + t·d` (`inv_d` = [`crate::bvh::inverse`] of d, as the BVH's walk takes it)
    /// may meet the four in (tmin, tmax): a slab test of their padded box, which a ray that hits one of them always passes, so
    /// skipping the four when it fails changes no hit (most rays of a scene with a small mesh
    /// pass beside it).
    #[inline(always)]
    fn may_hit(&self, o: Vec3A, inv_d: Vec3A, tmin: f32, tmax: f32) -> bool {
        let (t0, t1) = ((self.lo - o) * inv_d, (self.hi - o) * inv_d);
        let (near, far) = (t0.min(t1).max_element(), t0.max(t1).min_element());
        near <= far && far > tmin && near < tmax
    }
}

/// Four static spheres tested together (structure of arrays; SSE through glam's `Vec4`).
/// Unused lanes have r² = -1 and never hit.
#[derive(Clone, Copy, Debug)]
struct Spheres4 {
    cx: Vec4,
    cy: Vec4,
    cz: Vec4,
    r2: Vec4,
    /// Index in `Accel::prims` of each lane (`u32::MAX` for unused lanes).
    prim: [u32; 4],
}

impl Spheres4 {
    /// Hit distances of the four spheres along one ray in (tmin, tmax), infinity where none
    /// (`a` = |d|², `inv_a` = 1/a).
    #[inline]
    fn hit(&self, o: Vec3A, d: Vec3A, a: f32, inv_a: f32, tmin: f32, tmax: f32) -> Vec4 {
        let f = [Vec4::splat(o.x) - self.cx, Vec4::splat(o.y) - self.cy, Vec4::splat(o.z) - self.cz];
        let d = [Vec4::splat(d.x), Vec4::splat(d.y), Vec4::splat(d.z)];
        sphere_hits(f, d, Vec4::splat(a), Vec4::splat(inv_a), self.r2, Vec4::splat(tmin), Vec4::splat(tmax))
    }
}

/// Four sphere–ray pairs lane by lane, in the form of the scalar
/// [`intersect_sphere`](crate::shape::intersect_sphere): `f` =
/// origin − centre, `d` the direction, `a` = |d|², `inv_a` = 1/a, `r2` = radius². Hit distances
/// in (tmin, tmax), infinity where none.
#[inline]
#[allow(clippy::too_many_arguments)]
fn sphere_hits(f: [Vec4; 3], d: [Vec4; 3], a: Vec4, inv_a: Vec4, r2: Vec4, tmin: Vec4, tmax: Vec4) -> Vec4 {
    let ([fx, fy, fz], [dx, dy, dz]) = (f, d);
    let b = -(fx * dx + fy * dy + fz * dz);
    let k = b * inv_a;
    let (px, py, pz) = (fx + k * dx, fy + k * dy, fz + k * dz);
    let disc = a * (r2 - (px * px + py * py + pz * pz));
    let hit = disc.cmpge(Vec4::ZERO);
    let inf = Vec4::splat(f32::INFINITY);
    if !hit.any() {
        return inf;
    }
    let sq = disc.max(Vec4::ZERO).sqrt();
    let q = b + sq.copysign(b);
    let c = (fx * fx + fy * fy + fz * fz) - r2;
    let (t0, t1) = (c / q, q * inv_a);
    let (lo, hi) = (t0.min(t1), t0.max(t1));
    let inside = |t: Vec4| t.cmpgt(tmin) & t.cmplt(tmax);
    let t = Vec4::select(inside(lo), lo, Vec4::select(inside(hi), hi, inf));
    Vec4::select(hit, t, inf)
}

/// The lanes of four rays from `o` (directions `d`, structure of arrays) that the plane
/// through `point` with unit `normal` meets in (0, tmax): lane by lane the scalar
/// [`intersect_plane`] with `tmin` = 0, whose numerator the rays share.
#[inline]
fn plane_blocks(point: Vec3A, normal: Vec3A, o: Vec3A, d: [Vec4; 3], tmax: Vec4) -> BVec4A {
    let denom = Vec4::splat(normal.x) * d[0] + Vec4::splat(normal.y) * d[1] + Vec4::splat(normal.z) * d[2];
    let t = Vec4::splat((point - o).dot(normal)) / denom;
    denom.abs().cmpge(Vec4::splat(1e-12)) & t.cmpgt(Vec4::ZERO) & t.cmplt(tmax)
}

/// Triangles, spheres and quads in one BVH; planes beside it.
pub struct Accel {
    bvh: Option<Bvh>,
    prims: Vec<Primitive>,
    planes: Vec<Plane>,
    normals: Vec<Vec3A>,
    /// Texture coordinates of triangles, three per textured triangle.
    uvs: Vec<Vec2>,
    /// Vertex colours, one per texture coordinate in `uvs` (empty: none, white).
    colors: Vec<Vec3A>,
    /// Meshes stored once, and their placements ([`Shape::Instance`] primitives).
    blases: Vec<Blas>,
    instances: Vec<Instance>,
    /// Flat scenes: the static spheres, four at a time.
    spheres4: Vec<Spheres4>,
    /// Flat scenes: the static triangles, four at a time.
    tris4: Vec<FlatTriangles>,
    /// Flat scenes: the other primitives (indices in `prims`), tested one by one.
    others: Vec<u32>,
    /// Per leaf of the BVH, its triangles four lanes wide when it holds static triangles only.
    leaf_tris: Vec<Option<Triangles4>>,
    /// Per primitive, the leaf it is alone in, else `u32::MAX`: a shadow ray leaving that
    /// primitive, or towards the light it is, skips the leaf (which it always enters, starting
    /// or ending in its box) without testing it.
    lone_leaf: Vec<u32>,
    /// Per light, a primitive of it (its sphere), else `u32::MAX`.
    light_prim: Vec<u32>,
}

/// [`Accel::lone_leaf`] of `bvh` over `prims`.
fn lone_leaves(bvh: &Bvh, prims: &[Primitive]) -> Vec<u32> {
    let mut lone = vec![u32::MAX; prims.len()];
    for (i, l) in bvh.leaves().iter().enumerate() {
        if l.count == 1 {
            lone[l.first as usize] = i as u32;
        }
    }
    lone
}

/// [`Accel::light_prim`]. A light of several primitives keeps its last: skipping the leaf of
/// any of them is sound, since none of a light's own primitives blocks its shadow rays.
fn light_prims(prims: &[Primitive]) -> Vec<u32> {
    let mut of = Vec::new();
    for (i, p) in prims.iter().enumerate() {
        if let Owner::Light(l) = p.owner {
            let l = l as usize;
            if of.len() <= l {
                of.resize(l + 1, u32::MAX);
            }
            of[l] = i as u32;
        }
    }
    of
}

/// The triangles of a BVH leaf for the four-lane test, if every primitive of it is a static
/// triangle.
fn leaf_triangles(prims: &[Primitive]) -> Option<Triangles4> {
    let tris: Option<Vec<(Vec3A, Vec3A, Vec3A)>> = prims
        .iter()
        .map(|p| match p.shape {
            Shape::Triangle { v0, e1, e2, .. } if p.velocity == Vec3A::ZERO => Some((v0, e1, e2)),
            _ => None,
        })
        .collect();
    tris.map(|t| Triangles4::new(&t))
}

/// [`leaf_triangles`] of every leaf of `bvh` over `prims` (in its order).
fn leaf_triangles_of(bvh: &Bvh, prims: &[Primitive]) -> Vec<Option<Triangles4>> {
    bvh.leaves().iter().map(|l| leaf_triangles(&prims[l.first as usize..(l.first + l.count) as usize])).collect()
}

/// The nearest hit (distance, primitive) among a leaf's four-lane triangles below `far`,
/// primitives numbered from `first`; on a tie the first lane, as the one-by-one loop keeps.
#[inline(always)]
fn nearest_lane(t: Vec4, far: f32, first: u32) -> Option<(f32, u32)> {
    let m = t.min_element();
    (m < far).then(|| (m, first + t.cmpeq(Vec4::splat(m)).bitmask().trailing_zeros()))
}

impl Accel {
    /// Builds the BVH; bounds cover each primitive's motion over `[t0, t1]`.
    #[must_use]
    pub fn build(prims: Vec<Primitive>, planes: Vec<Plane>, normals: Vec<Vec3A>, t0: f32, t1: f32) -> Self {
        let (bvh, prims, (spheres4, tris4, others)): (Option<Bvh>, _, _) = if is_flat_set(&prims) {
            // Few primitives: no BVH; static spheres and triangles in lanes of four, the rest
            // one by one.
            let lists = flat_lists(&prims);
            (None, prims, lists)
        } else {
            let (bvh, ordered) = build_bvh(&prims, t0, t1);
            (Some(bvh), ordered, (Vec::new(), Vec::new(), Vec::new()))
        };
        let leaf_tris = bvh.as_ref().map_or_else(Vec::new, |b| leaf_triangles_of(b, &prims));
        let lone_leaf = bvh.as_ref().map_or_else(Vec::new, |b| lone_leaves(b, &prims));
        Self {
            leaf_tris,
            lone_leaf,
            light_prim: light_prims(&prims),
            bvh,
            prims,
            planes,
            normals,
            uvs: Vec::new(),
            colors: Vec::new(),
            blases: Vec::new(),
            instances: Vec::new(),
            spheres4,
            tris4,
            others,
        }
    }

    /// Gives [`Shape::Instance`] primitives their meshes and placements.
    #[must_use]
    pub fn with_instances(mut self, blases: Vec<Blas>, instances: Vec<Instance>) -> Self {
        self.blases = blases;
        self.instances = instances;
        self
    }

    /// The placements of meshes stored once, and the meshes.
    #[must_use]
    pub fn instances(&self) -> (&[Instance], &[Blas]) {
        (&self.instances, &self.blases)
    }

    /// Gives triangles their texture coordinates and vertex colours (the tables their `uvs`
    /// indices point into; no colours: white).
    #[must_use]
    pub fn with_corners(mut self, uvs: Vec<Vec2>, colors: Vec<Vec3A>) -> Self {
        self.uvs = uvs;
        self.colors = colors;
        self
    }

    /// Texture coordinates and vertex colour where `ray` hit primitive `prim` ([`Hit::prim`]);
    /// zero and white for planes and shapes without them.
    #[must_use]
    pub fn surface_at(&self, prim: u32, ray: &crate::interaction::Ray) -> (Vec2, Vec3A) {
        let none = (Vec2::ZERO, Vec3A::ONE);
        match self.prims.get(prim as usize) {
            Some(p) if prim & PLANE == 0 => {
                let o = ray.o - p.velocity * ray.time;
                match self.instance_ray(p, o, ray.d) {
                    Some((inst, o, d)) => {
                        let b = &self.blases[inst.blas as usize];
                        // The sub-primitive is found again: the same nearest hit.
                        let (_, sub) = b.closest(o, d, ray.t_min, f32::INFINITY, &mut Stats::default());
                        b.prims
                            .get(sub as usize)
                            .map_or(none, |q| q.shape.surface_at(o, d, ray.t_min, &b.uvs, &b.colors))
                    }
                    None => p.shape.surface_at(o, ray.d, ray.t_min, &self.uvs, &self.colors),
                }
            }
            _ => none,
        }
    }

    /// The infinite planes.
    #[must_use]
    pub fn planes(&self) -> &[Plane] {
        &self.planes
    }

    /// Whether rays test the primitives one after the other (few primitives, no BVH walk).
    #[must_use]
    pub fn is_flat(&self) -> bool {
        self.bvh.is_none()
    }

    /// Whether primitive `prim` ([`Hit::prim`]) is flat (a plane, quad or triangle): a ray
    /// leaving its surface never hits it again.
    #[must_use]
    pub fn is_flat_primitive(&self, prim: u32) -> bool {
        prim & PLANE != 0 || self.prims.get(prim as usize).is_some_and(|p| !matches!(p.shape, Shape::Sphere { .. }))
    }

    /// Whether primitive `prim` is a sphere that does not move.
    #[must_use]
    pub fn is_static_sphere(&self, prim: u32) -> bool {
        prim & PLANE == 0
            && self
                .prims
                .get(prim as usize)
                .is_some_and(|p| matches!(p.shape, Shape::Sphere { .. }) && p.velocity == Vec3A::ZERO)
    }

    /// Whether the surface of static sphere `prim` lies between `inner`, inside it, and
    /// `outer`, outside it: then it blocks the segment between them, and a shadow ray from a
    /// point inside a glass sphere to a light outside it need not be traced.
    #[must_use]
    pub fn sphere_separates(&self, prim: u32, inner: Vec3A, outer: Vec3A) -> bool {
        let Some(Primitive { shape: Shape::Sphere { center, radius }, .. }) = self.prims.get(prim as usize) else {
            return false;
        };
        let r2 = radius * radius;
        inner.distance_squared(*center) < r2 && outer.distance_squared(*center) > r2
    }

    /// Number of bounded primitives.
    #[must_use]
    pub fn primitive_count(&self) -> usize {
        self.prims.len()
    }

    /// The primitives, in BVH order.
    #[must_use]
    pub fn primitives(&self) -> &[Primitive] {
        &self.prims
    }

    /// Whether any primitive is a triangle (or a placed mesh).
    #[must_use]
    pub fn has_triangles(&self) -> bool {
        self.prims.iter().any(|p| matches!(p.shape, Shape::Triangle { .. } | Shape::Instance { .. }))
    }

    /// For an instance primitive, its placement and the ray `o + t·d` (`o` at the ray's time)
    /// in its object space.
    #[inline]
    fn instance_ray(&self, p: &Primitive, o: Vec3A, d: Vec3A) -> Option<(&Instance, Vec3A, Vec3A)> {
        let Shape::Instance { index, .. } = p.shape else { return None };
        let inst = &self.instances[index as usize];
        Some((inst, inst.to_object.transform_point3a(o), inst.to_object.transform_vector3a(d)))
    }

    /// Nearest hit of primitive `p` along `o + t·d` at `time`: (t, the mesh's primitive for
    /// instances, else `u32::MAX`). The shapes' path stays as small as it was before instances
    /// (they are tested out of line), so that scenes without them keep their speed.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn prim_hit(
        &self,
        p: &Primitive,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        time: f32,
        stats: &mut Stats,
    ) -> (f32, u32) {
        if let Shape::Instance { index, .. } = p.shape {
            return self.instance_hit(index, o - p.velocity * time, d, tmin, tmax, stats);
        }
        if matches!(p.shape, Shape::Triangle { .. }) {
            stats.triangle_tests += 1;
        }
        (p.shape.intersect(o - p.velocity * time, d, tmin, tmax), u32::MAX)
    }

    /// Nearest hit of instance `index` along the world ray `o + t·d` (`o` at the ray's time).
    #[inline(never)]
    fn instance_hit(&self, index: u32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, stats: &mut Stats) -> (f32, u32) {
        let inst = &self.instances[index as usize];
        let (o, d) = (inst.to_object.transform_point3a(o), inst.to_object.transform_vector3a(d));
        self.blases[inst.blas as usize].closest(o, d, tmin, tmax, stats)
    }

    /// Nearest hit of a primitive that is not an instance (see [`Accel::prim_hit`]).
    #[inline]
    fn flat_t(p: &Primitive, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, time: f32, stats: &mut Stats) -> f32 {
        if matches!(p.shape, Shape::Triangle { .. }) {
            stats.triangle_tests += 1;
        }
        p.shape.intersect(o - p.velocity * time, d, tmin, tmax)
    }

    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn prim_t(&self, p: &Primitive, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, time: f32, stats: &mut Stats) -> f32 {
        self.prim_hit(p, o, d, tmin, tmax, time, stats).0
    }

    /// Closest hit along `ray`.
    #[inline(always)]
    #[must_use]
    pub fn intersect_ray(&self, ray: &crate::interaction::Ray, stats: &mut Stats) -> Option<Hit> {
        self.intersect(ray.o, ray.d, ray.t_min, ray.t_max, ray.time, stats)
    }

    /// Closest hit along `o + t·d`, `t` in (tmin, tmax), at shutter time `time`.
    #[must_use]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, time: f32, stats: &mut Stats) -> Option<Hit> {
        // Scenes without instances do not pay for following a hit into a mesh's own BVH.
        if self.instances.is_empty() {
            self.intersect_in::<false>(o, d, tmin, tmax, time, stats)
        } else {
            self.intersect_in::<true>(o, d, tmin, tmax, time, stats)
        }
    }

    /// [`Accel::intersect`], with or without instances among the primitives.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn intersect_in<const INSTANCES: bool>(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        time: f32,
        stats: &mut Stats,
    ) -> Option<Hit> {
        let mut best_t = tmax;
        let mut best: Option<usize> = None;
        let mut sub = u32::MAX;
        if self.bvh.is_none() {
            let a = d.length_squared();
            let inv_a = 1.0 / a;
            for c in &self.spheres4 {
                let t = c.hit(o, d, a, inv_a, tmin, best_t);
                let m = t.min_element();
                if m < best_t {
                    best_t = m;
                    let lane = t.cmpeq(Vec4::splat(m)).bitmask().trailing_zeros() as usize;
                    best = Some(c.prim[lane] as usize);
                }
            }
            if !self.tris4.is_empty()
                && let Some((t, i)) = self.flat_triangles_hit(o, d, tmin, best_t, stats)
            {
                best_t = t;
                best = Some(i);
            }
            for &i in &self.others {
                let p = &self.prims[i as usize];
                let (t, s) = if INSTANCES {
                    self.prim_hit(p, o, d, tmin, best_t, time, stats)
                } else {
                    (Self::flat_t(p, o, d, tmin, best_t, time, stats), u32::MAX)
                };
                if t < best_t {
                    best_t = t;
                    best = Some(i as usize);
                    sub = s;
                }
            }
        } else if let Some(bvh) = &self.bvh {
            // The mesh primitive of the nearest instance hit so far (the walk keeps t).
            let mut nearest_sub = (f32::INFINITY, u32::MAX);
            if let Some((t, id)) = bvh.closest_leaves(o, d, tmin, tmax, |leaf, far| {
                let Leaf { first, count } = bvh.leaves()[leaf];
                if let Some(tris) = &self.leaf_tris[leaf] {
                    stats.triangle_tests += u64::from(count);
                    return nearest_lane(tris.hits(o, d, tmin, far), far, first);
                }
                let mut best = (far, u32::MAX);
                for id in first..first + count {
                    let p = &self.prims[id as usize];
                    let t = if INSTANCES {
                        let (t, s) = self.prim_hit(p, o, d, tmin, best.0, time, stats);
                        if s != u32::MAX && t < nearest_sub.0 {
                            nearest_sub = (t, s);
                        }
                        t
                    } else {
                        Self::flat_t(p, o, d, tmin, best.0, time, stats)
                    };
                    if t < best.0 {
                        best = (t, id);
                    }
                }
                (best.1 != u32::MAX).then_some(best)
            }) {
                best_t = t;
                best = Some(id as usize);
                if nearest_sub.0 == best_t {
                    sub = nearest_sub.1;
                }
            }
        }
        let mut best_plane = None;
        for (i, pl) in self.planes.iter().enumerate() {
            let t = intersect_plane(pl.point + pl.velocity * time, pl.normal, o, d, tmin, best_t);
            if t < best_t {
                best_t = t;
                best_plane = Some(i);
            }
        }
        if let Some(i) = best_plane {
            let pl = &self.planes[i];
            return Some(Hit {
                surface: SurfaceHit { t: best_t, ng: pl.normal, ns: pl.normal },
                owner: Owner::Surface(pl.material),
                prim: PLANE | i as u32,
                sub: u32::MAX,
            });
        }
        let best = best?;
        let p = &self.prims[best];
        let o = o - p.velocity * time;
        if INSTANCES
            && sub != u32::MAX
            && let Some((inst, o, d)) = self.instance_ray(p, o, d)
        {
            let b = &self.blases[inst.blas as usize];
            let q = &b.prims[sub as usize];
            let (ng, ns) = q.shape.normals_at(o, d, best_t, tmin, &b.normals);
            let ns = b.shading_normal(q, o, d, tmin, ns);
            let to_world = |n: Vec3A| (inst.normal_to_world * n).normalize();
            let surface = SurfaceHit { t: best_t, ng: to_world(ng), ns: to_world(ns) };
            return Some(Hit { surface, owner: q.owner, prim: best as u32, sub });
        }
        let (ng, ns) = p.shape.normals_at(o, d, best_t, tmin, &self.normals);
        Some(Hit { surface: SurfaceHit { t: best_t, ng, ns }, owner: p.owner, prim: best as u32, sub: u32::MAX })
    }

    /// Whether anything blocks `o + t·d` for `t` in (tmin, tmax).
    #[must_use]
    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, time: f32, stats: &mut Stats) -> bool {
        self.occluded_from(o, d, tmin, tmax, time, None, NO_PRIM, stats)
    }

    /// Like [`Accel::occluded`], but primitives of `ignore` never block (a shadow ray towards a
    /// sphere light must not be stopped by that light's own surface, which a near-tangent ray
    /// from an offset origin can clip well before the sampled distance), and primitive `from`
    /// ([`Hit::prim`]) is not tested: the ray leaves its surface, which cannot block it when the
    /// primitive is flat, or a sphere left outwards (the caller passes [`NO_PRIM`] otherwise).
    /// This saves a test per shadow ray and cannot self-shadow.
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn occluded_from(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        time: f32,
        ignore: Option<Owner>,
        from: u32,
        stats: &mut Stats,
    ) -> bool {
        for (i, pl) in self.planes.iter().enumerate() {
            if PLANE | i as u32 != from
                && intersect_plane(pl.point + pl.velocity * time, pl.normal, o, d, tmin, tmax) < tmax
            {
                return true;
            }
        }
        if self.bvh.is_none() {
            let a = d.length_squared();
            let inv_a = 1.0 / a;
            for c in &self.spheres4 {
                let mut bits = c.hit(o, d, a, inv_a, tmin, tmax).cmplt(Vec4::splat(tmax)).bitmask();
                while bits != 0 {
                    let lane = bits.trailing_zeros() as usize;
                    let i = c.prim[lane];
                    if i != from && Some(self.prims[i as usize].owner) != ignore {
                        return true;
                    }
                    bits &= bits - 1;
                }
            }
            if !self.tris4.is_empty() && self.tris4_block(o, d, tmin, tmax, ignore, from, stats) {
                return true;
            }
            return self.others.iter().any(|&i| {
                let p = &self.prims[i as usize];
                i != from && Some(p.owner) != ignore && self.prim_t(p, o, d, tmin, tmax, time, stats) < tmax
            });
        }
        match &self.bvh {
            Some(bvh) => bvh.any_leaves(o, d, tmin, tmax, self.skipped_leaves(ignore, from), |leaf, far| {
                let Leaf { first, count } = bvh.leaves()[leaf];
                let counts = |id: u32| id != from && Some(self.prims[id as usize].owner) != ignore;
                if let Some(tris) = &self.leaf_tris[leaf] {
                    stats.triangle_tests += u64::from(count);
                    let mut lanes = tris.hits(o, d, tmin, far).cmplt(Vec4::splat(far)).bitmask();
                    while lanes != 0 {
                        if counts(first + lanes.trailing_zeros()) {
                            return true;
                        }
                        lanes &= lanes - 1;
                    }
                    return false;
                }
                (first..first + count)
                    .any(|id| counts(id) && self.prim_t(&self.prims[id as usize], o, d, tmin, far, time, stats) < far)
            }),
            None => false,
        }
    }

    /// The nearest hit (distance, primitive) among the static triangles of a flat scene in
    /// (tmin, tmax). Out of line, so that the flat loop of scenes without them keeps its code.
    #[inline(never)]
    fn flat_triangles_hit(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, stats: &mut Stats) -> Option<(f32, usize)> {
        let inv_d = Vec3A::from_array(crate::bvh::inverse(d));
        let mut best = None;
        let mut best_t = tmax;
        for c in &self.tris4 {
            if !c.may_hit(o, inv_d, tmin, best_t) {
                continue;
            }
            stats.triangle_tests += c.len;
            if let Some((t, lane)) = nearest_lane(c.tris.hits(o, d, tmin, best_t), best_t, 0) {
                best_t = t;
                best = Some((t, c.prim[lane as usize] as usize));
            }
        }
        best
    }

    /// Whether a static triangle of a flat scene other than `from` and not of `ignore` blocks
    /// `o + t·d` in (tmin, tmax).
    /// Out of line, as [`Accel::flat_triangles_hit`].
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn tris4_block(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        ignore: Option<Owner>,
        from: u32,
        stats: &mut Stats,
    ) -> bool {
        let inv_d = Vec3A::from_array(crate::bvh::inverse(d));
        self.tris4.iter().any(|c| {
            if !c.may_hit(o, inv_d, tmin, tmax) {
                return false;
            }
            stats.triangle_tests += c.len;
            let mut lanes = c.tris.hits(o, d, tmin, tmax).cmplt(Vec4::splat(tmax)).bitmask();
            while lanes != 0 {
                let i = c.prim[lanes.trailing_zeros() as usize];
                if i != from && Some(self.prims[i as usize].owner) != ignore {
                    return true;
                }
                lanes &= lanes - 1;
            }
            false
        })
    }

    /// The leaves [`Accel::occluded_from`] need not test: those holding only primitive `from`
    /// or the sphere of light `ignore`.
    #[inline]
    fn skipped_leaves(&self, ignore: Option<Owner>, from: u32) -> [u32; 2] {
        let lone = |p: u32| self.lone_leaf.get(p as usize).copied().unwrap_or(u32::MAX);
        let light = match ignore {
            Some(Owner::Light(l)) => self.light_prim.get(l as usize).copied().unwrap_or(u32::MAX),
            _ => u32::MAX,
        };
        [lone(from), lone(light)]
    }

    /// [`Accel::occluded_from`] for four rays from one origin `o` at once: directions `d`
    /// (structure of arrays, unit), each up to its `tmax`; only lanes in `active` are tested.
    /// Returns the occluded lanes. Flat scenes test the planes and static spheres lane-parallel
    /// over the rays (the origin's offsets to each are shared); the rest, and BVH scenes, ray
    /// by ray.
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn occluded4(
        &self,
        o: Vec3A,
        d: [Vec4; 3],
        tmax: Vec4,
        active: BVec4A,
        time: f32,
        ignore: Option<Owner>,
        from: u32,
        stats: &mut Stats,
    ) -> BVec4A {
        let lane_dir = |l: usize| Vec3A::new(d[0][l], d[1][l], d[2][l]);
        let mut bits = active.bitmask();
        let mut occluded = 0u32;
        if self.bvh.is_some() {
            while bits != 0 {
                let l = bits.trailing_zeros() as usize;
                if self.occluded_from(o, lane_dir(l), 0.0, tmax[l], time, ignore, from, stats) {
                    occluded |= 1 << l;
                }
                bits &= bits - 1;
            }
            return mask4(occluded);
        }
        let [dx, dy, dz] = d;
        for (i, pl) in self.planes.iter().enumerate() {
            if PLANE | i as u32 == from {
                continue;
            }
            occluded |= plane_blocks(pl.point + pl.velocity * time, pl.normal, o, d, tmax).bitmask() & bits;
        }
        let a = dx * dx + dy * dy + dz * dz;
        let inv_a = Vec4::ONE / a;
        for c in &self.spheres4 {
            for lane in 0..4 {
                let i = c.prim[lane];
                if i == u32::MAX || i == from || Some(self.prims[i as usize].owner) == ignore {
                    continue;
                }
                let pending = active.bitmask() & !occluded;
                if pending == 0 {
                    return mask4(occluded);
                }
                // One sphere against the four rays: the origin's offset to it is shared.
                let f = o - Vec3A::new(c.cx[lane], c.cy[lane], c.cz[lane]);
                let f = [Vec4::splat(f.x), Vec4::splat(f.y), Vec4::splat(f.z)];
                let t = sphere_hits(f, d, a, inv_a, Vec4::splat(c.r2[lane]), Vec4::ZERO, tmax);
                occluded |= t.cmplt(tmax).bitmask() & pending;
            }
        }
        let mut bits = active.bitmask() & !occluded;
        while bits != 0 {
            let l = bits.trailing_zeros() as usize;
            let dir = lane_dir(l);
            let blocked = (!self.tris4.is_empty() && self.tris4_block(o, dir, 0.0, tmax[l], ignore, from, stats))
                || self.others.iter().any(|&i| {
                    let p = &self.prims[i as usize];
                    i != from && Some(p.owner) != ignore && self.prim_t(p, o, dir, 0.0, tmax[l], time, stats) < tmax[l]
                });
            if blocked {
                occluded |= 1 << l;
            }
            bits &= bits - 1;
        }
        mask4(occluded)
    }

    /// Brute-force closest hit over every primitive (for tests against the BVH).
    #[must_use]
    pub fn intersect_brute_force(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, time: f32) -> Option<(f32, usize)> {
        let mut stats = Stats::default();
        let mut best = None;
        let mut best_t = tmax;
        for (i, p) in self.prims.iter().enumerate() {
            let t = self.prim_t(p, o, d, tmin, best_t, time, &mut stats);
            if t < best_t {
                best_t = t;
                best = Some((t, i));
            }
        }
        best
    }
}
