//! One orchestration, two engines. A sensor writes its frame once, as the passes it runs:
//! buffers, bind groups, dispatches of named passes, casts and read-backs. The engine decides
//! where they run:
//!
//! - [`Engine::Gpu`] dispatches each pass's WGSL entry point on the wgpu device, and the
//!   buffers live in device memory;
//! - [`Engine::Host`] calls each pass's Rust twin ([`CpuShader`], each sensor folder's `twin.rs`)
//!   on host buffers, and casts them with the native CPU backend: no device is needed at all;
//! - [`Engine::Checked`] runs on the device and, for every dispatch, also runs the twin on
//!   host copies of the same inputs and records where the two disagree ([`TwinCheck`]): the
//!   test that pins each twin to its shader.
//!
//! A pass has one name for both: its pipeline label (`rangesim.camera.rays`), its WGSL entry
//! point (`make_rays`) and its twin (`sensor::camera::twin::make_rays`).

mod check;
mod pass;

use std::sync::{Arc, Mutex};

use bytemuck::Zeroable;

/// The binding kinds of a pass's group, as its twin sees them.
pub use crate::gpu::context::Binding;
/// A pass's WGSL: its shader's source and the files it includes.
pub use crate::gpu::shaders as wgsl;
pub use check::{PassDiff, TwinCheck};
use pass::{gpu_group, run_twin, whole, BufImp};
pub use pass::{BindLayout, Buffer, CpuBinding, CpuShader, Group, Pass, Shader};

use crate::cast::{Caster, When};
use crate::error::{Error, Result};

use crate::gpu::shaders::ShaderSource;
use crate::gpu::Gpu;
use crate::layout::{GpuHit, GpuMaterial, GpuRay, GpuTexture, TEXTURE_IMAGE, TEXTURE_NOISE};
use crate::rays::{Layout, Query};
use crate::scene::{LumaTexture, Scene, SurfaceTexture};

/// Most bytes one host binding may hold (bounds what one pass allocates).
pub const HOST_BINDING_BYTES: u64 = 1 << 30;

/// Where a frame's passes run.
#[derive(Clone, Copy)]
pub enum Engine<'g> {
    /// WGSL on the device.
    Gpu(&'g Gpu),
    /// Rust twins on host memory.
    Host,
    /// WGSL on the device, each dispatch checked against its twin.
    Checked(&'g Gpu, &'g TwinCheck),
}

impl<'g> Engine<'g> {
    /// The engine for a run on `gpu`, or on the host without one.
    pub fn new(gpu: Option<&'g Gpu>) -> Engine<'g> {
        gpu.map_or(Engine::Host, Engine::Gpu)
    }

    /// The device, on the device engines.
    pub fn gpu(&self) -> Option<&'g Gpu> {
        match *self {
            Engine::Gpu(g) | Engine::Checked(g, _) => Some(g),
            Engine::Host => None,
        }
    }

