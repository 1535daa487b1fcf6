//! Output: encodes sensor products ([`crate::product`]) as files. A writer never knows what a
//! ray is.
//!
//! Every file is written to a temporary name beside its target and renamed into place, so an
//! interrupted run never leaves a half-written file.

pub mod atomic;
pub mod exr;
pub mod golden;
pub mod manifest;
pub mod plot;
pub mod png;
pub mod pointcloud;

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::product::Product;

/// Path of one product: `<dir>/<sensor>/<frame:06>_<suffix>`, or `<frame:06>.<ext>` for a
/// product with an empty kind (point clouds: `000000.ply`, as KITTI names its scans).
pub fn product_path(dir: &Path, sensor: &str, frame: u32, suffix: &str) -> PathBuf {
    match suffix.strip_prefix('.') {
        Some(ext) => dir.join(sensor).join(format!("{frame:06}.{ext}")),
        None => dir.join(sensor).join(format!("{frame:06}_{suffix}")),
    }
}

/// The EXR compression the run's writer uses for a product of `kind`, picked from the size/time
/// table of `rangesim bench --verbose` (README, "Output"); lossless always. ZIP pays where the
/// bytes are predictable (planar depth, normals, echo envelopes: 4–45× smaller); Euclidean
/// range and intensity barely shrink under it (≤ 8 %) for 40–70 ms a 640 × 480 image, so they
/// are stored as they are.
pub fn exr_compression(kind: &str) -> exr::Compression {
    match kind {
        "range" | "range2" | "intensity" | "intensity2" | "amplitude" | "velocity" | "flow" => {
            exr::Compression::Uncompressed
        }
        _ => exr::DEFAULT_COMPRESSION,
    }
}

/// The PNG compression of every product (same table): the fast deflate level encodes 8–30×
/// faster than the default for files 10–30 % larger (the 16-bit intensity image, 2.8×).
pub const PNG_COMPRESSION: png::CompressionType = png::CompressionType::Fast;

/// Encodes and writes one product to `path` atomically.
pub fn write_product(path: &Path, product: &Product) -> Result<()> {
    atomic::write(path, &encode_product(path, product)?)
}

/// The bytes of the file `path` of one product.
pub fn encode_product(path: &Path, product: &Product) -> Result<Vec<u8>> {
    let _span = crate::profile::span_with("encode", || {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        match name.split_once('_') {
            Some((_, kind)) => kind.to_string(),
            None => path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or(name),
        }
    });
    match product {
        Product::Exr { kind, image } => exr::encode_with(path, image, exr_compression(kind)),
        Product::Png16 { image, .. } => png::encode_u16(path, image, PNG_COMPRESSION),
        Product::PngRgb { image, .. } => png::encode_rgb8(path, image, PNG_COMPRESSION),
        Product::Cloud { format, points } => Ok(pointcloud::encode(*format, points)),
        Product::Table { table, .. } => Ok(table.text().into_bytes()),
        Product::Pgm { image, .. } => Ok(pgm(image)),
        Product::Text { text, .. } => Ok(text.clone().into_bytes()),
        Product::Json { value, .. } => Ok(serde_json::to_vec_pretty(value).unwrap_or_default()),
    }
}

/// A binary PGM (P5, maximum value 255) of `image`.
pub fn pgm(image: &crate::product::ImageU8) -> Vec<u8> {
    let mut out = format!("P5\n{} {}\n255\n", image.width, image.height).into_bytes();
    out.extend_from_slice(&image.data);
    out
}

/// Writes the run file of `series` for sensor `sensor` in run folder `dir` from its frames
/// `0..frames`: the header, then each frame file's lines after its first (streamed, written
/// under a temporary name and renamed into place).
pub fn assemble_series(dir: &Path, sensor: &str, series: &crate::output::Series, frames: u32) -> Result<()> {
    use std::io::Write as _;
    let target = dir.join(sensor).join(&series.file);
    atomic::write_with(&target, |w| {
        writeln!(w, "{}", series.header)?;
        for i in 0..frames {
            let path = product_path(dir, sensor, i, &series.from);
            let text = std::fs::read_to_string(&path)
                .map_err(|e| std::io::Error::new(e.kind(), format!("reading {}: {e}", path.display())))?;
            for line in text.lines().skip(1) {
                writeln!(w, "{line}")?;
            }
        }
        Ok(())
    })
}

/// A file of the whole run beside a sensor's frames: a header line, then the lines after the
/// first of every frame's file `<frame>_<from>`, in frame order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Series {
    /// The run's file name, in the sensor's folder.
    pub file: String,
    /// The per-frame file suffix it is assembled from.
    pub from: String,
    /// Its first line.
    pub header: String,
}
