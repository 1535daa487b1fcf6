//! Generates the shipped example scenes in `scenes/`: `room.glb` (a furnished room with a
//! doorway into a corridor, glass included) and `yard.glb` (an 80 m street block of ≥ 200 000
//! triangles), their scene files `room.toml` / `yard.toml`, and `scenes/README.md`.
//!
//! Run `cargo run --release --example make_scenes [OUT_DIR]` (default `<crate>/scenes/`). The
//! output is deterministic. Standalone on purpose: it uses only gltf, glam and serde_json, never
//! the rangesim library, so it builds while the library is being edited.
//!
//! Geometry is modelled in the z-up world frame (metres, x east, y north) and written in glTF's
//! y-up frame as (x, y, z) → (x, z, −y); rangesim's loader maps glTF (x, y, z) → (x, −z, y) back.
//! Every file is read back with `gltf::import` and checked (triangle counts, size, camera view).

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::error::Error;
use std::f32::consts::TAU;
use std::fs;
use std::path::{Path, PathBuf};

use glam::{vec3, Mat4, Quat, Vec3};
use gltf::json;
use json::validation::{Checked::Valid, USize64};

type Result<T> = std::result::Result<T, Box<dyn Error>>;

/// Files must stay below this size (SPEC §2: "well under 5 MB").
const MAX_FILE_BYTES: u64 = 5_000_000;

// ---------------------------------------------------------------------------------------------
// Geometry: indexed triangles of one material, with shape helpers.
// ---------------------------------------------------------------------------------------------

/// Indexed triangles (CCW seen from outside); bit-identical positions share one vertex, so
/// shapes whose edges are computed identically come out watertight.
#[derive(Default)]
struct Geometry {
    positions: Vec<Vec3>,
    indices: Vec<u32>,
    lookup: HashMap<[u32; 3], u32>,
}

impl Geometry {
    fn vertex(&mut self, p: Vec3) -> u32 {
        let p = p + Vec3::ZERO; // folds −0.0 into +0.0
        let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let positions = &mut self.positions;
        *self.lookup.entry(key).or_insert_with(|| {
            positions.push(p);
            (positions.len() - 1) as u32
        })
    }

    fn tri(&mut self, a: Vec3, b: Vec3, c: Vec3) {
        let idx = [self.vertex(a), self.vertex(b), self.vertex(c)];
        self.indices.extend_from_slice(&idx);
    }

    /// A planar quad given counter-clockwise as seen from the side it faces.
    fn quad(&mut self, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
        self.tri(a, b, c);
        self.tri(a, c, d);
    }

    fn triangles(&self) -> usize {
        self.indices.len() / 3
    }
}

/// `n + 1` coordinates from `lo` to `hi` (both exact) in `n` equal steps.
fn steps(lo: f32, hi: f32, n: usize) -> Vec<f32> {
    (0..=n).map(|i| if i == n { hi } else { lo + (hi - lo) * i as f32 / n as f32 }).collect()
}

/// Closed box `min..max` whose faces are gridded into cells of at most `cell` metres.
fn box_grid(g: &mut Geometry, min: Vec3, max: Vec3, cell: f32) {
    let n = |k: usize| ((max[k] - min[k]) / cell).ceil().max(1.0) as usize;
    let coords = [steps(min.x, max.x, n(0)), steps(min.y, max.y, n(1)), steps(min.z, max.z, n(2))];
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3); // b × c = a
        for (side, outward) in [(min[a], false), (max[a], true)] {
            let p = |i: usize, j: usize| {
                let mut v = Vec3::ZERO;
                v[a] = side;
                v[b] = coords[b][i];
                v[c] = coords[c][j];
                v
            };
            for i in 0..coords[b].len() - 1 {
                for j in 0..coords[c].len() - 1 {
                    let q = [p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)];
                    if outward {
                        g.quad(q[0], q[1], q[2], q[3]);
                    } else {
                        g.quad(q[0], q[3], q[2], q[1]);
                    }
                }
            }
        }
    }
}

/// Closed box `min..max`, 12 triangles.
fn cuboid(g: &mut Geometry, min: Vec3, max: Vec3) {
    box_grid(g, min, max, f32::INFINITY);
}

/// Closed box given by its centre and size.
fn block(g: &mut Geometry, center: Vec3, size: Vec3) {
    cuboid(g, center - size / 2.0, center + size / 2.0);
}

/// Closed cylinder from `base` along `axis` (its length is the height), with end caps.
fn cylinder(g: &mut Geometry, base: Vec3, axis: Vec3, radius: f32, segments: u32) {
    let w = axis.normalize();
    let u = w.any_orthonormal_vector();
    let v = w.cross(u); // (u, v, w) right-handed
    let top = base + axis;
    let ring = |k: u32| {
        let t = TAU * (k % segments) as f32 / segments as f32;
        (u * t.cos() + v * t.sin()) * radius
    };
    for k in 0..segments {
        let (r0, r1) = (ring(k), ring(k + 1));
        g.quad(base + r0, base + r1, top + r1, top + r0);
        g.tri(top, top + r0, top + r1);
        g.tri(base, base + r1, base + r0);
    }
}

const PHI: f32 = 1.618_034; // (1 + √5) / 2

