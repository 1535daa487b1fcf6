//! Packs the obvhs BVH2 into the GPU byte layout: two-child nodes and full-f32 triangles in
//! leaf order, built once per run.

use crate::accel::Accel;
use crate::error::{Error, Result};
use crate::gpu::layout::{GpuBvhNode, GpuTriangle};
use crate::scene::Scene;

/// Traversal stack entries in the WGSL core (`STACK_SIZE` in `shaders/shared/traverse.wgsl`).
pub const STACK_SIZE: usize = 64;

/// The packed scene: what the GPU traversal reads.
#[derive(Debug, Clone)]
pub struct PackedBvh {
    /// Nodes; index 0 is the root.
    pub nodes: Vec<GpuBvhNode>,
    /// Triangles in leaf order.
    pub triangles: Vec<GpuTriangle>,
}

/// Packs `accel` with per-triangle materials and objects from `scene` (same triangle order).
pub fn pack(accel: &Accel, material: &[u32], object: &[u32]) -> Result<PackedBvh> {
    if accel.stats.max_depth >= STACK_SIZE {
        return Err(Error::Limit(format!(
            "BVH depth {} exceeds the GPU traversal stack ({STACK_SIZE})",
            accel.stats.max_depth
        )));
    }
    let bvh = &accel.bvh2;
    let triangles = bvh
        .primitive_indices
        .iter()
        .map(|&p| {
            let t = &accel.triangles[p as usize];
            GpuTriangle {
                v0: t.v0.into(),
                material: material.get(p as usize).copied().unwrap_or(0),
                v1: t.v1.into(),
                object: object.get(p as usize).copied().unwrap_or(0),
                v2: t.v2.into(),
                prim: p,
            }
        })
        .collect();
    // Packed node k describes the two children of obvhs inner node `inner[k]`.
    let mut packed_of = vec![u32::MAX; bvh.nodes.len()];
    let mut inner = Vec::new();
    for (i, n) in bvh.nodes.iter().enumerate() {
        if !n.is_leaf() {
            packed_of[i] = inner.len() as u32;
            inner.push(i);
        }
    }
    let child = |i: usize| {
        let n = &bvh.nodes[i];
        let (index, count) = if n.is_leaf() { (n.first_index, n.prim_count) } else { (packed_of[i], 0) };
        (n.aabb.min.into(), n.aabb.max.into(), index, count)
    };
    let root = &bvh.nodes[0];
    let nodes = if root.is_leaf() {
        // A one-leaf tree: both children are the root leaf (tested twice, same closest hit).
        vec![node(child(0), child(0))]
    } else {
        inner
            .iter()
            .map(|&i| {
                let f = bvh.nodes[i].first_index as usize;
                node(child(f), child(f + 1))
            })
            .collect()
    };
    Ok(PackedBvh { nodes, triangles })
}

type Child = ([f32; 3], [f32; 3], u32, u32);

fn node(l: Child, r: Child) -> GpuBvhNode {
    GpuBvhNode {
        left_min: l.0,
        left_index: l.2,
        left_max: l.1,
        left_count: l.3,
        right_min: r.0,
        right_index: r.2,
        right_max: r.1,
        right_count: r.3,
    }
}

/// Packs a whole scene (convenience for sensors and tests).
pub fn pack_scene(accel: &Accel, scene: &Scene) -> Result<PackedBvh> {
    pack(accel, &scene.material, &scene.object)
}