    /// `"gpu"` (WGSL passes) or `"cpu"` (native twins).
    pub fn name(&self) -> &'static str {
        match self {
            Engine::Host => "cpu",
            _ => "gpu",
        }
    }

    /// Most bytes one binding may span.
    pub fn max_binding_bytes(&self) -> u64 {
        self.gpu().map_or(HOST_BINDING_BYTES, Gpu::max_binding_bytes)
    }

    /// The name of the device, or of the native path.
    pub fn adapter(&self) -> String {
        self.gpu().map_or_else(|| "none (native CPU passes)".to_string(), |g| g.info.name.clone())
    }

    /// A zeroed storage buffer of `size` bytes.
    pub fn storage(&self, label: &str, size: u64) -> Buffer {
        match self.gpu() {
            Some(g) => Buffer { label: label.into(), size, imp: BufImp::Gpu(g.storage(label, size)) },
            None => Self::host_buffer(label, size),
        }
    }

    /// A storage buffer holding `data`.
    pub fn storage_init(&self, label: &str, data: &[u8]) -> Buffer {
        match self.gpu() {
            Some(g) => Buffer {
                label: label.into(),
                size: data.len() as u64,
                imp: BufImp::Gpu(g.storage_init(label, data, wgpu::BufferUsages::COPY_SRC)),
            },
            None => {
                let b = Self::host_buffer(label, data.len() as u64);
                bytemuck::cast_slice_mut::<u32, u8>(&mut b.host())[..data.len()].copy_from_slice(data);
                b
            }
        }
    }

    /// As [`Engine::storage_init`] from words: on the host they become the buffer, not a copy.
    pub fn storage_words(&self, label: &str, mut words: Vec<u32>) -> Buffer {
        if self.gpu().is_some() {
            return self.storage_init(label, bytemuck::cast_slice(&words));
        }
        let size = 4 * words.len() as u64;
        words.resize(words.len().max(4), 0);
        Buffer { label: label.into(), size, imp: BufImp::Host(Mutex::new(words)) }
    }

    /// A uniform buffer of `size` bytes.
    pub fn uniform(&self, label: &str, size: u64) -> Buffer {
        match self.gpu() {
            Some(g) => Buffer { label: label.into(), size, imp: BufImp::Gpu(g.uniform(label, size)) },
            None => Self::host_buffer(label, size),
        }
    }

    fn host_buffer(label: &str, size: u64) -> Buffer {
        let words = size.div_ceil(4).max(4) as usize;
        Buffer { label: label.into(), size, imp: BufImp::Host(Mutex::new(vec![0; words])) }
    }

    /// Writes `data` into `buf` at byte `offset` (ordered before later dispatches).
    pub fn write(&self, buf: &Buffer, offset: u64, data: &[u8]) {
        match &buf.imp {
            BufImp::Gpu(b) => self.gpu().expect("device buffer on a device engine").queue.write_buffer(b, offset, data),
            BufImp::Host(_) => {
                let mut words = buf.host();
                let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut words);
                bytes[offset as usize..offset as usize + data.len()].copy_from_slice(data);
            }
        }
    }

    /// The shader file `name` (composed with its shared includes), compiled on the device.
    pub fn shader(&self, source: &ShaderSource) -> Shader {
        Shader(self.gpu().map(|g| g.shader(source)))
    }

    /// A bind-group layout: `kinds[i]` is binding i.
    pub fn layout(&self, label: &str, kinds: &[Binding]) -> BindLayout {
        BindLayout { kinds: kinds.to_vec(), gpu: self.gpu().map(|g| g.layout(label, kinds)) }
    }

    /// The pass `label`: entry point `entry` of `shader` on the device, `cpu` on the host.
    pub fn pass(&self, label: &'static str, shader: &Shader, entry: &str, layout: &BindLayout, cpu: CpuShader) -> Pass {
        let gpu = match (self.gpu(), &shader.0, &layout.gpu) {
            (Some(g), Some(module), Some(l)) => Some(g.pipeline(label, module, entry, l)),
            _ => None,
        };
        Pass { label, cpu, gpu }
    }

    /// Binds `buffers[i]` at binding i of `layout`.
    pub fn bind<'b>(&self, label: &str, layout: &'b BindLayout, buffers: &[&'b Buffer]) -> Group<'b> {
        let gpu = match (self.gpu(), &layout.gpu) {
            (Some(g), Some(l)) => {
                let res: Vec<_> = buffers.iter().map(|b| b.device().as_entire_binding()).collect();
                Some(g.bind(label, l, &res))
            }
            _ => None,
        };
        Group { buffers: buffers.to_vec(), kinds: &layout.kinds, gpu }
    }

    /// Runs `n` invocations of `pass` over `group`.
    pub fn dispatch(&self, pass: &Pass, group: &Group, n: u32) -> Result<()> {
        match *self {
            Engine::Gpu(g) => {
                g.dispatch(pass.label, pass.gpu.as_ref().expect("pipeline on a device engine"), gpu_group(group), n);
                Ok(())
            }
            Engine::Host => {
                let _span = crate::profile::span_with("cpu pass", || pass.label.trim_start_matches("rangesim.").into());
                host_dispatch(pass, group, n)
            }
            Engine::Checked(g, check) => check.dispatch(g, pass, group, n),
        }
    }

    /// Casts `count` rays of `rays` into `hits` on `caster`.
    pub fn cast(
        &self,
        caster: &Caster,
        rays: &Buffer,
        hits: &Buffer,
        count: u32,
        query: Query,
        layout: Layout,
    ) -> Result<()> {
        self.cast_at(caster, rays, hits, count, query, layout, When::START)
    }

    /// As [`Engine::cast`], each ray at its time (`when.times`: a buffer of one f32 per ray).
    #[allow(clippy::too_many_arguments)]
    pub fn cast_at(
        &self,
        caster: &Caster,
        rays: &Buffer,
        hits: &Buffer,
        count: u32,
        query: Query,
        layout: Layout,
        when: When<&Buffer>,
    ) -> Result<()> {
        match (&rays.imp, &hits.imp, self.gpu()) {
            (BufImp::Gpu(r), BufImp::Gpu(h), Some(g)) => {
                let times = match when.times.map(|t| &t.imp) {
                    Some(BufImp::Gpu(t)) => Some(t),
                    None => None,
                    Some(BufImp::Host(_)) => return Err(Error::Gpu("a cast mixed device and host buffers".into())),
                };
                caster.cast_device_at(g, r, h, count, query, layout, When { base_s: when.base_s, times })
            }
            (BufImp::Host(_), BufImp::Host(_), _) => with_times(when, count, |when| {
                host_rays_hits(rays, hits, count, |rays, hits| caster.cast_slice(rays, when, query, layout, hits))
            }),
            _ => Err(Error::Gpu("a cast mixed device and host buffers".into())),
        }
    }

    /// As [`Engine::cast`] (linear layout), for rays many of which may be spent (an empty
    /// interval, `tmax ≤ tmin`), whose hits are misses: the device casts them all (a spent ray
    /// leaves at the root); the host casts only the live ones, as a filtered list, and writes
    /// the misses of the others.
    pub fn cast_live(&self, caster: &Caster, rays: &Buffer, hits: &Buffer, count: u32, query: Query) -> Result<()> {
        self.cast_live_at(caster, rays, hits, count, query, When::START)
    }

    /// As [`Engine::cast_live`], for rays in no useful order (bounces and their shadow rays):
    /// the CPU backend reorders them by direction first ([`Layout::Scattered`]).
    pub fn cast_scattered(
        &self,
        caster: &Caster,
        rays: &Buffer,
        hits: &Buffer,
        count: u32,
        query: Query,
    ) -> Result<()> {
        self.cast_live_in(caster, rays, hits, count, query, When::START, Layout::Scattered)
    }

    /// As [`Engine::cast_live`], each ray at its time.
    pub fn cast_live_at(
        &self,
        caster: &Caster,
        rays: &Buffer,
        hits: &Buffer,
        count: u32,
        query: Query,
        when: When<&Buffer>,
    ) -> Result<()> {
        self.cast_live_in(caster, rays, hits, count, query, when, Layout::Linear)
    }

    #[allow(clippy::too_many_arguments)]
    fn cast_live_in(
        &self,
        caster: &Caster,
        rays: &Buffer,
        hits: &Buffer,
        count: u32,
        query: Query,
        when: When<&Buffer>,
        layout: Layout,
    ) -> Result<()> {
        let (BufImp::Host(_), BufImp::Host(_)) = (&rays.imp, &hits.imp) else {
            return self.cast_at(caster, rays, hits, count, query, layout, when);
        };
        with_times(when, count, |when| {
            host_rays_hits(rays, hits, count, |rays, hits| {
                Self::cast_live_slices(caster, rays, hits, query, when, layout)
            })
        })
    }

    /// The host side of [`Engine::cast_live`].
    fn cast_live_slices(
        caster: &Caster,
        rays: &[GpuRay],
        hits: &mut [GpuHit],
        query: Query,
        when: When<&[f32]>,
        layout: Layout,
    ) -> Result<()> {
        use rayon::prelude::*;
        // Its own time is the compaction; the cast inside has its own span.
        let _span = crate::profile::span("cast: live rays");
        let (n, count) = (rays.len(), rays.len() as u32);
        let live: Vec<u32> =
            (0..count).into_par_iter().filter(|&i| rays[i as usize].tmax > rays[i as usize].tmin).collect();
        if live.len() * 2 > n {
            return caster.cast_slice(rays, when, query, layout, hits);
        }
        hits.par_iter_mut().with_min_len(4096).for_each(|h| *h = GpuHit::MISS);
        if live.is_empty() {
            return Ok(());
        }
        let list: Vec<GpuRay> = live.par_iter().map(|&i| rays[i as usize]).collect();
        let times: Option<Vec<f32>> = when.times.map(|t| live.iter().map(|&i| t[i as usize]).collect());
        let mut out = vec![GpuHit::MISS; list.len()];
        caster.cast_slice(&list, When { base_s: when.base_s, times: times.as_deref() }, query, layout, &mut out)?;
        for (&i, hit) in live.iter().zip(out) {
            hits[i as usize] = hit;
        }
        Ok(())
    }

    /// Copies `size` bytes of `buf` from `offset` out (waits for the device).
    pub fn read_back(&self, buf: &Buffer, offset: u64, size: u64) -> Result<Vec<u8>> {
        self.read_back_with(buf, offset, size, <[u8]>::to_vec)
    }

    /// Runs `f` on `size` bytes of `buf` from `offset` (waits for the device; no copy on the
    /// host).
    pub fn read_back_with<R>(&self, buf: &Buffer, offset: u64, size: u64, f: impl FnOnce(&[u8]) -> R) -> Result<R> {
        match &buf.imp {
            BufImp::Gpu(b) => self.gpu().expect("device buffer on a device engine").read_back_with(b, offset, size, f),
            BufImp::Host(_) => {
                let words = buf.host();
                let bytes: &[u8] = bytemuck::cast_slice(&words);
                Ok(f(&bytes[offset as usize..(offset + size) as usize]))
            }
        }
    }

    /// `count` elements of `T` from the start of `buf`.
    pub fn read_vec<T: bytemuck::Pod>(&self, buf: &Buffer, count: usize) -> Result<Vec<T>> {
        let size = (count * std::mem::size_of::<T>()) as u64;
        self.read_back_with(buf, 0, size, bytemuck::pod_collect_to_vec)
    }
}

