// The one BVH traversal every sensor uses (closest hit and any hit), over the compressed wide
// BVH (Ylitie, Karras, Laine 2017), and over a two-level scene's instances (the static world's
// tree, then the top-level tree over the moving instances, each entered through its inverse
// transform: src/accel/instances.rs). Needs bindings named `bvh_nodes: array<CwNode>`,
// `bvh_triangles: array<Triangle>`, `instances: array<Instance>` and `tlas_nodes:
// array<TlasNode>` in the including shader. CPU twins: src/cpu/reference.rs (the BVH2 the wide
// tree is converted from, the same watertight triangle test) and the native packet kernel
// (src/cpu/packet/instances.rs for the instances).

// Node groups on the stack: one per level of the wide tree (STACK_SIZE in src/accel/pack.rs).
const STACK_SIZE: u32 = 32u;
// Bound on node visits per ray: a corrupt BVH must not hang a driver without a watchdog.
const MAX_VISITS: u32 = 1000000u;
// Top-level nodes on the stack (TLAS_STACK in src/accel/instances.rs).
const TLAS_STACK: u32 = 64u;

// Safe reciprocal: keeps 0·inf out of the child-box test.
fn safe_inv(x: f32) -> f32 {
    let big = 1e30;
    if abs(x) < 1e-30 {
        return select(-big, big, x >= 0.0);
    }
    return 1.0 / x;
}

// Exit distances are pushed out by 2γ₃ (Ize 2013) so rounding never culls a box a ray
// touches: flat boxes (a floor) and shared faces stay hit.
const EXIT_PAD: f32 = 1.0000004;

const BYTE_SHIFTS: vec4<u32> = vec4<u32>(0u, 8u, 16u, 24u);

// The four bytes of `q`, low byte first.
fn bytes4(q: u32) -> vec4<u32> {
    return (vec4<u32>(q) >> BYTE_SHIFTS) & vec4<u32>(0xffu);
}

// Tests the ray against the eight child boxes of `n`. Returns the node's hit mask: for each
// inner child hit, bit 24 + (slot ^ octant) (so the child nearest along the ray has the
// highest bit); for each leaf hit, its unary triangle count at its triangle offset (bits 0-23).
fn intersect_node(n: CwNode, o: vec3<f32>, inv: vec3<f32>, oct_inv4: u32, tmin: f32, tmax: f32) -> u32 {
    let e = bitcast<vec3<f32>>(((vec3<u32>(n.e_imask) >> vec3<u32>(0u, 8u, 16u)) & vec3<u32>(0xffu)) << vec3<u32>(23u));
    // Box planes are p + q·e; their distances along the ray q·scale + offset.
    let scale = e * inv;
    let offset = (n.p - o) * inv;
    // Near and far planes per axis by the direction's sign: (children 0-3, 4-7).
    let neg = inv < vec3<f32>(0.0);
    let near_x = select(n.x.xy, n.x.zw, neg.x);
    let far_x = select(n.x.zw, n.x.xy, neg.x);
    let near_y = select(n.y.xy, n.y.zw, neg.y);
    let far_y = select(n.y.zw, n.y.xy, neg.y);
    let near_z = select(n.z.xy, n.z.zw, neg.z);
    let far_z = select(n.z.zw, n.z.xy, neg.z);
    var mask = 0u;
    for (var h = 0u; h < 2u; h++) {
        let meta4 = n.child_meta[h];
        // Inner slots (24..31) have bits 3 and 4 set, leaves never: flip their order bits by
        // the octant.
        let inner4 = ((meta4 & (meta4 << 1u)) & 0x10101010u) >> 4u;
        let index4 = (meta4 ^ (oct_inv4 & (inner4 * 0xffu))) & 0x1f1f1f1fu;
        let bits4 = (meta4 >> 5u) & 0x07070707u;
        let tn_x = vec4<f32>(bytes4(near_x[h])) * scale.x + offset.x;
        let tn_y = vec4<f32>(bytes4(near_y[h])) * scale.y + offset.y;
        let tn_z = vec4<f32>(bytes4(near_z[h])) * scale.z + offset.z;
        let tf_x = vec4<f32>(bytes4(far_x[h])) * scale.x + offset.x;
        let tf_y = vec4<f32>(bytes4(far_y[h])) * scale.y + offset.y;
        let tf_z = vec4<f32>(bytes4(far_z[h])) * scale.z + offset.z;
        let enter = max(max(tn_x, tn_y), max(tn_z, vec4<f32>(tmin)));
        let exit = min(min(tf_x, tf_y) * EXIT_PAD, min(tf_z * EXIT_PAD, vec4<f32>(tmax)));
        let child = select(vec4<u32>(0u), bytes4(bits4) << bytes4(index4), enter <= exit);
        mask |= child.x | child.y | child.z | child.w;
    }
    return mask;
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

// The rotation of moving instance `xf` at fraction `s` of the frame: its rotations at the
// start and end interpolated linearly and normalised (src/accel/instances.rs, Sweep::at).
fn instance_rotation(xf: Instance, s: f32) -> vec4<f32> {
    return normalize(xf.q0 * (1.0 - s) + xf.q1 * s);
}

// `v` rotated by unit quaternion `q` (x, y, z, w).
fn rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, v);
    return v + q.w * t + cross(q.xyz, t);
}

