//! The IR proximity sensor's passes (WGSL or their twins) and per-frame measurement: the
//! transducers placed at the poses of their last completed measurements, the emitter cones and
//! visibility rays cast, the readings turned into distances, and the files and messages.

use glam::DVec3;

use super::casts::ReceiverCasts;
use super::config::{fold_seed, IrProximityConfig, IrProximityKeys};
use super::curve::Curve;
use super::layout::{GpuIrParams, GpuIrReading, GpuIrTransducer};
use super::twin;
use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Pass};
use crate::error::Result;
use crate::pose::Pose;
use crate::product::table::{Column, Table};
use crate::product::topic::{Radiation, RangeSpec};
use crate::product::{Product, Topic};
use crate::sensor::plugin::{BeamReading, Capture, FrameCtx, Gives, Readings, Sensor, SensorConfig};
use crate::sensor::shared::truth::Truth;

/// One transducer's reading of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Output voltage, V.
    pub voltage_v: f64,
    /// The distance a user computes from the voltage, m (+inf: out of range or no reading).
    pub distance_m: f64,
    /// The depth the PSD triangulated, m (NaN: no reading).
    pub depth_m: f64,
    /// True depth along the beam axis from the emitter, m (+inf: nothing on the axis).
    pub true_depth_m: f64,
    /// Received power relative to the reference card.
    pub signal: f64,
    /// When the reported measurement completed, s.
    pub measured_at_s: f64,
    /// The transducer's world pose during that measurement (at its middle).
    pub pose: Pose,
    /// Class of the surface on the beam axis (0: unlabeled or none).
    pub class: u16,
    /// Instance of that surface (1 + its scene entry's index; 0: none).
    pub instance: u16,
}

/// An IR proximity sensor with its passes and buffers.
pub struct IrProximity {
    cfg: IrProximityConfig,
    curve: Curve,
    layout: BindLayout,
    passes: [Pass; 3],
    params: Buffer,
    casts: ReceiverCasts,
    transducers: Buffer,
    curve_buf: Buffer,
    readings: Buffer,
}

