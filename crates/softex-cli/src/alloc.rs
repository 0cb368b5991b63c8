//! The process's allocator: the system allocator, except that large blocks are mapped on
//! their own, 2 MiB-aligned, and marked for transparent huge pages.
//!
//! Why: a render touches tens to hundreds of MiB of fresh memory once (the mesh, projected
//! vertices, the G-buffer), and on Linux each first touch of a 4 KiB page is a page fault. On
//! small shared machines those faults took a third of a 640×480 render's CPU time. Where the
//! kernel's `transparent_hugepage` setting is `madvise` (a common default) or `always`, a
//! marked block faults once per 2 MiB instead; where it is `never`, the mark is ignored and
//! nothing changes. Blocks below [`HUGE_MIN`] and other platforms use the system allocator.

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks at least this large are mapped on their own and marked for huge pages.
pub const HUGE_MIN: usize = 1 << 20;

/// The huge-page size aimed at (x86-64 and most aarch64 kernels).
const HUGE: usize = 2 << 20;

/// See the module documentation.
pub struct HugePageAlloc;

#[cfg(target_os = "linux")]
impl HugePageAlloc {
    /// The mapped length of a large block of `size` bytes.
    fn mapped_len(size: usize) -> usize {
        size.div_ceil(HUGE) * HUGE
    }

    /// Map `len` bytes (a multiple of [`HUGE`]) at a [`HUGE`]-aligned address, marked for huge
    /// pages; null on failure.
    unsafe fn map(len: usize) -> *mut u8 {
        // Over-map by one huge page, then unmap the unaligned head and the tail.
        let Some(span) = len.checked_add(HUGE) else { return std::ptr::null_mut() };
        // SAFETY: an anonymous private mapping at an address the kernel chooses.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                span,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return std::ptr::null_mut();
        }
        let start = p as usize;
        let aligned = start.next_multiple_of(HUGE);
        // SAFETY: both ranges lie inside the mapping just made and are page-aligned.
        unsafe {
            if aligned > start {
                libc::munmap(p, aligned - start);
            }
            let tail = start + span - (aligned + len);
            if tail > 0 {
                libc::munmap((aligned + len) as *mut libc::c_void, tail);
            }
            // Advice only: failure (e.g. THP compiled out) leaves ordinary pages.
            libc::madvise(aligned as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
        }
        aligned as *mut u8
    }
}