fn check_distinct(buffers: &[&Buffer]) -> Result<()> {
    for (i, a) in buffers.iter().enumerate() {
        if buffers[..i].iter().any(|b| std::ptr::eq(*a, *b)) {
            return Err(Error::Gpu(format!("buffer {} is bound twice in one host pass", a.label)));
        }
    }
    Ok(())
}

/// Runs `f` on the first `count` rays of host buffer `rays` and their hits in `hits`.
/// Calls `f` with `when`'s host ray times (the first `count`) borrowed as f32.
fn with_times<T>(when: When<&Buffer>, count: u32, f: impl FnOnce(When<&[f32]>) -> Result<T>) -> Result<T> {
    let Some(buf) = when.times else { return f(When { base_s: when.base_s, times: None }) };
    let guard = buf.host();
    let times: &[f32] = bytemuck::cast_slice(&guard[..(count as usize).min(guard.len())]);
    f(When { base_s: when.base_s, times: Some(times) })
}

fn host_rays_hits(
    rays: &Buffer,
    hits: &Buffer,
    count: u32,
    f: impl FnOnce(&[GpuRay], &mut [GpuHit]) -> Result<()>,
) -> Result<()> {
    check_distinct(&[rays, hits])?;
    let (r, mut h) = (rays.host(), hits.host());
    let n = count as usize;
    let rays: &[GpuRay] = &whole::<GpuRay>(bytemuck::cast_slice(&r))[..n];
    let hits: &mut [GpuHit] = bytemuck::cast_slice_mut(&mut h[..n * std::mem::size_of::<GpuHit>() / 4]);
    f(rays, hits)
}

