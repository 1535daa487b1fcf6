//! Mesh loading (glTF, GLB, OBJ): geometry, node transforms, primitive modes, materials, and
//! every kind of bad input, on fixtures built in a temporary directory by the tests themselves.

mod common;

use std::path::{Path, PathBuf};

use glam::Vec3;
use rangesim::scene::{self, LoadedMesh};
use serde_json::{json, Value};

// ---------------------------------------------------------------------------------------------
// Fixture helpers
// ---------------------------------------------------------------------------------------------

/// A binary buffer with its bufferViews and accessors, built up as a glTF exporter would.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    /// Appends `data` (4-byte aligned) as a new bufferView; returns its index.
    fn view(&mut self, data: &[u8], stride: Option<usize>) -> usize {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()});
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        self.bytes.extend_from_slice(data);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// A VEC3 FLOAT accessor (with min/max when finite); returns its index.
    fn positions(&mut self, pts: &[[f32; 3]]) -> usize {
        let data: Vec<u8> = pts.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&data, None);
        let finite = pts.iter().flatten().all(|f| f.is_finite());
        let (lo, hi) = if finite {
            let lo = (0..3).map(|k| pts.iter().map(|p| p[k]).fold(f32::MAX, f32::min)).collect::<Vec<_>>();
            let hi = (0..3).map(|k| pts.iter().map(|p| p[k]).fold(f32::MIN, f32::max)).collect::<Vec<_>>();
            (json!(lo), json!(hi))
        } else {
            (json!([0.0, 0.0, 0.0]), json!([0.0, 0.0, 0.0]))
        };
        self.accessor(json!({"bufferView": view, "componentType": 5126, "count": pts.len(),
                             "type": "VEC3", "min": lo, "max": hi}))
    }

    /// A SCALAR UNSIGNED_SHORT index accessor; returns its index.
    fn indices(&mut self, idx: &[u16]) -> usize {
        let data: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&data, None);
        self.accessor(json!({"bufferView": view, "componentType": 5123, "count": idx.len(), "type": "SCALAR"}))
    }
}

/// A glTF document around `bin`; `uri` None means the GLB BIN chunk. `extra` keys are merged in.
fn document(bin: &Bin, uri: Option<&str>, extra: Value) -> Value {
    let mut buffer = json!({"byteLength": bin.bytes.len()});
    if let Some(u) = uri {
        buffer["uri"] = json!(u);
    }
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [buffer],
        "bufferViews": bin.views,
        "accessors": bin.accessors,
    });
    if let (Some(d), Value::Object(e)) = (doc.as_object_mut(), extra) {
        d.extend(e);
    }
    doc
}

/// Scene 0 with one node holding mesh 0 named `name` with the given primitives.
fn one_mesh(name: &str, primitives: Value) -> Value {
    json!({
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"name": name, "primitives": primitives}],
    })
}

/// Standard base64 (RFC 4648) with padding.
fn base64(data: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in data.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn data_uri(bytes: &[u8]) -> String {
    format!("data:application/octet-stream;base64,{}", base64(bytes))
}

/// A `.gltf` with its buffer embedded as a data URI.
fn embedded(bin: &Bin, extra: Value) -> Value {
    document(bin, Some(&data_uri(&bin.bytes)), extra)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write fixture");
    p
}

fn write_json(dir: &Path, name: &str, doc: &Value) -> PathBuf {
    write(dir, name, doc.to_string().as_bytes())
}

/// A GLB container: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded).
fn glb(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = doc.to_string().into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

fn load(path: &Path) -> LoadedMesh {
    scene::load_mesh_file(path).unwrap_or_else(|e| panic!("{} should load: {e}", path.display()))
}

fn load_err(path: &Path) -> String {
    match scene::load_mesh_file(path) {
        Ok(m) => panic!("{} should fail, loaded {} triangles", path.display(), m.triangles.len()),
        Err(e) => {
            let msg = e.to_string();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            assert!(msg.contains(name), "error should name the file {name}: {msg}");
            msg
        }
    }
}

fn assert_near(actual: Vec3, expected: [f32; 3]) {
    assert!((actual - Vec3::from(expected)).abs().max_element() < 1e-5, "expected {expected:?}, got {actual:?}");
}

fn assert_tri(actual: &[Vec3; 3], expected: [[f32; 3]; 3]) {
    for (a, e) in actual.iter().zip(expected) {
        assert_near(*a, e);
    }
}

fn approx(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-5
}

const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

fn triangle_bin() -> (Bin, usize) {
    let mut bin = Bin::default();
    let pos = bin.positions(&TRI);
    (bin, pos)
}

// ---------------------------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------------------------

#[test]
fn single_triangle_has_exact_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let doc = embedded(&bin, one_mesh("Tri", json!([{"attributes": {"POSITION": pos}}])));
    let mesh = load(&write_json(dir.path(), "tri.gltf", &doc));
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.triangles[0], TRI.map(Vec3::from));
    assert_eq!(mesh.material, vec![0]);
    assert_eq!(mesh.materials[0].name, "default");
    assert!(mesh.warnings.is_empty(), "{:?}", mesh.warnings);
}

