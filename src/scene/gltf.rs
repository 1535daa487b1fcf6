//! glTF 2.0 loader (`.gltf` with external or data-URI buffers, and `.glb`): the default scene's
//! node hierarchy flattened into triangles in the file's own frame, with sensor materials.
//!
//! Panic safety: the gltf crate's convenience importers can panic on malformed files (a GLB
//! header length below 12 underflows, a relative URI with bad percent-encoding is unwrapped, a
//! POSITION accessor index out of range is indexed in a validation hook, an image `bufferView`
//! without `mimeType` is unwrapped, an accessor with `count` 0 or a stride below its element size
//! makes the accessor reader underflow or assert). So this module parses without validation,
//! checks those cases itself, then runs gltf's validation, reads every buffer and image itself,
//! and bounds-checks each accessor before handing it to gltf's reader. No `catch_unwind`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::rc::Rc;
use std::sync::Arc;

use glam::{DMat4, DQuat, DVec3, Mat4, Quat, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::{Mode, Semantic};

use crate::error::{Error, Result};
use crate::scene::animation::{Channel, Interpolation, Level, Track};
use crate::scene::material::Material;
use crate::scene::mesh::{append, is_usable_triangle, LoadedMesh};
use crate::scene::texture::{decode_luminance, LumaTexture, SurfaceTexture, Wrap};

/// Loads a `.gltf` or `.glb` file: every triangle of the default scene, node transforms applied.
pub fn load(path: &Path) -> Result<LoadedMesh> {
    Ok(load_nodes(path, &Nodes::All, None)?.mesh)
}

/// What [`load_nodes`] hands over.
#[derive(Debug, Default)]
pub struct Loaded {
    /// The triangles: the nodes' at rest in the file's frame; an animated part's in its node's
    /// frame (see `parts`); with [`Nodes::Only`], the node's subtree in the node's frame.
    pub mesh: LoadedMesh,
    /// With [`Nodes::Only`], the node's transform in the file (identity otherwise).
    pub node_at: Mat4,
    /// With [`Nodes::Only`], the node's motion when the animation moves it.
    pub node_track: Option<Track>,
    /// Each mesh node the animation moves (not with [`Nodes::Only`]): its triangles in `mesh`
    /// and its motion in the file's frame.
    pub parts: Vec<AnimatedPart>,
    /// Whether the file has the animation asked for.
    pub has_animation: bool,
    /// The file's animations' names.
    pub animations: Vec<String>,
}

/// A mesh node an animation moves: its triangles (a range of [`Loaded::mesh`], in its frame)
/// and its motion.
#[derive(Debug)]
pub struct AnimatedPart {
    /// The node's label (`node 3 ('wheel')`) and name.
    pub node: String,
    /// Its triangles in the loaded mesh.
    pub range: std::ops::Range<usize>,
    /// Its motion, file frame (the track's `to_world` is the identity).
    pub track: Track,
}

/// Which nodes of a glTF file to load.
#[derive(Debug, Clone, PartialEq)]
pub enum Nodes {
    /// The whole default scene.
    All,
    /// The default scene without the named nodes' subtrees (they are objects of their own).
    Except(Vec<String>),
    /// Only the named node's subtree, in the node's own frame.
    Only(String),
}

/// Loads the `nodes` of a glTF file, with the nodes the named `animation` moves (when the file
/// has it) apart; with [`Nodes::Only`], also the node's transform in the file's frame.
pub fn load_nodes(path: &Path, nodes: &Nodes, animation: Option<&str>) -> Result<Loaded> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let gltf::Gltf { document, blob } = parse(path, &bytes)?;
    // The binary chunk is copied into `blob`: the file's bytes are done with.
    drop(bytes);
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let buffers = load_buffers(path, &document, base, blob)?;
    let mut loader = Loader::new(path, base, &document, &buffers);
    let animations: Vec<String> =
        document.animations().map(|a| a.name().map_or(format!("animation {}", a.index()), str::to_string)).collect();
    let chosen = animation.and_then(|name| document.animations().find(|a| a.name() == Some(name)));
    let has_animation = chosen.is_some();
    if let Some(a) = chosen {
        loader.read_animation(&a)?;
    }
    let (node_at, node_track, parts) = loader.walk_scene(nodes)?;
    Ok(Loaded { mesh: loader.finish(), node_at, node_track, parts, has_animation, animations })
}

/// Parses the JSON (or GLB container) and validates it without hitting gltf's panic paths.
fn parse(path: &Path, bytes: &[u8]) -> Result<gltf::Gltf> {
    if bytes.starts_with(b"glTF") {
        check_glb_header(path, bytes)?;
    }
    let gltf = gltf::Gltf::from_slice_without_validation(bytes)
        .map_err(|e| Error::format(path, format!("cannot parse glTF: {e}")))?;
    check_position_indices(path, gltf.document.as_json())?;
    validate(path, &gltf.document)?;
    Ok(gltf)
}

/// Rejects a GLB whose header length is too small or larger than the file (gltf underflows on
/// a length below 12).
fn check_glb_header(path: &Path, bytes: &[u8]) -> Result<()> {
    let declared = bytes.get(8..12).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
    match declared {
        Some(n) if n >= 20 && n as usize <= bytes.len() => Ok(()),
        Some(n) => Err(Error::format(
            path,
            format!("truncated or corrupt GLB: header declares {n} bytes, the file has {}", bytes.len()),
        )),
        None => {
            Err(Error::format(path, format!("truncated GLB: {} bytes, shorter than the 12-byte header", bytes.len())))
        }
    }
}

