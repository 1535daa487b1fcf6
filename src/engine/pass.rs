//! What a sensor's passes are made of on either engine: buffers, bind layouts and groups,
//! compiled shaders, passes, and the host side of a dispatch (a twin called on host words).

use std::sync::{Mutex, MutexGuard};

use crate::gpu::context::Binding;

/// The Rust twin of a WGSL entry point: `n` invocations over the bindings of its group, in
/// binding order (uniforms and read-only storage as [`CpuBinding::Read`]).
pub type CpuShader = fn(n: u32, bindings: &mut [CpuBinding]);

/// A buffer of a pass group: device memory or host memory (4-byte aligned words).
pub struct Buffer {
    pub(super) label: String,
    pub(super) size: u64,
    pub(super) imp: BufImp,
}

pub(super) enum BufImp {
    Gpu(wgpu::Buffer),
    Host(Mutex<Vec<u32>>),
}

/// A compiled shader file (nothing on the host).
pub struct Shader(pub(super) Option<wgpu::ShaderModule>);

/// The binding kinds of a group, and their device layout.
pub struct BindLayout {
    pub(super) kinds: Vec<Binding>,
    pub(super) gpu: Option<wgpu::BindGroupLayout>,
}

/// Buffers bound to a layout for one frame.
pub struct Group<'b> {
    pub(super) buffers: Vec<&'b Buffer>,
    pub(super) kinds: &'b [Binding],
    pub(super) gpu: Option<wgpu::BindGroup>,
}

/// A pass: its pipeline on the device, its twin on the host.
pub struct Pass {
    pub(super) label: &'static str,
    pub(super) cpu: CpuShader,
    pub(super) gpu: Option<wgpu::ComputePipeline>,
}

/// One binding as a twin sees it.
pub enum CpuBinding<'a> {
    /// A uniform or read-only storage buffer.
    Read(&'a [u8]),
    /// A read-write storage buffer.
    ReadWrite(&'a mut [u8]),
}

pub(super) fn whole<T: bytemuck::Pod>(bytes: &[u8]) -> &[T] {
    let size = std::mem::size_of::<T>();
    bytemuck::cast_slice(&bytes[..bytes.len() / size * size])
}

impl<'a> CpuBinding<'a> {
    /// The binding's bytes.
    pub fn bytes(&self) -> &[u8] {
        match self {
            CpuBinding::Read(b) => b,
            CpuBinding::ReadWrite(b) => b,
        }
    }

    /// The binding as an array of `T` (as many whole elements as it holds).
    pub fn slice<T: bytemuck::Pod>(&self) -> &[T] {
        whole(self.bytes())
    }

    /// The binding as one `T` (a uniform struct).
    pub fn uniform<T: bytemuck::Pod>(&self) -> T {
        bytemuck::pod_read_unaligned(&self.bytes()[..std::mem::size_of::<T>()])
    }

    /// The read-write binding as a mutable array of `T`. Panics on a read-only binding: the
    /// twin and its layout disagree, a programming error.
    pub fn slice_mut<T: bytemuck::Pod>(&mut self) -> &mut [T] {
        match self {
            CpuBinding::ReadWrite(b) => {
                let size = std::mem::size_of::<T>();
                let n = b.len() / size * size;
                bytemuck::cast_slice_mut(&mut b[..n])
            }
            CpuBinding::Read(_) => panic!("a twin wrote to a read-only binding"),
        }
    }
}

impl Buffer {
    /// Bytes the buffer holds.
    pub fn size(&self) -> u64 {
        self.size
    }

    /// The device buffer (panics on a host buffer: engines never mix buffers).
    pub fn device(&self) -> &wgpu::Buffer {
        match &self.imp {
            BufImp::Gpu(b) => b,
            BufImp::Host(_) => panic!("host buffer {} used on the device", self.label),
        }
    }

    pub(super) fn host(&self) -> MutexGuard<'_, Vec<u32>> {
        match &self.imp {
            BufImp::Host(m) => m.lock().unwrap_or_else(|e| e.into_inner()),
            BufImp::Gpu(_) => panic!("device buffer {} used on the host", self.label),
        }
    }
}

pub(super) fn gpu_group<'a>(group: &'a Group) -> &'a wgpu::BindGroup {
    group.gpu.as_ref().expect("bind group on a device engine")
}

/// Calls the twin of `pass` with `words[i]` (host words holding buffer i of `group`) at
/// binding i, read-only unless the layout says read-write.
pub(super) fn run_twin<'a>(pass: &Pass, group: &Group, words: impl Iterator<Item = &'a mut [u32]>, n: u32) {
    let mut bindings: Vec<CpuBinding> = words
        .zip(group.kinds)
        .zip(&group.buffers)
        .map(|((w, kind), b)| {
            let bytes: &mut [u8] = &mut bytemuck::cast_slice_mut(w)[..b.size as usize];
            match kind {
                Binding::ReadWrite => CpuBinding::ReadWrite(bytes),
                _ => CpuBinding::Read(bytes),
            }
        })
        .collect();
    (pass.cpu)(n, &mut bindings);
}
