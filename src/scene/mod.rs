//! Scenes: mesh files (glTF, OBJ) turned into one world-space triangle soup with sensor materials.
//!
//! World frame: right-handed, z up (ROS REP 103). Loaders return triangles in the asset's own
//! frame with its node hierarchy applied; [`assemble`] rotates y-up assets to z-up
//! ((x, y, z) → (x, −z, y)), applies each mesh entry's scale, rotation and translation, and
//! applies the scene file's material overrides by name.

pub mod animation;
pub mod class;
pub mod gltf;
pub mod material;
pub mod mesh;
pub mod motion;
pub mod obj;
pub mod texture;

use std::path::{Path, PathBuf};

use glam::{Mat4, Vec3};

pub use material::{Material, MaterialOverride, TextureChoice};
use mesh::append;
pub use mesh::{is_usable_triangle, LoadedMesh};
pub use texture::{LumaTexture, SurfaceTexture, Wrap};

use crate::error::{Error, Result};

/// Which axis of a mesh file points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// y up (glTF's convention, and most OBJ exporters'): rotated to z-up on load.
    Y,
    /// Already z up: loaded as is.
    Z,
}

impl crate::keys::table::KeyValue for UpAxis {}

impl UpAxis {
    /// Matrix taking the file's frame to the z-up world frame: (x, y, z) → (x, −z, y) for y-up.
    pub fn to_z_up(self) -> Mat4 {
        match self {
            UpAxis::Z => Mat4::IDENTITY,
            UpAxis::Y => Mat4::from_cols(
                glam::Vec4::new(1.0, 0.0, 0.0, 0.0),
                glam::Vec4::new(0.0, 0.0, 1.0, 0.0),
                glam::Vec4::new(0.0, -1.0, 0.0, 0.0),
                glam::Vec4::new(0.0, 0.0, 0.0, 1.0),
            ),
        }
    }
}

/// One world-space scene: the triangle soup every sensor casts against.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Triangle vertices in the world frame (z up), metres.
    pub triangles: Vec<[Vec3; 3]>,
    /// Material index per triangle (into `materials`).
    pub material: Vec<u32>,
    /// Object index per triangle: which `[[mesh]]` entry it came from (0-based).
    pub object: Vec<u32>,
    /// Each material's class, if it has one, and each object's: a triangle's class follows.
    pub labels: Labels,
    /// The classes the scene file names (ids, names, colours).
    pub classes: class::Classes,
    /// Sensor materials, after overrides.
    pub materials: Vec<Material>,
    /// Base-colour texture coordinates of each triangle's corners (glTF convention: origin at
    /// the image's top left): empty when no material has an image texture, else one entry per
    /// triangle (zeros where the triangle's material has none), so untextured scenes pay nothing.
    pub uv: Vec<[[f32; 2]; 3]>,
    /// The `[[object]]` entries and the animated parts of the `[[mesh]]` entries, with their
    /// triangles placed at the time of [`Scene::place_at`] (at t = 0 after loading).
    pub objects: Vec<SceneObject>,
    /// Every scene entry (instance id − 1): the `[[mesh]]` and `[[object]]` entries in file
    /// order, then the mesh nodes an animation moves.
    pub entries: Vec<Entry>,
}

/// One scene entry: an instance of the labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// `mesh[i]`, an object's name, or `<entry>/<node>` for an animated node.
    pub name: String,
    /// Its class id.
    pub class: u16,
    /// `mesh`, or how it moves ([`motion::Motion::kind`]).
    pub motion: &'static str,
}

/// The classes of a scene's materials and objects, from which every triangle's class follows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Labels {
    /// Class of each material (indexed as [`Scene::materials`]), where its override names one.
    pub material_class: Vec<Option<u16>>,
    /// Class of each object (indexed as the `[[mesh]]` entries).
    pub object_class: Vec<u16>,
}

/// Most instances a scene can label: the instance id is 16 bits, as in SemanticKITTI's labels.
pub const MAX_INSTANCES: usize = u16::MAX as usize;

impl Labels {
    /// The class of a surface of `material` on `object` (the material's wins).
    pub fn class(&self, material: u32, object: u32) -> u16 {
        let by_material = self.material_class.get(material as usize).copied().flatten();
        by_material.unwrap_or_else(|| self.object_class.get(object as usize).copied().unwrap_or(class::UNLABELED))
    }

