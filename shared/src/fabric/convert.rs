//! Conversion between the search's island state and the wire message: the one place that
//! knows both, so the search layer never sees the transport's types.

use crate::fabric::wire;
use crate::search::islands::{Population, RngState};
use crate::search::population::GenerationStats;

/// The wire form of an island request or result (see [`crate::fabric::wire`]).
pub fn to_msg(
    s: &Population,
    kind: u32,
    ids: (u64, u64),
    worker: usize,
    epoch: u32,
    generations: usize,
    stats: &[GenerationStats],
) -> wire::IslandMsg {
    let mut m = wire::IslandMsg::new(kind);
    m.run_id = ids.0;
    m.config_hash = ids.1;
    m.worker = worker as u32;
    m.island = s.index as u32;
    m.epoch = epoch;
    m.generations = generations as u32;
    let n = s.members.len().min(wire::MAX_POPULATION);
    m.population = n as u32;
    m.initial = u32::from(s.initial());
    m.generation = s.generation;
    m.evaluations = s.evaluations;
    m.best_chromosome = s.best.0;
    m.best_objective = s.best.1;
    m.rng_seed = s.rng.seed;
    m.rng_stream = s.rng.stream;
    m.rng_word_pos = [s.rng.word_pos as u64, (s.rng.word_pos >> 64) as u64];
    m.members[..n].copy_from_slice(&s.members[..n]);
    if !s.initial() {
        m.objectives[..n].copy_from_slice(&s.objectives[..n]);
    }
    m.best_violation = s.best_violation;
    let nv = s.violations.len().min(n);
    m.n_violations = nv as u32;
    m.violations[..nv].copy_from_slice(&s.violations[..nv]);
    let ns = s.strategy.len().min(wire::MAX_STRATEGY);
    m.n_strategy = ns as u32;
    m.strategy[..ns].copy_from_slice(&s.strategy[..ns]);
    let k = stats.len().min(wire::MAX_EPOCH_GENERATIONS);
    m.n_stats = k as u32;
    for (w, g) in m.stats.iter_mut().zip(&stats[..k]) {
        *w = wire::GenStat {
            generation: g.generation as u64,
            evaluations: g.evaluations,
            best: g.best,
            mean: g.mean,
            worst: g.worst,
            std: g.std,
            hamming_to_best: g.hamming_to_best,
            best_so_far: g.best_so_far,
            best_so_far_objective: g.best_so_far_objective,
        };
    }
    m
}

/// The island state and statistics a validated message carries. `with_objectives` is false
/// for a request of an island whose population is not evaluated yet.
pub fn from_msg(m: &wire::IslandMsg) -> (Population, Vec<GenerationStats>) {
    let n = (m.population as usize).min(wire::MAX_POPULATION);
    let evaluated = m.kind == wire::kind::EPOCH_RESULT || m.initial == 0;
    let s = Population {
        index: m.island as usize,
        members: m.members[..n].to_vec(),
        objectives: if evaluated {
            m.objectives[..n].to_vec()
        } else {
            Vec::new()
        },
        rng: RngState {
            seed: m.rng_seed,
            stream: m.rng_stream,
            word_pos: u128::from(m.rng_word_pos[0]) | (u128::from(m.rng_word_pos[1]) << 64),
        },
        best: (m.best_chromosome, m.best_objective),
        generation: m.generation,
        evaluations: m.evaluations,
        violations: m.violations[..(m.n_violations as usize).min(n)].to_vec(),
        best_violation: m.best_violation,
        strategy: m.strategy[..(m.n_strategy as usize).min(wire::MAX_STRATEGY)].to_vec(),
    };
    let k = (m.n_stats as usize).min(wire::MAX_EPOCH_GENERATIONS);
    let stats = m.stats[..k]
        .iter()
        .map(|g| GenerationStats {
            generation: g.generation as usize,
            evaluations: g.evaluations,
            best: g.best,
            mean: g.mean,
            worst: g.worst,
            std: g.std,
            hamming_to_best: g.hamming_to_best,
            best_so_far: g.best_so_far,
            best_so_far_objective: g.best_so_far_objective,
        })
        .collect();
    (s, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::encoding::Encoding;
    use crate::search::islands::run_epoch;
    use crate::search::operators::Operators;
    use crate::search::problem::Problem;
    use wire::kind;

    #[test]
    fn island_state_survives_the_wire_bit_for_bit() {
        let e = Encoding::new(vec![crate::search::encoding::Field::new(
            "a", 0.0, 1.0, 1e-3,
        )])
        .expect("fits");
        let mut ops = Operators::paper();
        ops.common.population = 7;
        let mut s = ops.initial(&e, 3, 2);
        // Before evaluation: no objectives travel.
        let (back, _) = from_msg(&to_msg(&s, kind::EPOCH_REQUEST, (1, 2), 0, 0, 5, &[]));
        assert_eq!(back, s);
        struct P;
        impl Problem for P {
            fn objective(&self, x: &[f64]) -> f64 {
                x[0] + 0.1
            }
        }
        let st = run_epoch(&P, &e, &ops, &mut s, 4);
        s.best.1 = s.best.1.next_up();
        let m = to_msg(&s, kind::EPOCH_RESULT, (1, 2), 1, 3, 4, &st);
        let (back, st2) = from_msg(&m);
        assert_eq!(back, s);
        assert_eq!(st2, st);
        assert_eq!(st.len(), 5);
    }
}
