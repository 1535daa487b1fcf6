//! Twin of `src/sensor/occupancy_grid/occupancy_grid.wgsl`: `mark_rays`, `cone_cells` and
//! `apply`, one loop body per invocation, the same integer arithmetic and the same atomics.

use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};

use rayon::prelude::*;

use super::layout::{GpuGridCone, GpuGridParams, GpuGridRay, MARK_FREE, MARK_OCCUPIED, MARK_SEEN, MARK_TOUCHED, SUB};
use crate::engine::CpuBinding;

const NEVER: u32 = u32::MAX;

/// The words of a read-write binding as atomics.
fn atomics<'a>(b: &'a mut CpuBinding) -> &'a [AtomicU32] {
    let words: &mut [u32] = b.slice_mut::<u32>();
    // SAFETY: AtomicU32 has the size, alignment and bit validity of u32, and `words` is
    // borrowed mutably for the atomics' lifetime: nothing else reads or writes it meanwhile.
    unsafe { &*(words as *mut [u32] as *const [AtomicU32]) }
}

/// As [`atomics`], signed.
fn atomics_i32<'a>(b: &'a mut CpuBinding) -> &'a [AtomicI32] {
    let words: &mut [i32] = b.slice_mut::<i32>();
    // SAFETY: as in `atomics`, for AtomicI32 and i32.
    unsafe { &*(words as *mut [i32] as *const [AtomicI32]) }
}

/// The index of cell `c`, or `NEVER` outside the grid (`cell_index`).
fn cell_index(p: &GpuGridParams, c: [i32; 2]) -> u32 {
    if c[0] < 0 || c[1] < 0 || c[0] >= p.width as i32 || c[1] >= p.height as i32 {
        return NEVER;
    }
    c[1] as u32 * p.width + c[0] as u32
}

/// Sets `bit` of cell `c` (`mark`): an atomic OR only when a load finds it clear (the cells
/// near a scanner are passed by most of its rays).
fn mark(p: &GpuGridParams, marks: &[AtomicU32], c: [i32; 2], bit: u32) {
    let k = cell_index(p, c);
    if k != NEVER {
        mark_at(marks, k as usize, bit);
    }
}

/// Sets `bit` of cell index `k` (`mark_at`).
#[inline]
fn mark_at(marks: &[AtomicU32], k: usize, bit: u32) {
    if marks[k].load(Ordering::Relaxed) & bit == 0 {
        marks[k].fetch_or(bit, Ordering::Relaxed);
    }
}

/// The cell holding sub-cell point `p` (`cell_of`).
fn cell_of(p: [i32; 2]) -> [i32; 2] {
    [p[0] >> 3, p[1] >> 3]
}

/// ⌊√n⌋ exactly (`isqrt`).
pub fn isqrt(n: u32) -> u32 {
    n.isqrt()
}

/// `mark_rays`: bindings (params, rays, cones, lut, cells, marks, delta).
pub fn mark_rays(_n: u32, b: &mut [CpuBinding]) {
    let [params, rays, _, _, _, marks, _] = b else { panic!("occupancy grid group has 7 bindings") };
    let p: GpuGridParams = params.uniform();
    let rays = &rays.slice::<GpuGridRay>()[..p.rays as usize];
    let marks = atomics(marks);
    rays.par_iter().for_each(|r| {
        let mut c = cell_of(r.o);
        let end = cell_of(r.e);
        let d = [r.e[0] - r.o[0], r.e[1] - r.o[1]];
        let ad = [d[0].unsigned_abs(), d[1].unsigned_abs()];
        let step = d.map(|v| if v > 0 { 1 } else { -1 });
        let bound = [0, 1].map(|a| if d[a] > 0 { (c[a] + 1) * SUB } else { c[a] * SUB });
        let gap = [0, 1].map(|a| (bound[a] - r.o[a]).unsigned_abs());
        let mut nx = if d[0] != 0 { gap[0].wrapping_mul(ad[1]) } else { NEVER };
        let mut ny = if d[1] != 0 { gap[1].wrapping_mul(ad[0]) } else { NEVER };
        let n = (end[0] - c[0]).unsigned_abs() + (end[1] - c[1]).unsigned_abs();
        // A ray whose ends are on the grid stays on it (the grid is convex): its cells are
        // stepped by index, without bounds checks.
        let (k0, k1) = (cell_index(&p, c), cell_index(&p, end));
        if k0 != NEVER && k1 != NEVER {
            let (sx, sy) = (step[0], step[1] * p.width as i32);
            let (ix, iy) = (SUB as u32 * ad[1], SUB as u32 * ad[0]);
            let mut k = k0 as i32;
            for _ in 0..n {
                mark_at(marks, k as usize, MARK_FREE);
                // Branch-free: which boundary comes next follows the ray's slope, not a pattern.
                let x = nx <= ny;
                k += if x { sx } else { sy };
                nx = nx.wrapping_add(if x { ix } else { 0 });
                ny = ny.wrapping_add(if x { 0 } else { iy });
            }
        } else {
            for _ in 0..n {
                mark(&p, marks, c, MARK_FREE);
                if nx <= ny {
                    c[0] += step[0];
                    nx = nx.wrapping_add(SUB as u32 * ad[1]);
                } else {
                    c[1] += step[1];
                    ny = ny.wrapping_add(SUB as u32 * ad[0]);
                }
            }
        }
        mark(&p, marks, end, if r.hit != 0 { MARK_OCCUPIED } else { MARK_FREE });
    });
}

