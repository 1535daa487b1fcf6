//! Two-level acceleration for scenes with moving objects. The static world keeps one tree in
//! the world frame, as a scene without moving objects has; each distinct mesh of the moving
//! objects has a tree of its own in its own frame, built once and shared by every object that
//! instances it; a top-level tree over the instances' world boxes is rebuilt each frame from
//! their poses ([`Tlas::build`]). A ray enters an instance through the instance's inverse
//! transform, so the instance's hits have the same distance as in the world (the transforms
//! are rigid). Both cast backends traverse it: the native packet kernel walks the top-level
//! BVH2 (`src/cpu/packet/instances.rs`); the WGSL core (`shaders/traverse.wgsl`) walks it
//! converted to the meshes' compressed wide form ([`crate::accel::pack::pack_tlas`]), so one
//! step tests eight instance boxes.

use std::collections::HashMap;

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;

use crate::accel::{sah, Accel};
use crate::error::Result;
use crate::pose::Pose;
use crate::scene::Scene;

/// A tree with, per triangle, its material, its object and the index it reports as a hit's
/// `prim` (a scene index for the static world, an index into the mesh for a shared mesh).
pub struct Part {
    /// The tree over the part's triangles.
    pub accel: Accel,
    /// Material per triangle.
    pub material: Vec<u32>,
    /// Scene entry per triangle.
    pub object: Vec<u32>,
    /// The index each triangle reports.
    pub prims: Vec<u32>,
}

/// One placed copy of a shared mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instance {
    /// Its mesh (index into [`Instanced::meshes`]).
    pub mesh: u32,
    /// Scene index of its first triangle: a hit on mesh triangle `k` reports `prim_base + k`.
    pub prim_base: u32,
}

/// The static world, the shared meshes and their instances.
pub struct Instanced {
    /// The triangles that never move, in the world frame; `None` when everything moves.
    pub world: Option<Part>,
    /// Each distinct mesh, in its own frame.
    pub meshes: Vec<Part>,
    /// Every instance, in scene order.
    pub instances: Vec<Instance>,
    /// Scene object index of each instance (into [`Scene::objects`]).
    pub objects: Vec<usize>,
}

impl Instanced {
    /// The two-level form of `scene` at its objects' current placement, or `None` when no
    /// object moves (the scene then keeps one tree). Objects whose triangles and materials are
    /// equal share one mesh.
    pub fn from_scene(scene: &Scene) -> Result<Option<Instanced>> {
        let moving: Vec<usize> = (0..scene.objects.len()).filter(|&i| scene.objects[i].placed()).collect();
        if moving.is_empty() {
            return Ok(None);
        }
        let _span = crate::profile::span("two-level: mesh trees");
        let mut in_object = vec![false; scene.triangles.len()];
        let mut keys: HashMap<Vec<u32>, u32> = HashMap::new();
        let mut meshes = Vec::new();
        let mut instances = Vec::with_capacity(moving.len());
        for &i in &moving {
            let o = &scene.objects[i];
            in_object[o.range.clone()].iter_mut().for_each(|b| *b = true);
            let material = &scene.material[o.range.clone()];
            let key: Vec<u32> = o
                .local
                .iter()
                .flatten()
                .flat_map(|v| v.to_array().map(f32::to_bits))
                .chain(material.iter().copied())
                .collect();
            let next = meshes.len() as u32;
            let mesh = *keys.entry(key).or_insert(next);
            if mesh == next {
                let n = o.local.len() as u32;
                meshes.push(Part {
                    accel: Accel::build_triangles(&o.local)?,
                    material: material.to_vec(),
                    object: scene.object[o.range.clone()].to_vec(),
                    prims: (0..n).collect(),
                });
            }
            instances.push(Instance { mesh, prim_base: o.range.start as u32 });
        }
        let prims: Vec<u32> = (0..scene.triangles.len() as u32).filter(|&p| !in_object[p as usize]).collect();
        let world = if prims.is_empty() {
            None
        } else {
            let pick = |v: &[u32]| prims.iter().map(|&p| v.get(p as usize).copied().unwrap_or(0)).collect::<Vec<_>>();
            let tris: Vec<[Vec3; 3]> = prims.iter().map(|&p| scene.triangles[p as usize]).collect();
            Some(Part {
                accel: Accel::build_triangles(&tris)?,
                material: pick(&scene.material),
                object: pick(&scene.object),
                prims,
            })
        };
        Ok(Some(Instanced { world, meshes, instances, objects: moving }))
    }

    /// Each instance's world pose and scale (along its own axes) at time `t` (s).
    pub fn poses_at(&self, scene: &Scene, t: f64) -> Vec<(Pose, Vec3)> {
        let at = |i: usize| {
            let m = &scene.objects[i].motion;
            (m.pose_at(t), m.scale_at(t).as_vec3())
        };
        self.objects.iter().map(|&i| at(i)).collect()
    }
}

/// An instance's motion over a frame: its world poses and scales at the frame's start and end.
/// A ray at fraction `s` of the frame sees the instance at the translation and scale
/// interpolated linearly and the rotation interpolated on the unit sphere (normalised linear
/// interpolation of the quaternions, the end one on the start's side), as Embree's linear
/// motion blur places an instance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// Rotation at the start (x, y, z, w).
    pub q0: Quat,
    /// Rotation at the end, in the start's hemisphere.
    pub q1: Quat,
    /// Translation at the start.
    pub p0: Vec3,
    /// Translation at the end.
    pub p1: Vec3,
    /// Scale along the instance's axes at the start (1: as its mesh).
    pub k0: Vec3,
    /// Scale at the end.
    pub k1: Vec3,
}

