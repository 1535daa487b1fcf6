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
    /// Semantic class of the surface hit (the manifest's `classes`; 0 unlabeled).
    pub label: u16,
    /// Instance of the surface hit (1 + its scene entry's index; 0 none).
    pub instance: u16,
    /// Velocity of the surface point relative to the sensor, in the sensor frame, m/s.
    pub velocity: [f32; 3],
    /// The velocity's component along the beam, m/s, positive moving away (what an FMCW lidar
    /// measures).
    pub radial_velocity: f32,
}
