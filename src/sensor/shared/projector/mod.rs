//! What the structured-light camera and the light striper share (and a stereo pair can reuse):
//! a camera whose surfaces are lit by a projector, seen through glass. The sensor's own pass
//! makes the camera rays; [`ProjectorCasts::run`] then casts them layer by layer, continuing
//! through transmissive surfaces (a material with `transmission` > 0) for up to `layers`
//! surfaces, and casts the path from the surface each ends on toward the projector the same
//! way. Passes in `src/sensor/shared/projector/projector.wgsl` (`rangesim.projector.*`, twin
//! `src/sensor/shared/projector/twin.rs`).
//!
//! Per pixel the products are the first opaque surface (`surface`, a [`GpuHit`] with t from
//! the camera ray's origin; on the last layer any surface counts as opaque; a miss when the
//! path leaves the scene) and `throughput` (`vec2<f32>`): x the product of the transmissions T
//! the camera path passed, y that of the path from the surface to the projector, 0 when
//! something opaque is in the way or there is no surface. A pane passed both ways attenuates
//! the projector's light by T² = x·y. The panes' own reflections are not modelled here.
//!
//! Bindings a sensor's shader declares to use them (as [`ProjectorCasts::bind`] binds them):
//! 0 its uniform, 1 `rays: array<Ray>` (read_write: its `make_rays` writes them; after the
//! casts their origin and direction are as made, `tmin`/`tmax` are the casts'),
//! 2 `surface: array<Hit>` (read), 3 the scene's `materials` (read), 4 `throughput:
//! array<vec2<f32>>` (read), then the sensor's own.

pub mod layout;
pub mod twin;

use glam::Vec3;

pub use layout::{PATTERN, SHADOW};

use crate::cpu::rng::{rng_key, rng_uniform};
use crate::engine::Binding;
use crate::engine::{BindLayout, Buffer, Engine, Group, Pass};
use crate::error::{Error, Result};
use crate::layout::{GpuHit, GpuRay};
use crate::rays::{Layout, Query};
use crate::sensor::plugin::FrameCtx;
use crate::sensor::shared::projector::layout::GpuProjectorParams;

/// Surfaces a path may meet: 1 (stops at the first, glass included) to this.
pub const MAX_LAYERS: u32 = 3;

/// Camera rays, the surfaces they end on and the throughput of both paths, with the casts'
/// own passes and scratch buffers.
pub struct ProjectorCasts {
    /// Camera rays (binding 1 of the sensor's group).
    pub rays: Buffer,
    /// The surface each camera path ends on (binding 2): [`GpuHit`], t from the ray's origin.
    pub surface: Buffer,
    /// Transmission along the camera path (x) and toward the projector (y) (binding 4).
    pub throughput: Buffer,
    hits: Buffer,
    shadows: Buffer,
    shadow_hits: Buffer,
    params: Buffer,
    layout: BindLayout,
    passes: [Pass; 3],
    pixels: u32,
    width: u32,
    layers: u32,
}

impl ProjectorCasts {
    /// Buffers and passes for a `width` × `height` camera whose paths meet up to `layers`
    /// surfaces (1..=[`MAX_LAYERS`], checked by the sensors' configs); fails when the buffers do
    /// not fit one binding.
    pub fn new(engine: Engine, label: &str, width: u32, height: u32, layers: u32) -> Result<ProjectorCasts> {
        let n = width as u64 * height as u64;
        let (ray, hit) = (std::mem::size_of::<GpuRay>() as u64, std::mem::size_of::<GpuHit>() as u64);
        if n * ray.max(hit) > engine.max_binding_bytes() {
            return Err(Error::Limit(format!("{width}×{height} rays do not fit one binding of {}", engine.adapter())));
        }
        use Binding::*;
        let layout = engine
            .layout("rangesim.projector", &[Uniform, ReadWrite, Read, Read, ReadWrite, ReadWrite, ReadWrite, Read]);
        let module = engine.shader(&layout::SHADER);
        let p = |label: &'static str, entry: &str, cpu| engine.pass(label, &module, entry, &layout, cpu);
        Ok(ProjectorCasts {
            rays: engine.storage(&format!("{label}.rays"), n * ray),
            surface: engine.storage(&format!("{label}.surface"), n * hit),
            throughput: engine.storage(&format!("{label}.throughput"), n * 8),
            hits: engine.storage(&format!("{label}.hits"), n * hit),
            shadows: engine.storage(&format!("{label}.shadows"), n * ray),
            shadow_hits: engine.storage(&format!("{label}.shadow_hits"), n * hit),
            params: engine.uniform(&format!("{label}.projector"), std::mem::size_of::<GpuProjectorParams>() as u64),
            passes: [
                p("rangesim.projector.camera_layer", "camera_layer", twin::camera_layer),
                p("rangesim.projector.shadow_rays", "shadow_rays", twin::shadow_rays),
                p("rangesim.projector.shadow_layer", "shadow_layer", twin::shadow_layer),
            ],
            layout,
            pixels: n as u32,
            width,
            layers: layers.clamp(1, MAX_LAYERS),
        })
    }

