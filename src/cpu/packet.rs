//! The native CPU cast backend: coherent packets of 64 rays traverse an eight-wide BVH
//! together (Wald, Slusallek, Benthin, Wagner 2001), one SIMD lane per ray, on all cores.
//!
//! A packet is an 8 × 8 image tile, four groups of 16 lanes (4 × 4 blocks), one 512-bit
//! register of f32 per group and quantity. The tree is the run's BVH2 collapsed to nodes of up
//! to eight children, their boxes stored axis by axis. At an inner node, interval arithmetic
//! over the lanes (the packet's frustum, as in Embree's coherent path) bounds every child's
//! entry at once and culls those no lane can enter; a remaining child is entered as soon as the
//! first live lane enters it, else when any later lane does. The entered children are visited
//! nearest bound first, and a child whose bound lies beyond every lane's closest hit is dropped
//! when it comes off the stack. So a camera tile or a lidar's neighbouring beams share the
//! whole walk. At a leaf, every lane's entry is tested and the triangles only on the groups
//! holding a lane that enters: far away, where a tile spreads over many small triangles, a
//! leaf costs one group's tests rather than four. The kernel is written once over lane arrays
//! and compiled three times, for AVX-512, for AVX2 + FMA and for the baseline ISA; the best one
//! this CPU runs is chosen at start-up. On AVX2 and AVX-512, a packet whose rows of four lanes
//! are four consecutive rays (an image tile's block rows, a run of a linear batch) loads its
//! rays and stores its hits as whole 32-byte records, through transposes.
//!
//! The triangle test is watertight like the WGSL one: the three edge functions are Plücker
//! products d · ((p − o) × (q − o)), and a shared edge gives its two triangles exactly negated
//! values, so a ray through the edge hits at least one of them. Crosses are computed without
//! fused multiply-adds to keep that negation exact.

use std::mem::MaybeUninit;

use glam::Vec3A;
use rayon::prelude::*;

use crate::accel::Accel;
use crate::error::{Error, Result};
use crate::layout::{GpuHit, GpuRay, NO_HIT};
use crate::rays::{Layout, Query};

/// Rays per packet: an 8 × 8 image tile, four 512-bit registers of f32 per quantity.
pub const LANES: usize = 64;
/// One bit per lane.
type Mask = u64;
/// Packets per rayon task for linear batches.
const PACKETS_PER_TASK: usize = 8;

type Fx = [f32; LANES];

/// Kernel variants (the `K` parameter): baseline ISA, AVX2 + FMA, AVX-512.
const BASE: u8 = 0;
const AVX2: u8 = 1;
const AVX512: u8 = 2;

/// Lanes per group: one 512-bit register of f32. The kernel works on a packet's groups one at a
/// time and skips those with no lane in play, so a packet that fans out at the leaves (a wide
/// tile far away, a scan's far beams) pays for the groups its rays are in, not for all four.
const GROUP: usize = 16;
/// Groups per packet.
const GROUPS: usize = LANES / GROUP;

/// The non-empty groups of `m`, in lane order.
#[inline(always)]
fn groups(m: Mask) -> impl Iterator<Item = usize> {
    (0..GROUPS).filter(move |&g| (m >> (GROUP * g)) as u16 != 0)
}

