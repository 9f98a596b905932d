//! The bounding volume hierarchy of a scene's or a mesh's primitives: eight children per node
//! with full-precision bounds in structure-of-arrays form, so that one slab test decides all
//! eight children of a node (in AVX where the CPU has it, else in two SSE halves with
//! bit-identical results: [`slab`]). obvhs builds the binary tree (PLOC with reinsertion);
//! this module collapses it to eight-wide nodes and walks it.
//!
//! Leaves hold runs of the primitives in the tree's order, which the caller stores its
//! primitives in, and are tested through a closure returning the hit distance; the walk only
//! decides which runs a ray reaches, so hits are exactly those of testing every primitive.

#[allow(unsafe_code)]
mod slab;

pub(crate) use slab::inverse;

use glam::Vec3A;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::{Boundable, BvhBuildParams};
use slab::{Boxes, Isa, Slab, Walk};
use std::time::Duration;

/// A child slot: an inner node's index, a leaf (flag and index into [`Bvh::leaves`]) or
/// nothing.
const LEAF: u32 = 1 << 31;
const EMPTY: u32 = u32::MAX;
/// Children per node.
const WIDTH: usize = 8;
/// Most primitives per leaf: obvhs's collapse is asked for this many at most (a caller may
/// test a leaf's primitives four at a time).
pub const MAX_LEAF: u32 = 4;
/// Stack entries of a walk on the thread's stack: a node leaves at most seven siblings behind
/// per level, so trees up to 9 levels below the root fit (over four million random boxes,
/// 1.4 million leaves, the tree has 8); deeper ones walk with a stack on the heap.
const STACK: usize = 64;

/// Eight children's bounds (lane k: child k) and slots.
#[derive(Clone, Copy, Debug)]
struct Node {
    boxes: Boxes,
    child: [u32; WIDTH],
    /// Bit k: child k exists.
    used: u32,
}

/// An eight-wide BVH; see the module comment.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    leaves: Vec<Leaf>,
    /// Most stack entries a walk can need (7 per level below the root, plus the root).
    stack_need: usize,
    /// The instruction set of the walks, detected when the tree is built.
    isa: Isa,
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
        let mut nodes = Vec::with_capacity(bvh2.nodes.len() / 6 + 1);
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
        let stack_need = (WIDTH - 1) * depth(&nodes, 0) + 1;
        (Self { nodes, leaves, stack_need, isa: Isa::detect() }, bvh2.primitive_indices)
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
        self.isa.run(o, d, Closest { bvh: self, tmin, tmax, leaf })
    }

    /// Whether a primitive blocks `o + t·d` in (tmin, tmax): `leaf(index, tmax)` says whether
    /// one of leaf `index`'s does. Stops at the first blocker. The leaves `skip` (indices, or
    /// `u32::MAX` for none) are taken to block nothing and are not tested.
    #[inline(always)]
    pub fn any_leaves(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        skip: [u32; 2],
        leaf: impl FnMut(usize, f32) -> bool,
    ) -> bool {
        // As slots: a leaf index with the flag (`u32::MAX`, no leaf, stays EMPTY).
        let skip = skip.map(|l| l | LEAF);
        self.isa.run(o, d, Any { bvh: self, tmin, tmax, skip, leaf })
    }
}

/// The closest-hit walk of [`Bvh::closest_leaves`].
struct Closest<'a, F> {
    bvh: &'a Bvh,
    tmin: f32,
    tmax: f32,
    leaf: F,
}

impl<F: FnMut(usize, f32) -> Option<(f32, u32)>> Walk for Closest<'_, F> {
    type Out = Option<(f32, u32)>;

    #[inline(always)]
    fn run<S: Slab>(self, ray: &S) -> Self::Out {
        let Self { bvh, tmin, tmax, mut leaf } = self;
        // Entries: a node and the ray's entry distance into its box; entry 0 is the root.
        let root = (0u32, f32::NEG_INFINITY);
        let (mut fixed, mut heap) = ([root; STACK], Vec::new());
        let stack = if bvh.stack_need <= STACK {
            &mut fixed[..]
        } else {
            heap.resize(bvh.stack_need, root);
            &mut heap[..]
        };
        let mut best = (tmax, EMPTY);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (index, near) = stack[sp];
            if near >= best.0 {
                continue;
            }
            let node = &bvh.nodes[index as usize];
            let (near, mask) = ray.enter(&node.boxes, tmin, best.0);
            let mut mask = mask & node.used;
            // Inner children go on the stack farthest first, so that the nearest is walked
            // next and the rest can be skipped once a hit lies before them.
            let mut inner = [(0u32, 0f32); WIDTH];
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
}

