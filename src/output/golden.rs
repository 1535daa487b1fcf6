//! Golden-image comparison for tests: tolerant float comparison against `golden/<name>.exr`.
//!
//! A value passes if `|a − b| ≤ abs + rel·|b|`, or both are NaN, or both are the same infinity;
//! a pixel is an outlier if any of its channels fails, and up to `max_outliers` outliers are
//! allowed (silhouette pixels flip between GPUs). A missing golden fails; regenerating is
//! explicit (`RANGESIM_UPDATE_GOLDEN=1`); a failure leaves actual and diff images under
//! `target/golden-failures/`.

use std::path::{Path, PathBuf};

use super::{exr, png};
use crate::product::image::{ImageF32, ImageRgb8};

/// Environment variable that, set to `1`, makes [`check`] (re)write goldens instead of comparing.
pub const UPDATE_ENV: &str = "RANGESIM_UPDATE_GOLDEN";

/// How close an image must be to its golden.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Absolute tolerance per value (in the image's unit).
    pub abs: f32,
    /// Relative tolerance per value, times `|expected|`.
    pub rel: f32,
    /// Pixels allowed to fail.
    pub max_outliers: usize,
}

/// The result of [`compare`].
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Pixels with at least one failing channel; `usize::MAX` on a size/channel mismatch, so
    /// that no allowance makes it pass.
    pub outliers: usize,
    /// Largest `|a − b|` over all values; +Inf where NaN/Inf classes differ or sizes mismatch.
    pub max_abs_err: f32,
    /// Pixel index (`y·width + x`) of the first value with `max_abs_err`; `None` if the images
    /// are empty, identical or of different shapes.
    pub worst_index: Option<usize>,
    /// `|a − b|` per value, +Inf where NaN/Inf classes differ; empty (0×0) on a shape mismatch.
    pub diff: ImageF32,
}

impl Comparison {
    /// Whether the comparison is within `tol` (outliers ≤ `max_outliers`).
    pub fn passed(&self, tol: &Tolerance) -> bool {
        self.outliers <= tol.max_outliers
    }
}

/// `Some(description)` if the two images cannot be compared value by value.
fn shape_mismatch(actual: &ImageF32, expected: &ImageF32) -> Option<String> {
    let shape = |i: &ImageF32| (i.width, i.height, i.channels);
    let consistent = |i: &ImageF32| i.data.len() == i.width as usize * i.height as usize * i.channels as usize;
    if shape(actual) != shape(expected) || !consistent(actual) || !consistent(expected) {
        Some(format!(
            "shape mismatch: actual {}×{}×{} ({} values), expected {}×{}×{} ({} values)",
            actual.width,
            actual.height,
            actual.channels,
            actual.data.len(),
            expected.width,
            expected.height,
            expected.channels,
            expected.data.len()
        ))
    } else {
        None
    }
}

/// Error of one value pair and whether it passes.
fn value_error(a: f32, b: f32, tol: &Tolerance) -> (f32, bool) {
    if a.is_nan() || b.is_nan() {
        return if a.is_nan() && b.is_nan() { (0.0, true) } else { (f32::INFINITY, false) };
    }
    if a.is_infinite() || b.is_infinite() {
        return if a == b { (0.0, true) } else { (f32::INFINITY, false) };
    }
    let d = (a - b).abs();
    (d, d <= tol.abs + tol.rel * b.abs())
}

/// Compares `actual` with `expected` value by value (see the module doc for the rule).
pub fn compare(actual: &ImageF32, expected: &ImageF32, tol: &Tolerance) -> Comparison {
    if shape_mismatch(actual, expected).is_some() {
        return Comparison {
            outliers: usize::MAX,
            max_abs_err: f32::INFINITY,
            worst_index: None,
            diff: ImageF32 { width: 0, height: 0, channels: actual.channels, data: Vec::new() },
        };
    }
    let stride = actual.channels.max(1) as usize;
    let mut diff = Vec::with_capacity(actual.data.len());
    let mut outliers = 0;
    let mut max_abs_err = 0.0f32;
    let mut worst_index = None;
    for (p, (pa, pb)) in actual.data.chunks(stride).zip(expected.data.chunks(stride)).enumerate() {
        let mut pixel_ok = true;
        for (&a, &b) in pa.iter().zip(pb) {
            let (d, ok) = value_error(a, b, tol);
            pixel_ok &= ok;
            if d > max_abs_err {
                max_abs_err = d;
                worst_index = Some(p);
            }
            diff.push(d);
        }
        outliers += usize::from(!pixel_ok);
    }
    Comparison {
        outliers,
        max_abs_err,
        worst_index,
        diff: ImageF32 { width: actual.width, height: actual.height, channels: actual.channels, data: diff },
    }
}

