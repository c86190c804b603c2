//! The problem a search minimises ([`Problem`]: a pure function of a design's decoded values)
//! and how designs are evaluated: through a population's cache, each distinct design once, in
//! batches planned by the one planner ([`crate::plan`]) and run in parallel on the current
//! rayon pool. Results are gathered back in order, so no plan and no thread count decides a
//! bit.

use crate::plan;
use crate::search::encoding::{Chromosome, Encoding};
use crate::search::score::Score;
use rayon::prelude::*;
use std::collections::HashMap;

/// What the search minimises: a pure function of a chromosome's decoded values.
pub trait Problem: Sync {
    /// The objective (lower is better) of decoded variable values.
    fn objective(&self, x: &[f64]) -> f64;

    /// The objectives of several designs; element i must equal `objective(&xs[i])` bit for
    /// bit. A problem that can share work across designs (a batched kernel) overrides it; the
    /// default [`Problem::scores_parallel`] calls it (through [`Problem::scores`]) with chunks of
    /// up to [`Problem::batch`] designs.
    fn objectives(&self, xs: &[Vec<f64>]) -> Vec<f64> {
        xs.iter().map(|x| self.objective(x)).collect()
    }

    /// The scores (objective and total relative constraint violation) of several designs; a
    /// problem without constraints keeps the default (violation 0). Element i's value must equal
    /// `objectives(xs)[i]` bit for bit.
    fn scores(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        self.objectives(xs).into_iter().map(Score::of).collect()
    }

    /// Designs handed to [`Problem::scores`] at a time by the default
    /// [`Problem::scores_parallel`] (1 by default). Since every value is
    /// a pure function of its design, the chunking decides speed only, never a bit.
    fn batch(&self) -> usize {
        1
    }

    /// The scores of many designs, evaluated on the current rayon pool; element i must equal
    /// `scores(&xs[i..=i])[0]` bit for bit. The default cuts them into [`Problem::batch`]-sized
    /// batches shared out evenly over the threads (the one planner, [`crate::plan::batches`]: a
    /// generation's new designs rarely fill whole batches, and a list cut into full batches from
    /// the front would leave one thread with the short remainder while another runs a full batch
    /// more); a problem that knows its costs (the objective's scenarios and its kernel's tiers)
    /// plans its own. Speed only, never a bit.
    fn scores_parallel(&self, xs: &[Vec<f64>]) -> Vec<Score> {
        let threads = rayon::current_num_threads();
        let plan = plan::batches(xs.len(), threads, plan::Cut::Full(self.batch()));
        let parts: Vec<Vec<Score>> = plan.into_par_iter().map(|r| self.scores(&xs[r])).collect();
        parts.into_iter().flatten().collect()
    }
}

/// Scores `designs` on the current rayon pool ([`Problem::scores_parallel`]); returns them in
/// order.
fn score_designs<P: Problem>(problem: &P, enc: &Encoding, designs: &[Chromosome]) -> Vec<Score> {
    let xs: Vec<Vec<f64>> = designs.iter().map(|&c| enc.decode(c)).collect();
    problem.scores_parallel(&xs)
}

/// Evaluates chromosomes through a cache: each distinct chromosome not yet known is evaluated
/// once, in parallel, and the results are stored serially. Returns the objectives in order and
/// the number of new evaluations.
pub fn evaluate_cached<P: Problem>(
    problem: &P,
    enc: &Encoding,
    members: &[Chromosome],
    cache: &mut HashMap<Chromosome, Score>,
) -> (Vec<Score>, u64) {
    evaluate_together(problem, enc, &[members], &mut [cache])
        .pop()
        .unwrap_or_default()
}

