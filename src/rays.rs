//! What the cast stage, its two backends and the two frame engines share: the query of a cast
//! and the layout of its rays. A leaf module, so that none of them imports another for these.

/// What a cast looks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Query {
    /// The nearest hit in (tmin, tmax).
    Closest,
    /// Any hit in (tmin, tmax) (visibility / shadow rays); `t` is that hit's distance.
    Any,
}

/// How the rays of a batch are laid out, so that the CPU backend can trace neighbours
/// together (a tile of an image or of a scan, or consecutive rays: a lidar's firing order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// No shape: packets are runs of consecutive rays.
    Linear,
    /// Rows of `width` rays, row-major; packets are tiles `tile_width` rays wide and
    /// 64 / `tile_width` rows tall.
    Image {
        /// Rays per row.
        width: u32,
        /// Rays per packet row, 1 to 64.
        tile_width: u32,
    },
    /// Rays in no useful order: bounces off scattered points in random directions, and their
    /// shadow rays. The CPU backend sorts each run of them by direction before it makes
    /// packets (a standard ray-reordering step), so that a packet's rays head the same way
    /// from nearby points; the device casts them as [`Layout::Linear`].
    Scattered,
}

impl Layout {
    /// A camera image `width` pixels wide: 8 × 8 tiles.
    pub fn image(width: u32) -> Layout {
        Layout::Image { width, tile_width: 8 }
    }
}

impl std::str::FromStr for Query {
    type Err = crate::Error;
    fn from_str(s: &str) -> crate::Result<Self> {
        match s {
            "closest" => Ok(Query::Closest),
            "any" => Ok(Query::Any),
            _ => Err(crate::Error::config("<command line>", "query", "expected closest or any")),
        }
    }
}
