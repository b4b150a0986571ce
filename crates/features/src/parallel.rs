//! Frames shared out over the threads of the rayon pool in scope (the global pool, one per core,
//! or the one a caller [installs](rayon::ThreadPool::install), as `--threads N` does), with
//! results bit-identical to one thread: every frame is computed by the same code whichever thread
//! takes it, and the pieces are put back in order.

use ndarray::{concatenate, Array2, Axis};
use rayon::prelude::*;
use std::ops::Range;

/// Frames in the smallest piece worth handing to a thread.
const MIN_PIECE: usize = 48;

/// Pieces per thread: enough for work stealing to even out frames of unequal cost.
const PIECES_PER_THREAD: usize = 4;

/// `frames` cut into contiguous pieces for the pool's threads, in order: one piece when the pool
/// has one thread or there are too few frames to share. Every piece but the last has a multiple
/// of `align` frames (at least 1), so each starts at `frames.start` plus a multiple of `align`.
pub(crate) fn pieces(frames: Range<usize>, align: usize) -> Vec<Range<usize>> {
    let threads = rayon::current_num_threads();
    let len = frames.len();
    if threads <= 1 || len < 2 * MIN_PIECE {
        return vec![frames];
    }
    let count = (threads * PIECES_PER_THREAD).min(len / MIN_PIECE);
    let align = align.max(1);
    let size = len.div_ceil(count).div_ceil(align) * align;
    frames
        .clone()
        .step_by(size)
        .map(|start| start..(start + size).min(frames.end))
        .collect()
}

/// Runs `work` on every piece of `frames` on the pool's threads; the results in the pieces'
/// order. The pieces are contiguous and in order, at least 48 frames each, a few per thread (one
/// piece, in the calling thread, when the pool has one thread or there are too few frames), and
/// every piece but the last has a multiple of `align` frames.
pub fn map_pieces<T: Send>(
    frames: Range<usize>,
    align: usize,
    work: impl Fn(Range<usize>) -> T + Sync,
) -> Vec<T> {
    let parts = pieces(frames, align);
    if parts.len() == 1 {
        return parts.into_iter().map(work).collect();
    }
    parts.into_par_iter().map(&work).collect()
}

/// The rows `rows` computes for `frames`, computed piece by piece on the pool's threads and
/// stacked in order: what `rows(frames)` gives, bit for bit, when each row depends only on its
/// frame. `cols` is the width of a row.
pub(crate) fn stacked_rows(
    frames: Range<usize>,
    align: usize,
    cols: usize,
    rows: impl Fn(Range<usize>) -> Array2<f64> + Sync,
) -> Array2<f64> {
    let mut parts = map_pieces(frames, align, rows);
    if parts.len() == 1 {
        return parts.pop().unwrap_or_else(|| Array2::zeros((0, cols)));
    }
    let views: Vec<_> = parts.iter().map(|p| p.view()).collect();
    concatenate(Axis(0), &views).expect("pieces of rows of one width")
}

/// `f(item)` for every item, on the threads of the rayon pool in scope, results in order (in
/// the calling thread alone when there is one item or one thread): the rule every parallel
/// stage of this crate, and of the crates built on it, follows.
pub fn map_each<I: Send, T: Send>(items: Vec<I>, f: impl Fn(I) -> T + Sync + Send) -> Vec<T> {
    if items.len() <= 1 || rayon::current_num_threads() <= 1 {
        return items.into_iter().map(f).collect();
    }
    items.into_par_iter().map(f).collect()
}

/// A pool of `threads` threads (at least one), named `gesture-0`, `gesture-1`, …: the one a
/// command's `--threads` runs its work on, and the ones the tests comparing thread counts
/// [install](rayon::ThreadPool::install).
pub fn pool(threads: usize) -> crate::Result<rayon::ThreadPool> {
    let threads = threads.max(1);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("gesture-{i}"))
        .build()
        .map_err(|e| crate::FeatureError::Threads {
            threads,
            reason: e.to_string(),
        })
}

/// [`pool`] of `threads` threads, for the tests.
#[cfg(test)]
pub(crate) fn test_pool(threads: usize) -> rayon::ThreadPool {
    pool(threads).expect("a pool")
}

#[cfg(test)]
mod tests {
    use super::*;
    use test_pool as pool;

    #[test]
    fn a_pool_has_the_threads_asked_for_one_at_least_named_for_the_project() {
        for (asked, got) in [(0, 1), (1, 1), (3, 3)] {
            let p = super::pool(asked).expect("a pool");
            assert_eq!(p.current_num_threads(), got);
            let name = p.install(|| std::thread::current().name().map(str::to_owned));
            assert!(name.is_some_and(|n| n.starts_with("gesture-")), "{asked}");
        }
    }

    #[test]
    fn pieces_cover_the_frames_in_order_and_keep_the_alignment() {
        for threads in [1, 2, 3, 8] {
            for (frames, align) in [
                (0..0, 1),
                (5..17, 2),
                (0..1000, 2),
                (10..2011, 2),
                (3..500, 1),
            ] {
                let parts = pool(threads).install(|| pieces(frames.clone(), align));
                assert_eq!(parts.first().map(|p| p.start), Some(frames.start));
                assert_eq!(parts.last().map(|p| p.end), Some(frames.end));
                for w in parts.windows(2) {
                    assert_eq!(w[0].end, w[1].start);
                    assert!(!w[0].is_empty());
                    assert_eq!((w[1].start - frames.start) % align, 0, "{parts:?}");
                }
                if threads == 1 {
                    assert_eq!(parts.len(), 1);
                }
            }
        }
        assert!(pool(2).install(|| pieces(0..1000, 2)).len() > 1);
    }

    #[test]
    fn stacked_rows_are_the_rows_of_the_whole_range() {
        let rows = |r: Range<usize>| {
            Array2::from_shape_fn((r.len(), 3), |(i, j)| ((r.start + i) * 10 + j) as f64)
        };
        let whole = rows(7..900);
        for threads in [1, 2, 5] {
            let got = pool(threads).install(|| stacked_rows(7..900, 2, 3, rows));
            assert_eq!(got, whole);
        }
        let none = pool(2).install(|| stacked_rows(4..4, 1, 3, rows));
        assert_eq!(none.dim(), (0, 3));
    }
}