/// Icosahedron corners (unnormalised) and its faces, counter-clockwise from outside.
#[rustfmt::skip]
const ICO_VERTICES: [[f32; 3]; 12] = [
    [-1.0, PHI, 0.0], [1.0, PHI, 0.0], [-1.0, -PHI, 0.0], [1.0, -PHI, 0.0],
    [0.0, -1.0, PHI], [0.0, 1.0, PHI], [0.0, -1.0, -PHI], [0.0, 1.0, -PHI],
    [PHI, 0.0, -1.0], [PHI, 0.0, 1.0], [-PHI, 0.0, -1.0], [-PHI, 0.0, 1.0],
];
#[rustfmt::skip]
const ICO_FACES: [[usize; 3]; 20] = [
    [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
    [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
    [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
    [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
];

/// Closed icosphere: 20·4^`subdivisions` triangles; `radii` scales the unit sphere per axis and
/// `bump(direction)` displaces it radially (0 = none), for lumpy tree crowns.
fn icosphere(g: &mut Geometry, center: Vec3, radii: Vec3, subdivisions: u32, bump: &dyn Fn(Vec3) -> f32) {
    let v = ICO_VERTICES.map(|p| Vec3::from_array(p).normalize());
    let place = |d: Vec3| center + d * radii * (1.0 + bump(d));
    for [a, b, c] in ICO_FACES {
        sphere_patch(g, [v[a], v[b], v[c]], subdivisions, &place);
    }
}

/// One icosahedron face split `depth` times; midpoints are normalised so they are identical for
/// both faces that share an edge (a + b == b + a exactly).
fn sphere_patch(g: &mut Geometry, [a, b, c]: [Vec3; 3], depth: u32, place: &dyn Fn(Vec3) -> Vec3) {
    if depth == 0 {
        g.tri(place(a), place(b), place(c));
        return;
    }
    let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
    for t in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
        sphere_patch(g, t, depth - 1, place);
    }
}

/// Up-facing ground lattice over `[lo, hi]²` in `n × n` cells at z = 0; each cell goes to
/// `parts[pick(cell centre)]`, so material regions share their (bit-identical) border vertices.
fn ground_lattice(parts: &mut [Geometry], lo: f32, hi: f32, n: usize, pick: impl Fn(f32, f32) -> usize) {
    let c = steps(lo, hi, n);
    for i in 0..n {
        for j in 0..n {
            let g = &mut parts[pick((c[i] + c[i + 1]) / 2.0, (c[j] + c[j + 1]) / 2.0)];
            let p = |a: usize, b: usize| vec3(c[a], c[b], 0.0);
            g.quad(p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
        }
    }
}

/// Tiny deterministic LCG (Knuth's MMIX constants) for tree placement and sizes.
struct Lcg(u64);

impl Lcg {
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 40) as f32 / (1u64 << 24) as f32)
    }
}

// ---------------------------------------------------------------------------------------------
// Scene description (z-up), converted to glTF on writing.
// ---------------------------------------------------------------------------------------------

/// A glTF PBR material; `glass` adds alpha BLEND and KHR_materials_transmission.
struct MaterialDef {
    name: &'static str,
    rgba: [f32; 4],
    metallic: f32,
    roughness: f32,
    transmission: Option<f32>,
    retroreflective: bool,
}

fn mat(name: &'static str, rgb: [f32; 3], metallic: f32, roughness: f32) -> MaterialDef {
    let rgba = [rgb[0], rgb[1], rgb[2], 1.0];
    MaterialDef { name, rgba, metallic, roughness, transmission: None, retroreflective: false }
}

fn glass() -> MaterialDef {
    let rgba = [0.9, 0.95, 1.0, 0.15];
    MaterialDef { name: "Glass", rgba, metallic: 0.0, roughness: 0.05, transmission: Some(0.9), retroreflective: false }
}

/// One glTF mesh: one primitive per material.
struct MeshDef {
    name: String,
    parts: Vec<(&'static str, Geometry)>,
}

impl MeshDef {
    fn new(name: impl Into<String>) -> Self {
        MeshDef { name: name.into(), parts: Vec::new() }
    }

    /// The geometry of this mesh's primitive with `material`, created on first use.
    fn part(&mut self, material: &'static str) -> &mut Geometry {
        let i = match self.parts.iter().position(|(m, _)| *m == material) {
            Some(i) => i,
            None => {
                self.parts.push((material, Geometry::default()));
                self.parts.len() - 1
            }
        };
        &mut self.parts[i].1
    }

    fn triangles(&self) -> usize {
        self.parts.iter().map(|(_, g)| g.triangles()).sum()
    }
}

/// A node: z-up translation and yaw (rotation about z), optional mesh, children.
struct NodeDef {
    name: String,
    mesh: Option<usize>,
    translation: Vec3,
    yaw_deg: f32,
    children: Vec<usize>,
}

#[derive(Default)]
struct SceneDef {
    materials: Vec<MaterialDef>,
    meshes: Vec<MeshDef>,
    nodes: Vec<NodeDef>,
}

impl SceneDef {
    fn add_mesh(&mut self, mesh: MeshDef) -> usize {
        self.meshes.push(mesh);
        self.meshes.len() - 1
    }

    fn node(&mut self, name: &str, mesh: Option<usize>, translation: Vec3, yaw_deg: f32) -> usize {
        let name = name.to_string();
        self.nodes.push(NodeDef { name, mesh, translation, yaw_deg, children: Vec::new() });
        self.nodes.len() - 1
    }

    /// Adds `mesh` and a node of the same name placed at `translation`, turned by `yaw_deg`.
    fn object(&mut self, mesh: MeshDef, translation: Vec3, yaw_deg: f32) -> usize {
        let name = mesh.name.clone();
        let m = self.add_mesh(mesh);
        self.node(&name, Some(m), translation, yaw_deg)
    }

    fn attach(&mut self, parent: usize, child: usize) {
        self.nodes[parent].children.push(child);
    }

    fn roots(&self) -> Vec<usize> {
        let is_child: Vec<bool> =
            (0..self.nodes.len()).map(|i| self.nodes.iter().any(|n| n.children.contains(&i))).collect();
        (0..self.nodes.len()).filter(|&i| !is_child[i]).collect()
    }

    fn unique_triangles(&self) -> usize {
        self.meshes.iter().map(MeshDef::triangles).sum()
    }

    /// Triangles in the scene with every node instance of a mesh counted.
    fn instanced_triangles(&self) -> usize {
        fn walk(s: &SceneDef, i: usize) -> usize {
            let n = &s.nodes[i];
            n.mesh.map_or(0, |m| s.meshes[m].triangles()) + n.children.iter().map(|&c| walk(s, c)).sum::<usize>()
        }
        self.roots().into_iter().map(|r| walk(self, r)).sum()
    }
}

// ---------------------------------------------------------------------------------------------
// Scene 1: the room and corridor.
// ---------------------------------------------------------------------------------------------

/// Grid cell for room walls, floor and ceiling (m).
const ROOM_CELL: f32 = 0.25;
const ROOM_H: f32 = 2.7;

fn room_materials() -> Vec<MaterialDef> {
    vec![
        mat("Wall", [0.8, 0.8, 0.8], 0.0, 0.9),
        mat("Floor", [0.45, 0.3, 0.2], 0.0, 0.6),
        mat("Ceiling", [0.9, 0.9, 0.9], 0.0, 0.9),
        mat("Wood", [0.55, 0.35, 0.2], 0.0, 0.7),
        mat("Fabric", [0.1, 0.13, 0.45], 0.0, 1.0),
        mat("Metal", [0.7, 0.7, 0.7], 1.0, 0.25),
        glass(),
        mat("Plastic", [0.8, 0.05, 0.05], 0.0, 0.4),
    ]
}

/// A wall slab `min..max` with an optional opening `[a0, a1, z0, z1]`: `a` runs along axis
/// `along` (0 = x, 1 = y). Built from up to four gridded boxes around the opening.
fn wall(g: &mut Geometry, min: Vec3, max: Vec3, along: usize, hole: Option<[f32; 4]>) {
    let Some([a0, a1, z0, z1]) = hole else {
        return box_grid(g, min, max, ROOM_CELL);
    };
    let with = |mut v: Vec3, a: f32, z: Option<f32>| {
        v[along] = a;
        if let Some(z) = z {
            v.z = z;
        }
        v
    };
    box_grid(g, min, with(max, a0, None), ROOM_CELL);
    box_grid(g, with(min, a1, None), max, ROOM_CELL);
    if z0 > min.z {
        box_grid(g, with(min, a0, None), with(max, a1, Some(z0)), ROOM_CELL);
    }
    if z1 < max.z {
        box_grid(g, with(min, a0, Some(z1)), with(max, a1, None), ROOM_CELL);
    }
}

/// Room interior x 0..6, y 0..4, z 0..2.7; walls 0.1 m thick outside it. Window in the north
/// wall (x 2.2..3.6, z 0.9..2.1), doorway in the east wall (y 1.55..2.45, z 0..2.1).
fn room_shell(s: &mut SceneDef) {
    let v = vec3;
    let mut walls = MeshDef::new("walls");
    let g = walls.part("Wall");
    wall(g, v(-0.1, -0.1, 0.0), v(6.1, 0.0, ROOM_H), 0, None);
    wall(g, v(-0.1, 4.0, 0.0), v(6.1, 4.1, ROOM_H), 0, Some([2.2, 3.6, 0.9, 2.1]));
    wall(g, v(-0.1, 0.0, 0.0), v(0.0, 4.0, ROOM_H), 1, None);
    wall(g, v(6.0, 0.0, 0.0), v(6.1, 4.0, ROOM_H), 1, Some([1.55, 2.45, 0.0, 2.1]));
    s.object(walls, Vec3::ZERO, 0.0);

    let mut floor = MeshDef::new("floor");
    box_grid(floor.part("Floor"), v(-0.1, -0.1, -0.1), v(6.1, 4.1, 0.0), ROOM_CELL);
    s.object(floor, Vec3::ZERO, 0.0);
    let mut ceiling = MeshDef::new("ceiling");
    box_grid(ceiling.part("Ceiling"), v(-0.1, -0.1, ROOM_H), v(6.1, 4.1, ROOM_H + 0.1), ROOM_CELL);
    s.object(ceiling, Vec3::ZERO, 0.0);

    let mut window = MeshDef::new("window");
    cuboid(window.part("Glass"), v(2.19, 4.045, 0.89), v(3.61, 4.055, 2.11));
    s.object(window, Vec3::ZERO, 0.0);
}

/// Corridor interior x 6.1..10.1, y 1.25..2.75 (1.5 m wide), closed at the east end.
fn corridor(s: &mut SceneDef) {
    let v = vec3;
    let mut m = MeshDef::new("corridor");
    let g = m.part("Wall");
    wall(g, v(6.1, 1.15, 0.0), v(10.1, 1.25, ROOM_H), 0, None);
    wall(g, v(6.1, 2.75, 0.0), v(10.1, 2.85, ROOM_H), 0, None);
    wall(g, v(10.1, 1.15, 0.0), v(10.2, 2.85, ROOM_H), 1, None);
    box_grid(m.part("Floor"), v(6.1, 1.15, -0.1), v(10.2, 2.85, 0.0), ROOM_CELL);
    box_grid(m.part("Ceiling"), v(6.1, 1.15, ROOM_H), v(10.2, 2.85, ROOM_H + 0.1), ROOM_CELL);
    s.object(m, Vec3::ZERO, 0.0);
}

/// Four square legs of side `leg` at (±x, ±y) from 0 to height `h`.
fn legs(g: &mut Geometry, x: f32, y: f32, leg: f32, h: f32) {
    for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        block(g, vec3(sx * x, sy * y, h / 2.0), vec3(leg, leg, h));
    }
}

/// Table 1.4 × 0.8 m, top at 0.76 m, centred on its node.
fn table() -> MeshDef {
    let mut m = MeshDef::new("table");
    let g = m.part("Wood");
    cuboid(g, vec3(-0.7, -0.4, 0.72), vec3(0.7, 0.4, 0.76));
    legs(g, 0.62, 0.32, 0.05, 0.72);
    m
}

/// Chair facing +x: wooden frame, fabric cushion, backrest on the −x side.
fn chair(name: &str) -> MeshDef {
    let mut m = MeshDef::new(name);
    let g = m.part("Wood");
    cuboid(g, vec3(-0.22, -0.22, 0.43), vec3(0.22, 0.22, 0.47));
    legs(g, 0.19, 0.19, 0.04, 0.43);
    cuboid(g, vec3(-0.22, -0.22, 0.47), vec3(-0.19, 0.22, 0.95));
    cuboid(m.part("Fabric"), vec3(-0.19, -0.2, 0.47), vec3(0.2, 0.2, 0.5));
    m
}

/// Table with two chairs under a parent node turned by 15° (exercises hierarchy + rotation).
fn dining_set(s: &mut SceneDef) {
    let set = s.node("dining_set", None, vec3(2.6, 2.0, 0.0), 15.0);
    let t = s.object(table(), Vec3::ZERO, 0.0);
    let c1 = s.object(chair("chair_1"), vec3(0.0, -0.65, 0.0), 90.0);
    let c2 = s.object(chair("chair_2"), vec3(0.0, 0.65, 0.0), -90.0);
    for c in [t, c1, c2] {
        s.attach(set, c);
    }
}

/// Open bookshelf 1.0 × 0.4 × 2.0 m with four shelves, back towards +y.
fn shelf() -> MeshDef {
    let mut m = MeshDef::new("shelf");
    let g = m.part("Wood");
    let v = vec3;
    cuboid(g, v(-0.5, -0.2, 0.0), v(-0.48, 0.2, 2.0));
    cuboid(g, v(0.48, -0.2, 0.0), v(0.5, 0.2, 2.0));
    cuboid(g, v(-0.48, 0.18, 0.0), v(0.48, 0.2, 2.0));
    for z in [0.0, 0.4, 0.8, 1.2, 1.6, 1.98] {
        cuboid(g, v(-0.48, -0.2, z), v(0.48, 0.18, z + 0.02));
    }
    m
}

/// Sofa 2.0 × 0.84 m facing +y: fabric seat, backrest and armrests on wooden feet.
fn sofa() -> MeshDef {
    let mut m = MeshDef::new("sofa");
    let v = vec3;
    let g = m.part("Fabric");
    cuboid(g, v(-1.0, -0.42, 0.1), v(1.0, 0.42, 0.45));
    cuboid(g, v(-1.0, -0.42, 0.45), v(1.0, -0.22, 0.85));
    cuboid(g, v(-1.0, -0.22, 0.45), v(-0.82, 0.42, 0.65));
    cuboid(g, v(0.82, -0.22, 0.45), v(1.0, 0.42, 0.65));
    legs(m.part("Wood"), 0.94, 0.36, 0.06, 0.1);
    m
}

/// Free-standing glass partition (1 cm thick, 1.6 m wide) on two metal feet, in the y-z plane.
fn glass_pane() -> MeshDef {
    let mut m = MeshDef::new("glass_pane");
    cuboid(m.part("Glass"), vec3(-0.005, -0.8, 0.03), vec3(0.005, 0.8, 2.0));
    for y in [-0.7, 0.7] {
        block(m.part("Metal"), vec3(0.0, y, 0.025), vec3(0.3, 0.1, 0.05));
    }
    m
}

fn furniture(s: &mut SceneDef) {
    dining_set(s);
    s.object(shelf(), vec3(4.9, 3.75, 0.0), 0.0);
    s.object(sofa(), vec3(4.3, 0.55, 0.0), 0.0);
    s.object(glass_pane(), vec3(4.8, 2.0, 0.0), 0.0);
    let mut bin = MeshDef::new("bin");
    cylinder(bin.part("Metal"), Vec3::ZERO, vec3(0.0, 0.0, 0.5), 0.18, 48);
    s.object(bin, vec3(5.7, 3.5, 0.0), 0.0);
    let mut ball = MeshDef::new("ball");
    icosphere(ball.part("Plastic"), vec3(0.0, 0.0, 0.15), Vec3::splat(0.15), 3, &|_| 0.0);
    s.object(ball, vec3(2.9, 0.8, 0.0), 0.0);
    let mut crate_box = MeshDef::new("box");
    cuboid(crate_box.part("Wood"), vec3(-0.25, -0.2, 0.0), vec3(0.25, 0.2, 0.4));
    s.object(crate_box, vec3(3.8, 3.3, 0.0), 20.0);
}

fn room() -> SceneDef {
    let mut s = SceneDef { materials: room_materials(), ..Default::default() };
    room_shell(&mut s);
    corridor(&mut s);
    furniture(&mut s);
    s
}

// ---------------------------------------------------------------------------------------------
// Scene 2: the street block.
// ---------------------------------------------------------------------------------------------

const YARD_HALF: f32 = 40.0;
/// Ground lattice cells per side (0.5 m cells); region borders below are multiples of 0.5 m.
const YARD_CELLS: usize = 160;
/// Main street along x: asphalt |y| < 4; cross street along y: asphalt |x| < 3.5.
const ROAD_Y: f32 = 4.0;
const ROAD_X: f32 = 3.5;
/// Pavements 3 m wide beyond the roads; grass beyond them.
const WALK: f32 = 3.0;

fn yard_materials() -> Vec<MaterialDef> {
    let mut sign = mat("Sign", [0.95, 0.95, 0.95], 0.0, 0.3);
    sign.retroreflective = true;
    vec![
        mat("Asphalt", [0.08, 0.08, 0.08], 0.0, 0.95),
        mat("Grass", [0.2, 0.35, 0.1], 0.0, 1.0),
        mat("Concrete", [0.5, 0.5, 0.5], 0.0, 0.9),
        mat("Brick", [0.55, 0.25, 0.18], 0.0, 0.9),
        mat("Foliage", [0.12, 0.3, 0.08], 0.0, 1.0),
        mat("Bark", [0.3, 0.2, 0.12], 0.0, 1.0),
        mat("CarPaint", [0.1, 0.2, 0.7], 0.9, 0.2),
        glass(),
        sign,
    ]
}

/// Flat ground: asphalt roads (a crossing), concrete pavements, grass elsewhere.
fn ground() -> MeshDef {
    let names = ["Asphalt", "Concrete", "Grass"];
    let mut parts: Vec<Geometry> = names.iter().map(|_| Geometry::default()).collect();
    ground_lattice(&mut parts, -YARD_HALF, YARD_HALF, YARD_CELLS, |x, y| {
        let (ax, ay) = (x.abs(), y.abs());
        if ay < ROAD_Y || ax < ROAD_X {
            0
        } else if ay < ROAD_Y + WALK || ax < ROAD_X + WALK {
            1
        } else {
            2
        }
    });
    let mut m = MeshDef::new("ground");
    m.parts = names.into_iter().zip(parts).collect();
    m
}

/// Curbs (0.2 m wide, 0.15 m high) on the pavement side of every road edge, broken at the
/// crossing.
fn curbs() -> MeshDef {
    let mut m = MeshDef::new("curbs");
    let g = m.part("Concrete");
    let (h, w, e) = (0.15, 0.2, YARD_HALF);
    for s in [-1.0f32, 1.0] {
        let (y0, y1) = if s > 0.0 { (ROAD_Y, ROAD_Y + w) } else { (-ROAD_Y - w, -ROAD_Y) };
        let (x0, x1) = if s > 0.0 { (ROAD_X, ROAD_X + w) } else { (-ROAD_X - w, -ROAD_X) };
        for (a, b) in [(-e, -ROAD_X), (ROAD_X, e)] {
            box_grid(g, vec3(a, y0, 0.0), vec3(b, y1, h), 2.0);
        }
        for (a, b) in [(-e, -ROAD_Y), (ROAD_Y, e)] {
            box_grid(g, vec3(x0, a, 0.0), vec3(x1, b, h), 2.0);
        }
    }
    m
}

/// Storey height of the buildings (m).
const STOREY: f32 = 3.0;

/// Box building of `size` (width x, depth y, height z) standing on its node's origin, with one
/// glass pane per window (1.2 × 1.5 m, about every 2.5 m on each facade and storey).
fn building(name: &str, size: Vec3, facade: &'static str) -> MeshDef {
    let mut m = MeshDef::new(name);
    let half = vec3(size.x / 2.0, size.y / 2.0, 0.0);
    box_grid(m.part(facade), -half, half + Vec3::Z * size.z, STOREY);
    let g = m.part("Glass");
    for storey in 0..(size.z / STOREY).floor() as usize {
        let sill = storey as f32 * STOREY + 0.9;
        for along in 0..2 {
            for side in [-1.0, 1.0] {
                window_row(g, half, along, side, sill);
            }
        }
    }
    m
}

/// Panes 3 cm thick set 1 cm into the facade at `side · half[normal]`, so no glass face
/// coincides with a wall face; `along` is the facade's horizontal axis.
fn window_row(g: &mut Geometry, half: Vec3, along: usize, side: f32, sill: f32) {
    let normal = 1 - along;
    let len = 2.0 * half[along];
    let count = ((len - 1.0) / 2.5).floor().max(1.0) as usize;
    let pitch = len / count as f32;
    let face = side * half[normal];
    let (n0, n1) = if side > 0.0 { (face - 0.01, face + 0.02) } else { (face - 0.02, face + 0.01) };
    for i in 0..count {
        let c = -half[along] + pitch * (i as f32 + 0.5);
        let (mut lo, mut hi) = (Vec3::Z * sill, Vec3::Z * (sill + 1.5));
        (lo[along], hi[along], lo[normal], hi[normal]) = (c - 0.6, c + 0.6, n0, n1);
        cuboid(g, lo, hi);
    }
}

/// (name, footprint centre, size, facade material); all clear of streets and trees.
const BUILDINGS: [(&str, [f32; 2], [f32; 3], &str); 6] = [
    ("building_1", [19.0, 18.0], [14.0, 12.0, 12.0], "Brick"),
    ("building_2", [33.5, 24.0], [9.0, 24.0, 9.0], "Concrete"),
    ("building_3", [-23.0, 21.0], [22.0, 14.0, 15.0], "Concrete"),
    ("building_4", [-22.0, -21.5], [16.0, 17.0, 10.0], "Brick"),
    ("building_5", [21.0, -23.0], [18.0, 18.0, 18.0], "Concrete"),
    ("building_6", [35.0, -18.0], [6.0, 12.0, 6.0], "Brick"),
];

fn buildings(s: &mut SceneDef) {
    for (name, [x, y], size, facade) in BUILDINGS {
        s.object(building(name, Vec3::from_array(size), facade), vec3(x, y, 0.0), 0.0);
    }
}

/// Tree: trunk cylinder (Bark) into a lumpy, slightly squashed icosphere crown (Foliage) of
/// 5120 triangles; sizes and lumps come from `rng`.
fn tree(name: &str, rng: &mut Lcg) -> MeshDef {
    let trunk_h = rng.range(1.8, 3.0);
    let trunk_r = rng.range(0.12, 0.2);
    let crown_r = rng.range(1.5, 2.3);
    let squash = rng.range(0.85, 1.1);
    let ph = [rng.range(0.0, TAU), rng.range(0.0, TAU), rng.range(0.0, TAU)];
    let bump =
        move |d: Vec3| 0.07 * ((4.0 * d.x + ph[0]).sin() * (5.0 * d.y + ph[1]).sin() + 0.6 * (7.0 * d.z + ph[2]).sin());
    let mut m = MeshDef::new(name);
    cylinder(m.part("Bark"), Vec3::ZERO, Vec3::Z * (trunk_h + 0.5 * crown_r), trunk_r, 24);
    let centre = Vec3::Z * (trunk_h + 0.9 * crown_r * squash);
    icosphere(m.part("Foliage"), centre, vec3(crown_r, crown_r, crown_r * squash), 4, &bump);
    m
}

/// 28 street trees on the grass verges: 10 along each side of the main street, 4 along each
/// side of the cross street, jittered deterministically.
fn trees(s: &mut SceneDef) {
    let mut spots: Vec<(f32, f32)> = Vec::new();
    for x in [-36.0, -29.0, -22.0, -15.0, -9.0, 9.0, 15.0, 22.0, 29.0, 36.0] {
        spots.extend([(x, 8.8), (x, -8.8)]);
    }
    for y in [-30.0, -18.0, 18.0, 30.0] {
        spots.extend([(8.3, y), (-8.3, y)]);
    }
    let group = s.node("trees", None, Vec3::ZERO, 0.0);
    let mut rng = Lcg(0x5eed_7ee5);
    for (i, (x, y)) in spots.into_iter().enumerate() {
        let along_x = y.abs() > 8.0 && x.abs() > 8.5;
        let (jx, jy) = (rng.range(-0.8, 0.8), rng.range(-0.3, 0.3));
        let (dx, dy) = if along_x { (jx, jy) } else { (jy, jx) };
        let mesh = tree(&format!("tree_{:02}", i + 1), &mut rng);
        let n = s.object(mesh, vec3(x + dx, y + dy, 0.0), 0.0);
        s.attach(group, n);
    }
}

/// Car 4.4 × 1.8 × 1.45 m facing +x: painted body and roof over a glass cabin, four tyres
/// (tyres use the dark "Asphalt" material).
fn car() -> MeshDef {
    let mut m = MeshDef::new("car");
    let v = vec3;
    let paint = m.part("CarPaint");
    cuboid(paint, v(-2.2, -0.9, 0.3), v(2.2, 0.9, 0.95));
    cuboid(paint, v(-1.15, -0.82, 1.4), v(1.05, 0.82, 1.45));
    cuboid(m.part("Glass"), v(-1.1, -0.8, 0.94), v(1.0, 0.8, 1.41));
    for (x, y) in [(1.4, 0.7), (-1.4, 0.7), (1.4, -0.7), (-1.4, -0.7)] {
        cylinder(m.part("Asphalt"), v(x, y, 0.34), v(0.0, 0.24 * f32::signum(y), 0.0), 0.33, 32);
    }
    m
}

/// Five parked cars sharing one mesh (exercises mesh instancing), two turned by 180°.
fn cars(s: &mut SceneDef) {
    let mesh = s.add_mesh(car());
    let group = s.node("cars", None, Vec3::ZERO, 0.0);
    let spots = [(-24.0, -2.9, 0.0), (-17.0, -2.9, 0.0), (15.0, -2.9, 0.0), (13.0, 2.9, 180.0), (24.0, 2.9, 180.0)];
    for (i, (x, y, yaw)) in spots.into_iter().enumerate() {
        let n = s.node(&format!("car_{}", i + 1), Some(mesh), vec3(x, y, 0.0), yaw);
        s.attach(group, n);
    }
}

/// Street lamp 6 m tall (concrete), arm and head along +x, glass lens underneath.
fn street_lamp() -> MeshDef {
    let mut m = MeshDef::new("street_lamp");
    let v = vec3;
    let c = m.part("Concrete");
    block(c, v(0.0, 0.0, 0.15), v(0.3, 0.3, 0.3));
    cylinder(c, v(0.0, 0.0, 0.25), v(0.0, 0.0, 5.75), 0.08, 24);
    cuboid(c, v(0.0, -0.05, 5.85), v(1.6, 0.05, 5.95));
    cuboid(c, v(1.2, -0.18, 5.75), v(1.8, 0.18, 5.9));
    cuboid(m.part("Glass"), v(1.25, -0.15, 5.73), v(1.75, 0.15, 5.76));
    m
}

/// Six lamps on the pavements of the main street, arms over the road.
fn lamps(s: &mut SceneDef) {
    let mesh = s.add_mesh(street_lamp());
    let group = s.node("street_lamps", None, Vec3::ZERO, 0.0);
    let spots = [
        (-30.0, 4.7, -90.0),
        (-12.0, 4.7, -90.0),
        (12.0, 4.7, -90.0),
        (30.0, 4.7, -90.0),
        (-21.0, -4.7, 90.0),
        (21.0, -4.7, 90.0),
    ];
    for (i, (x, y, yaw)) in spots.into_iter().enumerate() {
        let n = s.node(&format!("street_lamp_{}", i + 1), Some(mesh), vec3(x, y, 0.0), yaw);
        s.attach(group, n);
    }
}

/// Wooden fence (material "Bark") along x from `x0` to `x1`: 1.2 m posts every ≈2 m, two rails
/// on the +y side.
fn fence(x0: f32, x1: f32) -> MeshDef {
    let mut m = MeshDef::new("fence");
    let g = m.part("Bark");
    let n = ((x1 - x0) / 2.0).round() as usize;
    for x in steps(x0, x1, n) {
        block(g, vec3(x, 0.0, 0.6), vec3(0.08, 0.08, 1.2));
    }
    for z in [0.4, 1.0] {
        box_grid(g, vec3(x0, 0.03, z - 0.04), vec3(x1, 0.06, z + 0.04), 2.0);
    }
    m
}

/// Octagonal retro-reflective sign plate (0.7 m across, facing −x) on a 2.9 m post.
fn traffic_sign() -> MeshDef {
    let mut m = MeshDef::new("traffic_sign");
    cylinder(m.part("Concrete"), Vec3::ZERO, Vec3::Z * 2.9, 0.04, 16);
    cylinder(m.part("Sign"), vec3(-0.03, 0.0, 2.45), vec3(-0.02, 0.0, 0.0), 0.35, 8);
    m
}

fn yard() -> SceneDef {
    let mut s = SceneDef { materials: yard_materials(), ..Default::default() };
    s.object(ground(), Vec3::ZERO, 0.0);
    s.object(curbs(), Vec3::ZERO, 0.0);
    buildings(&mut s);
    trees(&mut s);
    cars(&mut s);
    lamps(&mut s);
    s.object(fence(-38.0, -10.0), vec3(0.0, -7.7, 0.0), 0.0);
    s.object(traffic_sign(), vec3(-5.2, -5.2, 0.0), 0.0);
    s
}

// ---------------------------------------------------------------------------------------------
// Writing binary glTF.
// ---------------------------------------------------------------------------------------------

/// z-up (x, y, z) → glTF y-up (x, z, −y), a proper rotation, so winding is kept.
fn to_gltf(v: Vec3) -> [f32; 3] {
    [v.x, v.z, -v.y + 0.0] // + 0.0 folds −0.0 into +0.0
}

/// The same rotation applied to a quaternion's axis.
fn quat_to_gltf(q: Quat) -> [f32; 4] {
    [q.x, q.z, -q.y + 0.0, q.w]
}

fn material_json(m: &MaterialDef) -> Result<json::Material> {
    use json::extensions::material as ext;
    use json::material::{AlphaMode, PbrBaseColorFactor, PbrMetallicRoughness, StrengthFactor};
    #[allow(clippy::needless_update)] // other enabled KHR_materials_* features add fields
    let extensions = m.transmission.map(|factor| ext::Material {
        transmission: Some(ext::Transmission {
            transmission_factor: ext::TransmissionFactor(factor),
            transmission_texture: None,
            extras: Default::default(),
        }),
        ..Default::default()
    });
    let extras = match m.retroreflective {
        true => Some(serde_json::value::to_raw_value(&serde_json::json!({ "retroreflective": true }))?),
        false => None,
    };
    Ok(json::Material {
        name: Some(m.name.into()),
        alpha_mode: Valid(if m.transmission.is_some() { AlphaMode::Blend } else { AlphaMode::Opaque }),
        pbr_metallic_roughness: PbrMetallicRoughness {
            base_color_factor: PbrBaseColorFactor(m.rgba),
            metallic_factor: StrengthFactor(m.metallic),
            roughness_factor: StrengthFactor(m.roughness),
            ..Default::default()
        },
        extensions,
        extras,
        ..Default::default()
    })
}

/// Appends `bytes` to the single buffer as a new view.
fn push_view(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    bytes: Vec<u8>,
    target: json::buffer::Target,
) -> json::Index<json::buffer::View> {
    let offset = bin.len();
    bin.extend_from_slice(&bytes);
    root.push(json::buffer::View {
        buffer: json::Index::new(0),
        byte_length: USize64::from(bytes.len()),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        name: None,
        target: Some(Valid(target)),
        extensions: None,
        extras: Default::default(),
    })
}

fn push_accessor(
    root: &mut json::Root,
    view: json::Index<json::buffer::View>,
    count: usize,
    (component, type_): (json::accessor::ComponentType, json::accessor::Type),
    bounds: Option<([f32; 3], [f32; 3])>,
) -> json::Index<json::Accessor> {
    root.push(json::Accessor {
        buffer_view: Some(view),
        byte_offset: None,
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: Default::default(),
        type_: Valid(type_),
        min: bounds.map(|(lo, _)| json::Value::from(lo.to_vec())),
        max: bounds.map(|(_, hi)| json::Value::from(hi.to_vec())),
        name: None,
        normalized: false,
        sparse: None,
    })
}

/// One primitive: u32 indices and f32 VEC3 positions (glTF frame) with exact min/max.
fn push_primitive(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    g: &Geometry,
    material: json::Index<json::Material>,
) -> json::mesh::Primitive {
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;
    let pts: Vec<[f32; 3]> = g.positions.iter().map(|&p| to_gltf(p)).collect();
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in &pts {
        for k in 0..3 {
            (lo[k], hi[k]) = (lo[k].min(p[k]), hi[k].max(p[k]));
        }
    }
    let pos_bytes = pts.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    let view = push_view(root, bin, pos_bytes, Target::ArrayBuffer);
    let positions = push_accessor(root, view, pts.len(), (ComponentType::F32, Type::Vec3), Some((lo, hi)));
    let idx_bytes = g.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let view = push_view(root, bin, idx_bytes, Target::ElementArrayBuffer);
    let indices = push_accessor(root, view, g.indices.len(), (ComponentType::U32, Type::Scalar), None);
    json::mesh::Primitive {
        attributes: BTreeMap::from([(Valid(json::mesh::Semantic::Positions), positions)]),
        extensions: None,
        extras: Default::default(),
        indices: Some(indices),
        material: Some(material),
        mode: Valid(json::mesh::Mode::Triangles),
        targets: None,
    }
}

fn push_mesh(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    mesh: &MeshDef,
    materials: &HashMap<&str, json::Index<json::Material>>,
) -> Result<json::Index<json::Mesh>> {
    let mut primitives = Vec::new();
    for (material, g) in mesh.parts.iter().filter(|(_, g)| g.triangles() > 0) {
        let m = *materials.get(material).ok_or_else(|| format!("mesh {}: unknown material {material}", mesh.name))?;
        primitives.push(push_primitive(root, bin, g, m));
    }
    Ok(root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some(mesh.name.clone()),
        primitives,
        weights: None,
    }))
}

