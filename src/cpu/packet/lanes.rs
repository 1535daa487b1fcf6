// A packet's state: its rays in structure-of-arrays form, one lane each, and their best hits
// so far.

/// A packet's rays as gathered, structure of arrays, before the dead lanes are set aside.
struct Gathered {
    o: [Fx; 3],
    d: [Fx; 3],
    tmin: Fx,
    tmax: Fx,
}

impl Gathered {
    /// The fields in the order of a ray record: origin, tmin, direction, tmax.
    #[inline(always)]
    fn fields(&mut self) -> [&mut Fx; 8] {
        let Gathered { o: [ox, oy, oz], d: [dx, dy, dz], tmin, tmax } = self;
        [ox, oy, oz, tmin, dx, dy, dz, tmax]
    }
}

/// The rays of one packet in structure-of-arrays form, and their best hits so far.
struct Packet {
    /// The rays as loaded (kept apart from `o`, `d` and `tmin`: writing those from themselves
    /// would compile to masked stores).
    raw: Gathered,
    o: [Fx; 3],
    d: [Fx; 3],
    inv: [Fx; 3],
    oinv: [Fx; 3],
    tmin: Fx,
    /// Culling bound: the closest hit so far (closest query), −inf once a lane is done (any).
    far: Fx,
    t: Fx,
    u: Fx,
    v: Fx,
    prim: [u32; LANES],
    /// Per lane, the instance of its hit (`NO_HIT`: the static world's tree).
    inst: [u32; LANES],
    /// Per lane, the ray's time as a fraction of the frame the moving instances sweep.
    s: Fx,
    /// Ray index in the batch per lane; `u32::MAX` for an empty lane.
    index: [u32; LANES],
    neg: [bool; 3],
    /// Per axis: some live lane's direction has the other sign than `neg`'s.
    mixed: [bool; 3],
    /// Every live lane's direction has the signs `neg`: the slab test picks planes up front.
    same_signs: bool,
    /// Every live lane starts at `origin`: the triangle test's crosses are shared.
    same_origin: bool,
    origin: [f32; 3],
    /// Lanes with a ray to trace.
    live: Mask,
    /// Each row of four lanes holds four consecutive rays of the batch (an image tile's block
    /// rows, a linear batch), and the kernel (AVX2, AVX-512) loads and stores them as whole
    /// records.
    rows: bool,
    /// First lane that may still enter the current subtree.
    first: u32,
    /// Per axis, over the lanes: origin min and max, reciprocal direction min and max (the
    /// packet's interval bounds, used when the signs agree).
    bounds: [[f32; 4]; 3],
    tmin_lo: f32,
    /// Largest `far` over the lanes.
    far_hi: f32,
}

impl Packet {
    /// A packet with no live lane, for [`Packet::load`] to fill.
    #[inline(always)]
    fn empty() -> Packet {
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
            inst: [NO_HIT; LANES],
            s: z,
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
