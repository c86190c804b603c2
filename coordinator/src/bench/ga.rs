//! `ridega bench ga`: how close the search runs to the kernel's speed. On 1 and 2 threads it
//! measures the kernel alone (`bench eval`'s `auto-batched` path of the config) and three
//! searches of the same length: a single population (`--config`), the island config in-process
//! (`islands.workers = 0`) and the island config on as many worker processes as threads (one
//! thread each). Each search's rate (evaluations per second of wall time) over the kernel's rate
//! at the same thread count is its ratio; its kernel share is the thread time spent inside the
//! objective over the wall time of its threads. Every figure is measured once per round, the
//! rounds interleaved, and the best round of each is kept, as `bench eval` does, so that a burst
//! of load from another tenant of the machine skews no ratio. Each round also gives a paired
//! ratio (the search over the kernel measured right after it, seconds apart); their median is
//! reported next to the ratio of the bests, as a figure that a lucky or unlucky round moves less.

use super::eval::{auto_batched, EvalPath};
use super::measure::{bounded, median, pool_run_with, Kind, MAX_GENERATIONS};
use crate::args::load_config;
use crate::args::TableOrJson;
use crate::error::bad;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::optimize::DesignProblem;
use ridega::search::islands::{drive, InProcess};
use std::path::PathBuf;
use std::time::Instant;

/// `ridega bench ga`.
#[derive(Debug, Clone, Args)]
pub struct GaArgs {
    /// The single-population config (the paper's case); also the kernel's.
    #[arg(
        short = 'c',
        long,
        default_value = "configs/paper.toml",
        value_name = "FILE"
    )]
    pub config: PathBuf,
    /// The island config, run in-process and on worker processes.
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Generations of every timed search (no convergence stop).
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub generations: usize,
    /// Rounds: every figure is measured once per round, the rounds interleaved, and the best
    /// round of each is reported, with the median of the rounds' paired ratios.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub rounds: usize,
    /// Designs of each kernel measurement, taken right after each search; 0 (the default): as
    /// many as that search evaluates, so both figures last as long and see the same machine.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub evals: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl GaArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        bounded("--generations", self.generations as u64, 1, MAX_GENERATIONS)?;
        bounded("--rounds", self.rounds as u64, 1, 1000)?;
        if self.evals != 0 {
            bounded("--evals", self.evals as u64, 16, 1_000_000)?;
        }
        Ok(())
    }
}

/// The thread counts measured.
const THREADS: [usize; 2] = [1, 2];

/// The searches measured, in the table's order.
const SEARCHES: [&str; 3] = ["single", "islands-in-process", "islands-workers"];

/// One timed search.
#[derive(Debug, Clone)]
struct Timed {
    evaluations: u64,
    generations: usize,
    wall: f64,
    /// Thread seconds inside the objective.
    kernel: f64,
    /// Threads that ran it (the workers' for a pool).
    threads: usize,
    workers: usize,
    best: f64,
    /// Seconds until every worker had said hello (in `wall`).
    start: Option<f64>,
}

impl Timed {
    fn rate(&self) -> f64 {
        self.evaluations as f64 / self.wall
    }
}

/// The loaded configs of the three searches and their objectives.
struct Setup {
    single: ValidConfig,
    single_objective: Objective,
    in_process: ValidConfig,
    in_process_objective: Objective,
    islands: ValidConfig,
}

fn sets(generations: usize, extra: &[String]) -> Vec<String> {
    let mut v = vec![
        format!("ga.max_generations={generations}"),
        "ga.window=0".to_string(),
    ];
    v.extend_from_slice(extra);
    v
}

impl Setup {
    fn load(a: &GaArgs) -> Result<Setup> {
        let single = load_config("--config", &a.config, &sets(a.generations, &[]))?;
        let islands = load_config(
            "--islands-config",
            &a.islands_config,
            &sets(a.generations, &[]),
        )?;
        if islands.islands().is_none() {
            return Err(bad(format!(
                "--islands-config {}: no [islands] table (an island config is needed for the \
                 island searches)",
                a.islands_config.display()
            )));
        }
        let in_process = ValidConfig::load(
            &a.islands_config,
            &sets(a.generations, &["islands.workers=0".into()]),
        )?;
        Ok(Setup {
            single_objective: Objective::new(&single)?,
            in_process_objective: Objective::new(&in_process)?,
            single,
            in_process,
            islands,
        })
    }

