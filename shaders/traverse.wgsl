// The one BVH traversal every sensor uses (closest hit and any hit), over the compressed wide
// BVH (Ylitie, Karras, Laine 2017), and over a two-level scene's instances (the static world's
// tree, then the top-level tree over the moving instances, each entered through its inverse
// transform: src/accel/instances.rs). Needs bindings named `bvh_nodes: array<CwNode>`,
// `bvh_triangles: array<Triangle>` and `instances: array<Instance>` in the including shader.
// CPU twins: src/cpu/reference.rs (the BVH2 the wide tree is converted from, the same
// watertight triangle test) and the native packet kernel (src/cpu/packet/instances.rs for the
// instances, over the BVH2 the top-level wide tree is converted from).

// Node groups on the stack: one per level of the wide tree (STACK_SIZE in src/accel/pack.rs).
const STACK_SIZE: u32 = 32u;
// Bound on node visits per ray: a corrupt BVH must not hang a driver without a watchdog.
const MAX_VISITS: u32 = 1000000u;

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

// A node group on the traversal stack: (first inner child, hit bits 24-31 | inner-slot mask
// 0-7).
alias Stack = array<vec2<u32>, STACK_SIZE>;

// Visits the nearest child left in `group` (the rest kept on the stack) with the ray in the
// tree's frame: `group` becomes the child's inner children the ray enters; returns its leaves
// the ray enters, (first primitive, unary count at each leaf's offset).
fn visit_node(group: ptr<function, vec2<u32>>, stack: ptr<function, Stack>, sp: ptr<function, u32>, o: vec3<f32>, inv: vec3<f32>, oct_inv4: u32, tmin: f32, tmax: f32) -> vec2<u32> {
    let g = *group;
    let bit = firstLeadingBit(g.y);
    let slot = (bit - 24u) ^ (oct_inv4 & 0xffu);
    let index = g.x + countOneBits(g.y & ~(0xffffffffu << slot));
    let rest = vec2<u32>(g.x, g.y & ~(1u << bit));
    if (rest.y & 0xff000000u) != 0u && *sp < STACK_SIZE {
        (*stack)[*sp] = rest;
        *sp += 1u;
    }
    let n = bvh_nodes[index];
    let mask = intersect_node(n, o, inv, oct_inv4, tmin, tmax);
    *group = vec2<u32>(n.child_base, (mask & 0xff000000u) | (n.e_imask >> 24u));
    return vec2<u32>(n.prim_base, mask & 0x00ffffffu);
}

// Tests the triangles of leaf group `tris` (first triangle, bit per triangle) against the ray
// in the tree's frame, keeping the nearest hit in `best` (of instance `inst`).
fn test_triangles(tris: vec2<u32>, o: vec3<f32>, sh: RayShear, tmin: f32, best: ptr<function, Best>, inst: u32) {
    var bits = tris.y;
    while bits != 0u {
        let k = firstLeadingBit(bits);
        bits &= ~(1u << k);
        let h = intersect_triangle(o, sh, bvh_triangles[tris.x + k], tmin, (*best).t);
        if h.x < (*best).t {
            *best = Best(h.x, h.y, h.z, tris.x + k, inst);
        }
    }
}