/// Bit per lane of one group's `ok` (all ones or zero per lane): one mask instruction on
/// AVX-512, sign moves elsewhere. Inlined into the variant's entry point, which enables the
/// features.
#[inline(always)]
fn group_mask<const K: u8>(ok: &[u32; GROUP]) -> Mask {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        let ptr = ok.as_ptr();
        // SAFETY: the loads stay inside `ok`'s 16 lanes (unaligned loads); the AVX-512 and AVX2
        // forms run only inside entry points that enable those features (K says which), and
        // SSE is part of the x86-64 baseline.
        unsafe {
            if K == AVX512 {
                _mm512_movepi32_mask(_mm512_loadu_si512(ptr.cast())) as Mask
            } else if K == AVX2 {
                let lo = _mm256_movemask_ps(_mm256_loadu_ps(ptr.cast())) as Mask;
                let hi = _mm256_movemask_ps(_mm256_loadu_ps(ptr.add(8).cast())) as Mask;
                lo | hi << 8
            } else {
                let q = |k: usize| _mm_movemask_ps(_mm_loadu_ps(ptr.add(4 * k).cast())) as Mask;
                q(0) | q(1) << 4 | q(2) << 8 | q(3) << 12
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    ok.iter().enumerate().fold(0, |m, (i, &v)| m | ((v & 1) as Mask) << i)
}

/// Lanes `at..at + GROUP` of `dst` take `new` where `mask` is all ones: a blend and a whole
/// store. Written as a select of `dst` on itself, it would compile to a masked store, slow on
/// AMD's Zen 3 (the hit updates' masked stores took 13–24 % of a cast there).
#[inline(always)]
fn update<const K: u8>(dst: &mut [u32; LANES], at: usize, new: &[u32; GROUP], mask: &[u32; GROUP]) {
    let dst: &mut [u32; GROUP] = (&mut dst[at..at + GROUP]).try_into().expect("a group is GROUP lanes");
    #[cfg(target_arch = "x86_64")]
    if K > BASE {
        use std::arch::x86_64::*;
        // SAFETY: the loads and stores stay inside the 16 lanes of `dst`, `new` and `mask`
        // (unaligned); AVX runs only inside entry points that enable it (K says which).
        unsafe {
            for h in [0, 8] {
                let m = _mm256_loadu_ps(mask.as_ptr().add(h).cast());
                let (old, new) =
                    (_mm256_loadu_ps(dst.as_ptr().add(h).cast()), _mm256_loadu_ps(new.as_ptr().add(h).cast()));
                // Volatile, or the compiler folds the blend back into a masked store (as a
                // [u32; 8], whose alignment `dst` has; `__m256` asks for 32 bytes).
                let lanes = std::mem::transmute::<__m256, [u32; 8]>(_mm256_blendv_ps(old, new, m));
                std::ptr::write_volatile(dst.as_mut_ptr().add(h).cast::<[u32; 8]>(), lanes);
            }
        }
        return;
    }
    for j in 0..GROUP {
        dst[j] = select(mask[j], new[j], dst[j]);
    }
}

/// Group `g` of a packet-wide array.
#[inline(always)]
fn group<T>(a: &[T; LANES], g: usize) -> &[T; GROUP] {
    a[GROUP * g..][..GROUP].try_into().expect("a group is GROUP lanes")
}

/// Bit per lane of `ok`, all groups.
#[inline(always)]
fn lane_mask<const K: u8>(ok: &[u32; LANES]) -> Mask {
    let mut m = 0;
    for g in 0..GROUPS {
        m |= group_mask::<K>(group(ok, g)) << (GROUP * g);
    }
    m
}

/// Children per node: the packet's interval bounds are tested on all of them at once.
const WIDTH: usize = 8;

/// Up to eight child boxes, structure of arrays (one vector operation takes a bound of all
/// eight), and their references: 256 bytes, four cache lines.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Node {
    /// Per axis, the children's lower bounds.
    lo: [[f32; WIDTH]; 3],
    /// Per axis, the children's upper bounds.
    hi: [[f32; WIDTH]; 3],
    /// Per child: node index (inner child) or first triangle (leaf child).
    index: [u32; WIDTH],
    /// Per child: triangle count, 0 for an inner child.
    count: [u16; WIDTH],
    /// Bit per child slot in use.
    used: u32,
}

impl Node {
    /// A node with no child.
    const EMPTY: Node = Node {
        lo: [[f32::INFINITY; WIDTH]; 3],
        hi: [[f32::NEG_INFINITY; WIDTH]; 3],
        index: [0; WIDTH],
        count: [0; WIDTH],
        used: 0,
    };

    /// Child `c`'s box: lo.xyz, hi.xyz.
    #[inline(always)]
    fn child_box(&self, c: usize) -> [f32; 6] {
        [self.lo[0][c], self.lo[1][c], self.lo[2][c], self.hi[0][c], self.hi[1][c], self.hi[2][c]]
    }
}

/// A subtree or leaf still to visit: the lanes that may enter it (a leaf's are exact, an
/// inner node's are those from its first entering lane on) and the packet's lower bound on
/// their entry distance, by which it is culled once every lane has a closer hit.
#[derive(Debug, Clone, Copy)]
struct Item {
    lanes: Mask,
    /// Node index (inner) or first triangle (leaf).
    index: u32,
    /// Triangle count, 0 for an inner node.
    count: u32,
    dist: f32,
}

impl Item {
    const ROOT: Item = Item { lanes: 0, index: 0, count: 0, dist: f32::NEG_INFINITY };
}

/// A triangle in leaf order, 64 bytes: vertices, the unit normal of (v1 − v0) × (v2 − v0) (the
/// plane of the distance test and the hit's normal), the scene index and the material, so that
/// a hit's record reads no other line.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Tri {
    a: [f32; 3],
    b: [f32; 3],
    c: [f32; 3],
    n: [f32; 3],
    prim: u32,
    material: u32,
}

impl Tri {
    /// Scene triangle `prim`, of material `material`.
    fn new(t: &obvhs::triangle::Triangle, prim: u32, material: u32) -> Tri {
        let n = (t.v1 - t.v0).cross(t.v2 - t.v0).normalize_or_zero();
        Tri { a: t.v0.into(), b: t.v1.into(), c: t.v2.into(), n: n.into(), prim, material }
    }
}

/// Instruction sets the kernel is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 F/VL/DQ/BW with FMA.
    Avx512,
    /// AVX2 with FMA.
    Avx2,
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
}

impl Isa {
    /// The best set this CPU runs.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512vl")
                && std::is_x86_feature_detected!("avx512dq")
                && std::is_x86_feature_detected!("avx512bw")
                && std::is_x86_feature_detected!("fma")
            {
                return Isa::Avx512;
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "baseline",
        }
    }
}

/// An entry point compiled with `$features` that runs kernel variant `$k` (the whole task, so
/// that everything it inlines is compiled for those features too).
macro_rules! isa_entry {
    ($name:ident, $features:literal, $k:expr) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name<P: Iterator<Item = [u32; LANES]>>(
            &self,
            rays: &[GpuRay],
            out: &mut [MaybeUninit<GpuHit>],
            any: bool,
            packets: P,
            stack: &mut [Item],
        ) {
            self.run_with::<{ $k }, P>(rays, out, any, packets, stack)
        }
    };
}

/// The packet traversal's scene: nodes, triangles in leaf order, and their scene indices.
pub struct PacketBvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
    stack: usize,
    isa: Isa,
    /// Packets whose rows are runs of consecutive rays load and store whole records by SIMD
    /// transposes (AVX2, AVX-512); false: lane by lane (tests pin the transposes to it).
    records: bool,
}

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

impl PacketBvh {
    /// Re-packs `accel`'s BVH2 for packets; `material` gives each scene triangle's material.
    pub fn new(accel: &Accel, material: &[u32]) -> Result<PacketBvh> {
        let bvh = &accel.bvh2;
        let inner = bvh.nodes.iter().filter(|n| !n.is_leaf()).count().max(1);
        let mut packer =
            Packer { accel, nodes: Vec::with_capacity(inner), order: Vec::with_capacity(bvh.primitive_indices.len()) };
        if bvh.nodes[0].is_leaf() {
            // A one-leaf tree: a root whose only child is the leaf.
            packer.nodes.push(Node::EMPTY);
            let leaf = packer.child(0)?;
            packer.set(0, 0, leaf);
        } else {
            packer.inner(0)?;
        }
        let Packer { nodes, order, .. } = packer;
        // The triangles in leaf order, written on all cores (as are their pages' first touches).
        let mut tris = Vec::with_capacity(order.len());
        order
            .par_iter()
            .map(|&p| Tri::new(&accel.triangles[p as usize], p, material.get(p as usize).copied().unwrap_or(0)))
            .collect_into_vec(&mut tris);
        // Each level down pushes at most WIDTH − 1 items and pops one.
        let stack = WIDTH * (accel.stats.max_depth + 2);
        Ok(PacketBvh { nodes, tris, stack, isa: Isa::detect(), records: true })
    }

