// The watertight triangle test on a packet's groups, and the recording of closer hits.

/// The vertices relative to an origin and the three edge crosses: u for edge (b, c) (weight
/// of a), v for (c, a), w for (a, b). No fused products: a shared edge's crosses are exact
/// negations of each other.
#[inline(always)]
fn edge_crosses(tri: &Tri, o: [f32; 3]) -> ([f32; 3], [[f32; 3]; 3]) {
    let (ax, ay, az) = (tri.a[0] - o[0], tri.a[1] - o[1], tri.a[2] - o[2]);
    let (bx, by, bz) = (tri.b[0] - o[0], tri.b[1] - o[1], tri.b[2] - o[2]);
    let (cx, cy, cz) = (tri.c[0] - o[0], tri.c[1] - o[1], tri.c[2] - o[2]);
    let bc = [by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx];
    let ca = [cy * az - cz * ay, cz * ax - cx * az, cx * ay - cy * ax];
    let ab = [ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx];
    ([ax, ay, az], [bc, ca, ab])
}

/// Watertight test of triangle `slot` against the lanes of `lanes`' groups; records closer hits.
#[inline(always)]
fn triangle<const K: u8, const ANY: bool>(p: &mut Packet, tri: &Tri, slot: u32, lanes: Mask) -> bool {
    let mut hit = false;
    for g in groups(lanes) {
        let mut e = Edges::new(0.0);
        for j in 0..GROUP {
            let i = GROUP * g + j;
            let (a, c) = edge_crosses(tri, [p.o[0][i], p.o[1][i], p.o[2][i]]);
            e.num[j] = tri.n[0] * a[0] + tri.n[1] * a[1] + tri.n[2] * a[2];
            e.set::<K>(p, i, j, &c);
        }
        hit |= record::<K, ANY>(p, &e, &tri.n, slot, g);
    }
    hit
}

/// As [`triangle`] for a packet from one origin: the crosses are computed once, bit-identical
/// to the per-lane ones.
#[inline(always)]
fn triangle_from_origin<const K: u8, const ANY: bool>(p: &mut Packet, tri: &Tri, slot: u32, lanes: Mask) -> bool {
    let (a, c) = edge_crosses(tri, p.origin);
    let num = tri.n[0] * a[0] + tri.n[1] * a[1] + tri.n[2] * a[2];
    let mut hit = false;
    for g in groups(lanes) {
        let mut e = Edges::new(num);
        for j in 0..GROUP {
            e.set::<K>(p, GROUP * g + j, j, &c);
        }
        hit |= record::<K, ANY>(p, &e, &tri.n, slot, g);
    }
    hit
}

/// Per lane of a group: the edge functions d · cross and the plane distance's numerator
/// n · (v0 − o).
struct Edges {
    u: [f32; GROUP],
    v: [f32; GROUP],
    w: [f32; GROUP],
    num: [f32; GROUP],
}

impl Edges {
    #[inline(always)]
    fn new(num: f32) -> Edges {
        let z = [0.0; GROUP];
        Edges { u: z, v: z, w: z, num: [num; GROUP] }
    }

    /// Packet lane `i`'s three d · cross, stored at group lane `j`. Fusing is safe here: a
    /// fused multiply-add negates exactly with its operands, so a shared edge's values stay
    /// exact negations.
    #[inline(always)]
    fn set<const K: u8>(&mut self, p: &Packet, i: usize, j: usize, c: &[[f32; 3]; 3]) {
        let d = [p.d[0][i], p.d[1][i], p.d[2][i]];
        self.u[j] = dot::<K>(d, c[0]);
        self.v[j] = dot::<K>(d, c[1]);
        self.w[j] = dot::<K>(d, c[2]);
    }
}

/// The inside test on the edge functions' signs for group `g`; the plane distance t =
/// n · (v0 − o) / n · d, compared without a division (num · sign(det) against tmin · |det| and
/// far · |det|); only a group with a hit divides. Barycentrics are the edge functions over
/// their sum. True when a lane recorded a hit (the caller then refreshes `far_hi`, which may
/// lag: it only shrinks).
#[inline(always)]
fn record<const K: u8, const ANY: bool>(p: &mut Packet, e: &Edges, n: &[f32; 3], slot: u32, g: usize) -> bool {
    let mut ok = [0u32; GROUP];
    let mut dets = [0.0f32; GROUP];
    for j in 0..GROUP {
        let i = GROUP * g + j;
        let (u, v, w) = (e.u[j], e.v[j], e.w[j]);
        let det = dot::<K>([p.d[0][i], p.d[1][i], p.d[2][i]], *n);
        dets[j] = det;
        let num = if det < 0.0 { -e.num[j] } else { e.num[j] };
        let size = det.abs();
        let inside = (u >= 0.0 && v >= 0.0 && w >= 0.0) || (u <= 0.0 && v <= 0.0 && w <= 0.0);
        let hit = inside & (u + v + w != 0.0) & (det != 0.0) & (num > p.tmin[i] * size) & (num < p.far[i] * size);
        ok[j] = if hit { u32::MAX } else { 0 };
    }
    if group_mask::<K>(&ok) == 0 {
        return false;
    }
    let (mut t, mut u, mut v) = ([0.0; GROUP], [0.0; GROUP], [0.0; GROUP]);
    for j in 0..GROUP {
        let inv_sum = 1.0 / (e.u[j] + e.v[j] + e.w[j]);
        t[j] = e.num[j] / dets[j];
        u[j] = e.v[j] * inv_sum;
        v[j] = e.w[j] * inv_sum;
    }
    let at = GROUP * g;
    let bits = |a: &[f32; GROUP]| *bytemuck::cast_ref::<_, [u32; GROUP]>(a);
    update::<K>(bytemuck::cast_mut(&mut p.t), at, &bits(&t), &ok);
    update::<K>(bytemuck::cast_mut(&mut p.u), at, &bits(&u), &ok);
    update::<K>(bytemuck::cast_mut(&mut p.v), at, &bits(&v), &ok);
    let far = if ANY { [f32::NEG_INFINITY; GROUP] } else { t };
    update::<K>(bytemuck::cast_mut(&mut p.far), at, &bits(&far), &ok);
    update::<K>(&mut p.prim, at, &[slot; GROUP], &ok);
    true
}
