//! Products: what a sensor makes of a frame, as typed data (images, points with named fields,
//! tables, JSON documents, and what it publishes). Three views are made of them, each in one
//! place: `output/` encodes the files, `bag/` maps them to ROS messages, and the Python package
//! hands them over as numpy arrays without decoding anything. This module holds types only.

pub mod image;
pub mod intrinsics;
pub mod point;
pub mod table;
pub mod topic;

use std::sync::Arc;

pub use image::{ImageF32, ImageRgb8, ImageU16, ImageU8};
pub use intrinsics::Intrinsics;
pub use point::Point;
pub use table::{Column, Table, Values};
pub use topic::Topic;

/// A point cloud's file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloudFormat {
    /// Binary little-endian PLY, every field.
    Ply,
    /// Binary PCD v0.7, every field.
    Pcd,
    /// KITTI velodyne `.bin`: `x y z intensity`.
    Kitti,
    /// SemanticKITTI `.label`: one u32 per point of the `.bin` (class low 16 bits, instance
    /// high 16).
    SemanticKitti,
}

impl CloudFormat {
    /// The file extension.
    pub fn ext(self) -> &'static str {
        match self {
            CloudFormat::Ply => "ply",
            CloudFormat::Pcd => "pcd",
            CloudFormat::Kitti => "bin",
            CloudFormat::SemanticKitti => "label",
        }
    }
}

/// One file of a sensor's frame: a kind (the file-name suffix) and typed data.
#[derive(Debug, Clone)]
pub enum Product {
    /// Float image → `<kind>.exr` (32-bit float channels; 1 channel "Y", 3 channels "R","G","B").
    Exr {
        /// File-name kind, e.g. `depth`.
        kind: String,
        /// The image.
        image: ImageF32,
    },
    /// 16-bit grey PNG → `<kind>.png`.
    Png16 {
        /// File-name kind.
        kind: String,
        /// The image.
        image: ImageU16,
    },
    /// 8-bit RGB PNG → `<kind>.png` (previews).
    PngRgb {
        /// File-name kind.
        kind: String,
        /// The image.
        image: ImageRgb8,
    },
    /// Points → `<frame>.<ext>` (named as KITTI names its scans: `000000.ply`).
    Cloud {
        /// The file format.
        format: CloudFormat,
        /// The points (shared by a scan's formats).
        points: Arc<[Point]>,
    },
    /// A table → `<kind>.csv`, or `<kind>.txt` for a space-separated one.
    Table {
        /// File-name kind.
        kind: String,
        /// The table.
        table: Table,
    },
    /// 8-bit grey binary PGM (P5) → `<kind>.pgm` (a `map_server` map image).
    Pgm {
        /// File-name kind.
        kind: String,
        /// The image.
        image: ImageU8,
    },
    /// Text → `<kind>.<ext>` (a `map_server` map's YAML).
    Text {
        /// File-name kind.
        kind: String,
        /// The extension.
        ext: &'static str,
        /// The text.
        text: String,
    },
    /// A JSON document → `<kind>.json` (pretty-printed).
    Json {
        /// File-name kind.
        kind: String,
        /// The document.
        value: serde_json::Value,
    },
}

impl Product {
    /// `<kind>.<ext>`: the part of the file name after `<frame:06>_` (`.<ext>` for a cloud).
    pub fn file_suffix(&self) -> String {
        match self {
            Product::Exr { kind, .. } => format!("{kind}.exr"),
            Product::Png16 { kind, .. } | Product::PngRgb { kind, .. } => format!("{kind}.png"),
            Product::Cloud { format, .. } => format!(".{}", format.ext()),
            Product::Table { kind, table } => format!("{kind}.{}", if table.separator == ',' { "csv" } else { "txt" }),
            Product::Pgm { kind, .. } => format!("{kind}.pgm"),
            Product::Text { kind, ext, .. } => format!("{kind}.{ext}"),
            Product::Json { kind, .. } => format!("{kind}.json"),
        }
    }
}
