//! The JSON Schema of the scene file, made from the key tables: `rangesim schema` prints it,
//! and `scene.schema.json` at the repository root is that output, so that editors (taplo, Even
//! Better TOML) complete and check scene files. A `[[sensor]]` entry is checked against the
//! keys every sensor has and its kind's table; the rules between keys (`fx` or `hfov_deg`,
//! ranges that depend on other keys, files that must exist) stay with the parser.

use serde_json::{json, Map, Value};

use crate::config::{KeyframeKeys, MeshKeys, ObjectKeys, RunKeys, SceneKeys, SensorKeys, TrajectoryKeys};
use crate::keys::table::{allowed_text, Allowed, Key, KeyTable};
use crate::scene::MaterialOverride;
use crate::sensor::KINDS;

/// The schema's identifier (draft-07, which taplo and the JSON language servers read).
pub const DRAFT: &str = "http://json-schema.org/draft-07/schema#";

/// Every table of the scene file by name: the file's own, then each sensor kind's.
pub fn tables() -> Vec<(&'static str, &'static KeyTable)> {
    let mut out: Vec<(&'static str, &'static KeyTable)> = vec![
        ("scene", &SceneKeys::TABLE),
        ("mesh", &MeshKeys::TABLE),
        ("object", &ObjectKeys::TABLE),
        ("material", &MaterialOverride::TABLE),
        ("trajectory", &TrajectoryKeys::TABLE),
        ("keyframe", &KeyframeKeys::TABLE),
        ("run", &RunKeys::TABLE),
        ("sensor", &SensorKeys::TABLE),
    ];
    out.extend(KINDS.iter().map(|k| (k.name, k.keys)));
    out
}

/// The JSON Schema of a whole scene file.
pub fn scene_schema() -> Value {
    let mut top = object(&SceneKeys::TABLE);
    top["$schema"] = json!(DRAFT);
    top["title"] = json!("rangesim scene file");
    top["required"] = json!(["mesh"]);
    top["properties"]["sensor"] = json!({
        "type": "array",
        "description": SceneKeys::TABLE.get("sensor").map(property).unwrap_or_default()["description"],
        "items": sensor_schema(),
    });
    top
}

/// A `[[sensor]]` entry: the common keys, then those of the kind its `kind` names.
fn sensor_schema() -> Value {
    let names: Vec<&str> = KINDS.iter().map(|k| k.name).collect();
    let cases: Vec<Value> = KINDS
        .iter()
        .map(|k| {
            let mut props = properties(&SensorKeys::TABLE);
            props.extend(properties(k.keys));
            props.insert("kind".into(), json!({ "const": k.name, "description": "what sensor it is" }));
            json!({
                "if": { "properties": { "kind": { "const": k.name } }, "required": ["kind"] },
                "then": { "properties": props, "additionalProperties": false },
            })
        })
        .collect();
    json!({
        "type": "object",
        "required": ["kind"],
        "properties": { "kind": { "enum": names, "description": "what sensor it is" } },
        "allOf": cases,
    })
}

/// A table as a closed object; keys whose default is "required" are required.
fn object(table: &KeyTable) -> Value {
    let mut v = json!({ "type": "object", "additionalProperties": false, "properties": properties(table) });
    let required: Vec<&str> = table.all().iter().filter(|k| k.default == "required").map(|k| k.name).collect();
    if !required.is_empty() {
        v["required"] = json!(required);
    }
    v
}

fn properties(table: &KeyTable) -> Map<String, Value> {
    table.all().into_iter().map(|k| (k.name.to_string(), property(k))).collect()
}

fn property(k: &Key) -> Value {
    let mut v = value(&k.allowed);
    let unit = if k.unit == "–" { String::new() } else { format!(" [{}]", k.unit) };
    v["description"] = json!(format!(
        "{}{unit}. Allowed: {}. Default: {}.",
        k.meaning,
        allowed_text(&k.allowed),
        k.default.replace('`', "")
    ));
    v
}

/// `{minimum, maximum}` (or their exclusive forms) of a range, finite bounds only.
fn bounds(v: &mut Value, lo: f64, hi: f64, lo_open: bool, hi_open: bool) {
    if lo.is_finite() {
        v[if lo_open { "exclusiveMinimum" } else { "minimum" }] = json!(lo);
    }
    if hi.is_finite() {
        v[if hi_open { "exclusiveMaximum" } else { "maximum" }] = json!(hi);
    }
}

fn value(a: &Allowed) -> Value {
    match *a {
        Allowed::Number { lo, hi, lo_open, hi_open } => {
            let mut v = json!({ "type": "number" });
            bounds(&mut v, lo, hi, lo_open, hi_open);
            v
        }
        Allowed::Integer { lo, hi } => json!({ "type": "integer", "minimum": lo, "maximum": hi }),
        Allowed::Numbers { lo, lo_open, hi, min_len, max_len } => {
            let mut item = json!({ "type": "number" });
            bounds(&mut item, lo, hi, lo_open, false);
            json!({ "type": "array", "items": item, "minItems": min_len, "maxItems": max_len })
        }
        Allowed::Choice(c) => json!({ "enum": c }),
        Allowed::Bool => json!({ "type": "boolean" }),
        Allowed::Text(_) => json!({ "type": "string" }),
        Allowed::Names(_) => json!({ "type": "array", "items": { "type": "string" }, "minItems": 1 }),
        Allowed::Points { lo, hi } => {
            let mut n = json!({ "type": "number" });
            bounds(&mut n, lo, hi, false, false);
            json!({ "type": "array", "items": { "type": "array", "items": n, "minItems": 2, "maxItems": 2 } })
        }
        Allowed::Table(t) => object(t),
        Allowed::Tables(t) => json!({ "type": "array", "items": object(t) }),
        Allowed::Map(t) => json!({ "type": "object", "additionalProperties": object(t) }),
        Allowed::AnyOf(a) => json!({ "anyOf": a.iter().map(value).collect::<Vec<_>>() }),
    }
}
