//! The batched kernel against the one-design-at-a-time path, through the objective: every
//! batch size, thread count, instruction set and scenario kind gives the same bits.
//! (An integration test: it needs the config and objective layers above the kernel.)

use ridega::config::Config;
use ridega::objective::{Objective, ScenarioResult};
use ridega::optimize::DesignProblem;
use ridega::physics::batch::*;
use ridega::physics::integrate::{Discrete, Integrator};
use ridega::physics::metrics::Metrics;
use ridega::physics::model::Model;
use ridega::physics::model::Params;
use ridega::search::encoding::Encoding;
use ridega::search::problem::evaluate_cached;
use std::collections::HashMap;

const PAPER: &str = include_str!("../../configs/paper.toml");

fn objective(sets: &[&str]) -> Objective {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::parse_with_sets(PAPER, "paper.toml", &sets)
        .expect("paper config parses")
        .validate()
        .expect("paper config validates");
    Objective::new(&cfg).expect("objective")
}

/// The design sequence of the independent C reference kernel over the GA box: soft and stiff
/// designs, with and without tyre lift-off on the paper bumps.
fn designs(o: &Objective, n: usize) -> Vec<Params> {
    (0..n)
        .map(|i| {
            let mut p = o.config().params();
            p.ksp = 10e3 + 30e3 * (i % 97) as f64 / 97.0;
            p.csp = 1800.0 + 700.0 * (i % 89) as f64 / 89.0;
            p.kse = 3e3 + 3.5e3 * (i % 83) as f64 / 83.0;
            p.cse = 1000.0 + 2000.0 * (i % 79) as f64 / 79.0;
            p.ksp *= 1.0 + 0.37 * (i % 5) as f64;
            p
        })
        .collect()
}

fn bits(m: &Metrics) -> [u64; 9] {
    [
        m.accel_ratio,
        m.peak_seat_accel,
        m.rms_seat_accel,
        m.wk_rms,
        m.vdv,
        m.mtvv,
        m.crest_factor,
        m.max_tyre_deflection,
        m.max_suspension_travel,
    ]
    .map(f64::to_bits)
}

fn same(a: &[ScenarioResult], b: &[ScenarioResult]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.name == y.name && bits(&x.metrics) == bits(&y.metrics))
}

/// Every path of the objective, batched against one design at a time and against the
/// recorded histories: lift-off episodes in some lanes only, bump stop and actuator
/// saturation on a skyhook damper, a short window, RK4, and batch sizes that leave a
/// partial last batch.
#[test]
fn batched_metrics_equal_one_at_a_time_bit_for_bit() {
    let cases: [&[&str]; 9] = [
        &[],
        // Load cases: a laden body on one bump, a heavy passenger and a soft tyre on the other.
        &[
            "scenario.0.vehicle.ms=300",
            "scenario.1.vehicle={ mp = 110.0, kt = 80000.0 }",
        ],
        // A load case on a sine road given by lambda (the case's first natural frequency),
        // next to a plain bump, with RK4.
        &[
            "scenario.0={name=\"sine\", road=\"sine\", speed_kmh=27.0, lambda=1.1, vehicle={ms=320.0}}",
            "simulation.integrator=\"rk4\"",
            "simulation.window=0.3",
        ],
        // Steady-state starts (per-design initial states, Wk states) and lead-ins.
        &[
            "scenario.0={name=\"sine\", road=\"sine\", speed_kmh=27.0, lambda=1.3, lead_in=0.05}",
            "scenario.1.lead_in=0.1",
        ],
        &[
            "scenario.0={name=\"d\", road=\"iso8608\", class=\"D\", speed_kmh=60.0, components=60}",
            "scenario.1={name=\"c\", road=\"iso8608\", class=\"C\", speed_kmh=40.0, start=\"rest\", lead_in=0.2}",
            "simulation.window=0.5",
        ],
        &[
            "nonlinear.tyre_liftoff=false",
            "simulation.integrator=\"exact\"",
        ],
        &["simulation.integrator=\"rk4\"", "simulation.window=0.3"],
        &["simulation.window=0.4", "scenario.1.speed_kmh=60"],
        &[
            "suspension.damper=\"hybrid\"",
            "design.c_sky=1500",
            "nonlinear.bump_stop=true",
            "nonlinear.bump_stop_travel=0.02",
            "nonlinear.actuator_saturation=true",
            "nonlinear.actuator_max_force=300",
        ],
    ];
    for sets in cases {
        let o = objective(sets);
        let ps = designs(&o, LANES + 3);
        let batched = o.scenario_metrics_batch(&ps);
        assert_eq!(batched.len(), ps.len());
        for (p, b) in ps.iter().zip(&batched) {
            let one = o.scenario_metrics(p);
            assert!(same(b, &one), "{sets:?}: batched {b:?}\none {one:?}");
            assert!(same(&one, &o.scenario_metrics_recorded(p)), "{sets:?}");
        }
        let evals = o.evaluate_batch(&ps);
        for (p, e) in ps.iter().zip(&evals) {
            assert_eq!(*e, o.evaluate(p), "{sets:?}");
        }
    }
}

