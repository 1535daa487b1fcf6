//! Adapter selection (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME`), the device, and small helpers for
//! buffers, layouts, pipelines and readback.

use std::sync::mpsc;

use wgpu::util::DeviceExt;

use crate::error::{Error, Result};

/// How to get a Vulkan driver when none is found.
pub const NO_ADAPTER_HINT: &str = "no GPU adapter with compute shaders was found. On a machine \
without a GPU install Mesa's software Vulkan driver (lavapipe): `sudo apt-get install -y \
mesa-vulkan-drivers` (Debian/Ubuntu), then run with WGPU_BACKEND=vulkan. `rangesim adapters` \
lists what wgpu sees.";

/// The device every pass of a run uses.
pub struct Gpu {
    /// The adapter.
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Adapter description (name, backend, device type).
    pub info: wgpu::AdapterInfo,
    /// Limits granted to the device.
    pub limits: wgpu::Limits,
    /// First uncaptured device error since the last check (validation, out of memory).
    errors: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    /// Read-back staging buffers kept for reuse: a new one per read would be allocated and
    /// zero-filled every time.
    staging: std::sync::Mutex<Vec<wgpu::Buffer>>,
}

/// Staging buffers kept at most.
const STAGING_KEPT: usize = 8;

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    // GL has no storage-buffer compute on most drivers we meet; it is used only when asked for.
    desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu sees (after `WGPU_BACKEND`), with whether it can run compute shaders.
pub fn list_adapters() -> Vec<(wgpu::AdapterInfo, bool)> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()))
        .into_iter()
        .map(|a| {
            let compute = a.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS);
            (a.get_info(), compute)
        })
        .collect()
}

/// Preference of an adapter when none is named: real GPUs first, Vulkan before GL.
fn rank(info: &wgpu::AdapterInfo) -> (u8, u8) {
    let ty = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    };
    (ty, backend)
}

/// Index of the adapter that would be chosen from `adapters`, honouring `WGPU_ADAPTER_NAME`
/// (case-insensitive substring).
pub fn choose(adapters: &[(wgpu::AdapterInfo, bool)]) -> Option<usize> {
    let wanted = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
    adapters
        .iter()
        .enumerate()
        .filter(|(_, (info, compute))| *compute && wanted.as_ref().is_none_or(|w| info.name.to_lowercase().contains(w)))
        .min_by_key(|(_, (info, _))| rank(info))
        .map(|(i, _)| i)
}

/// One line describing an adapter: `name (backend, type, driver)`.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?}, {} {})", info.name, info.backend, info.device_type, info.driver, info.driver_info)
}