    /// The pass group of a projector sensor: `params` at binding 0, the camera rays at 1, the
    /// surfaces at 2, the scene's materials at 3, the throughput at 4, then `rest`.
    pub fn bind<'b>(
        &'b self,
        ctx: &FrameCtx<'b>,
        label: &str,
        layout: &'b BindLayout,
        params: &'b Buffer,
        rest: &[&'b Buffer],
    ) -> Group<'b> {
        let mut buffers = vec![params, &self.rays, &self.surface, &ctx.scene.materials, &self.throughput];
        buffers.extend_from_slice(rest);
        ctx.engine.bind(label, layout, &buffers)
    }

    /// Makes the camera rays (`rays_pass` over `bind`, one invocation per pixel) and casts
    /// them layer by layer into `surface` and `throughput.x`; then, with a `projector` (world,
    /// m), the paths from the surfaces toward it into `throughput.y`. Without one (a passive
    /// camera) `throughput.y` is 1 wherever there is a surface.
    pub fn run(&self, ctx: &FrameCtx, bind: &Group, rays_pass: &Pass, projector: Option<Vec3>) -> Result<()> {
        let engine = ctx.engine;
        let n = self.pixels;
        let [camera_layer, shadow_rays, shadow_layer] = &self.passes;
        let towards = projector.unwrap_or(Vec3::ZERO);
        let write = |layer: u32| {
            let p = GpuProjectorParams {
                projector: [towards.x, towards.y, towards.z, 0.0],
                pixels: n,
                layer,
                layers: self.layers,
                _pad: 0,
            };
            engine.write(&self.params, 0, bytemuck::bytes_of(&p));
        };
        let group = engine.bind(
            "rangesim.projector",
            &self.layout,
            &[
                &self.params,
                &self.rays,
                &self.hits,
                &ctx.scene.materials,
                &self.surface,
                &self.throughput,
                &self.shadows,
                &self.shadow_hits,
            ],
        );
        engine.dispatch(rays_pass, bind, n)?;
        for layer in 0..self.layers {
            write(layer);
            if layer == 0 {
                engine.cast(ctx.caster, &self.rays, &self.hits, n, Query::Closest, Layout::image(self.width))?;
            } else {
                // Only the rays that passed a transmissive surface continue.
                engine.cast_live(ctx.caster, &self.rays, &self.hits, n, Query::Closest)?;
            }
            engine.dispatch(camera_layer, &group, n)?;
        }
        if projector.is_none() {
            return Ok(());
        }
        engine.dispatch(shadow_rays, &group, n)?;
        for layer in 0..self.layers {
            write(layer);
            // On the last layer only whether something is in the way counts.
            let query = if layer + 1 == self.layers { Query::Any } else { Query::Closest };
            if layer == 0 {
                engine.cast(ctx.caster, &self.shadows, &self.shadow_hits, n, query, Layout::image(self.width))?;
            } else {
                engine.cast_live(ctx.caster, &self.shadows, &self.shadow_hits, n, query)?;
            }
            engine.dispatch(shadow_layer, &group, n)?;
        }
        Ok(())
    }
}

/// A projected dot pattern of `width` × `height` projector pixels (row-major): `density` dots
/// per pixel at seeded uniform positions, each a Gaussian of FWHM `dot_size_px`, clamped to 1.
pub fn dot_pattern(width: u32, height: u32, density: f64, dot_size_px: f64, seed: u32, sensor: u32) -> Vec<f32> {
    let (w, h) = (width as usize, height as usize);
    let mut p = vec![0f32; w * h];
    let dots = (density * (w * h) as f64).round() as u32;
    let key = rng_key(seed, 0, sensor, 0x5eed);
    let sigma = dot_size_px / 2.3548;
    let reach = (3.0 * sigma).ceil() as i64;
    for k in 0..dots {
        let x = rng_uniform(key, 2 * k) as f64 * w as f64;
        let y = rng_uniform(key, 2 * k + 1) as f64 * h as f64;
        for py in (y as i64 - reach).max(0)..=(y as i64 + reach).min(h as i64 - 1) {
            for px in (x as i64 - reach).max(0)..=(x as i64 + reach).min(w as i64 - 1) {
                let dx = px as f64 + 0.5 - x;
                let dy = py as f64 + 0.5 - y;
                let v = (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp();
                let cell = &mut p[py as usize * w + px as usize];
                *cell = (*cell + v as f32).min(1.0);
            }
        }
    }
    p
}