    /// The label of a surface of `material` on `object`, packed as SemanticKITTI packs it:
    /// the class in the low 16 bits, the instance (`object` + 1) in the high 16.
    pub fn packed(&self, material: u32, object: u32) -> u32 {
        class::pack(self.class(material, object), instance_id(object))
    }
}

/// The instance id of scene entry `object` (0-based): `object` + 1, so that 0 means no surface.
pub fn instance_id(object: u32) -> u16 {
    (object + 1).min(MAX_INSTANCES as u32) as u16
}

impl Scene {
    /// Places every object that moves (or that a caller places) at its pose at time `t` (s);
    /// the still ones stay.
    pub fn place_at(&mut self, t: f64) {
        for o in self.objects.iter().filter(|o| o.placed()) {
            o.place(&mut self.triangles, t);
        }
    }

    /// Every object's oriented box in its own frame: centre and size of its triangles' bounds.
    pub fn object_boxes(&self) -> Vec<ObjectBox> {
        self.objects
            .iter()
            .map(|o| {
                let mut it = o.local.iter().flatten();
                let first = it.next().copied().unwrap_or(Vec3::ZERO);
                let (lo, hi) = it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
                ObjectBox {
                    name: o.name.clone(),
                    instance: instance_id(o.entry),
                    class: self.labels.object_class.get(o.entry as usize).copied().unwrap_or(class::UNLABELED),
                    centre: ((lo + hi) * 0.5).as_dvec3(),
                    size: (hi - lo).as_dvec3(),
                    motion: o.motion.clone(),
                }
            })
            .collect()
    }

    /// The motion of every scene entry (the `[[mesh]]` entries stand still), indexed by
    /// instance id − 1.
    pub fn motions(&self) -> Vec<motion::Motion> {
        let entries = self.labels.object_class.len();
        let mut out = vec![motion::Motion::Still(crate::pose::Pose::IDENTITY); entries];
        for o in &self.objects {
            out[o.entry as usize] = o.motion.clone();
        }
        out
    }
}

impl Scene {
    /// Axis-aligned bounds (min, max) of all triangles; `None` for an empty scene.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.triangles.iter().flatten();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))))
    }
}

/// Loads a mesh file by extension (`.gltf`, `.glb`, `.obj`).
pub fn load_mesh_file(path: &Path) -> Result<LoadedMesh> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("gltf") | Some("glb") => gltf::load(path),
        Some("obj") => obj::load(path),
        _ => Err(Error::format(path, "unknown mesh format: expected .gltf, .glb or .obj")),
    }
}

/// One mesh placed in the world, as the scene file describes it.
#[derive(Debug, Clone)]
pub struct MeshPlacement {
    /// Path of the mesh file (already resolved relative to the scene file).
    pub path: PathBuf,
    /// Asset up axis.
    pub up: UpAxis,
    /// Transform from the (z-up) asset frame to the world: T · R · S.
    pub transform: Mat4,
    /// Semantic class of its triangles ([`class`]).
    pub class: u16,
    /// What makes it an `[[object]]` (`transform` then places the asset in the object's own
    /// frame, and the motion places that frame in the world); `None` for a `[[mesh]]`.
    pub object: Option<ObjectSpec>,
}

/// An `[[object]]` entry's own keys.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    /// Its name.
    pub name: String,
    /// The glTF node whose subtree it is (in the node's frame), instead of the whole file.
    pub node: Option<String>,
    /// How it moves; `None`: it stands where the file puts it (the node's place in the file, or
    /// the file's origin at the world's).
    pub motion: Option<motion::Motion>,
}

/// An object's oriented 3D box: the bounds of its triangles in its own frame, carried by its
/// motion.
#[derive(Debug, Clone)]
pub struct ObjectBox {
    /// The object's name.
    pub name: String,
    /// Its instance id.
    pub instance: u16,
    /// Its class id.
    pub class: u16,
    /// The box's centre in the object's frame, m.
    pub centre: glam::DVec3,
    /// The box's size along the object's x, y, z (length, width, height), m.
    pub size: glam::DVec3,
    /// How the object moves.
    pub motion: motion::Motion,
}

impl ObjectBox {
    /// The box at time `t`: its centre in the world and its rotation (the object's).
    pub fn at(&self, t: f64) -> crate::pose::Pose {
        let p = self.motion.pose_at(t);
        crate::pose::Pose {
            translation: p.transform_point(self.centre * self.motion.scale_at(t)),
            rotation: p.rotation,
        }
    }