// The nearest hit found so far: distance, barycentrics, triangle slot (NO_HIT for none), and
// the instance slot of a moving instance's hit (NO_HIT: the static world's).
struct Best {
    t: f32,
    u: f32,
    v: f32,
    tri: u32,
    inst: u32,
}

// Octant bits of `d`, inverted, in every byte: slot ^ octant orders a node's children.
fn octant_inv4(d: vec3<f32>) -> u32 {
    return select(0x04040404u, 0u, d.x < 0.0) | select(0x02020202u, 0u, d.y < 0.0) | select(0x01010101u, 0u, d.z < 0.0);
}

// Casts `ray`: the closest hit, or with `any_hit` the first hit found (for visibility), over
// the static world's tree when `world`, then over the first `instance_count` instances: the
// top-level tree is walked and each instance whose box the ray enters is traversed in its own
// frame, where it is at the ray's time `s` (the fraction of the frame the instances sweep).
// One loop takes one step a turn, in whichever tree the ray is (a wide node, a top-level node,
// or entering an instance), so that rays of one SIMD group in different phases advance
// together rather than wait on each other's whole walks (Aila and Laine 2009, if-if).
fn trace_ray(ray: Ray, any_hit: bool, world: bool, instance_count: u32, s: f32) -> Hit {
    // An empty interval (disabled rays use tmax = 0; NaN fails the test too) hits nothing. The
    // box test must not see it: min/max return the non-NaN operand, so a NaN origin with
    // tmax = tmin would enter every box.
    if !(ray.tmax > ray.tmin) {
        return miss_hit();
    }
    var best = Best(ray.tmax, 0.0, 0.0, NO_HIT, NO_HIT);
    let world_inv = vec3<f32>(safe_inv(ray.dir.x), safe_inv(ray.dir.y), safe_inv(ray.dir.z));
    // The ray in the frame of the tree being walked, and the instance it is (NO_HIT: the
    // world's).
    var o = ray.origin;
    var inv = world_inv;
    var sh = ray_shear(ray.dir);
    var oct_inv4 = octant_inv4(ray.dir);
    var inst = NO_HIT;
    var stack: array<vec2<u32>, STACK_SIZE>;
    var sp = 0u;
    // Node group: (first inner child, hit bits 24-31 | inner-slot mask 0-7); the world's root
    // alone, when it has a tree.
    var group = vec2<u32>(0u, select(0u, 0x80000000u, world));
    // Triangle group: (first triangle, bit per triangle still to test).
    var tris = vec2<u32>(0u);
    // The top-level nodes still to visit, and the instances of the current leaf to enter.
    var tlas: array<u32, TLAS_STACK>;
    var tsp = select(0u, 1u, instance_count > 0u);
    tlas[0] = 0u;
    var leaf = vec2<u32>(0u);
    for (var visit = 0u; visit < MAX_VISITS; visit++) {
        if (group.y & 0xff000000u) != 0u {
            // Visit the nearest child left in the group; keep the rest for later.
            let bit = firstLeadingBit(group.y);
            let slot = (bit - 24u) ^ (oct_inv4 & 0xffu);
            let index = group.x + countOneBits(group.y & ~(0xffffffffu << slot));
            group.y &= ~(1u << bit);
            if (group.y & 0xff000000u) != 0u && sp < STACK_SIZE {
                stack[sp] = group;
                sp++;
            }
            let n = bvh_nodes[index];
            let mask = intersect_node(n, o, inv, oct_inv4, ray.tmin, best.t);
            group = vec2<u32>(n.child_base, (mask & 0xff000000u) | (n.e_imask >> 24u));
            tris = vec2<u32>(n.prim_base, mask & 0x00ffffffu);
        }
        while tris.y != 0u {
            let k = firstLeadingBit(tris.y);
            tris.y &= ~(1u << k);
            let h = intersect_triangle(o, sh, bvh_triangles[tris.x + k], ray.tmin, best.t);
            if h.x < best.t {
                best = Best(h.x, h.y, h.z, tris.x + k, inst);
            }
        }
        if any_hit && best.tri != NO_HIT {
            break;
        }
        if (group.y & 0xff000000u) != 0u {
            continue;
        }
        if sp > 0u {
            sp--;
            group = stack[sp];
            continue;
        }
        // One tree only (a pipeline without instances compiles the rest away).
        if instance_count == 0u {
            break;
        }
        // The tree is done: enter the current leaf's next instance, else take the next
        // top-level node.
        if leaf.x < leaf.y {
            let k = leaf.x;
            leaf.x++;
            var d = ray.dir;
            if instances[k].moves != 0u {
                // Where the instance is at the ray's time (the direction is not renormalised:
                // a hit's t stays the world's).
                let q = instance_rotation(instances[k], s);
                let back = vec4<f32>(-q.xyz, q.w);
                let scale = mix(instances[k].k0.xyz, instances[k].k1.xyz, s);
                o = rotate(back, ray.origin - mix(instances[k].p0.xyz, instances[k].p1.xyz, s)) / scale;
                d = rotate(back, ray.dir) / scale;
            } else {
                let m = instances[k].to_local;
                o = vec3<f32>(dot(m[0].xyz, ray.origin), dot(m[1].xyz, ray.origin), dot(m[2].xyz, ray.origin)) +
                    vec3<f32>(m[0].w, m[1].w, m[2].w);
                d = vec3<f32>(dot(m[0].xyz, ray.dir), dot(m[1].xyz, ray.dir), dot(m[2].xyz, ray.dir));
            }
            inv = vec3<f32>(safe_inv(d.x), safe_inv(d.y), safe_inv(d.z));
            sh = ray_shear(d);
            oct_inv4 = octant_inv4(d);
            inst = k;
            group = vec2<u32>(instances[k].root, 0x80000000u);
            continue;
        }
        if tsp == 0u {
            break;
        }
        tsp--;
        let n = tlas_nodes[tlas[tsp]];
        let t0 = (n.lo - ray.origin) * world_inv;
        let t1 = (n.hi - ray.origin) * world_inv;
        let near = min(t0, t1);
        let far = max(t0, t1);
        let enter = max(max(near.x, near.y), max(near.z, ray.tmin));
        let exit = min(min(far.x, far.y) * EXIT_PAD, min(far.z * EXIT_PAD, best.t));
        if !(enter <= exit) {
            continue;
        }
        if n.count == 0u {
            if tsp + 2u <= TLAS_STACK {
                tlas[tsp] = n.first;
                tlas[tsp + 1u] = n.first + 1u;
                tsp += 2u;
            }
        } else {
            leaf = vec2<u32>(n.first, n.first + n.count);
        }
    }
    if best.tri == NO_HIT {
        return miss_hit();
    }
    let tri = bvh_triangles[best.tri];
    var nrm = normalize(cross(tri.v1 - tri.v0, tri.v2 - tri.v0));
    var prim = tri.prim;
    if best.inst != NO_HIT {
        let xf = instances[best.inst];
        // Back to the world by the inverse transpose of the instance's transform.
        if xf.moves != 0u {
            nrm = normalize(rotate(instance_rotation(xf, s), nrm / mix(xf.k0.xyz, xf.k1.xyz, s)));
        } else {
            let m = xf.to_local;
            nrm = normalize(nrm.x * m[0].xyz + nrm.y * m[1].xyz + nrm.z * m[2].xyz);
        }
        prim += xf.prim_base;
    }
    if dot(nrm, ray.dir) > 0.0 {
        nrm = -nrm;
    }
    return Hit(best.t, prim, best.u, best.v, nrm, tri.material);
}
