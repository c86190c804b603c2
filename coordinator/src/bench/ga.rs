//! `ridega bench ga`: generations per second of the paper GA on 1 and 2 threads, and the share
//! of its thread time spent evaluating.

use super::measure::{bounded, MAX_GENERATIONS};
use crate::args::TableOrJson;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::optimize::DesignProblem;
use ridega::search::ga::Encoding;
use std::path::PathBuf;
use std::time::Instant;

/// `ridega bench ga`.
#[derive(Debug, Clone, Args)]
pub struct GaArgs {
    /// The bump config (the seed's paper case).
    #[arg(
        short = 'c',
        long,
        default_value = "configs/paper.toml",
        value_name = "FILE"
    )]
    pub config: PathBuf,
    /// Generation cap of the timed run.
    #[arg(long, default_value_t = 60, value_name = "N")]
    pub generations: usize,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl GaArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        bounded("--generations", self.generations as u64, 1, MAX_GENERATIONS)
    }
}

/// Times every objective evaluation (summed over threads) to split a generation's time into
/// evaluation and the rest (breeding, cache, statistics, scheduling).
struct Timed<'a, P: ridega::search::ga::Problem> {
    inner: &'a P,
    nanos: std::sync::atomic::AtomicU64,
}

impl<P: ridega::search::ga::Problem> Timed<'_, P> {
    fn time<T>(&self, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let v = f();
        self.nanos.fetch_add(
            t.elapsed().as_nanos() as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
        v
    }
}

impl<P: ridega::search::ga::Problem> ridega::search::ga::Problem for Timed<'_, P> {
    fn objective(&self, x: &[f64]) -> f64 {
        self.time(|| self.inner.objective(x))
    }

    // The GA evaluates in batches: time the batched path it really takes.
    fn objectives(&self, xs: &[Vec<f64>]) -> Vec<f64> {
        self.time(|| self.inner.objectives(xs))
    }

    // In the chunks the inner problem asks for (the kernel's batch).
    fn batch(&self) -> usize {
        self.inner.batch()
    }
}

/// Runs `bench ga`.
pub fn ga(a: &GaArgs) -> Result<()> {
    a.check()?;
    let cfg = ValidConfig::load(
        &a.config,
        &[
            format!("ga.max_generations={}", a.generations),
            "ga.window=0".into(),
        ],
    )?;
    let enc = cfg.encoding()?;
    let objective = Objective::new(&cfg)?;
    let problem = DesignProblem {
        objective: &objective,
        encoding: enc,
    };
    let rows = [1usize, 2]
        .into_iter()
        .map(|threads| timed_run(&cfg, &problem, enc, threads))
        .collect::<Result<Vec<_>>>()?;
    let conditions = format!(
        "{}: population {}, {} generations, the seed's operators, chromosome cache on",
        a.config.display(),
        cfg.ga.population,
        a.generations
    );
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(
                &serde_json::json!({"version": ridega::VERSION, "conditions": conditions, "runs": rows})
            )?
        )),
        TableOrJson::Table => {
            let mut s = format!("{conditions}\n");
            for r in &rows {
                s.push_str(&format!(
                    "threads {}: {:.2} generations/s, {:.0} evaluations/s, {:.1}% of the thread time in evaluation ({} evaluations, {:.2} s)\n",
                    r["threads"],
                    r["generations_per_second"].as_f64().unwrap_or(f64::NAN),
                    r["evaluations_per_second"].as_f64().unwrap_or(f64::NAN),
                    100.0 * r["evaluation_share"].as_f64().unwrap_or(f64::NAN),
                    r["evaluations"],
                    r["wall_seconds"].as_f64().unwrap_or(f64::NAN)
                ));
            }
            emit(&s)
        }
    }
}

/// One timed GA run on `threads` threads: its row of the report.
fn timed_run(
    cfg: &ValidConfig,
    problem: &DesignProblem<'_>,
    enc: &Encoding,
    threads: usize,
) -> Result<serde_json::Value> {
    let timed = Timed {
        inner: problem,
        nanos: std::sync::atomic::AtomicU64::new(0),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let t0 = Instant::now();
    let out = pool.install(|| {
        ridega::search::ga::run(
            &timed,
            enc,
            &cfg.ga.operators(),
            &cfg.ga.stop_rule(),
            cfg.seed,
            |_| {},
        )
    });
    let wall = t0.elapsed().as_secs_f64();
    let eval = timed.nanos.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9;
    let gens = out.history.len() - 1;
    Ok(serde_json::json!({
        "threads": threads,
        "generations": gens,
        "evaluations": out.evaluations,
        "wall_seconds": wall,
        "generations_per_second": gens as f64 / wall,
        "evaluations_per_second": out.evaluations as f64 / wall,
        "evaluation_share": eval / (wall * threads as f64),
        "best": out.best.1,
    }))
}