    /// Its size at time `t` (an animated scale grows it).
    pub fn size_at(&self, t: f64) -> glam::DVec3 {
        self.size * self.motion.scale_at(t)
    }
}

impl SceneObject {
    /// Whether it is placed frame by frame (it moves, or a caller places it), not baked into
    /// the scene's static tree.
    pub fn placed(&self) -> bool {
        self.driven || self.motion.moves()
    }

    /// Writes its triangles into `triangles` (the scene's) at its pose at time `t` (s).
    fn place(&self, triangles: &mut [[Vec3; 3]], t: f64) {
        let p = self.motion.pose_at(t);
        let k = self.motion.scale_at(t).as_vec3();
        let at = Mat4::from_scale_rotation_translation(k, p.rotation.as_quat(), p.translation.as_vec3());
        for (world, local) in triangles[self.range.clone()].iter_mut().zip(&self.local) {
            *world = local.map(|v| at.transform_point3(v));
        }
    }
}

/// Where an `[[object]]`'s triangles are in the scene and how it moves.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// Its name.
    pub name: String,
    /// Its scene entry (instance id − 1).
    pub entry: u32,
    /// Its triangles in [`Scene::triangles`].
    pub range: std::ops::Range<usize>,
    /// The same triangles in the object's own frame.
    pub local: Vec<[Vec3; 3]>,
    /// Its motion.
    pub motion: motion::Motion,
    /// Whether a caller places it from frame to frame (Python's `Scene.set_object_pose`): it
    /// is then an instance of the two-level tree even while it rests.
    pub driven: bool,
}