/// [`evaluate_cached`] for several populations at once, each through its own cache: the new
/// designs of all of them are evaluated together, in full batches in parallel, each distinct
/// design once. What each population gets back (its scores in member order, and its count of
/// new evaluations, the designs missing from *its* cache) is what [`evaluate_cached`] gives it
/// alone, bit for bit: a design's score is a pure function of the design, and a design that
/// two populations both miss counts once for each, as it would apart.
pub fn evaluate_together<P: Problem>(
    problem: &P,
    enc: &Encoding,
    lists: &[&[Chromosome]],
    caches: &mut [&mut HashMap<Chromosome, Score>],
) -> Vec<(Vec<Score>, u64)> {
    assert_eq!(lists.len(), caches.len(), "one cache per population");
    // The union of the designs missing from their population's cache, in first-seen order
    // (population order, then member order), and per population the union positions it needs.
    let mut union: Vec<Chromosome> = Vec::new();
    let mut position: HashMap<Chromosome, usize> = HashMap::new();
    let mut claimed: Vec<usize> = Vec::new();
    let mut wanted: Vec<Vec<usize>> = Vec::with_capacity(lists.len());
    for (l, (members, cache)) in lists.iter().zip(caches.iter()).enumerate() {
        let mut mine = Vec::new();
        for &c in members.iter() {
            if cache.contains_key(&c) {
                continue;
            }
            let k = *position.entry(c).or_insert_with(|| {
                union.push(c);
                claimed.push(usize::MAX);
                union.len() - 1
            });
            if claimed[k] != l {
                claimed[k] = l;
                mine.push(k);
            }
        }
        wanted.push(mine);
    }
    let values = score_designs(problem, enc, &union);
    lists
        .iter()
        .zip(caches.iter_mut())
        .zip(&wanted)
        .map(|((members, cache), mine)| {
            for &k in mine {
                cache.insert(union[k], values[k]);
            }
            let out = members
                .iter()
                .map(|c| cache.get(c).copied().unwrap_or(Score::of(f64::NAN)))
                .collect();
            (out, mine.len() as u64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::tests::paper_encoding;

    /// Populations evaluated together get what each gets alone: the same scores and the same
    /// counts of new evaluations (a design both miss counts for both), while the problem sees
    /// each distinct design once.
    #[test]
    fn populations_evaluated_together_count_as_alone() {
        struct Count(std::sync::atomic::AtomicUsize);
        impl Problem for Count {
            fn objective(&self, x: &[f64]) -> f64 {
                self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                x.iter().sum()
            }
        }
        let e = paper_encoding();
        let a: Vec<Chromosome> = vec![1, 2, 3, 2, 9];
        let b: Vec<Chromosome> = vec![3, 4, 1, 4];
        let mut ca: HashMap<Chromosome, Score> = HashMap::new();
        let mut cb: HashMap<Chromosome, Score> = HashMap::new();
        cb.insert(4, Score::of(7.0));
        let p = Count(Default::default());
        let got = evaluate_together(&p, &e, &[&a, &b], &mut [&mut ca, &mut cb]);
        assert_eq!(
            p.0.load(std::sync::atomic::Ordering::Relaxed),
            4,
            "1, 2, 3, 9 once"
        );
        let (mut ca2, mut cb2) = (HashMap::new(), HashMap::new());
        cb2.insert(4, Score::of(7.0));
        let q = Count(Default::default());
        let alone_a = evaluate_cached(&q, &e, &a, &mut ca2);
        let alone_b = evaluate_cached(&q, &e, &b, &mut cb2);
        assert_eq!(got, vec![alone_a, alone_b]);
        assert_eq!((got[0].1, got[1].1), (4, 2));
        assert_eq!(ca, ca2);
        assert_eq!(cb, cb2);
    }

    #[test]
    fn cache_evaluates_each_distinct_chromosome_once() {
        struct Count(std::sync::atomic::AtomicUsize);
        impl Problem for Count {
            fn objective(&self, x: &[f64]) -> f64 {
                self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                x[0]
            }
        }
        let enc = paper_encoding();
        let p = Count(std::sync::atomic::AtomicUsize::new(0));
        let mut cache = HashMap::new();
        let (j, n) = evaluate_cached(&p, &enc, &[1, 2, 1, 3, 2], &mut cache);
        assert_eq!(n, 3);
        assert_eq!(j.len(), 5);
        assert_eq!(j[0], j[2]);
        let (_, n2) = evaluate_cached(&p, &enc, &[1, 4], &mut cache);
        assert_eq!(n2, 1);
        assert_eq!(p.0.load(std::sync::atomic::Ordering::SeqCst), 4);
    }
}
