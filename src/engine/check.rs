//! The checked engine: every dispatch runs on the device and, on host copies of the same
//! inputs, through its Rust twin; the read-write bindings of the two are compared word by word.
//! Each pass is checked in isolation (the next pass reads the device's output), so a twin's
//! error never hides behind, or is blamed on, another's.

use std::sync::Mutex;

use super::pass::{gpu_group, run_twin, Buffer, Group, Pass};
use crate::error::Result;
use crate::gpu::context::Binding;
use crate::gpu::Gpu;

/// Differing words kept per binding (the count is always exact).
const KEPT: usize = 1 << 18;

/// How one dispatch's read-write binding compared.
#[derive(Debug, Clone)]
pub struct PassDiff {
    /// The pass's pipeline label.
    pub label: &'static str,
    /// The binding index.
    pub binding: usize,
    /// Words compared.
    pub words: usize,
    /// Words whose bits differ.
    pub differing: usize,
    /// Up to [`KEPT`] differing words: (index, device bits, twin bits).
    pub samples: Vec<(usize, u32, u32)>,
}

/// What a checked engine found, dispatch by dispatch.
#[derive(Debug, Default)]
pub struct TwinCheck {
    diffs: Mutex<Vec<PassDiff>>,
}

/// A word as a float, when its bits are a normal float, zero, an infinity or a NaN; `None`
/// for a denormal, which in these buffers is a small integer (an index, a count, a flag).
pub fn as_float(bits: u32) -> Option<f32> {
    let exp = bits >> 23 & 0xff;
    (exp != 0 || bits & 0x7f_ffff == 0).then(|| f32::from_bits(bits))
}

impl PassDiff {
    /// True when the differing words are all floats within `|a − b| ≤ abs + rel·max(|a|, |b|)`
    /// (NaN matching NaN, infinities matching exactly) except at most `outliers` of them.
    pub fn within(&self, abs: f32, rel: f32, outliers: usize) -> bool {
        self.differing <= KEPT && self.failing(abs, rel) <= outliers
    }

    /// Differing words outside the tolerance (of those kept).
    pub fn failing(&self, abs: f32, rel: f32) -> usize {
        self.samples.iter().filter(|(_, a, b)| !close(*a, *b, abs, rel)).count()
    }
}

fn close(a: u32, b: u32, abs: f32, rel: f32) -> bool {
    match (as_float(a), as_float(b)) {
        (Some(x), Some(y)) if x.is_nan() && y.is_nan() => true,
        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => (x - y).abs() <= abs + rel * x.abs().max(y.abs()),
        _ => false,
    }
}

impl TwinCheck {
    /// Every comparison so far.
    pub fn diffs(&self) -> Vec<PassDiff> {
        self.diffs.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The comparisons of pass `label`.
    pub fn of(&self, label: &str) -> Vec<PassDiff> {
        self.diffs().into_iter().filter(|d| d.label == label).collect()
    }

    /// Labels of the passes checked, in first-dispatch order.
    pub fn labels(&self) -> Vec<&'static str> {
        let mut out: Vec<&'static str> = Vec::new();
        for d in self.diffs() {
            if !out.contains(&d.label) {
                out.push(d.label);
            }
        }
        out
    }

    pub(super) fn dispatch(&self, gpu: &Gpu, pass: &Pass, group: &Group, n: u32) -> Result<()> {
        let read = |b: &Buffer| -> Result<Vec<u32>> {
            let size = b.size.div_ceil(4) * 4;
            gpu.read_back_with(b.device(), 0, size.min(b.device().size()), bytemuck::pod_collect_to_vec)
        };
        let mut inputs: Vec<Vec<u32>> = group.buffers.iter().map(|b| read(b)).collect::<Result<_>>()?;
        gpu.dispatch(pass.label, pass.gpu.as_ref().expect("pipeline on a device engine"), gpu_group(group), n);
        run_twin(pass, group, inputs.iter_mut().map(|w| &mut w[..]), n);
        let mut diffs = Vec::new();
        for (i, ((twin, kind), b)) in inputs.iter().zip(group.kinds).zip(&group.buffers).enumerate() {
            if !matches!(kind, Binding::ReadWrite) {
                continue;
            }
            let device = read(b)?;
            let mut d =
                PassDiff { label: pass.label, binding: i, words: device.len(), differing: 0, samples: Vec::new() };
            for (k, (a, t)) in device.iter().zip(twin).enumerate() {
                if a != t {
                    d.differing += 1;
                    if d.samples.len() < KEPT {
                        d.samples.push((k, *a, *t));
                    }
                }
            }
            diffs.push(d);
        }
        self.diffs.lock().unwrap_or_else(|e| e.into_inner()).extend(diffs);
        Ok(())
    }
}