/// Compares `actual` with `<crate root>/golden/<name>.exr` (see the module doc).
///
/// `name` may contain `/` (e.g. `lidar/plane`). With `RANGESIM_UPDATE_GOLDEN=1` the golden and
/// its PNG preview are (re)written and the check passes.
pub fn check(name: &str, actual: &ImageF32, tol: &Tolerance) -> Result<(), String> {
    let (golden, failures) = dirs();
    let update = std::env::var(UPDATE_ENV).is_ok_and(|v| v == "1");
    check_in(&golden, &failures, name, actual, tol, update)
}

/// `<crate>/golden` and the failure folder `<target>/golden-failures`.
fn dirs() -> (PathBuf, PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => root.join(dir),
        None => root.join("target"),
    };
    (root.join("golden"), target.join("golden-failures"))
}

/// As [`check`], but never (re)writes the golden: for a second renderer of the same image
/// (e.g. another cast backend) that must match what the first one recorded.
pub fn verify(name: &str, actual: &ImageF32, tol: &Tolerance) -> Result<(), String> {
    let (golden, failures) = dirs();
    check_in(&golden, &failures, name, actual, tol, false)
}

/// [`check`] with explicit directories and update flag (testable without touching the crate).
pub fn check_in(
    golden_dir: &Path,
    failure_dir: &Path,
    name: &str,
    actual: &ImageF32,
    tol: &Tolerance,
    update: bool,
) -> Result<(), String> {
    let golden = golden_dir.join(format!("{name}.exr"));
    // Regenerating keeps goldens that still pass: lavapipe differs by a few ULP across CPUs,
    // and a rewrite for no reason would only churn the repository.
    let still_passes = || exr::read(&golden).is_ok_and(|expected| compare(actual, &expected, tol).passed(tol));
    if update && !(golden.exists() && still_passes()) {
        exr::write(&golden, actual).map_err(|e| format!("golden `{name}`: {e}"))?;
        let preview = golden_dir.join(format!("{name}.png"));
        png::write_rgb8(&preview, &preview_of(actual)).map_err(|e| format!("golden `{name}`: {e}"))?;
        return Ok(());
    }
    if !golden.exists() {
        return Err(format!(
            "golden `{name}` is missing: {} does not exist; create it with \
             `{UPDATE_ENV}=1 cargo test <this test>` and review the .png preview before committing",
            golden.display()
        ));
    }
    let expected = exr::read(&golden).map_err(|e| format!("golden `{name}`: {e}"))?;
    let cmp = compare(actual, &expected, tol);
    if cmp.passed(tol) {
        return Ok(());
    }

    let out = |suffix: &str| failure_dir.join(format!("{name}.{suffix}"));
    let mut written = Vec::new();
    let mut note = |res: crate::error::Result<()>, path: PathBuf| match res {
        Ok(()) => written.push(path.display().to_string()),
        Err(e) => written.push(format!("(could not write: {e})")),
    };
    note(exr::write(&out("actual.exr"), actual), out("actual.exr"));
    if actual.width > 0 && actual.height > 0 {
        note(png::write_rgb8(&out("actual.png"), &preview_of(actual)), out("actual.png"));
    }
    if let Some(why) = shape_mismatch(actual, &expected) {
        return Err(format!("golden `{name}` ({}): {why}; wrote {}", golden.display(), written.join(", ")));
    }
    note(png::write_rgb8(&out("diff.png"), &diff_image(&cmp, actual, &expected, tol)), out("diff.png"));
    let worst = cmp
        .worst_index
        .map(|i| {
            let w = actual.width.max(1) as usize;
            format!(" at pixel (x {}, y {})", i % w, i / w)
        })
        .unwrap_or_default();
    Err(format!(
        "golden `{name}` ({}): {} outlier pixels, {} allowed (abs {}, rel {}); max error {}{worst}; wrote {}",
        golden.display(),
        cmp.outliers,
        tol.max_outliers,
        tol.abs,
        tol.rel,
        cmp.max_abs_err,
        written.join(", ")
    ))
}

