//! Row bands for the frame-sized conversions: with the `parallel` feature the bands run on
//! rayon's pool (a 2048x1536 demosaic nearly halves on two idle cores), else one after the other.

/// Frames below this many output bytes are not worth a thread hand-off.
#[cfg(feature = "parallel")]
const MIN_PARALLEL_BYTES: usize = 1 << 18;

/// Calls `f(first_row, band)` over bands of whole `row_len`-byte rows of `out`.
pub(crate) fn for_each_band<F>(out: &mut [u8], row_len: usize, f: F)
where
    F: Fn(usize, &mut [u8]) + Sync + Send,
{
    if row_len == 0 || out.is_empty() {
        return;
    }
    #[cfg(feature = "parallel")]
    {
        let rows = out.len() / row_len;
        let threads = rayon::current_num_threads();
        if threads > 1 && out.len() >= MIN_PARALLEL_BYTES {
            use rayon::prelude::*;
            // A few bands per thread so a thread that is preempted does not hold everyone up.
            let band_rows = rows.div_ceil(threads * 4).max(1);
            out.par_chunks_mut(band_rows * row_len)
                .enumerate()
                .for_each(|(i, band)| f(i * band_rows, band));
            return;
        }
    }
    f(0, out);
}
