//! One mesh file's triangles as a loader hands them over, and which triangles are kept.

use glam::Vec3;

use crate::scene::material::Material;

/// Triangles of one mesh file, in the file's own coordinates (node transforms applied).
#[derive(Debug, Clone, Default)]
pub struct LoadedMesh {
    /// Triangle vertices, three per triangle, metres in the file's frame.
    pub triangles: Vec<[Vec3; 3]>,
    /// Index into `materials` for each triangle.
    pub material: Vec<u32>,
    /// Materials referenced by this file (a default one is added when primitives have none).
    pub materials: Vec<Material>,
    /// Base-colour texture coordinates of each triangle's corners: empty when no material of
    /// the file has an image texture, else one entry per triangle (zeros where untextured).
    pub uv: Vec<[[f32; 2]; 3]>,
    /// Things skipped while loading (degenerate triangles, unsupported primitive modes, missing
    /// textures…), each with a count: worth one warning each, not fatal.
    pub warnings: Vec<String>,
}

/// True when all three vertices are finite and the triangle has a non-zero area.
pub fn is_usable_triangle(t: &[Vec3; 3]) -> bool {
    t.iter().all(|v| v.is_finite()) && (t[1] - t[0]).cross(t[2] - t[0]).length_squared() > 0.0
}

/// Appends `more` to `to`, taking `more`'s buffer when `to` is empty: a large mesh's
/// triangles are moved along the loader, not copied.
pub(crate) fn append<T: Copy>(to: &mut Vec<T>, more: Vec<T>) {
    if to.is_empty() {
        *to = more;
    } else {
        to.extend_from_slice(&more);
    }
}
