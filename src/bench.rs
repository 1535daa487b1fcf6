//! `rangesim bench`: BVH build time, rays/s of the cast core (GPU path and CPU reference side
//! by side), and end-to-end frames/s of `render`, on the shipped scenes.

use std::path::Path;

use crate::error::Result;

/// Runs the benchmark and returns a printable report.
pub fn run(_scenes: &Path, _quick: bool) -> Result<String> {
    Ok(String::new())
}
