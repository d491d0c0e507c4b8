//! How the allocator treats the memory a frame frees, for the commands that draw one
//! frame after another (the editor, and `bench raster --scene`, which times its path).
//!
//! A design-view frame of a large model makes and frees some megabytes of lists (the
//! items and their pieces, the culling's per-part results, the bins). glibc's
//! allocator serves the larger ones with fresh mappings, or hands the top of its heap
//! back to the system when they are freed, so the next frame faults the same pages in
//! again: about 550 page faults a frame on the 1 M-triangle brick model of
//! `scripts/brick-model.py`, some 2 ms of system time a frame on one thread
//! (docs/PERFORMANCE.md, session 17). Kept in the heap, the memory is reused by the
//! next frame.

/// Asks glibc to serve allocations below 32 MiB from its heap and to keep freed memory
/// below 1 GiB there, instead of handing it back to the system after each frame. On
/// other C libraries, nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: `mallopt` only sets two of the allocator's parameters; it takes the
        // allocator's lock and may be called at any time from any thread.
        let set = unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30) == 1
        };
        debug_assert!(set, "glibc refused the allocator's parameters");
    }
}
