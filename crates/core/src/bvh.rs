//! The bounding volume hierarchy of a scene's or a mesh's primitives: four children per node
//! with full-precision bounds in structure-of-arrays form, so that one slab test in four SSE
//! lanes (glam's `Vec4`) decides all four children of a node. obvhs builds the binary tree
//! (PLOC with reinsertion); this module collapses it to four-wide nodes and walks it.
//!
//! Leaves hold runs of the primitives in the tree's order, which the caller stores its
//! primitives in, and are tested through a closure returning the hit distance; the walk only
//! decides which runs a ray reaches, so hits are exactly those of testing every primitive.

use glam::{Vec3A, Vec4};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::{Boundable, BvhBuildParams};
use std::time::Duration;

/// A child slot: an inner node's index, a leaf (flag and index into [`Bvh::leaves`]) or
/// nothing.
const LEAF: u32 = 1 << 31;
const EMPTY: u32 = u32::MAX;
/// Most primitives per leaf: obvhs's collapse is asked for this many at most (a caller may
/// test a leaf's primitives four at a time).
pub const MAX_LEAF: u32 = 4;
/// Stack entries of a walk on the thread's stack: a node leaves at most three siblings behind
/// per level, so trees up to 10 levels deep (a million leaves when balanced) fit; deeper ones
/// walk with a stack on the heap.
const STACK: usize = 32;
/// The slab test's far distances are widened by 2·γ₃ (Pharr et al., *Physically Based
/// Rendering*, 4th ed., §6.8.2) so that rounding never drops a primitive whose hit lies on
/// its box's face.
const FAR_SCALE: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Four children's bounds (lane k: child k) and slots.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Node {
    min: [Vec4; 3],
    max: [Vec4; 3],
    child: [u32; 4],
    /// Bit k: child k exists.
    used: u32,
}

/// A four-wide BVH; see the module comment.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    leaves: Vec<Leaf>,
    /// Most stack entries a walk can need (3 per level below the root, plus the root).
    stack_need: usize,
}

/// A ray prepared for the slab tests: origin, inverse direction (zero components replaced by
/// a tiny value of the same sign, so that no lane computes 0·∞), interval.
struct SlabRay {
    o: [Vec4; 3],
    inv: [Vec4; 3],
}

impl SlabRay {
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A) -> Self {
        let safe = |x: f32| if x == 0.0 { 1e-30f32.copysign(x) } else { x };
        let inv = [safe(d.x), safe(d.y), safe(d.z)].map(|x| Vec4::splat(1.0 / x));
        Self { o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)], inv }
    }

    /// The entry distance of the ray into each child's box within (tmin, tmax), and which
    /// children it enters.
    #[inline(always)]
    fn enter(&self, n: &Node, tmin: f32, tmax: f32) -> (Vec4, u32) {
        let t0 = [0, 1, 2].map(|a| (n.min[a] - self.o[a]) * self.inv[a]);
        let t1 = [0, 1, 2].map(|a| (n.max[a] - self.o[a]) * self.inv[a]);
        let near = t0[0].min(t1[0]).max(t0[1].min(t1[1])).max(t0[2].min(t1[2]).max(Vec4::splat(tmin)));
        let far = t0[0].max(t1[0]).min(t0[1].max(t1[1])).min(t0[2].max(t1[2])) * FAR_SCALE;
        let far = far.min(Vec4::splat(tmax));
        (near, near.cmple(far).bitmask() & n.used)
    }
}

/// A leaf: the run `first .. first + count` of the primitives in the tree's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Leaf {
    /// Its first primitive.
    pub first: u32,
    /// How many primitives it holds.
    pub count: u32,
}

