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

#[cfg(target_arch = "x86_64")]
mod transpose;

use crate::accel::instances::{Instance, Instanced, Sweep, Tlas};
use crate::accel::Accel;
use crate::error::{Error, Result};
use crate::layout::{GpuHit, GpuRay, NO_HIT};
use crate::rays::{Layout, Query};
use glam::Vec3A;
use rayon::prelude::*;
use std::mem::MaybeUninit;

// The kernel's parts, compiled as this one module: split into modules, LLVM optimised the
// kernel body a quarter slower (`rangesim cast` on the room: 80 against 105 Mrays/s for a
// camera, 108 against 140 for an HDL-64E sweep), whatever the codegen units.
include!("isa.rs");
include!("simd.rs");
include!("lanes.rs");
include!("tree.rs");
include!("boxes.rs");
include!("triangle.rs");
include!("traverse.rs");
include!("load.rs");
include!("kernel.rs");
include!("instances.rs");

/// When each ray of a cast is, as a fraction of the frame its moving instances sweep (0 at
/// its start, 1 at its end): `s0 + offsets[i] · scale` clamped to 0..1, or `s0` for all rays
/// without offsets.
#[derive(Debug, Clone, Copy)]
pub struct Clock<'a> {
    /// Per ray, its time after the cast's base time, s.
    pub offsets: Option<&'a [f32]>,
    /// The base time's fraction of the frame.
    pub s0: f32,
    /// Fraction of the frame per second (1 / its length).
    pub scale: f32,
}

impl<'a> Clock<'a> {
    /// Every ray at the frame's start.
    pub const START: Clock<'static> = Clock { offsets: None, s0: 0.0, scale: 0.0 };

    /// The fraction of ray `i`.
    #[inline(always)]
    pub fn at(&self, i: usize) -> f32 {
        let dt = self.offsets.and_then(|o| o.get(i)).copied().unwrap_or(0.0);
        (self.s0 + dt * self.scale).clamp(0.0, 1.0)
    }

    /// The clock of the rays from `start` on.
    fn from(&self, start: usize) -> Clock<'a> {
        Clock { offsets: self.offsets.map(|o| o.get(start..).unwrap_or(&[])), ..*self }
    }
}

/// The eight-wide nodes of `bvh`, depth first; their leaf children index the slots, which
/// follow `bvh.primitive_indices`.
fn wide_nodes(bvh: &obvhs::bvh2::Bvh2) -> Result<Vec<Node>> {
    let inner = bvh.nodes.iter().filter(|n| !n.is_leaf()).count().max(1);
    // Never more wide nodes than inner BVH2 nodes (the pages never touched cost nothing).
    let mut packer = Packer { bvh, nodes: Vec::with_capacity(inner) };
    if bvh.nodes[0].is_leaf() {
        // A one-leaf tree: a root whose only child is the leaf.
        packer.nodes.push(Node::EMPTY);
        let leaf = packer.child(0)?;
        packer.set(0, 0, leaf);
    } else {
        packer.inner(0)?;
    }
    Ok(packer.nodes)
}

/// Fails when a tree of `count` triangles is more than the kernel can address.
fn check_records(count: usize) -> Result<()> {
    if count > MAX_RECORDS {
        let why = format!("{count} triangles in one tree: the CPU backend casts at most {MAX_RECORDS}");
        return Err(Error::Limit(why));
    }
    Ok(())
}

/// Most triangle records in one tree: the AVX-512 hit records gather a record's normal at
/// i32 offsets of 8 bytes, six to a record.
const MAX_RECORDS: usize = i32::MAX as usize / 6;

/// The triangle records of `triangles` in the order `order` gives (scene indices), written on
/// all cores (as are their pages' first touches).
fn records(triangles: &[[glam::Vec3; 3]], order: &[u32]) -> Vec<Tri> {
    let mut tris = Vec::with_capacity(order.len());
    order.par_iter().map(|&p| Tri::new(&triangles[p as usize])).collect_into_vec(&mut tris);
    tris
}

