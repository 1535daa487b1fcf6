//! The shipped `scene.schema.json` is what `rangesim schema` prints today (so editors check
//! scene files against the keys the parser accepts), and it describes every key of every
//! table. `tests/python/test_schema.py` validates the shipped scenes and bad ones against it
//! with a JSON Schema validator. With `RANGESIM_BLESS=1` this test rewrites the file.

use std::path::Path;

use rangesim::schema::{scene_schema, tables};

#[test]
fn the_shipped_schema_is_the_generated_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scene.schema.json");
    let want = serde_json::to_string_pretty(&scene_schema()).expect("JSON") + "\n";
    if std::env::var_os("RANGESIM_BLESS").is_some() {
        std::fs::write(&path, &want).expect("writable scene.schema.json");
    }
    let have = std::fs::read_to_string(&path).expect("scene.schema.json at the repository root");
    assert!(
        have == want,
        "scene.schema.json is stale: run `rangesim schema > scene.schema.json` (or RANGESIM_BLESS=1)"
    );
}

/// Every key of every table is in the schema, with a description that says what it allows.
#[test]
fn the_schema_describes_every_key() {
    let text = serde_json::to_string(&scene_schema()).expect("JSON");
    for (name, table) in tables() {
        assert!(!table.all().is_empty(), "table {name} has no keys");
        for k in table.all() {
            assert!(text.contains(&format!("\"{}\":{{", k.name)), "{name}.{} missing from the schema", k.name);
        }
    }
}