#[cfg(target_os = "linux")]
// SAFETY: large blocks are fresh private mappings of at least the requested size, aligned to
// 2 MiB (so to any `Layout` alignment up to that), unmapped with the same length on dealloc;
// a block's kind is a function of its layout's size alone, which dealloc and realloc receive.
unsafe impl GlobalAlloc for HugePageAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() >= HUGE_MIN && layout.align() <= HUGE {
            // SAFETY: see `map`.
            unsafe { Self::map(Self::mapped_len(layout.size())) }
        } else {
            // SAFETY: forwarded with the caller's guarantees.
            unsafe { System.alloc(layout) }
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() >= HUGE_MIN && layout.align() <= HUGE {
            // Fresh anonymous mappings read as zero.
            // SAFETY: see `map`.
            unsafe { Self::map(Self::mapped_len(layout.size())) }
        } else {
            // SAFETY: forwarded with the caller's guarantees.
            unsafe { System.alloc_zeroed(layout) }
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if layout.size() >= HUGE_MIN && layout.align() <= HUGE {
            // SAFETY: `ptr` came from `map` with this length.
            unsafe {
                libc::munmap(ptr.cast(), Self::mapped_len(layout.size()));
            }
        } else {
            // SAFETY: forwarded with the caller's guarantees.
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let huge = |size: usize| size >= HUGE_MIN && layout.align() <= HUGE;
        match (huge(layout.size()), huge(new_size)) {
            (false, false) => {
                // SAFETY: forwarded with the caller's guarantees.
                unsafe { System.realloc(ptr, layout, new_size) }
            }
            (true, true) => {
                let (old_len, new_len) = (Self::mapped_len(layout.size()), Self::mapped_len(new_size));
                if old_len == new_len {
                    return ptr;
                }
                // Grown in place or moved by the kernel, without copying pages. A moved block is
                // page-aligned but may lose its 2 MiB alignment: only huge-page use suffers,
                // unless the layout asks for more than a page (checked below).
                // SAFETY: `ptr` is a mapping of `old_len` bytes made by `map`.
                let p = unsafe { libc::mremap(ptr.cast(), old_len, new_len, libc::MREMAP_MAYMOVE) };
                if p == libc::MAP_FAILED {
                    return std::ptr::null_mut();
                }
                if (p as usize) % layout.align() != 0 {
                    // Only for alignments above a page: copy into a fresh aligned block.
                    // SAFETY: see `map`; `p` holds `min(old, new)` valid bytes.
                    unsafe {
                        let q = Self::map(new_len);
                        if !q.is_null() {
                            std::ptr::copy_nonoverlapping(p.cast::<u8>(), q, layout.size().min(new_size));
                        }
                        libc::munmap(p, new_len);
                        return q;
                    }
                }
                // SAFETY: the block now spans `new_len` bytes.
                unsafe { libc::madvise(p, new_len, libc::MADV_HUGEPAGE) };
                p.cast()
            }
            _ => {
                // Crossing the threshold: a fresh block of the other kind and a copy.
                // SAFETY: `new_size` is non-zero (the caller's guarantee) with `layout`'s align.
                unsafe {
                    let new_layout = Layout::from_size_align_unchecked(new_size, layout.align());
                    let q = self.alloc(new_layout);
                    if !q.is_null() {
                        std::ptr::copy_nonoverlapping(ptr, q, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                    q
                }
            }
        }
    }
}

#[cfg(not(target_os = "linux"))]
// SAFETY: forwards every call to the system allocator.
unsafe impl GlobalAlloc for HugePageAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded with the caller's guarantees.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Write a pattern of `seed` into every 4093rd of the `n` bytes at `p`, or check it.
    unsafe fn pattern(p: *mut u8, n: usize, seed: u8, check: bool) {
        for i in (0..n).step_by(4093) {
            let v = (i as u8).wrapping_mul(31).wrapping_add(seed);
            // SAFETY: `i < n`, inside the block.
            unsafe {
                if check {
                    assert_eq!(*p.add(i), v, "byte {i} of {n}");
                } else {
                    *p.add(i) = v;
                }
            }
        }
    }

    #[test]
    fn blocks_keep_their_contents_across_every_kind_of_realloc() {
        let a = HugePageAlloc;
        // Small → small, small → huge, huge → larger huge, huge → same mapped length,
        // huge → small, for several alignments.
        let sizes = [1000, 70_000, HUGE_MIN + 1, 3 * HUGE_MIN + 17, 3 * HUGE_MIN + 100, 5000, 12];
        for align in [1, 16, 4096, 65536] {
            let mut layout = Layout::from_size_align(sizes[0], align).unwrap();
            // SAFETY: non-zero sizes; each block is used within its current size and freed once.
            unsafe {
                let mut p = a.alloc(layout);
                assert!(!p.is_null() && p as usize % align == 0);
                pattern(p, layout.size(), 7, false);
                for &n in &sizes[1..] {
                    p = a.realloc(p, layout, n);
                    assert!(!p.is_null() && p as usize % align == 0, "{n} bytes, align {align}");
                    pattern(p, layout.size().min(n), 7, true);
                    layout = Layout::from_size_align(n, align).unwrap();
                    pattern(p, n, 7, false);
                }
                a.dealloc(p, layout);
            }
        }
    }

    #[test]
    fn zeroed_blocks_are_zero() {
        let a = HugePageAlloc;
        for n in [100, HUGE_MIN, 2 * HUGE_MIN + 3] {
            let layout = Layout::from_size_align(n, 8).unwrap();
            // SAFETY: a non-zero size; read within it, then freed once.
            unsafe {
                let p = a.alloc_zeroed(layout);
                assert!(!p.is_null());
                assert!((0..n).step_by(997).all(|i| *p.add(i) == 0) && *p.add(n - 1) == 0);
                a.dealloc(p, layout);
            }
        }
    }

    #[test]
    fn large_blocks_are_huge_page_aligned() {
        let v = vec![1u8; HUGE_MIN];
        #[cfg(target_os = "linux")]
        assert_eq!(v.as_ptr() as usize % HUGE, 0);
        assert_eq!(v.iter().map(|&b| u64::from(b)).sum::<u64>(), HUGE_MIN as u64);
    }
}