impl Bvh {
    /// Builds the tree over `prims`; returns it and the order (indices into `prims`) in which
    /// the caller must store the primitives: the ids handed to the closures index that order.
    #[must_use]
    pub fn build<T: Boundable>(prims: &[T]) -> (Self, Vec<u32>) {
        let params = BvhBuildParams { max_prims_per_leaf: MAX_LEAF, ..BvhBuildParams::medium_build() };
        let bvh2 = obvhs::bvh2::builder::build_bvh2(prims, params, &mut Duration::default());
        let mut nodes = Vec::with_capacity(bvh2.nodes.len() / 2 + 1);
        let mut leaves = Vec::new();
        let root = &bvh2.nodes[0];
        if root.is_leaf() {
            // A single leaf: one node whose one child it is.
            nodes.push(empty_node());
            let slot = leaf_slot(&mut leaves, root.first_index, root.prim_count);
            set_child(&mut nodes[0], 0, &root.aabb, slot);
        } else {
            collapse(&bvh2, 0, &mut nodes, &mut leaves);
        }
        let stack_need = 3 * depth(&nodes, 0) + 1;
        (Self { nodes, leaves, stack_need }, bvh2.primitive_indices)
    }

    /// The leaves; the walks name them by index in this list.
    #[must_use]
    pub fn leaves(&self) -> &[Leaf] {
        &self.leaves
    }

    /// The closest hit along `o + t·d` in (tmin, tmax): `hit(id, t_far)` is the distance at
    /// which primitive `id` is hit below `t_far` (anything ≥ `t_far` for none). Returns
    /// (distance, id); on a tie the first primitive tested keeps the hit.
    #[inline(always)]
    pub fn closest(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        mut hit: impl FnMut(usize, f32) -> f32,
    ) -> Option<(f32, u32)> {
        self.closest_leaves(o, d, tmin, tmax, |leaf, far| {
            let Leaf { first, count } = self.leaves[leaf];
            let mut best = (far, EMPTY);
            for id in first..first + count {
                let t = hit(id as usize, best.0);
                if t < best.0 {
                    best = (t, id);
                }
            }
            (best.1 != EMPTY).then_some(best)
        })
    }

    /// [`Bvh::closest`] with a test per leaf: `leaf(index, t_far)` is the nearest hit
    /// (distance below `t_far`, primitive id) among the leaf's primitives, if any.
    #[inline(always)]
    pub fn closest_leaves(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        leaf: impl FnMut(usize, f32) -> Option<(f32, u32)>,
    ) -> Option<(f32, u32)> {
        let root = (0u32, f32::NEG_INFINITY);
        if self.stack_need <= STACK {
            self.closest_with(&mut [root; STACK], o, d, tmin, tmax, leaf)
        } else {
            self.closest_with(&mut vec![root; self.stack_need], o, d, tmin, tmax, leaf)
        }
    }

    /// [`Bvh::closest`] with `stack` (entry 0: the root) for the walk.
    #[inline(always)]
    fn closest_with(
        &self,
        stack: &mut [(u32, f32)],
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        mut leaf: impl FnMut(usize, f32) -> Option<(f32, u32)>,
    ) -> Option<(f32, u32)> {
        let ray = SlabRay::new(o, d);
        let mut best = (tmax, EMPTY);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (index, near) = stack[sp];
            if near >= best.0 {
                continue;
            }
            let node = &self.nodes[index as usize];
            let (near, mut mask) = ray.enter(node, tmin, best.0);
            // Inner children go on the stack farthest first, so that the nearest is walked
            // next and the rest can be skipped once a hit lies before them.
            let mut inner = [(0u32, 0f32); 4];
            let mut n_inner = 0;
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let slot = node.child[k];
                if slot & LEAF != 0 {
                    if let Some(hit) = leaf((slot & !LEAF) as usize, best.0)
                        && hit.0 < best.0
                    {
                        best = hit;
                    }
                } else {
                    let mut j = n_inner;
                    while j > 0 && inner[j - 1].1 < near[k] {
                        inner[j] = inner[j - 1];
                        j -= 1;
                    }
                    inner[j] = (slot, near[k]);
                    n_inner += 1;
                }
            }
            for &entry in &inner[..n_inner] {
                stack[sp] = entry;
                sp += 1;
            }
        }
        (best.1 != EMPTY).then_some(best)
    }

    /// Whether a primitive blocks `o + t·d` in (tmin, tmax): `leaf(index, tmax)` says whether
    /// one of leaf `index`'s does. Stops at the first blocker.
    #[inline(always)]
    pub fn any_leaves(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, leaf: impl FnMut(usize, f32) -> bool) -> bool {
        if self.stack_need <= STACK {
            self.any_with(&mut [0; STACK], o, d, tmin, tmax, leaf)
        } else {
            self.any_with(&mut vec![0; self.stack_need], o, d, tmin, tmax, leaf)
        }
    }

    /// [`Bvh::any_leaves`] with `stack` (entry 0: the root) for the walk.
    #[inline(always)]
    fn any_with(
        &self,
        stack: &mut [u32],
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        mut leaf: impl FnMut(usize, f32) -> bool,
    ) -> bool {
        let ray = SlabRay::new(o, d);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let node = &self.nodes[stack[sp] as usize];
            let (_, mut mask) = ray.enter(node, tmin, tmax);
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let slot = node.child[k];
                if slot & LEAF != 0 {
                    if leaf((slot & !LEAF) as usize, tmax) {
                        return true;
                    }
                } else {
                    stack[sp] = slot;
                    sp += 1;
                }
            }
        }
        false
    }
}

