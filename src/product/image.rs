//! The images a sensor hands over: float, 16-bit and 8-bit RGB, row-major.

/// A float image, row-major, `channels` interleaved values per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageF32 {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Values per pixel (1 or 3).
    pub channels: u32,
    /// `width × height × channels` values, row 0 first.
    pub data: Vec<f32>,
}

/// A 16-bit image, row-major, single channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageU16 {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` values, row 0 first.
    pub data: Vec<u16>,
}

/// An 8-bit grey image, row-major (occupancy grids in `map_server`'s PGM).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageU8 {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` values, row 0 first.
    pub data: Vec<u8>,
}

/// An 8-bit RGB image (previews for people), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageRgb8 {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 3` bytes.
    pub data: Vec<u8>,
}