    fn single(&self, threads: usize) -> Result<Timed> {
        let cfg = &self.single;
        let enc = cfg.encoding()?;
        let problem = DesignProblem {
            objective: &self.single_objective,
            encoding: enc,
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let k0 = self.single_objective.kernel_nanos();
        let t0 = Instant::now();
        let out = pool.install(|| {
            ridega::search::single::run(
                &problem,
                enc,
                &cfg.ga().operators(),
                &cfg.ga().stop_rule(),
                cfg.seed(),
                |_| {},
            )
        });
        let wall = t0.elapsed().as_secs_f64();
        Ok(Timed {
            evaluations: out.evaluations,
            generations: out.history.len() - 1,
            wall,
            kernel: (self.single_objective.kernel_nanos() - k0) as f64 * 1e-9,
            threads,
            workers: 0,
            best: out.best.1,
            start: None,
        })
    }

    fn in_process(&self, threads: usize) -> Result<Timed> {
        let cfg = &self.in_process;
        let enc = cfg.encoding()?;
        let count = cfg.islands().map_or(1, |i| i.count);
        let objective = &self.in_process_objective;
        let mut ex = InProcess {
            problem: &DesignProblem {
                objective,
                encoding: enc,
            },
            encoding: enc,
            operators: (0..count).map(|i| cfg.island_operators(i)).collect(),
        };
        let plan = cfg.archipelago()?;
        let mut state = cfg.initial_state()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let k0 = objective.kernel_nanos();
        let t0 = Instant::now();
        pool.install(|| drive(plan, enc, &mut state, &mut ex, |_| {}))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let wall = t0.elapsed().as_secs_f64();
        Ok(Timed {
            evaluations: state.evaluations(),
            generations: state.islands.first().map_or(0, |s| s.generation as usize),
            wall,
            kernel: (objective.kernel_nanos() - k0) as f64 * 1e-9,
            threads,
            workers: 0,
            best: state.best().2,
            start: None,
        })
    }

    fn workers(&self, threads: usize, tag: u64) -> Result<Timed> {
        let r = pool_run_with(
            Kind::Iceoryx2,
            &self.islands,
            &[format!("islands.workers={threads}")],
            tag,
            Some(1),
        )?;
        // The search as a user waits for it: from the workers' start to the last epoch's result.
        let wall = r.started + r.searching;
        Ok(Timed {
            evaluations: r.evaluations,
            generations: self.islands.ga().max_generations,
            wall,
            kernel: r.worker_kernel_seconds,
            threads: threads * r.worker_threads,
            workers: threads,
            best: f64::NAN,
            start: Some(r.started),
        })
    }
}

/// Keeps the faster of two figures.
fn keep(slot: &mut Option<Timed>, t: Timed) {
    if slot.as_ref().is_none_or(|b| t.rate() > b.rate()) {
        *slot = Some(t);
    }
}

/// Runs `bench ga`.
pub fn ga(a: &GaArgs) -> Result<()> {
    a.check()?;
    let setup = Setup::load(a)?;
    let kernel_path = auto_batched(&a.config, a.evals)?;
    let m = Measured::run(a, &setup, &kernel_path)?;
    let conditions = conditions(a, &setup, &kernel_path);
    let (runs, searches, ratios) = m.rows();
    let kernel = &m.kernel;
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&serde_json::json!({
                "version": ridega::build::VERSION,
                "conditions": conditions,
                "rounds": a.rounds,
                "kernel": THREADS.iter().zip(kernel).map(|(t, k)| serde_json::json!({
                    "threads": t,
                    "evaluations_per_second": k.iter().flatten().copied().fold(0.0, f64::max),
                })).collect::<Vec<_>>(),
                "searches": searches,
                "ratios": ratios,
                "runs": runs,
            }))?
        )),
        TableOrJson::Table => emit(&table(&conditions, &searches)),
    }
}

/// Per thread count and search: the kernel's figure and the search's (the best of the rounds)
/// and each round's search rate over the kernel rate measured right after it.
struct Measured {
    kernel: Vec<Vec<Option<f64>>>,
    best: Vec<Vec<Option<Timed>>>,
    paired: Vec<Vec<Vec<f64>>>,
}

