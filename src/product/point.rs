//! A lidar point: one return in the sensor frame, with the fields every product of a scan
//! carries (the PLY, PCD and KITTI files, the bag's `PointCloud2`, the Python structured array).

/// One lidar return in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// Forward, m.
    pub x: f32,
    /// Left, m.
    pub y: f32,
    /// Up, m.
    pub z: f32,
    /// Return intensity (dimensionless).
    pub intensity: f32,
    /// Laser index by elevation, lowest first.
    pub ring: u16,
    /// Firing time offset within the scan, s.
    pub time: f32,
    /// Return index (0 = first/strongest as the sensor reports).
    pub ret: u8,
}
