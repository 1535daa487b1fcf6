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

/// Whether two JSON values are equal, numbers to 1e-12 relative (a pose's roll, pitch and yaw
/// go through a quaternion on the way back).
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
            x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs())
        }
        (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y)),
        (Object(x), Object(y)) => x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w))),
        _ => a == b,
    }
}

/// Each sensor of `scene`: its manifest `parameters` (every key, resolved) read back by its
/// kind's parser give the same parameters and the same derived values. Returns each sensor's
/// kind and the keys its parameters hold.
fn parameters_read_back(scene: &Path) -> Vec<(&'static str, Vec<String>)> {
    let cfg = rangesim::config::load(scene).unwrap_or_else(|e| panic!("{e}"));
    for (i, s) in cfg.sensors.iter().enumerate() {
        let keys = s.config.keys();
        let kind = KINDS.iter().find(|k| k.name == s.config.kind()).expect("a registered kind");
        let table = toml::Table::try_from(&keys).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        let ctx = rangesim::keys::Ctx::new(scene).at(&format!("sensor[{i}]"));
        let back =
            (kind.parse)(table, &ctx).unwrap_or_else(|e| panic!("{}: its parameters do not read back: {e}", s.name));
        let (a, b) = (serde_json::Value::Object(keys), serde_json::Value::Object(back.keys()));
        assert!(same(&a, &b), "{} ({}): parameters\n{a}\nread back as\n{b}", s.name, kind.name);
        assert!(same(&s.config.derived(), &back.derived()), "{}: derived values differ after reading back", s.name);
    }
    cfg.sensors.iter().map(|s| (s.config.kind(), s.config.keys().keys().cloned().collect())).collect()
}

fn shipped_scenes() -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut scenes: Vec<_> = std::fs::read_dir(root.join("scenes"))
        .expect("scenes/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    scenes.sort();
    scenes
}

/// Keys a resolved configuration never needs: each has an alternative that the parameters
/// give instead (a focal length for a field of view, the dead zone for the blanking time).
const ALTERNATIVES: [&str; 3] = ["hfov_deg", "blanking_s", "rotation_deg"];

#[test]
fn every_shipped_scenes_parameters_read_back_as_the_same_sensors() {
    let scenes = shipped_scenes();
    let sensors: usize = scenes.iter().map(|s| parameters_read_back(s).len()).sum();
    assert!(sensors >= 10, "{sensors} sensors in {} scenes", scenes.len());
}

/// Every kind's defaults, and every preset and layout the shipped scenes leave out, read back
/// too, and together the parameters name every key of every kind (but the alternatives).
#[test]
fn every_presets_parameters_read_back() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("beams.csv"), "azimuth_deg,elevation_deg,time_s\n0,0,0\n10,1,0.001\n")
        .expect("pattern");
    let cases = [
        ("lidar", "preset = \"sick_lms200\""),
        ("lidar", "preset = \"sick_lms200_mm\""),
        ("lidar", "preset = \"hokuyo_utm30lx\""),
        ("lidar", "preset = \"vlp16\""),
        ("lidar", "preset = \"hdl64e\"\nreturns = \"dual\""),
        ("lidar", "ranging = \"phase\"\nmodulation_hz = 5e6\nmodulation2_hz = 4.5e6\nreturns = \"first\""),
        ("lidar", "pattern = \"beams.csv\""),
        ("sonar", "preset = \"maxbotix_mb1000\"\nring = { count = 4, radius_m = 0.1 }"),
        ("sonar", "preset = \"generic\"\nbeam = \"lobe\"\nfiring = \"groups\"\ngroups = 2\narray = [{ translation = [0.1, 0, 0] }, { rotation_deg = [0, 0, 90] }]"),
        ("tof", "preset = \"generic\"\nwidth = 64\nheight = 48"),
        ("stereo", "preset = \"realsense_d435\"\nwidth = 212\nheight = 120"),
        ("structured_light", "width = 160\nheight = 120\nhfov_deg = 60"),
        ("camera", "width = 32\nheight = 24\nk1 = -0.1\np2 = 0.01"),
        ("ir_proximity", "preset = \"sharp_gp2y0a02yk\"\nphase_s = 0.01\nring = { count = 3 }"),
        ("ir_proximity", "array = [{ translation = [0, 0.1, 0], rotation = [0, 0.1, 1.5] }]"),
        ("light_striper", "fx = 200"),
        ("odometry", "preset = \"turtlebot3_burger\"\ncounting = \"single\""),
        (
            "occupancy_grid",
            "source = [\"s7\", \"s0\"]\nmodel = \"log_odds\"\nsize_m = [4, 4]\norigin = [-2, -2]\ntolerance_m = 0.1\n\
             clear_range_m = 3\nposes = \"odometry:s16\"",
        ),
    ];
    // One scene of the cases, one of every kind with its defaults (a rig has one odometry).
    std::fs::write(dir.path().join("wall.obj"), "v 2 -1 0\nv 2 1 0\nv 2 0 2\nf 1 2 3\n").expect("mesh");
    let scene = |name: &str, cases: &[(&str, &str)]| {
        let mut text = format!("name = \"{name}\"\n[[mesh]]\npath = \"wall.obj\"\n");
        for (i, (kind, keys)) in cases.iter().enumerate() {
            text += &format!("[[sensor]]\nname = \"s{i}\"\nkind = \"{kind}\"\n{keys}\n");
        }
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, text).expect("scene");
        path
    };
    // A grid fuses a sensor before it: the defaults' lidar (s1).
    let defaults: Vec<(&str, &str)> =
        KINDS.iter().map(|k| (k.name, if k.name == "occupancy_grid" { "source = \"s1\"" } else { "" })).collect();
    let mut seen = parameters_read_back(&scene("presets", &cases));
    assert_eq!(seen.len(), cases.len());
    seen.extend(parameters_read_back(&scene("defaults", &defaults)));
    seen.extend(shipped_scenes().iter().flat_map(|s| parameters_read_back(s)));
    for kind in KINDS {
        let named: std::collections::BTreeSet<&str> = seen
            .iter()
            .filter(|(k, _)| *k == kind.name)
            .flat_map(|(_, keys)| keys.iter().map(String::as_str))
            .collect();
        for key in kind.keys.all() {
            assert!(
                named.contains(key.name) || ALTERNATIVES.contains(&key.name),
                "{}: no sensor's parameters hold `{}`",
                kind.name,
                key.name
            );
        }
    }
}