/// Levels of the four-wide tree below node `n` (0 for a node of leaves).
fn depth(nodes: &[Node], n: usize) -> usize {
    nodes[n]
        .child
        .iter()
        .filter(|&&c| c != EMPTY && c & LEAF == 0)
        .map(|&c| 1 + depth(nodes, c as usize))
        .max()
        .unwrap_or(0)
}

fn empty_node() -> Node {
    Node { min: [Vec4::ZERO; 3], max: [Vec4::ZERO; 3], child: [EMPTY; 4], used: 0 }
}

fn set_child(node: &mut Node, k: usize, b: &Aabb, slot: u32) {
    for a in 0..3 {
        node.min[a][k] = b.min[a];
        node.max[a][k] = b.max[a];
    }
    node.child[k] = slot;
    node.used |= 1 << k;
}

/// Appends the leaf `first .. first + count` to `leaves`; returns its slot.
fn leaf_slot(leaves: &mut Vec<Leaf>, first: u32, count: u32) -> u32 {
    assert!(
        (1..=MAX_LEAF).contains(&count) && leaves.len() < LEAF as usize,
        "BVH leaf of {count} primitives from {first}: out of the node format's range"
    );
    leaves.push(Leaf { first, count });
    LEAF | (leaves.len() - 1) as u32
}

