//! Binned SAH build of the run's BVH2 (Wald 2007, "On fast construction of SAH-based bounding
//! volume hierarchies"): top down, each node's primitives binned on all three axes by their
//! centroid into [`BINS`] slabs, split where the surface area heuristic is least, with leaves of
//! up to [`MAX_LEAF_TRIANGLES`](super::bvh::MAX_LEAF_TRIANGLES) where a leaf costs no more than
//! the best split. Large subtrees are built as parallel tasks and large nodes binned on all
//! cores; the result is the same whatever the thread count (every task owns its range of
//! primitives and its own node list, and the lists are joined in a fixed order).
//!
//! The output is an obvhs [`Bvh2`] (children in adjacent slots, leaf ranges into
//! `primitive_indices`), so the packet kernel's collapse, the CPU reference and the CWBVH
//! conversion read it unchanged.

use glam::{Vec3A, Vec4};
use obvhs::aabb::Aabb;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::{Bvh2, DEFAULT_MAX_STACK_DEPTH};
use rayon::prelude::*;
use std::ops::Range;

/// Centroid slabs per axis of a large node; smaller nodes take fewer (see [`split`]), since
/// below a few hundred primitives the sweep over the slabs costs more than the binning.
const BINS: usize = 32;

/// Cost of visiting an inner node, in triangle tests (obvhs's leaf collapse uses the same
/// ratio in its medium preset).
const TRAVERSAL_COST: f32 = 3.0;

/// Subtrees of at least this many primitives on both sides of a split are built as separate
/// tasks.
const TASK_MIN: usize = 16 * 1024;

/// Nodes of at least this many primitives are binned in parallel chunks of this size.
const PARALLEL_BINNING: usize = 64 * 1024;

/// One primitive's box; `lo.w` carries its index's bits, `hi.w` is zero. Twice the centroid
/// is `lo + hi` (the w lane is never read).
#[derive(Clone, Copy, bytemuck::Zeroable)]
#[repr(C)]
struct Ref {
    lo: Vec4,
    hi: Vec4,
}

impl Ref {
    fn prim(&self) -> u32 {
        self.lo.w.to_bits()
    }

    fn centroid2(&self) -> Vec4 {
        self.lo + self.hi
    }
}

/// A box as two corners (w lanes ignored); empty when `lo > hi`.
#[derive(Clone, Copy)]
struct Bounds {
    lo: Vec4,
    hi: Vec4,
}

impl Bounds {
    const EMPTY: Bounds = Bounds { lo: Vec4::splat(f32::INFINITY), hi: Vec4::splat(f32::NEG_INFINITY) };

    #[inline(always)]
    fn grow(&mut self, lo: Vec4, hi: Vec4) {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
    }

    #[inline(always)]
    fn union(self, o: Bounds) -> Bounds {
        Bounds { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    /// Half the surface area (what the SAH compares); 0 for an empty box.
    fn half_area(&self) -> f32 {
        let d = (self.hi - self.lo).max(Vec4::ZERO);
        d.x * d.y + d.y * d.z + d.z * d.x
    }

    fn aabb(&self) -> Aabb {
        Aabb { min: Vec3A::from_vec4(self.lo), max: Vec3A::from_vec4(self.hi) }
    }
}

/// Maps twice a centroid to its slab on each axis of a node's centroid box.
#[derive(Clone, Copy)]
struct Slabs {
    origin: Vec4,
    scale: Vec4,
    /// The last slab's index, in every lane.
    last: Vec4,
}

impl Slabs {
    /// The slabs of centroid box `c` (twice the centroids); an axis the centroids do not
    /// spread over maps everything into slab 0 and so offers no split.
    fn new(c: &Bounds, bins: usize) -> Slabs {
        let extent = c.hi - c.lo;
        let scale =
            Vec4::select(extent.cmpgt(Vec4::ZERO), Vec4::splat(bins as f32 * (1.0 - 1e-6)) / extent, Vec4::ZERO);
        Slabs { origin: c.lo, scale, last: Vec4::splat((bins - 1) as f32) }
    }

    /// The slab of centroid `c` on each axis (lanes x, y, z; w is meaningless).
    #[inline(always)]
    fn slabs(&self, c: Vec4) -> [u32; 4] {
        // Clamped in floats (a rounding below the box gives slab 0), so the conversion is a
        // plain truncation.
        let f = ((c - self.origin) * self.scale).max(Vec4::ZERO).min(self.last);
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: SSE2 is part of the x86-64 baseline.
            bytemuck::cast(unsafe { std::arch::x86_64::_mm_cvttps_epi32(f.into()) })
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            f.to_array().map(|x| x as u32)
        }
    }
}

/// Per axis and slab: the union of the boxes whose centroids fall in it, and their count.
#[derive(Clone)]
struct Bins<const B: usize> {
    bounds: [[Bounds; B]; 3],
    count: [[u32; B]; 3],
}

/// A split: on `axis`, slabs `at..` to the right; both sides' boxes and Σ area × count.
struct Choice {
    axis: usize,
    at: usize,
    cost: f32,
    left: Bounds,
    right: Bounds,
}

impl<const B: usize> Bins<B> {
    fn new() -> Bins<B> {
        Bins { bounds: [[Bounds::EMPTY; B]; 3], count: [[0; B]; 3] }
    }