/// `cone_cells`: bindings (params, rays, cones, lut, cells, marks, delta).
pub fn cone_cells(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, cones, lut, _, marks, delta] = b else { panic!("occupancy grid group has 7 bindings") };
    let p: GpuGridParams = params.uniform();
    let cones = &cones.slice::<GpuGridCone>()[..p.cones as usize];
    let lut = lut.slice::<i32>();
    let (marks, delta) = (atomics(marks), atomics_i32(delta));
    (0..p.cone_cells).into_par_iter().for_each(|k| {
        let (mut lo, mut hi) = (0usize, cones.len());
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if cones[mid].first <= k {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let cone = &cones[lo];
        let local = k - cone.first;
        let w = cone.cells[2] as u32;
        let c = [cone.cells[0] + (local % w) as i32, cone.cells[1] + (local / w) as i32];
        let index = cell_index(&p, c);
        if index == NEVER {
            return;
        }
        let d = [c[0] * SUB + SUB / 2 - cone.o[0], c[1] * SUB + SUB / 2 - cone.o[1]];
        let ad = [d[0].unsigned_abs(), d[1].unsigned_abs()];
        let r2 = ad[0].wrapping_mul(ad[0]).wrapping_add(ad[1].wrapping_mul(ad[1]));
        if r2 > cone.reach2 {
            return;
        }
        let dot = d[0] * cone.axis[0] + d[1] * cone.axis[1];
        if dot <= 0 {
            return;
        }
        let cross = (d[0] * cone.axis[1] - d[1] * cone.axis[0]).unsigned_abs();
        let q = (cross << 8) / dot as u32;
        if q > cone.tan_max {
            return;
        }
        let first = r2 >= cone.s_lo2 && r2 <= cone.s_hi2;
        if !first && r2 >= cone.s_lo2 {
            return;
        }
        if cone.murphy != 0 {
            let row = (isqrt(r2) / SUB as u32).min(cone.lut_r - 1) + if first { 0 } else { cone.lut_r };
            let inc = lut[(cone.lut + row * (cone.tan_max + 1) + q) as usize];
            delta[index as usize].fetch_add(inc, Ordering::Relaxed);
            marks[index as usize].fetch_or(MARK_TOUCHED, Ordering::Relaxed);
        } else {
            marks[index as usize].fetch_or(if first { MARK_OCCUPIED } else { MARK_FREE }, Ordering::Relaxed);
        }
    });
}

