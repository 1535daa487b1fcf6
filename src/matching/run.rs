//! A finished run read back for scan matching: its manifest (frames, the true poses, the
//! sensors' mounts), one lidar's scans and an odometry's estimate.

use std::path::{Path, PathBuf};

use glam::{DAffine3, DVec3};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::output::pointcloud::decode_pcd;
use crate::pose::Pose;

/// A sensor of the run as its manifest lists it.
#[derive(Debug, Clone)]
pub struct RunSensor {
    /// Its name.
    pub name: String,
    /// Its kind (`lidar`, `odometry`, …).
    pub kind: String,
    /// Its mount on the rig.
    pub mount: Pose,
    /// Laser rings, for a lidar (1: a planar scanner).
    pub rings: Option<u64>,
    /// Greatest range, m, for a lidar.
    pub max_range_m: Option<f64>,
}

/// What the match reads of a run's `manifest.json`.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// The run's folder.
    pub dir: PathBuf,
    /// The scene file the run was rendered from.
    pub scene_file: PathBuf,
    /// Frames per second.
    pub rate_hz: f64,
    /// Each frame's time, s.
    pub times: Vec<f64>,
    /// Each frame's true rig (base_link) pose in the world.
    pub rig: Vec<Pose>,
    /// The sensors.
    pub sensors: Vec<RunSensor>,
}

fn field<'a>(path: &Path, v: &'a Value, key: &str) -> Result<&'a Value> {
    v.get(key).ok_or_else(|| Error::format(path, format!("missing field `{key}`")))
}

fn number(path: &Path, v: &Value, key: &str) -> Result<f64> {
    field(path, v, key)?.as_f64().ok_or_else(|| Error::format(path, format!("`{key}` is not a number")))
}

fn numbers<const N: usize>(path: &Path, v: &Value, key: &str) -> Result<[f64; N]> {
    let a = field(path, v, key)?
        .as_array()
        .filter(|a| a.len() == N)
        .ok_or_else(|| Error::format(path, format!("`{key}` is not a list of {N} numbers")))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().ok_or_else(|| Error::format(path, format!("`{key}` holds a value that is not a number")))?;
    }
    Ok(out)
}

fn pose(path: &Path, v: &Value, what: &str) -> Result<Pose> {
    let t = numbers::<3>(path, v, "translation").map_err(|e| Error::format(path, format!("{what}: {e}")))?;
    let q = numbers::<4>(path, v, "quaternion_xyzw").map_err(|e| Error::format(path, format!("{what}: {e}")))?;
    let rotation = glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
    if (rotation.length() - 1.0).abs() > 1e-3 {
        return Err(Error::format(path, format!("{what}: the quaternion is not of unit length")));
    }
    Ok(Pose { translation: DVec3::from(t), rotation: rotation.normalize() })
}