impl Sweep {
    /// The motion from `start` to `end` (pose and scale each).
    pub fn new(start: &(Pose, Vec3), end: &(Pose, Vec3)) -> Sweep {
        let q0 = start.0.rotation.as_quat().normalize();
        let q1 = end.0.rotation.as_quat().normalize();
        let q1 = if q0.dot(q1) < 0.0 { -q1 } else { q1 };
        let (p0, p1) = (start.0.translation.as_vec3(), end.0.translation.as_vec3());
        Sweep { q0, q1, p0, p1, k0: start.1, k1: end.1 }
    }

    /// Whether the instance moves within the frame.
    pub fn moves(&self) -> bool {
        self.q0 != self.q1 || self.p0 != self.p1 || self.k0 != self.k1
    }

    /// The rotation, translation and scale at fraction `s` (0..1) of the frame.
    #[inline(always)]
    pub fn at(&self, s: f32) -> (Quat, Vec3, Vec3) {
        let q = (self.q0 * (1.0 - s) + self.q1 * s).normalize();
        (q, self.p0 + (self.p1 - self.p0) * s, self.k0 + (self.k1 - self.k0) * s)
    }
}

/// The matrix taking an instance's normals to the world: its rotation over its scale (the
/// inverse transpose of rotation × scale), to be normalised after.
pub fn normal_matrix(q: Quat, k: Vec3) -> Mat3A {
    Mat3A::from_quat(q) * Mat3A::from_diagonal(k.recip())
}

/// The top-level tree of one frame: a BVH2 over the boxes the instances sweep during the
/// frame, one instance per leaf, and each instance's transforms.
pub struct Tlas {
    /// The tree; leaf ranges index `bvh2.primitive_indices` (instance indices).
    pub bvh2: Bvh2,
    /// Per instance: world to object frame at the frame's start.
    pub to_local: Vec<Affine3A>,
    /// Per instance: its normals' matrix to the world at the frame's start ([`normal_matrix`]).
    pub rotation: Vec<Mat3A>,
    /// Per instance: its motion over the frame.
    pub sweep: Vec<Sweep>,
    /// Deepest leaf of the tree (root = 0).
    pub depth: usize,
}

/// Top-level nodes the packet kernel's walk holds: a tree deeper than this less two cannot be
/// cast natively (the WGSL walk holds the wide tree converted from it: src/gpu/raycast.rs).
pub const TLAS_STACK: usize = 64;

/// Sample times of an instance's sweep whose boxes are joined into its top-level box.
const SWEEP_SAMPLES: usize = 5;

impl Tlas {
    /// Builds the top-level tree of `inst` with each instance moving from `start` to `end`
    /// over the frame (the same poses: standing still).
    pub fn build(inst: &Instanced, start: &[(Pose, Vec3)], end: &[(Pose, Vec3)]) -> Tlas {
        let _span = crate::profile::span("two-level: top-level tree");
        let sweep: Vec<Sweep> = start.iter().zip(end).map(|(a, b)| Sweep::new(a, b)).collect();
        let boxes: Vec<Aabb> = inst
            .instances
            .iter()
            .zip(&sweep)
            .map(|(i, sw)| swept_box(&inst.meshes[i.mesh as usize].accel.bvh2.nodes[0].aabb, sw))
            .collect();
        let (bvh2, depth) = sah::build(boxes.len(), |i| boxes[i], 1);
        let affine = |sw: &Sweep| Affine3A::from_scale_rotation_translation(sw.k0, sw.q0, sw.p0);
        let to_local = sweep.iter().map(|sw| affine(sw).inverse()).collect();
        let rotation = sweep.iter().map(|sw| normal_matrix(sw.q0, sw.k0)).collect();
        Tlas { bvh2, to_local, rotation, sweep, depth }
    }

    /// Fails when the tree is too deep for the traversal stacks.
    pub fn check_depth(&self) -> Result<()> {
        if self.depth + 2 > TLAS_STACK {
            let why = format!("a top-level tree {} levels deep: the traversal holds {}", self.depth, TLAS_STACK - 2);
            return Err(crate::error::Error::Limit(why));
        }
        Ok(())
    }
}

/// The world box that box `b` of an instance's frame sweeps over the frame: the boxes at
/// [`SWEEP_SAMPLES`] times joined (a point's path between two samples stays within the pair's
/// joined box but for the bulge of its arc: the turn about a fixed axis makes it one), grown
/// by the largest bulge between samples at the box's farthest corner, and by the margin of a triangle's box.
fn swept_box(b: &Aabb, sw: &Sweep) -> Aabb {
    let samples = if sw.moves() { SWEEP_SAMPLES } else { 1 };
    let mut out = Aabb::empty();
    let (mut step, mut last) = (0.0f32, sw.q0);
    for k in 0..samples {
        let (q, p, scale) = sw.at(k as f32 / (samples - 1).max(1) as f32);
        step = step.max(2.0 * last.dot(q).abs().min(1.0).acos());
        last = q;
        let xf = Affine3A::from_scale_rotation_translation(scale, q, p);
        for c in 0..8 {
            let corner = Vec3A::new(
                if c & 1 == 0 { b.min.x } else { b.max.x },
                if c & 2 == 0 { b.min.y } else { b.max.y },
                if c & 4 == 0 { b.min.z } else { b.max.z },
            );
            out.extend(xf.transform_point3a(corner));
        }
    }
    let radius = b.min.abs().max(b.max.abs()).length() * sw.k0.max(sw.k1).max_element();
    crate::accel::bvh::pad_box(out, radius * (1.0 - (0.5 * step).cos()))
}