/// Node 0 translates by (10, 0, 0); its child node 1 rotates 90° about z (x → y, y → −x) and
/// holds the mesh; node 1's child node 2 has the matrix "scale 2, then translate (0, 0, 5)".
///
/// Node 1: (0,0,0) → (10,0,0); (1,0,0) → (10,1,0); (0,1,0) → (9,0,0).
/// Node 2: p → 2p + (0,0,5) → rotate → translate:
///   (0,0,0) → (0,0,5) → (0,0,5) → (10,0,5); (1,0,0) → (2,0,5) → (0,2,5) → (10,2,5);
///   (0,1,0) → (0,2,5) → (−2,0,5) → (8,0,5).
#[test]
fn node_hierarchy_applies_trs_and_matrix_parent_times_child() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let doc = embedded(
        &bin,
        json!({
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            "nodes": [
                {"translation": [10.0, 0.0, 0.0], "children": [1]},
                {"rotation": [0.0, 0.0, h, h], "mesh": 0, "children": [2]},
                {"matrix": [2.0, 0.0, 0.0, 0.0,  0.0, 2.0, 0.0, 0.0,  0.0, 0.0, 2.0, 0.0,  0.0, 0.0, 5.0, 1.0],
                 "mesh": 0},
            ],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
        }),
    );
    let mesh = load(&write_json(dir.path(), "tree.gltf", &doc));
    assert_eq!(mesh.triangles.len(), 2);
    assert_tri(&mesh.triangles[0], [[10.0, 0.0, 0.0], [10.0, 1.0, 0.0], [9.0, 0.0, 0.0]]);
    assert_tri(&mesh.triangles[1], [[10.0, 0.0, 5.0], [10.0, 2.0, 5.0], [8.0, 0.0, 5.0]]);
}

#[test]
fn default_scene_is_used_and_no_scene_means_all_root_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let nodes = json!([{"mesh": 0, "translation": [1.0, 0.0, 0.0]}, {"mesh": 0, "translation": [2.0, 0.0, 0.0]}]);
    let meshes = json!([{"primitives": [{"attributes": {"POSITION": pos}}]}]);
    let with_default = embedded(
        &bin,
        json!({"scene": 1, "scenes": [{"nodes": [0]}, {"nodes": [1]}], "nodes": nodes, "meshes": meshes}),
    );
    let mesh = load(&write_json(dir.path(), "scenes.gltf", &with_default));
    assert_eq!(mesh.triangles.len(), 1);
    assert_near(mesh.triangles[0][0], [2.0, 0.0, 0.0]);

    let no_scene = embedded(&bin, json!({"nodes": nodes, "meshes": meshes}));
    let mesh = load(&write_json(dir.path(), "noscene.gltf", &no_scene));
    assert_eq!(mesh.triangles.len(), 2);
}

#[test]
fn indexed_and_non_indexed_give_the_same_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let quad = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let mut bin = Bin::default();
    let pos4 = bin.positions(&quad);
    let idx = bin.indices(&[0, 1, 2, 0, 2, 3]);
    let pos6 = bin.positions(&[quad[0], quad[1], quad[2], quad[0], quad[2], quad[3]]);
    let prims = json!([{"attributes": {"POSITION": pos4}, "indices": idx}]);
    let indexed = load(&write_json(dir.path(), "indexed.gltf", &embedded(&bin, one_mesh("Q", prims))));
    let prims = json!([{"attributes": {"POSITION": pos6}}]);
    let flat = load(&write_json(dir.path(), "flat.gltf", &embedded(&bin, one_mesh("Q", prims))));
    assert_eq!(indexed.triangles.len(), 2);
    assert_eq!(indexed.triangles, flat.triangles);
    assert_tri(&indexed.triangles[1], [quad[0], quad[2], quad[3]]);
}