/// The engaged-step fallback within a batch: on a lower bump only some designs lift their
/// tyre, so a batch mixes lanes stepped exactly with lanes on RK4 episodes, and still gives
/// the one-at-a-time bits.
#[test]
fn lanes_on_rk4_episodes_next_to_exact_lanes_keep_their_bits() {
    let mut found = false;
    for h in [0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04] {
        let set = format!("scenario.0.height={h}");
        let o = objective(&[&set]);
        // Tyres from soft to stiff: the lift-off threshold differs between lanes.
        let mut ps = designs(&o, LANES);
        for (i, p) in ps.iter_mut().enumerate() {
            p.kt = 60e3 + 40e3 * i as f64;
        }
        let lifted = ps
            .iter()
            .filter(|p| o.response(0, p).is_some_and(|(r, _)| r.rk4_steps > 0))
            .count();
        if lifted == 0 || lifted == ps.len() {
            continue;
        }
        found = true;
        let batched = o.scenario_metrics_batch(&ps);
        for (p, b) in ps.iter().zip(&batched) {
            assert!(same(b, &o.scenario_metrics(p)), "bump height {h}");
        }
    }
    assert!(found, "no bump height where only some lanes lift off");
}

/// A lane's result depends neither on its position nor on the other designs of its batch
/// nor on the instruction set.
#[test]
fn lanes_are_independent_of_position_partners_and_instruction_set() {
    let o = objective(&[]);
    let ps = designs(&o, LANES);
    let reference = o.scenario_metrics_batch(&ps);
    let mut rotated = ps.clone();
    rotated.rotate_left(3);
    let r = o.scenario_metrics_batch(&rotated);
    for i in 0..LANES {
        assert!(same(&r[i], &reference[(i + 3) % LANES]));
    }
    let alone = o.scenario_metrics_batch(&ps[5..6]);
    assert!(same(&alone[0], &reference[5]));
    // Each instruction set this CPU has, on the first time-domain scenario.
    let ridega::objective::PreparedKind::Time {
        ex, wk, road_trapz, ..
    } = &o.scenarios()[0].kind
    else {
        panic!("paper scenario 0 is a time-domain bump");
    };
    let sc = Scenario {
        ex,
        wk,
        road_trapz: *road_trapz,
    };
    let models: Vec<Model> = ps.iter().map(|p| o.model(p)).collect();
    let discs: Vec<Discrete> = models.iter().map(|m| Discrete::new(m, ex.dt())).collect();
    let d: Vec<&Discrete> = discs.iter().collect();
    let isas = Isa::available();
    assert!(isas.contains(&Isa::Baseline));
    for isa in isas {
        // Every batch size, so every kernel tier (1, 2, 4, 8, 12 and 16 lanes) and partial
        // fills of each.
        for n in 1..=LANES {
            let got = metrics_with(isa, &models[..n], &d[..n], &sc, Integrator::Auto);
            assert_eq!(got.len(), n);
            for (l, m) in got.iter().enumerate() {
                assert_eq!(
                    bits(m),
                    bits(&reference[l][0].metrics),
                    "{} {n}",
                    isa.name()
                );
            }
        }
    }
}

/// A design that blows up (NaN parameters) gives NaN peaks in both paths, so it can never
/// pass a constraint, and it does not disturb the other lanes.
#[test]
fn a_nan_lane_matches_the_scalar_path_and_leaves_the_others_alone() {
    let o = objective(&[
        "nonlinear.tyre_liftoff=false",
        "simulation.integrator=\"exact\"",
    ]);
    let mut ps = designs(&o, 4);
    ps[2].ksp = f64::NAN;
    let batched = o.scenario_metrics_batch(&ps);
    for (p, b) in ps.iter().zip(&batched) {
        assert!(same(b, &o.scenario_metrics(p)));
    }
    assert!(batched[2][0].metrics.max_tyre_deflection.is_nan());
    assert!(!batched[1][0].metrics.max_tyre_deflection.is_nan());
}

/// The GA's cached, chunked, parallel evaluation gives the bits of one-at-a-time
/// evaluation on 1 and 2 threads.
#[test]
fn population_values_do_not_depend_on_the_thread_count() {
    let o = objective(&[]);
    let enc: Encoding = o.config().encoding().expect("paper GA encoding").clone();
    let problem = DesignProblem {
        objective: &o,
        encoding: &enc,
    };
    let members: Vec<u64> = (0..37u64)
        .map(|i| i.wrapping_mul(0x9E37_79B9_7F4A_7C15) & enc.mask())
        .collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        pool.install(|| {
            evaluate_cached(&problem, &enc, &members, &mut HashMap::new())
                .0
                .iter()
                .map(|s| s.value)
                .collect::<Vec<f64>>()
        })
    };
    let one = run(1);
    let two = run(2);
    let single: Vec<f64> = members
        .iter()
        .map(|&c| ridega::search::problem::Problem::objective(&problem, &enc.decode(c)))
        .collect();
    let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(b(&one), b(&two));
    assert_eq!(b(&one), b(&single));
}