impl IrProximity {
    /// Builds the passes and buffers.
    pub fn new(engine: Engine, cfg: IrProximityConfig) -> Result<IrProximity> {
        let n = cfg.transducers.count();
        use Binding::*;
        let layout = engine
            .layout("rangesim.ir_proximity", &[Uniform, ReadWrite, Read, Read, ReadWrite, Read, Read, Read, ReadWrite]);
        let module = engine.shader(&super::layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        let curve = cfg.curve();
        let points: Vec<[f32; 2]> = curve.points.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
        Ok(IrProximity {
            passes: [
                p("rangesim.ir_proximity.rays", "make_rays", twin::make_rays),
                p("rangesim.ir_proximity.shadow_rays", "make_shadow_rays", twin::make_shadow_rays),
                p("rangesim.ir_proximity.measure", "measure", twin::measure),
            ],
            layout,
            params: engine.uniform("rangesim.ir_proximity.params", std::mem::size_of::<GpuIrParams>() as u64),
            casts: ReceiverCasts::new(engine, "rangesim.ir_proximity", cfg.rays, n)?,
            transducers: engine
                .storage("rangesim.ir_proximity.transducers", n as u64 * std::mem::size_of::<GpuIrTransducer>() as u64),
            curve_buf: engine.storage_init("rangesim.ir_proximity.curve", bytemuck::cast_slice(&points)),
            readings: engine
                .storage("rangesim.ir_proximity.readings", n as u64 * std::mem::size_of::<GpuIrReading>() as u64),
            curve,
            cfg,
        })
    }

    fn params(&self, ctx: &FrameCtx) -> GpuIrParams {
        let c = &self.cfg;
        GpuIrParams {
            transducers: c.transducers.count(),
            rays: c.rays,
            seed: fold_seed(ctx.seed),
            frame: ctx.frame,
            sensor: ctx.sensor_index,
            curve_len: self.curve.points.len() as u32,
            tan_half: c.beam_half_angle_deg.to_radians().tan() as f32,
            inv_rays: 1.0 / c.rays as f32,
            p_ref: c.p_ref() as f32,
            min_signal: c.min_signal as f32,
            noise_v: c.noise_v as f32,
            no_return_v: c.no_return_v as f32,
        }
    }

    /// Each transducer's last completed measurement (s) and its world pose at the middle of it.
    fn measurement_poses(&self, ctx: &FrameCtx) -> Vec<(f64, Pose)> {
        let c = &self.cfg;
        c.transducers
            .local_poses()
            .iter()
            .enumerate()
            .map(|(j, local)| {
                let t = c.measured_at(c.phase(ctx.seed, ctx.sensor_index, j as u32), ctx.time_s);
                let rig = ctx.trajectory.pose_at(t - c.period_s / 2.0);
                (t, rig.compose(&ctx.mount).compose(local))
            })
            .collect()
    }

    /// Measures once: every transducer's last completed reading at the frame time.
    pub fn measure(&self, ctx: &FrameCtx) -> Result<Vec<Reading>> {
        let engine = ctx.engine;
        let n = self.cfg.transducers.count();
        let poses = self.measurement_poses(ctx);
        let half = self.cfg.baseline_m / 2.0;
        let table: Vec<GpuIrTransducer> = poses
            .iter()
            .map(|(_, p)| {
                let v = |d: DVec3| {
                    let w = p.rotation * d;
                    [w.x as f32, w.y as f32, w.z as f32, 0.0]
                };
                let at = |y: f64| {
                    let w = p.transform_point(DVec3::new(0.0, y, 0.0));
                    [w.x as f32, w.y as f32, w.z as f32, 0.0]
                };
                GpuIrTransducer {
                    emitter: at(-half),
                    receiver: at(half),
                    axis: v(DVec3::X),
                    side: v(DVec3::Y),
                    up: v(DVec3::Z),
                }
            })
            .collect();
        engine.write(&self.transducers, 0, bytemuck::cast_slice(&table));
        engine.write(&self.params, 0, bytemuck::bytes_of(&self.params(ctx)));
        let bind = self.casts.bind(
            ctx,
            "rangesim.ir_proximity",
            &self.layout,
            &self.params,
            &[&self.transducers, &self.curve_buf, &self.readings],
        );
        let [rays, shadow_rays, measure] = &self.passes;
        self.casts.run(ctx, &bind, rays, shadow_rays)?;
        engine.dispatch(measure, &bind, n)?;
        let out: Vec<GpuIrReading> = engine.read_vec(&self.readings, n as usize)?;
        let truth = Truth::of(ctx);
        Ok(out
            .iter()
            .zip(poses)
            .map(|(r, (t, pose))| {
                let (class, instance) = truth.label(r.prim);
                Reading {
                    voltage_v: r.voltage as f64,
                    distance_m: self.curve.distance(r.voltage as f64, self.cfg.max_range_m),
                    depth_m: r.depth as f64,
                    true_depth_m: r.true_depth as f64,
                    signal: r.signal as f64,
                    measured_at_s: t,
                    pose,
                    class,
                    instance,
                }
            })
            .collect())
    }
}

/// `readings.csv`: one row per transducer, `inf` for no distance (or nothing on the axis).
fn readings_table(readings: &[Reading]) -> Table {
    let column = |name, decimals, f: fn(&Reading) -> f64| Column::fixed(name, decimals, readings.iter().map(f));
    Table::csv(vec![
        Column::int("index", 0..readings.len() as i64),
        column("voltage_v", 4, |r| r.voltage_v),
        column("distance_m", 4, |r| r.distance_m),
        column("true_depth_m", 4, |r| r.true_depth_m),
        column("signal", 6, |r| r.signal),
        column("measured_at_s", 6, |r| r.measured_at_s),
        Column::int("class", readings.iter().map(|r| r.class as i64)),
        Column::int("instance", readings.iter().map(|r| r.instance as i64)),
    ])
}

/// `readings.json`: the readings (null for inf) and the parameters a reader needs.
fn readings_json(cfg: &IrProximityConfig, readings: &[Reading]) -> serde_json::Value {
    let num = |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
    let items: Vec<_> = readings
        .iter()
        .enumerate()
        .map(|(i, r)| {
            serde_json::json!({
                "index": i, "voltage_v": r.voltage_v, "distance_m": num(r.distance_m),
                "true_depth_m": num(r.true_depth_m), "signal": r.signal, "measured_at_s": r.measured_at_s,
                "class": r.class, "instance": r.instance,
            })
        })
        .collect();
    serde_json::json!({
        "preset": cfg.preset, "min_range_m": cfg.min_range_m, "max_range_m": cfg.max_range_m,
        "baseline_m": cfg.baseline_m, "beam_half_angle_deg": cfg.beam_half_angle_deg,
        "period_s": cfg.period_s, "no_return_v": cfg.no_return_v, "curve_m_v": cfg.curve().points,
        "no_reading": "null distance (out of range or no reading: the output is no_return_v)",
        "transducers": items,
    })
}

impl Sensor for IrProximity {
    fn capture(&mut self, ctx: &FrameCtx) -> Result<Capture> {
        let readings = self.measure(ctx)?;
        let mut topics = Vec::new();
        if ctx.bag {
            let spec = RangeSpec {
                radiation: Radiation::Infrared,
                field_of_view_rad: 2.0 * self.cfg.beam_half_angle_deg.to_radians(),
                min_range_m: self.cfg.min_range_m,
                max_range_m: self.cfg.max_range_m,
            };
            let readings = readings.iter().map(|r| (ctx.time_s, r.distance_m)).collect();
            topics.push(Topic::Ranges { topic: "range", spec, readings });
        }
        let products = vec![
            Product::Table { kind: "readings".into(), table: readings_table(&readings) },
            Product::Json { kind: "readings".into(), value: readings_json(&self.cfg, &readings) },
        ];
        // The distances a user computes, along each transducer's axis from its emitter.
        let half = self.cfg.baseline_m / 2.0;
        let beams = self.cfg.transducers.local_poses().into_iter().zip(&readings).map(|(t, r)| BeamReading {
            origin: t.transform_point(DVec3::new(0.0, -half, 0.0)),
            axis: t.rotation * DVec3::X,
            range_m: r.distance_m,
        });
        let given = ctx.give.then(|| Readings {
            half_angle_rad: self.cfg.beam_half_angle_deg.to_radians(),
            max_range_m: self.cfg.max_range_m,
            resolution_m: 0.0,
            beams: beams.collect(),
        });
        Ok(Capture { products, topics, readings: given, estimate: None })
    }
}

impl SensorConfig for IrProximityConfig {
    fn kind(&self) -> &'static str {
        "ir_proximity"
    }

