//! Layer 0: the one batch planner. A list of `n` designs is cut into batches that threads
//! evaluate: first into near-equal contiguous shares, one per thread (the first `n % shares`
//! one design larger), then each share into batches by a [`Cut`]. The search's default
//! evaluation cuts shares into full batches of its problem's batch size; the objective cuts
//! them by the kernel's tiers (`physics::batch::chunk_sizes`, passed in as [`Cut::Sizes`]).
//!
//! A plan decides the time only: every value is a pure function of its design, whichever batch,
//! lane and thread computes it. The ranges are ascending, non-empty and cover `0..n` exactly.

use std::ops::Range;

/// How one share of designs is cut into batches.
#[derive(Clone, Copy)]
pub enum Cut<'a> {
    /// Full batches of this many designs (at least 1), the share's remainder last.
    Full(usize),
    /// The batch sizes a function gives for a share of `m` designs (they sum to `m`).
    Sizes(&'a dyn Fn(usize) -> Vec<usize>),
}

impl std::fmt::Debug for Cut<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cut::Full(lanes) => write!(f, "Full({lanes})"),
            Cut::Sizes(_) => f.write_str("Sizes(..)"),
        }
    }
}

impl Cut<'_> {
    /// The batch sizes of a share of `m` designs, in order.
    fn sizes(&self, m: usize) -> Vec<usize> {
        match *self {
            Cut::Full(lanes) => {
                let lanes = lanes.max(1);
                let mut out = vec![lanes; m / lanes];
                if !m.is_multiple_of(lanes) {
                    out.push(m % lanes);
                }
                out
            }
            Cut::Sizes(f) => f(m),
        }
    }
}

/// The batches of `n` designs in `shares` near-equal contiguous shares (at least one), each
/// cut by `cut`, as ranges in design order. With one share it is the plain cut of the list.
pub fn batches(n: usize, shares: usize, cut: Cut) -> Vec<Range<usize>> {
    let shares = shares.max(1);
    let mut out = Vec::new();
    let mut at = 0;
    for t in 0..shares {
        let share = n / shares + usize::from(t < n % shares);
        for k in cut.sizes(share) {
            out.push(at..at + k);
            at += k;
        }
    }
    debug_assert_eq!(at, n);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan as the search cut it before there was one planner: `full` whole batches per
    /// thread, then the remainder shared out.
    fn by_threads(n: usize, lanes: usize, threads: usize) -> Vec<Range<usize>> {
        let full = n / (lanes * threads);
        let rest = n - full * lanes * threads;
        let mut out = Vec::new();
        let mut at = 0;
        for t in 0..threads {
            for _ in 0..full {
                out.push(at..at + lanes);
                at += lanes;
            }
            let share = rest / threads + usize::from(t < rest % threads);
            if share > 0 {
                out.push(at..at + share);
                at += share;
            }
        }
        out
    }

    /// Full batches per share are the search's former plan, range for range.
    #[test]
    fn full_batches_per_share_are_the_former_search_plan() {
        for n in 0..300 {
            for lanes in [1, 3, 16] {
                for threads in 1..=5 {
                    assert_eq!(
                        batches(n, threads, Cut::Full(lanes)),
                        by_threads(n, lanes, threads),
                        "n {n} lanes {lanes} threads {threads}"
                    );
                }
            }
        }
        assert_eq!(
            batches(52, 2, Cut::Full(16)),
            vec![0..16, 16..26, 26..42, 42..52]
        );
        assert_eq!(batches(7, 2, Cut::Full(16)), vec![0..4, 4..7]);
    }

    /// More shares than designs leave no empty batch; a sizes function cuts each share.
    #[test]
    fn shares_are_near_equal_and_cut_by_the_sizes_given() {
        let halves = |m: usize| {
            let mut v = vec![m / 2 + m % 2];
            if m / 2 > 0 {
                v.push(m / 2);
            }
            v.retain(|&k| k > 0);
            v
        };
        assert_eq!(batches(3, 8, Cut::Full(4)), vec![0..1, 1..2, 2..3]);
        assert_eq!(batches(0, 3, Cut::Full(4)), Vec::<Range<usize>>::new());
        assert_eq!(
            batches(10, 2, Cut::Sizes(&halves)),
            vec![0..3, 3..5, 5..8, 8..10]
        );
    }
}