fn push_node(root: &mut json::Root, n: &NodeDef, meshes: &[json::Index<json::Mesh>]) -> json::Index<json::Node> {
    let children: Vec<_> = n.children.iter().map(|&c| json::Index::new(c as u32)).collect();
    root.push(json::Node {
        name: Some(n.name.clone()),
        mesh: n.mesh.map(|m| meshes[m]),
        translation: (n.translation != Vec3::ZERO).then(|| to_gltf(n.translation)),
        rotation: (n.yaw_deg != 0.0)
            .then(|| json::scene::UnitQuaternion(quat_to_gltf(Quat::from_rotation_z(n.yaw_deg.to_radians())))),
        children: (!children.is_empty()).then_some(children),
        ..Default::default()
    })
}

/// The whole document: materials, meshes, nodes (glTF node i = `scene.nodes[i]`), one scene.
fn document(scene: &SceneDef) -> Result<(json::Root, Vec<u8>)> {
    let mut root = json::Root::default();
    root.asset.generator = Some("rangesim examples/make_scenes.rs".into());
    let mut bin = Vec::new();
    root.push(json::Buffer {
        byte_length: USize64(0),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let mut materials = HashMap::new();
    for m in &scene.materials {
        let index = root.push(material_json(m)?);
        materials.insert(m.name, index);
    }
    if scene.materials.iter().any(|m| m.transmission.is_some()) {
        root.extensions_used.push("KHR_materials_transmission".into());
    }
    let meshes =
        scene.meshes.iter().map(|m| push_mesh(&mut root, &mut bin, m, &materials)).collect::<Result<Vec<_>>>()?;
    for n in &scene.nodes {
        push_node(&mut root, n, &meshes);
    }
    let nodes = scene.roots().into_iter().map(|i| json::Index::new(i as u32)).collect();
    let s =
        root.push(json::Scene { extensions: None, extras: Default::default(), name: Some("default".into()), nodes });
    root.scene = Some(s);
    root.buffers[0].byte_length = USize64::from(bin.len());
    Ok((root, bin))
}

fn write_glb(scene: &SceneDef, path: &Path) -> Result<()> {
    let (root, bin) = document(scene)?;
    let json_bytes = json::serialize::to_vec(&root)?;
    let pad4 = |n: usize| n.div_ceil(4) * 4;
    let length = (12 + 8 + pad4(json_bytes.len()) + 8 + pad4(bin.len())) as u32;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length },
        json: Cow::Owned(json_bytes),
        bin: Some(Cow::Owned(bin)),
    };
    let mut file = std::io::BufWriter::new(fs::File::create(path)?);
    glb.to_writer(&mut file)?;
    std::io::Write::flush(&mut file)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Reading back and checking.
// ---------------------------------------------------------------------------------------------

/// What `gltf::import` finds in a written file, triangles in world z-up.
#[derive(Default)]
struct Readback {
    bytes: u64,
    unique_triangles: usize,
    triangles: Vec<[Vec3; 3]>,
    /// Index into `node_names` of the node each triangle belongs to.
    owner: Vec<usize>,
    node_names: Vec<String>,
    material_names: Vec<String>,
    extensions_used: Vec<String>,
}

fn primitive_triangles(p: &gltf::Primitive, buffers: &[gltf::buffer::Data]) -> Result<Vec<[Vec3; 3]>> {
    if p.mode() != gltf::mesh::Mode::Triangles {
        return Err("primitive is not in TRIANGLES mode".into());
    }
    let reader = p.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let pos: Vec<Vec3> = reader.read_positions().ok_or("primitive without POSITION")?.map(Vec3::from).collect();
    let idx: Vec<u32> = reader.read_indices().ok_or("primitive without indices")?.into_u32().collect();
    let at = |i: u32| pos.get(i as usize).copied().ok_or("index out of range");
    idx.chunks_exact(3).map(|t| Ok([at(t[0])?, at(t[1])?, at(t[2])?])).collect()
}

/// glTF y-up back to z-up, as rangesim's loader does: (x, y, z) → (x, −z, y).
fn from_gltf(v: Vec3) -> Vec3 {
    vec3(v.x, -v.z, v.y)
}

fn collect(node: &gltf::Node, parent: Mat4, buffers: &[gltf::buffer::Data], rb: &mut Readback) -> Result<()> {
    let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    rb.node_names.push(node.name().unwrap_or("").to_string());
    if let Some(mesh) = node.mesh() {
        for p in mesh.primitives() {
            for t in primitive_triangles(&p, buffers)? {
                rb.triangles.push(t.map(|v| from_gltf(world.transform_point3(v))));
                rb.owner.push(rb.node_names.len() - 1);
            }
        }
    }
    node.children().try_for_each(|c| collect(&c, world, buffers, rb))
}

fn read_back(path: &Path) -> Result<Readback> {
    let mut rb = Readback { bytes: fs::metadata(path)?.len(), ..Default::default() };
    let (doc, buffers, _) = gltf::import(path).map_err(|e| format!("{}: {e}", path.display()))?;
    for mesh in doc.meshes() {
        for p in mesh.primitives() {
            rb.unique_triangles += primitive_triangles(&p, &buffers)?.len();
        }
    }
    rb.material_names = doc.materials().map(|m| m.name().unwrap_or("").to_string()).collect();
    rb.extensions_used = doc.extensions_used().map(str::to_string).collect();
    let scene = doc.default_scene().ok_or("no default scene")?;
    scene.nodes().try_for_each(|n| collect(&n, Mat4::IDENTITY, &buffers, &mut rb))?;
    Ok(rb)
}

/// Ray–triangle distance (Möller–Trumbore, both sides), if hit at t > 0.
fn intersect(o: Vec3, d: Vec3, [a, b, c]: &[Vec3; 3]) -> Option<f32> {
    let (e1, e2) = (*b - *a, *c - *a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let s = o - *a;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0).then_some(t)
}

/// What a coarse 32 × 24 ray grid over the camera's field of view sees from one pose.
struct View {
    position: Vec3,
    yaw_deg: f32,
    hit_fraction: f32,
    nearest_m: f32,
    median_m: f32,
    seen: Vec<String>,
}

fn look(rb: &Readback, cam: &Camera, position: Vec3, yaw_deg: f32) -> View {
    let (sin, cos) = yaw_deg.to_radians().sin_cos();
    let (fwd, left) = (vec3(cos, sin, 0.0), vec3(-sin, cos, 0.0));
    let tan_h = (CAMERA_HFOV_DEG.to_radians() / 2.0).tan();
    let tan_v = tan_h * CAMERA_HEIGHT as f32 / CAMERA_WIDTH as f32;
    let (nx, ny) = (32, 24);
    let (mut dists, mut seen) = (Vec::new(), std::collections::BTreeSet::new());
    for j in 0..ny {
        for i in 0..nx {
            let (u, v) = ((i as f32 + 0.5) / nx as f32 * 2.0 - 1.0, 1.0 - (j as f32 + 0.5) / ny as f32 * 2.0);
            let d = (fwd - left * (u * tan_h) + Vec3::Z * (v * tan_v)).normalize();
            let hit = (0..rb.triangles.len())
                .filter_map(|k| intersect(position, d, &rb.triangles[k]).map(|t| (t, k)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((t, k)) = hit.filter(|h| h.0 <= cam.max_range_m) {
                dists.push(t);
                seen.insert(rb.node_names[rb.owner[k]].clone());
            }
        }
    }
    dists.sort_by(f32::total_cmp);
    let hit_fraction = dists.len() as f32 / (nx * ny) as f32;
    let nearest_m = dists.first().copied().unwrap_or(f32::NAN);
    let median_m = dists.get(dists.len() / 2).copied().unwrap_or(f32::NAN);
    View { position, yaw_deg, hit_fraction, nearest_m, median_m, seen: seen.into_iter().collect() }
}

// ---------------------------------------------------------------------------------------------
// Scene files, README and the driver.
// ---------------------------------------------------------------------------------------------

const CAMERA_WIDTH: u32 = 640;
const CAMERA_HEIGHT: u32 = 480;
const CAMERA_HFOV_DEG: f32 = 90.0;

/// The scene file's camera "front": its mount on the rig, and the rig's drive in the first
/// second (the rig starts at the origin facing +x). Rotations are yaw only (roll = pitch = 0).
struct Camera {
    mount: Vec3,
    mount_yaw_deg: f32,
    /// Path length driven in 1 s, m.
    drive_m: f32,
    /// Heading change over it, °: the rig drives a circular arc (a path a wheeled base can
    /// follow: it never moves sideways), straight when 0.
    turn_deg: f32,
    max_range_m: f32,
}

/// Keyframes of an arc: one every 0.1 s (two for a straight drive).
const ARC_STEPS: u32 = 10;

impl Camera {
    /// The rig's keyframes (t s, position, yaw °) along its drive.
    fn keyframes(&self) -> Vec<(f32, Vec3, f32)> {
        let steps = if self.turn_deg == 0.0 { 1 } else { ARC_STEPS };
        (0..=steps)
            .map(|k| {
                let s = k as f32 / steps as f32;
                let turn = (s * self.turn_deg).to_radians();
                let p = if self.turn_deg == 0.0 {
                    vec3(s * self.drive_m, 0.0, 0.0)
                } else {
                    let r = self.drive_m / self.turn_deg.to_radians();
                    vec3(r * turn.sin(), r * (1.0 - turn.cos()), 0.0)
                };
                (s, p, s * self.turn_deg)
            })
            .collect()
    }

    /// The rig pose (position, yaw °) at t = 1 s.
    fn end(&self) -> (Vec3, f32) {
        let (_, p, yaw) = *self.keyframes().last().expect("at least two keyframes");
        (p, yaw)
    }

    /// Sensor world poses (position, yaw°) at the first and the last keyframe: rig pose ∘ mount
    /// pose.
    fn world_poses(&self) -> [(Vec3, f32); 2] {
        let at =
            |t: Vec3, yaw: f32| (t + Quat::from_rotation_z(yaw.to_radians()) * self.mount, yaw + self.mount_yaw_deg);
        let (end, yaw) = self.end();
        [at(Vec3::ZERO, 0.0), at(end, yaw)]
    }
}

struct SceneSpec {
    name: &'static str,
    /// Comment lines at the top of the scene file (and the README's description).
    about: &'static str,
    build: fn() -> SceneDef,
    camera: Camera,
    frames: u32,
    /// Allowed range of triangles (unique and instanced).
    triangles: (usize, usize),
    /// Least fraction of the camera check's rays that must hit within range.
    min_hit_fraction: f32,
    /// The camera must stay inside this z-up box (x, y) at every keyframe.
    keep_inside: ([f32; 2], [f32; 2]),
    /// More `[[sensor]]` tables after the camera (lidars on the same rig).
    more_sensors: &'static str,
    /// `[material."Name"]` tables naming each material's semantic class.
    classes: &'static str,
}

/// The room's materials as semantic classes (indoor names of its own: ids from 1000).
const ROOM_CLASSES: &str = "
[material.\"Wall\"]
class = \"wall\"

[material.\"Floor\"]
class = \"floor\"

[material.\"Ceiling\"]
class = \"ceiling\"

[material.\"Wood\"]
class = \"furniture\"

[material.\"Fabric\"]
class = \"furniture\"

[material.\"Metal\"]
class = \"furniture\"

[material.\"Plastic\"]
class = \"furniture\"
";

/// The yard's materials as SemanticKITTI classes.
const YARD_CLASSES: &str = "
[material.\"Asphalt\"]
class = \"road\"

[material.\"Grass\"]
class = \"terrain\"

[material.\"Concrete\"]
class = \"sidewalk\"

[material.\"Brick\"]
class = \"building\"

[material.\"Foliage\"]
class = \"vegetation\"

[material.\"Bark\"]
class = \"trunk\"

[material.\"CarPaint\"]
class = \"car\"

[material.\"Sign\"]
class = \"traffic-sign\"
";

const ROOM_LIDARS: &str = "
[[sensor]]
name = \"top\"
kind = \"lidar\"
preset = \"vlp16\"
translation = [0.8, 0.8, 1.5]

[[sensor]]
name = \"planar\"
kind = \"lidar\"
preset = \"sick_lms200\"
translation = [0.8, 0.8, 0.3]
returns = \"dual\"

[[sensor]]
name = \"sonar\"
kind = \"sonar\"
preset = \"polaroid6500\"
translation = [0.8, 0.8, 0.5]
ring = { count = 16, radius_m = 0.2 }

[[sensor]]
name = \"kinect\"
kind = \"structured_light\"
preset = \"kinect_v1\"
translation = [0.8, 0.8, 1.0]
rotation_deg = [0.0, 0.0, 30.0]

[[sensor]]
name = \"ir\"
kind = \"ir_proximity\"
preset = \"sharp_gp2y0a21yk\"
translation = [0.8, 0.8, 0.2]
ring = { count = 8, radius_m = 0.15 }

[[sensor]]
name = \"odom\"
kind = \"odometry\"
";

const YARD_LIDARS: &str = "
[[sensor]]
name = \"roof\"
kind = \"lidar\"
preset = \"hdl64e\"
translation = [-34.0, -1.2, 2.0]
";

const ROOM_ABOUT: &str = "\
# Indoor room, 6 x 4 x 2.7 m (z up, x east, y north; interior x 0..6, y 0..4, floor z = 0),
# walls 0.1 m thick. A glass window in the north wall (x 2.2..3.6, z 0.9..2.1) and a doorway
# (0.9 x 2.1 m) in the east wall into a closed corridor 1.5 m wide and 4 m long (x 6.1..10.1).
# Furniture: table and two chairs (\"dining_set\", turned 15 deg), bookshelf, sofa, metal bin,
# red ball, wooden box, and a free-standing 1 cm glass partition at x = 4.8 in front of the
# doorway. The camera stands near the south-west corner at 1.2 m and looks north-east across
# the room, through the glass partition towards the doorway; the rig drives a 0.5 m arc
# east, turning 10 deg left in 1 s (a path a wheeled base can follow), and carries lidars, a
# sonar ring, a Kinect, a ring of infrared proximity sensors and wheel odometry.";

const YARD_ABOUT: &str = "\
# Street block, 80 x 80 m centred on the origin (z up, x east, y north): an east-west main
# street (asphalt, |y| < 4 m) crossing a north-south street (|x| < 3.5 m), 3 m concrete
# pavements with 15 cm curbs, grass beyond; six buildings (brick or concrete) with glass
# windows, 28 trees, five parked cars, six street lamps, a wooden fence and a retro-reflective
# traffic sign; over 200 000 triangles. Tyres use \"Asphalt\", posts \"Concrete\", the fence \"Bark\". The camera stands in the eastbound lane at the west
# end, 1.8 m up, and looks east along the main street.";

fn specs() -> [SceneSpec; 2] {
    [
        SceneSpec {
            name: "room",
            about: ROOM_ABOUT,
            build: room,
            camera: Camera {
                mount: vec3(0.8, 0.8, 1.2),
                mount_yaw_deg: 30.0,
                drive_m: 0.5,
                turn_deg: 10.0,
                max_range_m: 20.0,
            },
            frames: 3,
            triangles: (8_000, 15_000),
            min_hit_fraction: 1.0,
            keep_inside: ([0.3, 0.3], [5.7, 3.7]),
            more_sensors: ROOM_LIDARS,
            classes: ROOM_CLASSES,
        },
        SceneSpec {
            name: "yard",
            about: YARD_ABOUT,
            build: yard,
            camera: Camera {
                mount: vec3(-34.0, -1.2, 1.8),
                mount_yaw_deg: 0.0,
                drive_m: 5.0,
                turn_deg: 0.0,
                max_range_m: 120.0,
            },
            frames: 1,
            triangles: (200_000, usize::MAX),
            min_hit_fraction: 0.4,
            keep_inside: ([-40.0, -4.0], [40.0, 4.0]),
            more_sensors: YARD_LIDARS,
            classes: YARD_CLASSES,
        },
    ]
}

/// A TOML / README vector: shortest exact form for the written numbers, 3 decimals otherwise.
fn v3(v: Vec3) -> String {
    let f = |x: f32| {
        if (x * 1000.0).fract() == 0.0 {
            format!("{x:?}")
        } else {
            format!("{x:.3}")
        }
    };
    format!("[{}, {}, {}]", f(v.x), f(v.y), f(v.z))
}

fn scene_toml(spec: &SceneSpec) -> String {
    let (c, name) = (&spec.camera, spec.name);
    format!(
        "# rangesim example scene \"{name}\", generated by examples/make_scenes.rs (see README.md).
{about}

name = \"{name}\"

[[mesh]]
path = \"{name}.glb\"
up = \"y\"

[material.\"Glass\"]
reflectivity = 0.08
transmission = 0.9
{classes}
[[sensor]]
name = \"front\"
kind = \"camera\"
translation = {mount}
rotation_deg = [0.0, 0.0, {yaw:?}]
width = {CAMERA_WIDTH}
height = {CAMERA_HEIGHT}
hfov_deg = {CAMERA_HFOV_DEG:?}
max_range_m = {range:?}
{more}
[trajectory]
rate_hz = 10.0
{keyframes}
[run]
frames = {frames}
seed = 1
",
        about = spec.about,
        mount = v3(c.mount),
        yaw = c.mount_yaw_deg,
        range = c.max_range_m,
        keyframes = keyframes_toml(c),
        frames = spec.frames,
        more = spec.more_sensors,
        classes = spec.classes,
    )
}

/// The `[[trajectory.keyframe]]` tables of the rig's drive.
fn keyframes_toml(c: &Camera) -> String {
    c.keyframes()
        .iter()
        .map(|(t, p, yaw)| {
            // An arc's points to the micrometre, so its chords stay true to it.
            let at = if c.turn_deg == 0.0 { v3(*p) } else { v6(*p) };
            format!("\n[[trajectory.keyframe]]\nt = {t:.1}\ntranslation = {at}\nrotation_deg = [0.0, 0.0, {yaw:.1}]\n")
        })
        .collect()
}

/// A TOML vector to the micrometre.
fn v6(v: Vec3) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", v.x, v.y, v.z)
}

/// What one generated scene ended up as, for the console and the README.
struct Made {
    name: &'static str,
    about: &'static str,
    unique: usize,
    instanced: usize,
    bytes: u64,
    views: Vec<View>,
    rig: String,
    nodes: String,
    materials: String,
}

/// Checks the read-back file against the scene description and the spec; `Err` says what is off.
fn check(spec: &SceneSpec, scene: &SceneDef, rb: &Readback, views: &[View]) -> std::result::Result<(), String> {
    let (lo, hi) = spec.triangles;
    let instanced = rb.triangles.len();
    if rb.unique_triangles != scene.unique_triangles() || instanced != scene.instanced_triangles() {
        return Err(format!(
            "read back {} / {instanced} triangles, built {} / {}",
            rb.unique_triangles,
            scene.unique_triangles(),
            scene.instanced_triangles()
        ));
    }
    if !(lo..=hi).contains(&rb.unique_triangles) || !(lo..=hi).contains(&instanced) {
        return Err(format!("{} unique / {instanced} instanced triangles, allowed {lo}..={hi}", rb.unique_triangles));
    }
    if rb.bytes >= MAX_FILE_BYTES {
        return Err(format!("{} bytes, must stay under {MAX_FILE_BYTES}", rb.bytes));
    }
    let names: Vec<&str> = scene.materials.iter().map(|m| m.name).collect();
    if rb.material_names != names || !rb.extensions_used.iter().any(|e| e == "KHR_materials_transmission") {
        return Err(format!("materials {:?}, extensions {:?}", rb.material_names, rb.extensions_used));
    }
    let ([x0, y0], [x1, y1]) = spec.keep_inside;
    for v in views {
        let p = v.position;
        if !(x0..=x1).contains(&p.x) || !(y0..=y1).contains(&p.y) {
            return Err(format!("camera at {p} leaves x {x0}..{x1}, y {y0}..{y1}"));
        }
        if v.hit_fraction < spec.min_hit_fraction || v.nearest_m.is_nan() || v.nearest_m < 0.5 {
            return Err(format!(
                "camera at {p}: {:.0}% of rays hit, nearest {:.2} m",
                v.hit_fraction * 100.0,
                v.nearest_m
            ));
        }
    }
    Ok(())
}

fn make(spec: &SceneSpec, out: &Path) -> Result<Made> {
    let scene = (spec.build)();
    let path = out.join(format!("{}.glb", spec.name));
    write_glb(&scene, &path)?;
    let rb = read_back(&path)?;
    let views: Vec<View> = spec.camera.world_poses().iter().map(|&(p, yaw)| look(&rb, &spec.camera, p, yaw)).collect();
    check(spec, &scene, &rb, &views).map_err(|e| format!("{}: {e}", path.display()))?;
    fs::write(out.join(format!("{}.toml", spec.name)), scene_toml(spec))?;
    let made = Made {
        name: spec.name,
        about: spec.about,
        unique: rb.unique_triangles,
        instanced: rb.triangles.len(),
        bytes: rb.bytes,
        views,
        rig: rig_line(spec),
        nodes: node_list(&scene),
        materials: material_table(&scene.materials),
    };
    println!("{}: {} triangles ({} with instances), {} bytes", path.display(), made.unique, made.instanced, made.bytes);
    for v in &made.views {
        println!("  {}", view_line(v));
    }
    Ok(made)
}

fn rig_line(spec: &SceneSpec) -> String {
    let c = &spec.camera;
    format!(
        "Scene file: camera `front` ({CAMERA_WIDTH} × {CAMERA_HEIGHT}, hfov {CAMERA_HFOV_DEG}°, max range {} m) mounted at {} \
         with yaw {}° on the rig; the rig starts at the origin and drives {} m in 1 s ({}), to {} with yaw {}°; \
         {} frame(s) at 10 Hz, seed 1. `Glass` is overridden to reflectivity 0.08, transmission 0.9.",
        c.max_range_m,
        v3(c.mount),
        c.mount_yaw_deg,
        c.drive_m,
        if c.turn_deg == 0.0 { "straight".to_string() } else { format!("an arc turning {}°", c.turn_deg) },
        v3(c.end().0),
        c.end().1,
        spec.frames
    )
}

fn view_line(v: &View) -> String {
    format!(
        "camera at {} yaw {}°: {:.0}% of rays hit, nearest {:.2} m, median {:.2} m; sees {}",
        v3(v.position),
        v.yaw_deg,
        v.hit_fraction * 100.0,
        v.nearest_m,
        v.median_m,
        v.seen.join(", ")
    )
}

/// Markdown list of the node hierarchy; long groups of leaf nodes go on one line.
fn node_list(scene: &SceneDef) -> String {
    fn item(s: &SceneDef, i: usize, depth: usize, out: &mut String) {
        let n = &s.nodes[i];
        let mesh = n.mesh.map_or(String::new(), |m| {
            format!(" — mesh `{}`, {} triangles", s.meshes[m].name, s.meshes[m].triangles())
        });
        let turn = if n.yaw_deg != 0.0 { format!(", turned {}°", n.yaw_deg) } else { String::new() };
        out.push_str(&format!("{}- `{}`{mesh}{turn}\n", "  ".repeat(depth), n.name));
        if n.children.len() > 3 {
            out.push_str(&format!("{}- {}\n", "  ".repeat(depth + 1), leaf_group(s, &n.children)));
        } else {
            n.children.iter().for_each(|&c| item(s, c, depth + 1, out));
        }
    }
    let mut out = String::new();
    scene.roots().into_iter().for_each(|r| item(scene, r, 0, &mut out));
    out
}

/// One line for many leaf nodes: their names and what meshes they use.
fn leaf_group(s: &SceneDef, children: &[usize]) -> String {
    let names: Vec<String> = children.iter().map(|&c| format!("`{}`", s.nodes[c].name)).collect();
    let meshes: Vec<usize> = children.iter().filter_map(|&c| s.nodes[c].mesh).collect();
    let tris: usize = meshes.iter().map(|&m| s.meshes[m].triangles()).sum();
    let turned = children.iter().filter(|&&c| s.nodes[c].yaw_deg != 0.0).count();
    let shared = meshes.windows(2).all(|w| w[0] == w[1]);
    let uses = match (meshes.first(), shared) {
        (Some(&m), true) => {
            format!("instances of one mesh `{}` ({} triangles each)", s.meshes[m].name, s.meshes[m].triangles())
        }
        _ => format!("each with its own mesh of the same name, {tris} triangles in all"),
    };
    let turned = if turned > 0 { format!(", {turned} of them turned about z") } else { String::new() };
    format!("{}: {uses}{turned}", names.join(", "))
}

fn material_table(materials: &[MaterialDef]) -> String {
    let mut out = String::from(
        "| material | base colour (linear RGBA) | metallic | roughness | notes |\n|---|---|---|---|---|\n",
    );
    for m in materials {
        let mut notes = Vec::new();
        if let Some(t) = m.transmission {
            notes.push(format!("alphaMode BLEND, KHR_materials_transmission {t}"));
        }
        if m.retroreflective {
            notes.push("extras `{\"retroreflective\": true}`".to_string());
        }
        out.push_str(&format!(
            "| `{}` | {:?} | {} | {} | {} |\n",
            m.name,
            m.rgba,
            m.metallic,
            m.roughness,
            notes.join("; ")
        ));
    }
    out
}

/// `depth_cameras.toml`: the room's geometry before the four depth cameras side by side.
const DEPTH_CAMERAS_ABOUT: &str =
    "# The room (room.glb) before the four depth cameras side by side on a still rig, one above
# the other at the room camera's mount: a Kinect v1 (structured light), a Kinect v2 (time of
# flight), an Intel RealSense D435 (active stereo, its dot projector on) and a passive stereo
# pair with a 12 cm baseline. The walls, floor, ceiling, wood and fabric get procedural noise
# textures, which the passive pair needs to match (a plain material is textureless); the
# Kinects and the D435 light the scene themselves. All four look through the glass partition.";

fn depth_cameras_toml() -> String {
    let materials: String = [("Wall", 0.02), ("Floor", 0.01), ("Ceiling", 0.03), ("Wood", 0.005), ("Fabric", 0.004)]
        .iter()
        .map(|(m, scale)| format!("\n[material.\"{m}\"]\ntexture = \"noise\"\ntexture_scale_m = {scale:?}\n"))
        .collect();
    let sensors: String = [
        ("kinect", "structured_light", "kinect_v1", 1.0, ""),
        ("tof", "tof", "kinect_v2", 1.1, ""),
        ("d435", "stereo", "realsense_d435", 1.2, ""),
        ("stereo", "stereo", "generic", 1.3, "width = 640\nheight = 360\n"),
    ]
    .iter()
    .map(|(name, kind, preset, z, more)| {
        format!(
            "\n[[sensor]]\nname = \"{name}\"\nkind = \"{kind}\"\npreset = \"{preset}\"\n{more}translation = [0.8, 0.8, {z:?}]\nrotation_deg = [0.0, 0.0, 30.0]\n"
        )
    })
    .collect();
    format!(
        "# rangesim example scene \"depth_cameras\", generated by examples/make_scenes.rs (see README.md).
{DEPTH_CAMERAS_ABOUT}

name = \"depth_cameras\"

[[mesh]]
path = \"room.glb\"
up = \"y\"

[material.\"Glass\"]
reflectivity = 0.08
transmission = 0.9
{materials}{sensors}
[trajectory]
rate_hz = 10.0

[[trajectory.keyframe]]
t = 0.0
translation = [0.0, 0.0, 0.0]
rotation_deg = [0.0, 0.0, 0.0]

[run]
frames = 1
seed = 1
"
    )
}

/// `room_mapping.toml`: the room mapped by a sonar ring and a planar lidar into occupancy grids.
const ROOM_MAPPING_ABOUT: &str =
    "# The room (room.glb) mapped as the lectures map it. The rig drives a loop round the dining set
# (1.0..4.0 m east, 1.3..2.8 m north, 0.5 m/s, turning on the spot at the corners, 90 degrees
# a second) with a 24-sonar ring and a planar lidar, and three occupancy grids fuse them: the
# sonar ring by Murphy's model, the lidar in log-odds on the true poses, and the same lidar
# placed by the wheel odometry, whose drift shows in its map. Each grid is scored against the
# room's true map in its band: 0.05..1 m for the sonar's cones (0.5 m up), 0.25..0.35 m about
# the lidar's plane (0.3 m up), as `rangesim map scenes/room_mapping.toml --band 0.25 0.35`.";

/// The loop's keyframes: a turn on the spot to each leg's heading (1 s a quarter turn), then
/// the leg at 0.5 m/s in 0.5 m steps.
fn room_mapping_keyframes() -> String {
    let corners = [[1.0f64, 1.3], [4.0, 1.3], [4.0, 2.8], [1.0, 2.8], [1.0, 1.3]];
    let (mut t, mut yaw) = (0.0f64, 0.0f64);
    let mut keys = vec![(t, corners[0], yaw)];
    for leg in corners.windows(2) {
        let (a, b) = (leg[0], leg[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let heading = dy.atan2(dx).to_degrees();
        let turn = (heading - yaw + 180.0).rem_euclid(360.0) - 180.0;
        if turn.abs() > 1e-9 {
            t += turn.abs() / 90.0;
            yaw += turn;
            keys.push((t, a, yaw));
        }
        let length = dx.hypot(dy);
        let steps = (length / 0.5).round() as usize;
        for k in 1..=steps {
            t += length / steps as f64 / 0.5;
            let s = k as f64 / steps as f64;
            keys.push((t, [a[0] + dx * s, a[1] + dy * s], yaw));
        }
    }
    keys.iter()
        .map(|(t, p, yaw)| {
            format!(
                "[[trajectory.keyframe]]\nt = {t:.3}\ntranslation = [{:.3}, {:.3}, 0.0]\nrotation_deg = [0.0, 0.0, {yaw:.1}]\n",
                p[0], p[1]
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The grids' sensors of `room_mapping.toml`.
const ROOM_MAPPING_SENSORS: &str = "[[sensor]]
name = \"sonar\"
kind = \"sonar\"
preset = \"polaroid6500\"
translation = [0.0, 0.0, 0.5]
ring = { count = 24, radius_m = 0.2 }

[[sensor]]
name = \"planar\"
kind = \"lidar\"
preset = \"sick_lms200\"
translation = [0.1, 0.0, 0.3]

[[sensor]]
name = \"odom\"
kind = \"odometry\"
alpha = [0.0005, 0.0005, 0.002, 0.0002]
radius_error = [0.0, 0.003]

[[sensor]]
name = \"sonar_grid\"
kind = \"occupancy_grid\"
source = \"sonar\"
model = \"murphy\"
z_min_m = 0.05
z_max_m = 1.0

[[sensor]]
name = \"lidar_grid\"
kind = \"occupancy_grid\"
source = \"planar\"
z_min_m = 0.25
z_max_m = 0.35

[[sensor]]
name = \"odometry_grid\"
kind = \"occupancy_grid\"
source = \"planar\"
poses = \"odometry:odom\"
z_min_m = 0.25
z_max_m = 0.35
";

/// `room_matching.toml`: the mapping loop scanned by a planar lidar on a TurtleBot3's wheels,
/// for `rangesim match` (encoders only against scan matching).
const ROOM_MATCHING_ABOUT: &str =
    "# The loop of room_mapping.toml round the dining set (0.5 m/s, turning on the spot at the
# corners) scanned by a planar lidar 0.3 m up, on a TurtleBot3 Burger whose wheel odometry
# drifts (noise and a right wheel 0.3 % large). `rangesim match out/room_matching --lidar planar
# --odometry odom` sets the encoders-only trajectory against scan matching (ICP) and the truth.";

/// The sensors of `room_matching.toml`.
const ROOM_MATCHING_SENSORS: &str = "[[sensor]]
name = \"planar\"
kind = \"lidar\"
preset = \"sick_lms200\"
translation = [0.1, 0.0, 0.3]

[[sensor]]
name = \"odom\"
kind = \"odometry\"
preset = \"turtlebot3_burger\"
alpha = [0.0005, 0.0005, 0.002, 0.0002]
radius_error = [0.0, 0.003]
";

fn room_matching_toml() -> String {
    room_loop_toml("room_matching", ROOM_MATCHING_ABOUT, ROOM_MATCHING_SENSORS)
}

fn room_mapping_toml() -> String {
    room_loop_toml("room_mapping", ROOM_MAPPING_ABOUT, ROOM_MAPPING_SENSORS)
}

/// A scene file `name` of the room with `sensors` on the mapping loop.
fn room_loop_toml(name: &str, about: &str, sensors: &str) -> String {
    format!(
        "# rangesim example scene \"{name}\", generated by examples/make_scenes.rs (see README.md).
{about}

name = \"{name}\"

[[mesh]]
path = \"room.glb\"
up = \"y\"

[material.\"Glass\"]
reflectivity = 0.08
transmission = 0.9

{sensors}
[trajectory]
rate_hz = 10.0

{}
[run]
seed = 1
",
        room_mapping_keyframes()
    )
}

const STREET_ABOUT: &str = "\
# The yard's street block with traffic: two cars driving through the main street at 12 and
# 9 m/s, one in each direction, a third coming up the north-south street at 12 m/s and
# turning left into the main street (a 4 m arc), and three pedestrians, two walking along the
# pavements and one crossing the main street. Every one is an [[object]] with its class (car,
# person), so the HDL-64E's points, the camera's and the D435's pixels carry its instance,
# velocity and flow, and objects/<frame>.json its 3D box. The rig drives east at 5 m/s for
# 2 s, as in the yard.";

/// A car for the street's objects: origin on the ground at its centre, x forward; body, cabin
/// and four wheels, each a closed box.
fn vehicle() -> Geometry {
    let mut g = Geometry::default();
    cuboid(&mut g, vec3(-2.2, -0.9, 0.3), vec3(2.2, 0.9, 1.0));
    cuboid(&mut g, vec3(-1.3, -0.8, 1.0), vec3(1.0, 0.8, 1.5));
    for (x, y) in [(1.4, 0.75), (1.4, -0.75), (-1.4, 0.75), (-1.4, -0.75)] {
        block(&mut g, vec3(x, y, 0.3), vec3(0.6, 0.2, 0.6));
    }
    g
}

/// A pedestrian: legs, torso and head, closed boxes, 1.75 m tall, facing x.
fn pedestrian() -> Geometry {
    let mut g = Geometry::default();
    cuboid(&mut g, vec3(-0.12, -0.2, 0.0), vec3(0.12, 0.2, 0.85));
    cuboid(&mut g, vec3(-0.14, -0.24, 0.85), vec3(0.14, 0.24, 1.5));
    cuboid(&mut g, vec3(-0.1, -0.1, 1.52), vec3(0.1, 0.1, 1.75));
    g
}

/// `g` as OBJ text (z up, one object).
fn obj_text(name: &str, g: &Geometry) -> String {
    let mut out = format!("# {name}, generated by examples/make_scenes.rs (z up, metres)\no {name}\n");
    for p in &g.positions {
        out.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
    }
    for t in g.indices.chunks_exact(3) {
        out.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    out
}

/// The turning car's keyframes: up the north-south street's northbound lane (x = 1.7) at
/// 12 m/s, a left turn on a 4 m arc round (−2.3, −2) in 0.6 s, then west along the
/// westbound lane (y = 2) at 10 m/s.
fn turning_keyframes() -> String {
    let mut keys = vec![(0.0f32, vec3(1.7, -14.0, 0.0), 90.0f32)];
    for k in 0..=6 {
        let theta = (15.0 * k as f32).to_radians();
        let p = vec3(-2.3, -2.0, 0.0) + 4.0 * vec3(theta.cos(), theta.sin(), 0.0);
        keys.push((1.0 + 0.1 * k as f32, p, 90.0 + 15.0 * k as f32));
    }
    keys.push((2.2, vec3(-8.3, 2.0, 0.0), 180.0));
    keys.iter()
        .map(|(t, p, yaw)| {
            format!("\n[[object.keyframe]]\nt = {t:.1}\ntranslation = {}\nrotation_deg = [0.0, 0.0, {yaw:?}]\n", v3(*p))
        })
        .collect()
}

fn street_toml() -> String {
    let object = |name: &str, mesh: &str, class: &str, at: Vec3, yaw: f32, v: Vec3| {
        format!(
            "\n[[object]]\nname = \"{name}\"\npath = \"{mesh}.obj\"\nup = \"z\"\nclass = \"{class}\"\n\
             translation = {}\nrotation_deg = [0.0, 0.0, {yaw:?}]\nvelocity = {}\n",
            v3(at),
            v3(v)
        )
    };
    let objects = [
        object("car_east", "vehicle", "car", vec3(-26.0, -2.0, 0.0), 0.0, vec3(12.0, 0.0, 0.0)),
        object("car_west", "vehicle", "car", vec3(-2.0, 2.0, 0.0), 180.0, vec3(-9.0, 0.0, 0.0)),
        object("walker_south", "pedestrian", "person", vec3(-22.0, -5.5, 0.15), 0.0, vec3(1.4, 0.0, 0.0)),
        object("walker_north", "pedestrian", "person", vec3(-18.0, 5.5, 0.15), 180.0, vec3(-1.2, 0.0, 0.0)),
        object("walker_crossing", "pedestrian", "person", vec3(-16.0, -4.5, 0.0), 90.0, vec3(0.0, 1.3, 0.0)),
    ]
    .concat();
    format!(
        "# rangesim example scene \"street\", generated by examples/make_scenes.rs (see README.md).
{STREET_ABOUT}

name = \"street\"

[[mesh]]
path = \"yard.glb\"
up = \"y\"

[material.\"Glass\"]
reflectivity = 0.08
transmission = 0.9
{YARD_CLASSES}{objects}
[[object]]
name = \"car_turning\"
path = \"vehicle.obj\"
up = \"z\"
class = \"car\"
{turning}
[[sensor]]
name = \"front\"
kind = \"camera\"
translation = [-34.0, -1.2, 1.8]
width = 640
height = 480
hfov_deg = 90.0
max_range_m = 120.0

[[sensor]]
name = \"roof\"
kind = \"lidar\"
preset = \"hdl64e\"
translation = [-34.0, -1.2, 2.0]

[[sensor]]
name = \"d435\"
kind = \"stereo\"
preset = \"realsense_d435\"
translation = [-34.0, -1.2, 1.6]

[trajectory]
rate_hz = 10.0

[[trajectory.keyframe]]
t = 0.0
translation = [0.0, 0.0, 0.0]
rotation_deg = [0.0, 0.0, 0.0]

[[trajectory.keyframe]]
t = 2.0
translation = [10.0, 0.0, 0.0]
rotation_deg = [0.0, 0.0, 0.0]

[run]
frames = 20
seed = 1
",
        turning = turning_keyframes(),
    )
}

fn readme(made: &[Made]) -> String {
    let mut out = String::from(
        "# Example scenes\n\n\
         Everything in this folder is generated by `examples/make_scenes.rs` but the two light\n\
         striper scenes, written by hand (`step_and_hole.*`: a floor with a 10 cm step and a 10 cm\n\
         pit; `box_and_pit.*`: a floor with a 10 cm box and a 20 cm-deep, 40 cm-wide pit, for three\n\
         red stripes and an infrared grid); do not edit the generated files by hand, change the\n\
         program and regenerate them:\n\n\
         ```sh\ncargo run --release --example make_scenes            # writes into scenes/\n\
         cargo run --release --example make_scenes -- OUT_DIR  # or elsewhere\n```\n\n\
         The program is deterministic and standalone (gltf, glam and serde_json only, not the\n\
         rangesim library). It models in the z-up world frame (metres, x east, y north) and stores\n\
         glTF's y-up frame, (x, y, z) → (x, z, −y); the scene files say `up = \"y\"` and the loader\n\
         maps it back. Meshes are indexed (u32) TRIANGLES with positions only, one buffer, one\n\
         primitive per material; closed solids are watertight (shared vertices) with outward,\n\
         counter-clockwise faces. After writing, it loads each file with `gltf::import`, checks\n\
         the triangle counts and the size (< 5 MB), and casts a 32 × 24 ray grid from the camera of\n\
         the scene file at each keyframe (results below).\n",
    );
    for m in made {
        let about: Vec<&str> = m.about.lines().map(|l| l.trim_start_matches("# ")).collect();
        out.push_str(&format!(
            "\n## `{name}.glb` and `{name}.toml`\n\n{}\n\n{} triangles ({} counting every instance of shared meshes), {} bytes.\n\n{}\n\n### Nodes\n\n{}\n### Materials\n\n{}\n### Camera check\n\n",
            about.join(" "),
            m.unique,
            m.instanced,
            m.bytes,
            m.rig,
            m.nodes,
            m.materials,
            name = m.name,
        ));
        for v in &m.views {
            out.push_str(&format!("- {}\n", view_line(v)));
        }
    }
    let about: Vec<&str> = DEPTH_CAMERAS_ABOUT.lines().map(|l| l.trim_start_matches("# ")).collect();
    out.push_str(&format!(
        "\n## `depth_cameras.toml`\n\n{}\n\nOne frame at seed 1; `Glass` as in the room. Noise cells: \
         `Wall` 2 cm, `Floor` 1 cm, `Ceiling` 3 cm, `Wood` 5 mm, `Fabric` 4 mm.\n",
        about.join(" ")
    ));
    let about: Vec<&str> = ROOM_MAPPING_ABOUT.lines().map(|l| l.trim_start_matches("# ")).collect();
    out.push_str(&format!(
        "\n## `room_mapping.toml`\n\n{}\n\n211 frames at 10 Hz (21 s), seed 1; `room_mapping.foxglove.json` is a \
         Foxglove layout for its bag (the three maps and the scan).\n",
        about.join(" ")
    ));
    let about: Vec<&str> = ROOM_MATCHING_ABOUT.lines().map(|l| l.trim_start_matches("# ")).collect();
    out.push_str(&format!("\n## `room_matching.toml`\n\n{}\n\n211 frames at 10 Hz (21 s), seed 1.\n", about.join(" ")));
    let about: Vec<&str> = STREET_ABOUT.lines().map(|l| l.trim_start_matches("# ")).collect();
    out.push_str(&format!(
        "\n## `street.toml`, `vehicle.obj` and `pedestrian.obj`\n\n{}\n\n`vehicle.obj`: {} triangles (body, \
         cabin, four wheels; 4.4 × 1.8 × 1.5 m); `pedestrian.obj`: {} triangles (1.75 m). 20 frames \
         at 10 Hz, seed 1; `street.foxglove.json` is a Foxglove layout for its bag (the points \
         coloured by class, the objects' boxes, the camera and the D435's depth).\n",
        about.join(" "),
        vehicle().triangles(),
        pedestrian().triangles()
    ));
    out
}

/// Every directed edge used once and its reverse once (closed, consistently wound); signed
/// volume positive and, where given, within 3 % of `volume`.
fn check_closed(name: &str, g: &Geometry, volume: Option<f32>) -> Result<()> {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for t in g.indices.chunks_exact(3) {
        for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *edges.entry(e).or_default() += 1;
        }
    }
    if let Some((a, b)) = edges.iter().find(|(&(a, b), &n)| n != 1 || edges.get(&(b, a)) != Some(&1)).map(|(e, _)| *e) {
        return Err(format!("{name}: edge {a}–{b} is not shared by exactly two opposite triangles").into());
    }
    let p = |i: u32| g.positions[i as usize];
    let vol: f32 = g.indices.chunks_exact(3).map(|t| p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0).sum();
    let ok = vol > 0.0 && volume.is_none_or(|v| (vol - v).abs() <= 0.03 * v);
    if !ok {
        return Err(format!("{name}: signed volume {vol}, expected {volume:?}").into());
    }
    Ok(())
}

/// Self-test of the shape helpers before anything is written.
fn check_shapes() -> Result<()> {
    let mut g = Geometry::default();
    box_grid(&mut g, vec3(-0.5, 0.0, 1.0), vec3(0.5, 2.0, 4.0), 0.4);
    check_closed("box_grid", &g, Some(6.0))?;
    let mut g = Geometry::default();
    cylinder(&mut g, vec3(1.0, 2.0, 3.0), vec3(0.3, -0.4, 1.2), 0.5, 48);
    check_closed("cylinder", &g, Some(std::f32::consts::PI * 0.25 * 1.3))?;
    let mut g = Geometry::default();
    icosphere(&mut g, vec3(1.0, -1.0, 0.5), Vec3::splat(2.0), 3, &|_| 0.0);
    check_closed("icosphere", &g, Some(4.0 / 3.0 * std::f32::consts::PI * 8.0))?;
    let mut rng = Lcg(7);
    let t = tree("tree", &mut rng);
    t.parts.iter().try_for_each(|(m, g)| check_closed(m, g, None))
}

fn main() -> Result<()> {
    check_shapes()?;
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"));
    fs::create_dir_all(&out)?;
    let made = specs().iter().map(|s| make(s, &out)).collect::<Result<Vec<_>>>()?;
    fs::write(out.join("depth_cameras.toml"), depth_cameras_toml())?;
    fs::write(out.join("room_mapping.toml"), room_mapping_toml())?;
    fs::write(out.join("room_matching.toml"), room_matching_toml())?;
    fs::write(out.join("street.toml"), street_toml())?;
    fs::write(out.join("vehicle.obj"), obj_text("vehicle", &vehicle()))?;
    fs::write(out.join("pedestrian.obj"), obj_text("pedestrian", &pedestrian()))?;
    fs::write(out.join("README.md"), readme(&made))?;
    println!("wrote {}", out.display());
    Ok(())
}
