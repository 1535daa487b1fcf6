// The box tests: a node's children culled for the whole packet by interval arithmetic over the
// lanes, and the slab test lane by lane.

impl Packet {
    /// Which lanes from `first` on may enter box `b`: `None` when none does, else the first
    /// that does. Lane `first` alone is tested first (when it enters, the whole packet goes
    /// down); then the packet's interval bounds may cull the box for every lane at once; only
    /// then are all lanes tested (Wald, Boulos, Shirley 2007).
    #[inline(always)]
    fn enters<const K: u8>(&self, b: &[f32], first: u32) -> Option<u32> {
        let f = first as usize;
        let plane = |k: usize, v: f32| (v - self.o[k][f]) * self.inv[k][f];
        let (x0, x1) = (plane(0, b[0]), plane(0, b[3]));
        let (y0, y1) = (plane(1, b[1]), plane(1, b[4]));
        let (z0, z1) = (plane(2, b[2]), plane(2, b[5]));
        let enter = max(max(min(x0, x1), min(y0, y1)), max(min(z0, z1), self.tmin[f]));
        let exit = min(min(max(x0, x1), max(y0, y1)), max(z0, z1)) * 1.000_000_4;
        if enter <= min(exit, self.far[f]) {
            return Some(first);
        }
        let m = self.entering::<K>(b, first);
        (m != 0).then(|| m.trailing_zeros())
    }

    /// The lanes from `first` on that enter box `b`, tested group by group.
    #[inline(always)]
    fn entering<const K: u8>(&self, b: &[f32], first: u32) -> Mask {
        let from = Mask::MAX << first;
        let all = if self.same_signs { slab_ordered::<K>(self, b, from) } else { slab::<K>(self, b, from) };
        all & from
    }

    /// Lane `i`'s distance to the plane at `v` across axis `k`, (v − o) · inv, fused on the
    /// variants with FMA.
    #[inline(always)]
    fn plane<const K: u8>(&self, k: usize, i: usize, v: f32) -> f32 {
        if K > BASE {
            v.mul_add(self.inv[k][i], -self.oinv[k][i])
        } else {
            v * self.inv[k][i] - self.oinv[k][i]
        }
    }

    /// Interval arithmetic over the lanes, on all of `n`'s children at once: per child, a
    /// lower bound on any lane's entry distance, and the bit set of the children some lane may
    /// enter. An axis on which the lanes' signs differ bounds nothing.
    #[inline(always)]
    fn frustum(&self, n: &Node) -> ([f32; WIDTH], u32) {
        let mut enter = [self.tmin_lo; WIDTH];
        let mut exit = [self.far_hi; WIDTH];
        for k in 0..3 {
            if self.mixed[k] {
                continue;
            }
            let [o_lo, o_hi, i_lo, i_hi] = self.bounds[k];
            // Entry: smallest (near − o) · inv over the lanes; exit: largest (far − o) · inv.
            if self.neg[k] {
                for c in 0..WIDTH {
                    let (near, far) = (n.hi[k][c] - o_lo, n.lo[k][c] - o_hi);
                    let tn = near * if near >= 0.0 { i_lo } else { i_hi };
                    let tf = far * if far < 0.0 { i_lo } else { i_hi };
                    enter[c] = max(enter[c], tn);
                    exit[c] = min(exit[c], tf);
                }
            } else {
                for c in 0..WIDTH {
                    let (near, far) = (n.lo[k][c] - o_hi, n.hi[k][c] - o_lo);
                    let tn = near * if near >= 0.0 { i_lo } else { i_hi };
                    let tf = far * if far >= 0.0 { i_hi } else { i_lo };
                    enter[c] = max(enter[c], tn);
                    exit[c] = min(exit[c], tf);
                }
            }
        }
        let mut m = 0;
        for c in 0..WIDTH {
            // A margin well above the lanes' rounding keeps the cull conservative.
            m |= (!beyond(enter[c], exit[c]) as u32) << c;
        }
        (enter, m & n.used)
    }
}

/// Bit per lane of the groups holding a lane of `lanes`: does the ray enter box `b` (lo.xyz,
/// hi.xyz) within (tmin, far)? The exit is pushed out by 2γ₃ (Ize 2013) so rounding never
/// culls a box a ray touches.
#[inline(always)]
fn slab<const K: u8>(p: &Packet, b: &[f32], lanes: Mask) -> Mask {
    let mut m = 0;
    for g in groups(lanes) {
        m |= slab_group::<K>(p, b, g) << (GROUP * g);
    }
    m
}

/// [`slab`] on group `g`.
#[inline(always)]
fn slab_group<const K: u8>(p: &Packet, b: &[f32], g: usize) -> Mask {
    let mut ok = [0u32; GROUP];
    for j in 0..GROUP {
        let i = GROUP * g + j;
        let plane = |k: usize, v: f32| p.plane::<K>(k, i, v);
        let (x0, x1) = (plane(0, b[0]), plane(0, b[3]));
        let (y0, y1) = (plane(1, b[1]), plane(1, b[4]));
        let (z0, z1) = (plane(2, b[2]), plane(2, b[5]));
        let enter = max(max(min(x0, x1), min(y0, y1)), max(min(z0, z1), p.tmin[i]));
        let exit = min(min(max(x0, x1), max(y0, y1)), max(z0, z1)) * 1.000_000_4;
        let exit = min(exit, p.far[i]);
        ok[j] = if enter <= exit { u32::MAX } else { 0 };
    }
    group_mask::<K>(&ok)
}

/// As [`slab`] for a packet whose directions share their signs: near and far planes are
/// known per axis, so no per-lane min/max sorts them.
#[inline(always)]
fn slab_ordered<const K: u8>(p: &Packet, b: &[f32], lanes: Mask) -> Mask {
    let near = |k: usize| if p.neg[k] { b[k + 3] } else { b[k] };
    let far = |k: usize| if p.neg[k] { b[k] } else { b[k + 3] };
    let (n, f) = ([near(0), near(1), near(2)], [far(0), far(1), far(2)]);
    let mut m = 0;
    for g in groups(lanes) {
        let mut ok = [0u32; GROUP];
        for j in 0..GROUP {
            let i = GROUP * g + j;
            let plane = |k: usize, v: f32| p.plane::<K>(k, i, v);
            let enter = max(max(plane(0, n[0]), plane(1, n[1])), max(plane(2, n[2]), p.tmin[i]));
            let exit = min(min(plane(0, f[0]), plane(1, f[1])), plane(2, f[2])) * 1.000_000_4;
            let exit = min(exit, p.far[i]);
            ok[j] = if enter <= exit { u32::MAX } else { 0 };
        }
        m |= group_mask::<K>(&ok) << (GROUP * g);
    }
    m
}
