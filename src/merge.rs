//! `rangesim merge OUT/<scene>`: joins the shards of a run rendered with `--shard` into what one
//! process writes. Each shard leaves its part of the manifest in
//! `manifest.d/shard-<K>-of-<N>.json` (the run's manifest with only its own frames); the merge
//! checks that the parts describe one run, that together they hold every frame and that every
//! frame is complete on disk, then writes `manifest.json`, `poses.txt` and, when the run writes a
//! bag, `bag/`. It refuses, listing the missing frames, until all are there; rerunning a shard
//! that died renders only its incomplete frames.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{Error, Result};
use crate::output::manifest;
use crate::shard::PARTS;

/// What a merge found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MergeSummary {
    /// The run's folder.
    pub dir: PathBuf,
    /// Shard parts read.
    pub parts: usize,
    /// Frames of the run.
    pub frames: u32,
    /// The bag written, when the run writes one.
    pub bag: Option<crate::bag::write::BagSummary>,
}

/// `3, 7-9, 12`: frame indices as ranges.
fn ranges(frames: &[u32]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < frames.len() {
        let mut j = i;
        while j + 1 < frames.len() && frames[j + 1] == frames[j] + 1 {
            j += 1;
        }
        out.push(if i == j { frames[i].to_string() } else { format!("{}-{}", frames[i], frames[j]) });
        i = j + 1;
    }
    out.join(", ")
}

fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::format(path, format!("not JSON: {e}")))
}

/// Merges the shards of the run in `dir`.
pub fn merge(dir: &Path) -> Result<MergeSummary> {
    let parts_dir = dir.join(PARTS);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&parts_dir)
        .map_err(|e| Error::io(&parts_dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(Error::format(&parts_dir, "holds no shard manifests: render the shards with --shard first"));
    }
    let mut run: Option<(PathBuf, Value)> = None;
    let mut frames: Vec<Value> = Vec::new();
    for path in &paths {
        let mut doc = read_json(path)?;
        let shard = doc.as_object_mut().and_then(|o| o.remove("shard"));
        let own = doc.as_object_mut().and_then(|o| o.remove("frames"));
        let (Some(_), Some(Value::Array(own))) = (shard, own) else {
            return Err(Error::format(path, "is not a shard manifest: it lacks `shard` or `frames`"));
        };
        match &run {
            None => run = Some((path.clone(), doc)),
            Some((first, want)) => {
                if let Some(key) = want.as_object().and_then(|w| w.keys().find(|k| w.get(*k) != doc.get(*k))) {
                    return Err(Error::format(
                        path,
                        format!("disagrees with {} on `{key}`: the shards are not of one run", first.display()),
                    ));
                }
            }
        }
        frames.extend(own);
    }
    let (_, mut doc) = run.expect("at least one part");
    let count = doc["frame_count"].as_u64().ok_or_else(|| Error::format(&paths[0], "has no frame_count"))? as u32;
    frames.sort_by_key(|f| f["index"].as_u64());
    frames.dedup_by_key(|f| f["index"].as_u64());
    let listed: Vec<u32> = frames.iter().filter_map(|f| f["index"].as_u64()).map(|i| i as u32).collect();
    let bag = doc["bag"].as_bool().unwrap_or(false);
    let mut files: crate::render::SensorFiles = doc["sensors"]
        .as_array()
        .map(|s| {
            s.iter()
                .map(|s| {
                    let name = s["name"].as_str().unwrap_or_default().to_string();
                    let files = s["files"]
                        .as_array()
                        .map_or(Vec::new(), |f| f.iter().filter_map(|v| v.as_str().map(str::to_string)).collect());
                    (name, files)
                })
                .collect()
        })
        .unwrap_or_default();
    // A scene with objects writes their boxes with every frame.
    let objects = doc["instances"].as_array().is_some_and(|v| v.iter().any(|i| i["motion"] != "mesh"));
    if objects {
        files.push((crate::objects::FOLDER.to_string(), vec![".json".to_string()]));
    }
    let complete = |i: u32| listed.binary_search(&i).is_ok() && crate::render::frame_complete(dir, &files, i, bag);
    let missing: Vec<u32> = (0..count).filter(|&i| !complete(i)).collect();
    if !missing.is_empty() {
        return Err(Error::format(
            dir,
            format!(
                "{} of {count} frames are not complete yet: {} (rerun their shards; complete frames are skipped)",
                missing.len(),
                ranges(&missing)
            ),
        ));
    }
    let poses: Vec<(f64, [f64; 3], [f64; 4])> = frames
        .iter()
        .map(|f| {
            let v = |p: &Value| p.as_f64().unwrap_or(f64::NAN);
            let t = &f["rig_pose"]["translation"];
            let q = &f["rig_pose"]["quaternion_xyzw"];
            (v(&f["time_s"]), [v(&t[0]), v(&t[1]), v(&t[2])], [v(&q[0]), v(&q[1]), v(&q[2]), v(&q[3])])
        })
        .collect();
    doc["frames"] = Value::Array(frames);
    manifest::write_json(&dir.join("manifest.json"), &doc)?;
    manifest::write_tum_poses(&dir.join("poses.txt"), &poses)?;
    let sensors = doc["sensors"].as_array().cloned().unwrap_or_default();
    let series = sensors.iter().map(|s| {
        let list: Vec<crate::output::Series> = serde_json::from_value(s["series"].clone()).unwrap_or_default();
        (s["name"].as_str().unwrap_or_default(), list)
    });
    crate::render::write_series(dir, series, count)?;
    let bag = if bag { Some(crate::bag::write::assemble(dir, count)?) } else { None };
    Ok(MergeSummary { dir: dir.to_path_buf(), parts: paths.len(), frames: count, bag })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges() {
        assert_eq!(ranges(&[3, 7, 8, 9, 12]), "3, 7-9, 12");
        assert_eq!(ranges(&[0]), "0");
        assert_eq!(ranges(&[]), "");
    }
}
