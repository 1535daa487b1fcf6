//! Sharded runs: `render --shard K/N` renders the K-th (0-based) of N contiguous blocks of
//! frames, so a Slurm job array or a Kubernetes Indexed Job splits a dataset with no scheduler
//! of rangesim's own. `--shard auto` reads K and N from the scheduler's environment. Shards
//! share one output folder; `rangesim merge` joins them ([`crate::merge`]).

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{Error, Result};
use crate::output::manifest;

/// Shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based index.
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

fn err(key: &str, message: impl Into<String>) -> Error {
    Error::config(Path::new("<command line>"), key, message)
}

impl Shard {
    /// Frames of this shard among `frames`: block `index` of `count` as equal as can be, the
    /// larger blocks last (empty when there are more shards than frames).
    pub fn frames(&self, frames: u32) -> Range<u32> {
        let at = |k: u32| (k as u64 * frames as u64 / self.count as u64) as u32;
        at(self.index)..at(self.index + 1)
    }

    /// `K/N`, or `auto` with `shards` (`--shards N`) from `var` (the environment): Slurm's
    /// `SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT` or `_MIN`/`_MAX`, else Kubernetes'
    /// `JOB_COMPLETION_INDEX`, which needs `--shards`.
    pub fn parse(spec: &str, shards: Option<u32>, var: impl Fn(&str) -> Option<String>) -> Result<Shard> {
        if shards == Some(0) {
            return Err(err("--shards", "must be at least 1"));
        }
        if spec != "auto" {
            if shards.is_some() {
                return Err(err("--shards", "goes with --shard auto only; --shard K/N names N itself"));
            }
            let bad = || err("--shard", format!("{spec:?} is not K/N (0 ≤ K < N, e.g. 0/4) or auto"));
            let (k, n) = spec.split_once('/').ok_or_else(bad)?;
            let (index, count) =
                (k.trim().parse::<u32>().map_err(|_| bad())?, n.trim().parse::<u32>().map_err(|_| bad())?);
            if count == 0 || index >= count {
                return Err(bad());
            }
            return Ok(Shard { index, count });
        }
        let num = |name: &str| -> Result<Option<u32>> {
            match var(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse::<u32>()
                    .map(Some)
                    .map_err(|_| err("--shard auto", format!("{name}={v:?} is not a whole number"))),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let max = num("SLURM_ARRAY_TASK_MAX")?;
            let count = match (num("SLURM_ARRAY_TASK_COUNT")?, max) {
                (Some(c), Some(max)) if max >= min && c != max - min + 1 => {
                    return Err(err(
                        "--shard auto",
                        format!(
                            "SLURM_ARRAY_TASK_COUNT={c} but MIN..MAX = {min}..{max} spans {}: submit a contiguous \
                             array without a step (--array=0-{})",
                            max - min + 1,
                            c.max(1) - 1
                        ),
                    ))
                }
                (Some(c), _) => c,
                (None, Some(max)) if max >= min => max - min + 1,
                _ => {
                    return Err(err(
                        "--shard auto",
                        "SLURM_ARRAY_TASK_ID is set without SLURM_ARRAY_TASK_COUNT or SLURM_ARRAY_TASK_MAX",
                    ))
                }
            };
            if id < min || id - min >= count {
                return Err(err(
                    "--shard auto",
                    format!("SLURM_ARRAY_TASK_ID={id} is outside the array {min}..{}", min as u64 + count as u64 - 1),
                ));
            }
            if let Some(n) = shards.filter(|&n| n != count) {
                return Err(err("--shards", format!("{n} disagrees with the Slurm array's {count} tasks")));
            }
            return Ok(Shard { index: id - min, count });
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let count = shards.ok_or_else(|| {
                err("--shards", "JOB_COMPLETION_INDEX gives the index only: pass --shards N (the Job's completions)")
            })?;
            if index >= count {
                return Err(err("--shard auto", format!("JOB_COMPLETION_INDEX={index} is not below --shards {count}")));
            }
            return Ok(Shard { index, count });
        }
        Err(err(
            "--shard auto",
            "neither SLURM_ARRAY_TASK_ID (a Slurm job array) nor JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) is \
             set: pass --shard K/N",
        ))
    }
}

/// The folder of the shards' manifest parts.
pub const PARTS: &str = "manifest.d";

/// Where shard `s` of the run in `dir` writes its part of the manifest.
pub fn part_path(dir: &Path, s: Shard) -> PathBuf {
    dir.join(PARTS).join(format!("shard-{}-of-{}.json", s.index, s.count))
}

/// Writes shard `shard`'s part: the run's manifest `doc` with only the frames of `block`, and
/// the shard.
pub fn write_part(path: &Path, mut doc: Value, shard: Shard, block: std::ops::Range<u32>) -> Result<()> {
    if let Some(frames) = doc["frames"].as_array_mut() {
        frames.retain(|f| f["index"].as_u64().is_some_and(|i| block.contains(&(i as u32))));
    }
    doc["shard"] =
        serde_json::json!({ "index": shard.index, "count": shard.count, "frames": [block.start, block.end] });
    manifest::write_json(path, &doc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn blocks_cover_every_frame_once() {
        for (frames, n) in [(10, 4), (3, 4), (0, 2), (7, 1), (100_000, 7)] {
            let blocks: Vec<_> = (0..n).map(|k| Shard { index: k, count: n }.frames(frames)).collect();
            assert_eq!(blocks[0].start, 0);
            assert_eq!(blocks[n as usize - 1].end, frames);
            for w in blocks.windows(2) {
                assert_eq!(w[0].end, w[1].start);
                assert!(w[0].len().abs_diff(w[1].len()) <= 1);
            }
        }
        assert_eq!(Shard { index: 1, count: 4 }.frames(10), 2..5);
        assert!(Shard { index: 0, count: 4 }.frames(3).is_empty(), "more shards than frames: empty ones");
    }

    #[test]
    fn explicit_shards() {
        let none = env(&[]);
        assert_eq!(Shard::parse("2/4", None, &none).unwrap(), Shard { index: 2, count: 4 });
        for bad in ["3/3", "0/0", "a/b", "1", "-1/4", "1/2/3", ""] {
            let e = Shard::parse(bad, None, &none).unwrap_err().to_string();
            assert!(e.contains("--shard") && e.contains("K/N"), "{bad}: {e}");
        }
        assert!(Shard::parse("0/2", Some(2), &none).unwrap_err().to_string().contains("--shards"));
    }

    #[test]
    fn slurm_arrays() {
        let p = |vars: &[(&str, &str)], shards| Shard::parse("auto", shards, env(vars));
        let s = p(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4")], None).unwrap();
        assert_eq!(s, Shard { index: 3, count: 4 });
        let s =
            p(&[("SLURM_ARRAY_TASK_ID", "11"), ("SLURM_ARRAY_TASK_MIN", "10"), ("SLURM_ARRAY_TASK_MAX", "13")], None);
        assert_eq!(s.unwrap(), Shard { index: 1, count: 4 });
        assert_eq!(p(&[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "4")], Some(4)).unwrap().count, 4);
        let cases: [(&[(&str, &str)], Option<u32>, &str); 5] = [
            (&[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")], None, "outside the array"),
            (&[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "4")], Some(3), "disagrees"),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "3"),
                    ("SLURM_ARRAY_TASK_MIN", "0"),
                    ("SLURM_ARRAY_TASK_MAX", "4"),
                ],
                None,
                "without a step",
            ),
            (&[("SLURM_ARRAY_TASK_ID", "1")], None, "without SLURM_ARRAY_TASK_COUNT"),
            (&[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "4")], None, "not a whole number"),
        ];
        for (vars, shards, want) in cases {
            let e = p(vars, shards).unwrap_err().to_string();
            assert!(e.contains(want), "{vars:?}: {e}");
        }
    }

    #[test]
    fn kubernetes_indexed_jobs() {
        let p = |vars: &[(&str, &str)], shards| Shard::parse("auto", shards, env(vars));
        assert_eq!(p(&[("JOB_COMPLETION_INDEX", "2")], Some(4)).unwrap(), Shard { index: 2, count: 4 });
        assert!(p(&[("JOB_COMPLETION_INDEX", "2")], None).unwrap_err().to_string().contains("--shards N"));
        assert!(p(&[("JOB_COMPLETION_INDEX", "4")], Some(4)).unwrap_err().to_string().contains("not below"));
        assert!(p(&[], Some(4)).unwrap_err().to_string().contains("neither SLURM_ARRAY_TASK_ID"));
        assert!(p(&[], Some(0)).unwrap_err().to_string().contains("at least 1"));
    }
}