/// gltf's primitive validation hook indexes `accessors[POSITION]` unchecked: check it first.
fn check_position_indices(path: &Path, root: &gltf::json::Root) -> Result<()> {
    use gltf::json::validation::Checked;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let pos = prim.attributes.get(&Checked::Valid(Semantic::Positions));
            if let Some(index) = pos.filter(|i| i.value() >= root.accessors.len()) {
                let name = mesh_label(m, mesh.name.as_deref());
                return Err(Error::format(
                    path,
                    format!(
                        "{name} primitive {p}: POSITION refers to accessor {index}, but the file has {} accessors",
                        root.accessors.len()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Runs gltf's validation, tolerating what this loader handles itself (a primitive without
/// POSITION is skipped with a warning; POSITION `min`/`max` are not needed).
fn validate(path: &Path, document: &gltf::Document) -> Result<()> {
    use gltf::json::validation::Validate;
    let root = document.as_json();
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |p, e| errors.push(format!("{}: {e}", p())));
    errors.retain(|e| !e.contains("attributes[\"POSITION\"]"));
    if errors.is_empty() {
        return Ok(());
    }
    let shown = errors.iter().take(8).cloned().collect::<Vec<_>>().join("; ");
    let more = if errors.len() > 8 { format!(" (and {} more)", errors.len() - 8) } else { String::new() };
    Err(Error::format(path, format!("invalid glTF: {shown}{more}")))
}

/// Reads every buffer (GLB BIN chunk, data URI or external file); any failure is an error.
fn load_buffers(
    path: &Path,
    document: &gltf::Document,
    base: &Path,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let label = match buffer.name() {
            Some(n) => format!("buffer {} ('{n}')", buffer.index()),
            None => format!("buffer {}", buffer.index()),
        };
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| "the GLB has no BIN chunk".to_string()),
            gltf::buffer::Source::Uri(uri) => read_uri(base, uri),
        }
        .map_err(|m| Error::format(path, format!("{label}: {m}")))?;
        if data.len() < buffer.length() {
            let msg = format!("{label}: declares {} bytes but only {} were read", buffer.length(), data.len());
            return Err(Error::format(path, msg));
        }
        out.push(data);
    }
    Ok(out)
}

/// Reads the bytes a URI names: `data:` (base64), `file:` or a path relative to `base`.
fn read_uri(base: &Path, uri: &str) -> std::result::Result<Vec<u8>, String> {
    if uri.starts_with("data:") {
        return gltf::buffer::Data::from_source(gltf::buffer::Source::Uri(uri), None)
            .map(|d| d.0)
            .map_err(|e| format!("cannot decode data URI: {e}"));
    }
    let file = if let Some(rest) = uri.strip_prefix("file://").or_else(|| uri.strip_prefix("file:")) {
        std::path::PathBuf::from(percent_decode(rest)?)
    } else if uri.contains(':') {
        return Err(format!("unsupported URI scheme in '{uri}'"));
    } else {
        base.join(percent_decode(uri)?)
    };
    std::fs::read(&file).map_err(|e| format!("cannot read '{}': {e}", file.display()))
}

/// Decodes `%XX` escapes in a URI path; a `%` not followed by two hex digits is kept as is.
fn percent_decode(s: &str) -> std::result::Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = b.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
        match hex.filter(|_| b[i] == b'%').and_then(|h| u8::from_str_radix(h, 16).ok()) {
            Some(byte) => {
                out.push(byte);
                i += 3;
            }
            None => {
                out.push(b[i]);
                i += 1;
            }
        }
    }
    String::from_utf8(out).map_err(|_| format!("URI '{s}' does not decode to UTF-8"))
}

/// "mesh 'Name'" or "mesh 3" when unnamed.
fn mesh_label(index: usize, name: Option<&str>) -> String {
    match name {
        Some(n) => format!("mesh '{n}'"),
        None => format!("mesh {index}"),
    }
}

/// "node 3 ('Name')" or "node 3" when unnamed.
fn node_label(node: &gltf::Node) -> String {
    match node.name() {
        Some(n) => format!("node {} ('{n}')", node.index()),
        None => format!("node {}", node.index()),
    }
}

/// The chosen animation's channels of one node.
#[derive(Debug, Default)]
struct NodeChannels {
    translation: Option<Channel<DVec3>>,
    rotation: Option<Channel<DQuat>>,
    scale: Option<Channel<DVec3>>,
}

/// One primitive, decoded once per mesh: triangles in the mesh's frame, a material slot and,
/// when that material has an image texture, each corner's texture coordinates.
struct DecodedPrimitive {
    triangles: Vec<[Vec3; 3]>,
    material: u32,
    uv: Option<Vec<[[f32; 2]; 3]>>,
}

/// Things skipped while loading, turned into one warning string each.
#[derive(Default)]
struct Skipped {
    modes: BTreeMap<String, usize>,
    no_position: usize,
    unusable_triangles: usize,
    leftover_indices: usize,
    textures: Vec<String>,
    no_texcoord: usize,
    morph_channels: usize,
}