/// The records of `triangles` in slot order (`order[slot]`: the slot's scene index), made
/// in the triangles' own buffer: it grows by a third (in place where the allocator can), each
/// triangle is widened by its normal from the last to the first (a record never overwrites a
/// triangle not yet read), and the records are then put in slot order by following the
/// permutation's cycles, one flag a record. The triangles and the records never both take
/// room, at the price of one serial pass.
fn records_in_place(triangles: Vec<[glam::Vec3; 3]>, order: &[u32]) -> Vec<Tri> {
    let n = triangles.len();
    debug_assert_eq!(order.len(), n);
    let mut v: Vec<f32> = bytemuck::allocation::cast_vec(triangles);
    v.reserve_exact(3 * n);
    v.resize(12 * n, 0.0);
    for i in (0..n).rev() {
        v.copy_within(9 * i..9 * i + 9, 12 * i);
        let t: &[glam::Vec3; 3] = bytemuck::from_bytes(bytemuck::cast_slice(&v[12 * i..12 * i + 9]));
        let normal = Tri::new(t).n;
        v[12 * i + 9..12 * i + 12].copy_from_slice(&normal);
    }
    let mut tris: Vec<Tri> = match bytemuck::allocation::try_cast_vec(v) {
        Ok(tris) => tris,
        // A capacity the allocator rounded to no whole number of records.
        Err((_, v)) => bytemuck::cast_slice(&v).to_vec(),
    };
    permute_in_place(&mut tris, order);
    tris
}

/// Puts `v` in the order `order` gives (`v[k]` becomes the old `v[order[k]]`; `order` is a
/// permutation) by following its cycles, one flag an element.
fn permute_in_place<T: Copy>(v: &mut [T], order: &[u32]) {
    let mut placed = vec![false; v.len()];
    for start in 0..v.len() {
        if placed[start] {
            continue;
        }
        let first = v[start];
        let mut k = start;
        loop {
            placed[k] = true;
            let j = order[k] as usize;
            if j == start {
                v[k] = first;
                break;
            }
            v[k] = v[j];
            k = j;
        }
    }
}

/// The material of each slot, from each scene triangle's (`order`: the slots' scene indices).
fn slot_materials(order: &[u32], material: &[u32]) -> Vec<u32> {
    order.par_iter().map(|&p| material.get(p as usize).copied().unwrap_or(0)).collect()
}

/// Packets per rayon task for linear batches.
const PACKETS_PER_TASK: usize = 8;
/// Packets a task makes of scattered rays ([`Layout::Scattered`]): enough rays that each
/// direction bin fills a few packets.
const SCATTERED_PACKETS_PER_TASK: usize = 512;

impl PacketBvh {
    /// Re-packs `accel`'s BVH2 for packets; `material` gives each scene triangle's material.
    pub fn new(accel: &Accel, material: &[u32]) -> Result<PacketBvh> {
        Self::build(accel, material, None)
    }

    /// As [`PacketBvh::new`], taking `accel` apart on the way, so that no two of its BVH2's
    /// nodes, its triangles and the records take room at once: the wide nodes are made first
    /// and the BVH2's nodes freed (its order becomes the slots' scene indices), then the
    /// records are made in the triangles' own buffer ([`records_in_place`]).
    pub fn from_accel(accel: Accel, material: &[u32]) -> Result<PacketBvh> {
        let Accel { triangles, mut bvh2, stats } = accel;
        check_records(triangles.len())?;
        let order = std::mem::take(&mut bvh2.primitive_indices);
        let nodes = wide_nodes(&bvh2)?;
        drop(bvh2);
        crate::heap::trim();
        let tris = records_in_place(triangles, &order);
        let materials = slot_materials(&order, material);
        Ok(Self::assemble(nodes, stats.max_depth, tris, order, materials))
    }

    /// As [`PacketBvh::new`]; a hit on triangle `p` reports `prims[p]` (all of them: `p`).
    fn build(accel: &Accel, material: &[u32], prims: Option<&[u32]>) -> Result<PacketBvh> {
        check_records(accel.triangles.len())?;
        let order = &accel.bvh2.primitive_indices;
        let (tris, materials) = (records(&accel.triangles, order), slot_materials(order, material));
        let ids = match prims {
            Some(v) => order.par_iter().map(|&p| v[p as usize]).collect(),
            None => order.clone(),
        };
        Ok(Self::assemble(wide_nodes(&accel.bvh2)?, accel.stats.max_depth, tris, ids, materials))
    }

    /// The tree of wide nodes `nodes` from a BVH2 `max_depth` deep, over records `tris`, whose
    /// hits report `prims` and `materials`.
    fn assemble(nodes: Vec<Node>, max_depth: usize, tris: Vec<Tri>, prims: Vec<u32>, materials: Vec<u32>) -> PacketBvh {
        // Each level down pushes at most WIDTH − 1 items and pops one.
        let stack = WIDTH * (max_depth + 2);
        PacketBvh { nodes, tris, prims, materials, stack, isa: Isa::detect(), records: true, instances: None }
    }