/// Loads every placed mesh and merges them into one world-space [`Scene`], with material
/// overrides applied by material name. Materials with the same name in different files are
/// merged (first definition wins, then the override applies).
///
/// `animation` (the scene file and an animation's name) moves the nodes of every glTF file
/// that has an animation of that name: each mesh node it moves becomes an instance of its own
/// (`<entry>/<node>`, the entry's class), and an object naming an animated node follows it.
pub fn assemble(
    placements: &[MeshPlacement],
    overrides: &std::collections::BTreeMap<String, MaterialOverride>,
    classes: &class::Classes,
    animation: Option<(&Path, &str)>,
) -> Result<(Scene, Vec<String>)> {
    let mut scene = Scene::default();
    let mut warnings = Vec::new();
    let mut by_name = std::collections::HashMap::<String, u32>::new();
    if placements.len() > MAX_INSTANCES {
        let why = format!("{} meshes; a scene labels at most {MAX_INSTANCES} instances (16-bit ids)", placements.len());
        return Err(Error::Limit(why));
    }
    // The nodes that objects take out of a file its [[mesh]] entries load.
    let taken = |path: &Path| -> Vec<String> {
        let same = |p: &Path| p == path || (p.canonicalize().ok().is_some_and(|a| path.canonicalize().ok() == Some(a)));
        let objects = placements.iter().filter_map(|p| p.object.as_ref().map(|o| (p, o)));
        objects.filter(|(p, _)| same(&p.path)).filter_map(|(_, o)| o.node.clone()).collect()
    };
    let (mut animated_files, mut names_seen) = (0usize, std::collections::BTreeSet::new());
    // Each entry's name, class and kind of motion: the placements', then the animated parts'.
    let mut entries: Vec<Entry> = placements
        .iter()
        .enumerate()
        .map(|(i, p)| Entry {
            name: p.object.as_ref().map_or_else(|| format!("mesh[{i}]"), |o| o.name.clone()),
            class: p.class,
            motion: match &p.object {
                None => "mesh",
                Some(o) => o.motion.as_ref().map_or("still", motion::Motion::kind),
            },
        })
        .collect();
    for (object, placement) in placements.iter().enumerate() {
        let node = placement.object.as_ref().and_then(|o| o.node.clone());
        let gltf = matches!(placement.path.extension().and_then(|e| e.to_str()), Some("gltf" | "glb"));
        let anim = animation.map(|(_, name)| name);
        let mut loaded = match (&node, gltf) {
            (Some(_), false) => {
                return Err(Error::format(
                    &placement.path,
                    "an object's `node` names a glTF node; this is not a glTF file",
                ))
            }
            (Some(name), true) => gltf::load_nodes(&placement.path, &gltf::Nodes::Only(name.clone()), anim)?,
            (None, true) => {
                let except = if placement.object.is_none() { taken(&placement.path) } else { Vec::new() };
                let nodes = if except.is_empty() { gltf::Nodes::All } else { gltf::Nodes::Except(except) };
                gltf::load_nodes(&placement.path, &nodes, anim)?
            }
            (None, false) => {
                gltf::Loaded { mesh: load_mesh_file(&placement.path)?, node_at: Mat4::IDENTITY, ..Default::default() }
            }
        };
        animated_files += loaded.has_animation as usize;
        names_seen.extend(loaded.animations.iter().cloned());
        if placement.object.is_some() && node.is_none() && !loaded.parts.is_empty() {
            return Err(Error::format(
                &placement.path,
                format!(
                    "the animation moves {} of this object's file: an object is rigid; place the file as a [[mesh]], \
                     whose moving nodes become instances of their own, or name one node as the object",
                    loaded.parts[0].node
                ),
            ));
        }
        let mesh = &mut loaded.mesh;
        for w in &mesh.warnings {
            warnings.push(format!("{}: {w}", placement.path.display()));
        }
        let remap: Vec<u32> = mesh
            .materials
            .iter()
            .map(|m| {
                *by_name.entry(m.name.clone()).or_insert_with(|| {
                    scene.materials.push(m.clone());
                    (scene.materials.len() - 1) as u32
                })
            })
            .collect();
        let placed = placement.transform * placement.up.to_z_up();
        // A node's object frame is the node's in the file (its rigid part); its scale stays in
        // the object's triangles. An animated node's frame follows its track.
        let mut m = placed * loaded.node_at;
        let mut file_pose = crate::pose::Pose::IDENTITY;
        let mut node_motion = None;
        if let Some(mut track) = loaded.node_track.clone() {
            track.to_world = placed.as_dmat4();
            m = Mat4::from_scale(track.scale().as_vec3());
            node_motion = Some(motion::Motion::Animated(std::sync::Arc::new(track)));
        } else if node.is_some() {
            let (s, r, t) = m.to_scale_rotation_translation();
            file_pose = crate::pose::Pose { translation: t.as_dvec3(), rotation: r.as_dquat().normalize() };
            m = Mat4::from_scale(s);
        }
        // Each animated part: its own entry, its triangles in its node's frame scaled as the
        // node is, moving along its track.
        let mut part_tracks = Vec::with_capacity(loaded.parts.len());
        for part in &loaded.parts {
            let mut track = part.track.clone();
            track.to_world = placed.as_dmat4();
            let entry = entries.len() as u32;
            let base = entries[object].name.clone();
            entries.push(Entry { name: format!("{base}/{}", part.node), class: placement.class, motion: "animation" });
            part_tracks.push((entry, Mat4::from_scale(track.scale().as_vec3()), track));
        }
        let first = scene.triangles.len();
        let with_uv = !mesh.uv.is_empty() || !scene.uv.is_empty();
        if with_uv {
            scene.uv.resize(scene.triangles.len(), [[0.0; 2]; 3]);
        }
        let far = || {
            Error::format(
                &placement.path,
                "a vertex leaves the f32 range after the mesh's scale, rotation and translation",
            )
        };
        let mut ranges = vec![0..0; part_tracks.len()];
        let own_end;
        if loaded.parts.is_empty() {
            // Every triangle the entry's own: placed where it lies and moved into the scene,
            // not copied (the first file's buffer becomes the scene's).
            for t in mesh.triangles.iter_mut() {
                *t = t.map(|v| m.transform_point3(v));
                if !t.iter().all(|v| v.is_finite()) {
                    return Err(far());
                }
            }
            for k in mesh.material.iter_mut() {
                *k = remap[*k as usize];
            }
            if with_uv {
                let n = mesh.triangles.len();
                scene.uv.extend((0..n).map(|k| mesh.uv.get(k).copied().unwrap_or_default()));
            }
            scene.object.resize(first + mesh.triangles.len(), object as u32);
            append(&mut scene.triangles, std::mem::take(&mut mesh.triangles));
            append(&mut scene.material, std::mem::take(&mut mesh.material));
            own_end = scene.triangles.len();
        } else {
            // The entry's own triangles first, then each part's, so that each object's
            // triangles are one range.
            let mut part_of = vec![u32::MAX; mesh.triangles.len()];
            for (p, part) in loaded.parts.iter().enumerate() {
                part_of[part.range.clone()].iter_mut().for_each(|x| *x = p as u32);
            }
            let own = (0..mesh.triangles.len()).filter(|&k| part_of[k] == u32::MAX);
            let order: Vec<usize> = own.chain(loaded.parts.iter().flat_map(|p| p.range.clone())).collect();
            let mut end = first;
            for k in order {
                let (tri, mat) = (&mesh.triangles[k], mesh.material[k]);
                let part = (part_of[k] != u32::MAX).then_some(part_of[k] as usize);
                let (xf, entry) = match part {
                    Some(p) => (part_tracks[p].1, part_tracks[p].0),
                    None => (m, object as u32),
                };
                let world = tri.map(|v| xf.transform_point3(v));
                if !world.iter().all(|v| v.is_finite()) {
                    return Err(far());
                }
                let at = scene.triangles.len();
                match part {
                    Some(p) if ranges[p].is_empty() => ranges[p] = at..at + 1,
                    Some(p) => ranges[p].end = at + 1,
                    None => end = at + 1,
                }
                scene.triangles.push(world);
                scene.material.push(remap[mat as usize]);
                scene.object.push(entry);
                if with_uv {
                    scene.uv.push(mesh.uv.get(k).copied().unwrap_or_default());
                }
            }
            own_end = end;
        }
        if let Some(spec) = &placement.object {
            let range = first..own_end.max(first);
            let local = scene.triangles[range.clone()].to_vec();
            let motion = spec.motion.clone().or(node_motion).unwrap_or(motion::Motion::Still(file_pose));
            entries[object].motion = motion.kind();
            scene.objects.push(SceneObject {
                name: spec.name.clone(),
                entry: object as u32,
                range,
                local,
                motion,
                driven: false,
            });
        }
        for ((entry, _, track), range) in part_tracks.into_iter().zip(ranges) {
            let local = scene.triangles[range.clone()].to_vec();
            let name = entries[entry as usize].name.clone();
            let motion = motion::Motion::Animated(std::sync::Arc::new(track));
            scene.objects.push(SceneObject { name, entry, range, local, motion, driven: false });
        }
    }
    if let Some((scene_file, name)) = animation {
        if animated_files == 0 {
            let have: Vec<String> = names_seen.into_iter().collect();
            let have = if have.is_empty() {
                "none of them has one".to_string()
            } else {
                format!("theirs: {}", have.join(", "))
            };
            let msg = format!("no glTF file of the scene has an animation named {name:?} ({have})");
            return Err(Error::config(scene_file, "animation", msg));
        }
    }
    if entries.len() > MAX_INSTANCES {
        let why = format!("{} instances; a scene labels at most {MAX_INSTANCES} (16-bit ids)", entries.len());
        return Err(Error::Limit(why));
    }
    // The objects at t = 0 (a still one once and for all).
    for o in &scene.objects {
        o.place(&mut scene.triangles, 0.0);
    }
    for mat in &mut scene.materials {
        if let Some(o) = overrides.get(&mat.name) {
            if o.texture == Some(TextureChoice::Image) && !matches!(mat.texture, SurfaceTexture::Image(_)) {
                warnings.push(format!(
                    "material {:?}: texture = \"image\", but it has no base colour texture; it stays uniform",
                    mat.name
                ));
            }
            o.apply(mat);
        }
    }
    let mut textures: Vec<&mut SurfaceTexture> = scene.materials.iter_mut().map(|m| &mut m.texture).collect();
    warnings.extend(texture::fit_textures(&mut textures, texture::MAX_TEXELS));
    if !scene.materials.iter().any(|m| matches!(m.texture, SurfaceTexture::Image(_))) {
        scene.uv = Vec::new();
    }
    let material_class = scene.materials.iter().map(|m| overrides.get(&m.name).and_then(|o| o.class.as_deref()));
    scene.labels = Labels {
        material_class: material_class.map(|c| c.and_then(|name| classes.id(name))).collect(),
        object_class: entries.iter().map(|e| e.class).collect(),
    };
    scene.entries = entries;
    scene.classes = classes.clone();
    Ok((scene, warnings))
}
