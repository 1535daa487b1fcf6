//! A packet's state: its rays in structure-of-arrays form, one lane each, and their best hits
//! so far.

use super::simd::{Fx, Mask, LANES};
use crate::layout::NO_HIT;

/// A packet's rays as gathered, structure of arrays, before the dead lanes are set aside.
pub(super) struct Gathered {
    pub(super) o: [Fx; 3],
    pub(super) d: [Fx; 3],
    pub(super) tmin: Fx,
    pub(super) tmax: Fx,
}

impl Gathered {
    /// The fields in the order of a ray record: origin, tmin, direction, tmax.
    #[inline(always)]
    pub(super) fn fields(&mut self) -> [&mut Fx; 8] {
        let Gathered { o: [ox, oy, oz], d: [dx, dy, dz], tmin, tmax } = self;
        [ox, oy, oz, tmin, dx, dy, dz, tmax]
    }
}

/// The rays of one packet in structure-of-arrays form, and their best hits so far.
pub(super) struct Packet {
    /// The rays as loaded (kept apart from `o`, `d` and `tmin`: writing those from themselves
    /// would compile to masked stores).
    pub(super) raw: Gathered,
    pub(super) o: [Fx; 3],
    pub(super) d: [Fx; 3],
    pub(super) inv: [Fx; 3],
    pub(super) oinv: [Fx; 3],
    pub(super) tmin: Fx,
    /// Culling bound: the closest hit so far (closest query), −inf once a lane is done (any).
    pub(super) far: Fx,
    pub(super) t: Fx,
    pub(super) u: Fx,
    pub(super) v: Fx,
    pub(super) prim: [u32; LANES],
    /// Ray index in the batch per lane; `u32::MAX` for an empty lane.
    pub(super) index: [u32; LANES],
    pub(super) neg: [bool; 3],
    /// Per axis: some live lane's direction has the other sign than `neg`'s.
    pub(super) mixed: [bool; 3],
    /// Every live lane's direction has the signs `neg`: the slab test picks planes up front.
    pub(super) same_signs: bool,
    /// Every live lane starts at `origin`: the triangle test's crosses are shared.
    pub(super) same_origin: bool,
    pub(super) origin: [f32; 3],
    /// Lanes with a ray to trace.
    pub(super) live: Mask,
    /// Each row of four lanes holds four consecutive rays of the batch (an image tile's block
    /// rows, a linear batch), and the kernel (AVX2, AVX-512) loads and stores them as whole
    /// records.
    pub(super) rows: bool,
    /// First lane that may still enter the current subtree.
    pub(super) first: u32,
    /// Per axis, over the lanes: origin min and max, reciprocal direction min and max (the
    /// packet's interval bounds, used when the signs agree).
    pub(super) bounds: [[f32; 4]; 3],
    pub(super) tmin_lo: f32,
    /// Largest `far` over the lanes.
    pub(super) far_hi: f32,
}

impl Packet {
    /// A packet with no live lane, for [`Packet::load`] to fill.
    #[inline(always)]
    pub(super) fn empty() -> Packet {
        let z = [0.0f32; LANES];
        Packet {
            raw: Gathered { o: [z; 3], d: [z; 3], tmin: z, tmax: z },
            o: [z; 3],
            d: [z; 3],
            inv: [z; 3],
            oinv: [z; 3],
            tmin: z,
            far: [f32::NEG_INFINITY; LANES],
            t: [f32::INFINITY; LANES],
            u: z,
            v: z,
            prim: [NO_HIT; LANES],
            index: [u32::MAX; LANES],
            neg: [false; 3],
            mixed: [false; 3],
            same_signs: true,
            same_origin: true,
            origin: [0.0; 3],
            live: 0,
            rows: false,
            first: 0,
            bounds: [[0.0; 4]; 3],
            tmin_lo: 0.0,
            far_hi: f32::NEG_INFINITY,
        }
    }
}
