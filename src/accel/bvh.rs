//! BVH build: one BVH2 (obvhs's node layout), built by binned SAH on all cores
//! (src/accel/sah.rs), for the native CPU backend's packet traversal and the CPU reference, and
//! from which the WGSL traversal's wide BVH is converted (src/accel/pack.rs).

use std::time::Instant;

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;

use crate::accel::sah;
use crate::error::{Error, Result};
use crate::scene::Scene;

/// Most triangles in one BVH2 leaf: small leaves keep the GPU's per-lane loops short.
pub const MAX_LEAF_TRIANGLES: u32 = 4;

/// Build figures for `rangesim info` and the bench.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct BuildStats {
    /// Triangles in the scene.
    pub triangles: usize,
    /// BVH2 nodes.
    pub nodes: usize,
    /// Deepest leaf (root = 0).
    pub max_depth: usize,
    /// Wall time of the build, s.
    pub build_s: f64,
}

/// The scene's triangles with their BVH2.
pub struct Accel {
    /// Triangles in scene order.
    pub triangles: Vec<[Vec3; 3]>,
    /// The BVH2 (leaf ranges index `bvh2.primitive_indices`).
    pub bvh2: Bvh2,
    /// Build figures.
    pub stats: BuildStats,
}

impl Accel {
    /// Builds the BVH2 of `scene` (over a copy of its triangles). Fails on an empty scene.
    pub fn build(scene: &Scene) -> Result<Accel> {
        Self::build_triangles(&scene.triangles)
    }

    /// Builds the BVH2 of raw triangles (vertices in any frame), over a copy of them.
    pub fn build_triangles(tris: &[[Vec3; 3]]) -> Result<Accel> {
        Self::from_triangles(tris.to_vec())
    }

    /// Builds the BVH2 of `triangles`, which the result keeps: nothing is copied.
    pub fn from_triangles(triangles: Vec<[Vec3; 3]>) -> Result<Accel> {
        let _span = crate::profile::span("bvh2 build");
        if triangles.is_empty() {
            return Err(Error::Limit("a BVH needs at least one triangle".into()));
        }
        if triangles.len() >= (1 << 31) {
            return Err(Error::Limit(format!("{} triangles: at most 2^31 are supported", triangles.len())));
        }
        let start = Instant::now();
        let (bvh2, max_depth) = sah::build(triangles.len(), |i| padded_box(&triangles[i]), MAX_LEAF_TRIANGLES);
        let build_s = start.elapsed().as_secs_f64();
        let stats = BuildStats { triangles: triangles.len(), nodes: bvh2.nodes.len(), max_depth, build_s };
        Ok(Accel { triangles, bvh2, stats })
    }
}

/// A triangle's box grown by 16 ulps of its largest coordinate, so that rounding in a slab
/// test never culls a box the ray touches (flat floors have zero-thickness boxes otherwise).
pub(crate) fn padded_box(t: &[Vec3; 3]) -> Aabb {
    pad_box(Aabb::from_points(&t.map(Vec3A::from)), 0.0)
}

/// Box `b` grown by 16 ulps of its largest coordinate, and by `extra` (m).
pub(crate) fn pad_box(b: Aabb, extra: f32) -> Aabb {
    let pad = 1e-6 * b.min.abs().max(b.max.abs()).max_element() + 1e-9 + extra;
    Aabb { min: b.min - Vec3A::splat(pad), max: b.max + Vec3A::splat(pad) }
}
