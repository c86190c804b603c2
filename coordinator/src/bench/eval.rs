//! `ridega bench eval`: evaluations per second of the objective per path (exact, batched, auto,
//! RK4, spectral, time-domain rough road) on 1 and 2 threads, next to the C reference kernel.
//! Every path (and each C kernel) is measured once per round, the rounds interleaved, and the
//! best round of each is reported, so that a burst of load from other tenants of the machine
//! skews no ratio.

use super::c_kernel::{CKernel, Missing};
use super::measure::{bounded, Figure};
use crate::args::TableOrJson;
use crate::error::bad;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use rayon::prelude::*;
use ridega::config::ValidConfig;
use ridega::objective::Objective;
use ridega::physics::batch;
use ridega::physics::model::Params;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `ridega bench eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// The bump config (the paper's case).
    #[arg(
        short = 'c',
        long,
        default_value = "configs/paper.toml",
        value_name = "FILE"
    )]
    pub config: PathBuf,
    /// The random-road config for the spectral path.
    #[arg(long, default_value = "configs/rough-road.toml", value_name = "FILE")]
    pub rough_config: PathBuf,
    /// Evaluations per time-domain measurement.
    #[arg(long, default_value_t = 2000, value_name = "N")]
    pub evals: usize,
    /// Rounds: every path (and the C kernels) is measured once per round, the rounds
    /// interleaved, and the best round of each is reported, so that a burst of load from other
    /// tenants of the machine skews no ratio.
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub rounds: usize,
    /// A second C kernel of your own with the reference kernel's command line (`EXE exact|rk4
    /// N`), built and run as a cross-check when given (rows c-limit-exact, c-limit-rk4). The
    /// rows c-exact and c-rk4, and every ratio against C, come from the reference kernel
    /// embedded in ridega (coordinator/bench/reference.c); without `cc` on PATH the C rows are
    /// skipped.
    #[arg(long, value_name = "FILE")]
    pub c_kernel: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

/// The most evaluations `bench eval` takes per path (its design sequence is kept in memory).
const BENCH_MAX_EVALS: u64 = 10_000_000;

impl EvalArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        if self.evals < 2 {
            return Err(bad(format!("--evals {}: at least 2", self.evals)));
        }
        if self.rounds == 0 {
            return Err(bad("--rounds 0: at least 1"));
        }
        bounded("--evals", self.evals as u64, 2, BENCH_MAX_EVALS)?;
        bounded("--rounds", self.rounds as u64, 1, 1000)
    }
}

/// The design sequence of the C kernels, so both sides evaluate the same designs.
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

/// One path of the table: a name, its conditions, the objective it evaluates, how many
/// designs, and how.
pub(crate) struct EvalPath {
    name: &'static str,
    pub(crate) conditions: String,
    objective: Objective,
    evals: usize,
    mode: Mode,
}

impl EvalPath {
    /// Evaluates `self.evals` designs on `threads` threads.
    pub(crate) fn measure(&self, threads: usize) -> Result<Figure> {
        let (obj, n, mode) = (&self.objective, self.evals, self.mode);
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
        // The work handed to a thread at a time: a batch, or as many designs evaluated one by
        // one (so that a 4 us spectral evaluation is not outweighed by the scheduling of its task).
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
            path: self.name.to_string(),
            conditions: self.conditions.clone(),
            threads,
            evals: n,
            rounds: 1,
            seconds,
            evals_per_s: n as f64 / seconds,
            us_per_eval: 1e6 * seconds / n as f64,
            j_last: values.last().copied().unwrap_or(f64::NAN),
        })
    }
}

fn load(path: &Path, sets: &[&str]) -> Result<Objective> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = ValidConfig::load(path, &sets)?;
    Ok(Objective::new(&cfg)?)
}