/// The any-hit walk of [`Bvh::any_leaves`].
struct Any<'a, F> {
    bvh: &'a Bvh,
    tmin: f32,
    tmax: f32,
    /// Slots of leaves not to test.
    skip: [u32; 2],
    leaf: F,
}

impl<F: FnMut(usize, f32) -> bool> Walk for Any<'_, F> {
    type Out = bool;

    #[inline(always)]
    fn run<S: Slab>(self, ray: &S) -> bool {
        let Self { bvh, tmin, tmax, skip, mut leaf } = self;
        // Entries: nodes; entry 0 is the root.
        let (mut fixed, mut heap) = ([0u32; STACK], Vec::new());
        let stack = if bvh.stack_need <= STACK {
            &mut fixed[..]
        } else {
            heap.resize(bvh.stack_need, 0);
            &mut heap[..]
        };
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let node = &bvh.nodes[stack[sp] as usize];
            let (_, mask) = ray.enter(&node.boxes, tmin, tmax);
            let mut mask = mask & node.used;
            while mask != 0 {
                let k = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let slot = node.child[k];
                if slot & LEAF != 0 {
                    if slot != skip[0] && slot != skip[1] && leaf((slot & !LEAF) as usize, tmax) {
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

/// Levels of the eight-wide tree below node `n` (0 for a node of leaves).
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
    Node { boxes: Boxes::default(), child: [EMPTY; WIDTH], used: 0 }
}

fn set_child(node: &mut Node, k: usize, b: &Aabb, slot: u32) {
    for a in 0..3 {
        node.boxes.min[a].0[k] = b.min[a];
        node.boxes.max[a].0[k] = b.max[a];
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

/// Makes the eight-wide node standing for binary inner node `n` (and, recursively, its
/// descendants) at the end of `nodes`; returns its index. Its children are found by opening
/// the largest (by surface area) inner node among them until there are eight.
fn collapse(bvh2: &Bvh2, n: usize, nodes: &mut Vec<Node>, leaves: &mut Vec<Leaf>) -> u32 {
    let first = bvh2.nodes[n].first_index as usize;
    let mut kids = vec![first, first + 1];
    while kids.len() < WIDTH {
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
    /// of half-size `spread` around `centre`, some along an axis or in a coordinate plane;
    /// with this CPU's instruction set and with the SSE halves.
    fn assert_walks_equal_brute_force(cubes: &[Cube], centre: Vec3A, spread: f32) -> Bvh {
        let (bvh, order) = Bvh::build(cubes);
        if !bvh.isa.is_avx() {
            eprintln!("no AVX on this CPU: the walks are tested with the SSE halves only");
        }
        assert_walks_of_equal_brute_force(&Bvh { isa: Isa::HALVES, ..bvh.clone() }, &order, cubes, centre, spread);
        assert_walks_of_equal_brute_force(&bvh, &order, cubes, centre, spread);
        bvh
    }

    fn assert_walks_of_equal_brute_force(bvh: &Bvh, order: &[u32], cubes: &[Cube], centre: Vec3A, spread: f32) {
        let n = cubes.len();
        let ordered: Vec<&Cube> = order.iter().map(|&i| &cubes[i as usize]).collect();
        let mut sorted = order.to_vec();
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
            let blocked = bvh.any_leaves(o, d, 0.0, tmax, [u32::MAX; 2], |leaf, far| {
                let Leaf { first, count } = bvh.leaves()[leaf];
                (first..first + count).any(|id| cube_t(ordered[id as usize], o, d, 0.0, far) < far)
            });
            assert_eq!(blocked, brute.is_some(), "{n} boxes, ray {r}: any hit");
        }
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
        let cubes: Vec<Cube> = (0..400).map(|i| Cube(Vec3A::new(1.2f32.powi(i), 0.0, 0.0))).collect();
        let bvh = assert_walks_equal_brute_force(&cubes, Vec3A::new(3.0, 0.0, 0.0), 4.0);
        assert!(bvh.stack_need > STACK, "the tree is {} entries deep, within the fixed stack", bvh.stack_need);
    }
}
