// The occupancy grid's passes: the frame's rays mark the cells they pass (free) and end in
// (occupied) by exact grid traversal (Amanatides and Woo 1987), its cones put each cell of their
// boxes in region I or II of the reading (Murphy's sonar model: Bayes' increments; log-odds:
// marks), and `apply` adds each marked cell's frame of evidence to its log-odds once, clamped.
// All geometry is integer (sub-cells of 1/SUB of a cell, directions of length 256) and the
// log-odds fixed point, so the sums are exact in any order. Rust twin:
// src/sensor/occupancy_grid/twin.rs; structs: layout.rs.

const SUB: i32 = 8;
const MARK_FREE: u32 = 1u;
const MARK_OCCUPIED: u32 = 2u;
const MARK_TOUCHED: u32 = 4u;
const MARK_SEEN: u32 = 8u;
const NEVER: u32 = 0xffffffffu;

struct GridParams {
    width: u32,
    height: u32,
    rays: u32,
    cones: u32,
    cone_cells: u32,
    l_min: i32,
    l_max: i32,
    l_hit: i32,
    l_miss: i32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct GridRay {
    o: vec2<i32>,
    e: vec2<i32>,
    hit: u32,
    _pad: array<u32, 3>,
}

struct GridCone {
    o: vec2<i32>,
    axis: vec2<i32>,
    cells: vec4<i32>,
    first: u32,
    s_lo2: u32,
    s_hi2: u32,
    reach2: u32,
    tan_max: u32,
    murphy: u32,
    lut: u32,
    lut_r: u32,
    _pad: array<u32, 4>,
}

@group(0) @binding(0) var<uniform> params: GridParams;
@group(0) @binding(1) var<storage, read> rays: array<GridRay>;
@group(0) @binding(2) var<storage, read> cones: array<GridCone>;
@group(0) @binding(3) var<storage, read> lut: array<i32>;
@group(0) @binding(4) var<storage, read_write> cells: array<i32>;
@group(0) @binding(5) var<storage, read_write> marks: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> delta: array<atomic<i32>>;

// The index of cell c, or NEVER outside the grid.
fn cell_index(c: vec2<i32>) -> u32 {
    if c.x < 0 || c.y < 0 || c.x >= i32(params.width) || c.y >= i32(params.height) {
        return NEVER;
    }
    return u32(c.y) * params.width + u32(c.x);
}

// Sets `bit` of cell c: an atomic OR only when a load finds it clear (the cells near a
// scanner are passed by most of its rays).
fn mark(c: vec2<i32>, bit: u32) {
    let k = cell_index(c);
    if k != NEVER {
        mark_at(k, bit);
    }
}

fn mark_at(k: u32, bit: u32) {
    if (atomicLoad(&marks[k]) & bit) == 0u {
        atomicOr(&marks[k], bit);
    }
}

// The cell holding sub-cell point p (floor division by SUB).
fn cell_of(p: vec2<i32>) -> vec2<i32> {
    return p >> vec2<u32>(3u);
}

// ⌊√n⌋ exactly: the float root corrected by integer comparisons.
fn isqrt(n: u32) -> u32 {
    var s = min(u32(sqrt(f32(n))), 65535u);
    for (var k = 0u; k < 4u && s * s > n; k++) {
        s -= 1u;
    }
    for (var k = 0u; k < 4u && s < 65535u && (s + 1u) * (s + 1u) <= n; k++) {
        s += 1u;
    }
    return s;
}

// One ray: every cell it passes is free, the last occupied when it ends on a surface. The
// next boundary is the nearer of the next x and y ones, compared exactly as |bx − ox|·|dy|
// against |by − oy|·|dx| (a tie, through a corner, steps x first).
@compute @workgroup_size(64)
fn mark_rays(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= params.rays {
        return;
    }
    let r = rays[k];
    var c = cell_of(r.o);
    let end = cell_of(r.e);
    let d = r.e - r.o;
    let ad = vec2<u32>(abs(d));
    let step = select(vec2<i32>(-1), vec2<i32>(1), d > vec2<i32>(0));
    let bound = select(c * SUB, (c + vec2<i32>(1)) * SUB, d > vec2<i32>(0));
    let gap = vec2<u32>(abs(bound - r.o));
    var nx = select(NEVER, gap.x * ad.y, d.x != 0);
    var ny = select(NEVER, gap.y * ad.x, d.y != 0);
    let n = u32(abs(end.x - c.x) + abs(end.y - c.y));
    // A ray whose ends are on the grid stays on it (the grid is convex): its cells are stepped
    // by index, without bounds checks.
    let k0 = cell_index(c);
    if k0 != NEVER && cell_index(end) != NEVER {
        let sx = step.x;
        let sy = step.y * i32(params.width);
        let ix = u32(SUB) * ad.y;
        let iy = u32(SUB) * ad.x;
        var k = i32(k0);
        for (var s = 0u; s < n; s++) {
            mark_at(u32(k), MARK_FREE);
            let x = nx <= ny;
            k += select(sy, sx, x);
            nx += select(0u, ix, x);
            ny += select(iy, 0u, x);
        }
    } else {
        for (var s = 0u; s < n; s++) {
            mark(c, MARK_FREE);
            if nx <= ny {
                c.x += step.x;
                nx += u32(SUB) * ad.y;
            } else {
                c.y += step.y;
                ny += u32(SUB) * ad.x;
            }
        }
    }
    mark(end, select(MARK_FREE, MARK_OCCUPIED, r.hit != 0u));
}

// One cell of one cone's box: in the cone when it lies ahead, within tan_max of the axis
// (tan α = |cross| / dot, times 256) and within reach; region I within the reading's
// tolerance, region II before it.
@compute @workgroup_size(64)
fn cone_cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= params.cone_cells {
        return;
    }
    // The cone whose box holds invocation k: the last with first ≤ k.
    var lo = 0u;
    var hi = params.cones;
    for (var s = 0u; s < 32u && hi - lo > 1u; s++) {
        let mid = (lo + hi) / 2u;
        if cones[mid].first <= k {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let cone = cones[lo];
    let local = k - cone.first;
    let w = u32(cone.cells.z);
    let c = vec2<i32>(cone.cells.x + i32(local % w), cone.cells.y + i32(local / w));
    let index = cell_index(c);
    if index == NEVER {
        return;
    }
    let d = c * SUB + vec2<i32>(SUB / 2) - cone.o;
    let ad = vec2<u32>(abs(d));
    let r2 = ad.x * ad.x + ad.y * ad.y;
    if r2 > cone.reach2 {
        return;
    }
    let dot = d.x * cone.axis.x + d.y * cone.axis.y;
    if dot <= 0 {
        return;
    }
    let cross = u32(abs(d.x * cone.axis.y - d.y * cone.axis.x));
    let q = (cross << 8u) / u32(dot);
    if q > cone.tan_max {
        return;
    }
    let first = r2 >= cone.s_lo2 && r2 <= cone.s_hi2;
    if !first && r2 >= cone.s_lo2 {
        return;
    }
    if cone.murphy != 0u {
        let row = min(isqrt(r2) / u32(SUB), cone.lut_r - 1u) + select(cone.lut_r, 0u, first);
        atomicAdd(&delta[index], lut[cone.lut + row * (cone.tan_max + 1u) + q]);
        atomicOr(&marks[index], MARK_TOUCHED);
    } else {
        atomicOr(&marks[index], select(MARK_FREE, MARK_OCCUPIED, first));
    }
}

// One cell: the frame's evidence added once (a cone's increments; a ray's or log-odds
// cone's occupied mark over its free one), clamped; the marks cleared but for `seen`.
@compute @workgroup_size(64)
fn apply(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= params.width * params.height {
        return;
    }
    let m = atomicLoad(&marks[k]);
    if (m & (MARK_FREE | MARK_OCCUPIED | MARK_TOUCHED)) == 0u {
        return;
    }
    var inc = atomicLoad(&delta[k]);
    if (m & MARK_OCCUPIED) != 0u {
        inc += params.l_hit;
    } else if (m & MARK_FREE) != 0u {
        inc += params.l_miss;
    }
    cells[k] = clamp(cells[k] + inc, params.l_min, params.l_max);
    atomicStore(&marks[k], MARK_SEEN);
    atomicStore(&delta[k], 0);
}