/// Finite min and max of all values, or (0, 1) if there are none.
fn finite_range(data: &[f32]) -> (f32, f32) {
    let mut it = data.iter().copied().filter(|v| v.is_finite());
    match it.next() {
        None => (0.0, 1.0),
        Some(first) => it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))),
    }
}

/// Preview for people: turbo over the finite range for 1 channel, [-1, 1] → 0..255 per channel
/// for 3 (normals; non-finite → 0).
pub fn preview_of(image: &ImageF32) -> ImageRgb8 {
    if image.channels == 3 {
        let data = image
            .data
            .iter()
            .map(|&v| if v.is_finite() { ((v.clamp(-1.0, 1.0) + 1.0) * 127.5).round() as u8 } else { 0 })
            .collect();
        ImageRgb8 { width: image.width, height: image.height, data }
    } else {
        let (lo, hi) = finite_range(&image.data);
        png::depth_preview(image, lo, hi)
    }
}

/// Per-pixel heat image of a comparison: passing pixels grey in proportion to their largest
/// error (relative to the largest finite error), outlier pixels red (brighter = larger error),
/// NaN/Inf class mismatches magenta.
fn diff_image(cmp: &Comparison, actual: &ImageF32, expected: &ImageF32, tol: &Tolerance) -> ImageRgb8 {
    let stride = cmp.diff.channels.max(1) as usize;
    let max_finite = finite_range(&cmp.diff.data).1.max(f32::MIN_POSITIVE);
    let mut data = Vec::with_capacity(cmp.diff.data.len() / stride * 3);
    let pixels = actual.data.chunks(stride).zip(expected.data.chunks(stride));
    for (d, (pa, pb)) in cmp.diff.data.chunks(stride).zip(pixels) {
        let err = d.iter().copied().fold(0.0f32, f32::max);
        let ok = pa.iter().zip(pb).all(|(&a, &b)| value_error(a, b, tol).1);
        let level = (err / max_finite).clamp(0.0, 1.0);
        let rgb = if err.is_infinite() {
            [255, 0, 255]
        } else if ok {
            let g = (level * 255.0).round() as u8;
            [g, g, g]
        } else {
            [(128.0 + level * 127.0).round() as u8, 0, 0]
        };
        data.extend_from_slice(&rgb);
    }
    ImageRgb8 { width: cmp.diff.width, height: cmp.diff.height, data }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(width: u32, height: u32, channels: u32, data: Vec<f32>) -> ImageF32 {
        ImageF32 { width, height, channels, data }
    }

    const TOL: Tolerance = Tolerance { abs: 0.01, rel: 0.0, max_outliers: 0 };

    #[test]
    fn counts_outliers() {
        let expected = img(3, 2, 1, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let mut actual = expected.clone();
        actual.data[1] += 0.1;
        actual.data[4] -= 0.1;
        let c = compare(&actual, &expected, &TOL);
        assert_eq!(c.outliers, 2);
        assert!((c.max_abs_err - 0.1).abs() < 1e-5);
        assert!(c.worst_index == Some(1) || c.worst_index == Some(4));
        assert!(!c.passed(&TOL));
        assert!(c.passed(&Tolerance { max_outliers: 2, ..TOL }));

        let mut close = expected.clone();
        close.data[0] += 0.005;
        assert_eq!(compare(&close, &expected, &TOL).outliers, 0);
        // Relative tolerance: 0.1 off at 6.0 passes with rel 2 %.
        let rel = Tolerance { abs: 0.0, rel: 0.02, max_outliers: 0 };
        let mut far = expected.clone();
        far.data[5] += 0.1;
        assert_eq!(compare(&far, &expected, &rel).outliers, 0);
    }

    #[test]
    fn special_values() {
        let nan = f32::NAN;
        let inf = f32::INFINITY;
        let expected = img(5, 1, 1, vec![nan, inf, -inf, 1.0, inf]);
        let same = img(5, 1, 1, vec![nan, inf, -inf, 1.0, inf]);
        assert_eq!(compare(&same, &expected, &TOL).outliers, 0);
        let actual = img(5, 1, 1, vec![1.0, -inf, -inf, nan, 1.0]);
        let c = compare(&actual, &expected, &TOL);
        assert_eq!(c.outliers, 4);
        assert_eq!(c.max_abs_err, f32::INFINITY);
        assert_eq!(c.diff.data[0], f32::INFINITY);
        assert_eq!(c.diff.data[2], 0.0);
    }

    #[test]
    fn multichannel_counts_pixels() {
        let expected = img(2, 1, 3, vec![0.0; 6]);
        let actual = img(2, 1, 3, vec![0.5, 0.5, 0.5, 0.0, 0.0, 0.0]);
        let c = compare(&actual, &expected, &TOL);
        assert_eq!(c.outliers, 1);
        assert_eq!(c.worst_index, Some(0));
        assert_eq!(c.diff.data.len(), 6);
    }

    #[test]
    fn shape_mismatch_fails() {
        let a = img(2, 2, 1, vec![0.0; 4]);
        let b = img(2, 1, 1, vec![0.0; 2]);
        let loose = Tolerance { max_outliers: 1000, ..TOL };
        let c = compare(&a, &b, &loose);
        assert!(!c.passed(&loose));
        assert_eq!(c.worst_index, None);
        assert!(!compare(&a, &img(2, 2, 3, vec![0.0; 12]), &loose).passed(&loose));
        // Inconsistent data length is a mismatch too.
        assert!(!compare(&img(2, 2, 1, vec![0.0; 3]), &a, &loose).passed(&loose));
        let dir = tempfile::tempdir().unwrap();
        check_in(dir.path(), &dir.path().join("f"), "s", &b, &loose, true).unwrap();
        let err = check_in(dir.path(), &dir.path().join("f"), "s", &a, &loose, false).unwrap_err();
        assert!(err.contains("shape mismatch"), "{err}");
    }

    #[test]
    fn check_missing_update_pass_fail() {
        let dir = tempfile::tempdir().unwrap();
        let golden = dir.path().join("golden");
        let fail = dir.path().join("fail");
        let image = img(4, 2, 1, vec![1.0, 2.0, f32::NAN, f32::INFINITY, 3.0, 4.0, 5.0, 6.0]);

        let err = check_in(&golden, &fail, "cam/plane", &image, &TOL, false).unwrap_err();
        assert!(err.contains("missing") && err.contains("RANGESIM_UPDATE_GOLDEN=1"), "{err}");

        check_in(&golden, &fail, "cam/plane", &image, &TOL, true).unwrap();
        assert!(golden.join("cam/plane.exr").exists());
        assert!(golden.join("cam/plane.png").exists());
        check_in(&golden, &fail, "cam/plane", &image, &TOL, false).unwrap();
        assert!(!fail.exists());

        let mut off = image.clone();
        off.data[0] = 1.5;
        off.data[7] = f32::NAN;
        let err = check_in(&golden, &fail, "cam/plane", &off, &TOL, false).unwrap_err();
        assert!(err.contains("2 outlier pixels") && err.contains("0 allowed"), "{err}");
        for f in ["cam/plane.actual.exr", "cam/plane.actual.png", "cam/plane.diff.png"] {
            assert!(fail.join(f).exists(), "{f} missing; {err}");
        }
        assert_eq!(exr::read(&fail.join("cam/plane.actual.exr")).unwrap().data[0], 1.5);
    }

    #[test]
    fn three_channel_preview() {
        let image = img(1, 1, 3, vec![-1.0, 0.0, 1.0]);
        assert_eq!(preview_of(&image).data, vec![0, 128, 255]);
    }
}
