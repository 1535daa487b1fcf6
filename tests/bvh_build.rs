//! The binned SAH builder (src/accel/sah.rs): every tree it makes is a valid BVH2 (each
//! primitive in exactly one leaf, every box holding what is under it, every node reachable),
//! the same tree whatever the thread count, sound on degenerate input, and no worse by the
//! surface area heuristic than obvhs's PLOC with reinsertion.

mod common;

use common::shipped;
use glam::Vec3A;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::triangle::Triangle;
use rangesim::accel::sah;
use rangesim::cpu::rng::{rng_key, rng_uniform};

/// Leaves of at most this many primitives, as the run's build asks.
const MAX_LEAF: u32 = 4;

/// `n` random triangles in a 10 m cube, sizes from 1 cm to 2 m (as the traversal tests' soup).
fn soup(n: usize, seed: u32) -> Vec<Triangle> {
    let key = rng_key(seed, 0, 0, 0);
    let mut i = 0;
    let mut next = || {
        i += 1;
        rng_uniform(key, i)
    };
    let v = |lo: f32, hi: f32, next: &mut dyn FnMut() -> f32| {
        Vec3A::new(next(), next(), next()) * (hi - lo) + Vec3A::splat(lo)
    };
    (0..n)
        .map(|_| {
            let c = v(-5.0, 5.0, &mut next);
            let s = 0.01 + 2.0 * next().powi(3);
            Triangle { v0: c + v(-s, s, &mut next), v1: c + v(-s, s, &mut next), v2: c + v(-s, s, &mut next) }
        })
        .collect()
}

/// The binned tree of `tris`, validated, and its depth (which must be the one the builder
/// reports).
fn build(tris: &[Triangle]) -> (Bvh2, usize) {
    let (bvh, depth) = sah::build(tris.len(), |i| tris[i].aabb(), MAX_LEAF);
    assert_eq!(validate(&bvh, tris), depth, "{} triangles: the depth the builder reports", tris.len());
    (bvh, depth)
}

fn contains(outer: &Aabb, inner: &Aabb) -> bool {
    outer.min.cmple(inner.min).all() && outer.max.cmpge(inner.max).all()
}

/// Checks `bvh` over `tris` and returns its depth.
fn validate(bvh: &Bvh2, tris: &[Triangle]) -> usize {
    let mut seen = vec![0u32; tris.len()];
    let mut reached = vec![false; bvh.nodes.len()];
    let mut stack = vec![(0usize, 0usize)];
    let mut depth = 0;
    while let Some((i, d)) = stack.pop() {
        assert!(!reached[i], "node {i} reached twice");
        reached[i] = true;
        depth = depth.max(d);
        let n = &bvh.nodes[i];
        if n.is_leaf() {
            assert!(n.prim_count <= MAX_LEAF, "leaf {i} holds {} primitives", n.prim_count);
            for k in n.first_index..n.first_index + n.prim_count {
                let p = bvh.primitive_indices[k as usize] as usize;
                seen[p] += 1;
                assert!(contains(&n.aabb, &tris[p].aabb()), "leaf {i} does not hold triangle {p}'s box");
            }
        } else {
            let c = n.first_index as usize;
            assert!(c > i && c + 1 < bvh.nodes.len(), "node {i}: children at {c} out of order or range");
            for k in [c, c + 1] {
                assert!(contains(&n.aabb, &bvh.nodes[k].aabb), "node {i} does not hold child {k}");
                stack.push((k, d + 1));
            }
        }
    }
    assert!(seen.iter().all(|&s| s == 1), "every triangle in exactly one leaf");
    assert!(reached.iter().all(|&r| r), "every node reachable from the root");
    depth
}

/// Σ over nodes of area × cost (3 per inner node, 1 per triangle), over the root's area.
fn sah_cost(bvh: &Bvh2) -> f64 {
    let area = |n: &obvhs::bvh2::node::Bvh2Node| n.aabb.half_area() as f64;
    let total: f64 =
        bvh.nodes.iter().map(|n| if n.is_leaf() { area(n) * n.prim_count as f64 } else { 3.0 * area(n) }).sum();
    total / area(&bvh.nodes[0])
}

#[test]
fn binned_sah_tree_is_valid_on_soups_and_a_single_triangle() {
    for (n, seed) in [(1, 1), (2, 2), (5, 3), (3000, 4), (40_000, 5)] {
        let tris = soup(n, seed);
        let (_, depth) = build(&tris);
        assert!(n < 1000 || depth < 64, "{n} triangles: depth {depth}");
    }
}

/// 150,000 triangles split into tasks of 16 Ki and bin in chunks of 64 Ki: a pool of one thread
/// and a pool of four make byte-identical trees.
#[test]
fn binned_sah_tree_is_the_same_on_any_thread_count() {
    let tris = soup(150_000, 6);
    let on = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        pool.install(|| build(&tris).0)
    };
    let (one, four) = (on(1), on(4));
    assert_eq!(bytemuck::cast_slice::<_, u8>(&one.nodes), bytemuck::cast_slice::<_, u8>(&four.nodes));
    assert_eq!(one.primitive_indices, four.primitive_indices);
}

/// Coincident triangles (no centroid spread: split by count), and 3000 triangles whose sizes
/// and places grow geometrically (by 2 % each, over 25 orders of magnitude: most slabs of a
/// node are empty and one holds nearly everything), which must still make a shallow tree.
#[test]
fn binned_sah_tree_is_valid_on_degenerate_input() {
    let t = Triangle { v0: Vec3A::ZERO, v1: Vec3A::X, v2: Vec3A::Y };
    let same = vec![t; 1000];
    let (_, depth) = build(&same);
    assert!(depth <= 10, "1000 coincident triangles split by count: depth {depth}");

    let grow: Vec<Triangle> = (0..3000)
        .map(|k| {
            let s = 1.02f32.powi(k);
            Triangle { v0: Vec3A::splat(s), v1: Vec3A::new(2.0 * s, s, s), v2: Vec3A::new(s, 2.0 * s, s) }
        })
        .collect();
    let (_, depth) = build(&grow);
    assert!(depth < 64, "3000 geometrically growing triangles: depth {depth}");
}

/// On the shipped room, the binned tree's SAH cost is no higher than that of obvhs's PLOC with
/// reinsertion and the same leaf limit (the builder the run used before).
#[test]
fn binned_sah_cost_is_no_worse_than_ploc_on_the_room() {
    let scene = shipped("room.toml");
    let tris: Vec<Triangle> =
        scene.triangles.iter().map(|t| Triangle { v0: t[0].into(), v1: t[1].into(), v2: t[2].into() }).collect();
    let (binned, _) = build(&tris);
    let boxes: Vec<Aabb> = tris.iter().map(Triangle::aabb).collect();
    let mut params = obvhs::BvhBuildParams::medium_build();
    params.max_prims_per_leaf = MAX_LEAF;
    let mut core = std::time::Duration::ZERO;
    let ploc = obvhs::bvh2::builder::build_bvh2(&boxes, params, &mut core);
    let (ours, theirs) = (sah_cost(&binned), sah_cost(&ploc));
    assert!(ours <= theirs, "binned SAH cost {ours:.2} against PLOC's {theirs:.2}");
}