/// The objective's own plan over a pool (tier-sized batches, every scenario a task, longest
/// first, taken by whichever thread is free) gives the serial batch's bits for every list
/// length and pool size: two bumps, three scenarios one of them spectral, one scenario alone,
/// and RK4.
#[test]
fn evaluations_planned_over_a_pool_equal_the_serial_batch() {
    let cases: [&[&str]; 5] = [
        &[],
        // Load cases: two scenarios on one case, one on another, one spectral on a third.
        &[
            "nonlinear.tyre_liftoff=false",
            "simulation.window=0.3",
            "scenario=[{name=\"a\", road=\"bump\", speed_kmh=27.0, vehicle={ms=300.0}}, \
             {name=\"e\", road=\"iso8608\", class=\"E\", speed_kmh=100.0, method=\"spectral\", metric=\"wk_rms\", vehicle={mp=110.0}}, \
             {name=\"b\", road=\"bump\", speed_kmh=40.0, vehicle={ms=300.0}}, \
             {name=\"c\", road=\"bump\", speed_kmh=33.0, dt=0.0005}]",
        ],
        &[
            "nonlinear.tyre_liftoff=false",
            "simulation.window=0.3",
            "scenario=[{name=\"a\", road=\"bump\", speed_kmh=27.0}, \
             {name=\"e\", road=\"iso8608\", class=\"E\", speed_kmh=100.0, method=\"spectral\", metric=\"wk_rms\"}, \
             {name=\"b\", road=\"bump\", speed_kmh=40.0}]",
        ],
        &["scenario=[{name=\"b\", road=\"bump\", speed_kmh=33.0}]", "simulation.window=0.4"],
        &["simulation.integrator=\"rk4\"", "simulation.window=0.1"],
    ];
    for sets in cases {
        let o = objective(sets);
        let ps = designs(&o, 53);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            for n in [0, 1, 5, 16, 17, 29, 52, 53] {
                let serial = o.scenario_metrics_batch(&ps[..n]);
                let before = o.kernel_nanos();
                let planned = pool.install(|| o.scenario_metrics_many(&ps[..n]));
                assert_eq!(planned.len(), n, "{sets:?} threads {threads} n {n}");
                for (a, b) in serial.iter().zip(&planned) {
                    assert!(same(a, b), "{sets:?} threads {threads} n {n}");
                }
                if n > 0 {
                    assert!(o.kernel_nanos() > before, "the planned tasks are timed");
                }
                let evals = pool.install(|| o.evaluate_many(&ps[..n]));
                assert_eq!(
                    evals,
                    o.evaluate_batch(&ps[..n]),
                    "{sets:?} threads {threads} n {n}"
                );
            }
        }
    }
}

/// The least kernel time of `n` designs by exhaustive search over the partitions into batch
/// sizes of at most `largest` (non-increasing), independent of the dynamic programme.
fn least_cost(n: usize, largest: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    (1..=largest.min(n))
        .map(|k| batch_cost(k) + least_cost(n - k, k))
        .fold(f64::INFINITY, f64::min)
}

/// The batch cut of a list: sizes of 1 to 16 that add up to the list, largest first, of the
/// least kernel time by the tier costs; a generation's 52 new designs run as 16 + 12 + 12 +
/// 12, not 16 + 16 + 16 + 4; whole batches stay whole.
#[test]
fn lists_are_cut_into_the_cheapest_batches() {
    for n in 0..=40 {
        let sizes = chunk_sizes(n);
        assert_eq!(sizes.iter().sum::<usize>(), n, "n {n}");
        assert!(sizes.iter().all(|&k| (1..=LANES).contains(&k)), "n {n}");
        assert!(sizes.windows(2).all(|w| w[0] >= w[1]), "n {n}: {sizes:?}");
        let cost: f64 = sizes.iter().map(|&k| batch_cost(k)).sum();
        assert!(
            (cost - least_cost(n, LANES)).abs() < 1e-9,
            "n {n}: {sizes:?}"
        );
    }
    assert_eq!(chunk_sizes(52), vec![16, 12, 12, 12]);
    assert_eq!(chunk_sizes(64), vec![16; 4]);
    assert_eq!(chunk_sizes(1600), vec![16; 100]);
    assert_eq!(batch_cost(9), batch_cost(12));
    assert_eq!(batch_cost(16), 1.0);
}
