//! Criterion benches of the kernels: one scenario simulated per path and step, the streamed
//! objective against the recorded one, batched against one design at a time (per instruction
//! set), the spectral objective, and one GA generation.
//! `cargo bench -p ridega-shared` (figures are for comparison within one run, never asserted).
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use ridega::config::Config;
use ridega::objective::Objective;
use ridega::physics::integrate::{simulate, Excitation, Integrator};
use ridega::physics::model::{Model, Nonlinear, Params};
use ridega::physics::road::Road;
use std::hint::black_box;

const PAPER: &str = include_str!("../../configs/paper.toml");
const ROUGH: &str = include_str!("../../configs/rough-road.toml");

fn objective(text: &str, sets: &[&str]) -> Objective {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::parse_with_sets(text, "bench", &sets)
        .unwrap()
        .validate()
        .unwrap();
    Objective::new(&cfg).unwrap()
}

fn simulate_paths(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulate bump 40 km/h, 1 s");
    for dt in [1e-4, 5e-4] {
        let road = Road::bump(0.05, 0.05, 2.5, 40.0 / 3.6);
        let n = (1.0 / dt) as usize;
        let ex = Excitation::new(&road, dt, n, true);
        for (name, integ, liftoff) in [
            ("exact", Integrator::Exact, false),
            ("rk4", Integrator::Rk4, false),
            ("auto+liftoff", Integrator::Auto, true),
        ] {
            let mut nl = Nonlinear::off();
            nl.tyre_liftoff = liftoff;
            let m = Model::new(Params::seed(), nl);
            g.bench_function(format!("{name} dt {dt:e}"), |b| {
                b.iter(|| black_box(simulate(&m, &ex, integ)))
            });
        }
    }
    g.finish();
}

fn objective_paths(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper objective (2 bumps)");
    let o = objective(
        PAPER,
        &[
            "nonlinear.tyre_liftoff=false",
            "simulation.integrator=\"exact\"",
        ],
    );
    let p = o.config().params();
    g.bench_function("streamed metrics", |b| {
        b.iter(|| black_box(o.scenario_metrics(&p)))
    });
    g.bench_function("recorded histories + metrics", |b| {
        b.iter(|| black_box(o.scenario_metrics_recorded(&p)))
    });
    let auto = objective(PAPER, &[]);
    g.bench_function("full evaluation, lift-off on", |b| {
        b.iter(|| black_box(auto.evaluate(&p)))
    });
    let rough = objective(ROUGH, &[]);
    g.bench_function("spectral rough road", |b| {
        b.iter(|| black_box(rough.evaluate(&p)))
    });
    g.finish();
}

/// A full batch of designs scored one at a time, then as one batch with each instruction set
/// the CPU has.
fn batch_vs_single(c: &mut Criterion) {
    use ridega::physics::batch::{self, Isa};
    use ridega::physics::integrate::Discrete;
    let mut g = c.benchmark_group(format!("{} designs, paper bump 40 km/h", batch::LANES));
    for (label, sets) in [
        (
            "linear exact",
            &[
                "nonlinear.tyre_liftoff=false",
                "simulation.integrator=\"exact\"",
            ][..],
        ),
        ("auto + lift-off", &[][..]),
    ] {
        let o = objective(PAPER, sets);
        let integrator = o.config().simulation().integrator;
        let ridega::objective::PreparedKind::Time {
            ex, wk, road_trapz, ..
        } = &o.scenarios()[1].kind
        else {
            unreachable!("paper scenario 1 is a bump")
        };
        let sc = batch::Scenario {
            ex,
            wk,
            road_trapz: *road_trapz,
        };
        let models: Vec<Model> = (0..batch::LANES)
            .map(|i| {
                let mut p = o.config().params();
                p.ksp = 10e3 + 4e3 * i as f64;
                o.model(&p)
            })
            .collect();
        let discs: Vec<Discrete> = models.iter().map(|m| Discrete::new(m, ex.dt())).collect();
        let d: Vec<&Discrete> = discs.iter().collect();
        g.bench_function(format!("{label}: one at a time"), |b| {
            b.iter(|| {
                for (m, disc) in models.iter().zip(&discs) {
                    black_box(batch::metrics_one(m, &sc, integrator, Some(disc)));
                }
            })
        });
        for isa in Isa::available() {
            g.bench_function(format!("{label}: batch, {}", isa.name()), |b| {
                b.iter(|| black_box(batch::metrics_with(isa, &models, &d, &sc, integrator)))
            });
        }
    }
    g.finish();
}

fn ga_generation(c: &mut Criterion) {
    let cfg = Config::parse_with_sets(PAPER, "bench", &[])
        .unwrap()
        .validate()
        .unwrap();
    let enc = cfg.encoding().unwrap().clone();
    let o = Objective::new(&cfg).unwrap();
    let problem = ridega::optimize::DesignProblem {
        objective: &o,
        encoding: &enc,
    };
    let ops = cfg.ga().operators();
    let mut base = ops.initial(&enc, 1, 0);
    let mut cache = std::collections::HashMap::new();
    let (j, _) =
        ridega::search::problem::evaluate_cached(&problem, &enc, &base.members, &mut cache);
    base.set_scores(&j, ops.common.constraints);
    c.bench_function(
        "one paper GA generation (breed + evaluate 100, no cache)",
        |b| {
            b.iter_batched(
                || base.clone(),
                |mut pop| {
                    ridega::search::run::propose(&mut pop, &enc, &ops);
                    let mut fresh = std::collections::HashMap::new();
                    let (j, _) = ridega::search::problem::evaluate_cached(
                        &problem,
                        &enc,
                        &pop.members,
                        &mut fresh,
                    );
                    pop.set_scores(&j, ops.common.constraints);
                    black_box(pop)
                },
                BatchSize::SmallInput,
            )
        },
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = simulate_paths, objective_paths, batch_vs_single, ga_generation
}
criterion_main!(benches);
