//! The writer's size/time table: every image product of one room frame encoded with every
//! lossless compression the writer offers, one thread each, best of three. The table the run's
//! writer follows ([`crate::output::exr_compression`], [`crate::output::PNG_COMPRESSION`]) was
//! picked from it; the README quotes it.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::engine::Engine;
use crate::error::Result;
use crate::output::{self, exr, png};
use crate::product::Product;
use crate::rig::Rig;

/// One product encoded one way.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WriterRow {
    /// `<sensor>/<kind>.<ext>` and its size.
    pub product: String,
    /// The compression.
    pub compression: String,
    /// Encoding time, ms (best of 3).
    pub ms: f64,
    /// Encoded size, KiB.
    pub kib: f64,
    /// Whether the run's writer uses this compression for this product.
    pub chosen: bool,
}

fn best_ms(mut f: impl FnMut() -> Result<usize>) -> Result<(f64, usize)> {
    let mut best = f64::INFINITY;
    let mut len = 0;
    for _ in 0..3 {
        let t = Instant::now();
        len = f()?;
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok((best, len))
}

/// Encodes every image product of frame 0 of `cfg` (rendered on `engine`) every way.
pub fn table(engine: Engine, cfg: &crate::config::RunConfig) -> Result<Vec<WriterRow>> {
    let scene = crate::render::load_scene(cfg)?;
    let mut rig = Rig::new(engine, cfg, scene, crate::cast::Backend::Cpu)?;
    let products = rig.capture(cfg, 0, cfg.seed, false)?.products;
    let path = Path::new("bench");
    let mut rows = Vec::new();
    for (k, p) in &products {
        let name = format!("{}/{}", cfg.sensors[*k].name, p.file_suffix());
        let mut push = |product: &str, compression: String, (ms, len): (f64, usize), chosen: bool| {
            rows.push(WriterRow { product: product.into(), compression, ms, kib: len as f64 / 1024.0, chosen });
        };
        match p {
            Product::Exr { kind, image } => {
                let label = format!("{name} {}x{}x{}", image.width, image.height, image.channels);
                for c in exr::LOSSLESS {
                    let t = best_ms(|| Ok(exr::encode_with(path, image, c)?.len()))?;
                    push(&label, format!("{c}"), t, output::exr_compression(kind) == c);
                }
            }
            Product::Png16 { image, .. } => {
                let label = format!("{name} {}x{} u16", image.width, image.height);
                for c in png::LEVELS {
                    let t = best_ms(|| Ok(png::encode_u16(path, image, c)?.len()))?;
                    push(&label, format!("png {c:?}"), t, output::PNG_COMPRESSION == c);
                }
            }
            Product::PngRgb { image, .. } => {
                let label = format!("{name} {}x{} rgb8", image.width, image.height);
                for c in png::LEVELS {
                    let t = best_ms(|| Ok(png::encode_rgb8(path, image, c)?.len()))?;
                    push(&label, format!("png {c:?}"), t, output::PNG_COMPRESSION == c);
                }
            }
            Product::Cloud { .. }
            | Product::Table { .. }
            | Product::Json { .. }
            | Product::Pgm { .. }
            | Product::Text { .. } => {}
        }
    }
    Ok(rows)
}

/// The table as text, one product per block, the chosen compression marked `*`.
pub fn format(rows: &[WriterRow]) -> String {
    let mut s = String::new();
    let mut last = "";
    for r in rows {
        if r.product != last {
            let _ = writeln!(s, "  {}", r.product);
            last = &r.product;
        }
        let _ = writeln!(
            s,
            "    {} {:<16} {:>8.2} ms {:>9.1} KiB",
            if r.chosen { "*" } else { " " },
            r.compression,
            r.ms,
            r.kib
        );
    }
    s
}
