//! `ridega bench migration`: what the island fabric costs. Two figures, measured in one run:
//! the round-trip latency of an island batch (the whole island state, migrants included) between
//! the coordinator and a real worker process, and, for the islands config on its workers, the
//! share of the workers' wall time not spent in epochs (IPC, migration, start-up, waiting).
//!
//! `--transport` picks iceoryx2 (the default), Zenoh (a build with `--features zenoh`), or both
//! side by side in one run: then the round trips alternate trip by trip between the two pools
//! (the order reversed every other trip), and the island run is made twice per transport in the
//! order iceoryx2, zenoh, zenoh, iceoryx2 (its figures the means of each transport's runs), so
//! that the machine's noise hits both alike.

use super::measure::{
    alternated, bench_id, bounded, percentile, pool_error, transport, Kind, TransportArg,
    MAX_GENERATIONS,
};
use crate::args::load_config;
use crate::args::TableOrJson;
use crate::error::bad;
use crate::output::{emit, write_config};
use anyhow::{Context, Result};
use clap::Args;
use ridega::config::{IslandsConfig, ValidConfig};
use ridega::fabric::pool::{clean_run, worker_exe, Launch, Pool};
use ridega::objective::Objective;
use ridega::optimize::optimize_islands;
use ridega::search::islands::{Executor, Population};
use std::path::PathBuf;
use std::time::Instant;

/// `ridega bench migration`.
#[derive(Debug, Clone, Args)]
pub struct MigrationArgs {
    /// The island config (its workers are started).
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Round trips measured.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub round_trips: usize,
    /// Generation cap of the timed island run.
    #[arg(long, default_value_t = 60, value_name = "N")]
    pub generations: usize,
    /// The transport measured: iceoryx2, zenoh (a build with `--features zenoh`), or both side
    /// by side in one run, measured alternately.
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl MigrationArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        self.transport.check()?;
        bounded("--round-trips", self.round_trips as u64, 1, 10_000_000)?;
        bounded("--generations", self.generations as u64, 1, MAX_GENERATIONS)?;
        if self.round_trips < 10 {
            return Err(bad(format!(
                "--round-trips {}: at least 10",
                self.round_trips
            )));
        }
        Ok(())
    }
}

/// How the workers are started, for a run id and a transport.
struct Launcher {
    exe: PathBuf,
    config: PathBuf,
    hash: String,
}

impl Launcher {
    /// Every pool gets a transport of its own (a Zenoh pool its own port and secret).
    fn launch(&self, id: u64, kind: Kind, base: &ValidConfig) -> Result<Launch> {
        Ok(Launch {
            threads: None,
            exe: self.exe.clone(),
            prefix: ridega::fabric::iceoryx::run_prefix(id),
            run_id: id,
            config: self.config.clone(),
            config_hash: self.hash.clone(),
            label: "bench".into(),
            transport: transport(kind, base)?,
        })
    }
}

/// The figures of one transport.
struct Measured {
    kind: Kind,
    /// Round trips, us, in the order measured.
    lat: Vec<f64>,
    /// Sorted.
    sorted: Vec<f64>,
    mean: f64,
    run: Timing,
    /// The share of the workers' wall time outside evaluation.
    outside: f64,
    /// The workers' capacity, s.
    capacity: f64,
}

impl Measured {
    fn p(&self, q: f64) -> f64 {
        percentile(&self.sorted, q)
    }
}

