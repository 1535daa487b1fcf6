//! Run metadata files: the JSON manifest and the TUM-format trajectory (`poses.txt`).

use std::fmt::Write as _;
use std::path::Path;

use super::atomic;
use crate::error::{Error, Result};

/// Writes `value` as pretty-printed JSON with a trailing newline, atomically.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let mut text =
        serde_json::to_string_pretty(value).map_err(|e| Error::format(path, format!("JSON encoding failed: {e}")))?;
    text.push('\n');
    atomic::write(path, text.as_bytes())
}

/// Header line of a TUM trajectory file.
pub const TUM_HEADER: &str = "# timestamp tx ty tz qx qy qz qw";

/// Formats `v` with `decimals` places, printing an exact negative zero as positive zero.
fn fixed(out: &mut String, v: f64, decimals: usize) {
    let v = if v == 0.0 { 0.0 } else { v };
    let _ = write!(out, "{v:.decimals$}");
}

/// Writes a TUM trajectory, one line `t tx ty tz qx qy qz qw` per pose (time in seconds with
/// 9 decimals, translation in metres and the unit quaternion `[x, y, z, w]` with 6), after a
/// `# timestamp tx ty tz qx qy qz qw` header. Non-finite values are rejected.
pub fn write_tum_poses(path: &Path, poses: &[(f64, [f64; 3], [f64; 4])]) -> Result<()> {
    let mut text = String::with_capacity(TUM_HEADER.len() + 1 + poses.len() * 80);
    text.push_str(TUM_HEADER);
    text.push('\n');
    for (i, (t, p, q)) in poses.iter().enumerate() {
        if !(t.is_finite() && p.iter().chain(q).all(|v| v.is_finite())) {
            return Err(Error::format(
                path,
                format!("pose {i} (t = {t}) has a non-finite value: p = {p:?}, q = {q:?}"),
            ));
        }
        fixed(&mut text, *t, 9);
        for v in p.iter().chain(q) {
            text.push(' ');
            fixed(&mut text, *v, 6);
        }
        text.push('\n');
    }
    atomic::write(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_1_SQRT_2;

    #[test]
    fn tum_line_format() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("poses.txt");
        let poses = [(1.5, [1.0, -2.25, 0.1234567], [0.0, -0.0, FRAC_1_SQRT_2, FRAC_1_SQRT_2])];
        write_tum_poses(&path, &poses).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "# timestamp tx ty tz qx qy qz qw\n\
             1.500000000 1.000000 -2.250000 0.123457 0.000000 0.000000 0.707107 0.707107\n"
        );
    }

    #[test]
    fn tum_rejects_nan() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("poses.txt");
        let err = write_tum_poses(&path, &[(0.0, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])]).unwrap_err().to_string();
        assert!(err.contains("pose 0") && err.contains("poses.txt"), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn json_pretty_with_newline() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out/manifest.json");
        let v = serde_json::json!({"seed": 7, "frames": [0, 1]});
        write_json(&path, &v).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.ends_with("}\n"));
        assert!(text.contains("\n  \"seed\": 7"));
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, v);
    }
}
