//! A grid's place in the world and its files in ROS `map_server`'s format.
//!
//! Cell (i, j) is the square `[x0 + i·res, x0 + (i+1)·res) × [y0 + j·res, y0 + (j+1)·res)` of
//! the world's xy plane (z up), over the height band `z_min_m..z_max_m`; cells are stored row
//! by row from j = 0 (the least y). `map_server`'s image has its first row at the greatest y,
//! so the image's row r is the grid's row `height − 1 − r`; the YAML's `origin` is the world
//! pose of the lower-left corner of cell (0, 0).

use crate::error::{Error, Result};
use crate::product::ImageU8;

/// Most cells a grid may have (the scene file's limit).
pub const MAX_CELLS: u64 = 1 << 26;

/// ROS `map_server`'s thresholds and values for a trinary map: P(occupied) above
/// `OCCUPIED_THRESH` is occupied (0), below `FREE_THRESH` free (254), else unknown (205).
pub const OCCUPIED_THRESH: f64 = 0.65;
/// See [`OCCUPIED_THRESH`].
pub const FREE_THRESH: f64 = 0.196;
/// Pixel values of a trinary `map_server` image.
pub const PGM_OCCUPIED: u8 = 0;
/// See [`PGM_OCCUPIED`].
pub const PGM_FREE: u8 = 254;
/// See [`PGM_OCCUPIED`].
pub const PGM_UNKNOWN: u8 = 205;

/// Where a grid lies: `width` × `height` cells of `resolution_m`, cell (0, 0)'s lower-left
/// corner at `origin` (world x, y, m), over the band `z_min_m..z_max_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// World x, y of cell (0, 0)'s lower-left corner, m.
    pub origin: [f64; 2],
    /// Cell side, m.
    pub resolution_m: f64,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Lower edge of the height band, m (world z).
    pub z_min_m: f64,
    /// Upper edge, m.
    pub z_max_m: f64,
}

impl GridSpec {
    /// The grid covering `min..max` (world x, y) at `resolution_m`, over the band: its
    /// corner at `min`, as many cells as cover `max` (at least one). Fails over [`MAX_CELLS`].
    pub fn covering(min: [f64; 2], max: [f64; 2], resolution_m: f64, band: [f64; 2]) -> Result<GridSpec> {
        let cells = |a: f64, b: f64| ((b - a) / resolution_m).ceil().max(1.0);
        let (w, h) = (cells(min[0], max[0]), cells(min[1], max[1]));
        if w * h > MAX_CELLS as f64 {
            return Err(Error::Limit(format!(
                "a grid of {w} × {h} cells at {resolution_m} m: at most {MAX_CELLS} (2^26) cells; \
                 coarsen resolution_m or give a smaller size_m"
            )));
        }
        Ok(GridSpec {
            origin: min,
            resolution_m,
            width: w as u32,
            height: h as u32,
            z_min_m: band[0],
            z_max_m: band[1],
        })
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The cell holding world point (x, y), if it is in the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(u32, u32)> {
        let i = ((x - self.origin[0]) / self.resolution_m).floor();
        let j = ((y - self.origin[1]) / self.resolution_m).floor();
        (i >= 0.0 && j >= 0.0 && i < self.width as f64 && j < self.height as f64).then_some((i as u32, j as u32))
    }

    /// The world x, y of cell (i, j)'s centre.
    pub fn centre(&self, i: u32, j: u32) -> [f64; 2] {
        [self.origin[0] + (i as f64 + 0.5) * self.resolution_m, self.origin[1] + (j as f64 + 0.5) * self.resolution_m]
    }

    /// The index of cell (i, j) in row-by-row order.
    pub fn index(&self, i: u32, j: u32) -> usize {
        j as usize * self.width as usize + i as usize
    }

    /// The `map_server` YAML of an image `image` (a file name beside it) of this grid.
    pub fn yaml(&self, image: &str) -> String {
        format!(
            "image: {image}\nmode: trinary\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\n\
             occupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\n",
            self.resolution_m, self.origin[0], self.origin[1]
        )
    }

    /// The `map_server` image of P(occupied) per cell (`None`: unknown), first row at the
    /// greatest y: occupied 0 above [`OCCUPIED_THRESH`], free 254 below [`FREE_THRESH`], else
    /// 205.
    pub fn pgm(&self, p: impl Fn(usize) -> Option<f64>) -> ImageU8 {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut data = vec![PGM_UNKNOWN; w * h];
        for r in 0..h {
            let j = h - 1 - r;
            for i in 0..w {
                data[r * w + i] = match p(j * w + i) {
                    Some(v) if v > OCCUPIED_THRESH => PGM_OCCUPIED,
                    Some(v) if v < FREE_THRESH => PGM_FREE,
                    _ => PGM_UNKNOWN,
                };
            }
        }
        ImageU8 { width: self.width, height: self.height, data }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 m × 0.5 m area at 0.25 m: 4 × 2 cells; (0.3, 0.1) is in cell (1, 0), whose centre
    /// is (0.375, 0.125); the image's first row is the grid's top row (j = 1).
    #[test]
    fn placement_and_image_rows() {
        let g = GridSpec::covering([0.0, 0.0], [1.0, 0.5], 0.25, [0.0, 1.0]).unwrap();
        assert_eq!((g.width, g.height), (4, 2));
        assert_eq!(g.cell_of(0.3, 0.1), Some((1, 0)));
        assert_eq!(g.cell_of(-0.01, 0.1), None);
        assert_eq!(g.centre(1, 0), [0.375, 0.125]);
        let img = g.pgm(|k| Some(if k == g.index(3, 1) { 0.9 } else { 0.1 }));
        assert_eq!(img.data[3], PGM_OCCUPIED, "cell (3, 1) is the image's first row");
        assert_eq!(img.data[4 + 3], PGM_FREE);
        assert!(GridSpec::covering([0.0, 0.0], [1e4, 1e4], 0.05, [0.0, 1.0]).is_err());
    }
}