/// Runs `bench migration`.
pub fn migration(a: &MigrationArgs) -> Result<()> {
    a.check()?;
    let base = load_config(
        "--islands-config",
        &a.islands_config,
        &[
            format!("ga.max_generations={}", a.generations),
            "ga.window=0".into(),
        ],
    )?;
    let isl = base
        .islands()
        .cloned()
        .context("the islands config has no [islands]")?;
    if isl.workers == 0 {
        return Err(bad(format!(
            "{}: islands.workers = 0 has no IPC to measure",
            a.islands_config.display()
        )));
    }
    let dir = tempfile::Builder::new()
        .prefix("ridega-bench-migration-")
        .tempdir()
        .context("cannot create a temporary folder")?;
    write_config(dir.path(), &base)?;
    let launcher = Launcher {
        exe: worker_exe()?,
        config: dir.path().join("config.toml"),
        hash: base.hash().to_string(),
    };
    let kinds = a.transport.kinds();
    let lats = round_trips(a.round_trips, &base, &isl, &launcher, &kinds)?;
    let runs = island_runs(&base, &isl, &launcher, &kinds)?;
    let measured: Vec<Measured> = kinds
        .iter()
        .zip(lats)
        .zip(runs)
        .map(|((&kind, lat), run)| Measured::new(kind, lat, run, isl.workers))
        .collect();
    let report = Report {
        a,
        base: &base,
        isl: &isl,
        measured,
    };
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&report.json())?
        )),
        TableOrJson::Table => emit(&report.table()),
    }
}

impl Measured {
    /// The figures of one transport from its round trips (us) and its island run.
    fn new(kind: Kind, lat: Vec<f64>, run: Timing, workers: usize) -> Measured {
        let mut sorted = lat.clone();
        sorted.sort_by(f64::total_cmp);
        let mean = lat.iter().sum::<f64>() / lat.len() as f64;
        let capacity = run.wall * workers as f64;
        let outside = 1.0 - run.busy / capacity;
        Measured {
            kind,
            lat,
            sorted,
            mean,
            run,
            outside,
            capacity,
        }
    }
}

/// How the round trips and runs of two transports were ordered.
const ORDER: &str = "round trips alternated trip by trip (the order reversed every other trip); island runs in the order iceoryx2, zenoh, zenoh, iceoryx2, each transport's figures the means of its 2 runs";

/// What `bench migration` measured, with what it needs to describe it.
struct Report<'a> {
    a: &'a MigrationArgs,
    base: &'a ValidConfig,
    isl: &'a IslandsConfig,
    measured: Vec<Measured>,
}

