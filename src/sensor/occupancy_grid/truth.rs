//! The true map of a scene: the cells of a grid that the scene's surfaces cross within the height band.
//!
//! A cell is occupied when a triangle meets its closed box `[x0, x1] × [y0, y1] × [z_min_m, z_max_m]`
//! (touching counts), decided exactly (in f64) by the separating axis theorem. It is a map of
//! surfaces, as a range sensor sees them: a cell wholly inside a solid (the middle of a thick
//! wall) that no face crosses stays free.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use super::grid::{GridSpec, MAX_CELLS};
use crate::error::{Error, Result};

/// What the configuration errors of [`spec_for`] name as their source.
const SOURCE: &str = "<occupancy grid>";

/// Whether triangle `tri` meets the box `lo..hi`, by the separating axis theorem (Akenine-Möller
/// 2001): the three box axes, the triangle's normal and the nine cross products of its edges
/// with the box axes. Closed sets: an axis separates only where the projections are strictly
/// apart (`min > r` or `max < −r`), so a triangle touching a face, edge or corner of the box
/// overlaps it. A degenerate triangle (a segment or a point) is tested as what it is.
pub fn triangle_box_overlap(tri: [[f64; 3]; 3], lo: [f64; 3], hi: [f64; 3]) -> bool {
    let c: [f64; 3] = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
    let h: [f64; 3] = std::array::from_fn(|a| 0.5 * (hi[a] - lo[a]));
    let v = tri.map(|p| sub(p, c));
    box_axes_overlap(&v, h) && plane_overlap(&v, h) && edge_axes_overlap(&v, h)
}

/// The three box axes: the triangle's bounding box against the box (centred, half sizes `h`).
fn box_axes_overlap(v: &[[f64; 3]; 3], h: [f64; 3]) -> bool {
    (0..3).all(|a| {
        let (min, max) = min_max([v[0][a], v[1][a], v[2][a]]);
        min <= h[a] && max >= -h[a]
    })
}

/// The triangle's normal `n`: the plane's signed offset `n·v0` within the box's reach `h·|n|`.
fn plane_overlap(v: &[[f64; 3]; 3], h: [f64; 3]) -> bool {
    let n = cross(sub(v[1], v[0]), sub(v[2], v[1]));
    dot(n, v[0]).abs() <= reach(n, h)
}

/// The nine axes `e × u`: each edge `e` of the triangle crossed with each box axis `u`.
fn edge_axes_overlap(v: &[[f64; 3]; 3], h: [f64; 3]) -> bool {
    let edges = [sub(v[1], v[0]), sub(v[2], v[1]), sub(v[0], v[2])];
    edges.iter().all(|e| {
        // e × x̂, e × ŷ, e × ẑ.
        let axes = [[0.0, e[2], -e[1]], [-e[2], 0.0, e[0]], [e[1], -e[0], 0.0]];
        axes.iter().all(|&a| {
            let (min, max) = min_max([dot(a, v[0]), dot(a, v[1]), dot(a, v[2])]);
            let r = reach(a, h);
            min <= r && max >= -r
        })
    })
}

/// Half the extent of the centred box of half sizes `h` along axis `a` (times `|a|`).
fn reach(a: [f64; 3], h: [f64; 3]) -> f64 {
    h[0] * a[0].abs() + h[1] * a[1].abs() + h[2] * a[2].abs()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn min_max(p: [f64; 3]) -> (f64, f64) {
    (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]))
}

/// A world triangle in f64.
fn to_f64(t: &[Vec3; 3]) -> [[f64; 3]; 3] {
    t.map(|p| [p.x as f64, p.y as f64, p.z as f64])
}

/// Whether the triangle's z range meets the band `z0..z1` (closed).
fn in_band(t: &[[f64; 3]; 3], band: [f64; 2]) -> bool {
    let (z0, z1) = min_max([t[0][2], t[1][2], t[2][2]]);
    z1 >= band[0] && z0 <= band[1]
}

/// The xy bounds `(min, max)` of the triangles whose z range meets the band `z0..z1` (closed),
/// each triangle at its whole extent; `None` when no triangle does.
pub fn band_bounds(triangles: &[[Vec3; 3]], band: [f64; 2]) -> Option<([f64; 2], [f64; 2])> {
    let mut bounds: Option<([f64; 2], [f64; 2])> = None;
    for t in triangles.iter().map(to_f64).filter(|t| in_band(t, band)) {
        let (lo, hi) = bounds.get_or_insert(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]));
        for p in t {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
    }
    bounds
}

