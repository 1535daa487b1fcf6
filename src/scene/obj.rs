//! Wavefront OBJ loader (through tobj, with its MTL library where present): triangles in the
//! file's own frame, with sensor materials mapped from Kd, Ns and d.
//!
//! Panic safety: tobj can panic on some malformed input (a `Kd`/`Ka`/`Ks`/`Ke` line with fewer
//! than three numbers; texture/normal indices that overflow its bounds arithmetic). The OBJ text
//! is therefore pre-processed before tobj sees it: texture coordinates, normals, points and lines
//! are dropped (ray casting needs only positions), face vertices keep only their position index,
//! and those indices and the positions are checked here, with line numbers. MTL colour lines
//! are normalised the same way.
//!
//! Textures: `map_Kd` is not read, so OBJ materials are uniform for the camera; a scene file's
//! `texture = "noise"` override still gives them a procedural texture.

use std::cell::RefCell;
use std::path::Path;

use glam::Vec3;

use crate::error::{Error, Result};
use crate::scene::material::Material;
use crate::scene::mesh::{is_usable_triangle, LoadedMesh};

/// Loads an `.obj` file (and its `mtllib`, if it can be read) as triangles.
pub fn load(path: &Path) -> Result<LoadedMesh> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let pre = preprocess(&String::from_utf8_lossy(&bytes)).map_err(|m| Error::format(path, m))?;
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let warnings = RefCell::new(Vec::new());
    let options = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let (models, materials) =
        tobj::load_obj_buf(&mut pre.text.as_bytes(), &options, |lib| load_mtl(base, lib, &warnings))
            .map_err(|e| Error::format(path, format!("cannot parse OBJ: {e}")))?;
    // A failed material library was already reported by `load_mtl`.
    let materials = materials.unwrap_or_default();
    let mut warnings = warnings.into_inner();
    if pre.points_and_lines > 0 {
        warnings.push(format!("skipped {} point and line elements (only faces are loaded)", pre.points_and_lines));
    }
    build(path, &models, &materials, warnings)
}

/// OBJ text reduced to what tobj needs here, with the number of dropped `p`/`l` statements.
struct Preprocessed {
    text: String,
    points_and_lines: usize,
}

/// Drops `vt`/`vn`/`vp`/`p`/`l` lines, strips face vertices to their position index, and checks
/// positions (finite) and face indices (1..=vertex count, or a valid negative offset).
/// Line numbers are kept (dropped lines become empty).
fn preprocess(text: &str) -> std::result::Result<Preprocessed, String> {
    let total = text.lines().filter(|l| l.split_whitespace().next() == Some("v")).count();
    let mut out = String::with_capacity(text.len());
    let (mut seen, mut points_and_lines) = (0usize, 0usize);
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                seen += 1;
                check_position(words, n + 1)?;
                out.push_str(line);
            }
            Some("vt" | "vn" | "vp") => {}
            Some("p" | "l") => points_and_lines += 1,
            Some("f") => out.push_str(&face_line(words, n + 1, seen, total)?),
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    Ok(Preprocessed { text: out, points_and_lines })
}

/// Errors when a `v` line's coordinates parse as numbers but are not finite.
fn check_position<'a>(words: impl Iterator<Item = &'a str>, line: usize) -> std::result::Result<(), String> {
    let coords: Vec<f32> = words.take(3).filter_map(|w| w.parse().ok()).collect();
    if coords.iter().any(|c| !c.is_finite()) {
        return Err(format!("line {line}: vertex position is not finite"));
    }
    Ok(())
}

/// Rewrites one face as `f i j k…` (position indices only), checking each index. Tokens that
/// are not integers are passed through for tobj to reject.
fn face_line<'a>(
    words: impl Iterator<Item = &'a str>,
    line: usize,
    seen: usize,
    total: usize,
) -> std::result::Result<String, String> {
    let mut out = String::from("f");
    for word in words {
        let v = word.split('/').next().unwrap_or(word);
        if let Ok(i) = v.parse::<i64>() {
            let resolved = if i < 0 { seen as i64 + i } else { i - 1 };
            if i == 0 || resolved < 0 || resolved >= total as i64 {
                return Err(format!(
                    "{} (line {line}: face references vertex {i}, the file has {total} vertices)",
                    tobj::LoadError::FaceVertexOutOfBounds
                ));
            }
        }
        out.push(' ');
        out.push_str(v);
    }
    Ok(out)
}