    /// Every triangle of the tree's scene (not its instances'), in record order.
    pub fn triangles(&self) -> impl ExactSizeIterator<Item = [glam::Vec3; 3]> + '_ {
        self.tris.iter().map(Tri::vertices)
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
        self.cast_timed_into(rays, Clock::START, query, layout, out)
    }

    /// As [`PacketBvh::cast_into`], each ray at its time on `clock`.
    pub fn cast_timed_into(&self, rays: &[GpuRay], clock: Clock, query: Query, layout: Layout, out: &mut Vec<GpuHit>) {
        out.clear();
        out.reserve(rays.len());
        self.cast_uninit(rays, clock, query, layout, &mut out.spare_capacity_mut()[..rays.len()]);
        // SAFETY: `cast_uninit` wrote all rays.len() elements.
        unsafe { out.set_len(rays.len()) };
    }

    /// Casts `rays` into `out` (one hit per ray, `out.len() == rays.len()`), each at its time
    /// on `clock`.
    pub fn cast_slice(&self, rays: &[GpuRay], clock: Clock, query: Query, layout: Layout, out: &mut [GpuHit]) {
        assert_eq!(rays.len(), out.len(), "one hit per ray");
        // SAFETY: MaybeUninit<GpuHit> has GpuHit's layout, and `cast_uninit` only writes whole,
        // valid hits into it.
        let out = unsafe { &mut *(out as *mut [GpuHit] as *mut [MaybeUninit<GpuHit>]) };
        self.cast_uninit(rays, clock, query, layout, out);
    }

    /// Writes every element of `spare` (`spare.len() == rays.len()`).
    fn cast_uninit(
        &self,
        rays: &[GpuRay],
        clock: Clock,
        query: Query,
        layout: Layout,
        spare: &mut [MaybeUninit<GpuHit>],
    ) {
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
                spare.par_chunks_mut(w * th).zip(rays.par_chunks(w * th)).enumerate().for_each(|(k, (o, r))| {
                    let clock = clock.from(k * w * th);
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
                    self.run(r, clock, o, query, tiles);
                });
            }
            Layout::Scattered => {
                let span = LANES * SCATTERED_PACKETS_PER_TASK;
                spare.par_chunks_mut(span).zip(rays.par_chunks(span)).enumerate().for_each(|(k, (o, r))| {
                    let clock = clock.from(k * span);
                    let order = by_direction(r);
                    let packets = order
                        .chunks(LANES)
                        .map(|c| std::array::from_fn(|lane| c.get(lane).copied().unwrap_or(u32::MAX)));
                    self.run(r, clock, o, query, packets);
                });
            }
            _ => {
                let span = LANES * PACKETS_PER_TASK;
                spare.par_chunks_mut(span).zip(rays.par_chunks(span)).enumerate().for_each(|(k, (o, r))| {
                    let clock = clock.from(k * span);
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
                    self.run(r, clock, o, query, packets);
                });
            }
        }
        // Every index below rays.len() belongs to exactly one packet lane of exactly one task
        // (the chunks partition the batch; the lane maps cover each chunk), and `run` writes
        // every lane's hit, so all rays.len() elements are written.
    }
}

/// Direction bins of [`by_direction`]: the six faces of the cube about the origin, each cut
/// into `DIRECTION_CELLS` × `DIRECTION_CELLS` cells.
const DIRECTION_CELLS: usize = 6;
const DIRECTION_BINS: usize = 6 * DIRECTION_CELLS * DIRECTION_CELLS;

/// The bin of direction `d`: the cube face its largest component points to, and the cell of
/// the face the other two fall in.
#[inline]
fn direction_bin(d: [f32; 3]) -> usize {
    let a = d.map(f32::abs);
    let axis = if a[0] >= a[1] && a[0] >= a[2] {
        0
    } else if a[1] >= a[2] {
        1
    } else {
        2
    };
    // Zero or NaN: any bin will do.
    if a[axis].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0;
    }
    let face = 2 * axis + (d[axis] < 0.0) as usize;
    let cell = |c: f32| (((c / a[axis] + 1.0) * 0.5 * DIRECTION_CELLS as f32) as usize).min(DIRECTION_CELLS - 1);
    let (u, v) = (d[(axis + 1) % 3], d[(axis + 2) % 3]);
    (face * DIRECTION_CELLS + cell(u)) * DIRECTION_CELLS + cell(v)
}