/// Calls the twin of `pass` on the group's host buffers.
fn host_dispatch(pass: &Pass, group: &Group, n: u32) -> Result<()> {
    check_distinct(&group.buffers)?;
    let mut guards: Vec<_> = group.buffers.iter().map(|b| b.host()).collect();
    run_twin(pass, group, guards.iter_mut().map(|g| &mut g[..]), n);
    Ok(())
}

/// Per-scene buffers the sensor passes read: materials, the object of each triangle, and the
/// camera's textures (`src/sensor/shared/texture.wgsl`). Each is at least one element long (a
/// binding cannot be empty), so a scene without textures pays a few bytes.
pub struct SceneBuffers {
    /// `array<Material>`, indexed by `Hit.material`.
    pub materials: Buffer,
    /// `array<u32>`: object index of each triangle, indexed by `Hit.prim`.
    pub prim_object: Buffer,
    /// `array<Texture>`, indexed by `Material.texture`.
    pub textures: Buffer,
    /// `array<f32>`: every image texture's texels, row by row (`Texture.offset`).
    pub texels: Buffer,
    /// `array<vec2<f32>>`: three texture coordinates per triangle (`3·Hit.prim + corner`);
    /// one zero pair when no material has an image texture.
    pub prim_uv: Buffer,
    /// The classes of the materials and objects (host data: a label follows from a hit's
    /// material and object).
    pub labels: crate::scene::Labels,
    /// Every triangle's packed label (class low 16 bits, instance high 16), indexed by
    /// `Hit.prim` (host data, for the per-point and per-reading labels).
    pub prim_label: Arc<[u32]>,
    /// `array<u32>`: each triangle's label id, an index into [`SceneBuffers::labels_by_id`]
    /// (for passes that keep a label per bin, as the sonar's).
    pub prim_label_id: Buffer,
    /// The scene's distinct packed labels, ascending: label id → packed label.
    pub labels_by_id: Vec<u32>,
    /// How each scene entry moves (host data), indexed by instance id − 1.
    pub motions: Arc<[crate::scene::motion::Motion]>,
    /// The objects' 3D boxes (host data).
    pub boxes: Arc<[crate::scene::ObjectBox]>,
    /// The classes' ids, names and preview colours.
    pub classes: crate::scene::class::Classes,
}