/// glTF 2.0 §3.7.2.1: strip triangle i is (v_i, v_{i+1+i%2}, v_{i+2−i%2}); fan triangle i is
/// (v_{i+1}, v_{i+2}, v_0). Five vertices give three triangles either way; every strip
/// triangle keeps the same facing (normal −z here).
#[test]
fn triangle_strip_and_fan_are_converted() {
    let dir = tempfile::tempdir().unwrap();
    let strip = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 0.0]];
    let fan = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 1.0, 0.0]];
    let mut bin = Bin::default();
    let ps = bin.positions(&strip);
    let pf = bin.positions(&fan);
    let prims = json!([{"attributes": {"POSITION": ps}, "mode": 5}, {"attributes": {"POSITION": pf}, "mode": 6}]);
    let mesh = load(&write_json(dir.path(), "strip.gltf", &embedded(&bin, one_mesh("S", prims))));
    assert_eq!(mesh.triangles.len(), 6);
    let t = &mesh.triangles;
    assert_tri(&t[0], [strip[0], strip[1], strip[2]]);
    assert_tri(&t[1], [strip[1], strip[3], strip[2]]);
    assert_tri(&t[2], [strip[2], strip[3], strip[4]]);
    for tri in &t[..3] {
        assert!((tri[1] - tri[0]).cross(tri[2] - tri[0]).z < 0.0, "strip winding flipped: {tri:?}");
    }
    assert_tri(&t[3], [fan[1], fan[2], fan[0]]);
    assert_tri(&t[4], [fan[2], fan[3], fan[0]]);
    assert_tri(&t[5], [fan[3], fan[4], fan[0]]);
}

#[test]
fn embedded_external_and_glb_load_the_same_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Bin::default();
    let pos = bin.positions(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 2.0]]);
    let idx = bin.indices(&[0, 1, 2, 0, 2, 3]);
    let scene = one_mesh("Q", json!([{"attributes": {"POSITION": pos}, "indices": idx}]));
    let a = load(&write_json(dir.path(), "embedded.gltf", &embedded(&bin, scene.clone())));
    write(dir.path(), "quad data.bin", &bin.bytes);
    let external = document(&bin, Some("quad%20data.bin"), scene.clone());
    let b = load(&write_json(dir.path(), "external.gltf", &external));
    let c = load(&write(dir.path(), "binary.glb", &glb(&document(&bin, None, scene), &bin.bytes)));
    assert_eq!(a.triangles.len(), 2);
    assert_eq!(a.triangles, b.triangles);
    assert_eq!(a.triangles, c.triangles);
}

// ---------------------------------------------------------------------------------------------
// Materials
// ---------------------------------------------------------------------------------------------

/// reflectivity = 0.2126 r + 0.7152 g + 0.0722 b (× texture luminance):
/// (0.8, 0.4, 0.2) → 0.17008 + 0.28608 + 0.01444 = 0.4706.
/// Transmission: KHR_materials_transmission 0.9 → 0.9; BLEND with alpha 0.25 → 0.75.
#[test]
fn materials_map_base_colour_transmission_and_blend() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let prim = |m: Option<usize>| match m {
        Some(m) => json!({"attributes": {"POSITION": pos}, "material": m}),
        None => json!({"attributes": {"POSITION": pos}}),
    };
    let mut extra = one_mesh("M", json!([prim(Some(0)), prim(Some(1)), prim(Some(2)), prim(None), prim(Some(0))]));
    extra["extensionsUsed"] = json!(["KHR_materials_transmission"]);
    extra["materials"] = json!([
        {"name": "Paint", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.4, 0.2, 1.0],
                                                   "metallicFactor": 0.0, "roughnessFactor": 1.0}},
        {"name": "Glass", "extensions": {"KHR_materials_transmission": {"transmissionFactor": 0.9}}},
        {"alphaMode": "BLEND", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 0.25]}},
    ]);
    let mesh = load(&write_json(dir.path(), "materials.gltf", &embedded(&bin, extra)));
    assert_eq!(mesh.triangles.len(), 5);
    let mat = |i: usize| &mesh.materials[mesh.material[i] as usize];
    assert_eq!(mat(0).name, "Paint");
    assert!(approx(mat(0).reflectivity, 0.4706), "{}", mat(0).reflectivity);
    assert_eq!(mat(0).color, [0.8, 0.4, 0.2], "the visible colour is the base colour");
    assert!(approx(mat(0).specularity, 0.0));
    assert_eq!(mat(0).transmission, 0.0);
    assert_eq!(mat(1).name, "Glass");
    assert!(approx(mat(1).transmission, 0.9));
    assert_eq!(mat(2).name, "materials:material_2");
    assert!(approx(mat(2).transmission, 0.75));
    assert!(approx(mat(2).reflectivity, 1.0));
    assert_eq!(mat(3).name, "default");
    assert_eq!(mesh.material[4], mesh.material[0], "one slot per material");
    assert_eq!(mesh.materials.len(), 4);
}

