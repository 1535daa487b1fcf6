// The kernel variants' entry points: one per instruction set, compiled with its features, each
// running the set-up, traversal and write-out of a task's packets; the detected set picks one.

#[cfg(target_arch = "x86_64")]
#[cfg(target_arch = "x86_64")]
#[cfg(target_arch = "x86_64")]

/// An entry point compiled with `$features` that runs kernel variant `$k` (the whole task, so
/// that everything it inlines is compiled for those features too).
macro_rules! isa_entry {
    ($name:ident, $features:literal, $k:expr) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        fn $name<P: Iterator<Item = [u32; LANES]>>(
            &self,
            rays: &[GpuRay],
            clock: Clock,
            out: &mut [MaybeUninit<GpuHit>],
            any: bool,
            packets: P,
            stack: &mut [Item],
        ) {
            self.run_with::<{ $k }, P>(rays, clock, out, any, packets, stack)
        }
    };
}

impl PacketBvh {
    /// Traces the packets of one task: `packets` maps lanes to indices into `rays` / `out`.
    fn run<P: Iterator<Item = [u32; LANES]>>(
        &self,
        rays: &[GpuRay],
        clock: Clock,
        out: &mut [MaybeUninit<GpuHit>],
        query: Query,
        packets: P,
    ) {
        let mut stack = vec![Item::ROOT; self.stack];
        let any = query == Query::Any;
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `isa` is Avx512 only when `Isa::detect` found every feature enabled here.
            Isa::Avx512 => unsafe { self.run_avx512(rays, clock, out, any, packets, &mut stack) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX2 and FMA.
            Isa::Avx2 => unsafe { self.run_avx2(rays, clock, out, any, packets, &mut stack) },
            _ => self.run_with::<BASE, P>(rays, clock, out, any, packets, &mut stack),
        }
    }

    isa_entry!(run_avx512, "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma,bmi1,bmi2,popcnt", AVX512);
    isa_entry!(run_avx2, "avx2,fma,bmi1,bmi2,popcnt", AVX2);

    /// Set-up, traversal and write-out of every packet, inlined into the ISA's entry point.
    #[inline(always)]
    fn run_with<const K: u8, P: Iterator<Item = [u32; LANES]>>(
        &self,
        rays: &[GpuRay],
        clock: Clock,
        out: &mut [MaybeUninit<GpuHit>],
        any: bool,
        packets: P,
        stack: &mut [Item],
    ) {
        let p = &mut Packet::empty();
        for index in packets {
            p.load::<K>(rays, index, self.records);
            if self.instances.is_some() {
                p.s = index.map(|i| clock.at(i as usize));
            }
            if p.live == 0 {
                // Absent or disabled rays only: all misses.
            } else if any {
                self.trace::<K, true>(p, stack);
                if let Some(ins) = &self.instances {
                    self.trace_instances::<K, true>(ins, p, stack);
                }
            } else {
                self.trace::<K, false>(p, stack);
                if let Some(ins) = &self.instances {
                    self.trace_instances::<K, false>(ins, p, stack);
                }
            }
            #[cfg(target_arch = "x86_64")]
            if p.rows && out.len() == rays.len() && self.instances.is_none() {
                // SAFETY: as for the gather in `load`, with `out` as long as `rays`.
                unsafe { transpose::scatter(self, p, out) };
                continue;
            }
            for lane in 0..LANES {
                let i = p.index[lane];
                if i != u32::MAX {
                    out[i as usize].write(self.hit(p, lane));
                }
            }
        }
    }
}
