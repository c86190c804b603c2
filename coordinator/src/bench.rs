//! `ridega bench`: throughput figures measured in one run, so that ratios between them are
//! meaningful on a shared, noisy machine. Benchmarks live here (and in criterion benches), never
//! in timed test assertions.

use crate::cmd::{BadInput, TableOrJson};
use crate::output::emit;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::physics::batch;
use ridega::physics::model::Params;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Target {
    /// Evaluations per second of the objective per path (exact, auto, RK4, spectral).
    Eval,
    /// Round-trip latency of an island batch to a worker process, and the share of wall time
    /// outside evaluation for the islands config on its workers.
    Migration,
    /// Generations per second of the paper GA, and the share of its time spent evaluating.
    Ga,
    /// Islands 1..32 on 1 and 2 workers at a fixed evaluation budget: throughput and
    /// parallel efficiency.
    Scale,
    /// Many islands (64) for many epochs on 2 workers: every request answered, peak memory,
    /// nothing left in /dev/shm; fails loudly otherwise.
    Stress,
    /// Every benchmark above, one after the other, in one run.
    All,
}

/// `ridega bench`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// What to benchmark.
    #[arg(value_enum, default_value_t = Target::Eval)]
    pub target: Target,
    /// The bump config (the seed's paper case).
    #[arg(long, default_value = "configs/paper.toml", value_name = "FILE")]
    pub config: PathBuf,
    /// The random-road config for the spectral path.
    #[arg(long, default_value = "configs/rough-road.toml", value_name = "FILE")]
    pub rough_config: PathBuf,
    /// Evaluations per time-domain measurement.
    #[arg(long, default_value_t = 2000, value_name = "N")]
    pub evals: usize,
    /// Rounds of `bench eval`: every path (and the C kernel) is measured once per round, the
    /// rounds interleaved, and the best round of each is reported, so that a burst of load
    /// from other tenants of the machine skews no ratio.
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub rounds: usize,
    /// The C reference kernel to build and run alongside (skipped if absent or no `cc`).
    #[arg(long, default_value = "../shared/bench/limit.c", value_name = "FILE")]
    pub c_kernel: PathBuf,
    /// The island config of `bench migration`.
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Round trips measured by `bench migration`.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub round_trips: usize,
    /// Generation cap of the run timed by `bench migration`, `ga` and `stress`.
    #[arg(long, default_value_t = 60, value_name = "N")]
    pub generations: usize,
    /// Islands of `bench stress`.
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub islands: usize,
    /// Evaluation budget per configuration of `bench scale`.
    #[arg(long, default_value_t = 4000, value_name = "N")]
    pub budget: u64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

#[derive(Debug, Serialize)]
struct Figure {
    path: String,
    conditions: String,
    threads: usize,
    evals: usize,
    /// Best of this many interleaved rounds.
    rounds: usize,
    seconds: f64,
    evals_per_s: f64,
    us_per_eval: f64,
    /// Objective of the last design, to check that paths agree.
    j_last: f64,
}

/// The design sequence of ../shared/bench/limit.c, so both sides evaluate the same designs.
fn design(base: &Params, i: usize, n: usize) -> Params {
    let mut p = *base;
    if i + 1 == n {
        p.ksp = 34e3;
        p.csp = 2100.0;
        p.kse = 3e3;
        p.cse = 1000.0;
        return p;
    }
    p.ksp = 10e3 + 30e3 * (i % 97) as f64 / 97.0;
    p.csp = 1800.0 + 700.0 * (i % 89) as f64 / 89.0;
    p.kse = 3e3 + 3.5e3 * (i % 83) as f64 / 83.0;
    p.cse = 1000.0 + 2000.0 * (i % 79) as f64 / 79.0;
    p
}

/// How a path evaluates its designs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// `Objective::evaluate`, one design at a time.
    Single,
    /// `Objective::evaluate_batch`, `batch::LANES` designs at a time (as the GA does).
    Batched,
}