/// The indices of `rays` ordered by direction bin, stably (a counting sort): rays of one bin
/// keep their order, which in a batch laid out by pixel or by path keeps their origins near.
fn by_direction(rays: &[GpuRay]) -> Vec<u32> {
    let bins: Vec<u8> = rays.iter().map(|r| direction_bin(r.dir) as u8).collect();
    let mut start = [0u32; DIRECTION_BINS + 1];
    for &b in &bins {
        start[b as usize + 1] += 1;
    }
    for b in 0..DIRECTION_BINS {
        start[b + 1] += start[b];
    }
    let mut order = vec![0u32; rays.len()];
    for (i, &b) in bins.iter().enumerate() {
        order[start[b as usize] as usize] = i as u32;
        start[b as usize] += 1;
    }
    order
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Records made in the triangles' own buffer equal the records gathered into a new one,
    /// field for field, for a permutation of long and short cycles and fixed points; and the
    /// taken-apart tree casts as the borrowed one, hit for hit.
    #[test]
    fn records_made_in_place_equal_the_gathered_ones() {
        use crate::cpu::rng::{rng_key, rng_uniform};
        let n = 5000u32;
        let u = |i: u32, k: u32| rng_uniform(rng_key(31, i, k, 0), 0);
        let tris: Vec<[glam::Vec3; 3]> = (0..n)
            .map(|i| {
                let o = glam::Vec3::new(u(i, 0), u(i, 1), u(i, 2)) * 20.0;
                [o, o + glam::Vec3::new(u(i, 3), 0.0, u(i, 4)), o + glam::Vec3::new(0.0, u(i, 5), u(i, 6))]
            })
            .collect();
        // A shuffle (one long cycle and others), with every tenth element left in place.
        let mut order: Vec<u32> = (0..n).collect();
        for i in (1..n as usize).rev() {
            let j = (u(i as u32, 7) * (i + 1) as f32) as usize % (i + 1);
            if i % 10 != 0 && j % 10 != 0 {
                order.swap(i, j);
            }
        }
        let want = records(&tris, &order);
        let got = records_in_place(tris.clone(), &order);
        assert_eq!(got.len(), want.len());
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(bytemuck::bytes_of(g), bytemuck::bytes_of(w), "record {k}");
        }
        let material: Vec<u32> = (0..n).map(|i| i % 7).collect();
        let accel = Accel::from_triangles(tris).unwrap();
        let borrowed = PacketBvh::new(&accel, &material).unwrap();
        let taken = PacketBvh::from_accel(accel, &material).unwrap();
        let rays: Vec<GpuRay> = (0..4096u32)
            .map(|i| {
                let o = glam::Vec3::new(u(i, 8), u(i, 9), u(i, 10)) * 24.0 - 2.0;
                let d = (glam::Vec3::new(u(i, 11), u(i, 12), u(i, 13)) - 0.5).normalize_or(glam::Vec3::X);
                GpuRay::new(o.into(), d.into(), 0.0, f32::INFINITY)
            })
            .collect();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        borrowed.cast_into(&rays, Query::Closest, Layout::Linear, &mut a);
        taken.cast_into(&rays, Query::Closest, Layout::Linear, &mut b);
        assert!(a.iter().filter(|h| h.prim != NO_HIT).count() > 100, "the rays hit the triangles");
        assert_eq!(bytemuck::cast_slice::<_, u8>(&a), bytemuck::cast_slice::<_, u8>(&b));
    }

    /// Each cube face and cell has its bin; a batch's order is a permutation that groups the
    /// bins and keeps each bin's rays in their order.
    #[test]
    fn rays_are_ordered_by_direction_bin_stably() {
        assert_eq!(direction_bin([1.0, 0.0, 0.0]), 3 * DIRECTION_CELLS + 3);
        assert_eq!(direction_bin([-1.0, -0.99, 0.99]) / (DIRECTION_CELLS * DIRECTION_CELLS), 1);
        assert_eq!(direction_bin([0.1, 0.2, -0.9]) / (DIRECTION_CELLS * DIRECTION_CELLS), 5);
        assert_eq!(direction_bin([0.0, 0.0, 0.0]), 0);
        assert_eq!(direction_bin([f32::NAN, 0.0, 0.0]), 0);
        assert!((0..1000).all(|i| {
            let a = i as f32 * 0.37;
            direction_bin([a.cos(), a.sin(), (a * 1.7).sin()]) < DIRECTION_BINS
        }));
        let rays: Vec<GpuRay> = (0..500)
            .map(|i| {
                let a = i as f32 * 2.399;
                GpuRay::new([0.0; 3], [a.cos(), a.sin(), 0.3 * (a * 0.5).cos()], 0.0, 1.0)
            })
            .collect();
        let order = by_direction(&rays);
        let mut seen = order.clone();
        seen.sort();
        assert_eq!(seen, (0..500).collect::<Vec<u32>>());
        for w in order.windows(2) {
            let (a, b) = (direction_bin(rays[w[0] as usize].dir), direction_bin(rays[w[1] as usize].dir));
            assert!(a < b || (a == b && w[0] < w[1]), "bins {a} then {b}, rays {} then {}", w[0], w[1]);
        }
    }
}
