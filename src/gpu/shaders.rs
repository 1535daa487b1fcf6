//! WGSL sources, composed by concatenating `shaders/shared/` files in front of each shader,
//! embedded in the binary, and validated with naga.

/// Shared files, in include order.
const SHARED: [(&str, &str); 6] = [
    ("shared/types.wgsl", include_str!("../../shaders/shared/types.wgsl")),
    ("shared/rng.wgsl", include_str!("../../shaders/shared/rng.wgsl")),
    ("shared/traverse.wgsl", include_str!("../../shaders/shared/traverse.wgsl")),
    ("shared/projector.wgsl", include_str!("../../shaders/shared/projector.wgsl")),
    ("shared/texture.wgsl", include_str!("../../shaders/shared/texture.wgsl")),
    ("shared/pattern.wgsl", include_str!("../../shaders/shared/pattern.wgsl")),
];

/// A top-level shader: name and which shared files it includes.
pub struct ShaderSource {
    /// File name under `shaders/`.
    pub name: &'static str,
    /// Its own source text.
    pub body: &'static str,
    /// Shared files it includes (by name).
    pub includes: &'static [&'static str],
}

/// Every top-level shader of the project.
pub const SHADERS: &[ShaderSource] = &[
    ShaderSource {
        name: "raycast.wgsl",
        body: include_str!("../../shaders/raycast.wgsl"),
        includes: &["shared/types.wgsl", "shared/traverse.wgsl"],
    },
    ShaderSource {
        name: "lidar.wgsl",
        body: include_str!("../../shaders/lidar.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl"],
    },
    ShaderSource {
        name: "sonar.wgsl",
        body: include_str!("../../shaders/sonar.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl"],
    },
    ShaderSource {
        name: "structured_light.wgsl",
        body: include_str!("../../shaders/structured_light.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl", "shared/pattern.wgsl", "shared/texture.wgsl"],
    },
    ShaderSource {
        name: "block_match.wgsl",
        body: include_str!("../../shaders/block_match.wgsl"),
        includes: &["shared/types.wgsl"],
    },
    ShaderSource {
        name: "projector.wgsl",
        body: include_str!("../../shaders/projector.wgsl"),
        includes: &["shared/types.wgsl", "shared/projector.wgsl"],
    },
    ShaderSource {
        name: "light_striper.wgsl",
        body: include_str!("../../shaders/light_striper.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl"],
    },
    ShaderSource {
        name: "ir_proximity.wgsl",
        body: include_str!("../../shaders/ir_proximity.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl", "shared/projector.wgsl"],
    },
    ShaderSource {
        name: "tof.wgsl",
        body: include_str!("../../shaders/tof.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl", "shared/projector.wgsl", "shared/texture.wgsl"],
    },
    ShaderSource {
        name: "stereo.wgsl",
        body: include_str!("../../shaders/stereo.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl", "shared/pattern.wgsl", "shared/texture.wgsl"],
    },
    ShaderSource {
        name: "camera.wgsl",
        body: include_str!("../../shaders/camera.wgsl"),
        includes: &["shared/types.wgsl", "shared/rng.wgsl", "shared/texture.wgsl"],
    },
];

/// The composed source of shader `name` (shared includes first).
pub fn source(name: &str) -> String {
    let shader =
        SHADERS.iter().find(|s| s.name == name).unwrap_or_else(|| panic!("unknown shader {name}: add it to SHADERS"));
    let mut out = String::new();
    for inc in shader.includes {
        let (_, text) = SHARED.iter().find(|(n, _)| n == inc).expect("shared include listed in SHARED");
        out.push_str(text);
        out.push('\n');
    }
    out.push_str(shader.body);
    out
}

/// Parses and validates `name` with naga; the module, or naga's rendered message.
pub fn validate(name: &str) -> crate::Result<naga::Module> {
    let src = source(name);
    let module = naga::front::wgsl::parse_str(&src)
        .map_err(|e| crate::Error::Shader { name: name.into(), message: e.emit_to_string(&src) })?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| crate::Error::Shader { name: name.into(), message: e.emit_to_string(&src) })?;
    Ok(module)
}