/// A 2×1 sRGB texture, one white and one black texel: linear luminances 1 and 0, mean 0.5,
/// so white base colour × texture → reflectivity 0.5. A texture whose image file is missing
/// counts as luminance 1 with a warning. The textured primitive has no TEXCOORD_0: a warning
/// that it is sampled at uv (0, 0).
#[test]
fn base_colour_texture_luminance_and_missing_texture() {
    let dir = tempfile::tempdir().unwrap();
    let mut png = Vec::new();
    image::RgbImage::from_raw(2, 1, vec![255, 255, 255, 0, 0, 0])
        .unwrap()
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let mut bin = Bin::default();
    let pos = bin.positions(&TRI);
    let img_view = bin.view(&png, None);
    let mut extra = one_mesh(
        "T",
        json!([{"attributes": {"POSITION": pos}, "material": 0}, {"attributes": {"POSITION": pos}, "material": 1}]),
    );
    extra["images"] = json!([{"bufferView": img_view, "mimeType": "image/png"}, {"uri": "missing.png"}]);
    extra["textures"] = json!([{"source": 0}, {"source": 1}]);
    extra["materials"] = json!([
        {"name": "Checker", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
        {"name": "Lost", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.4, 0.2, 1.0],
                                                  "baseColorTexture": {"index": 1}}},
    ]);
    let mesh = load(&write_json(dir.path(), "textured.gltf", &embedded(&bin, extra)));
    let mat = |i: usize| &mesh.materials[mesh.material[i] as usize];
    assert!(approx(mat(0).reflectivity, 0.5), "{}", mat(0).reflectivity);
    assert!(mat(0).color.iter().all(|&c| approx(c, 0.5)), "white × the texture's mean: {:?}", mat(0).color);
    assert!(approx(mat(1).reflectivity, 0.4706), "{}", mat(1).reflectivity);
    assert_eq!(mesh.warnings.len(), 2, "{:?}", mesh.warnings);
    assert!(mesh.warnings[0].contains("TEXCOORD"), "{:?}", mesh.warnings);
    assert!(mesh.warnings[1].contains("missing.png"), "{:?}", mesh.warnings);
}

/// `[material."Brick"] color` overrides the MTL's Kd for the colour cameras and leaves the
/// near-infrared reflectivity (from Kd's luminance) alone; the GPU word holds it in 8 bits a
/// channel (0.1, 0.2, 0.3 → 26, 51, 77 → 0.10196, 0.2, 0.30196).
#[test]
fn material_color_override() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "wall.mtl", b"newmtl Brick\nKd 0.8 0.4 0.2\n");
    write(dir.path(), "wall.obj", b"mtllib wall.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl Brick\nf 1 2 3\n");
    let toml = "[[mesh]]\npath = \"wall.obj\"\n[material.\"Brick\"]\ncolor = [0.1, 0.2, 0.3]\n\
                [[sensor]]\nkind = \"camera\"\n";
    let path = write(dir.path(), "scene.toml", toml.as_bytes());
    let cfg = rangesim::config::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let scene = rangesim::render::load_scene(&cfg).expect("scene");
    let brick = scene.materials.iter().find(|m| m.name == "Brick").expect("Brick");
    assert_eq!(brick.color, [0.1, 0.2, 0.3]);
    assert!(approx(brick.reflectivity, 0.4706), "{}", brick.reflectivity);
    let word = rangesim::layout::GpuMaterial::from(brick).color;
    assert_eq!(word, 26 | 51 << 8 | 77 << 16);
    assert_eq!(rangesim::layout::unpack_color(word), [26.0 / 255.0, 0.2, 77.0 / 255.0]);
}