/// tobj's material loader: reads the library next to the OBJ; failures become warnings.
fn load_mtl(base: &Path, lib: &Path, warnings: &RefCell<Vec<String>>) -> tobj::MTLLoadResult {
    let file = base.join(lib);
    let bytes = std::fs::read(&file).map_err(|e| {
        let msg = format!("material library '{}' cannot be read ({e}); using default materials", file.display());
        warnings.borrow_mut().push(msg);
        tobj::LoadError::OpenFileFailed
    })?;
    let text = sanitize_mtl(&String::from_utf8_lossy(&bytes), &file, warnings);
    tobj::load_mtl_buf(&mut text.as_bytes()).inspect_err(|e| {
        let msg = format!("material library '{}': {e}; using default materials", file.display());
        warnings.borrow_mut().push(msg);
    })
}

/// Colour lines (`Ka`/`Kd`/`Ks`/`Ke`) with one number are expanded to three (as the MTL format
/// allows); with none or two they are dropped with a warning (tobj would panic on them).
fn sanitize_mtl(text: &str, file: &Path, warnings: &RefCell<Vec<String>>) -> String {
    let mut out = String::with_capacity(text.len());
    for (n, line) in text.lines().enumerate() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [key @ ("Ka" | "Kd" | "Ks" | "Ke"), v] => out.push_str(&format!("{key} {v} {v} {v}")),
            [key @ ("Ka" | "Kd" | "Ks" | "Ke")] | [key @ ("Ka" | "Kd" | "Ks" | "Ke"), _, _] => {
                let msg = format!("{}: line {}: '{key}' needs 3 numbers; ignored", file.display(), n + 1);
                warnings.borrow_mut().push(msg);
            }
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// Turns tobj's models into the triangle soup, with only the materials actually used.
fn build(path: &Path, models: &[tobj::Model], mtl: &[tobj::Material], mut warnings: Vec<String>) -> Result<LoadedMesh> {
    let mut out = LoadedMesh::default();
    let mut slots = std::collections::HashMap::<Option<usize>, u32>::new();
    let mut unusable = 0usize;
    for model in models {
        let mesh = &model.mesh;
        if mesh.positions.iter().any(|p| !p.is_finite()) {
            return Err(Error::format(path, format!("object '{}': a vertex position is not finite", model.name)));
        }
        let key = mesh.material_id.filter(|&i| i < mtl.len());
        let slot = *slots.entry(key).or_insert_with(|| {
            out.materials.push(key.map_or_else(Material::default, |i| convert_material(&mtl[i])));
            (out.materials.len() - 1) as u32
        });
        for tri in mesh.indices.chunks_exact(3) {
            match triangle(&mesh.positions, tri) {
                Some(t) if is_usable_triangle(&t) => {
                    out.triangles.push(t);
                    out.material.push(slot);
                }
                _ => unusable += 1,
            }
        }
    }
    if unusable > 0 {
        warnings.push(format!("skipped {unusable} degenerate or non-finite triangles"));
    }
    out.warnings = warnings;
    Ok(out)
}

/// The three corners of `tri` from a flat xyz array, if all are present.
fn triangle(positions: &[f32], tri: &[u32]) -> Option<[Vec3; 3]> {
    let vertex = |i: u32| {
        let s = (i as usize).checked_mul(3)?;
        positions.get(s..s.checked_add(3)?).map(Vec3::from_slice)
    };
    Some([vertex(*tri.first()?)?, vertex(*tri.get(1)?)?, vertex(*tri.get(2)?)?])
}

/// Maps an MTL material: base colour Kd (grey 0.5 if absent), metallic 0, roughness
/// √(2/(Ns+2)), transmission 1 − d (or Tr) when below full opacity.
fn convert_material(m: &tobj::Material) -> Material {
    let finite = |v: f32, default: f32| if v.is_finite() { v } else { default };
    let kd = m.diffuse.unwrap_or([0.5; 3]).map(|c| finite(c, 0.5));
    let ns = finite(m.shininess.unwrap_or(0.0), 0.0).max(0.0);
    let roughness = (2.0 / (ns + 2.0)).sqrt();
    let tr = m.unknown_param.get("Tr").and_then(|t| t.trim().parse::<f32>().ok());
    let d = finite(m.dissolve.or(tr.map(|t| 1.0 - t)).unwrap_or(1.0), 1.0);
    let transmission = if d < 1.0 { 1.0 - d } else { 0.0 };
    Material::from_pbr(&m.name, [kd[0], kd[1], kd[2], 1.0], 1.0, 0.0, roughness, transmission)
}
