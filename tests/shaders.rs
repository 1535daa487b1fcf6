//! Every shader parses and validates with naga, and every WGSL file of the tree is one that the
//! registry composes (a shader or an include of one), so none is left out of the checks. The
//! mirrored structs' layouts are checked beside them (each folder's `layout.rs`). No GPU.

use std::collections::BTreeSet;
use std::path::Path;

use rangesim::gpu::shaders::{source, validate};
use rangesim::sensor::shaders;

#[test]
fn every_shader_validates() {
    for s in shaders() {
        if let Err(e) = validate(s) {
            panic!("{e}");
        }
    }
}

fn wgsl_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).expect("readable folder") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            wgsl_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "wgsl") {
            out.push(p);
        }
    }
}

#[test]
fn every_wgsl_file_is_composed_into_a_shader() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    wgsl_files(&root.join("src"), &mut files);
    wgsl_files(&root.join("shaders"), &mut files);
    assert!(files.len() >= 15, "found {} WGSL files", files.len());
    let composed: Vec<String> = shaders().into_iter().map(source).collect();
    let mut missing = BTreeSet::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("readable WGSL");
        if !composed.iter().any(|c| c.contains(text.trim())) {
            missing.insert(f.strip_prefix(root).expect("under the root").display().to_string());
        }
    }
    assert!(missing.is_empty(), "WGSL files no registered shader composes: {missing:?}");
}
