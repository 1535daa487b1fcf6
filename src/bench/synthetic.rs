//! Synthetic scenes of any size for the bench: rolling terrain strewn with boulders, 200 m
//! across, z up, centred on the origin, written as a binary glTF so that `render` loads it
//! like any other asset.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;

use crate::cpu::rng::{rng_key, rng_uniform};
use crate::error::{Error, Result};

/// Half the terrain's side, metres.
pub const HALF_SIZE_M: f32 = 100.0;
/// Icosphere subdivisions of a boulder: 20 · 4³ = 1280 triangles.
const BOULDER_LEVEL: u32 = 3;

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Three vertex indices per triangle.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// Triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
}

/// Terrain height at (x, y), metres: two octaves of gentle hills.
pub fn height(x: f32, y: f32) -> f32 {
    1.5 * (x / 17.0).sin() * (y / 23.0).cos() + 0.4 * (x / 5.0 + y / 7.0).sin()
}

/// About `triangles` triangles (at least 2): half a terrain grid, half boulders of 1280
/// triangles each, placed from `seed`. A 6 m circle round the origin stays clear for sensors.
pub fn terrain_with_boulders(triangles: usize, seed: u32) -> Mesh {
    let cells = ((triangles / 4) as f64).sqrt().max(1.0) as usize;
    let mut mesh = Mesh::default();
    let step = 2.0 * HALF_SIZE_M / cells as f32;
    for j in 0..=cells {
        for i in 0..=cells {
            let (x, y) = (-HALF_SIZE_M + i as f32 * step, -HALF_SIZE_M + j as f32 * step);
            mesh.positions.push(Vec3::new(x, y, height(x, y)));
        }
    }
    let at = |i: usize, j: usize| (j * (cells + 1) + i) as u32;
    for j in 0..cells {
        for i in 0..cells {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            mesh.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    let sphere = icosphere(BOULDER_LEVEL);
    let boulders = triangles.saturating_sub(mesh.triangle_count()) / sphere.triangle_count();
    let key = rng_key(seed, 0, 0, 0);
    let mut draw = 0u32;
    let mut next = || {
        draw += 1;
        rng_uniform(key, draw)
    };
    let mut placed = 0;
    while placed < boulders {
        let (x, y) = ((next() * 2.0 - 1.0) * HALF_SIZE_M * 0.98, (next() * 2.0 - 1.0) * HALF_SIZE_M * 0.98);
        let r = 0.3 + 2.2 * next() * next();
        let squash = 0.6 + 0.4 * next();
        if x.hypot(y) < 6.0 + r {
            continue;
        }
        let centre = Vec3::new(x, y, height(x, y) + 0.3 * r);
        let base = mesh.positions.len() as u32;
        mesh.positions.extend(sphere.positions.iter().map(|p| centre + *p * Vec3::new(r, r, r * squash)));
        mesh.indices.extend(sphere.indices.iter().map(|i| base + i));
        placed += 1;
    }
    mesh
}

/// Unit icosphere with shared vertices: the icosahedron subdivided `level` times.
pub fn icosphere(level: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from(*p).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]).normalize());
                positions.len() as u32 - 1
            })
        };
        faces = faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let ab = midpoint(a, b, &mut positions);
                let bc = midpoint(b, c, &mut positions);
                let ca = midpoint(c, a, &mut positions);
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    Mesh { positions, indices: faces.into_iter().flatten().collect() }
}

/// Writes `mesh` as a binary glTF (one mesh, positions and u32 indices, z up as stored).
pub fn write_glb(mesh: &Mesh, path: &Path) -> Result<()> {
    let mut bin: Vec<u8> =
        bytemuck::cast_slice(&mesh.positions.iter().map(|p| p.to_array()).collect::<Vec<_>>()).to_vec();
    let positions_len = bin.len();
    bin.extend_from_slice(bytemuck::cast_slice(&mesh.indices));
    let (lo, hi) =
        mesh.positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let doc = serde_json::json!({
        "asset": { "version": "2.0", "generator": "rangesim bench" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "terrain" }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": positions_len, "target": 34962 },
            { "buffer": 0, "byteOffset": positions_len, "byteLength": bin.len() - positions_len, "target": 34963 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": mesh.positions.len(), "type": "VEC3",
              "min": lo.to_array(), "max": hi.to_array() },
            { "bufferView": 1, "componentType": 5125, "count": mesh.indices.len(), "type": "SCALAR" }
        ]
    });
    let mut json = serde_json::to_vec(&doc).map_err(|e| Error::format(path, e.to_string()))?;
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let length = u32::try_from(12 + 8 + json.len() + 8 + bin.len())
        .map_err(|_| Error::Limit(format!("{}: a binary glTF holds at most 4 GiB", path.display())))?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    let bytes = glb.to_vec().map_err(|e| Error::format(path, e.to_string()))?;
    crate::output::atomic::write(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_counts_and_radius() {
        let s = icosphere(3);
        assert_eq!(s.triangle_count(), 1280);
        assert_eq!(s.positions.len(), 642, "shared vertices: 10 · 4³ + 2");
        assert!(s.positions.iter().all(|p| (p.length() - 1.0).abs() < 1e-6));
    }

    #[test]
    fn terrain_size_tracks_the_request() {
        for n in [10_000, 100_000] {
            let m = terrain_with_boulders(n, 1);
            let got = m.triangle_count();
            // Short of the request by less than one boulder and the terrain's rounding.
            let slack = 1280 + 2 * (n as f64).sqrt() as usize + 2;
            assert!(got <= n && n - got < slack, "{n}: {got}");
            assert!(m.indices.iter().all(|&i| (i as usize) < m.positions.len()));
        }
    }
}