/// `apply`: bindings (params, rays, cones, lut, cells, marks, delta).
pub fn apply(_n: u32, b: &mut [CpuBinding]) {
    let [params, _, _, _, cells, marks, delta] = b else { panic!("occupancy grid group has 7 bindings") };
    let p: GpuGridParams = params.uniform();
    let n = (p.width * p.height) as usize;
    let cells = &mut cells.slice_mut::<i32>()[..n];
    let marks = &mut marks.slice_mut::<u32>()[..n];
    let delta = &mut delta.slice_mut::<i32>()[..n];
    cells.par_iter_mut().zip(marks.par_iter_mut()).zip(delta.par_iter_mut()).for_each(|((l, m), d)| {
        if *m & (MARK_FREE | MARK_OCCUPIED | MARK_TOUCHED) == 0 {
            return;
        }
        let mut inc = *d;
        if *m & MARK_OCCUPIED != 0 {
            inc = inc.wrapping_add(p.l_hit);
        } else if *m & MARK_FREE != 0 {
            inc = inc.wrapping_add(p.l_miss);
        }
        *l = l.wrapping_add(inc).clamp(p.l_min, p.l_max);
        *m = MARK_SEEN;
        *d = 0;
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::occupancy_grid::layout::MARK_FREE;

    /// Runs `pass` over a `w` × `h` grid with `rays` and `cones` (every cell's log-odds 0), and
    /// returns the marks and log-odds after it.
    fn run(
        pass: crate::engine::CpuShader,
        w: u32,
        h: u32,
        rays: &[GpuGridRay],
        cones: &[GpuGridCone],
        lut: &[i32],
    ) -> (Vec<u32>, Vec<i32>) {
        let cone_cells = cones.last().map_or(0, |c| c.first + (c.cells[2] * c.cells[3]) as u32);
        let p = GpuGridParams {
            width: w,
            height: h,
            rays: rays.len() as u32,
            cones: cones.len() as u32,
            cone_cells,
            l_min: -1 << 20,
            l_max: 1 << 20,
            l_hit: 100,
            l_miss: -10,
            _pad: [0; 3],
        };
        let n = (w * h) as usize;
        let (mut cells, mut marks, mut delta) = (vec![0i32; n], vec![0u32; n], vec![0i32; n]);
        let mut b = vec![
            CpuBinding::Read(bytemuck::bytes_of(&p)),
            CpuBinding::Read(bytemuck::cast_slice(rays)),
            CpuBinding::Read(bytemuck::cast_slice(cones)),
            CpuBinding::Read(bytemuck::cast_slice(lut)),
            CpuBinding::ReadWrite(bytemuck::cast_slice_mut(&mut cells)),
            CpuBinding::ReadWrite(bytemuck::cast_slice_mut(&mut marks)),
            CpuBinding::ReadWrite(bytemuck::cast_slice_mut(&mut delta)),
        ];
        pass(0, &mut b);
        drop(b);
        assert!(cells.iter().all(|&l| l == 0), "only apply writes the log-odds");
        (marks, delta)
    }

    /// A ray from the centre of cell (0, 0) to that of (7, 3), sub-cells (4, 4) → (60, 28): the
    /// line y = 0.5 + (3/7)(x − 0.5) in cells crosses x = 1…7 at y = 0.714, 1.143, 1.571, 2
    /// (through the corner (4, 2)), 2.429, 2.857, 3.286, and y = 1, 2, 3 at x = 1.667, 4,
    /// 6.333. In order: (0,0) (1,0) (1,1) (2,1) (3,1), at the corner x first: (4,1) then (4,2),
    /// (5,2) (6,2) (6,3) and the end (7,3): 7 + 3 + 1 = 11 cells, the last occupied.
    #[test]
    fn a_ray_marks_the_cells_amanatides_and_woo_visit() {
        let ray = GpuGridRay { o: [4, 4], e: [60, 28], hit: 1, _pad: [0; 3] };
        let (marks, _) = run(mark_rays, 10, 6, &[ray], &[], &[]);
        let free = [(0, 0), (1, 0), (1, 1), (2, 1), (3, 1), (4, 1), (4, 2), (5, 2), (6, 2), (6, 3)];
        for j in 0..6 {
            for i in 0..10 {
                let want = if (i, j) == (7, 3) {
                    MARK_OCCUPIED
                } else if free.contains(&(i, j)) {
                    MARK_FREE
                } else {
                    0
                };
                assert_eq!(marks[j * 10 + i], want, "cell ({i}, {j})");
            }
        }
        // Backwards, and without a return: the same cells, all free.
        let back = GpuGridRay { o: [60, 28], e: [4, 4], hit: 0, _pad: [0; 3] };
        let (marks, _) = run(mark_rays, 10, 6, &[back], &[], &[]);
        assert_eq!(marks.iter().filter(|&&m| m == MARK_FREE).count(), 11);
        assert_eq!(marks[3 * 10 + 7], MARK_FREE, "the start cell of the backward ray");
    }

    /// A cone due +x from sub-cell (4, 44) (centre of cell (0, 5)), tan β · 256 = 68 (β =
    /// 15°), region I from 5 to 6 cells (40..48 sub-cells: squared 1600..2304), region II below.
    /// Cell (5, 5) is on the axis at 40 sub-cells: region I (occupied); (3, 5) at 24: region II
    /// (free); (3, 6) at (24, 8): tan α = 8/24, q = ⌊256/3⌋ = 85 > 68, outside; (7, 5) at 56
    /// sub-cells: beyond reach (48² = 2304 < 3136).
    #[test]
    fn a_cone_puts_cells_in_regions_one_and_two() {
        let cone = GpuGridCone {
            o: [4, 44],
            axis: [256, 0],
            cells: [0, 0, 10, 10],
            first: 0,
            s_lo2: 1600,
            s_hi2: 2304,
            reach2: 2304,
            tan_max: 68,
            murphy: 0,
            lut: 0,
            lut_r: 1,
            _pad: [0; 4],
        };
        let (marks, _) = run(cone_cells, 10, 10, &[], &[cone], &[]);
        assert_eq!(marks[5 * 10 + 5], MARK_OCCUPIED);
        assert_eq!(marks[5 * 10 + 3], MARK_FREE);
        assert_eq!(marks[6 * 10 + 3], 0);
        assert_eq!(marks[5 * 10 + 7], 0);
        assert_eq!(marks[5 * 10], 0, "the apex's own cell (at distance 0, not ahead of it)");
        // Murphy's: each region's table entry, added to the cell's delta; apply sums it once.
        let table: Vec<i32> = vec![7, -3];
        let murphy = GpuGridCone { murphy: 1, tan_max: 68, lut_r: 1, ..cone };
        let lut: Vec<i32> = (0..2 * 69).map(|k| table[k / 69]).collect();
        let (marks, delta) = run(cone_cells, 10, 10, &[], &[murphy], &lut);
        assert_eq!(marks[5 * 10 + 5], MARK_TOUCHED);
        assert_eq!((delta[5 * 10 + 5], delta[5 * 10 + 3], delta[6 * 10 + 3]), (7, -3, 0));
        assert_eq!(isqrt(1599), 39);
        assert_eq!(isqrt(1600), 40);
    }

    /// `apply`: an occupied mark wins over a free one (l_hit, not l_miss), a Murphy delta adds,
    /// the log-odds are clamped, and the marks clear to `seen`.
    #[test]
    fn apply_adds_a_frame_once_and_clamps() {
        let p = GpuGridParams {
            width: 4,
            height: 1,
            rays: 0,
            cones: 0,
            cone_cells: 0,
            l_min: -50,
            l_max: 120,
            l_hit: 100,
            l_miss: -10,
            _pad: [0; 3],
        };
        let mut cells = vec![0i32, 30, -45, 5];
        let mut marks = vec![MARK_FREE | MARK_OCCUPIED, MARK_OCCUPIED, MARK_FREE, 0];
        let mut delta = vec![0i32, 0, 0, 0];
        let mut b = vec![
            CpuBinding::Read(bytemuck::bytes_of(&p)),
            CpuBinding::Read(&[]),
            CpuBinding::Read(&[]),
            CpuBinding::Read(&[]),
            CpuBinding::ReadWrite(bytemuck::cast_slice_mut(&mut cells)),
            CpuBinding::ReadWrite(bytemuck::cast_slice_mut(&mut marks)),
            CpuBinding::ReadWrite(bytemuck::cast_slice_mut(&mut delta)),
        ];
        apply(4, &mut b);
        drop(b);
        assert_eq!(cells, vec![100, 120, -50, 5]);
        assert_eq!(marks, vec![MARK_SEEN, MARK_SEEN, MARK_SEEN, 0]);
    }
}