impl Report<'_> {
    /// The conditions of a transport's island run.
    fn conditions_of(&self, m: &Measured) -> String {
        let (a, base, isl) = (self.a, self.base, self.isl);
        let c = format!(
            "{}: {} islands of {} on {} workers, {} generations, interval {}, {} migrants, {} threads",
            a.islands_config.display(),
            isl.count,
            base.ga().population,
            isl.workers,
            m.run.generations,
            isl.interval,
            isl.migrants,
            rayon::current_num_threads()
        );
        match m.kind {
            Kind::Iceoryx2 => c,
            Kind::Zenoh => format!("{c}; transport zenoh: {}", Kind::Zenoh.how()),
        }
    }

    /// The conditions of a transport's round trips.
    fn trip_conditions(&self, m: &Measured) -> String {
        let c = format!(
            "one island of {} (its whole state and migrants) to 1 worker process and back, 0 generations",
            self.base.ga().population
        );
        match m.kind {
            Kind::Iceoryx2 => format!("{c}, event-driven (WaitSet)"),
            Kind::Zenoh => format!("{c}; transport zenoh: {}", Kind::Zenoh.how()),
        }
    }

    /// One transport's figures as JSON.
    fn figures(&self, m: &Measured) -> serde_json::Value {
        serde_json::json!({
            "round_trip_us": {"p50": m.p(0.5), "p99": m.p(0.99), "mean": m.mean, "min": m.sorted[0], "max": m.sorted[m.sorted.len() - 1], "n": m.lat.len(),
                               "conditions": self.trip_conditions(m)},
            "run": {"wall_seconds": m.run.wall, "worker_start_seconds": m.run.started, "worker_epoch_seconds": m.run.busy, "outside_evaluation_share": m.outside,
                    "evaluations": m.run.evaluations, "conditions": self.conditions_of(m), "runs": m.run.runs},
        })
    }

    /// The two transports measured side by side (iceoryx2, zenoh), if both were.
    fn pair(&self) -> Option<(&Measured, &Measured)> {
        match self.measured.as_slice() {
            [i, z] => Some((i, z)),
            _ => None,
        }
    }

    /// The JSON document.
    fn json(&self) -> serde_json::Value {
        let first = &self.measured[0];
        let mut doc = self.figures(first);
        doc["version"] = ridega::build::VERSION.into();
        doc["transport"] = first.kind.name().into();
        doc["transports"] = self
            .measured
            .iter()
            .map(|m| (m.kind.name().to_string(), self.figures(m)))
            .collect::<serde_json::Map<_, _>>()
            .into();
        if let Some((i, z)) = self.pair() {
            doc["zenoh_over_iceoryx2"] = serde_json::json!({
                "round_trip_p50": z.p(0.5) / i.p(0.5),
                "round_trip_p99": z.p(0.99) / i.p(0.99),
                "round_trip_mean": z.mean / i.mean,
                "outside_evaluation_share": z.outside / i.outside,
                "evaluations_per_second": (z.run.evaluations as f64 / z.run.wall) / (i.run.evaluations as f64 / i.run.wall),
                "same_search": z.run.evaluations == i.run.evaluations && z.run.generations == i.run.generations,
            });
            doc["order"] = ORDER.into();
        }
        doc
    }

    /// The table.
    fn table(&self) -> String {
        let mut s = String::new();
        for m in &self.measured {
            if self.a.transport != TransportArg::Iceoryx2 {
                s.push_str(&format!(
                    "transport {} ({}):\n",
                    m.kind.name(),
                    m.kind.how()
                ));
            }
            s.push_str(&format!(
                "round trip of an island batch (population {}), {} trips: p50 {:.1} us, p99 {:.1} us, mean {:.1} us, min {:.1} us, max {:.1} us\n{}\n  wall {:.2} s (worker start {:.3} s), worker time in epochs {:.2} s of {:.2} s capacity: {:.1}% of the workers' wall time outside evaluation\n",
                self.base.ga().population,
                m.lat.len(),
                m.p(0.5),
                m.p(0.99),
                m.mean,
                m.sorted[0],
                m.sorted[m.sorted.len() - 1],
                self.conditions_of(m),
                m.run.wall,
                m.run.started,
                m.run.busy,
                m.capacity,
                100.0 * m.outside
            ));
        }
        if let Some((i, z)) = self.pair() {
            s.push_str(&format!(
                "zenoh / iceoryx2: round trip p50 {:.0} / {:.0} us = {:.2}x, p99 {:.0} / {:.0} us = {:.2}x; outside evaluation {:.1}% / {:.1}% of the workers' wall time; evaluations/s of the island run {:.0} / {:.0} = {:.2}{}\n  ({ORDER})\n",
                z.p(0.5),
                i.p(0.5),
                z.p(0.5) / i.p(0.5),
                z.p(0.99),
                i.p(0.99),
                z.p(0.99) / i.p(0.99),
                100.0 * z.outside,
                100.0 * i.outside,
                z.run.evaluations as f64 / z.run.wall,
                i.run.evaluations as f64 / i.run.wall,
                (z.run.evaluations as f64 / z.run.wall) / (i.run.evaluations as f64 / i.run.wall),
                if z.run.evaluations == i.run.evaluations { "" } else { " (NOT the same search: evaluations differ)" }
            ));
        }
        s
    }
}