impl Skipped {
    fn into_warnings(self) -> Vec<String> {
        let mut w = Vec::new();
        let n_modes: usize = self.modes.values().sum();
        if n_modes > 0 {
            let names: Vec<_> = self.modes.keys().cloned().collect();
            w.push(format!("skipped {n_modes} primitives in unsupported modes ({})", names.join(", ")));
        }
        if self.no_position > 0 {
            w.push(format!("skipped {} primitives without a POSITION attribute", self.no_position));
        }
        if self.unusable_triangles > 0 {
            w.push(format!("skipped {} degenerate or non-finite triangles", self.unusable_triangles));
        }
        if self.leftover_indices > 0 {
            w.push(format!("ignored {} trailing indices that do not make a whole triangle", self.leftover_indices));
        }
        if self.no_texcoord > 0 {
            w.push(format!(
                "{} textured primitives have no TEXCOORD set for their texture; sampled at uv (0, 0)",
                self.no_texcoord
            ));
        }
        if self.morph_channels > 0 {
            w.push(format!("skipped {} animation channels of morph-target weights", self.morph_channels));
        }
        if !self.textures.is_empty() {
            w.push(format!(
                "{} base colour textures could not be loaded, used luminance 1.0 ({})",
                self.textures.len(),
                self.textures.join("; ")
            ));
        }
        w
    }
}

/// State of one load: the document, its buffers, caches and the output being built.
struct Loader<'a> {
    path: &'a Path,
    base: &'a Path,
    doc: &'a gltf::Document,
    buffers: &'a [Vec<u8>],
    meshes: HashMap<usize, Rc<Vec<DecodedPrimitive>>>,
    /// Per mesh, the nodes that instance it.
    mesh_uses: Vec<usize>,
    material_slots: HashMap<Option<usize>, u32>,
    textures: HashMap<usize, (f32, Option<Arc<LumaTexture>>)>,
    skipped: Skipped,
    out: LoadedMesh,
    /// The chosen animation's name, length and channels by node.
    animation: Option<(String, f64)>,
    channels: HashMap<usize, NodeChannels>,
}

impl<'a> Loader<'a> {
    fn new(path: &'a Path, base: &'a Path, doc: &'a gltf::Document, buffers: &'a [Vec<u8>]) -> Self {
        Loader {
            path,
            base,
            doc,
            buffers,
            meshes: HashMap::new(),
            mesh_uses: doc.nodes().filter_map(|n| n.mesh()).fold(vec![0; doc.meshes().len()], |mut u, m| {
                u[m.index()] += 1;
                u
            }),
            material_slots: HashMap::new(),
            textures: HashMap::new(),
            skipped: Skipped::default(),
            out: LoadedMesh::default(),
            animation: None,
            channels: HashMap::new(),
        }
    }

    fn finish(mut self) -> LoadedMesh {
        self.out.warnings = std::mem::take(&mut self.skipped).into_warnings();
        self.out
    }

    fn err(&self, msg: impl Into<String>) -> Error {
        Error::format(self.path, msg)
    }

