//! Allocator settings for front ends that render many frames in one process.

/// Let glibc's allocator keep freed memory for reuse instead of handing it back to the kernel
/// at once. Each animation frame (and each gallery stage) allocates and frees tens of MB — the
/// mesh, the A-buffer, the image — and by default glibc serves such blocks with fresh `mmap`s
/// and trims its heaps on free, so every frame paid for page faults on zeroed pages again: 200 k
/// minor faults and a sixth of the CPU time of a 24-frame 640×480 animation, 19 k with these
/// settings, same peak memory (bench/run-anim.sh's 20-key scene).
///
/// For the `softex` binary (first thing in `main`) and the Python package (at its first
/// animation: the setting is the whole process's). Only the first call does anything; elsewhere
/// than on glibc (musl, macOS, Windows, the browser) it does nothing.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        // SAFETY: mallopt only sets allocator parameters, and glibc's is thread-safe (it takes
        // the arena lock); the values are in range.
        ONCE.call_once(|| unsafe {
            // 32 MiB is glibc's largest mmap threshold; blocks above it still get their own mapping.
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
        });
    }
}