// ---------------------------------------------------------------------------------------------
// OBJ
// ---------------------------------------------------------------------------------------------

/// Kd (0.8, 0.4, 0.2) → reflectivity 0.4706 (as above); d 0.25 → transmission 0.75;
/// Ns 98 → roughness √(2/100) = 0.1414 → specularity (1 − 0.1414)² = 0.7372.
#[test]
fn obj_with_mtl_maps_kd_ns_and_dissolve() {
    let dir = tempfile::tempdir().unwrap();
    let mtl = "newmtl Brick\nKd 0.8 0.4 0.2\nNs 98\nd 0.25\n\nnewmtl Grey\nKd 0.5\n";
    write(dir.path(), "room.mtl", mtl.as_bytes());
    let obj = "mtllib room.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
               o wall\nusemtl Brick\nf 1/1/1 2/1/1 3/1/1 4/1/1\no floor\nusemtl Grey\nf 1//1 2//1 4//1\n";
    let mesh = load(&write(dir.path(), "room.obj", obj.as_bytes()));
    assert_eq!(mesh.triangles.len(), 3, "quad triangulated + one triangle");
    assert_tri(&mesh.triangles[0], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]);
    assert_tri(&mesh.triangles[1], [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]);
    let brick = &mesh.materials[mesh.material[0] as usize];
    assert_eq!(brick.name, "Brick");
    assert!(approx(brick.reflectivity, 0.4706), "{}", brick.reflectivity);
    assert_eq!(brick.color, [0.8, 0.4, 0.2], "the visible colour is Kd");
    assert!(approx(brick.transmission, 0.75));
    assert!((brick.specularity - 0.7372).abs() < 1e-3, "{}", brick.specularity);
    let grey = &mesh.materials[mesh.material[2] as usize];
    assert_eq!(grey.name, "Grey");
    assert!(approx(grey.reflectivity, 0.5), "single-number Kd expands to grey: {}", grey.reflectivity);
    assert!(mesh.warnings.is_empty(), "{:?}", mesh.warnings);
}

#[test]
fn obj_without_its_mtl_file_loads_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl Brick\nf 1 2 3\n";
    let mesh = load(&write(dir.path(), "lonely.obj", obj.as_bytes()));
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.materials[mesh.material[0] as usize].name, "default");
    assert_eq!(mesh.warnings.len(), 1, "{:?}", mesh.warnings);
    assert!(mesh.warnings[0].contains("gone.mtl"), "{:?}", mesh.warnings);
}

#[test]
fn obj_points_lines_and_degenerate_faces_are_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nl 1 2\np 3\n";
    let mesh = load(&write(dir.path(), "mixed.obj", obj.as_bytes()));
    assert_eq!(mesh.triangles.len(), 1);
    let all = mesh.warnings.join("\n");
    assert!(all.contains("skipped 1 degenerate"), "{all}");
    assert!(all.contains("skipped 2 point and line"), "{all}");
}

#[test]
fn obj_malformed_mtl_colour_is_a_warning_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "odd.mtl", b"newmtl Odd\nKd 0.5 0.5\nKs\n");
    let obj = "mtllib odd.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl Odd\nf 1 2 3\n";
    let mesh = load(&write(dir.path(), "odd.obj", obj.as_bytes()));
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.materials[0].name, "Odd");
    assert_eq!(mesh.warnings.len(), 2, "{:?}", mesh.warnings);
    assert!(mesh.warnings[0].contains("line 2") && mesh.warnings[0].contains("Kd"), "{:?}", mesh.warnings);
}

// ---------------------------------------------------------------------------------------------
// Bad input: errors name the file and the problem; skips are counted warnings
// ---------------------------------------------------------------------------------------------