impl RunInfo {
    /// Reads `dir/manifest.json`.
    pub fn read(dir: &Path) -> Result<RunInfo> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let doc: Value = serde_json::from_str(&text).map_err(|e| Error::format(&path, e.to_string()))?;
        let p = path.as_path();
        let scene_file = PathBuf::from(
            field(p, &doc, "scene_file")?.as_str().ok_or_else(|| Error::format(p, "`scene_file` is not a string"))?,
        );
        let rate_hz = number(p, &doc, "rate_hz")?;
        let frames = field(p, &doc, "frames")?.as_array().ok_or_else(|| Error::format(p, "`frames` is not a list"))?;
        let mut times = Vec::with_capacity(frames.len());
        let mut rig = Vec::with_capacity(frames.len());
        for (i, f) in frames.iter().enumerate() {
            times.push(number(p, f, "time_s").map_err(|e| Error::format(p, format!("frames[{i}]: {e}")))?);
            rig.push(pose(p, field(p, f, "rig_pose")?, &format!("frames[{i}].rig_pose"))?);
        }
        let list = field(p, &doc, "sensors")?.as_array().ok_or_else(|| Error::format(p, "`sensors` is not a list"))?;
        let mut sensors = Vec::with_capacity(list.len());
        for (i, s) in list.iter().enumerate() {
            let text = |key: &str| -> Result<String> {
                Ok(field(p, s, key)?
                    .as_str()
                    .ok_or_else(|| Error::format(p, format!("sensors[{i}].{key} is not a string")))?
                    .to_string())
            };
            let derived = s.get("derived");
            sensors.push(RunSensor {
                name: text("name")?,
                kind: text("kind")?,
                mount: pose(p, field(p, s, "mount")?, &format!("sensors[{i}].mount"))?,
                rings: derived.and_then(|d| d.get("rings")).and_then(Value::as_u64),
                max_range_m: s.get("parameters").and_then(|k| k.get("max_range_m")).and_then(Value::as_f64),
            });
        }
        Ok(RunInfo { dir: dir.to_path_buf(), scene_file, rate_hz, times, rig, sensors })
    }

    /// The sensor `name` of kind `kind`; the error lists the run's sensors of that kind.
    pub fn sensor(&self, name: &str, kind: &str, flag: &str) -> Result<&RunSensor> {
        match self.sensors.iter().find(|s| s.name == name) {
            Some(s) if s.kind == kind => Ok(s),
            found => {
                let names: Vec<&str> =
                    self.sensors.iter().filter(|s| s.kind == kind).map(|s| s.name.as_str()).collect();
                let what = match found {
                    Some(s) => format!("the run's sensor {name:?} is a {}, not a {kind}", s.kind),
                    None => format!("the run has no sensor {name:?}"),
                };
                Err(Error::config(
                    self.dir.join("manifest.json"),
                    flag,
                    format!(
                        "{what}; its {kind} sensors: {}",
                        if names.is_empty() { "none".to_string() } else { names.join(", ") }
                    ),
                ))
            }
        }
    }

    /// Frame `i`'s scan of lidar `name`: its first returns, in the sensor's frame at each
    /// return's firing time (`.pcd`), and those times after the frame's, s.
    pub fn scan(&self, name: &str, i: usize) -> Result<(Vec<DVec3>, Vec<f64>)> {
        let path = self.dir.join(name).join(format!("{i:06}.pcd"));
        let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let points = decode_pcd(&path, &bytes)?;
        Ok(points
            .iter()
            .filter(|p| p.ret == 0 && p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
            .map(|p| (DVec3::new(p.x as f64, p.y as f64, p.z as f64), p.time as f64))
            .unzip())
    }

    /// The odometry `name`'s estimate of the rig's world pose at each frame
    /// (`<name>/odometry.txt`).
    pub fn odometry(&self, name: &str) -> Result<Vec<Pose>> {
        let path = self.dir.join(name).join("odometry.txt");
        let t = crate::pose::Trajectory::read_tum(&path)?;
        if t.keyframes.len() != self.times.len() {
            return Err(Error::format(
                &path,
                format!("{} poses for a run of {} frames (was the run finished?)", t.keyframes.len(), self.times.len()),
            ));
        }
        for (i, ((t, _), f)) in t.keyframes.iter().zip(&self.times).enumerate() {
            if (t - f).abs() > 1e-6 {
                return Err(Error::format(&path, format!("pose {i} is at {t} s, frame {i} at {f} s")));
            }
        }
        Ok(t.keyframes.into_iter().map(|(_, p)| p).collect())
    }
}

/// A pose as an affine map (rotation and translation).
pub fn affine(p: &Pose) -> DAffine3 {
    DAffine3::from_rotation_translation(p.rotation, p.translation)
}

/// An affine map of rotation and translation as a pose.
pub fn pose_of(a: &DAffine3) -> Pose {
    let (_, rotation, translation) = a.to_scale_rotation_translation();
    Pose { translation, rotation: rotation.normalize() }
}

/// `points` fired at `times_s` after the frame's time, in the sensor's frame at the frame's time,
/// for a sensor that moves by `motion` (its frame at the next frame's time in its frame at
/// this one's) over `period_s` at a constant velocity: the motion distortion of a scan undone
/// (each point moved by the part of the motion its time has seen).
pub fn deskew(points: &[DVec3], times_s: &[f64], motion: DAffine3, period_s: f64) -> Vec<DVec3> {
    let (_, q, t) = motion.to_scale_rotation_translation();
    points
        .iter()
        .zip(times_s)
        .map(|(&p, &time)| {
            let s = (time / period_s).clamp(0.0, 1.0);
            glam::DQuat::IDENTITY.slerp(q, s) * p + t * s
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sensor driving 1 m forward and turning 90° over a 0.1 s frame: a return fired at the
    /// frame's time stays, one fired at 0.05 s is moved by half the motion (0.5 m, 45°), one at
    /// the period's end by all of it; times past the period are held at its end.
    #[test]
    fn deskew_by_hand() {
        let motion =
            DAffine3::from_rotation_translation(glam::DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2), DVec3::X);
        let p = DVec3::new(2.0, 0.0, 0.5);
        let out = deskew(&[p, p, p, p], &[0.0, 0.05, 0.1, 0.3], motion, 0.1);
        let h = std::f64::consts::FRAC_1_SQRT_2 * 2.0;
        let want = [p, DVec3::new(0.5 + h, h, 0.5), DVec3::new(1.0, 2.0, 0.5), DVec3::new(1.0, 2.0, 0.5)];
        for (o, w) in out.iter().zip(want) {
            assert!(o.distance(w) < 1e-12, "{o} vs {w}");
        }
    }
}
