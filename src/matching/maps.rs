//! The maps of a lidar's scans placed by each trajectory, fused by the occupancy-grid sensor's
//! passes (log-odds, on the engine the match runs on), scored against the scene's true map and
//! drawn side by side (`maps.png`).

use glam::{DVec3, Vec3};

use crate::engine::Engine;
use crate::error::Result;
use crate::output::plot::{Canvas, GLYPH_PX};
use crate::pose::Pose;
use crate::product::image::ImageRgb8;
use crate::sensor::occupancy_grid::grid::GridSpec;
use crate::sensor::occupancy_grid::score::{score, Score};
use crate::sensor::occupancy_grid::{truth, Fuser, Model, OccupancyGridConfig};
use crate::sensor::plugin::{BeamReading, Given, Readings};

/// One map: the trajectory it was built from, its cells and its score.
pub struct Map {
    /// The trajectory's name (`odometry`, `icp`, `truth`).
    pub name: String,
    /// The rig's poses it placed the scans by.
    pub rig: Vec<Pose>,
    /// P(occupied) per cell.
    pub p: Vec<f32>,
    /// Whether a reading reached each cell.
    pub seen: Vec<bool>,
    /// Against the true map.
    pub score: Score,
}

/// The grid the maps share: the scene's surfaces in `band` (rig frame, above the first pose's
/// height), at `resolution_m`, with its true map.
pub fn grid(
    triangles: &[[Vec3; 3]],
    ground_z: f64,
    band: [f64; 2],
    resolution_m: f64,
) -> Result<(GridSpec, Vec<bool>)> {
    let spec = truth::spec_for(triangles, resolution_m, [band[0] + ground_z, band[1] + ground_z], None)?;
    let truth = truth::true_grid(triangles, &spec);
    Ok((spec, truth))
}

/// The readings of a scan (points in the sensor's frame): each return a ray from the sensor's
/// origin.
pub fn readings(scan: &[DVec3], max_range_m: f64) -> Readings {
    let beams = scan
        .iter()
        .filter(|p| p.length() > 1e-6)
        .map(|&p| BeamReading { origin: DVec3::ZERO, axis: p.normalize(), range_m: p.length() })
        .collect();
    Readings { half_angle_rad: 0.0, max_range_m, resolution_m: 0.0, beams }
}

/// Fuses `scans` (of the lidar at `mount`) placed by `rig` into a log-odds grid over `spec`.
#[allow(clippy::too_many_arguments)]
pub fn fuse(
    engine: Engine,
    name: &str,
    (spec, truth): (&GridSpec, &[bool]),
    band: [f64; 2],
    mount: &Pose,
    scans: &[Readings],
    rig: Vec<Pose>,
) -> Result<Map> {
    let cfg = OccupancyGridConfig {
        model: Some(Model::LogOdds),
        band_m: band,
        resolution_m: spec.resolution_m,
        ..Default::default()
    };
    let mut fuser = Fuser::new(engine, cfg, *spec, &[false])?;
    let given = Given { name: name.into(), mount: *mount, readings: None, estimate: None };
    for (r, pose) in scans.iter().zip(&rig) {
        fuser.fuse(pose, &[(&given, r)])?;
    }
    let (p, seen) = fuser.map()?;
    let score = score(spec, truth, &p, &seen);
    Ok(Map { name: name.into(), rig, p, seen, score })
}

const UNKNOWN: [u8; 3] = [205, 214, 224];
const MISSED_WALL: [u8; 3] = [235, 80, 80];
const TRUE_PATH: [u8; 3] = [40, 160, 60];
const PATH: [u8; 3] = [40, 90, 220];

/// The maps side by side, each titled: its grid (dark: occupied, unknown tinted), the true
/// walls it does not hold in red, the true path in green and its own in blue.
pub fn picture(spec: &GridSpec, truth: &[bool], maps: &[(&Map, String)], true_rig: &[Pose]) -> ImageRgb8 {
    let (w, h) = (spec.width as f64, spec.height as f64);
    let px = (480.0 / w.max(h)).clamp(0.5, 8.0);
    let (pw, ph) = ((w * px).ceil() as u32, (h * px).ceil() as u32);
    let (gap, title) = (12u32, 2 * GLYPH_PX + 12);
    let panel_w = pw.max(200);
    let width = maps.len() as u32 * (panel_w + gap) + gap;
    let mut canvas = Canvas::new(width, ph + title + gap, [255; 3], [0.0; 2], 1.0);
    let lo = spec.origin;
    let hi = [lo[0] + w * spec.resolution_m, lo[1] + h * spec.resolution_m];
    for (n, (map, caption)) in maps.iter().enumerate() {
        let x0 = gap + n as u32 * (panel_w + gap);
        let mut panel = Canvas::fit(pw, ph, [255; 3], [0.0, 0.0, pw as f64, ph as f64], lo, hi);
        for y in 0..ph {
            let j = ((((ph - 1 - y) as f64 + 0.5) / px) as usize).min(spec.height as usize - 1);
            for x in 0..pw {
                let i = (((x as f64 + 0.5) / px) as usize).min(spec.width as usize - 1);
                let k = j * spec.width as usize + i;
                let occupied = map.seen[k] && map.p[k] > 0.5;
                let c = if truth[k] && !occupied {
                    MISSED_WALL
                } else if map.seen[k] {
                    [(255.0 * (1.0 - map.p[k])).round() as u8; 3]
                } else {
                    UNKNOWN
                };
                panel.put(x as i64, y as i64, c);
            }
        }
        for (rig, colour) in [(true_rig, TRUE_PATH), (map.rig.as_slice(), PATH)] {
            for pair in rig.windows(2) {
                let at = |p: &Pose| [p.translation.x, p.translation.y];
                panel.line(at(&pair[0]), at(&pair[1]), colour, 1);
            }
        }
        canvas.blit(&panel.into_image(), x0 as i64, title as i64);
        canvas.text(x0 as i64, 4, &map.name, [0; 3], 1);
        canvas.text(x0 as i64, 4 + GLYPH_PX as i64 + 2, caption, [60; 3], 1);
    }
    canvas.into_image()
}
