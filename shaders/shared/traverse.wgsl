// The one BVH traversal every sensor uses (closest hit and any hit). Needs bindings named
// `bvh_nodes: array<BvhNode>` and `bvh_triangles: array<Triangle>` in the including shader.
// CPU twin: src/cpu/reference.rs (same BVH, same watertight triangle test).

const STACK_SIZE: u32 = 64u;
// Bound on node visits per ray: a corrupt BVH must not hang a driver without a watchdog.
const MAX_VISITS: u32 = 1000000u;

// Safe reciprocal: keeps 0·inf out of the slab test.
fn safe_inv(x: f32) -> f32 {
    let big = 1e30;
    if abs(x) < 1e-30 {
        return select(-big, big, x >= 0.0);
    }
    return 1.0 / x;
}

// Entry distance of the ray into box [lo, hi] within [tmin, tmax], or +inf.
fn slab(o: vec3<f32>, inv: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, tmin: f32, tmax: f32) -> f32 {
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    let tn = min(t0, t1);
    let tf = max(t0, t1);
    let enter = max(max(tn.x, tn.y), max(tn.z, tmin));
    // Exit pushed out by 2γ₃ (Ize 2013) so rounding never culls a box a ray touches: flat
    // boxes (a floor) and shared faces stay hit.
    let exit = min(min(tf.x, tf.y) * 1.0000004, min(tf.z * 1.0000004, tmax));
    return select(f32_inf(), enter, enter <= exit);
}

// Per-ray set-up of the watertight triangle test (Woop, Benthin, Wald 2013): axes permuted so
// that z is the ray's dominant axis, and the shear that maps the ray onto +z.
struct RayShear {
    k: vec3<u32>,
    s: vec3<f32>,
}

fn ray_shear(d: vec3<f32>) -> RayShear {
    let a = abs(d);
    var kz = 2u;
    if a.x >= a.y && a.x >= a.z {
        kz = 0u;
    } else if a.y >= a.z {
        kz = 1u;
    }
    var kx = (kz + 1u) % 3u;
    var ky = (kx + 1u) % 3u;
    if d[kz] < 0.0 {
        let tmp = kx;
        kx = ky;
        ky = tmp;
    }
    let sz = 1.0 / d[kz];
    return RayShear(vec3<u32>(kx, ky, kz), vec3<f32>(d[kx] * sz, d[ky] * sz, sz));
}

// Watertight ray/triangle test: (t, u, v) of the hit in (tmin, tmax), t = +inf when there is
// none. Rays through a shared edge or vertex hit at least one of its triangles: no cracks.
fn intersect_triangle(o: vec3<f32>, sh: RayShear, tri: Triangle, tmin: f32, tmax: f32) -> vec3<f32> {
    let none = vec3<f32>(f32_inf(), 0.0, 0.0);
    let a = tri.v0 - o;
    let b = tri.v1 - o;
    let c = tri.v2 - o;
    let k = sh.k;
    let ax = a[k.x] - sh.s.x * a[k.z];
    let ay = a[k.y] - sh.s.y * a[k.z];
    let bx = b[k.x] - sh.s.x * b[k.z];
    let by = b[k.y] - sh.s.y * b[k.z];
    let cx = c[k.x] - sh.s.x * c[k.z];
    let cy = c[k.y] - sh.s.y * c[k.z];
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return none;
    }
    let det = u + v + w;
    if det == 0.0 {
        return none;
    }
    let tt = u * sh.s.z * a[k.z] + v * sh.s.z * b[k.z] + w * sh.s.z * c[k.z];
    let t = tt / det;
    if t > tmin && t < tmax {
        return vec3<f32>(t, v / det, w / det);
    }
    return none;
}

// The nearest hit found so far: distance, barycentrics, triangle slot (NO_HIT for none).
struct Best {
    t: f32,
    u: f32,
    v: f32,
    tri: u32,
}

// Tests the leaf's triangles [first, first + count) and keeps the nearest hit.
fn intersect_leaf(first: u32, count: u32, o: vec3<f32>, sh: RayShear, tmin: f32, best_in: Best) -> Best {
    var best = best_in;
    for (var i = first; i < first + count; i++) {
        let h = intersect_triangle(o, sh, bvh_triangles[i], tmin, best.t);
        if h.x < best.t {
            best = Best(h.x, h.y, h.z, i);
        }
    }
    return best;
}

// Casts `ray`: the closest hit, or with `any_hit` the first hit found (for visibility).
fn trace_ray(ray: Ray, any_hit: bool) -> Hit {
    // An empty interval (disabled rays use tmax = 0; NaN fails the test too) hits nothing. The
    // slab test must not see it: min/max return the non-NaN operand, so a NaN origin with
    // tmax = tmin would enter every box.
    if !(ray.tmax > ray.tmin) {
        return miss_hit();
    }
    let o = ray.origin;
    let d = ray.dir;
    let inv = vec3<f32>(safe_inv(d.x), safe_inv(d.y), safe_inv(d.z));
    let sh = ray_shear(d);
    var best = Best(ray.tmax, 0.0, 0.0, NO_HIT);
    var stack: array<u32, STACK_SIZE>;
    var sp = 0u;
    var node = 0u;
    var done = false;
    for (var visit = 0u; visit < MAX_VISITS && !done; visit++) {
        let n = bvh_nodes[node];
        let tl = slab(o, inv, n.left_min, n.left_max, ray.tmin, best.t);
        let tr = slab(o, inv, n.right_min, n.right_max, ray.tmin, best.t);
        var go_left = tl < f32_inf();
        var go_right = tr < f32_inf();
        if go_left && n.left_count > 0u {
            go_left = false;
            best = intersect_leaf(n.left_index, n.left_count, o, sh, ray.tmin, best);
        }
        if go_right && n.right_count > 0u {
            go_right = false;
            best = intersect_leaf(n.right_index, n.right_count, o, sh, ray.tmin, best);
        }
        if any_hit && best.tri != NO_HIT {
            break;
        }
        if go_left && go_right {
            let near_left = tl <= tr;
            let far = select(n.left_index, n.right_index, near_left);
            node = select(n.right_index, n.left_index, near_left);
            if sp < STACK_SIZE {
                stack[sp] = far;
                sp++;
            }
        } else if go_left {
            node = n.left_index;
        } else if go_right {
            node = n.right_index;
        } else if sp > 0u {
            sp--;
            node = stack[sp];
        } else {
            done = true;
        }
    }
    if best.tri == NO_HIT {
        return miss_hit();
    }
    let tri = bvh_triangles[best.tri];
    var nrm = normalize(cross(tri.v1 - tri.v0, tri.v2 - tri.v0));
    if dot(nrm, d) > 0.0 {
        nrm = -nrm;
    }
    return Hit(best.t, tri.prim, best.u, best.v, nrm, tri.material);
}
