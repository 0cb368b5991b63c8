//! Small parallel building blocks shared by the pipeline stages.

use rayon::prelude::*;

/// Make `dst` the concatenation of chunks of `lens` items (`total` in all), chunk `i` written in
/// parallel by `write(i, chunk)`, which must initialise the first `n` items of `chunk` and
/// return `n`. The items are written once, straight into `dst`'s allocation, by the threads: a
/// serial zero-fill (`resize`) touched every fresh page first, which made the copies that
/// followed it a tenth of a large render.
///
/// # Panics
/// If a chunk is not written whole (nothing is then made visible).
pub(crate) fn par_fill<T: Send>(
    dst: &mut Vec<T>,
    total: usize,
    lens: impl Iterator<Item = usize>,
    write: impl Fn(usize, &mut [std::mem::MaybeUninit<T>]) -> usize + Sync,
) {
    dst.clear();
    dst.reserve(total);
    let mut chunks = Vec::new();
    let mut rest = &mut dst.spare_capacity_mut()[..total];
    for len in lens {
        let (head, tail) = rest.split_at_mut(len);
        chunks.push(head);
        rest = tail;
    }
    assert!(rest.is_empty(), "chunk lengths add up to {total}");
    chunks.into_par_iter().enumerate().for_each(|(i, chunk)| {
        let n = write(i, chunk);
        assert_eq!(n, chunk.len(), "chunk {i} written whole");
    });
    // SAFETY: the chunks partition `0..total` of the spare capacity, and each was written whole
    // (checked above; a panic there propagates before this line).
    unsafe { dst.set_len(total) };
}

/// Make `dst` the concatenation of `parts`, copied in parallel (see [`par_fill`]).
pub(crate) fn par_concat<T: Copy + Send + Sync>(dst: &mut Vec<T>, parts: &[&[T]]) {
    let total = parts.iter().map(|p| p.len()).sum();
    par_fill(dst, total, parts.iter().map(|p| p.len()), |i, chunk| {
        for (d, s) in chunk.iter_mut().zip(parts[i]) {
            d.write(*s);
        }
        parts[i].len().min(chunk.len())
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concatenates_in_order_and_reuses_the_buffer() {
        let parts: Vec<Vec<u32>> =
            (0..50).map(|i| (0..(i * 7) % 13).map(|k| i * 100 + k).collect()).collect();
        let slices: Vec<&[u32]> = parts.iter().map(Vec::as_slice).collect();
        let want: Vec<u32> = parts.concat();
        let mut dst = vec![9; 3];
        par_concat(&mut dst, &slices);
        assert_eq!(dst, want);
        par_concat(&mut dst, &[]);
        assert!(dst.is_empty());
        par_concat(&mut dst, &[&[], &[1, 2], &[]]);
        assert_eq!(dst, [1, 2]);
    }

    #[test]
    fn a_chunk_not_written_whole_panics_and_leaves_nothing_visible() {
        let mut dst: Vec<u8> = vec![1, 2, 3];
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            par_fill(&mut dst, 4, [2, 2].into_iter(), |i, chunk| {
                chunk[0].write(7);
                if i == 0 {
                    chunk[1].write(8);
                    2
                } else {
                    1
                }
            });
        }));
        assert!(result.is_err());
        assert!(dst.is_empty());
    }
}