    /// Bins `refs` on every axis of `s` (which has `B` slabs). With more than 8 slabs,
    /// alternate primitives go to two sets of bins, merged at the end: neighbours in a mesh
    /// tend to share slabs, and one set would chain every update on the last one's store.
    fn add(mut self, refs: &[Ref], s: &Slabs) -> Bins<B> {
        if B <= 8 {
            for r in refs {
                self.put(r, s);
            }
            return self;
        }
        let mut other = Bins::new();
        let mut pairs = refs.chunks_exact(2);
        for p in &mut pairs {
            self.put(&p[0], s);
            other.put(&p[1], s);
        }
        for r in pairs.remainder() {
            self.put(r, s);
        }
        self.merge(other)
    }

    #[inline(always)]
    fn put(&mut self, r: &Ref, s: &Slabs) {
        let b = s.slabs(r.centroid2());
        for axis in 0..3 {
            let b = b[axis] as usize;
            self.bounds[axis][b].grow(r.lo, r.hi);
            self.count[axis][b] += 1;
        }
    }

    fn merge(mut self, o: Bins<B>) -> Bins<B> {
        for axis in 0..3 {
            for b in 0..B {
                self.bounds[axis][b] = self.bounds[axis][b].union(o.bounds[axis][b]);
                self.count[axis][b] += o.count[axis][b];
            }
        }
        self
    }

