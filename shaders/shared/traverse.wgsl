// The one BVH traversal every sensor uses (closest hit and any hit). Needs bindings named
// `bvh_nodes: array<BvhNode>` and `bvh_triangles: array<Triangle>` in the including shader.
// CPU twin: src/cpu/reference.rs (same slab test and Möller–Trumbore intersection).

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
    let exit = min(min(tf.x, tf.y), min(tf.z, tmax));
    return select(f32_inf(), enter, enter <= exit);
}

// Möller–Trumbore: (t, u, v) of the hit with `tri`, t = +inf when there is none in (tmin, tmax).
fn intersect_triangle(o: vec3<f32>, d: vec3<f32>, tri: Triangle, tmin: f32, tmax: f32) -> vec3<f32> {
    let e1 = tri.v1 - tri.v0;
    let e2 = tri.v2 - tri.v0;
    let p = cross(d, e2);
    let det = dot(e1, p);
    let none = vec3<f32>(f32_inf(), 0.0, 0.0);
    if det == 0.0 {
        return none;
    }
    let inv_det = 1.0 / det;
    let s = o - tri.v0;
    let u = dot(s, p) * inv_det;
    if u < 0.0 || u > 1.0 {
        return none;
    }
    let q = cross(s, e1);
    let v = dot(d, q) * inv_det;
    if v < 0.0 || u + v > 1.0 {
        return none;
    }
    let t = dot(e2, q) * inv_det;
    if t > tmin && t < tmax {
        return vec3<f32>(t, u, v);
    }
    return none;
}

// Casts `ray`: the closest hit, or with `any_hit` the first hit found (for visibility).
fn trace_ray(ray: Ray, any_hit: bool) -> Hit {
    let o = ray.origin;
    let d = ray.dir;
    let inv = vec3<f32>(safe_inv(d.x), safe_inv(d.y), safe_inv(d.z));
    var best_t = ray.tmax;
    var best_tri = NO_HIT;
    var best_uv = vec2<f32>(0.0);
    var stack: array<u32, STACK_SIZE>;
    var sp = 0u;
    var node = 0u;
    var done = false;
    for (var visit = 0u; visit < MAX_VISITS && !done; visit++) {
        let n = bvh_nodes[node];
        let tl = slab(o, inv, n.left_min, n.left_max, ray.tmin, best_t);
        let tr = slab(o, inv, n.right_min, n.right_max, ray.tmin, best_t);
        var go_left = tl < f32_inf();
        var go_right = tr < f32_inf();
        if go_left && n.left_count > 0u {
            go_left = false;
            for (var i = n.left_index; i < n.left_index + n.left_count; i++) {
                let h = intersect_triangle(o, d, bvh_triangles[i], ray.tmin, best_t);
                if h.x < best_t {
                    best_t = h.x;
                    best_tri = i;
                    best_uv = h.yz;
                }
            }
        }
        if go_right && n.right_count > 0u {
            go_right = false;
            for (var i = n.right_index; i < n.right_index + n.right_count; i++) {
                let h = intersect_triangle(o, d, bvh_triangles[i], ray.tmin, best_t);
                if h.x < best_t {
                    best_t = h.x;
                    best_tri = i;
                    best_uv = h.yz;
                }
            }
        }
        if any_hit && best_tri != NO_HIT {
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
    if best_tri == NO_HIT {
        return miss_hit();
    }
    let tri = bvh_triangles[best_tri];
    var nrm = normalize(cross(tri.v1 - tri.v0, tri.v2 - tri.v0));
    if dot(nrm, d) > 0.0 {
        nrm = -nrm;
    }
    return Hit(best_t, tri.prim, best_uv.x, best_uv.y, nrm, tri.material);
}
