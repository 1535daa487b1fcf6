//! WGSL sources: each shader is its own text with the files it includes concatenated in front,
//! embedded in the binary, and validated with naga. The cast core's files live in `shaders/`
//! (types, the hash RNG, the traversal, the cast); a sensor's shader lives in its folder beside
//! its Rust twin and names the includes it needs.

/// A WGSL file that shaders include (concatenated in front of a shader's own text).
#[derive(Debug)]
pub struct Include {
    /// Its name, for messages.
    pub name: &'static str,
    /// Its text.
    pub text: &'static str,
}

/// The records every pass shares (`Ray`, `Hit`, `Material`…), twins in [`crate::layout`].
pub const TYPES: Include = Include { name: "types.wgsl", text: include_str!("../../shaders/types.wgsl") };
/// The hash RNG, twin [`crate::cpu::rng`].
pub const RNG: Include = Include { name: "rng.wgsl", text: include_str!("../../shaders/rng.wgsl") };
/// The CWBVH traversal of the cast core.
pub const TRAVERSE: Include = Include { name: "traverse.wgsl", text: include_str!("../../shaders/traverse.wgsl") };

/// A top-level shader: its name, its own text, and the files it includes, in order.
#[derive(Debug)]
pub struct ShaderSource {
    /// Its file name (the shader module's label).
    pub name: &'static str,
    /// Its own source text.
    pub body: &'static str,
    /// The files in front of it, in include order.
    pub includes: &'static [&'static Include],
}

/// The composed source of `shader` (its includes first).
pub fn source(shader: &ShaderSource) -> String {
    let mut out = String::new();
    for inc in shader.includes {
        out.push_str(inc.text);
        out.push('\n');
    }
    out.push_str(shader.body);
    out
}

/// Parses and validates `shader` with naga; the module, or naga's rendered message.
pub fn validate(shader: &ShaderSource) -> crate::Result<naga::Module> {
    let src = source(shader);
    let name = shader.name;
    let module = naga::front::wgsl::parse_str(&src)
        .map_err(|e| crate::Error::Shader { name: name.into(), message: e.emit_to_string(&src) })?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| crate::Error::Shader { name: name.into(), message: e.emit_to_string(&src) })?;
    Ok(module)
}

/// (size, [(member, offset)]) of the WGSL struct `name` in `shader`, by naga's layouter.
#[cfg(test)]
pub(crate) fn wgsl_layout(shader: &ShaderSource, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = validate(shader).expect("valid shader");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect();
                return (*span, m);
            }
        }
    }
    panic!("struct {name} not found in {}", shader.name);
}

/// Asserts that the Rust mirror `$rust` has the size and member offsets of WGSL struct `$wgsl`
/// in `$shader`: `check_layout!(&SHADER, "LidarBeam", GpuLidarBeam, [("ring", ring), …])`.
#[cfg(test)]
macro_rules! check_layout {
    ($shader:expr, $wgsl:expr, $rust:ty, [$(($wname:expr, $field:ident)),* $(,)?]) => {{
        let (span, members) = $crate::gpu::shaders::wgsl_layout($shader, $wgsl);
        assert_eq!(span as usize, std::mem::size_of::<$rust>(), "size of {} vs {}", $wgsl, stringify!($rust));
        $(
            let off = members
                .iter()
                .find(|(n, _)| n == $wname)
                .unwrap_or_else(|| panic!("{}.{} missing", $wgsl, $wname))
                .1;
            assert_eq!(off as usize, std::mem::offset_of!($rust, $field), "offset of {}.{}", $wgsl, $wname);
        )*
    }};
}
#[cfg(test)]
pub(crate) use check_layout;
