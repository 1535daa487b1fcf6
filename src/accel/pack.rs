//! Packs the scene for the WGSL traversal: the obvhs compressed wide BVH (CWBVH: 80-byte nodes
//! of eight child boxes quantised to 8 bits against the node's box, children stored in an order
//! per ray octant; Ylitie, Karras and Laine 2017), converted from the run's BVH2, and full-f32
//! triangles in its leaf order. Built once per run.

use obvhs::aabb::Aabb;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::cwbvh::CwBvh;

use crate::accel::bvh::padded_box;
use crate::accel::instances::{Part, Tlas};
use crate::accel::Accel;
use crate::error::{Error, Result};
use crate::layout::GpuTriangle;
use crate::scene::Scene;

/// Traversal stack entries in the WGSL core (`STACK_SIZE` in `shaders/traverse.wgsl`):
/// one node group per level of the wide tree.
pub const STACK_SIZE: usize = 32;

/// Most triangles in one CWBVH leaf (the node format's limit).
const CWBVH_LEAF_TRIANGLES: u32 = 3;

/// The packed scene: what the GPU traversal reads.
#[derive(Debug, Clone)]
pub struct PackedBvh {
    /// CWBVH nodes, obvhs's byte layout; index 0 is the root.
    pub nodes: Vec<CwBvhNode>,
    /// Triangles in leaf order.
    pub triangles: Vec<GpuTriangle>,
    /// Deepest node level of the wide tree (root = 0).
    pub depth: usize,
}

/// Packs `accel` with per-triangle materials and objects from `scene` (same triangle order).
pub fn pack(accel: &Accel, material: &[u32], object: &[u32]) -> Result<PackedBvh> {
    pack_with(accel, material, object, None)
}

/// Packs one part of a two-level scene: its triangles report the part's `prims`.
pub fn pack_part(part: &Part) -> Result<PackedBvh> {
    pack_with(&part.accel, &part.material, &part.object, Some(&part.prims))
}

/// Packs several trees into one node and one triangle buffer, each tree's indices offset by
/// the ones before it; returns the root node of each.
pub fn concat(trees: &[PackedBvh]) -> (PackedBvh, Vec<u32>) {
    let mut out = PackedBvh { nodes: Vec::new(), triangles: Vec::new(), depth: 0 };
    let mut roots = Vec::with_capacity(trees.len());
    for t in trees {
        let (node_base, tri_base) = (out.nodes.len() as u32, out.triangles.len() as u32);
        roots.push(node_base);
        out.nodes.extend(t.nodes.iter().map(|n| CwBvhNode {
            child_base_idx: n.child_base_idx + node_base,
            primitive_base_idx: n.primitive_base_idx + tri_base,
            ..*n
        }));
        out.triangles.extend_from_slice(&t.triangles);
        out.depth = out.depth.max(t.depth);
    }
    (out, roots)
}

fn pack_with(accel: &Accel, material: &[u32], object: &[u32], prims: Option<&[u32]>) -> Result<PackedBvh> {
    let cwbvh = bvh2_to_cwbvh(&single_triangle_leaves(accel), CWBVH_LEAF_TRIANGLES, true, false);
    let depth = depth(&cwbvh);
    if depth >= STACK_SIZE {
        return Err(Error::Limit(format!(
            "wide BVH depth {depth} exceeds the GPU traversal stack ({STACK_SIZE} levels)"
        )));
    }
    let triangles = cwbvh
        .primitive_indices
        .iter()
        .map(|&p| {
            let t = &accel.triangles[p as usize];
            GpuTriangle {
                v0: t[0].into(),
                material: material.get(p as usize).copied().unwrap_or(0),
                v1: t[1].into(),
                object: object.get(p as usize).copied().unwrap_or(0),
                v2: t[2].into(),
                prim: prims.map_or(p, |v| v[p as usize]),
            }
        })
        .collect();
    Ok(PackedBvh { nodes: cwbvh.nodes, triangles, depth })
}

/// A frame's top-level tree for the WGSL traversal: the BVH2 over the instances' swept boxes
/// converted to a wide tree like the meshes' (so a step tests eight boxes), with one instance
/// per leaf.
#[derive(Debug, Clone)]
pub struct PackedTlas {
    /// CWBVH nodes, child indices from 0 (offset where the tree is stored).
    pub nodes: Vec<CwBvhNode>,
    /// Per leaf slot (a leaf's `primitive_base_idx` onwards): the instance's scene index.
    pub order: Vec<u32>,
    /// Deepest node level (root = 0).
    pub depth: usize,
}

/// Packs the top-level tree of `tlas`.
pub fn pack_tlas(tlas: &Tlas) -> PackedTlas {
    let cwbvh = bvh2_to_cwbvh(&tlas.bvh2, 1, true, false);
    let depth = depth(&cwbvh);
    PackedTlas { nodes: cwbvh.nodes, order: cwbvh.primitive_indices, depth }
}

/// Fails when a two-level walk could overflow the WGSL traversal's one stack: it holds a
/// top-level path (a group per level of a tree `tlas_depth` deep, and the group left at an
/// instance's entry) under the instance's own (a mesh tree `mesh_depth` deep).
pub fn check_stack(tlas_depth: usize, mesh_depth: usize) -> Result<()> {
    if tlas_depth + 1 + mesh_depth > STACK_SIZE {
        return Err(Error::Limit(format!(
            "a top-level tree {tlas_depth} levels deep over meshes {mesh_depth} deep: the GPU traversal \
             stack holds {STACK_SIZE} levels"
        )));
    }
    Ok(())
}

/// The run's BVH2 with every leaf of several triangles split into a balanced subtree of
/// one-triangle leaves, as the CWBVH conversion needs: its cost model then regroups triangles
/// into leaves of up to three. Boxes are the build's padded triangle boxes.
fn single_triangle_leaves(accel: &Accel) -> Bvh2 {
    let src = &accel.bvh2;
    let mut nodes = src.nodes.clone();
    let mut split: Vec<usize> = (0..nodes.len()).filter(|&i| nodes[i].prim_count > 1).collect();
    while let Some(i) = split.pop() {
        let (first, count) = (nodes[i].first_index, nodes[i].prim_count);
        let children = nodes.len() as u32;
        let half = count / 2;
        for (f, c) in [(first, half), (first + half, count - half)] {
            let aabb = (f..f + c).fold(Aabb::empty(), |b, k| {
                b.union(&padded_box(&accel.triangles[src.primitive_indices[k as usize] as usize]))
            });
            nodes.push(Bvh2Node::new(aabb, c, f));
            if c > 1 {
                split.push(nodes.len() - 1);
            }
        }
        nodes[i] = Bvh2Node::new(*nodes[i].aabb(), 0, children);
    }
    Bvh2 {
        nodes,
        primitive_indices: src.primitive_indices.clone(),
        uses_spatial_splits: src.uses_spatial_splits,
        ..Default::default()
    }
}

/// Deepest node level of a CWBVH (iterative).
fn depth(cwbvh: &CwBvh) -> usize {
    let mut max = 0;
    let mut stack = vec![(0usize, 0usize)];
    while let Some((i, d)) = stack.pop() {
        let Some(n) = cwbvh.nodes.get(i) else { continue };
        max = max.max(d);
        for c in (0..8).filter(|&c| !n.is_leaf(c)) {
            stack.push((n.child_node_index(c) as usize, d + 1));
        }
    }
    max
}

/// Packs a whole scene (convenience for sensors and tests).
pub fn pack_scene(accel: &Accel, scene: &Scene) -> Result<PackedBvh> {
    pack(accel, &scene.material, &scene.object)
}