impl Gpu {
    /// Opens the chosen adapter with the limits its storage buffers allow; logs it once.
    pub fn new() -> Result<Gpu> {
        let inst = instance();
        let adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        let infos: Vec<_> = adapters
            .iter()
            .map(|a| {
                (a.get_info(), a.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS))
            })
            .collect();
        let Some(idx) = choose(&infos) else {
            let named = std::env::var("WGPU_ADAPTER_NAME")
                .map(|n| {
                    format!(
                        " (WGPU_ADAPTER_NAME={n:?} matched none of: {})",
                        infos.iter().map(|(i, _)| i.name.clone()).collect::<Vec<_>>().join(", ")
                    )
                })
                .unwrap_or_default();
            return Err(Error::NoAdapter(format!("{NO_ADAPTER_HINT}{named}")));
        };
        let adapter = adapters.into_iter().nth(idx).expect("index from choose");
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("rangesim.device"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::Gpu(format!("cannot open {}: {e}", info.name)))?;
        static LOGGED: std::sync::Once = std::sync::Once::new();
        LOGGED.call_once(|| log::info!("adapter: {}", describe(&info)));
        let errors = std::sync::Arc::new(std::sync::Mutex::new(None));
        let sink = errors.clone();
        device.on_uncaptured_error(std::sync::Arc::new(move |e: wgpu::Error| {
            log::error!("GPU error: {e}");
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }));
        Ok(Gpu { adapter, device, queue, info, limits, errors, staging: Default::default() })
    }

    /// Returns the first GPU error raised since the last check, if any.
    pub fn check(&self) -> Result<()> {
        let err = self.errors.lock().ok().and_then(|mut e| e.take());
        match err {
            Some(e) => Err(Error::Gpu(e)),
            None => Ok(()),
        }
    }

    /// True for a software rasteriser (lavapipe, llvmpipe, SwiftShader, WARP).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Most bytes one storage binding may span.
    pub fn max_binding_bytes(&self) -> u64 {
        (self.limits.max_storage_buffer_binding_size as u64).min(self.limits.max_buffer_size)
    }

    /// A storage buffer initialised with `data` (at least 4 bytes long).
    pub fn storage_init(&self, label: &str, data: &[u8], extra: wgpu::BufferUsages) -> wgpu::Buffer {
        let padded;
        let contents = if data.is_empty() {
            padded = [0u8; 16];
            &padded[..]
        } else {
            data
        };
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
        })
    }

    /// An uninitialised storage buffer of `size` bytes.
    pub fn storage(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    /// A uniform buffer of `size` bytes, written with `queue.write_buffer`.
    pub fn uniform(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    /// A bind-group layout for compute: `entries[i]` is binding i (`Uniform`, `Read`, `ReadWrite`).
    pub fn layout(&self, label: &str, entries: &[Binding]) -> wgpu::BindGroupLayout {
        let entries: Vec<_> = entries
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: match b {
                    Binding::Uniform => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    Binding::Read | Binding::ReadWrite => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: matches!(b, Binding::Read) },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                },
                count: None,
            })
            .collect();
        self.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries })
    }

    /// A bind group binding `buffers[i]` (whole buffer or a range) at binding i.
    pub fn bind(
        &self,
        label: &str,
        layout: &wgpu::BindGroupLayout,
        buffers: &[wgpu::BindingResource],
    ) -> wgpu::BindGroup {
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(i, r)| wgpu::BindGroupEntry { binding: i as u32, resource: r.clone() })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some(label), layout, entries: &entries })
    }

    /// A compute pipeline for `entry` of shader file `shader`, labelled `label`.
    pub fn pipeline(
        &self,
        label: &str,
        shader: &wgpu::ShaderModule,
        entry: &str,
        layout: &wgpu::BindGroupLayout,
    ) -> wgpu::ComputePipeline {
        self.pipeline_with(label, shader, entry, layout, &[])
    }

    /// As [`Gpu::pipeline`], with values for the shader's `override` constants.
    pub fn pipeline_with(
        &self,
        label: &str,
        shader: &wgpu::ShaderModule,
        entry: &str,
        layout: &wgpu::BindGroupLayout,
        constants: &[(&str, f64)],
    ) -> wgpu::ComputePipeline {
        let pl = self.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(layout)],
            immediate_size: 0,
        });
        self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: Some(&pl),
            module: shader,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
            cache: None,
        })
    }

    /// The shader module of `name` (composed with its shared includes).
    pub fn shader(&self, source: &crate::gpu::shaders::ShaderSource) -> wgpu::ShaderModule {
        self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(source.name),
            source: wgpu::ShaderSource::Wgsl(crate::gpu::shaders::source(source).into()),
        })
    }

    /// Encodes and submits one compute dispatch of `pipeline` over `n` invocations (64-wide
    /// groups, see [`Gpu::groups`]) with `bind` at group 0.
    pub fn dispatch(&self, label: &str, pipeline: &wgpu::ComputePipeline, bind: &wgpu::BindGroup, n: u32) {
        let _span = crate::profile::span_with("gpu pass", || label.trim_start_matches("rangesim.").to_string());
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            let (gx, gy) = self.groups(n);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        self.queue.submit([enc.finish()]);
        if crate::profile::enabled() {
            // Profiling attributes each pass its own time (see `crate::profile`).
            let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
        }
    }

    /// Workgroup counts (x, y) covering `n` invocations of 64-wide groups within the
    /// per-dimension dispatch limit; shaders index with `gid.x + gid.y · groups.x · 64`.
    pub fn groups(&self, n: u32) -> (u32, u32) {
        let total = n.div_ceil(64).max(1);
        let max = self.limits.max_compute_workgroups_per_dimension.max(1);
        let x = total.min(max);
        (x, total.div_ceil(x))
    }

    /// Copies `size` bytes of `src` from `offset` into host memory (waits for the queue).
    pub fn read_back(&self, src: &wgpu::Buffer, offset: u64, size: u64) -> Result<Vec<u8>> {
        self.read_back_with(src, offset, size, <[u8]>::to_vec)
    }

    /// Runs `f` on `size` bytes of `src` from `offset` while they are mapped in host memory
    /// (waits for the queue), without copying them out.
    pub fn read_back_with<R>(
        &self,
        src: &wgpu::Buffer,
        offset: u64,
        size: u64,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<R> {
        let span = crate::profile::span("gpu readback");
        if size == 0 {
            return Ok(f(&[]));
        }
        let staging = self.take_staging(size);
        let mut enc =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rangesim.readback") });
        enc.copy_buffer_to_buffer(src, offset, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..size);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| Error::Gpu(format!("poll: {e}")))?;
        rx.recv().map_err(|e| Error::Gpu(format!("map: {e}")))?.map_err(|e| Error::Gpu(format!("map: {e}")))?;
        self.check()?;
        let view = slice.get_mapped_range().map_err(|e| Error::Gpu(format!("map: {e}")))?;
        drop(span);
        let data = f(&view);
        drop(view);
        staging.unmap();
        let mut pool = self.staging.lock().unwrap_or_else(|e| e.into_inner());
        if pool.len() >= STAGING_KEPT {
            pool.remove(0);
        }
        pool.push(staging);
        Ok(data)
    }

    /// The smallest kept staging buffer of at least `size` bytes, or a new one (sizes rounded
    /// up to a power of two, so that reads of similar sizes share buffers).
    fn take_staging(&self, size: u64) -> wgpu::Buffer {
        let mut pool = self.staging.lock().unwrap_or_else(|e| e.into_inner());
        let fit = (0..pool.len()).filter(|&i| pool[i].size() >= size).min_by_key(|&i| pool[i].size());
        if let Some(i) = fit {
            return pool.swap_remove(i);
        }
        drop(pool);
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("rangesim.readback"),
            size: size.next_power_of_two().max(wgpu::COPY_BUFFER_ALIGNMENT),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }
}

/// Kinds of compute bindings for [`Gpu::layout`].
#[derive(Debug, Clone, Copy)]
pub enum Binding {
    /// Uniform buffer.
    Uniform,
    /// Read-only storage buffer.
    Read,
    /// Read-write storage buffer.
    ReadWrite,
}
