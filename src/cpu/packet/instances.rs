// Two-level casts (src/accel/instances.rs): after the static world's tree, the packet walks
// the top-level tree over the moving instances, and at each instance it enters moves its rays
// into the instance's frame and traverses the instance's mesh tree, with every lane's closest
// hit so far as its bound. WGSL twin: `trace_ray` in shaders/traverse.wgsl.

/// Top-level nodes the walk's stack holds ([`Tlas::check_depth`]).
const TLAS_STACK: usize = crate::accel::instances::TLAS_STACK;

/// The moving part of a two-level scene: each distinct mesh's eight-wide tree, the instances,
/// and the frame's top-level tree.
struct PacketInstances {
    meshes: Vec<PacketBvh>,
    instances: Vec<Instance>,
    /// The top-level BVH2 (boxes lo.xyz hi.xyz, first child or instance, instance count).
    tlas: Vec<([f32; 6], u32, u32)>,
    /// Instance indices in leaf order.
    order: Vec<u32>,
    to_local: Vec<glam::Affine3A>,
    rotation: Vec<glam::Mat3A>,
    sweep: Vec<Sweep>,
}

impl PacketBvh {
    /// The packet kernel's form of a two-level scene, with its instances placed by `tlas`.
    pub fn instanced(inst: &Instanced, tlas: &Tlas) -> Result<PacketBvh> {
        let part = |p: &crate::accel::instances::Part| PacketBvh::build(&p.accel, &p.material, Some(&p.prims));
        let mut top = match &inst.world {
            Some(w) => part(w)?,
            None => PacketBvh {
                nodes: vec![Node::EMPTY],
                tris: Vec::new(),
                prims: Vec::new(),
                materials: Vec::new(),
                stack: WIDTH * 2,
                isa: Isa::detect(),
                records: true,
                instances: None,
            },
        };
        let meshes = inst.meshes.iter().map(part).collect::<Result<Vec<_>>>()?;
        top.stack = meshes.iter().map(|m| m.stack).fold(top.stack, usize::max);
        top.instances = Some(Box::new(PacketInstances {
            meshes,
            instances: inst.instances.clone(),
            tlas: Vec::new(),
            order: Vec::new(),
            to_local: Vec::new(),
            rotation: Vec::new(),
            sweep: Vec::new(),
        }));
        top.place(tlas)?;
        Ok(top)
    }

    /// Places the instances as `tlas` has them (a new frame). Fails on a top-level tree deeper
    /// than the walk's stack.
    pub fn place(&mut self, tlas: &Tlas) -> Result<()> {
        let Some(ins) = self.instances.as_deref_mut() else {
            return Err(Error::Limit("instances placed on a tree without instances".into()));
        };
        tlas.check_depth()?;
        ins.tlas.clear();
        ins.tlas.extend(tlas.bvh2.nodes.iter().map(|n| {
            let (a, b) = (n.aabb.min, n.aabb.max);
            ([a.x, a.y, a.z, b.x, b.y, b.z], n.first_index, n.prim_count)
        }));
        ins.order.clone_from(&tlas.bvh2.primitive_indices);
        ins.to_local.clone_from(&tlas.to_local);
        ins.rotation.clone_from(&tlas.rotation);
        ins.sweep.clone_from(&tlas.sweep);
        Ok(())
    }

    /// Walks the top-level tree and traverses every instance some lane enters, in its frame.
    #[inline(always)]
    fn trace_instances<const K: u8, const ANY: bool>(&self, ins: &PacketInstances, p: &mut Packet, stack: &mut [Item]) {
        p.inst = [NO_HIT; LANES];
        p.far_hi = hmax(&p.far);
        if ANY && p.far_hi == f32::NEG_INFINITY {
            return;
        }
        let (wo, wd) = (p.o, p.d);
        // A packet whose rays share one time (a camera's, a sonar's) places each moving
        // instance once for all its lanes.
        let s0 = p.s[p.first as usize];
        let one_time = p.s.iter().all(|&s| s == s0);
        let mut todo = [0u32; TLAS_STACK];
        let mut sp = 1;
        let mut moved = false;
        while sp > 0 {
            sp -= 1;
            let (b, first, count) = ins.tlas[todo[sp] as usize];
            if p.enters::<K>(&b, p.first).is_none() {
                continue;
            }
            if count == 0 {
                todo[sp] = first;
                todo[sp + 1] = first + 1;
                sp += 2;
                continue;
            }
            for &i in &ins.order[first as usize..(first + count) as usize] {
                let sweep = &ins.sweep[i as usize];
                let placed;
                // At the frame's start the stored start transform (as the WGSL walk takes it).
                let xf = if sweep.moves() && one_time && s0 != 0.0 {
                    let (q, t, k) = sweep.at(s0);
                    placed = glam::Affine3A::from_scale_rotation_translation(k, q, t).inverse();
                    &placed
                } else {
                    &ins.to_local[i as usize]
                };
                let per_lane = sweep.moves() && !one_time;
                for l in 0..LANES {
                    let (o, d) = (Vec3A::new(wo[0][l], wo[1][l], wo[2][l]), Vec3A::new(wd[0][l], wd[1][l], wd[2][l]));
                    // An instance moving within the frame stands where it is at the lane's time.
                    let (o, d) = if per_lane {
                        let (q, t, k) = sweep.at(p.s[l]);
                        let (back, k) = (q.conjugate(), Vec3A::from(k));
                        (back * (o - Vec3A::from(t)) / k, back * d / k)
                    } else {
                        (xf.transform_point3a(o), xf.matrix3 * d)
                    };
                    for k in 0..3 {
                        p.o[k][l] = o[k];
                        p.d[k][l] = d[k];
                    }
                }
                p.orient::<K>();
                moved = true;
                let (t0, prim0) = (p.t, p.prim);
                ins.meshes[ins.instances[i as usize].mesh as usize].trace::<K, ANY>(p, stack);
                for l in 0..LANES {
                    if p.prim[l] != prim0[l] || p.t[l].to_bits() != t0[l].to_bits() {
                        p.inst[l] = i;
                    }
                }
                p.far_hi = hmax(&p.far);
                if ANY && p.far_hi == f32::NEG_INFINITY {
                    break;
                }
            }
            if moved {
                // Back in the world frame for the next top-level boxes.
                (p.o, p.d) = (wo, wd);
                p.orient::<K>();
                moved = false;
            }
            if ANY && p.far_hi == f32::NEG_INFINITY {
                return;
            }
        }
    }

    /// Lane `lane`'s triangle, its scene index and material, and the matrix of its normal into
    /// the world at the lane's time (none for the static world's).
    #[inline(always)]
    fn lane_triangle(&self, p: &Packet, lane: usize) -> (&Tri, u32, u32, Option<glam::Mat3A>) {
        let slot = p.prim[lane] as usize;
        match (&self.instances, p.inst[lane]) {
            (Some(ins), i) if i != NO_HIT => {
                let (inst, sweep) = (&ins.instances[i as usize], &ins.sweep[i as usize]);
                let rotation = if sweep.moves() {
                    glam::Mat3A::from_quat(sweep.at(p.s[lane]).0)
                } else {
                    ins.rotation[i as usize]
                };
                let mesh = &ins.meshes[inst.mesh as usize];
                (&mesh.tris[slot], inst.prim_base + mesh.prims[slot], mesh.materials[slot], Some(rotation))
            }
            _ => (&self.tris[slot], self.prims[slot], self.materials[slot], None),
        }
    }
}
