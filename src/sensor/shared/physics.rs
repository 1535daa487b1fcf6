//! Physical constants, once on each side: here for Rust (the host and the twins) and in
//! `physics.wgsl` for the passes; a test pins the two to each other.

use crate::engine::wgsl::Include;

/// Speed of light in vacuum, m/s (exact, SI).
pub const SPEED_OF_LIGHT: f64 = 299_792_458.0;

/// The WGSL side: `SPEED_OF_LIGHT` as the passes use it (f32).
pub const WGSL: Include = Include { name: "physics.wgsl", text: include_str!("physics.wgsl") };

#[cfg(test)]
mod tests {
    use super::*;

    /// The WGSL constant is the f32 nearest the Rust one: what each twin computes with.
    #[test]
    fn wgsl_constants_are_the_rust_ones() {
        let module = naga::front::wgsl::parse_str(WGSL.text).expect("physics.wgsl parses");
        let (_, c) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some("SPEED_OF_LIGHT"))
            .expect("SPEED_OF_LIGHT in physics.wgsl");
        match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::F32(v)) => assert_eq!(v, SPEED_OF_LIGHT as f32),
            ref e => panic!("SPEED_OF_LIGHT is not an f32 literal: {e:?}"),
        }
    }
}
