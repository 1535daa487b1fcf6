//! Each sensor kind declares its keys once (`key_table!`): its module doc's parameter table is
//! that declaration rendered, so the docs cannot drift from what the parser accepts. With
//! `RANGESIM_BLESS=1` the test rewrites the module docs' tables from the declarations instead.

use std::path::Path;

use rangesim::sensor::KINDS;

const HEADER: &str = "//! | key | unit | default | allowed | meaning |";

/// The module doc's table block of `text`: (first line index, line count).
fn table_block(lines: &[&str]) -> Option<(usize, usize)> {
    let start = lines.iter().position(|l| *l == HEADER)?;
    let n = lines[start..].iter().take_while(|l| l.starts_with("//! |")).count();
    Some((start, n))
}

#[test]
fn every_kinds_module_doc_shows_its_key_table() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bless = std::env::var_os("RANGESIM_BLESS").is_some();
    let mut stale = Vec::new();
    for kind in KINDS {
        let path = root.join("src/sensor").join(kind.name).join("mod.rs");
        let text = std::fs::read_to_string(&path).expect("the kind's mod.rs");
        let lines: Vec<&str> = text.lines().collect();
        let want: Vec<String> = kind.keys.markdown().lines().map(|l| format!("//! {l}")).collect();
        assert!(want.len() > 2, "{}: the key table has no rows", kind.name);
        let Some((start, n)) = table_block(&lines) else {
            panic!("{}: no `{HEADER}` table in its module doc", path.display());
        };
        if lines[start..start + n] != want.iter().map(String::as_str).collect::<Vec<_>>()[..] {
            if bless {
                let mut out: Vec<String> = lines[..start].iter().map(|l| l.to_string()).collect();
                out.extend(want);
                out.extend(lines[start + n..].iter().map(|l| l.to_string()));
                std::fs::write(&path, out.join("\n") + "\n").expect("writable mod.rs");
            } else {
                stale.push(path.display().to_string());
            }
        }
    }
    assert!(
        stale.is_empty(),
        "module docs whose key table differs from the declared keys (RANGESIM_BLESS=1 rewrites them): {stale:?}"
    );
}