#[test]
fn truncated_glb_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let doc = document(&bin, None, one_mesh("T", json!([{"attributes": {"POSITION": pos}}])));
    let bytes = glb(&doc, &bin.bytes);
    let msg = load_err(&write(dir.path(), "cut.glb", &bytes[..bytes.len() / 2]));
    assert!(msg.contains("GLB"), "{msg}");
    // A header whose length field is below the header size (gltf would underflow on it).
    let mut tiny = bytes[..20].to_vec();
    tiny[8..12].copy_from_slice(&4u32.to_le_bytes());
    let msg = load_err(&write(dir.path(), "tiny.glb", &tiny));
    assert!(msg.contains("GLB"), "{msg}");
    let msg = load_err(&write(dir.path(), "stub.glb", b"glTF\x02\0"));
    assert!(msg.contains("truncated"), "{msg}");
}

#[test]
fn malformed_json_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let msg = load_err(&write(dir.path(), "broken.gltf", b"{\"asset\": {\"version\": \"2.0\"}, \"meshes\": ["));
    assert!(msg.contains("cannot parse glTF") && msg.contains("EOF"), "{msg}");
}

#[test]
fn missing_external_buffer_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let doc = document(&bin, Some("gone.bin"), one_mesh("T", json!([{"attributes": {"POSITION": pos}}])));
    let msg = load_err(&write_json(dir.path(), "nobuffer.gltf", &doc));
    assert!(msg.contains("buffer 0") && msg.contains("gone.bin"), "{msg}");
    // Bad percent-encoding in a relative URI (gltf's own importer unwraps here).
    let doc = document(&bin, Some("%FF%FE.bin"), one_mesh("T", json!([{"attributes": {"POSITION": pos}}])));
    let msg = load_err(&write_json(dir.path(), "badescape.gltf", &doc));
    assert!(msg.contains("UTF-8"), "{msg}");
    // A buffer shorter than its declared byteLength.
    let mut doc = embedded(&bin, one_mesh("T", json!([{"attributes": {"POSITION": pos}}])));
    doc["buffers"][0]["byteLength"] = json!(4096);
    let msg = load_err(&write_json(dir.path(), "short.gltf", &doc));
    assert!(msg.contains("4096"), "{msg}");
}

#[test]
fn out_of_range_index_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (mut bin, pos) = triangle_bin();
    let idx = bin.indices(&[0, 1, 5]);
    let doc = embedded(&bin, one_mesh("Bad", json!([{"attributes": {"POSITION": pos}, "indices": idx}])));
    let msg = load_err(&write_json(dir.path(), "badindex.gltf", &doc));
    assert!(msg.contains("mesh 'Bad' primitive 0") && msg.contains("index 5"), "{msg}");
}

#[test]
fn nan_position_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Bin::default();
    let pos = bin.positions(&[[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let doc = embedded(&bin, one_mesh("Broken", json!([{"attributes": {"POSITION": pos}}])));
    let msg = load_err(&write_json(dir.path(), "nan.gltf", &doc));
    assert!(msg.contains("mesh 'Broken' primitive 0: POSITION contains a non-finite value"), "{msg}");
}

#[test]
fn lines_primitive_is_skipped_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let prims = json!([{"attributes": {"POSITION": pos}, "mode": 1}, {"attributes": {"POSITION": pos}},
                       {"attributes": {"POSITION": pos}, "mode": 0}]);
    let mesh = load(&write_json(dir.path(), "lines.gltf", &embedded(&bin, one_mesh("L", prims))));
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.warnings, vec!["skipped 2 primitives in unsupported modes (Lines, Points)".to_string()]);
}

#[test]
fn degenerate_triangles_are_counted_in_one_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Bin::default();
    let pos = bin.positions(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0]]);
    let idx = bin.indices(&[0, 1, 2, 0, 1, 3, 1, 1, 2]);
    let doc = embedded(&bin, one_mesh("D", json!([{"attributes": {"POSITION": pos}, "indices": idx}])));
    let mesh = load(&write_json(dir.path(), "degenerate.gltf", &doc));
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.warnings, vec!["skipped 2 degenerate or non-finite triangles".to_string()]);
}

#[test]
fn primitive_without_position_is_skipped_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let prims = json!([{"attributes": {"NORMAL": pos}}, {"attributes": {"POSITION": pos}}]);
    let mesh = load(&write_json(dir.path(), "nopos.gltf", &embedded(&bin, one_mesh("N", prims))));
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.warnings, vec!["skipped 1 primitives without a POSITION attribute".to_string()]);
}

