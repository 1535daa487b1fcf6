//! The occupancy grid's configuration: its keys and their checks.

use super::model::logit;
use crate::error::Result;
use crate::keys::table::{above, at_least, between, finite, key_table, num, numbers, numbers_above, Allowed};
use crate::keys::Ctx;

key_table! {
    /// The occupancy grid's keys (`kind = "occupancy_grid"`).
    pub struct OccupancyGridKeys("occupancy_grid") {
        source: toml::Value, "–", "required",
            Allowed::AnyOf(&[Allowed::Text("a sensor's name"), Allowed::Names("sensors' names")]),
            "the range sensors whose readings it fuses (`sonar`, `lidar`, `ir_proximity`, or a depth camera: `structured_light`, `tof`, `stereo`), listed before it in the rig";
        model: String, "–", "`murphy` when every source has a cone (sonar, IR), else `log_odds`",
            Allowed::Choice(&["murphy", "log_odds"]),
            "`murphy`: Murphy's sonar model with Bayes' rule; `log_odds`: the beam model in log-odds (OctoMap's)";
        poses: String, "–", "`truth`", Allowed::Text("`truth` or `odometry:<name>` (an odometry listed before it)"),
            "the rig poses that place the readings: the true ones, or an odometry's estimate (its drift shows in the map)";
        resolution_m: f64, "m", "0.05", above(0.0, 10.0), "cell side";
        z_min_m: f64, "m", "0.05", finite(), "lower edge of the height band, rig frame: beams and hits outside it are cut off";
        z_max_m: f64, "m", "2", finite(), "upper edge of the band; > `z_min_m`";
        size_m: [f64; 2], "m", "the scene's bounds in the band", numbers_above(0.0, 1e5, 2, 2),
            "the grid's extent along x and y (with `origin`)";
        origin: [f64; 2], "m", "the scene's bounds' corner", numbers(-1e7, 1e7, 2, 2),
            "world x, y of the grid's lower-left corner (with `size_m`)";
        tolerance_m: f64, "m", "the source's range resolution (at least one cell)", above(0.0, 10.0),
            "half-width of a cone's region I about its reading";
        max_occupied: f64, "–", "0.98", between(0.5, 1.0), "Murphy's Max_occupied: the most certain region I gets";
        prior_occupied: f64, "–", "0.5", between(0.0, 1.0), "P(occupied) of a cell before any reading";
        l_occupied: f64, "–", "0.847 (logit 0.7, OctoMap's hit)", above(0.0, 20.0), "log-odds of a cell a beam ends in";
        l_free: f64, "–", "−0.405 (logit 0.4, OctoMap's miss)", below_zero(), "log-odds of a cell a beam passes";
        l_min: f64, "–", "−1.992 (logit 0.12, OctoMap's clamping)", num(-20.0, 0.0), "least log-odds a cell keeps";
        l_max: f64, "–", "3.476 (logit 0.97, OctoMap's clamping)", num(0.0, 20.0), "greatest log-odds a cell keeps";
        clear_range_m: f64, "m", "the source's max range", at_least(0.0),
            "how far a beam without a return clears (0: not at all)";
    }
}

const fn below_zero() -> Allowed {
    Allowed::Number { lo: -20.0, hi: 0.0, lo_open: false, hi_open: true }
}

/// Where the readings are placed from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Poses {
    /// The true rig pose.
    Truth,
    /// The estimate of the odometry of this name.
    Odometry(String),
}

/// The inverse sensor model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// Murphy's sonar model with Bayes' rule.
    Murphy,
    /// The log-odds beam model.
    LogOdds,
}

/// Validated occupancy-grid parameters (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGridConfig {
    /// The sources' names.
    pub sources: Vec<String>,
    /// The model given (`None`: chosen from the sources when the run starts).
    pub model: Option<Model>,
    /// Where the readings are placed from.
    pub poses: Poses,
    /// Cell side, m.
    pub resolution_m: f64,
    /// The height band in the rig frame, m.
    pub band_m: [f64; 2],
    /// The extent and corner, m (none: the scene's bounds in the band).
    pub area: Option<([f64; 2], [f64; 2])>,
    /// Region I's half-width, m (none: the source's range resolution, at least one cell).
    pub tolerance_m: Option<f64>,
    /// Murphy's Max_occupied.
    pub max_occupied: f64,
    /// Prior P(occupied).
    pub prior_occupied: f64,
    /// Log-odds of a hit, a miss, and the clamping.
    pub l_occupied: f64,
    /// See `l_occupied`.
    pub l_free: f64,
    /// See `l_occupied`.
    pub l_min: f64,
    /// See `l_occupied`.
    pub l_max: f64,
    /// How far a beam without a return clears, m (none: the source's max range).
    pub clear_range_m: Option<f64>,
}

impl Default for OccupancyGridConfig {
    fn default() -> Self {
        OccupancyGridConfig {
            sources: Vec::new(),
            model: None,
            poses: Poses::Truth,
            resolution_m: 0.05,
            band_m: [0.05, 2.0],
            area: None,
            tolerance_m: None,
            max_occupied: 0.98,
            prior_occupied: 0.5,
            l_occupied: logit(0.7),
            l_free: logit(0.4),
            l_min: logit(0.12),
            l_max: logit(0.97),
            clear_range_m: None,
        }
    }
}

