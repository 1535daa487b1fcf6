// A packet's set-up: its rays gathered into lanes, the dead lanes set aside, and the bounds
// over the lanes that the traversal reads.

#[cfg(target_arch = "x86_64")]

impl Packet {
    /// Gathers the rays at `index` (`u32::MAX`: empty lane) in place of the previous packet's.
    /// Lanes with an empty or NaN interval, or a non-finite ray, never enter a box. Only what
    /// the traversal reads before writing is reset: a lane's `t`, `u` and `v` are read only
    /// once it has a hit (`prim`), which writes them.
    #[inline(always)]
    fn load<const K: u8>(&mut self, rays: &[GpuRay], index: [u32; LANES], records: bool) {
        let p = self;
        p.index = index;
        p.prim = [NO_HIT; LANES];
        p.live = 0;
        // Gather (an absent lane reads as an empty interval), then everything else lane-wise.
        p.rows = K > BASE && records && rows_of_four(&index, rays.len());
        #[cfg(target_arch = "x86_64")]
        if p.rows {
            // SAFETY: `rows` checked that each row of four lanes indexes four consecutive rays
            // of `rays`; each variant runs only inside its entry point, which enables its ISA.
            unsafe { transpose::gather::<K>(&index, rays, &mut p.raw) };
        }
        let raw = &mut p.raw;
        if !p.rows {
            raw.tmax = [f32::NEG_INFINITY; LANES];
            for lane in 0..LANES {
                let Some(r) = rays.get(index[lane] as usize) else { continue };
                for k in 0..3 {
                    raw.o[k][lane] = r.origin[k];
                    raw.d[k][lane] = r.dir[k];
                }
                raw.tmin[lane] = r.tmin;
                raw.tmax[lane] = r.tmax;
            }
        }
        // From here on every lane takes the same steps: selects, not branches (which the
        // vectorizer would turn into masked loads and stores, slow on some CPUs).
        let raw = &p.raw;
        let mut ok = [0u32; LANES];
        for i in 0..LANES {
            // x − x is 0 exactly when x is finite.
            #[allow(clippy::eq_op)]
            let finite =
                (0..3).fold(true, |f, k| f & (raw.o[k][i] - raw.o[k][i] == 0.0) & (raw.d[k][i] - raw.d[k][i] == 0.0));
            ok[i] = if finite & (raw.tmax[i] > raw.tmin[i]) { u32::MAX } else { 0 };
        }
        let live = lane_mask::<K>(&ok);
        if live == 0 {
            return;
        }
        // Dead lanes take the first live lane's ray with an empty interval, so that they agree
        // with the packet's origin and signs and never enter a box.
        let lead = live.trailing_zeros() as usize;
        let lo = [raw.o[0][lead], raw.o[1][lead], raw.o[2][lead]];
        let ld = [raw.d[0][lead], raw.d[1][lead], raw.d[2][lead]];
        for k in 0..3 {
            for i in 0..LANES {
                p.o[k][i] = pick(ok[i], raw.o[k][i], lo[k]);
                p.d[k][i] = pick(ok[i], raw.d[k][i], ld[k]);
            }
        }
        for i in 0..LANES {
            p.tmin[i] = pick(ok[i], raw.tmin[i], 0.0);
            p.far[i] = pick(ok[i], raw.tmax[i], f32::NEG_INFINITY);
        }
        p.live = live;
        p.first = lead as u32;
        p.tmin_lo = hmin(&p.tmin);
        p.far_hi = hmax(&p.far);
        p.orient::<K>();
    }

    /// Everything the traversal reads of the rays in `o` and `d` (live lanes in `live`, the
    /// dead ones holding the first live lane's ray): reciprocals, signs, the shared origin and
    /// the interval bounds over the lanes. Run on loading, and on entering and leaving an
    /// instance's frame.
    #[inline(always)]
    fn orient<const K: u8>(&mut self) {
        let p = self;
        let lead = p.first as usize;
        let lo = [p.o[0][lead], p.o[1][lead], p.o[2][lead]];
        let ld = [p.d[0][lead], p.d[1][lead], p.d[2][lead]];
        let mut same_o = [u32::MAX; LANES];
        let mut same_s = [[0u32; LANES]; 3];
        for k in 0..3 {
            for i in 0..LANES {
                let (o, d) = (p.o[k][i], p.d[k][i]);
                let inv = safe_inv(d);
                p.inv[k][i] = inv;
                p.oinv[k][i] = o * inv;
                same_o[i] &= if o == lo[k] { u32::MAX } else { 0 };
                same_s[k][i] = if (d < 0.0) == (ld[k] < 0.0) { u32::MAX } else { 0 };
            }
        }
        let all = Mask::MAX >> (Mask::BITS as usize - LANES);
        p.same_origin = lane_mask::<K>(&same_o) == all;
        for k in 0..3 {
            // A loop, not a closure: the mask instructions must inline into the ISA's entry.
            p.mixed[k] = lane_mask::<K>(&same_s[k]) != all;
        }
        p.same_signs = p.mixed == [false; 3];
        p.neg = [ld[0] < 0.0, ld[1] < 0.0, ld[2] < 0.0];
        p.origin = lo;
        for k in 0..3 {
            let (o_lo, o_hi) = if p.same_origin { (lo[k], lo[k]) } else { (hmin(&p.o[k]), hmax(&p.o[k])) };
            p.bounds[k] = [o_lo, o_hi, hmin(&p.inv[k]), hmax(&p.inv[k])];
        }
    }
}

/// Whether every row of four lanes indexes four consecutive rays below `len`.
#[inline(always)]
fn rows_of_four(index: &[u32; LANES], len: usize) -> bool {
    let mut ok = true;
    for l in 0..LANES {
        let start = index[l & !3];
        ok &= index[l] == start.wrapping_add((l & 3) as u32) && (start as usize) + 4 <= len;
    }
    ok
}
