//! Occupancy grids as a virtual sensor (`kind = "occupancy_grid"`): the readings of range
//! sensors listed before it in the rig (sonar rings, lidars, IR rings, depth cameras) fused,
//! frame by frame,
//! into a grid of the world's xy plane, and scored against the scene's true map. Passes in
//! `src/sensor/occupancy_grid/occupancy_grid.wgsl` (`rangesim.occupancy_grid.*`).
//!
//! **Placing the readings.** Each source's beams (a lidar's rays; a depth camera's pixels, every
//! few pixels so that at most 20 000, as rays through their centres; a sonar's or an IR
//! sensor's cones along their axes) are placed by the rig pose of the frame, the true one (`poses =
//! "truth"`) or an odometry's estimate (`poses = "odometry:<name>"`, so its drift shows in the
//! map), and cut to the height band `z_min_m`..`z_max_m` of the rig frame: the part of a ray
//! inside it clears the cells under it and marks its end occupied only when the return lies in
//! the band (a multi-beam lidar's floor and ceiling returns clear, but do not fill); a cone
//! counts when its apex lies in the band. The grid covers the scene's triangles in the band
//! (`size_m` and `origin` give it instead), in the world frame, the band taken from the rig's
//! height at the run's start.
//!
//! **Murphy's model** (`model = "murphy"`, lecture 000): for a reading s of a cone of half-angle
//! β and maximum range R, a cell at distance r and angle α off the axis with v = ((R − r)/R +
//! (β − α)/β)/2 is in region I when |r − s| ≤ tolerance (`tolerance_m`, by default the sonar's
//! range resolution, at least one cell): P(s | occupied) = v · `max_occupied`; in region II when
//! r < s − tolerance: P(s | empty) = v; elsewhere it learns nothing. Bayes' rule from the prior
//! `prior_occupied` is a sum in log-odds: each reading adds ln(P(s | O)/P(s | E)) (kept within
//! ±ln(Max/(1 − Max)): region II's v reaches 0 at the cone's edge at the maximum range). A cone
//! without an echo is region II up to `clear_range_m`. As the lecture warns, a wall met
//! obliquely reflects the pulse away: the sonar reads long or nothing, and the cells in front
//! of the wall come out wrongly free (the corners of a room).
//!
//! **Log-odds** (`model = "log_odds"`, lecture 001): l = l_prior + Σ (inverse sensor model −
//! l_prior), with OctoMap's defaults (hit 0.7, miss 0.4, clamped to 0.12..0.97). The cells a ray
//! passes are found by exact grid traversal (Amanatides and Woo 1987) and are free, its last
//! occupied when it ends on a surface; a ray without a return clears up to `clear_range_m`
//! (default the sensor's max range; 0: not at all). As in OctoMap's scan insertion, a cell is
//! updated at most once per frame, occupied winning over free; a cone source under log-odds
//! marks region I occupied and region II free.
//!
//! **Exact on both paths.** Positions are integers (1/8 of a cell), directions quantised to
//! length 256, and a cell's region, row (whole cells of distance) and column (⌊256 · tan α⌋ of a
//! Murphy table built once per source) come from exact integer comparisons; the log-odds are
//! fixed point (16 fractional bits) summed with integer atomics. The device and the twin agree
//! bit for bit, in any order of updates. A beam reaches at most 4000 cells.
//!
//! **The true map** (`truth.rs`, also `rangesim map`): a cell is occupied where a triangle
//! crosses its box in the band (an exact triangle–box overlap test), free elsewhere; it is made
//! once, on the grid's first frame, with any moving objects where they are then. Each frame
//! is scored against it (`score.rs`): cells observed, accuracy on them, precision and recall of
//! occupied cells exactly and within one cell, and the map's entropy.
//!
//! | key | unit | default | allowed | meaning |
//! |---|---|---|---|---|
//! | `source` | – | required | a sensor's name; or sensors' names | the range sensors whose readings it fuses (`sonar`, `lidar`, `ir_proximity`, or a depth camera: `structured_light`, `tof`, `stereo`), listed before it in the rig |
//! | `model` | – | `murphy` when every source has a cone (sonar, IR), else `log_odds` | `murphy`, `log_odds` | `murphy`: Murphy's sonar model with Bayes' rule; `log_odds`: the beam model in log-odds (OctoMap's) |
//! | `poses` | – | `truth` | `truth` or `odometry:<name>` (an odometry listed before it) | the rig poses that place the readings: the true ones, or an odometry's estimate (its drift shows in the map) |
//! | `resolution_m` | m | 0.05 | > 0 and ≤ 10 | cell side |
//! | `z_min_m` | m | 0.05 | any finite number | lower edge of the height band, rig frame: beams and hits outside it are cut off |
//! | `z_max_m` | m | 2 | any finite number | upper edge of the band; > `z_min_m` |
//! | `size_m` | m | the scene's bounds in the band | 2 numbers, each > 0 and ≤ 100000 | the grid's extent along x and y (with `origin`) |
//! | `origin` | m | the scene's bounds' corner | 2 numbers, each -1e7 to 1e7 | world x, y of the grid's lower-left corner (with `size_m`) |
//! | `tolerance_m` | m | the source's range resolution (at least one cell) | > 0 and ≤ 10 | half-width of a cone's region I about its reading |
//! | `max_occupied` | – | 0.98 | > 0.5 and < 1 | Murphy's Max_occupied: the most certain region I gets |
//! | `prior_occupied` | – | 0.5 | > 0 and < 1 | P(occupied) of a cell before any reading |
//! | `l_occupied` | – | 0.847 (logit 0.7, OctoMap's hit) | > 0 and ≤ 20 | log-odds of a cell a beam ends in |
//! | `l_free` | – | −0.405 (logit 0.4, OctoMap's miss) | ≥ -20 and < 0 | log-odds of a cell a beam passes |
//! | `l_min` | – | −1.992 (logit 0.12, OctoMap's clamping) | -20 to 0 | least log-odds a cell keeps |
//! | `l_max` | – | 3.476 (logit 0.97, OctoMap's clamping) | 0 to 20 | greatest log-odds a cell keeps |
//! | `clear_range_m` | m | the source's max range | ≥ 0 | how far a beam without a return clears (0: not at all) |
//!
//! Files per frame: `grid.pgm` and `grid.yaml` in ROS `map_server`'s format (trinary: free
//! 254, occupied 0, unknown 205; `occupied_thresh` 0.65, `free_thresh` 0.196; the YAML names its
//! frame's image), `probability.exr` (P(occupied), NaN where no reading ever reached; first row
//! at the greatest y, as the PGM), `grid.png` (the map, the trajectory so far, the frame's beams
//! or cones, a scale), `score.json` and `score.csv` (the frame's score; the run's `score.csv`
//! beside them holds every frame's row) and `score.png` (the scores so far against the frame).