impl Measured {
    /// Every round: each search at each thread count, then the kernel on as many designs.
    fn run(a: &GaArgs, setup: &Setup, kernel_path: &EvalPath) -> Result<Measured> {
        // The kernel figure of each search and thread count (best of its rounds), and the search's.
        let mut kernel: Vec<Vec<Option<f64>>> = vec![vec![None; SEARCHES.len()]; THREADS.len()];
        let mut best: Vec<Vec<Option<Timed>>> = vec![vec![None; SEARCHES.len()]; THREADS.len()];
        // Each round's search rate over the kernel rate measured right after it.
        let mut paired: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); SEARCHES.len()]; THREADS.len()];
        // How many designs each search evaluates (known after its first run): the kernel is then
        // measured on as many, so that both figures last as long and see the same machine.
        let mut evals: Vec<usize> = vec![a.evals; SEARCHES.len()];
        for round in 0..a.rounds {
            for (ti, &threads) in THREADS.iter().enumerate() {
                for si in 0..SEARCHES.len() {
                    let t = match si {
                        0 => setup.single(threads)?,
                        1 => setup.in_process(threads)?,
                        _ => setup.workers(threads, (round * THREADS.len() + ti) as u64)?,
                    };
                    if a.evals == 0 {
                        evals[si] = (t.evaluations as usize).max(16);
                    }
                    // The kernel right after its search, on as many designs.
                    let k = kernel_path
                        .with_evals(evals[si])
                        .measure(threads)?
                        .evals_per_s;
                    kernel[ti][si] = Some(kernel[ti][si].map_or(k, |b: f64| b.max(k)));
                    paired[ti][si].push(t.rate() / k);
                    keep(&mut best[ti][si], t);
                }
            }
        }
        Ok(Measured {
            kernel,
            best,
            paired,
        })
    }

    /// The rows: the single-population runs of earlier versions, every search, and the ratios
    /// by name.
    fn rows(
        &self,
    ) -> (
        Vec<serde_json::Value>,
        Vec<serde_json::Value>,
        serde_json::Map<String, serde_json::Value>,
    ) {
        let (kernel, best, paired) = (&self.kernel, &self.best, &self.paired);
        let mut runs = Vec::new();
        let mut searches = Vec::new();
        let mut ratios = serde_json::Map::new();
        for (ti, &threads) in THREADS.iter().enumerate() {
            for (si, name) in SEARCHES.iter().enumerate() {
                let Some(t) = &best[ti][si] else { continue };
                let k = kernel[ti][si].unwrap_or(f64::NAN);
                let ratio = t.rate() / k;
                let rounds = &paired[ti][si];
                let share = t.kernel / (t.wall * t.threads as f64);
                if si == 0 {
                    // The single-population rows of earlier versions, with their keys.
                    runs.push(serde_json::json!({
                        "threads": threads,
                        "generations": t.generations,
                        "evaluations": t.evaluations,
                        "wall_seconds": t.wall,
                        "generations_per_second": t.generations as f64 / t.wall,
                        "evaluations_per_second": t.rate(),
                        "evaluation_share": share,
                        "best": t.best,
                    }));
                }
                ratios.insert(
                    format!(
                        "{name}, {threads} thread{}",
                        if threads == 1 { "" } else { "s" }
                    ),
                    ratio.into(),
                );
                searches.push(serde_json::json!({
                    "search": name,
                    "threads": threads,
                    "workers": t.workers,
                    "generations": t.generations,
                    "evaluations": t.evaluations,
                    "wall_seconds": t.wall,
                    "start_seconds": t.start,
                    "evaluations_per_second": t.rate(),
                    "kernel_evaluations_per_second": k,
                    "ratio": ratio,
                    "paired_ratio_median": median(rounds),
                    "paired_ratios": rounds,
                    "kernel_share": share,
                }));
            }
        }
        (runs, searches, ratios)
    }
}

/// The conditions line.
fn conditions(a: &GaArgs, setup: &Setup, kernel_path: &EvalPath) -> String {
    let isl = setup.in_process.islands().cloned().unwrap_or_default();
    format!(
        "{} (population {}) and {} ({} islands of {}, interval {}), {} generations each, no \
         convergence stop; the kernel: {}, on {} right after each search; {} round(s), the best \
         of each figure; workers run 1 thread each, one worker per thread",
        a.config.display(),
        setup.single.ga().population,
        a.islands_config.display(),
        isl.count,
        setup.in_process.ga().population,
        isl.interval,
        a.generations,
        kernel_path.conditions,
        if a.evals == 0 {
            "as many designs as the search evaluated".to_string()
        } else {
            format!("{} designs", a.evals)
        },
        a.rounds,
    )
}

/// The table.
fn table(conditions: &str, searches: &[serde_json::Value]) -> String {
    let mut s = format!("{conditions}\n");
    s.push_str(&format!(
        "{:<20} {:>7} {:>12} {:>12} {:>7} {:>7} {:>7} {:>11} {:>8}\n",
        "search",
        "threads",
        "evals/s",
        "kernel/s",
        "ratio",
        "paired",
        "kernel",
        "evaluations",
        "wall s"
    ));
    for r in searches {
        let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
        s.push_str(&format!(
            "{:<20} {:>7} {:>12.0} {:>12.0} {:>7.3} {:>7.3} {:>6.1}% {:>11} {:>8.2}\n",
            r["search"].as_str().unwrap_or(""),
            r["threads"],
            f("evaluations_per_second"),
            f("kernel_evaluations_per_second"),
            f("ratio"),
            f("paired_ratio_median"),
            100.0 * f("kernel_share"),
            r["evaluations"],
            f("wall_seconds"),
        ));
    }
    s.push_str(
                "ratio: the search's evaluations per second over the kernel's at the same thread \
                 count (the best round of each); paired: the median over the rounds of the \
                 search's rate over the kernel's measured right after it; kernel: the share of the search threads' wall time spent inside the \
                 objective\n",
            );
    s
}
