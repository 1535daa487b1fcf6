//! Returning freed heap memory to the system between the stages of a run's set-up.
//!
//! glibc's allocator keeps what a thread frees in that thread's arena for reuse, so after the
//! BVH build (whose parallel tasks free their boxes and node blocks on every worker) the
//! resident size stays near the build's peak although the memory is free. The set-up's later
//! stages (the packet tree, the scene buffers) then add to it, and a run's peak becomes the
//! sum of stages rather than the largest of them. [`trim`] hands the free pages back
//! (`malloc_trim`), where that allocator is the one in use.

/// Gives the allocator's free pages back to the system: a few milliseconds, once per stage
/// of the set-up, never per frame.
pub fn trim() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases memory the allocator holds free.
    unsafe {
        libc::malloc_trim(0);
    }
}