/// The first figure: round trips of one island (population and migrants) to one worker and
/// back, in us, per transport: one pool per transport, all started first, the trips alternated
/// between them.
fn round_trips(
    n: usize,
    base: &ValidConfig,
    isl: &IslandsConfig,
    launcher: &Launcher,
    kinds: &[Kind],
) -> Result<Vec<Vec<f64>>> {
    let enc = base.encoding()?;
    let mut pools = Vec::with_capacity(kinds.len());
    for (j, &kind) in kinds.iter().enumerate() {
        let id = bench_id(1 + 0x100 * j as u64);
        let mut pool = Pool::start(
            launcher.launch(id, kind, base)?,
            1,
            isl.count,
            enc.mask(),
            0,
        )
        .map_err(|e| pool_error(kind, e))?;
        let island: Population = base.island_operators(0).initial(enc, base.seed(), 0);
        // The first request evaluates the initial population; the rest carry an evaluated island.
        let island = pool
            .run_epoch(0, vec![island], 0)
            .map_err(|e| pool_error(kind, e))?
            .remove(0)
            .0;
        pools.push((kind, id, pool, Some(island)));
    }
    let mut lat = vec![Vec::with_capacity(n); kinds.len()];
    for (k, j) in alternated(kinds.len(), n).into_iter().enumerate() {
        let trip = (k / kinds.len()) as u32 + 1;
        let (kind, _, pool, slot) = &mut pools[j];
        let island = slot.take().context("no island to send")?;
        let t0 = Instant::now();
        let back = pool
            .run_epoch(trip, vec![island], 0)
            .map_err(|e| pool_error(*kind, e))?;
        lat[j].push(t0.elapsed().as_secs_f64() * 1e6);
        *slot = Some(back.into_iter().next().context("no island came back")?.0);
    }
    for (_, id, mut pool, _) in pools {
        pool.shutdown();
        drop(pool);
        clean_run(&ridega::fabric::iceoryx::run_prefix(id));
    }
    Ok(lat)
}

/// What the timed island run gives (for more runs of a transport: the means of its runs).
struct Timing {
    wall: f64,
    started: f64,
    busy: f64,
    generations: usize,
    evaluations: u64,
    /// Runs averaged.
    runs: usize,
}

/// The second figure: the islands config on its workers, per transport: one run for one
/// transport; for more, two runs each in ABBA order (iceoryx2, zenoh, zenoh, iceoryx2),
/// averaged.
fn island_runs(
    base: &ValidConfig,
    isl: &IslandsConfig,
    launcher: &Launcher,
    kinds: &[Kind],
) -> Result<Vec<Timing>> {
    let rounds = if kinds.len() > 1 { 2 } else { 1 };
    let mut all: Vec<Vec<Timing>> = kinds.iter().map(|_| Vec::new()).collect();
    for (r, j) in alternated(kinds.len(), rounds).into_iter().enumerate() {
        all[j].push(island_run(
            base,
            isl,
            launcher,
            kinds[j],
            2 + 0x100 * r as u64,
        )?);
    }
    Ok(all
        .into_iter()
        .map(|t| {
            let n = t.len() as f64;
            let mean = |f: fn(&Timing) -> f64| t.iter().map(f).sum::<f64>() / n;
            Timing {
                wall: mean(|t| t.wall),
                started: mean(|t| t.started),
                busy: mean(|t| t.busy),
                generations: t[t.len() - 1].generations,
                evaluations: t[t.len() - 1].evaluations,
                runs: t.len(),
            }
        })
        .collect())
}

/// One run of the islands config on its workers: wall time against the time the workers spent
/// in epochs.
fn island_run(
    base: &ValidConfig,
    isl: &IslandsConfig,
    launcher: &Launcher,
    kind: Kind,
    tag: u64,
) -> Result<Timing> {
    let enc = base.encoding()?;
    let id = bench_id(tag);
    let objective = Objective::new(base)?;
    let mut state = base.initial_state()?;
    let launch = launcher.launch(id, kind, base)?;
    let t0 = Instant::now();
    let mut pool = Pool::start(launch, isl.workers, isl.count, enc.mask(), 0)
        .map_err(|e| pool_error(kind, e))?;
    let started = t0.elapsed().as_secs_f64();
    let finished = optimize_islands(base, &objective, &mut state, &mut pool, |_| {})?
        .map_err(|e| pool_error(kind, e))?;
    pool.shutdown();
    let wall = t0.elapsed().as_secs_f64();
    let busy = pool.figures().eval_nanos as f64 * 1e-9;
    drop(pool);
    clean_run(&ridega::fabric::iceoryx::run_prefix(id));
    Ok(Timing {
        wall,
        started,
        busy,
        generations: finished.report.generations,
        evaluations: finished.report.evaluations,
        runs: 1,
    })
}