    /// The default scene's root nodes, else scene 0's, else every node that is nobody's child.
    fn roots(&self) -> Vec<gltf::Node<'a>> {
        if let Some(scene) = self.doc.default_scene().or_else(|| self.doc.scenes().next()) {
            return scene.nodes().collect();
        }
        let mut is_child = vec![false; self.doc.nodes().len()];
        for child in self.doc.nodes().flat_map(|n| n.children()) {
            is_child[child.index()] = true;
        }
        self.doc.nodes().filter(|n| !is_child[n.index()]).collect()
    }

    /// Walks the node tree depth first (parent × child), emitting every mesh instance of the
    /// selected nodes; with [`Nodes::Only`] the node's subtree is emitted in its own frame and
    /// its transform in the file is returned, with its track when the animation moves it. A
    /// mesh node the animation moves (it or an ancestor is animated) is emitted in its own
    /// frame, as an animated part.
    fn walk_scene(&mut self, nodes: &Nodes) -> Result<(Mat4, Option<Track>, Vec<AnimatedPart>)> {
        let mut visited = vec![false; self.doc.nodes().len()];
        // (node, parent's world, inside the selected subtree, the chain of ancestors).
        type Item<'n> = (gltf::Node<'n>, Mat4, bool, Vec<usize>);
        let mut stack: Vec<Item<'a>> =
            self.roots().into_iter().rev().map(|n| (n, Mat4::IDENTITY, false, Vec::new())).collect();
        let named = |node: &gltf::Node, name: &str| node.name() == Some(name);
        let (mut found, mut track, mut parts) = (None, None, Vec::new());
        while let Some((node, parent, inside, mut chain)) = stack.pop() {
            if std::mem::replace(&mut visited[node.index()], true) {
                let msg = format!("{} is reached twice: the node hierarchy must be a tree", node_label(&node));
                return Err(self.err(msg));
            }
            chain.push(node.index());
            let mut world = parent * self.local_matrix(&node)?;
            let mut inside = inside;
            let chain_animated = chain.iter().any(|i| self.channels.contains_key(i));
            let node_animated = self.channels.contains_key(&node.index());
            match nodes {
                Nodes::Except(names) if names.iter().any(|n| named(&node, n)) => continue,
                Nodes::Only(name) if named(&node, name) => {
                    if found.is_some() {
                        return Err(self.err(format!("more than one node is named {name:?}; an object names one")));
                    }
                    found = Some(world);
                    if chain_animated {
                        track = Some(self.track(&chain)?);
                    }
                    (world, inside) = (Mat4::IDENTITY, true);
                }
                Nodes::Only(name) if inside && node_animated => {
                    let msg = format!(
                        "the animation moves {} inside the object's node {name:?}: an object is rigid; leave the \
                         node to a [[mesh]] entry of the file, whose moving nodes become instances of their own",
                        node_label(&node)
                    );
                    return Err(self.err(msg));
                }
                _ => {}
            }
            let emit = inside || !matches!(nodes, Nodes::Only(_));
            let moving = !matches!(nodes, Nodes::Only(_)) && chain_animated;
            if let (Some(mesh), true) = (node.mesh(), emit) {
                if moving {
                    let start = self.out.triangles.len();
                    self.emit_mesh(&mesh, &Mat4::IDENTITY)?;
                    let range = start..self.out.triangles.len();
                    parts.push(AnimatedPart { node: node_label(&node), range, track: self.track(&chain)? });
                } else {
                    self.emit_mesh(&mesh, &world)?;
                }
            }
            let children: Vec<_> = node.children().collect();
            stack.extend(children.into_iter().rev().map(|c| (c, world, inside, chain.clone())));
        }
        match nodes {
            Nodes::Only(name) => match found {
                Some(at) => Ok((at, track, parts)),
                None => {
                    let names: Vec<&str> = self.doc.nodes().filter_map(|n| n.name()).collect();
                    Err(self.err(format!("no node named {name:?}; its named nodes are {}", names.join(", "))))
                }
            },
            _ => Ok((Mat4::IDENTITY, None, parts)),
        }
    }

    /// Reads the channels of animation `a` (validated first: the accessor reader indexes and
    /// unwraps what it is given): times strictly increasing and finite, values finite, one
    /// value per time (three for CUBICSPLINE). Morph-target weights are skipped.
    fn read_animation(&mut self, a: &gltf::Animation) -> Result<()> {
        let name = a.name().unwrap_or_default().to_string();
        let mut duration = 0.0f64;
        for ch in a.channels() {
            let node = ch.target().node();
            let ctx = format!("animation {name:?}, channel {} ({})", ch.index(), node_label(&node));
            let sampler = ch.sampler();
            let interpolation = match sampler.interpolation() {
                gltf::animation::Interpolation::Step => Interpolation::Step,
                gltf::animation::Interpolation::Linear => Interpolation::Linear,
                gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let (input, output) = (sampler.input(), sampler.output());
            if input.data_type() != DataType::F32 || input.dimensions() != Dimensions::Scalar {
                return Err(self.err(format!("{ctx}: its input (times) must be SCALAR of FLOAT")));
            }
            self.check_accessor(&input, 4).map_err(|m| self.err(format!("{ctx}: input {m}")))?;
            let property = ch.target().property();
            let (dims, types): (Dimensions, &[DataType]) = match property {
                gltf::animation::Property::Translation | gltf::animation::Property::Scale => {
                    (Dimensions::Vec3, &[DataType::F32])
                }
                gltf::animation::Property::Rotation => {
                    (Dimensions::Vec4, &[DataType::F32, DataType::I8, DataType::U8, DataType::I16, DataType::U16])
                }
                gltf::animation::Property::MorphTargetWeights => {
                    self.skipped.morph_channels += 1;
                    continue;
                }
            };
            if output.dimensions() != dims || !types.contains(&output.data_type()) {
                let msg = format!(
                    "{ctx}: its output must be {dims:?} of {types:?}, found {:?} of {:?}",
                    output.dimensions(),
                    output.data_type()
                );
                return Err(self.err(msg));
            }
            let elem = output.data_type().size() * if dims == Dimensions::Vec3 { 3 } else { 4 };
            self.check_accessor(&output, elem).map_err(|m| self.err(format!("{ctx}: output {m}")))?;
            let reader = ch.reader(self.buffer_data());
            let times: Vec<f64> = reader.read_inputs().map(|i| i.map(f64::from).collect()).unwrap_or_default();
            if times.iter().any(|t| !t.is_finite() || *t < 0.0) || times.windows(2).any(|w| w[1] <= w[0]) {
                return Err(self.err(format!("{ctx}: its times must be finite, ≥ 0 and strictly increasing")));
            }
            let per = if interpolation == Interpolation::CubicSpline { 3 } else { 1 };
            if output.count() != per * times.len() {
                let msg = format!(
                    "{ctx}: {} output values for {} times; {interpolation:?} needs {}",
                    output.count(),
                    times.len(),
                    per * times.len()
                );
                return Err(self.err(msg));
            }
            let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
            let path = self.path;
            let bad = || Error::format(path, format!("{ctx}: its output contains a non-finite value"));
            let entry = self.channels.entry(node.index()).or_default();
            match reader.read_outputs() {
                Some(gltf::animation::util::ReadOutputs::Translations(it)) => {
                    let values: Vec<DVec3> = it.map(|v| Vec3::from(v).as_dvec3()).collect();
                    if !values.iter().all(|v| finite(&v.to_array())) {
                        return Err(bad());
                    }
                    entry.translation = Some(Channel { times: times.clone(), values, interpolation });
                }
                Some(gltf::animation::util::ReadOutputs::Scales(it)) => {
                    let values: Vec<DVec3> = it.map(|v| Vec3::from(v).as_dvec3()).collect();
                    if !values.iter().all(|v| finite(&v.to_array())) {
                        return Err(bad());
                    }
                    entry.scale = Some(Channel { times: times.clone(), values, interpolation });
                }
                Some(gltf::animation::util::ReadOutputs::Rotations(r)) => {
                    let values: Vec<DQuat> = r.into_f32().map(|q| Quat::from_array(q).as_dquat()).collect();
                    if !values.iter().all(|q| finite(&q.to_array())) {
                        return Err(bad());
                    }
                    let keys = values.iter().skip(per / 3).step_by(per);
                    if keys.clone().any(|q| q.length_squared() == 0.0) {
                        return Err(self.err(format!("{ctx}: a rotation keyframe is the zero quaternion")));
                    }
                    entry.rotation = Some(Channel { times: times.clone(), values, interpolation });
                }
                _ => return Err(self.err(format!("{ctx}: its output cannot be read"))),
            }
            duration = duration.max(times.last().copied().unwrap_or(0.0));
        }
        self.animation = Some((name, duration));
        Ok(())
    }

    /// The motion of the node at the end of `chain` (root first) under the animation.
    fn track(&self, chain: &[usize]) -> Result<Track> {
        let (animation, duration) = self.animation.clone().unwrap_or_default();
        let mut levels = Vec::with_capacity(chain.len());
        for &i in chain {
            let Some(node) = self.doc.nodes().nth(i) else {
                return Err(self.err(format!("node {i} is out of range")));
            };
            let ch = self.channels.get(&i);
            let level = match node.transform() {
                gltf::scene::Transform::Matrix { .. } => {
                    if ch.is_some() {
                        let msg = format!(
                            "{} is animated but given by a matrix: glTF animates TRS nodes only",
                            node_label(&node)
                        );
                        return Err(self.err(msg));
                    }
                    let m = self.local_matrix(&node)?.as_dmat4();
                    Level { matrix: Some(m), ..Level::rest(DVec3::ZERO, DQuat::IDENTITY, DVec3::ONE) }
                }
                gltf::scene::Transform::Decomposed { translation, rotation, scale } => {
                    let q = Quat::from_array(rotation).normalize().as_dquat();
                    let mut l = Level::rest(Vec3::from(translation).as_dvec3(), q, Vec3::from(scale).as_dvec3());
                    if let Some(c) = ch {
                        l.translation_channel = c.translation.clone();
                        l.rotation_channel = c.rotation.clone();
                        l.scale_channel = c.scale.clone();
                    }
                    l
                }
            };
            levels.push(level);
        }
        let node = chain.last().and_then(|&i| self.doc.nodes().nth(i)).map_or_else(String::new, |n| node_label(&n));
        let track = Track { animation, node, levels, duration, to_world: DMat4::IDENTITY };
        if let Err(t) = track.check_affine() {
            let msg = format!(
                "animation {:?} shears {} at {t} s (a non-uniform scale under a turning parent): an instance is \
                 placed by a translation, a rotation and a scale along its own axes",
                track.animation, track.node
            );
            return Err(self.err(msg));
        }
        Ok(track)
    }

    /// The node's TRS or matrix transform; non-finite values are an error.
    fn local_matrix(&self, node: &gltf::Node) -> Result<Mat4> {
        let m = match node.transform() {
            gltf::scene::Transform::Matrix { matrix } => Mat4::from_cols_array_2d(&matrix),
            gltf::scene::Transform::Decomposed { translation, rotation, scale } => {
                let q = Quat::from_array(rotation);
                if q.length_squared() == 0.0 {
                    return Err(self.err(format!("{}: rotation quaternion is zero", node_label(node))));
                }
                Mat4::from_scale_rotation_translation(scale.into(), q.normalize(), translation.into())
            }
        };
        if !m.is_finite() {
            return Err(self.err(format!("{}: transform contains a non-finite value", node_label(node))));
        }
        Ok(m)
    }

    /// Appends one instance of `mesh`, transformed by `world`. A mesh one node instances is
    /// placed where it was decoded and moved along; one several nodes share is decoded once.
    fn emit_mesh(&mut self, mesh: &gltf::Mesh, world: &Mat4) -> Result<()> {
        let mirrored = world.determinant() < 0.0;
        if self.mesh_uses[mesh.index()] <= 1 && !self.meshes.contains_key(&mesh.index()) {
            for prim in self.decode_mesh(mesh)? {
                self.emit_owned(prim, world, mirrored);
            }
            return Ok(());
        }
        let prims = match self.meshes.get(&mesh.index()) {
            Some(p) => Rc::clone(p),
            None => {
                let p = Rc::new(self.decode_mesh(mesh)?);
                self.meshes.insert(mesh.index(), Rc::clone(&p));
                p
            }
        };
        for prim in prims.iter() {
            let with_uv = prim.uv.is_some() || !self.out.uv.is_empty();
            if with_uv {
                self.out.uv.resize(self.out.triangles.len(), [[0.0; 2]; 3]);
            }
            for (k, tri) in prim.triangles.iter().enumerate() {
                let uv = prim.uv.as_ref().map_or([[0.0; 2]; 3], |uv| uv[k]);
                let Some((t, uv)) = self.placed(tri, uv, world, mirrored) else { continue };
                self.out.triangles.push(t);
                self.out.material.push(prim.material);
                if with_uv {
                    self.out.uv.push(uv);
                }
            }
        }
        Ok(())
    }

    /// As [`Loader::emit_mesh`] for one primitive of a mesh used once: its own buffers,
    /// placed in place and compacted, become (or join) the output.
    fn emit_owned(&mut self, prim: DecodedPrimitive, world: &Mat4, mirrored: bool) {
        let DecodedPrimitive { mut triangles, material, mut uv } = prim;
        let with_uv = uv.is_some() || !self.out.uv.is_empty();
        let mut kept = 0;
        for k in 0..triangles.len() {
            let corners = uv.as_ref().map_or([[0.0; 2]; 3], |uv| uv[k]);
            let Some((t, corners)) = self.placed(&triangles[k], corners, world, mirrored) else { continue };
            triangles[kept] = t;
            if let Some(uv) = uv.as_mut() {
                uv[kept] = corners;
            }
            kept += 1;
        }
        triangles.truncate(kept);
        if with_uv {
            self.out.uv.resize(self.out.triangles.len(), [[0.0; 2]; 3]);
            match uv {
                Some(mut uv) => {
                    uv.truncate(kept);
                    append(&mut self.out.uv, uv);
                }
                None => self.out.uv.resize(self.out.triangles.len() + kept, [[0.0; 2]; 3]),
            }
        }
        self.out.material.resize(self.out.material.len() + kept, material);
        append(&mut self.out.triangles, triangles);
    }

    /// Triangle `tri` (texture corners `uv`) placed by `world`, its winding kept when `world`
    /// mirrors; `None`, counted, when the placed triangle is unusable.
    fn placed(
        &mut self,
        tri: &[Vec3; 3],
        mut uv: [[f32; 2]; 3],
        world: &Mat4,
        mirrored: bool,
    ) -> Option<([Vec3; 3], [[f32; 2]; 3])> {
        let mut t = tri.map(|v| world.transform_point3(v));
        if mirrored {
            t.swap(1, 2);
            uv.swap(1, 2);
        }
        if is_usable_triangle(&t) {
            Some((t, uv))
        } else {
            self.skipped.unusable_triangles += 1;
            None
        }
    }

    fn decode_mesh(&mut self, mesh: &gltf::Mesh) -> Result<Vec<DecodedPrimitive>> {
        let mut out = Vec::new();
        for prim in mesh.primitives() {
            let ctx = format!("{} primitive {}", mesh_label(mesh.index(), mesh.name()), prim.index());
            if let Some(p) = self.decode_primitive(&prim, &ctx)? {
                out.push(p);
            }
        }
        Ok(out)
    }

    /// Triangles of one primitive in its mesh's frame; `None` when skipped (with a count).
    fn decode_primitive(&mut self, prim: &gltf::Primitive, ctx: &str) -> Result<Option<DecodedPrimitive>> {
        let mode = prim.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            *self.skipped.modes.entry(format!("{mode:?}")).or_default() += 1;
            return Ok(None);
        }
        let Some(positions) = self.read_positions(prim, ctx)? else {
            self.skipped.no_position += 1;
            return Ok(None);
        };
        let indices = self.read_indices(prim, positions.len(), ctx)?;
        let (corners, leftover) = triangle_corners(mode, &indices);
        self.skipped.leftover_indices += leftover;
        let triangles = corners.iter().map(|c| c.map(|i| positions[i as usize])).collect();
        let material = self.material_slot(&prim.material());
        let uv = match &self.out.materials[material as usize].texture {
            SurfaceTexture::Image(_) => {
                let set = prim.material().pbr_metallic_roughness().base_color_texture().map_or(0, |t| t.tex_coord());
                match self.read_tex_coords(prim, set, positions.len(), ctx)? {
                    Some(uv) => Some(corners.iter().map(|c| c.map(|i| uv[i as usize])).collect()),
                    None => {
                        self.skipped.no_texcoord += 1;
                        Some(vec![[[0.0; 2]; 3]; corners.len()])
                    }
                }
            }
            _ => None,
        };
        Ok(Some(DecodedPrimitive { triangles, material, uv }))
    }

    /// TEXCOORD_`set` as f32 pairs (normalised integers converted), bounds-checked and with at
    /// least one pair per vertex; `None` when the attribute is absent.
    fn read_tex_coords(
        &self,
        prim: &gltf::Primitive<'a>,
        set: u32,
        n_vertices: usize,
        ctx: &str,
    ) -> Result<Option<Vec<[f32; 2]>>> {
        let Some(acc) = prim.get(&Semantic::TexCoords(set)) else {
            return Ok(None);
        };
        let size = match (acc.data_type(), acc.dimensions()) {
            (DataType::F32, Dimensions::Vec2) => 8,
            (DataType::U16, Dimensions::Vec2) if acc.normalized() => 4,
            (DataType::U8, Dimensions::Vec2) if acc.normalized() => 2,
            (t, d) => {
                let msg = format!(
                    "{ctx}: TEXCOORD_{set} must be VEC2 of FLOAT or normalised UNSIGNED_BYTE/SHORT, found {d:?} of {t:?}"
                );
                return Err(self.err(msg));
            }
        };
        self.check_accessor(&acc, size).map_err(|m| self.err(format!("{ctx}: TEXCOORD_{set} {m}")))?;
        if acc.count() < n_vertices {
            let msg = format!("{ctx}: TEXCOORD_{set} has {} entries for {n_vertices} vertices", acc.count());
            return Err(self.err(msg));
        }
        let reader = prim.reader(self.buffer_data());
        let iter =
            reader.read_tex_coords(set).ok_or_else(|| self.err(format!("{ctx}: TEXCOORD_{set} cannot be read")))?;
        let uv: Vec<[f32; 2]> = iter.into_f32().collect();
        if uv.iter().flatten().any(|c| !c.is_finite()) {
            return Err(self.err(format!("{ctx}: TEXCOORD_{set} contains a non-finite value")));
        }
        Ok(Some(uv))
    }

    /// Slice accessor for gltf's reader: buffer bytes by buffer index.
    fn buffer_data(&self) -> impl Clone + Fn(gltf::Buffer<'a>) -> Option<&'a [u8]> {
        let buffers = self.buffers;
        move |b: gltf::Buffer<'a>| buffers.get(b.index()).map(|v| v.as_slice())
    }

    /// POSITION as VEC3 FLOAT, bounds-checked and finite; `None` when the attribute is absent.
    fn read_positions(&self, prim: &gltf::Primitive<'a>, ctx: &str) -> Result<Option<Vec<Vec3>>> {
        let Some(acc) = prim.get(&Semantic::Positions) else {
            return Ok(None);
        };
        if acc.data_type() != DataType::F32 || acc.dimensions() != Dimensions::Vec3 {
            let msg =
                format!("{ctx}: POSITION must be VEC3 of FLOAT, found {:?} of {:?}", acc.dimensions(), acc.data_type());
            return Err(self.err(msg));
        }
        self.check_accessor(&acc, 12).map_err(|m| self.err(format!("{ctx}: POSITION {m}")))?;
        let reader = prim.reader(self.buffer_data());
        let iter = reader.read_positions().ok_or_else(|| self.err(format!("{ctx}: POSITION cannot be read")))?;
        let positions: Vec<Vec3> = iter.map(Vec3::from).collect();
        if let Some(v) = positions.iter().position(|p| !p.is_finite()) {
            let msg = format!("{ctx}: POSITION contains a non-finite value (vertex {v})");
            return Err(self.err(msg));
        }
        Ok(Some(positions))
    }

    /// Indices as u32 (0..n when not indexed), each checked against the vertex count.
    fn read_indices(&self, prim: &gltf::Primitive<'a>, n_vertices: usize, ctx: &str) -> Result<Vec<u32>> {
        let Some(acc) = prim.indices() else {
            return u32::try_from(n_vertices)
                .map(|n| (0..n).collect())
                .map_err(|_| self.err(format!("{ctx}: too many vertices")));
        };
        let size = match (acc.data_type(), acc.dimensions()) {
            (DataType::U8, Dimensions::Scalar) => 1,
            (DataType::U16, Dimensions::Scalar) => 2,
            (DataType::U32, Dimensions::Scalar) => 4,
            (t, d) => {
                let msg = format!("{ctx}: indices must be a SCALAR of unsigned integers, found {d:?} of {t:?}");
                return Err(self.err(msg));
            }
        };
        self.check_accessor(&acc, size).map_err(|m| self.err(format!("{ctx}: indices {m}")))?;
        let reader = prim.reader(self.buffer_data());
        let iter = reader.read_indices().ok_or_else(|| self.err(format!("{ctx}: indices cannot be read")))?;
        let indices: Vec<u32> = iter.into_u32().collect();
        if let Some((at, i)) = indices.iter().enumerate().find(|(_, &i)| i as usize >= n_vertices) {
            let msg =
                format!("{ctx}: index {i} at position {at} is out of range (the primitive has {n_vertices} vertices)");
            return Err(self.err(msg));
        }
        Ok(indices)
    }

    /// Checks everything gltf's accessor reader assumes (count ≥ 1, stride ≥ element size, all
    /// bytes inside the view and the view inside its buffer), for the base and sparse parts.
    fn check_accessor(&self, acc: &gltf::Accessor, elem: usize) -> std::result::Result<(), String> {
        let index = acc.index();
        if acc.count() == 0 {
            return Err(format!("(accessor {index}) has count 0"));
        }
        if let Some(view) = acc.view() {
            self.check_span(&view, acc.offset(), acc.count(), elem).map_err(|m| format!("(accessor {index}) {m}"))?;
        }
        if let Some(sparse) = acc.sparse() {
            if sparse.count() == 0 {
                return Err(format!("(accessor {index}) has a sparse count of 0"));
            }
            let (ix, vals) = (sparse.indices(), sparse.values());
            self.check_span(&ix.view(), ix.offset(), sparse.count(), ix.index_type().size())
                .map_err(|m| format!("(accessor {index}) sparse indices {m}"))?;
            self.check_span(&vals.view(), vals.offset(), sparse.count(), elem)
                .map_err(|m| format!("(accessor {index}) sparse values {m}"))?;
        }
        Ok(())
    }

    /// `count` elements of `elem` bytes from `offset` in `view` fit the view and its buffer.
    fn check_span(
        &self,
        view: &gltf::buffer::View,
        offset: usize,
        count: usize,
        elem: usize,
    ) -> std::result::Result<(), String> {
        let stride = view.stride().unwrap_or(elem);
        if stride < elem {
            return Err(format!("byteStride {stride} is smaller than its element size {elem}"));
        }
        let end = stride.checked_mul(count - 1).and_then(|s| s.checked_add(offset)).and_then(|s| s.checked_add(elem));
        if end.is_none_or(|e| e > view.length()) {
            return Err(format!("runs past the end of bufferView {}", view.index()));
        }
        let buffer_len = self.buffers.get(view.buffer().index()).map_or(0, Vec::len);
        if view.offset().checked_add(view.length()).is_none_or(|e| e > buffer_len) {
            return Err(format!("bufferView {} runs past the end of buffer {}", view.index(), view.buffer().index()));
        }
        Ok(())
    }

    /// Index into `out.materials` for a glTF material, converting it on first use.
    fn material_slot(&mut self, mat: &gltf::Material) -> u32 {
        if let Some(&slot) = self.material_slots.get(&mat.index()) {
            return slot;
        }
        let m = match mat.index() {
            None => Material::default(),
            Some(index) => self.convert_material(mat, index),
        };
        self.out.materials.push(m);
        let slot = (self.out.materials.len() - 1) as u32;
        self.material_slots.insert(mat.index(), slot);
        slot
    }

    fn convert_material(&mut self, mat: &gltf::Material, index: usize) -> Material {
        let pbr = mat.pbr_metallic_roughness();
        let color = pbr.base_color_factor();
        let (texture_luminance, texture) = match pbr.base_color_texture() {
            Some(info) => self.texture(&info.texture()),
            None => (1.0, None),
        };
        let transmission = match mat.transmission() {
            Some(t) => t.transmission_factor(),
            None if mat.alpha_mode() == gltf::material::AlphaMode::Blend => 1.0 - color[3],
            None => 0.0,
        };
        // Unnamed materials are named after the file, so two files' `material_0` stay apart.
        let stem = self.path.file_stem().map_or("mesh".into(), |s| s.to_string_lossy());
        let name = mat.name().map_or_else(|| format!("{stem}:material_{index}"), str::to_owned);
        let mut m = Material::from_pbr(
            &name,
            color,
            texture_luminance,
            pbr.metallic_factor(),
            pbr.roughness_factor(),
            transmission,
        );
        m.texture = texture.map_or(SurfaceTexture::None, SurfaceTexture::Image);
        m
    }

    /// A base-colour texture (cached by texture): its image's mean linear luminance and the
    /// image normalised to a mean of 1 with the sampler's wrap modes (`None` for a black
    /// image); luminance 1.0 and no texture, with a warning, when the image cannot be loaded.
    fn texture(&mut self, texture: &gltf::Texture) -> (f32, Option<Arc<LumaTexture>>) {
        if let Some(t) = self.textures.get(&texture.index()) {
            return t.clone();
        }
        let image = texture.source().index();
        let t = match self.image_bytes(image).and_then(|b| decode_luminance(&b)) {
            Ok((w, h, texels, mean)) => {
                let sampler = texture.sampler();
                let (s, t) = (Wrap::from(sampler.wrap_s()), Wrap::from(sampler.wrap_t()));
                (mean, LumaTexture::normalised(w, h, texels, s, t).map(Arc::new))
            }
            Err(e) => {
                self.skipped.textures.push(format!("image {image}: {e}"));
                (1.0, None)
            }
        };
        self.textures.insert(texture.index(), t.clone());
        t
    }

    /// The encoded bytes of an image, from its bufferView or URI.
    fn image_bytes(&self, image: usize) -> std::result::Result<Vec<u8>, String> {
        let json = self.doc.as_json().images.get(image).ok_or("no such image")?;
        if let Some(view) = json.buffer_view.and_then(|v| self.doc.views().nth(v.value())) {
            let start = view.offset();
            let bytes = view
                .offset()
                .checked_add(view.length())
                .and_then(|end| self.buffers.get(view.buffer().index())?.get(start..end))
                .ok_or_else(|| format!("bufferView {} runs past the end of its buffer", view.index()))?;
            return Ok(bytes.to_vec());
        }
        match &json.uri {
            Some(uri) => read_uri(self.base, uri),
            None => Err("the image has neither a uri nor a bufferView".into()),
        }
    }
}

/// Vertex-index triples for a triangle mode (glTF 2.0 §3.7.2.1), and how many trailing
/// indices of a TRIANGLES list were left over.
fn triangle_corners(mode: Mode, idx: &[u32]) -> (Vec<[u32; 3]>, usize) {
    let n = idx.len();
    match mode {
        Mode::Triangles => (idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(), n % 3),
        Mode::TriangleStrip => {
            let tris = (0..n.saturating_sub(2))
                .map(|i| if i % 2 == 0 { [idx[i], idx[i + 1], idx[i + 2]] } else { [idx[i], idx[i + 2], idx[i + 1]] })
                .collect();
            (tris, 0)
        }
        Mode::TriangleFan => ((0..n.saturating_sub(2)).map(|i| [idx[i + 1], idx[i + 2], idx[0]]).collect(), 0),
        _ => (Vec::new(), 0),
    }
}