/// The seven ridega paths, in the table's order.
fn paths(a: &EvalArgs) -> Result<Vec<EvalPath>> {
    let n = a.evals;
    let linear = [
        "nonlinear.tyre_liftoff=false",
        "simulation.integrator=\"exact\"",
    ];
    let rk4 = [
        "nonlinear.tyre_liftoff=false",
        "simulation.integrator=\"rk4\"",
    ];
    let paper = format!("{}: 2 bumps, dt 1e-4 s, window 1 s", a.config.display());
    let rough = a.rough_config.display();
    let isa = batch::Isa::best().name();
    let lanes = batch::LANES;
    let path = |name, conditions, objective, evals, mode| EvalPath {
        name,
        conditions,
        objective,
        evals,
        mode,
    };
    Ok(vec![
        path(
            "exact",
            format!("{paper}, linear (lift-off off), one design at a time"),
            load(&a.config, &linear)?,
            n,
            Mode::Single,
        ),
        path(
            "batched",
            format!("{paper}, linear (lift-off off), {lanes} designs a batch, {isa}"),
            load(&a.config, &linear)?,
            n,
            Mode::Batched,
        ),
        path(
            "auto",
            format!("{paper}, tyre lift-off on (exact + RK4 episodes), one design at a time"),
            load(&a.config, &[])?,
            n,
            Mode::Single,
        ),
        path(
            "auto-batched",
            format!(
                "{paper}, tyre lift-off on (exact + RK4 episodes), {lanes} designs a batch, {isa}"
            ),
            load(&a.config, &[])?,
            n,
            Mode::Batched,
        ),
        path(
            "rk4",
            format!("{paper}, linear (lift-off off)"),
            load(&a.config, &rk4)?,
            n,
            Mode::Single,
        ),
        path(
            "spectral",
            format!("{rough}: class E, 100 km/h, spectral"),
            load(&a.rough_config, &[])?,
            n * 4,
            Mode::Single,
        ),
        path(
            "rough-time",
            format!("{rough}: the same scenario in the time domain, batched"),
            load(&a.rough_config, &["scenario.0.method=\"time\""])?,
            // Whole batches, an even number of them, so the 2-thread figure is balanced.
            (n / 50).max(1).div_ceil(2 * lanes) * 2 * lanes,
            Mode::Batched,
        ),
    ])
}

impl EvalPath {
    /// The same path on `evals` designs.
    pub(crate) fn with_evals(&self, evals: usize) -> EvalPath {
        EvalPath {
            name: self.name,
            conditions: self.conditions.clone(),
            objective: self.objective.clone(),
            evals,
            mode: self.mode,
        }
    }
}

/// The `auto-batched` path of `config` (the config as given, `evals` designs, batched as the
/// GA evaluates): what `bench ga` measures the search against.
pub(crate) fn auto_batched(config: &Path, evals: usize) -> Result<EvalPath> {
    Ok(EvalPath {
        name: "auto-batched",
        conditions: format!(
            "{}: the objective as configured, {} designs a batch, {}",
            config.display(),
            batch::LANES,
            batch::Isa::best().name()
        ),
        objective: load(config, &[])?,
        evals,
        mode: Mode::Batched,
    })
}

/// The C kernels that could be built: the embedded reference, then the cross-check. What is
/// missing is said on stderr in one line.
fn c_kernels(a: &EvalArgs) -> Result<(Option<CKernel>, Option<CKernel>)> {
    let note = |what: &str, m: Missing| match m {
        Missing::NoCompiler => {
            eprintln!("ridega: note: no C compiler `cc` on PATH; bench eval skips the C rows")
        }
        Missing::BuildFailed(e) => {
            eprintln!("ridega: note: cannot build {what}, its rows are skipped: {e}")
        }
    };
    let reference = match CKernel::reference()? {
        Ok(k) => Some(k),
        Err(m) => {
            note("the embedded C reference kernel", m);
            return Ok((None, None));
        }
    };
    let Some(file) = &a.c_kernel else {
        return Ok((reference, None));
    };
    let limit = match CKernel::cross_check(file)? {
        None => None,
        Some(Ok(k)) => Some(k),
        Some(Err(m)) => {
            note(&format!("--c-kernel {}", file.display()), m);
            None
        }
    };
    Ok((reference, limit))
}

/// Keeps the best figure of each path and thread count over the rounds.
fn keep_best(figs: &mut Vec<Figure>, f: Figure) {
    match figs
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
    }
}