/// The true occupancy of every cell of `spec` (in [`GridSpec::index`] order): occupied where a
/// triangle meets the cell's box over the band ([`triangle_box_overlap`]). Each triangle tests
/// only the cells of its own xy bounding box (one cell wider each side, against rounding),
/// clipped to the grid, and skips cells already marked; triangles run in parallel.
pub fn true_grid(triangles: &[[Vec3; 3]], spec: &GridSpec) -> Vec<bool> {
    let occupied: Vec<AtomicBool> = (0..spec.cells()).map(|_| AtomicBool::new(false)).collect();
    triangles.par_iter().with_min_len(64).for_each(|t| mark(&to_f64(t), spec, &occupied));
    occupied.into_iter().map(AtomicBool::into_inner).collect()
}

/// Marks the cells of `spec` that triangle `t` meets.
fn mark(t: &[[f64; 3]; 3], spec: &GridSpec, occupied: &[AtomicBool]) {
    let band = [spec.z_min_m, spec.z_max_m];
    if !in_band(t, band) || spec.cells() == 0 {
        return;
    }
    let res = spec.resolution_m;
    // The cells k with k·res ≤ v − origin ≤ (k + 1)·res, widened by one each side.
    let span = |a: usize, n: u32| -> Option<(u32, u32)> {
        let (min, max) = min_max([t[0][a], t[1][a], t[2][a]]);
        let k0 = ((min - spec.origin[a]) / res).floor() - 1.0;
        let k1 = ((max - spec.origin[a]) / res).floor() + 1.0;
        (k1 >= 0.0 && k0 < n as f64).then(|| (k0.max(0.0) as u32, k1.min(n as f64 - 1.0) as u32))
    };
    let (Some((i0, i1)), Some((j0, j1))) = (span(0, spec.width), span(1, spec.height)) else {
        return;
    };
    for j in j0..=j1 {
        let y0 = spec.origin[1] + j as f64 * res;
        let y1 = spec.origin[1] + (j + 1) as f64 * res;
        for i in i0..=i1 {
            let cell = &occupied[spec.index(i, j)];
            if cell.load(Ordering::Relaxed) {
                continue;
            }
            let x0 = spec.origin[0] + i as f64 * res;
            let x1 = spec.origin[0] + (i + 1) as f64 * res;
            if triangle_box_overlap(*t, [x0, y0, band[0]], [x1, y1, band[1]]) {
                cell.store(true, Ordering::Relaxed);
            }
        }
    }
}