// The hit `best` found for `ray` (its instance's at fraction `s` of the frame), or a miss.
fn hit_of(ray: Ray, best: Best, s: f32) -> Hit {
    if best.tri == NO_HIT {
        return miss_hit();
    }
    let tri = bvh_triangles[best.tri];
    var nrm = normalize(cross(tri.v1 - tri.v0, tri.v2 - tri.v0));
    var prim = tri.prim;
    if best.inst != NO_HIT {
        let xf = instances[best.inst];
        // Back to the world by the inverse transpose of the instance's transform.
        if xf.moves != 0u && s != 0.0 {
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

// The nearest hit of `ray` (with `any_hit` the first found) in the static world's tree, rooted
// at node 0, in a loop of its own: a scene without moving objects casts as fast as before
// instances existed, and a two-level one walks the bulk of its triangles with the least state.
fn walk_world(ray: Ray, any_hit: bool) -> Best {
    var best = Best(ray.tmax, 0.0, 0.0, NO_HIT, NO_HIT);
    let inv = vec3<f32>(safe_inv(ray.dir.x), safe_inv(ray.dir.y), safe_inv(ray.dir.z));
    let sh = ray_shear(ray.dir);
    let oct_inv4 = octant_inv4(ray.dir);
    var stack: Stack;
    var sp = 0u;
    var group = vec2<u32>(0u, 0x80000000u);
    for (var visit = 0u; visit < MAX_VISITS; visit++) {
        if (group.y & 0xff000000u) != 0u {
            let tris = visit_node(&group, &stack, &sp, ray.origin, inv, oct_inv4, ray.tmin, best.t);
            test_triangles(tris, ray.origin, sh, ray.tmin, &best, NO_HIT);
        }
        if any_hit && best.tri != NO_HIT {
            break;
        }
        if (group.y & 0xff000000u) != 0u {
            continue;
        }
        if sp == 0u {
            break;
        }
        sp--;
        group = stack[sp];
    }
    return best;
}

// Casts `ray`: the closest hit, or with `any_hit` the first hit found (for visibility), over
// the static world's tree when `world` (`walk_world`), then, when `tlas_root` is not NO_HIT,
// over the moving instances: the top-level tree (a wide tree like the others, rooted at node
// `tlas_root`, its leaves instances) is walked and each instance whose box the ray enters
// before the nearest hit so far is traversed in its own frame, where it is at the ray's time
// `s` (the fraction of the frame the instances sweep). That walk takes one step a turn, in
// whichever tree the ray is (a node of the top-level tree or of a mesh's, or entering an
// instance), so that rays of one SIMD group in different phases advance together rather than
// wait on each other's whole walks (Aila and Laine 2009, if-if). One stack holds both trees'
// node groups: an instance's above the top-level groups still to visit (STACK_SIZE bounds
// both together, src/gpu/raycast.rs).
fn trace_ray(ray: Ray, any_hit: bool, world: bool, tlas_root: u32, s: f32) -> Hit {
    // An empty interval (disabled rays use tmax = 0; NaN fails the test too) hits nothing. The
    // box test must not see it: min/max return the non-NaN operand, so a NaN origin with
    // tmax = tmin would enter every box.
    if !(ray.tmax > ray.tmin) {
        return miss_hit();
    }
    var best = Best(ray.tmax, 0.0, 0.0, NO_HIT, NO_HIT);
    if world {
        best = walk_world(ray, any_hit);
    }
    if tlas_root == NO_HIT || (any_hit && best.tri != NO_HIT) {
        return hit_of(ray, best, s);
    }
    // The ray in the frame of the tree being walked, and the instance it is (NO_HIT: the
    // top-level tree's, the world's frame).
    var o = ray.origin;
    var inv = vec3<f32>(safe_inv(ray.dir.x), safe_inv(ray.dir.y), safe_inv(ray.dir.z));
    var sh = ray_shear(ray.dir);
    var oct_inv4 = octant_inv4(ray.dir);
    var inst = NO_HIT;
    // Whether the tree being walked is the top-level one.
    var top = true;
    var stack: Stack;
    var sp = 0u;
    // The stack depth below which the groups belong to the top-level tree (0 in it).
    var base = 0u;
    // Node group: (first inner child, hit bits 24-31 | inner-slot mask 0-7); the top-level
    // root alone.
    var group = vec2<u32>(tlas_root, 0x80000000u);
    // The instances of the last top-level node's leaves still to enter: (first, bits).
    var pending = vec2<u32>(0u);
    for (var visit = 0u; visit < MAX_VISITS; visit++) {
        if top && pending.y != 0u {
            // Enter the next instance of the top-level leaves the ray hit; the node's inner
            // children left wait on the stack below the instance's groups.
            let bit = firstLeadingBit(pending.y);
            pending.y &= ~(1u << bit);
            let k = pending.x + bit;
            if (group.y & 0xff000000u) != 0u && sp < STACK_SIZE {
                stack[sp] = group;
                sp++;
            }
            base = sp;
            var d = ray.dir;
            if instances[k].moves != 0u && s != 0.0 {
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
            top = false;
            group = vec2<u32>(instances[k].root, 0x80000000u);
        }
        if (group.y & 0xff000000u) != 0u {
            let leaves = visit_node(&group, &stack, &sp, o, inv, oct_inv4, ray.tmin, best.t);
            if top {
                pending = leaves;
            } else {
                test_triangles(leaves, o, sh, ray.tmin, &best, inst);
            }
        }
        if any_hit && best.tri != NO_HIT {
            break;
        }
        if (group.y & 0xff000000u) != 0u || (top && pending.y != 0u) {
            continue;
        }
        if sp > base {
            sp--;
            group = stack[sp];
            continue;
        }
        // The tree is done: the top-level one is the last; after an instance's, back to the
        // world's frame in the top-level tree.
        if top {
            break;
        }
        o = ray.origin;
        inv = vec3<f32>(safe_inv(ray.dir.x), safe_inv(ray.dir.y), safe_inv(ray.dir.z));
        sh = ray_shear(ray.dir);
        oct_inv4 = octant_inv4(ray.dir);
        inst = NO_HIT;
        top = true;
        base = 0u;
    }
    return hit_of(ray, best, s);
}