fn measure(
    name: &str,
    conditions: &str,
    obj: &Objective,
    n: usize,
    threads: usize,
    mode: Mode,
) -> Result<Figure> {
    let base = obj.config().params();
    let designs: Vec<Params> = (0..n).map(|i| design(&base, i, n)).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let eval_chunk = |c: &[Params]| -> Vec<f64> {
        match mode {
            Mode::Single => c.iter().map(|p| obj.evaluate(p).objective.raw).collect(),
            Mode::Batched => obj
                .evaluate_batch(c)
                .iter()
                .map(|e| e.objective.raw)
                .collect(),
        }
    };
    // The work handed to a thread at a time: a batch, or as many designs evaluated one by one
    // (so that a 4 us spectral evaluation is not outweighed by the scheduling of its task).
    let chunk = batch::LANES;
    // Warm up caches and the allocator.
    let _ = eval_chunk(&designs[..chunk.min(n)]);
    let t0 = Instant::now();
    let values: Vec<f64> = pool.install(|| {
        if threads == 1 {
            designs.chunks(chunk).flat_map(eval_chunk).collect()
        } else {
            let parts: Vec<Vec<f64>> = designs.par_chunks(chunk).map(eval_chunk).collect();
            parts.into_iter().flatten().collect()
        }
    });
    let seconds = t0.elapsed().as_secs_f64();
    Ok(Figure {
        path: name.to_string(),
        conditions: conditions.to_string(),
        threads,
        evals: n,
        rounds: 1,
        seconds,
        evals_per_s: n as f64 / seconds,
        us_per_eval: 1e6 * seconds / n as f64,
        j_last: values.last().copied().unwrap_or(f64::NAN),
    })
}

fn load(path: &Path, sets: &[&str]) -> Result<Objective> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = ValidConfig::load(path, &sets)?;
    Ok(Objective::new(&cfg)?)
}

/// The C reference kernel, built once per `bench eval` in a temporary folder (removed on drop).
struct CKernel {
    dir: PathBuf,
    exe: PathBuf,
    src: PathBuf,
}

