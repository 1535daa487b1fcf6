// The traversal: a packet's walk down the eight-wide tree, nearest child first, and each lane's
// hit record.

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

impl PacketBvh {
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
                        prefetch_records(self.nodes.as_ptr().wrapping_add(index as usize), 1);
                        Mask::MAX << f
                    } else {
                        let m = p.entering::<K>(&b, first);
                        if m == 0 {
                            continue;
                        }
                        prefetch_records(self.tris.as_ptr().wrapping_add(index as usize), count as usize);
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
        if p.prim[lane] == NO_HIT {
            return GpuHit::MISS;
        }
        let (tri, prim, material, rotation) = self.lane_triangle(p, lane);
        let n = Vec3A::from(tri.n);
        let n = rotation.map_or(n, |r| (r * n).normalize());
        let d = Vec3A::new(p.d[0][lane], p.d[1][lane], p.d[2][lane]);
        let n = if n.dot(d) > 0.0 { -n } else { n };
        GpuHit { t: p.t[lane], prim, u: p.u[lane], v: p.v[lane], normal: n.into(), material }
    }
}