    fn gives(&self) -> Gives {
        Gives::Cones
    }

    fn keys(&self) -> serde_json::Map<String, serde_json::Value> {
        IrProximityKeys {
            preset: Some(self.preset.clone()),
            baseline_m: Some(self.baseline_m),
            beam_half_angle_deg: Some(self.beam_half_angle_deg),
            rays: Some(self.rays),
            min_range_m: Some(self.min_range_m),
            max_range_m: Some(self.max_range_m),
            curve: Some(self.curve_m_v.clone()),
            fold_back_v: Some(self.fold_back_v),
            no_return_v: Some(self.no_return_v),
            noise_v: Some(self.noise_v),
            min_signal: Some(self.min_signal),
            period_s: Some(self.period_s),
            phase_s: self.phase_s,
            transducers: self.transducers.keys(),
        }
        .to_json()
    }

    fn derived(&self) -> serde_json::Value {
        serde_json::json!({
            "curve_m_v": self.curve().points, "transducers": self.transducers.count(),
            "phase": if self.phase_s.is_some() { "phase_s" } else { "from the seed" },
        })
    }

    fn outputs(&self) -> Vec<String> {
        ["readings.csv", "readings.json"].iter().map(|s| s.to_string()).collect()
    }

    fn frames(&self, name: &str) -> Vec<(String, Pose)> {
        self.transducers.frames(name)
    }

    fn build(&self, engine: Engine) -> Result<Box<dyn Sensor>> {
        Ok(Box::new(IrProximity::new(engine, self.clone())?))
    }
}