impl CKernel {
    /// Builds the kernel; `None` when the source or a C compiler is not available.
    fn build(src: &Path) -> Result<Option<CKernel>> {
        if !src.is_file() {
            return Ok(None);
        }
        let dir = std::env::temp_dir().join(format!("ridega-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let exe = dir.join("limit");
        let built = std::process::Command::new("cc")
            .args(["-O3", "-march=native", "-o"])
            .arg(&exe)
            .arg(src)
            .arg("-lm")
            .status();
        let k = CKernel {
            dir,
            exe,
            src: src.to_path_buf(),
        };
        Ok(match built {
            Ok(s) if s.success() => Some(k),
            _ => None,
        })
    }

    /// Runs `n` evaluations with `scheme` (`exact` or `rk4`).
    fn measure(&self, scheme: &str, n: usize) -> Result<Figure> {
        let o = std::process::Command::new(&self.exe)
            .arg(scheme)
            .arg(n.to_string())
            .output()?;
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        let eps = text
            .split_whitespace()
            .collect::<Vec<_>>()
            .windows(2)
            .find(|w| w[1] == "evals/s")
            .and_then(|w| w[0].parse::<f64>().ok())
            .with_context(|| format!("cannot read the C kernel's output: {text}"))?;
        let j = text
            .split("J_last=")
            .nth(1)
            .and_then(|s| s.trim().parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        Ok(Figure {
            path: format!("c-{scheme}"),
            conditions: format!(
                "{} (gcc -O3 -march=native), linear, 2 bumps, dt 1e-4, T 1 s",
                self.src.display()
            ),
            threads: 1,
            evals: n,
            rounds: 1,
            seconds: n as f64 / eps,
            evals_per_s: eps,
            us_per_eval: 1e6 / eps,
            j_last: j,
        })
    }
}

impl Drop for CKernel {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The most evaluations `bench eval` takes per path (its design sequence is kept in memory).
const BENCH_MAX_EVALS: u64 = 10_000_000;

/// Runs `bench`.
pub fn run(a: &BenchArgs) -> Result<()> {
    if a.evals < 2 {
        return Err(anyhow::Error::new(BadInput(format!(
            "--evals {}: at least 2",
            a.evals
        ))));
    }
    if a.rounds == 0 {
        return Err(anyhow::Error::new(BadInput(
            "--rounds 0: at least 1".to_string(),
        )));
    }
    // Every size that allocates or sets how long a benchmark runs is bounded, so a typo
    // (`--evals 1e9`) is bad input rather than an out-of-memory abort or an endless run.
    for (flag, v, lo, hi) in [
        ("--evals", a.evals as u64, 2, BENCH_MAX_EVALS),
        ("--rounds", a.rounds as u64, 1, 1000),
        ("--round-trips", a.round_trips as u64, 1, 10_000_000),
        ("--generations", a.generations as u64, 1, 100_000),
        ("--islands", a.islands as u64, 1, 4096),
        ("--budget", a.budget, 1, 1_000_000_000),
    ] {
        if v < lo || v > hi {
            return Err(anyhow::Error::new(BadInput(format!(
                "{flag} {v}: between {lo} and {hi}"
            ))));
        }
    }
    if a.target == Target::All {
        for t in [
            Target::Eval,
            Target::Ga,
            Target::Migration,
            Target::Scale,
            Target::Stress,
        ] {
            emit(&format!("== bench {}\n", format!("{t:?}").to_lowercase()))?;
            run(&BenchArgs {
                target: t,
                ..a.clone()
            })?;
        }
        return Ok(());
    }
    if a.target == Target::Migration {
        return crate::bench_migration::run(a);
    }
    if a.target == Target::Ga {
        return bench_ga(a);
    }
    if a.target == Target::Scale {
        return crate::bench_migration::scale(a);
    }
    if a.target == Target::Stress {
        return crate::bench_migration::stress(a);
    }
    let n = a.evals;
    let linear = [
        "nonlinear.tyre_liftoff=false",
        "simulation.integrator=\"exact\"",
    ];
    let rk4 = [
        "nonlinear.tyre_liftoff=false",
        "simulation.integrator=\"rk4\"",
    ];
    let exact = load(&a.config, &linear)?;
    let auto = load(&a.config, &[])?;
    let rk = load(&a.config, &rk4)?;
    let spectral = load(&a.rough_config, &[])?;
    let rough_time = load(&a.rough_config, &["scenario.0.method=\"time\""])?;
    let paper = format!("{}: 2 bumps, dt 1e-4 s, window 1 s", a.config.display());
    let rough = a.rough_config.display();
    let isa = batch::Isa::best().name();
    let paths: [(&str, String, &Objective, usize, Mode); 7] = [
        (
            "exact",
            format!("{paper}, linear (lift-off off), one design at a time"),
            &exact,
            n,
            Mode::Single,
        ),
        (
            "batched",
            format!(
                "{paper}, linear (lift-off off), {} designs a batch, {isa}",
                batch::LANES
            ),
            &exact,
            n,
            Mode::Batched,
        ),
        (
            "auto",
            format!("{paper}, tyre lift-off on (exact + RK4 episodes), one design at a time"),
            &auto,
            n,
            Mode::Single,
        ),
        (
            "auto-batched",
            format!(
                "{paper}, tyre lift-off on (exact + RK4 episodes), {} designs a batch, {isa}",
                batch::LANES
            ),
            &auto,
            n,
            Mode::Batched,
        ),
        (
            "rk4",
            format!("{paper}, linear (lift-off off)"),
            &rk,
            n,
            Mode::Single,
        ),
        (
            "spectral",
            format!("{rough}: class E, 100 km/h, spectral"),
            &spectral,
            n * 4,
            Mode::Single,
        ),
        (
            "rough-time",
            format!("{rough}: the same scenario in the time domain, batched"),
            &rough_time,
            // Whole batches, an even number of them, so the 2-thread figure is balanced.
            (n / 50).max(1).div_ceil(2 * batch::LANES) * 2 * batch::LANES,
            Mode::Batched,
        ),
    ];
    let mut figs: Vec<Figure> = Vec::new();
    let mut keep_best = |f: Figure| match figs
        .iter_mut()
        .find(|g| g.path == f.path && g.threads == f.threads)
    {
        Some(g) => {
            let rounds = g.rounds + 1;
            if f.evals_per_s > g.evals_per_s {
                *g = f;
            }
            g.rounds = rounds;
        }
        None => figs.push(f),
    };
    let c = CKernel::build(&a.c_kernel)?;
    // A path's 1- and 2-thread figures are taken one after the other, so their ratio sees one
    // state of the machine.
    for _ in 0..a.rounds {
        for (name, conditions, obj, evals, mode) in &paths {
            for threads in [1, 2] {
                // Each C figure is taken right before the ridega figure it is compared with,
                // so both see the same load on the machine.
                let scheme = match (*name, threads) {
                    ("batched", 1) => Some("exact"),
                    ("rk4", 1) => Some("rk4"),
                    _ => None,
                };
                if let (Some(k), Some(scheme)) = (&c, scheme) {
                    keep_best(k.measure(scheme, n)?);
                }
                keep_best(measure(name, conditions, obj, *evals, threads, *mode)?);
            }
        }
    }
    // By thread count, the C kernel's figures last (a stable sort keeps the paths' order).
    figs.sort_by_key(|f| (f.path.starts_with("c-"), f.threads));
    let get = |p: &str, t: usize| {
        figs.iter()
            .find(|f| f.path == p && f.threads == t)
            .map(|f| f.evals_per_s)
    };
    let mut ratios = Vec::new();
    let mut ratio = |name: &str, num: Option<f64>, den: Option<f64>| {
        if let (Some(x), Some(y)) = (num, den) {
            ratios.push((name.to_string(), x / y));
        }
    };
    ratio(
        "exact / c-exact (1 thread)",
        get("exact", 1),
        get("c-exact", 1),
    );
    ratio(
        "batched / c-exact (1 thread)",
        get("batched", 1),
        get("c-exact", 1),
    );
    ratio(
        "batched / exact (1 thread)",
        get("batched", 1),
        get("exact", 1),
    );
    ratio(
        "auto-batched / auto (1 thread)",
        get("auto-batched", 1),
        get("auto", 1),
    );
    ratio("rk4 / c-rk4 (1 thread)", get("rk4", 1), get("c-rk4", 1));
    for (name, _, _, _, _) in &paths {
        ratio(
            &format!("{name} 2 threads / 1 thread"),
            get(name, 2),
            get(name, 1),
        );
    }
    ratio(
        "spectral / rough-time",
        get("spectral", 1),
        get("rough-time", 1),
    );
    match a.format {
        TableOrJson::Json => {
            let doc = serde_json::json!({
                "version": ridega::VERSION,
                "rounds": a.rounds,
                "lanes": batch::LANES,
                "isa": batch::Isa::best().name(),
                "figures": figs,
                "ratios": ratios.iter().map(|(k, v)| serde_json::json!({"ratio": k, "value": v})).collect::<Vec<_>>(),
            });
            emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))?;
        }
        TableOrJson::Table => {
            let mut s = format!(
                "best of {} interleaved rounds; batched paths step {} designs together with {}\n",
                a.rounds,
                batch::LANES,
                batch::Isa::best().name()
            );
            s.push_str(&format!(
                "{:<12} {:>7} {:>8} {:>12} {:>10} {:>14}  conditions\n",
                "path", "threads", "evals", "evals/s", "us/eval", "J_last"
            ));
            for f in &figs {
                s.push_str(&format!(
                    "{:<12} {:>7} {:>8} {:>12.1} {:>10.1} {:>14.9}  {}\n",
                    f.path,
                    f.threads,
                    f.evals,
                    f.evals_per_s,
                    f.us_per_eval,
                    f.j_last,
                    f.conditions
                ));
            }
            s.push('\n');
            for (k, v) in &ratios {
                s.push_str(&format!("{k:<34} {v:.3}\n"));
            }
            emit(&s)?;
        }
    }
    Ok(())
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
}

fn bench_ga(a: &BenchArgs) -> Result<()> {
    if a.generations < 1 {
        return Err(anyhow::Error::new(BadInput(format!(
            "--generations {}: at least 1",
            a.generations
        ))));
    }
    let cfg = ValidConfig::load(
        &a.config,
        &[
            format!("ga.max_generations={}", a.generations),
            "ga.window=0".into(),
        ],
    )?;
    let enc = cfg.encoding()?;
    let objective = Objective::new(&cfg)?;
    let problem = ridega::optimize::DesignProblem {
        objective: &objective,
        encoding: &enc,
    };
    let mut rows = Vec::new();
    for threads in [1usize, 2] {
        let timed = Timed {
            inner: &problem,
            nanos: std::sync::atomic::AtomicU64::new(0),
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let t0 = Instant::now();
        let out = pool.install(|| {
            ridega::search::ga::run(
                &timed,
                &enc,
                &cfg.ga.operators(),
                &cfg.ga.stop_rule(),
                cfg.seed,
                |_| {},
            )
        });
        let wall = t0.elapsed().as_secs_f64();
        let eval = timed.nanos.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9;
        let gens = out.history.len() - 1;
        rows.push(serde_json::json!({
            "threads": threads,
            "generations": gens,
            "evaluations": out.evaluations,
            "wall_seconds": wall,
            "generations_per_second": gens as f64 / wall,
            "evaluations_per_second": out.evaluations as f64 / wall,
            "evaluation_share": eval / (wall * threads as f64),
            "best": out.best.1,
        }));
    }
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
        ))?,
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
            emit(&s)?;
        }
    }
    Ok(())
}