    /// Runs the kernel with instruction set `isa` instead of the detected one (tests compare
    /// them). Fails when this CPU lacks it.
    pub fn with_isa(mut self, isa: Isa) -> Result<PacketBvh> {
        let detected = Isa::detect();
        let runs = match isa {
            Isa::Avx512 => detected == Isa::Avx512,
            Isa::Avx2 => detected != Isa::Baseline,
            Isa::Baseline => true,
        };
        if !runs {
            return Err(Error::Limit(format!("this CPU does not run the {} kernel", isa.name())));
        }
        self.isa = isa;
        Ok(self)
    }

    /// Loads rays and stores hits lane by lane, never by whole-record transposes: the same
    /// hits, bit for bit (tests compare the two).
    pub fn lane_by_lane(mut self) -> PacketBvh {
        self.records = false;
        self
    }

    /// Casts `rays` laid out as `layout` on all cores; the hits replace `out`'s contents.
    pub fn cast_into(&self, rays: &[GpuRay], query: Query, layout: Layout, out: &mut Vec<GpuHit>) {
        out.clear();
        out.reserve(rays.len());
        self.cast_uninit(rays, query, layout, &mut out.spare_capacity_mut()[..rays.len()]);
        // SAFETY: `cast_uninit` wrote all rays.len() elements.
        unsafe { out.set_len(rays.len()) };
    }

    /// Casts `rays` into `out` (one hit per ray, `out.len() == rays.len()`).
    pub fn cast_slice(&self, rays: &[GpuRay], query: Query, layout: Layout, out: &mut [GpuHit]) {
        assert_eq!(rays.len(), out.len(), "one hit per ray");
        // SAFETY: MaybeUninit<GpuHit> has GpuHit's layout, and `cast_uninit` only writes whole,
        // valid hits into it.
        let out = unsafe { &mut *(out as *mut [GpuHit] as *mut [MaybeUninit<GpuHit>]) };
        self.cast_uninit(rays, query, layout, out);
    }

    /// Writes every element of `spare` (`spare.len() == rays.len()`).
    fn cast_uninit(&self, rays: &[GpuRay], query: Query, layout: Layout, spare: &mut [MaybeUninit<GpuHit>]) {
        match layout {
            Layout::Image { width, tile_width } if width >= tile_width && tile_width >= 1 => {
                let (w, tw) = (width as usize, (tile_width as usize).min(LANES));
                let th = LANES / tw;
                // One task per band of `th` image rows: a contiguous run of the batch.
                // Each lane's column and row in its tile, and its offset from the tile's corner
                // (`u32::MAX` for the lanes past a tile of `tw` × `th`, when `tw` does not
                // divide the packet).
                let place: [(usize, usize); LANES] = std::array::from_fn(|lane| tile_lane(tw, lane));
                let offset: [u32; LANES] = std::array::from_fn(|lane| match place[lane] {
                    (x, y) if y < th => (y * w + x) as u32,
                    _ => u32::MAX,
                });
                spare.par_chunks_mut(w * th).zip(rays.par_chunks(w * th)).for_each(|(o, r)| {
                    let full = r.len() == w * th;
                    // Columns past the last ray (a width beyond the batch) hold no packet.
                    let tiles = (0..w.min(r.len()).div_ceil(tw)).map(|tx| {
                        let corner = (tx * tw) as u32;
                        if full && (tx + 1) * tw <= w {
                            offset.map(|d| d.saturating_add(corner))
                        } else {
                            // A tile at the right edge or in the last, short band.
                            std::array::from_fn(|lane| {
                                let (x, y) = (tx * tw + place[lane].0, place[lane].1);
                                if x < w && y < th && y * w + x < r.len() {
                                    (y * w + x) as u32
                                } else {
                                    u32::MAX
                                }
                            })
                        }
                    });
                    self.run(r, o, query, tiles);
                });
            }
            _ => {
                let span = LANES * PACKETS_PER_TASK;
                spare.par_chunks_mut(span).zip(rays.par_chunks(span)).for_each(|(o, r)| {
                    let packets = (0..r.len().div_ceil(LANES)).map(|p| {
                        std::array::from_fn(|lane| {
                            let i = p * LANES + lane;
                            if i < r.len() {
                                i as u32
                            } else {
                                u32::MAX
                            }
                        })
                    });
                    self.run(r, o, query, packets);
                });
            }
        }
        // Every index below rays.len() belongs to exactly one packet lane of exactly one task
        // (the chunks partition the batch; the lane maps cover each chunk), and `run` writes
        // every lane's hit, so all rays.len() elements are written.
    }