impl OccupancyGridConfig {
    /// Parses and validates the keys of a `[[sensor]]` table.
    pub fn parse(table: toml::Table, ctx: &Ctx) -> Result<OccupancyGridConfig> {
        let k = OccupancyGridKeys::read(table, ctx)?;
        let d = OccupancyGridConfig::default();
        let sources = match k.source {
            Some(toml::Value::String(s)) => vec![s],
            Some(toml::Value::Array(a)) if !a.is_empty() => a
                .into_iter()
                .map(|v| match v {
                    toml::Value::String(s) => Ok(s),
                    _ => Err(ctx.err("source", "must be a sensor's name or a list of them")),
                })
                .collect::<Result<_>>()?,
            Some(_) => return Err(ctx.err("source", "must be a sensor's name or a non-empty list of them")),
            None => return Err(ctx.err("source", "missing: name the range sensor(s) whose readings the grid fuses")),
        };
        let poses = match k.poses.as_deref() {
            None | Some("truth") => Poses::Truth,
            Some(p) => match p.strip_prefix("odometry:") {
                Some(name) if !name.is_empty() => Poses::Odometry(name.to_string()),
                _ => return Err(ctx.err("poses", format!("{p:?}: expected `truth` or `odometry:<name>`"))),
            },
        };
        let band_m = [k.z_min_m.unwrap_or(d.band_m[0]), k.z_max_m.unwrap_or(d.band_m[1])];
        if band_m[1] <= band_m[0] {
            return Err(ctx.err("z_max_m", format!("{} m must be above z_min_m ({} m)", band_m[1], band_m[0])));
        }
        let area = match (k.size_m, k.origin) {
            (Some(size), Some(origin)) => Some((size, origin)),
            (None, None) => None,
            (Some(_), None) => {
                return Err(ctx.err("origin", "missing: `size_m` needs `origin` (the lower-left corner)"))
            }
            (None, Some(_)) => return Err(ctx.err("size_m", "missing: `origin` needs `size_m` (the extent)")),
        };
        let resolution_m = k.resolution_m.unwrap_or(d.resolution_m);
        if let Some((size, _)) = area {
            let cells = (size[0] / resolution_m).ceil() * (size[1] / resolution_m).ceil();
            if cells > super::grid::MAX_CELLS as f64 {
                return Err(ctx.err(
                    "size_m",
                    format!(
                        "{} × {} m at {resolution_m} m is {cells} cells: at most {} (2^26); coarsen resolution_m",
                        size[0],
                        size[1],
                        super::grid::MAX_CELLS
                    ),
                ));
            }
        }
        let model = k.model.as_deref().map(|m| if m == "murphy" { Model::Murphy } else { Model::LogOdds });
        let c = OccupancyGridConfig {
            sources,
            model,
            poses,
            resolution_m,
            band_m,
            area,
            tolerance_m: k.tolerance_m,
            max_occupied: k.max_occupied.unwrap_or(d.max_occupied),
            prior_occupied: k.prior_occupied.unwrap_or(d.prior_occupied),
            l_occupied: k.l_occupied.unwrap_or(d.l_occupied),
            l_free: k.l_free.unwrap_or(d.l_free),
            l_min: k.l_min.unwrap_or(d.l_min),
            l_max: k.l_max.unwrap_or(d.l_max),
            clear_range_m: k.clear_range_m,
        };
        let l_prior = logit(c.prior_occupied);
        if l_prior < c.l_min || l_prior > c.l_max {
            return Err(ctx.err(
                "prior_occupied",
                format!("its log-odds {l_prior:.3} must lie within l_min ({}) to l_max ({})", c.l_min, c.l_max),
            ));
        }
        Ok(c)
    }

    /// The keys as the scene file writes them.
    pub fn keys(&self) -> OccupancyGridKeys {
        OccupancyGridKeys {
            source: Some(toml::Value::Array(self.sources.iter().cloned().map(toml::Value::String).collect())),
            model: self.model.map(|m| if m == Model::Murphy { "murphy".into() } else { "log_odds".into() }),
            poses: Some(match &self.poses {
                Poses::Truth => "truth".into(),
                Poses::Odometry(n) => format!("odometry:{n}"),
            }),
            resolution_m: Some(self.resolution_m),
            z_min_m: Some(self.band_m[0]),
            z_max_m: Some(self.band_m[1]),
            size_m: self.area.map(|a| a.0),
            origin: self.area.map(|a| a.1),
            tolerance_m: self.tolerance_m,
            max_occupied: Some(self.max_occupied),
            prior_occupied: Some(self.prior_occupied),
            l_occupied: Some(self.l_occupied),
            l_free: Some(self.l_free),
            l_min: Some(self.l_min),
            l_max: Some(self.l_max),
            clear_range_m: self.clear_range_m,
        }
    }
}
