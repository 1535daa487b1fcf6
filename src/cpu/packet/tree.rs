// The eight-wide tree the packets traverse: its nodes, its triangles in leaf order, the scene
// that holds them ([`PacketBvh`]), and the collapse of the run's BVH2 into it.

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

/// A triangle in leaf order, 48 bytes: vertices and the unit normal of (v1 − v0) × (v2 − v0)
/// (the plane of the distance test and the hit's normal). Its scene index and material are
/// the tree's, by slot ([`PacketBvh::prims`], [`PacketBvh::materials`]): in the record they
/// would cost a third more memory for what only a hit reads.
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
struct Tri {
    a: [f32; 3],
    b: [f32; 3],
    c: [f32; 3],
    n: [f32; 3],
}

impl Tri {
    /// A record of triangle `t`.
    fn new(t: &[glam::Vec3; 3]) -> Tri {
        let [a, b, c] = t.map(Vec3A::from);
        let n = (b - a).cross(c - a).normalize_or_zero();
        Tri { a: a.into(), b: b.into(), c: c.into(), n: n.into() }
    }

    /// The triangle's vertices.
    fn vertices(&self) -> [glam::Vec3; 3] {
        [self.a.into(), self.b.into(), self.c.into()]
    }
}

/// The packet traversal's scene: nodes, triangles in leaf order, and by slot their scene
/// indices and materials.
pub struct PacketBvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
    /// Per triangle slot, the scene index a hit on it reports.
    prims: Vec<u32>,
    /// Per triangle slot, its material.
    materials: Vec<u32>,
    stack: usize,
    isa: Isa,
    /// Packets whose rows are runs of consecutive rays load and store whole records by SIMD
    /// transposes (AVX2, AVX-512); false: lane by lane (tests pin the transposes to it).
    records: bool,
    /// With moving objects: their instances, traversed after this tree (the static world's).
    instances: Option<Box<PacketInstances>>,
}
/// A packed child: its box (lo.xyz, hi.xyz), node index or first triangle, triangle count.
type Child = ([f32; 6], u32, u16);

/// Re-packs the obvhs BVH2 as an eight-wide tree, depth first: a subtree's nodes lie
/// together in memory. A leaf child keeps the BVH2 leaf's range of `primitive_indices`, which
/// is the triangle records' order (a subtree's triangles lie together too, since the build
/// gives each subtree a contiguous range).
struct Packer<'a> {
    bvh: &'a obvhs::bvh2::Bvh2,
    nodes: Vec<Node>,
}

impl Packer<'_> {
    fn aabb(&self, i: usize) -> [f32; 6] {
        let a = &self.bvh.nodes[i].aabb;
        [a.min.x, a.min.y, a.min.z, a.max.x, a.max.y, a.max.z]
    }

    /// Packs obvhs inner node `i` at the next free slot; returns the slot. Its children are
    /// the BVH2 subtree's frontier grown from `i`'s two by opening the inner child of largest
    /// surface area until there are eight or only leaves (the usual collapse of a binary tree
    /// into a wide one).
    fn inner(&mut self, i: usize) -> Result<u32> {
        let slot = self.nodes.len();
        self.nodes.push(Node::EMPTY);
        let bvh = &self.bvh.nodes;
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

    /// Packs obvhs node `i` as a child: a leaf keeps its range, an inner node is packed.
    fn child(&mut self, i: usize) -> Result<Child> {
        let b = self.aabb(i);
        let n = &self.bvh.nodes[i];
        if !n.is_leaf() {
            return Ok((b, self.inner(i)?, 0));
        }
        let count = u16::try_from(n.prim_count)
            .map_err(|_| Error::Limit(format!("a BVH leaf holds {} triangles: at most 65535", n.prim_count)))?;
        Ok((b, n.first_index, count))
    }
}