/// Runs `bench eval`.
pub fn eval(a: &EvalArgs) -> Result<()> {
    a.check()?;
    let n = a.evals;
    let paths = paths(a)?;
    let (reference, limit) = c_kernels(a)?;
    let mut figs: Vec<Figure> = Vec::new();
    // A path's 1- and 2-thread figures are taken one after the other, so their ratio sees one
    // state of the machine.
    for _ in 0..a.rounds {
        for p in &paths {
            for threads in [1, 2] {
                // Each C figure is taken right before the ridega figure it is compared with,
                // so both see the same load on the machine.
                let scheme = match (p.name, threads) {
                    ("batched", 1) => Some("exact"),
                    ("rk4", 1) => Some("rk4"),
                    _ => None,
                };
                if let Some(scheme) = scheme {
                    for k in reference.iter().chain(&limit) {
                        keep_best(&mut figs, k.measure(scheme, n)?);
                    }
                }
                keep_best(&mut figs, p.measure(threads)?);
            }
        }
    }
    // By thread count, the C kernels' figures last (a stable sort keeps the paths' order).
    figs.sort_by_key(|f| (f.path.starts_with("c-"), f.threads));
    let ratios = ratios(&figs, &paths);
    let check = c_check(&figs, &paths[0].objective, n);
    match a.format {
        TableOrJson::Json => {
            let mut doc = serde_json::json!({
                "version": ridega::build::VERSION,
                "rounds": a.rounds,
                "lanes": batch::LANES,
                "isa": batch::Isa::best().name(),
                "figures": figs,
                "ratios": ratios.iter().map(|(k, v)| serde_json::json!({"ratio": k, "value": v})).collect::<Vec<_>>(),
            });
            if let (Some(c), Some(o)) = (&check, doc.as_object_mut()) {
                o.insert("c_check".into(), serde_json::to_value(c)?);
            }
            emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))
        }
        TableOrJson::Table => {
            let mut s = table(a.rounds, &figs, &ratios);
            if let Some(c) = &check {
                s.push_str(&format!(
                    "\nJ of the last design by the C kernels' rule (rectangle sums): ridega {:.9}, c-exact {:.9}, relative difference {:.1e}\n",
                    c.ridega_j_last, c.c_exact_j_last, c.relative_difference
                ));
            }
            emit(&s)
        }
    }
}

/// The check that the C reference kernel computes what ridega computes: the J of the last
/// design by the kernels' convention (J = sum over both bumps of sum |z3''| / sum |q''| on the
/// step grid, rectangle sums; ridega's objective uses the trapezoid, about 0.5% apart here),
/// from ridega's exact path, against `c-exact`'s J_last (printed with 9 digits).
#[derive(Debug, serde::Serialize)]
struct CCheck {
    ridega_j_last: f64,
    c_exact_j_last: f64,
    relative_difference: f64,
    conditions: &'static str,
}

fn c_check(figs: &[Figure], exact: &Objective, n: usize) -> Option<CCheck> {
    let c = figs.iter().find(|f| f.path == "c-exact")?.j_last;
    let p = design(&exact.config().params(), n - 1, n);
    let mut j = 0.0;
    for i in 0..exact.scenarios().len() {
        let (r, ex) = exact.response(i, &p)?;
        let seat = &r.seat_acc[r.lead..];
        let qdd = ex.qdd();
        let k = ex.steps().min(seat.len()).min(qdd.len());
        let sa: f64 = seat[..k].iter().map(|v| v.abs()).sum();
        let sq: f64 = qdd[..k].iter().map(|v| v.abs()).sum();
        j += sa / sq;
    }
    Some(CCheck {
        ridega_j_last: j,
        c_exact_j_last: c,
        relative_difference: (c - j) / j,
        conditions: "the last design, ridega's exact path with J by the C kernels' rule (rectangle sums of |z3''| / |q''| on the step grid, summed over the bumps); ridega's objective (j_last) uses the trapezoid rule",
    })
}

/// The ratios of the table: ridega against the embedded C reference, batched against one at a
/// time, 2 threads against 1, spectral against the time domain.
fn ratios(figs: &[Figure], paths: &[EvalPath]) -> Vec<(String, f64)> {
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
    for p in paths {
        ratio(
            &format!("{} 2 threads / 1 thread", p.name),
            get(p.name, 2),
            get(p.name, 1),
        );
    }
    ratio(
        "spectral / rough-time",
        get("spectral", 1),
        get("rough-time", 1),
    );
    ratios
}

fn table(rounds: usize, figs: &[Figure], ratios: &[(String, f64)]) -> String {
    let mut s = format!(
        "best of {} interleaved rounds; batched paths step {} designs together with {}\n",
        rounds,
        batch::LANES,
        batch::Isa::best().name()
    );
    s.push_str(&format!(
        "{:<13} {:>7} {:>8} {:>12} {:>10} {:>14}  conditions\n",
        "path", "threads", "evals", "evals/s", "us/eval", "J_last"
    ));
    for f in figs {
        s.push_str(&format!(
            "{:<13} {:>7} {:>8} {:>12.1} {:>10.1} {:>14.9}  {}\n",
            f.path, f.threads, f.evals, f.evals_per_s, f.us_per_eval, f.j_last, f.conditions
        ));
    }
    s.push('\n');
    for (k, v) in ratios {
        s.push_str(&format!("{k:<34} {v:.3}\n"));
    }
    s
}