    /// The least-cost split; `None` when no axis splits the primitives into two non-empty
    /// sides.
    fn best(&self) -> Option<Choice> {
        let mut best: Option<(usize, usize, f32)> = None;
        for axis in 0..3 {
            let (bounds, count) = (&self.bounds[axis], &self.count[axis]);
            // right[b]: slabs b.. as one side, their area × count and their count.
            let mut right = [(0.0f32, 0u32); B];
            let (mut acc, mut n) = (Bounds::EMPTY, 0u32);
            for b in (1..B).rev() {
                acc = acc.union(bounds[b]);
                n += count[b];
                right[b] = (acc.half_area() * n as f32, n);
            }
            let (mut acc, mut n) = (Bounds::EMPTY, 0u32);
            for b in 1..B {
                acc = acc.union(bounds[b - 1]);
                n += count[b - 1];
                let cost = acc.half_area() * n as f32 + right[b].0;
                if n > 0 && right[b].1 > 0 && best.is_none_or(|(_, _, c)| cost < c) {
                    best = Some((axis, b, cost));
                }
            }
        }
        let (axis, at, cost) = best?;
        let side = |r: Range<usize>| self.bounds[axis][r].iter().fold(Bounds::EMPTY, |a, &b| a.union(b));
        Some(Choice { axis, at, cost, left: side(0..at), right: side(at..B) })
    }
}

/// Builds the BVH2 of `count` primitives whose boxes `bounds_of` gives (by scene index), and
/// returns it with its depth (the deepest leaf's level, the root's being 0; `Bvh2::max_depth`,
/// obvhs's stack size, is set above it). `max_leaf` is
/// the most primitives in one leaf. Needs at least one primitive.
pub fn build(count: usize, bounds_of: impl Fn(usize) -> Aabb + Sync, max_leaf: u32) -> (Bvh2, usize) {
    let mut refs: Vec<Ref> = Vec::with_capacity(count);
    (0..count)
        .into_par_iter()
        .map(|i| {
            let b = bounds_of(i);
            Ref { lo: b.min.extend(f32::from_bits(i as u32)), hi: b.max.extend(0.0) }
        })
        .collect_into_vec(&mut refs);
    let bounds = enclose(&refs, corners);
    let mut primitive_indices = vec![0u32; count];
    let (top, depth) = top(&mut refs, &mut primitive_indices, 0, bounds, max_leaf.max(1) as usize);
    // The boxes are done with before the node list is laid out.
    drop(refs);
    // obvhs sizes its traversal stacks from `max_depth`: deeper than the tree.
    let max_depth = DEFAULT_MAX_STACK_DEPTH.max(depth + 1);
    (Bvh2 { nodes: flatten(top), primitive_indices, max_depth, ..Default::default() }, depth)
}

/// The box holding `of` (a box's corners) of every primitive, on all cores when they are
/// many.
fn enclose(refs: &[Ref], of: impl Fn(&Ref) -> (Vec4, Vec4) + Sync) -> Bounds {
    let serial = |refs: &[Ref]| {
        refs.iter().fold(Bounds::EMPTY, |mut a, r| {
            let (lo, hi) = of(r);
            a.grow(lo, hi);
            a
        })
    };
    if refs.len() >= 2 * PARALLEL_BINNING {
        refs.par_chunks(PARALLEL_BINNING).map(serial).reduce(|| Bounds::EMPTY, Bounds::union)
    } else {
        serial(refs)
    }
}

/// A primitive's box.
fn corners(r: &Ref) -> (Vec4, Vec4) {
    (r.lo, r.hi)
}

/// A primitive's centroid (twice it) as a point box.
fn centroid(r: &Ref) -> (Vec4, Vec4) {
    let c = r.centroid2();
    (c, c)
}

/// How a node ends: a leaf, or a split after the first `n_left` primitives, which the split
/// has reordered to come first.
enum Split {
    Leaf,
    At { left: Bounds, right: Bounds, n_left: usize },
}

/// Decides the node of primitives `refs` with box `bounds`; when it splits, reorders them in
/// place, the left side's first.
fn split(refs: &mut [Ref], bounds: &Bounds, max_leaf: usize) -> Split {
    let n = refs.len();
    if n == 1 {
        return Split::Leaf;
    }
    let c = enclose(refs, centroid);
    let (best, slabs) = match n {
        ..=16 => binned::<4>(refs, &c),
        ..=128 => binned::<8>(refs, &c),
        ..=1024 => binned::<16>(refs, &c),
        _ => binned::<BINS>(refs, &c),
    };
    let area = bounds.half_area();
    match best {
        Some(b) if n <= max_leaf && n as f32 * area <= TRAVERSAL_COST * area + b.cost => Split::Leaf,
        Some(Choice { axis, at, left, right, .. }) => {
            let n_left = partition(refs, |r| slabs.slabs(r.centroid2())[axis] < at as u32);
            Split::At { left, right, n_left }
        }
        // Every centroid in one slab on every axis: coincident centroids.
        None if n <= max_leaf => Split::Leaf,
        None => {
            let n_left = n / 2;
            Split::At { left: enclose(&refs[..n_left], corners), right: enclose(&refs[n_left..], corners), n_left }
        }
    }
}

/// The least-cost split of `refs`, whose centroids span `c`, over `B` slabs per axis; and the
/// slabs.
fn binned<const B: usize>(refs: &[Ref], c: &Bounds) -> (Option<Choice>, Slabs) {
    let slabs = Slabs::new(c, B);
    let bins = if refs.len() >= 2 * PARALLEL_BINNING {
        refs.par_chunks(PARALLEL_BINNING).map(|c| Bins::<B>::new().add(c, &slabs)).reduce(Bins::new, Bins::merge)
    } else {
        Bins::<B>::new().add(refs, &slabs)
    };
    (bins.best(), slabs)
}

/// Reorders `refs` in place with those `left` accepts first (in order) and the others after;
/// returns the number on the left. Branch-free: every primitive is swapped with the first
/// one not on the left, and only whether the left side grows depends on the test, so that a
/// split the branch predictor cannot guess costs nothing extra.
fn partition(refs: &mut [Ref], left: impl Fn(&Ref) -> bool) -> usize {
    let mut l = 0;
    for i in 0..refs.len() {
        // refs[..l] are on the left, refs[l..i] on the right.
        let go_left = left(&refs[i]) as usize;
        refs.swap(l, i);
        l += go_left;
    }
    l
}

/// The top of the tree, built as parallel tasks: inner nodes down to the blocks of nodes
/// each built on one thread.
enum Top {
    Inner {
        bounds: Bounds,
        kids: Box<[Top; 2]>,
    },
    /// A subtree's nodes, root first, inner nodes' child indices relative to the block, leaf
    /// ranges absolute.
    Block(Vec<Bvh2Node>),
}

/// Builds the subtree of the primitives in `refs` (`prims` their slots in
/// `primitive_indices`, which start at `first`); returns it with its depth.
fn top(refs: &mut [Ref], prims: &mut [u32], first: usize, bounds: Bounds, max_leaf: usize) -> (Top, usize) {
    let (n_left, left, right) = match split(refs, &bounds, max_leaf) {
        Split::At { left, right, n_left } if n_left.min(refs.len() - n_left) >= TASK_MIN => (n_left, left, right),
        root => {
            let (nodes, depth) = serial(refs, prims, first, bounds, root, max_leaf);
            return (Top::Block(nodes), depth);
        }
    };
    let (lr, rr) = refs.split_at_mut(n_left);
    let (lp, rp) = prims.split_at_mut(n_left);
    let ((l, dl), (r, dr)) =
        rayon::join(|| top(lr, lp, first, left, max_leaf), || top(rr, rp, first + n_left, right, max_leaf));
    (Top::Inner { bounds, kids: Box::new([l, r]) }, 1 + dl.max(dr))
}

/// Lays `top` out as one node list: the root at 0, every inner node's children side by side
/// after it, each block's nodes past its root in one run (copied on all cores).
fn flatten(top: Top) -> Vec<Bvh2Node> {
    /// A block's root goes to `slot`; its other nodes to `base..`, shifted by `base − 1`.
    fn place<'a>(
        t: &'a Top,
        slot: usize,
        next: &mut usize,
        singles: &mut Vec<(usize, Bvh2Node)>,
        runs: &mut Vec<(usize, &'a [Bvh2Node])>,
    ) {
        match t {
            Top::Inner { bounds, kids } => {
                let pair = *next;
                *next += 2;
                singles.push((slot, Bvh2Node::new(bounds.aabb(), 0, pair as u32)));
                place(&kids[0], pair, next, singles, runs);
                place(&kids[1], pair + 1, next, singles, runs);
            }
            Top::Block(nodes) => {
                let base = *next;
                *next += nodes.len() - 1;
                singles.push((slot, moved(&nodes[0], base as u32 - 1)));
                runs.push((base, &nodes[1..]));
            }
        }
    }
    let (mut next, mut singles, mut runs) = (1, Vec::new(), Vec::new());
    place(&top, 0, &mut next, &mut singles, &mut runs);
    let mut nodes: Vec<Bvh2Node> = bytemuck::zeroed_vec(next);
    for (slot, n) in singles {
        nodes[slot] = n;
    }
    // The runs come in increasing `base` order and do not overlap.
    let (mut jobs, mut rest, mut at) = (Vec::with_capacity(runs.len()), &mut nodes[..], 0);
    for (base, run) in runs {
        let (_, tail) = std::mem::take(&mut rest).split_at_mut(base - at);
        let (to, tail) = tail.split_at_mut(run.len());
        jobs.push((to, run, base as u32 - 1));
        (rest, at) = (tail, base + run.len());
    }
    jobs.into_par_iter().for_each(|(to, run, shift)| {
        for (d, n) in to.iter_mut().zip(run) {
            *d = moved(n, shift);
        }
    });
    nodes
}

/// Node `n` of a block whose local index j lands at j + `shift`.
fn moved(n: &Bvh2Node, shift: u32) -> Bvh2Node {
    if n.is_leaf() {
        *n
    } else {
        Bvh2Node::new(*n.aabb(), 0, n.first_index + shift)
    }
}

/// [`top`] on this thread, from an explicit stack (a degenerate scene can make the tree as
/// deep as it has primitives); `root` is the split already decided for `bounds`. Returns the
/// block and its depth.
fn serial(
    refs: &mut [Ref],
    prims: &mut [u32],
    first: usize,
    bounds: Bounds,
    root: Split,
    max_leaf: usize,
) -> (Vec<Bvh2Node>, usize) {
    // A leaf holds at least one primitive, so a block has fewer than 2 · n nodes; most
    // leaves hold more than one, and what is reserved and never touched costs no memory.
    let mut nodes = Vec::with_capacity(2 * refs.len());
    nodes.push(Bvh2Node::new(bounds.aabb(), 0, 0));
    // (slot, start, end, box, level).
    let mut stack = vec![(0usize, 0usize, refs.len(), bounds, 0usize)];
    let mut root = Some(root);
    let mut depth = 0;
    while let Some((slot, start, end, bounds, level)) = stack.pop() {
        depth = depth.max(level);
        let range = &mut refs[start..end];
        let decided = match root.take() {
            Some(s) => s,
            None => split(range, &bounds, max_leaf),
        };
        match decided {
            Split::Leaf => {
                for (p, r) in prims[start..end].iter_mut().zip(range.iter()) {
                    *p = r.prim();
                }
                nodes[slot] = Bvh2Node::new(bounds.aabb(), (end - start) as u32, (first + start) as u32);
            }
            Split::At { left, right, n_left } => {
                let child = nodes.len();
                nodes[slot] = Bvh2Node::new(bounds.aabb(), 0, child as u32);
                nodes.push(Bvh2Node::new(left.aabb(), 0, 0));
                nodes.push(Bvh2Node::new(right.aabb(), 0, 0));
                stack.push((child + 1, start + n_left, end, right, level + 1));
                stack.push((child, start, start + n_left, left, level + 1));
            }
        }
    }
    (nodes, depth)
}