    /// Traces the packets of one task: `packets` maps lanes to indices into `rays` / `out`.
    fn run<P: Iterator<Item = [u32; LANES]>>(
        &self,
        rays: &[GpuRay],
        out: &mut [MaybeUninit<GpuHit>],
        query: Query,
        packets: P,
    ) {
        let mut stack = vec![Item::ROOT; self.stack];
        let any = query == Query::Any;
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa` is Avx512 only when `Isa::detect` found every feature enabled here.
            Isa::Avx512 => unsafe { self.run_avx512(rays, out, any, packets, &mut stack) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX2 and FMA.
            Isa::Avx2 => unsafe { self.run_avx2(rays, out, any, packets, &mut stack) },
            _ => self.run_with::<BASE, P>(rays, out, any, packets, &mut stack),
        }
    }

    isa_entry!(run_avx512, "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma,bmi1,bmi2,popcnt", AVX512);
    isa_entry!(run_avx2, "avx2,fma,bmi1,bmi2,popcnt", AVX2);

    /// Set-up, traversal and write-out of every packet, inlined into the ISA's entry point.
    #[inline(always)]
    fn run_with<const K: u8, P: Iterator<Item = [u32; LANES]>>(
        &self,
        rays: &[GpuRay],
        out: &mut [MaybeUninit<GpuHit>],
        any: bool,
        packets: P,
        stack: &mut [Item],
    ) {
        let p = &mut Packet::empty();
        for index in packets {
            p.load::<K>(rays, index, self.records);
            if p.live == 0 {
                // Absent or disabled rays only: all misses.
            } else if any {
                self.trace::<K, true>(p, stack);
            } else {
                self.trace::<K, false>(p, stack);
            }
            #[cfg(target_arch = "x86_64")]
            if p.rows && out.len() == rays.len() {
                // SAFETY: as for the gather in `load`, with `out` as long as `rays`.
                unsafe { transpose::scatter::<K>(self, p, out) };
                continue;
            }
            for lane in 0..LANES {
                let i = p.index[lane];
                if i != u32::MAX {
                    out[i as usize].write(self.hit(p, lane));
                }
            }
        }
    }

    /// The traversal: at an inner node the packet's interval bounds cull the children no lane
    /// can enter, all eight at once; each remaining child is entered when its first lane does,
    /// or else when any later lane does, and the entered ones are visited nearest bound first.
    /// Leaves test their triangles on the groups holding an entering lane. `ANY` retires a lane
    /// at its first hit.
    #[inline(always)]
    fn trace<const K: u8, const ANY: bool>(&self, p: &mut Packet, stack: &mut [Item]) {
        let mut sp = 0usize;
        let mut cur = Item { lanes: Mask::MAX << p.first, ..Item::ROOT };
        loop {
            if cur.count == 0 {
                let n = &self.nodes[cur.index as usize];
                let (enter, mut candidates) = p.frustum(n);
                let first = cur.lanes.trailing_zeros();
                // The entered children, nearest bound last.
                let mut found = [Item::ROOT; WIDTH];
                let mut k = 0;
                while candidates != 0 {
                    let c = candidates.trailing_zeros() as usize;
                    candidates &= candidates - 1;
                    let b = n.child_box(c);
                    let (index, count) = (n.index[c], n.count[c] as u32);
                    let lanes = if count == 0 {
                        let Some(f) = p.enters::<K>(&b, first) else { continue };
                        prefetch_lines(self.nodes.as_ptr().wrapping_add(index as usize), 4);
                        Mask::MAX << f
                    } else {
                        let m = p.entering::<K>(&b, first);
                        if m == 0 {
                            continue;
                        }
                        prefetch_lines(self.tris.as_ptr().wrapping_add(index as usize), count as usize);
                        m
                    };
                    let item = Item { lanes, index, count, dist: enter[c] };
                    let mut j = k;
                    while j > 0 && found[j - 1].dist < item.dist {
                        found[j] = found[j - 1];
                        j -= 1;
                    }
                    found[j] = item;
                    k += 1;
                }
                if k > 0 {
                    stack[sp..sp + k - 1].copy_from_slice(&found[..k - 1]);
                    sp += k - 1;
                    cur = found[k - 1];
                    continue;
                }
            } else {
                let start = cur.index as usize;
                let mut hit = false;
                for s in start..start + cur.count as usize {
                    hit |= if p.same_origin {
                        triangle_from_origin::<K, ANY>(p, &self.tris[s], s as u32, cur.lanes)
                    } else {
                        triangle::<K, ANY>(p, &self.tris[s], s as u32, cur.lanes)
                    };
                }
                if hit {
                    p.far_hi = hmax(&p.far);
                    if ANY && p.far_hi == f32::NEG_INFINITY {
                        return;
                    }
                }
            }
            // The nearest item not yet behind every lane's closest hit.
            loop {
                if sp == 0 {
                    return;
                }
                sp -= 1;
                cur = stack[sp];
                if !beyond(cur.dist, p.far_hi) {
                    break;
                }
            }
        }
    }

    /// Lane `lane`'s hit record (leaf slot → scene triangle, facing normal, material).
    #[inline(always)]
    fn hit(&self, p: &Packet, lane: usize) -> GpuHit {
        let slot = p.prim[lane];
        if slot == NO_HIT {
            return GpuHit::MISS;
        }
        let tri = &self.tris[slot as usize];
        let prim = tri.prim;
        let n = Vec3A::from(tri.n);
        let d = Vec3A::new(p.d[0][lane], p.d[1][lane], p.d[2][lane]);
        let n = if n.dot(d) > 0.0 { -n } else { n };
        GpuHit { t: p.t[lane], prim, u: p.u[lane], v: p.v[lane], normal: n.into(), material: tri.material }
    }
}

/// Column and row of `lane` in a tile `width` lanes wide. Where the tile divides into 4 × 4
/// blocks, each group of 16 lanes is one block (row-major block order), so that a leaf met by
/// a corner of the tile costs one group's tests; otherwise the lanes run row by row.
#[inline(always)]
fn tile_lane(width: usize, lane: usize) -> (usize, usize) {
    const SIDE: usize = 4;
    let height = LANES / width;
    if width % SIDE == 0 && height % SIDE == 0 {
        let (g, l) = (lane / GROUP, lane % GROUP);
        let blocks = width / SIDE;
        ((g % blocks) * SIDE + l % SIDE, (g / blocks) * SIDE + l / SIDE)
    } else {
        (lane % width, lane / width)
    }
}

/// A packed child: its box (lo.xyz, hi.xyz), node index or first triangle, triangle count.
type Child = ([f32; 6], u32, u16);

/// Re-packs the obvhs BVH2 as an eight-wide tree, depth first: a subtree's nodes and its
/// leaves' triangles lie together in memory.
struct Packer<'a> {
    accel: &'a Accel,
    nodes: Vec<Node>,
    /// Scene index of each triangle slot, in leaf order.
    order: Vec<u32>,
}

impl Packer<'_> {
    fn aabb(&self, i: usize) -> [f32; 6] {
        let a = &self.accel.bvh2.nodes[i].aabb;
        [a.min.x, a.min.y, a.min.z, a.max.x, a.max.y, a.max.z]
    }

    /// Packs obvhs inner node `i` at the next free slot; returns the slot. Its children are
    /// the BVH2 subtree's frontier grown from `i`'s two by opening the inner child of largest
    /// surface area until there are eight or only leaves (the usual collapse of a binary tree
    /// into a wide one).
    fn inner(&mut self, i: usize) -> Result<u32> {
        let slot = self.nodes.len();
        self.nodes.push(Node::EMPTY);
        let bvh = &self.accel.bvh2.nodes;
        let f = bvh[i].first_index as usize;
        let (mut kids, mut n) = ([0usize; WIDTH], 2);
        (kids[0], kids[1]) = (f, f + 1);
        while n < WIDTH {
            let open = kids[..n]
                .iter()
                .enumerate()
                .filter(|&(_, &k)| !bvh[k].is_leaf())
                .max_by(|a, b| bvh[*a.1].aabb.half_area().total_cmp(&bvh[*b.1].aabb.half_area()));
            let Some((j, &k)) = open else { break };
            let g = bvh[k].first_index as usize;
            kids.copy_within(j + 1..n, j + 2);
            (kids[j], kids[j + 1]) = (g, g + 1);
            n += 1;
        }
        for (c, &k) in kids[..n].iter().enumerate() {
            let child = self.child(k)?;
            self.set(slot, c, child);
        }
        Ok(slot as u32)
    }

    /// Writes `child` into slot `c` of node `slot`.
    fn set(&mut self, slot: usize, c: usize, (b, index, count): Child) {
        let n = &mut self.nodes[slot];
        for k in 0..3 {
            n.lo[k][c] = b[k];
            n.hi[k][c] = b[k + 3];
        }
        n.index[c] = index;
        n.count[c] = count;
        n.used |= 1 << c;
    }

    /// Packs obvhs node `i` as a child: a leaf's triangles are appended, an inner node packed.
    fn child(&mut self, i: usize) -> Result<Child> {
        let b = self.aabb(i);
        let n = &self.accel.bvh2.nodes[i];
        if !n.is_leaf() {
            return Ok((b, self.inner(i)?, 0));
        }
        let count = u16::try_from(n.prim_count)
            .map_err(|_| Error::Limit(format!("a BVH leaf holds {} triangles: at most 65535", n.prim_count)))?;
        let first = self.order.len() as u32;
        let range = n.first_index as usize..(n.first_index + n.prim_count) as usize;
        self.order.extend_from_slice(&self.accel.bvh2.primitive_indices[range]);
        Ok((b, first, count))
    }
}

/// a · b, fused on the variants with FMA.
#[inline(always)]
fn dot<const K: u8>(a: [f32; 3], b: [f32; 3]) -> f32 {
    if K > BASE {
        a[0].mul_add(b[0], a[1].mul_add(b[1], a[2] * b[2]))
    } else {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
}

/// Asks for the cache line at `ptr` (a hint: never faults, whatever the address).
#[inline(always)]
fn prefetch<T>(ptr: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that never faults, even for an invalid address; SSE is part
    // of the x86-64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(ptr.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = ptr;
}

/// Asks for `lines` cache lines of `T` from `ptr` on (64-byte `T`s or wider).
#[inline(always)]
fn prefetch_lines<T>(ptr: *const T, lines: usize) {
    for j in 0..lines {
        prefetch(ptr.cast::<u8>().wrapping_add(64 * j));
    }
}

/// Whether a subtree whose entry is bounded below by `dist` lies beyond `far` (every lane's
/// closest hit), with the interval cull's margin.
#[inline(always)]
fn beyond(dist: f32, far: f32) -> bool {
    dist - far > 1e-5 * (dist.abs() + far.abs()) + 1e-12
}

/// `a`'s bits where `mask`'s are set, `b`'s elsewhere: free of branches.
#[inline(always)]
fn select(mask: u32, a: u32, b: u32) -> u32 {
    a & mask | b & !mask
}

/// `a` where `mask` is all ones, `b` where it is zero.
#[inline(always)]
fn pick(mask: u32, a: f32, b: f32) -> f32 {
    f32::from_bits(select(mask, a.to_bits(), b.to_bits()))
}

/// Reciprocal that keeps 0 · inf out of the slab test (as `safe_inv` in the WGSL core).
#[inline(always)]
fn safe_inv(x: f32) -> f32 {
    let big = if x >= 0.0 { 1e30 } else { -1e30 };
    let inv = 1.0 / x;
    if x.abs() < 1e-30 {
        big
    } else {
        inv
    }
}

#[inline(always)]
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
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
        let mut same_o = [u32::MAX; LANES];
        let mut same_s = [[0u32; LANES]; 3];
        for k in 0..3 {
            for i in 0..LANES {
                let o = pick(ok[i], raw.o[k][i], lo[k]);
                let d = pick(ok[i], raw.d[k][i], ld[k]);
                let inv = safe_inv(d);
                p.o[k][i] = o;
                p.d[k][i] = d;
                p.inv[k][i] = inv;
                p.oinv[k][i] = o * inv;
                same_o[i] &= if o == lo[k] { u32::MAX } else { 0 };
                same_s[k][i] = if (d < 0.0) == (ld[k] < 0.0) { u32::MAX } else { 0 };
            }
        }
        for i in 0..LANES {
            p.tmin[i] = pick(ok[i], raw.tmin[i], 0.0);
            p.far[i] = pick(ok[i], raw.tmax[i], f32::NEG_INFINITY);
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
        p.live = live;
        p.first = lead as u32;
        for k in 0..3 {
            let (o_lo, o_hi) = if p.same_origin { (lo[k], lo[k]) } else { (hmin(&p.o[k]), hmax(&p.o[k])) };
            p.bounds[k] = [o_lo, o_hi, hmin(&p.inv[k]), hmax(&p.inv[k])];
        }
        p.tmin_lo = hmin(&p.tmin);
        p.far_hi = hmax(&p.far);
    }
}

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

/// Smallest lane value (a halving tree, so that each step is one vector operation).
#[inline(always)]
fn hmin(v: &Fx) -> f32 {
    reduce(v, min)
}

/// Largest lane value.
#[inline(always)]
fn hmax(v: &Fx) -> f32 {
    reduce(v, max)
}

#[inline(always)]
fn reduce(v: &Fx, op: impl Fn(f32, f32) -> f32) -> f32 {
    let mut a = *v;
    let mut n = LANES;
    while n > 1 {
        n /= 2;
        for i in 0..n {
            a[i] = op(a[i], a[i + n]);
        }
    }
    a[0]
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

/// AVX-512 transposes between the batch's 32-byte records and the packet's lanes: a group's
/// 16 lanes are four rows of four consecutive records, eight 64-byte loads or stores, and 24
/// two-source permutes turn them into the eight fields' registers or back.
#[cfg(target_arch = "x86_64")]
mod transpose {
    use std::arch::x86_64::*;
    use std::mem::MaybeUninit;

    use super::{Gathered, Packet, PacketBvh, AVX512, GROUP, GROUPS, LANES, NO_HIT};
    use crate::layout::{GpuHit, GpuRay};

    /// Permute indices, per step and output half, of the records-to-fields transpose. A
    /// lane j of a group is row j / 4, column j % 4; a record has eight fields.
    /// Step 1, per row: (columns 0–1, columns 2–3) → (fields 0–3, fields 4–7) of the 4 columns.
    /// Step 2, per pair of rows: (row 2s, row 2s + 1) → (fields 0–1, fields 2–3) of both.
    /// Step 3: (rows 0–1, rows 2–3) → (field 0, field 1) of all 16 lanes.
    const fn forward(step: usize, h: usize) -> [i32; 16] {
        let mut idx = [0i32; 16];
        let mut e = 0;
        while e < 16 {
            idx[e] = match step {
                1 => {
                    let (c, f) = (e / 4, 4 * h + e % 4);
                    if c < 2 {
                        c * 8 + f
                    } else {
                        16 + (c - 2) * 8 + f
                    }
                }
                2 => (e / 8) * 16 + ((e / 2) % 4) * 4 + 2 * h + e % 2,
                _ => {
                    let (r, c) = (e / 4, e % 4);
                    (r / 2) * 16 + (r % 2) * 8 + c * 2 + h
                }
            } as i32;
            e += 1;
        }
        idx
    }

    /// The inverse steps, fields to records (step 3 first).
    const fn inverse(step: usize, h: usize) -> [i32; 16] {
        let mut idx = [0i32; 16];
        let mut e = 0;
        while e < 16 {
            idx[e] = match step {
                3 => {
                    let (rr, c, f) = (e / 8, (e / 2) % 4, e % 2);
                    f * 16 + (2 * h + rr) * 4 + c
                }
                2 => {
                    let (c, f) = (e / 4, e % 4);
                    if f < 2 {
                        h * 8 + c * 2 + f
                    } else {
                        16 + h * 8 + c * 2 + f - 2
                    }
                }
                _ => {
                    let (c, f) = (2 * h + e / 8, e % 8);
                    if f < 4 {
                        c * 4 + f
                    } else {
                        16 + c * 4 + f - 4
                    }
                }
            } as i32;
            e += 1;
        }
        idx
    }

    const F: [[[i32; 16]; 2]; 3] =
        [[forward(1, 0), forward(1, 1)], [forward(2, 0), forward(2, 1)], [forward(3, 0), forward(3, 1)]];
    const I: [[[i32; 16]; 2]; 3] =
        [[inverse(1, 0), inverse(1, 1)], [inverse(2, 0), inverse(2, 1)], [inverse(3, 0), inverse(3, 1)]];

    /// [`gather_rows`] of kernel variant `K` (AVX2 or AVX-512).
    ///
    /// # Safety
    /// As [`gather_rows`], on a CPU that runs variant `K`.
    #[inline(always)]
    pub(super) unsafe fn gather<const K: u8>(index: &[u32; LANES], rays: &[GpuRay], raw: &mut Gathered) {
        if K == AVX512 {
            gather_rows(index, rays, raw)
        } else {
            avx2::gather_rows(index, rays, raw)
        }
    }

    /// [`scatter_rows`] of kernel variant `K` (AVX2 or AVX-512).
    ///
    /// # Safety
    /// As [`scatter_rows`], on a CPU that runs variant `K`.
    #[inline(always)]
    pub(super) unsafe fn scatter<const K: u8>(bvh: &PacketBvh, p: &Packet, out: &mut [MaybeUninit<GpuHit>]) {
        if K == AVX512 {
            scatter_rows(bvh, p, out)
        } else {
            avx2::scatter_rows(bvh, p, out)
        }
    }

    #[inline(always)]
    unsafe fn idx(v: &[i32; 16]) -> __m512i {
        _mm512_loadu_si512(v.as_ptr().cast())
    }

    /// Eight 16-dword registers, two records each (rows 0–3, columns 0–1 then 2–3), to the
    /// eight fields' registers.
    #[inline(always)]
    unsafe fn to_fields(rec: [__m512; 8]) -> [__m512; 8] {
        let p = |k: usize, r: usize| _mm512_permutex2var_ps(rec[2 * r], idx(&F[0][k]), rec[2 * r + 1]);
        let half = [[p(0, 0), p(0, 1), p(0, 2), p(0, 3)], [p(1, 0), p(1, 1), p(1, 2), p(1, 3)]];
        let mut f = [_mm512_setzero_ps(); 8];
        for (x, rows) in half.iter().enumerate() {
            for h in 0..2 {
                let q = |s: usize| _mm512_permutex2var_ps(rows[2 * s], idx(&F[1][h]), rows[2 * s + 1]);
                let (u, v) = (q(0), q(1));
                f[4 * x + 2 * h] = _mm512_permutex2var_ps(u, idx(&F[2][0]), v);
                f[4 * x + 2 * h + 1] = _mm512_permutex2var_ps(u, idx(&F[2][1]), v);
            }
        }
        f
    }

    /// The inverse of [`to_fields`].
    #[inline(always)]
    unsafe fn to_records(f: [__m512; 8]) -> [__m512; 8] {
        let mut half = [[_mm512_setzero_ps(); 4]; 2];
        for (x, rows) in half.iter_mut().enumerate() {
            let mut pair = [[_mm512_setzero_ps(); 2]; 2];
            for (h, pr) in pair.iter_mut().enumerate() {
                let (lo, hi) = (f[4 * x + 2 * h], f[4 * x + 2 * h + 1]);
                pr[0] = _mm512_permutex2var_ps(lo, idx(&I[2][0]), hi);
                pr[1] = _mm512_permutex2var_ps(lo, idx(&I[2][1]), hi);
            }
            for s in 0..2 {
                for rr in 0..2 {
                    rows[2 * s + rr] = _mm512_permutex2var_ps(pair[0][s], idx(&I[1][rr]), pair[1][s]);
                }
            }
        }
        let mut rec = [_mm512_setzero_ps(); 8];
        for r in 0..4 {
            rec[2 * r] = _mm512_permutex2var_ps(half[0][r], idx(&I[0][0]), half[1][r]);
            rec[2 * r + 1] = _mm512_permutex2var_ps(half[0][r], idx(&I[0][1]), half[1][r]);
        }
        rec
    }

    /// Loads the packet's rays (origin, tmin, direction, tmax) by rows of four records.
    ///
    /// # Safety
    /// Each row of four lanes must index four consecutive rays of `rays`, and the CPU must run
    /// AVX-512 F.
    #[inline(always)]
    pub(super) unsafe fn gather_rows(index: &[u32; LANES], rays: &[GpuRay], raw: &mut Gathered) {
        let base = rays.as_ptr().cast::<f32>();
        for g in 0..GROUPS {
            let mut rec = [_mm512_setzero_ps(); 8];
            for r in 0..4 {
                let start = index[GROUP * g + 4 * r] as usize;
                rec[2 * r] = _mm512_loadu_ps(base.add(8 * start));
                rec[2 * r + 1] = _mm512_loadu_ps(base.add(8 * start + 16));
            }
            let f = to_fields(rec);
            let at = GROUP * g;
            for (dst, v) in raw.fields().into_iter().zip(f) {
                _mm512_storeu_ps(dst[at..].as_mut_ptr(), v);
            }
        }
    }

    /// Writes the packet's hit records by rows of four: distance, scene triangle, barycentrics,
    /// the normal turned to face the ray, material; the miss record where there is no hit.
    ///
    /// # Safety
    /// As [`gather_rows`], with `out` indexed like the rays.
    #[inline(always)]
    pub(super) unsafe fn scatter_rows(bvh: &PacketBvh, p: &Packet, out: &mut [MaybeUninit<GpuHit>]) {
        let tris = bvh.tris.as_ptr().cast::<i32>();
        let base = out.as_mut_ptr().cast::<f32>();
        for g in 0..GROUPS {
            let at = GROUP * g;
            let load = |a: &[f32; 64]| _mm512_loadu_ps(a[at..].as_ptr());
            let slot = _mm512_loadu_si512(p.prim[at..].as_ptr().cast());
            let hit = _mm512_cmpneq_epi32_mask(slot, _mm512_set1_epi32(NO_HIT as i32));
            // Dword offsets into the 16-dword triangle records: normal at 9–11, prim 12,
            // material 13.
            let rec = _mm512_slli_epi32::<4>(slot);
            let field = |k: i32, miss: __m512i| {
                let at = _mm512_add_epi32(rec, _mm512_set1_epi32(k));
                _mm512_mask_i32gather_epi32::<4>(miss, hit, at, tris)
            };
            let zero = _mm512_setzero_si512();
            let none = _mm512_set1_epi32(NO_HIT as i32);
            let n = [
                _mm512_castsi512_ps(field(9, zero)),
                _mm512_castsi512_ps(field(10, zero)),
                _mm512_castsi512_ps(field(11, zero)),
            ];
            let (prim, material) = (field(12, none), field(13, none));
            let d = [load(&p.d[0]), load(&p.d[1]), load(&p.d[2])];
            // Unfused, in glam's order, so that the turn agrees with `PacketBvh::hit` bit for bit.
            let xy = _mm512_add_ps(_mm512_mul_ps(n[0], d[0]), _mm512_mul_ps(n[1], d[1]));
            let dot = _mm512_add_ps(xy, _mm512_mul_ps(n[2], d[2]));
            // Turned where n · d > 0 (as `PacketBvh::hit`): the sign flipped by xor.
            let facing = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(dot, _mm512_setzero_ps());
            let flip = |v: __m512| _mm512_mask_xor_ps(v, facing, v, _mm512_set1_ps(-0.0));
            let zf = _mm512_setzero_ps();
            let t = _mm512_mask_mov_ps(_mm512_set1_ps(f32::INFINITY), hit, load(&p.t));
            let u = _mm512_mask_mov_ps(zf, hit, load(&p.u));
            let v = _mm512_mask_mov_ps(zf, hit, load(&p.v));
            let fields =
                [t, _mm512_castsi512_ps(prim), u, v, flip(n[0]), flip(n[1]), flip(n[2]), _mm512_castsi512_ps(material)];
            let rec = to_records(fields);
            for r in 0..4 {
                let start = p.index[at + 4 * r] as usize;
                _mm512_storeu_ps(base.add(8 * start), rec[2 * r]);
                _mm512_storeu_ps(base.add(8 * start + 16), rec[2 * r + 1]);
            }
        }
    }

    /// AVX2 transposes: half a group, eight lanes, is two rows of four consecutive records:
    /// eight 32-byte loads or stores, and one 8 × 8 transpose (24 shuffles) turns them into the
    /// eight fields' registers or back.
    pub(super) mod avx2 {
        use std::arch::x86_64::*;
        use std::mem::MaybeUninit;

        use super::super::{Gathered, Packet, PacketBvh, Tri, LANES, NO_HIT};
        use crate::layout::{GpuHit, GpuRay};

        /// Lanes per register.
        const HALF: usize = 8;

        /// What a miss reads in place of its triangle: a zero normal, no scene triangle and no
        /// material, the fields of [`GpuHit::MISS`].
        static MISS: Tri = Tri { a: [0.0; 3], b: [0.0; 3], c: [0.0; 3], n: [0.0; 3], prim: NO_HIT, material: NO_HIT };

        /// Element f of row j becomes element j of row f (its own inverse).
        #[inline(always)]
        unsafe fn transpose(r: [__m256; 8]) -> [__m256; 8] {
            let lo = |a: usize| _mm256_unpacklo_ps(r[a], r[a + 1]);
            let hi = |a: usize| _mm256_unpackhi_ps(r[a], r[a + 1]);
            let t = [lo(0), hi(0), lo(2), hi(2), lo(4), hi(4), lo(6), hi(6)];
            // Per 128-bit half: fields 0–3 (then 4–7) of rows 0–3 (s[0..4]) and rows 4–7.
            let s = |a: usize, b: usize, upper: bool| {
                if upper {
                    _mm256_shuffle_ps::<0xEE>(t[a], t[b])
                } else {
                    _mm256_shuffle_ps::<0x44>(t[a], t[b])
                }
            };
            let s = [
                s(0, 2, false),
                s(0, 2, true),
                s(1, 3, false),
                s(1, 3, true),
                s(4, 6, false),
                s(4, 6, true),
                s(5, 7, false),
                s(5, 7, true),
            ];
            // Loops rather than `array::from_fn`, whose body would not be compiled for AVX.
            let mut f = [_mm256_setzero_ps(); 8];
            for k in 0..4 {
                f[k] = _mm256_permute2f128_ps::<0x20>(s[k], s[k + 4]);
                f[k + 4] = _mm256_permute2f128_ps::<0x31>(s[k], s[k + 4]);
            }
            f
        }

        /// Batch index of each record of half group `h`: its two rows of four.
        #[inline(always)]
        fn records(index: &[u32; LANES], h: usize) -> [usize; 8] {
            let at = HALF * h;
            let mut i = [0; 8];
            for (j, i) in i.iter_mut().enumerate() {
                *i = index[at + 4 * (j / 4)] as usize + j % 4;
            }
            i
        }

        /// Loads the packet's rays (origin, tmin, direction, tmax) by rows of four records.
        ///
        /// # Safety
        /// Each row of four lanes must index four consecutive rays of `rays`, and the CPU must
        /// run AVX2.
        #[inline(always)]
        pub(in crate::cpu::packet) unsafe fn gather_rows(index: &[u32; LANES], rays: &[GpuRay], raw: &mut Gathered) {
            let base = rays.as_ptr().cast::<f32>();
            for h in 0..LANES / HALF {
                let at = HALF * h;
                let mut rec = [_mm256_setzero_ps(); 8];
                for (r, i) in rec.iter_mut().zip(records(index, h)) {
                    *r = _mm256_loadu_ps(base.add(8 * i));
                }
                let f = transpose(rec);
                for (dst, v) in raw.fields().into_iter().zip(f) {
                    _mm256_storeu_ps(dst[at..].as_mut_ptr(), v);
                }
            }
        }

        /// Writes the packet's hit records by rows of four, as the AVX-512 form does: each
        /// lane's triangle record's second half (normal, scene triangle, material) is loaded
        /// whole and transposed into fields.
        ///
        /// # Safety
        /// As [`gather_rows`], with `out` indexed like the rays.
        #[inline(always)]
        pub(in crate::cpu::packet) unsafe fn scatter_rows(
            bvh: &PacketBvh,
            p: &Packet,
            out: &mut [MaybeUninit<GpuHit>],
        ) {
            let base = out.as_mut_ptr().cast::<f32>();
            let load = |a: &[f32; LANES], at: usize| _mm256_loadu_ps(a[at..].as_ptr());
            for h in 0..LANES / HALF {
                let at = HALF * h;
                // Dwords 8–15 of each record: c.z, the normal, prim, material, padding.
                let mut rec = [_mm256_setzero_ps(); 8];
                for (j, r) in rec.iter_mut().enumerate() {
                    let slot = p.prim[at + j];
                    let t = if slot == NO_HIT { &MISS } else { bvh.tris.get_unchecked(slot as usize) };
                    *r = _mm256_loadu_ps((t as *const Tri).cast::<f32>().add(8));
                }
                let tri = transpose(rec);
                let (n, prim, material) = ([tri[1], tri[2], tri[3]], tri[4], tri[5]);
                let slot = _mm256_loadu_si256(p.prim[at..].as_ptr().cast());
                let miss = _mm256_castsi256_ps(_mm256_cmpeq_epi32(slot, _mm256_set1_epi32(NO_HIT as i32)));
                let d = [load(&p.d[0], at), load(&p.d[1], at), load(&p.d[2], at)];
                // Unfused, in glam's order, so that the turn agrees with `PacketBvh::hit` bit for bit.
                let xy = _mm256_add_ps(_mm256_mul_ps(n[0], d[0]), _mm256_mul_ps(n[1], d[1]));
                let dot = _mm256_add_ps(xy, _mm256_mul_ps(n[2], d[2]));
                let facing = _mm256_cmp_ps::<_CMP_GT_OQ>(dot, _mm256_setzero_ps());
                let flip = |v: __m256| _mm256_xor_ps(v, _mm256_and_ps(facing, _mm256_set1_ps(-0.0)));
                let t = _mm256_blendv_ps(load(&p.t, at), _mm256_set1_ps(f32::INFINITY), miss);
                let u = _mm256_andnot_ps(miss, load(&p.u, at));
                let v = _mm256_andnot_ps(miss, load(&p.v, at));
                let rec = transpose([t, prim, u, v, flip(n[0]), flip(n[1]), flip(n[2]), material]);
                for (j, &i) in records(&p.index, h).iter().enumerate() {
                    _mm256_storeu_ps(base.add(8 * i), rec[j]);
                }
            }
        }
    }
}