impl SceneBuffers {
    /// The packed label of triangle `prim` (0, unlabeled and no instance, for a miss).
    pub fn label(&self, prim: u32) -> u32 {
        self.prim_label.get(prim as usize).copied().unwrap_or(0)
    }

    /// `scene`'s materials, per-triangle objects and textures on `engine`, and its classes.
    pub fn new(engine: &Engine, scene: &Scene) -> SceneBuffers {
        let (mats, textures, texels) = texture_tables(scene);
        let uv: Vec<[f32; 2]> = scene.uv.iter().flatten().copied().collect();
        let or_one = |v: &[u8], n: usize| if v.is_empty() { vec![0u8; n] } else { v.to_vec() };
        // Collected straight into the shared slice (a slice iterator's length is known).
        let labels = &scene.labels;
        let prim_label: Arc<[u32]> =
            scene.material.iter().zip(&scene.object).map(|(&m, &o)| labels.packed(m, o)).collect();
        // A scene has few distinct labels: no per-triangle copy to sort.
        let labels_by_id: Vec<u32> =
            prim_label.iter().copied().collect::<std::collections::BTreeSet<_>>().into_iter().collect();
        let mut ids: Vec<u32> = prim_label.iter().map(|l| labels_by_id.partition_point(|x| x < l) as u32).collect();
        if ids.is_empty() {
            ids.push(0);
        }
        SceneBuffers {
            materials: engine.storage_init("rangesim.materials", bytemuck::cast_slice(&mats)),
            prim_object: engine.storage_init("rangesim.prim_object", bytemuck::cast_slice(&scene.object)),
            textures: engine.storage_init(
                "rangesim.textures",
                &or_one(bytemuck::cast_slice(&textures), std::mem::size_of::<GpuTexture>()),
            ),
            texels: engine.storage_init("rangesim.texels", &or_one(bytemuck::cast_slice(&texels), 4)),
            prim_uv: engine.storage_init("rangesim.prim_uv", &or_one(bytemuck::cast_slice(&uv), 8)),
            labels: scene.labels.clone(),
            prim_label_id: engine.storage_words("rangesim.prim_label_id", ids),
            labels_by_id,
            motions: scene.motions().into(),
            boxes: scene.object_boxes().into(),
            prim_label,
            classes: scene.classes.clone(),
        }
    }
}

/// The GPU materials with their texture indices, the texture table and the texels of every
/// image (each image once, however many materials share it).
pub fn texture_tables(scene: &Scene) -> (Vec<GpuMaterial>, Vec<GpuTexture>, Vec<f32>) {
    let mut textures: Vec<GpuTexture> = Vec::new();
    let mut texels: Vec<f32> = Vec::new();
    let mut images: Vec<(&Arc<LumaTexture>, u32)> = Vec::new();
    let mats = scene
        .materials
        .iter()
        .map(|m| {
            let mut g = GpuMaterial::from(m);
            let t = match &m.texture {
                SurfaceTexture::None => return g,
                SurfaceTexture::Noise { scale_m, contrast } => {
                    GpuTexture { kind: TEXTURE_NOISE, scale: *scale_m, contrast: *contrast, ..GpuTexture::zeroed() }
                }
                SurfaceTexture::Image(img) => {
                    let offset = match images.iter().find(|(p, _)| Arc::ptr_eq(p, img)) {
                        Some(&(_, o)) => o,
                        None => {
                            let o = texels.len() as u32;
                            texels.extend_from_slice(&img.texels);
                            images.push((img, o));
                            o
                        }
                    };
                    GpuTexture {
                        kind: TEXTURE_IMAGE,
                        width: img.width,
                        height: img.height,
                        offset,
                        wrap_s: img.wrap_s as u32,
                        wrap_t: img.wrap_t as u32,
                        scale: 0.0,
                        contrast: 0.0,
                    }
                }
            };
            g.texture = textures.len() as u32;
            textures.push(t);
            g
        })
        .collect();
    (mats, textures, texels)
}