/// The grid of a true map at `resolution_m` over the band `[z_min_m, z_max_m]`: with
/// `size_origin = Some((size_m, origin))` the `size_m` (x, y, m) from `origin` (world x, y of
/// its lower-left corner), else the xy bounds of the triangles in the band ([`band_bounds`])
/// grown by one cell each side.
///
/// Refuses (naming the field and what is allowed) a resolution that is not positive and finite,
/// a band that is not finite or whose `z_max_m` is not above `z_min_m`, a size that is not
/// positive and finite, an origin that is not finite, more than [`MAX_CELLS`] cells, and, where
/// the grid comes from the band, a band no triangle meets.
pub fn spec_for(
    triangles: &[[Vec3; 3]],
    resolution_m: f64,
    band: [f64; 2],
    size_origin: Option<([f64; 2], [f64; 2])>,
) -> Result<GridSpec> {
    let bad = |key: &str, message: String| Err(Error::config(Path::new(SOURCE), key, message));
    if !(resolution_m.is_finite() && resolution_m > 0.0) {
        return bad("resolution_m", format!("{resolution_m}: the cell side must be a positive, finite length in m"));
    }
    for (key, z) in [("z_min_m", band[0]), ("z_max_m", band[1])] {
        if !z.is_finite() {
            return bad(key, format!("{z}: must be a finite height in m"));
        }
    }
    if band[1] <= band[0] {
        return bad("z_max_m", format!("{} m: must be greater than z_min_m ({} m)", band[1], band[0]));
    }
    if let Some((size, origin)) = size_origin {
        if !size.iter().all(|s| s.is_finite() && *s > 0.0) {
            return bad("size_m", format!("{size:?}: both sides must be positive, finite lengths in m"));
        }
        if !origin.iter().all(|o| o.is_finite()) {
            return bad("origin", format!("{origin:?}: must be a finite world x, y in m"));
        }
        return GridSpec::covering(origin, [origin[0] + size[0], origin[1] + size[1]], resolution_m, band);
    }
    let Some((min, max)) = band_bounds(triangles, band) else {
        return bad(
            "z_min_m",
            format!(
                "no triangle of the scene meets the band {} to {} m; choose z_min_m..z_max_m where the scene \
                 has surfaces, or give size_m and origin",
                band[0], band[1]
            ),
        );
    };
    let mut spec = GridSpec::covering(min, max, resolution_m, band)?;
    let (w, h) = (spec.width as u64 + 2, spec.height as u64 + 2);
    if w * h > MAX_CELLS {
        return Err(Error::Limit(format!(
            "a grid of {w} × {h} cells at {resolution_m} m: at most {MAX_CELLS} (2^26) cells; \
             coarsen resolution_m or give a smaller size_m"
        )));
    }
    spec.origin = [min[0] - resolution_m, min[1] - resolution_m];
    (spec.width, spec.height) = (w as u32, h as u32);
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT_LO: [f64; 3] = [-1.0; 3];
    const UNIT_HI: [f64; 3] = [1.0; 3];

    /// The box [−1, 1]³ and the triangle (0.1, 0.1, 0.1), (0.5, 0.1, 0.1), (0.1, 0.5, 0.2):
    /// every vertex has all coordinates in [−1, 1], so the triangle lies inside the (convex)
    /// box. Shrinking the box to [0.6, 1]³ leaves every vertex's x or y below 0.6: the x axis
    /// (x ≤ 0.5 < 0.6) separates them.
    #[test]
    fn triangle_inside_a_box() {
        let tri = [[0.1, 0.1, 0.1], [0.5, 0.1, 0.1], [0.1, 0.5, 0.2]];
        assert!(triangle_box_overlap(tri, UNIT_LO, UNIT_HI));
        assert!(!triangle_box_overlap(tri, [0.6; 3], [1.0; 3]));
    }

    /// The triangle (−10, −10, 0), (10, −10, 0), (0, 10, 0) in the plane z = 0, and the box
    /// [−0.1, 0.1]³: no vertex is within 9.9 of the box, but the triangle's xy region
    /// (y ≥ −10, y ≤ 10 − 2|x|) holds the whole square |x|, |y| ≤ 0.1 (10 − 0.2 = 9.8 ≥ 0.1),
    /// and z = 0 is inside [−0.1, 0.1]: they overlap. Raised to z = 0.1 the plane touches the
    /// box's top face (touching counts); at z = 0.1001 it misses.
    #[test]
    fn large_triangle_crosses_a_small_box() {
        let at = |z: f64| [[-10.0, -10.0, z], [10.0, -10.0, z], [0.0, 10.0, z]];
        let (lo, hi) = ([-0.1; 3], [0.1; 3]);
        assert!(triangle_box_overlap(at(0.0), lo, hi));
        assert!(triangle_box_overlap(at(0.1), lo, hi), "touching the top face");
        assert!(!triangle_box_overlap(at(0.1001), lo, hi));
    }

    /// The triangle (3, 0, 0), (0, 3, 0), (0, 0, 3) lies in the plane x + y + z = 3, whose
    /// normal n = (1, 1, 1) puts the box [−1, 0.9]³'s corners at n·p ≤ 2.7 < 3: the plane misses
    /// the box, though the triangle's bounding box [0, 3]³ overlaps it (the box axes do not
    /// separate). With the box [−1, 1]³ the corner (1, 1, 1) has n·p = 3: touching, overlap.
    #[test]
    fn plane_misses_the_box() {
        let tri = [[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]];
        let (lo, hi) = ([-1.0; 3], [0.9; 3]);
        let v = tri.map(|p| sub(p, [-0.05; 3]));
        assert!(box_axes_overlap(&v, [0.95; 3]), "the bounding boxes overlap");
        assert!(!plane_overlap(&v, [0.95; 3]), "the plane separates");
        assert!(!triangle_box_overlap(tri, lo, hi));
        assert!(triangle_box_overlap(tri, UNIT_LO, UNIT_HI), "the corner (1, 1, 1) touches");
    }

    /// The triangle (0.5, 2, 0), (2, 0.5, 0), (2, 2, 0) and the box [−1, 1]³. Its bounding box
    /// x, y ∈ [0.5, 2], z = 0 overlaps the box, and its plane z = 0 crosses it; but its edge
    /// e = (1.5, −1.5, 0) crossed with ẑ gives the axis a = e × ẑ = (−1.5, −1.5, 0), on which
    /// the vertices project to −3.75, −3.75, −6 and the box to ±(1.5 + 1.5) = ±3: the
    /// triangle's greatest −3.75 < −3, separated (the box corner (1, 1) has x + y = 2, the edge's
    /// line x + y = 2.5). Moved by −0.25 along x and y the edge's line becomes x + y = 2 and
    /// touches that corner: overlap.
    #[test]
    fn separated_by_an_edge_axis_only() {
        let tri = [[0.5, 2.0, 0.0], [2.0, 0.5, 0.0], [2.0, 2.0, 0.0]];
        let h = [1.0; 3];
        assert!(box_axes_overlap(&tri, h));
        assert!(plane_overlap(&tri, h));
        assert!(!edge_axes_overlap(&tri, h));
        assert!(!triangle_box_overlap(tri, UNIT_LO, UNIT_HI));
        let moved = tri.map(|p| [p[0] - 0.25, p[1] - 0.25, p[2]]);
        assert!(triangle_box_overlap(moved, UNIT_LO, UNIT_HI), "the edge touches the corner (1, 1)");
    }

    /// A wall: two triangles spanning x 0..1 at y = 0.52 (0.519999981 as f32), z 0..2, on the
    /// 5 cm grid of 1 × 1 m from (0, 0) (20 × 20 cells) over the band 0.1..0.5 m. The plane
    /// y = 0.52 lies inside only row j = 10 (y 0.50..0.55; 0.50 < 0.52 < 0.55, so it touches no
    /// row boundary); the wall's z 0..2 covers the band and its x 0..1 every column i = 0..19:
    /// exactly 20 cells (10·20 + i), i = 0..19, are occupied, 380 free. From the band's bounds
    /// instead (x 0..1, y 0.52..0.52: 20 × 1 cells, at least one row) the grid is one cell wider
    /// each side: origin (−0.05, 0.47), 22 × 3 cells; the wall then lies on the row 0/1 boundary
    /// (0.47 + 0.05), so rounding decides which of the two it touches, but columns 1..=20
    /// (x 0..1) of one of them are occupied, and row 2 (y 0.57..0.62) is free. Above the wall
    /// (band 2.01..3) no cell is.
    #[test]
    fn wall_on_a_five_centimetre_grid() {
        let v = |x: f32, z: f32| Vec3::new(x, 0.52, z);
        let wall = [[v(0.0, 0.0), v(1.0, 0.0), v(1.0, 2.0)], [v(0.0, 0.0), v(1.0, 2.0), v(0.0, 2.0)]];
        let spec = spec_for(&wall, 0.05, [0.1, 0.5], Some(([1.0, 1.0], [0.0, 0.0]))).unwrap();
        assert_eq!((spec.width, spec.height), (20, 20));
        let grid = true_grid(&wall, &spec);
        let occupied: Vec<usize> = (0..grid.len()).filter(|&k| grid[k]).collect();
        let expected: Vec<usize> = (0..20).map(|i| spec.index(i, 10)).collect();
        assert_eq!(occupied, expected);

        let from_band = spec_for(&wall, 0.05, [0.1, 0.5], None).unwrap();
        assert_eq!((from_band.width, from_band.height), (22, 3));
        assert!((from_band.origin[0] + 0.05).abs() < 1e-9 && (from_band.origin[1] - 0.47).abs() < 1e-7);
        let grid = true_grid(&wall, &from_band);
        let row_full = |j: u32| (1..=20).all(|i| grid[from_band.index(i, j)]);
        assert!(row_full(0) || row_full(1), "the wall's row");
        assert!((0..22).all(|i| !grid[from_band.index(i, 2)]), "row 2 is beyond the wall");
        assert!(true_grid(&wall, &GridSpec { z_min_m: 2.01, z_max_m: 3.0, ..spec }).iter().all(|&o| !o));
    }

    /// The refusals name their field: a band with z_max_m ≤ z_min_m, a zero resolution, a band
    /// above the wall (top z = 2) when the grid comes from it, and 10⁴ × 10⁴ m at 5 cm
    /// (2·10⁵ × 2·10⁵ = 4·10¹⁰ cells > 2²⁶).
    #[test]
    fn spec_refusals_name_the_field() {
        let wall = [[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, 2.0)]];
        let msg = |r: Result<GridSpec>| r.map(|_| ()).unwrap_err().to_string();
        assert!(msg(spec_for(&wall, 0.05, [1.0, 0.5], None)).contains("z_max_m"));
        assert!(msg(spec_for(&wall, 0.05, [0.5, 0.5], None)).contains("z_max_m"));
        assert!(msg(spec_for(&wall, 0.0, [0.1, 0.5], None)).contains("resolution_m"));
        assert!(msg(spec_for(&wall, 0.05, [2.5, 3.0], None)).contains("z_min_m"));
        assert!(msg(spec_for(&wall, 0.05, [0.1, 0.5], Some(([1e4, 1e4], [0.0, 0.0])))).contains("2^26"));
        assert!(msg(spec_for(&wall, 0.05, [0.1, 0.5], Some(([0.0, 1.0], [0.0, 0.0])))).contains("size_m"));
        assert!(spec_for(&wall, 0.05, [2.5, 3.0], Some(([1.0, 1.0], [0.0, 0.0]))).is_ok(), "an empty band is a map");
    }
}