mod config;
pub mod grid;
pub mod layout;
pub mod model;
pub mod score;
mod sensor;
pub mod truth;
pub mod twin;

pub use config::{Model, OccupancyGridConfig, OccupancyGridKeys, Poses};
pub use sensor::{Fuser, OccupancyGrid};

use crate::engine::Engine;
use crate::error::Result;
use crate::output::Series;
use crate::sensor::plugin::{Gives, Sensor, SensorConfig};

/// The scene file's `kind = "occupancy_grid"`.
pub const KIND: crate::sensor::plugin::Kind = crate::sensor::plugin::Kind {
    name: "occupancy_grid",
    parse: |table, ctx| Ok(Box::new(OccupancyGridConfig::parse(table, ctx)?)),
    keys: &OccupancyGridKeys::TABLE,
    shaders: &[&layout::SHADER],
};

impl SensorConfig for OccupancyGridConfig {
    fn kind(&self) -> &'static str {
        "occupancy_grid"
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        OccupancyGridConfig::keys(self).to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({
            "sub_cells_per_cell": layout::SUB, "fixed_point_fraction_bits": layout::FRAC_BITS,
            "max_reach_cells": layout::MAX_REACH_CELLS, "frame": "world",
        })
    }

    fn outputs(&self) -> Vec<String> {
        ["grid.pgm", "grid.yaml", "probability.exr", "grid.png", "score.json", "score.csv", "score.png"]
            .map(String::from)
            .to_vec()
    }

    fn history_frames(&self) -> u32 {
        u32::MAX
    }

    fn series(&self) -> Vec<Series> {
        vec![Series { file: "score.csv".into(), from: "score.csv".into(), header: score::Score::csv_header().into() }]
    }

    fn uses(&self) -> Vec<(&'static str, String, &'static [Gives])> {
        let sources: &'static [Gives] = match self.model {
            Some(Model::Murphy) => &[Gives::Cones],
            _ => &[Gives::Rays, Gives::Cones],
        };
        let mut out: Vec<_> = self.sources.iter().map(|s| ("source", s.clone(), sources)).collect();
        if let Poses::Odometry(name) = &self.poses {
            out.push(("poses", name.clone(), &[Gives::Estimate]));
        }
        out
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(OccupancyGrid::new(engine, self.clone())?))
    }
}