/// Inputs on which the gltf crate's own import path or accessor reader would panic.
#[test]
fn gltf_panic_paths_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (mut bin, pos) = triangle_bin();
    // POSITION names an accessor that does not exist.
    let doc = embedded(&bin, one_mesh("Far", json!([{"attributes": {"POSITION": 42}}])));
    let msg = load_err(&write_json(dir.path(), "faraccessor.gltf", &doc));
    assert!(msg.contains("mesh 'Far' primitive 0") && msg.contains("accessor 42"), "{msg}");
    // A byteStride smaller than a VEC3 of floats.
    let data = vec![0u8; 36];
    let view = bin.view(&data, Some(4));
    let strided = bin.accessor(json!({"bufferView": view, "componentType": 5126, "count": 3, "type": "VEC3",
                                      "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}));
    // An index accessor with count 0, and one of floats.
    let empty = bin.accessor(json!({"bufferView": 0, "componentType": 5123, "count": 0, "type": "SCALAR"}));
    let floats = bin.accessor(json!({"bufferView": 0, "componentType": 5126, "count": 3, "type": "SCALAR"}));
    for (name, prim, needle) in [
        ("stride.gltf", json!({"attributes": {"POSITION": strided}}), "byteStride 4"),
        ("count0.gltf", json!({"attributes": {"POSITION": pos}, "indices": empty}), "count 0"),
        ("floatidx.gltf", json!({"attributes": {"POSITION": pos}, "indices": floats}), "unsigned integers"),
    ] {
        let doc = embedded(&bin, one_mesh("P", json!([prim])));
        let msg = load_err(&write_json(dir.path(), name, &doc));
        assert!(msg.contains("mesh 'P' primitive 0") && msg.contains(needle), "{msg}");
    }
}

#[test]
fn node_cycle_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let doc = embedded(
        &bin,
        json!({"scene": 0, "scenes": [{"nodes": [0]}],
               "nodes": [{"mesh": 0, "children": [1]}, {"children": [0]}],
               "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}]}),
    );
    let msg = load_err(&write_json(dir.path(), "cycle.gltf", &doc));
    assert!(msg.contains("node 0") && msg.contains("tree"), "{msg}");
}

#[test]
fn obj_face_referencing_missing_vertex_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n";
    let msg = load_err(&write(dir.path(), "far.obj", obj.as_bytes()));
    assert!(msg.contains("out of bounds") && msg.contains("vertex 99") && msg.contains("line 4"), "{msg}");
}

#[test]
fn obj_nan_position_and_garbage_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n";
    let msg = load_err(&write(dir.path(), "nan.obj", obj.as_bytes()));
    assert!(msg.contains("line 2") && msg.contains("not finite"), "{msg}");
    let msg = load_err(&write(dir.path(), "garbage.obj", b"v 0 zero 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
    assert!(msg.contains("cannot parse OBJ"), "{msg}");
    // Texture-coordinate indices that would overflow tobj's bounds arithmetic are ignored.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/-99 2/-99 3/-99\n";
    let mesh = load(&write(dir.path(), "badvt.obj", obj.as_bytes()));
    assert_eq!(mesh.triangles.len(), 1);
}

/// A sparse POSITION accessor without a bufferView: base values are zero, and the sparse part
/// sets vertices 1 and 2 to (1,0,0) and (0,1,0), giving the unit triangle.
#[test]
fn sparse_positions_without_base_view() {
    let dir = tempfile::tempdir().unwrap();
    let mut bin = Bin::default();
    let ix = bin.view(&[1u16, 2].iter().flat_map(|i| i.to_le_bytes()).collect::<Vec<_>>(), None);
    let vals: Vec<u8> = [TRI[1], TRI[2]].iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    let vv = bin.view(&vals, None);
    let pos = bin.accessor(json!({
        "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0],
        "sparse": {"count": 2, "indices": {"bufferView": ix, "componentType": 5123},
                   "values": {"bufferView": vv}},
    }));
    let doc = embedded(&bin, one_mesh("Sparse", json!([{"attributes": {"POSITION": pos}}])));
    let mesh = load(&write_json(dir.path(), "sparse.gltf", &doc));
    assert_eq!(mesh.triangles, vec![TRI.map(Vec3::from)]);
}

/// glTF: a node whose global transform has a negative determinant flips the winding. Mirroring
/// the unit triangle (normal +z) in x gives (0,0,0), (−1,0,0), (0,1,0), normal −z; the loader
/// swaps two corners so the front face stays front: (0,0,0), (0,1,0), (−1,0,0), normal +z.
#[test]
fn mirrored_node_keeps_front_faces() {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pos) = triangle_bin();
    let doc = embedded(
        &bin,
        json!({"scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "scale": [-1.0, 1.0, 1.0]}],
               "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}]}),
    );
    let mesh = load(&write_json(dir.path(), "mirror.gltf", &doc));
    assert_tri(&mesh.triangles[0], [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]);
    let t = &mesh.triangles[0];
    assert!((t[1] - t[0]).cross(t[2] - t[0]).z > 0.0);
}

/// A glTF base-colour texture: the loader keeps each triangle's UVs (corner order), decodes the
/// image to linear luminance normalised to a mean of 1 (white and black: luminance 1 and 0,
/// mean 0.5, texels 2 and 0) with the sampler's wrap modes, and ρ = lum(base colour) × 0.5.
/// `texture = "none"` keeps ρ and drops the texture and the UVs; `texture = "noise"` replaces
/// it with the default noise; the mean ρ is unchanged either way.
#[test]
fn base_colour_texture_and_overrides() {
    use rangesim::scene::{MaterialOverride, SurfaceTexture, TextureChoice, Wrap};
    let dir = tempfile::tempdir().unwrap();
    let corners = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let uv = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let rgb = [255, 255, 255, 0, 0, 0];
    let path = common::write_textured_quad(dir.path(), "tile", corners, uv, [0.5; 4], (2, 1, &rgb), [33071, 33648]);
    let s = common::scene_of(std::slice::from_ref(&path), &Default::default());
    assert_eq!(s.uv, vec![[uv[0], uv[1], uv[2]], [uv[0], uv[2], uv[3]]]);
    assert!((s.materials[0].reflectivity - 0.25).abs() < 1e-6, "ρ = {}", s.materials[0].reflectivity);
    let SurfaceTexture::Image(t) = &s.materials[0].texture else { panic!("no image texture: {:?}", s.materials[0]) };
    assert_eq!((t.width, t.height, t.wrap_s, t.wrap_t), (2, 1, Wrap::Clamp, Wrap::Mirror));
    assert_eq!(t.texels, vec![2.0, 0.0]);

    let with = |choice| {
        let o = MaterialOverride { texture: Some(choice), ..Default::default() };
        common::scene_of(std::slice::from_ref(&path), &[("tile".to_string(), o)].into())
    };
    let none = with(TextureChoice::None);
    assert_eq!(none.materials[0].texture, SurfaceTexture::None);
    assert!(none.uv.is_empty(), "no image texture, no UVs");
    assert_eq!(none.materials[0].reflectivity, s.materials[0].reflectivity);
    let noise = with(TextureChoice::Noise);
    assert_eq!(noise.materials[0].texture, SurfaceTexture::Noise { scale_m: 0.01, contrast: 0.5 });
    assert_eq!(noise.materials[0].reflectivity, s.materials[0].reflectivity);
    let image = with(TextureChoice::Image);
    assert_eq!(image.materials[0].texture, s.materials[0].texture);
}

/// Textures beyond the texel budget are halved (2 × 2 box average, edges repeated) until they
/// fit, with a warning, and stay normalised: a 5 × 3 texture in a budget of 6 texels becomes
/// 3 × 2 with mean 1.
#[test]
fn oversized_textures_are_halved() {
    use rangesim::scene::texture::fit_textures;
    use rangesim::scene::{LumaTexture, SurfaceTexture, Wrap};
    let texels: Vec<f32> = (0..15).map(|i| 1.0 + i as f32).collect();
    let big = LumaTexture::normalised(5, 3, texels, Wrap::Repeat, Wrap::Repeat).unwrap();
    let mut a = SurfaceTexture::Image(std::sync::Arc::new(big));
    let mut b = a.clone();
    let warnings = fit_textures(&mut [&mut a, &mut b], 6);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("5×3") && warnings[0].contains("3×2"), "{warnings:?}");
    for t in [&a, &b] {
        let SurfaceTexture::Image(t) = t else { panic!() };
        assert_eq!((t.width, t.height), (3, 2));
        let mean = t.texels.iter().sum::<f32>() / 6.0;
        assert!((mean - 1.0).abs() < 1e-6, "mean {mean}");
    }
}