/// Makes the four-wide node standing for binary inner node `n` (and, recursively, its
/// descendants) at the end of `nodes`; returns its index. Its children are found by opening
/// the largest (by surface area) inner node among them until there are four.
fn collapse(bvh2: &Bvh2, n: usize, nodes: &mut Vec<Node>, leaves: &mut Vec<Leaf>) -> u32 {
    let first = bvh2.nodes[n].first_index as usize;
    let mut kids = vec![first, first + 1];
    while kids.len() < 4 {
        let open = kids
            .iter()
            .enumerate()
            .filter(|(_, c)| !bvh2.nodes[**c].is_leaf())
            .max_by(|a, b| bvh2.nodes[*a.1].aabb.half_area().total_cmp(&bvh2.nodes[*b.1].aabb.half_area()));
        let Some((k, &c)) = open else { break };
        let f = bvh2.nodes[c].first_index as usize;
        kids[k] = f;
        kids.push(f + 1);
    }
    let index = nodes.len();
    nodes.push(empty_node());
    for (k, &c) in kids.iter().enumerate() {
        let node = &bvh2.nodes[c];
        let slot = if node.is_leaf() {
            leaf_slot(leaves, node.first_index, node.prim_count)
        } else {
            collapse(bvh2, c, nodes, leaves)
        };
        set_child(&mut nodes[index], k, &node.aabb, slot);
    }
    index as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unit boxes on a jittered grid, intersected as boxes (slab test, scalar).
    struct Cube(Vec3A);

    impl Boundable for Cube {
        fn aabb(&self) -> Aabb {
            Aabb::new(self.0 - Vec3A::splat(0.3), self.0 + Vec3A::splat(0.3))
        }
    }

    fn cube_t(c: &Cube, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
        let b = c.aabb();
        let (t0, t1) = ((b.min - o) / d, (b.max - o) / d);
        let near = t0.min(t1).max_element().max(tmin);
        let far = t0.max(t1).min_element().min(tmax);
        if near <= far && near > tmin { near } else { f32::INFINITY }
    }

    fn hash(i: u32) -> f32 {
        (crate::sampling::pcg_hash(i) >> 8) as f32 / 16_777_216.0
    }

    /// Walks of the tree over `cubes` against testing every cube, for 2000 rays from the box
    /// of half-size `spread` around `centre`, some along an axis or in a coordinate plane.
    fn assert_walks_equal_brute_force(cubes: &[Cube], centre: Vec3A, spread: f32) -> Bvh {
        let n = cubes.len();
        let (bvh, order) = Bvh::build(cubes);
        let ordered: Vec<&Cube> = order.iter().map(|&i| &cubes[i as usize]).collect();
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n as u32).collect::<Vec<_>>(), "the order is a permutation");
        for r in 0..2000u32 {
            let o = centre + (Vec3A::new(hash(7 * r), hash(7 * r + 1), hash(7 * r + 2)) * 2.0 - 1.0) * spread;
            let mut d = Vec3A::new(hash(7 * r + 3) - 0.5, hash(7 * r + 4) - 0.5, hash(7 * r + 5) - 0.5).normalize();
            match r % 5 {
                0 => d = Vec3A::new(0.0, 0.0, if r % 2 == 0 { 1.0 } else { -1.0 }),
                1 => d = Vec3A::new(d.x, 0.0, d.z).normalize(),
                2 => d = Vec3A::new(if r % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0),
                _ => {}
            }
            let tmax = if r % 3 == 0 { spread } else { f32::INFINITY };
            let brute = ordered
                .iter()
                .enumerate()
                .map(|(i, c)| (cube_t(c, o, d, 0.0, tmax), i as u32))
                .filter(|(t, _)| *t < tmax)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let walked = bvh.closest(o, d, 0.0, tmax, |id, far| cube_t(ordered[id], o, d, 0.0, far));
            assert_eq!(walked.map(|h| h.0), brute.map(|h| h.0), "{n} boxes, ray {r}: closest hit");
            let blocked = bvh.any_leaves(o, d, 0.0, tmax, |leaf, far| {
                let Leaf { first, count } = bvh.leaves()[leaf];
                (first..first + count).any(|id| cube_t(ordered[id as usize], o, d, 0.0, far) < far)
            });
            assert_eq!(blocked, brute.is_some(), "{n} boxes, ray {r}: any hit");
        }
        bvh
    }

    #[test]
    fn the_walk_finds_exactly_the_hits_of_testing_every_primitive() {
        for n in [1u32, 3, 5, 17, 200, 2000] {
            let cubes: Vec<Cube> =
                (0..n).map(|i| Cube(Vec3A::new(hash(3 * i), hash(3 * i + 1), hash(3 * i + 2)) * 20.0 - 10.0)).collect();
            assert_walks_equal_brute_force(&cubes, Vec3A::ZERO, 15.0);
        }
    }

    #[test]
    fn a_tree_too_deep_for_the_fixed_stack_walks_with_a_heap_stack() {
        // Boxes at exponentially growing distances along x: each cluster is nearest to the
        // next box, so the binary tree is a chain.
        let cubes: Vec<Cube> = (0..200).map(|i| Cube(Vec3A::new(1.25f32.powi(i), 0.0, 0.0))).collect();
        let bvh = assert_walks_equal_brute_force(&cubes, Vec3A::new(3.0, 0.0, 0.0), 4.0);
        assert!(bvh.stack_need > STACK, "the tree is {} entries deep, within the fixed stack", bvh.stack_need);
    }
}
