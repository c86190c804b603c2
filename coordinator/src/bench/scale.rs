//! `ridega bench scale`: islands 1..32 on 1 and 2 workers at a fixed evaluation budget:
//! throughput and parallel efficiency.
//!
//! `--transport zenoh` measures the same table over Zenoh (a build with `--features zenoh`);
//! `--transport both` measures every configuration on both transports in one run, the order
//! alternated from one configuration to the next, with the ratio zenoh / iceoryx2, and then
//! compares the two on the islands config as given at islands.interval = 10 on 2 workers:
//! `--repeat` runs of `--compare-budget` evaluations per transport in ABBA order, medians.

use super::measure::{alternated, bounded, median, pool_run, pool_run_on, Kind, TransportArg};
use crate::args::load_config;
use crate::args::TableOrJson;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use ridega::config::ValidConfig;
use std::path::PathBuf;

/// `ridega bench scale`.
#[derive(Debug, Clone, Args)]
pub struct ScaleArgs {
    /// The island config (its GA settings; the island counts and workers are set here).
    #[arg(
        long,
        default_value = "configs/paper-islands.toml",
        value_name = "FILE"
    )]
    pub islands_config: PathBuf,
    /// Evaluation budget per configuration.
    #[arg(long, default_value_t = 4000, value_name = "N")]
    pub budget: u64,
    /// The transport measured: iceoryx2, zenoh (a build with `--features zenoh`), or both side
    /// by side in one run, measured alternately, with their ratio.
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// With `--transport both`: runs per transport of the comparison at interval 10 (ABBA
    /// order; the figures are the medians).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub repeat: usize,
    /// With `--transport both`: evaluation budget of each run of the comparison at interval 10.
    #[arg(long, default_value_t = 40_000, value_name = "N")]
    pub compare_budget: u64,
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl ScaleArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        self.transport.check()?;
        bounded("--budget", self.budget, 1, 1_000_000_000)?;
        bounded("--repeat", self.repeat as u64, 1, 1000)?;
        bounded("--compare-budget", self.compare_budget, 1, 1_000_000_000)
    }
}

/// `bench scale`: islands 1, 2, 4, 8, 16, 32 on 1 and 2 workers at one evaluation budget.
pub fn scale(a: &ScaleArgs) -> Result<()> {
    a.check()?;
    let base = load_config("--islands-config", &a.islands_config, &[])?;
    let kinds = a.transport.kinds();
    let total_pop = base.ga().population.max(32);
    let (rows, ratios) = measure(a, &base, &kinds, total_pop)?;
    let conditions = conditions(a, &kinds, total_pop);
    let compare = if kinds.len() > 1 {
        Some(compare(a, &base, &kinds)?)
    } else {
        None
    };
    match a.format {
        TableOrJson::Json => {
            let mut doc = serde_json::json!({"conditions": conditions, "rows": rows});
            if a.transport != TransportArg::Iceoryx2 {
                doc["transport"] =
                    serde_json::to_value(kinds.iter().map(|k| k.name()).collect::<Vec<_>>())?;
            }
            if kinds.len() > 1 {
                doc["zenoh_over_iceoryx2"] = ratios.into();
            }
            if let Some(c) = &compare {
                doc["interval_10"] = c.json();
            }
            emit(&format!("{}\n", serde_json::to_string_pretty(&doc)?))
        }
        TableOrJson::Table if a.transport == TransportArg::Iceoryx2 => {
            emit(&table_one(&conditions, &rows))
        }
        TableOrJson::Table => emit(&table_both(&conditions, &rows, &ratios, compare.as_ref())),
    }
}

/// Runs every configuration of the table: its rows and, with two transports, the ratios
/// zenoh / iceoryx2, as JSON objects.
fn measure(
    a: &ScaleArgs,
    base: &ValidConfig,
    kinds: &[Kind],
    total_pop: usize,
) -> Result<(Vec<serde_json::Value>, Vec<serde_json::Value>)> {
    let mut rows = Vec::new();
    let mut ratios = Vec::new();
    let mut configuration = 0usize;
    for islands in [1usize, 2, 4, 8, 16, 32] {
        let pop = (total_pop / islands).max(4);
        // (workers, transport, evals/s, run)
        let mut per_w = Vec::new();
        for workers in [1usize, 2] {
            if workers > islands {
                continue;
            }
            let sets = vec![
                format!("islands.count={islands}"),
                format!("islands.workers={workers}"),
                format!("ga.population={pop}"),
                format!("ga.max_evaluations={}", a.budget),
                "ga.max_generations=100000".to_string(),
                format!("islands.migrants={}", (pop / 10).clamp(1, 2)),
            ];
            let tag = (islands * 10 + workers) as u64;
            let mut here = Vec::new();
            for j in alternated(kinds.len(), configuration + 1)
                .into_iter()
                .skip(configuration * kinds.len())
            {
                let kind = kinds[j];
                let r = match kind {
                    Kind::Iceoryx2 => pool_run(base, &sets, tag)?,
                    Kind::Zenoh => pool_run_on(kind, base, &sets, tag | 0x1000)?,
                };
                here.push((workers, kind, r.evaluations as f64 / r.wall, r));
            }
            configuration += 1;
            here.sort_by_key(|(_, k, _, _)| kinds.iter().position(|x| x == k));
            if let [(_, _, i, _), (_, _, z, _)] = here.as_slice() {
                ratios.push(serde_json::json!({"islands": islands, "workers": workers, "zenoh_over_iceoryx2": z / i}));
            }
            per_w.extend(here);
        }
        for (workers, kind, eps, r) in &per_w {
            let one = per_w
                .iter()
                .find(|(w, k, _, _)| *w == 1 && k == kind)
                .map(|(_, _, e, _)| *e);
            let eff = one.map(|o| eps / (o * *workers as f64));
            rows.push(serde_json::json!({"islands": islands, "population_per_island": pop, "workers": workers,
                "evaluations": r.evaluations, "wall_seconds": r.wall, "evaluations_per_second": eps, "parallel_efficiency": eff,
                "transport": kind.name(), "worker_start_seconds": r.started}));
        }
    }
    Ok((rows, ratios))
}

/// The conditions line of the table.
fn conditions(a: &ScaleArgs, kinds: &[Kind], total_pop: usize) -> String {
    let mut conditions = format!(
        "{}: budget {} evaluations per configuration, {} individuals in all, {} threads per process",
        a.islands_config.display(),
        a.budget,
        total_pop,
        rayon::current_num_threads()
    );
    if a.transport != TransportArg::Iceoryx2 {
        conditions.push_str(&format!(
            "; transport {}",
            kinds
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(" and ")
        ));
        if kinds.len() > 1 {
            conditions.push_str(", the order alternated from one configuration to the next");
        }
        conditions.push_str("; evals/s over the whole run, worker start included");
    }
    conditions
}

/// The table of one transport.
fn table_one(conditions: &str, rows: &[serde_json::Value]) -> String {
    let mut s =
        format!("{conditions}\nislands  pop  workers  evaluations  wall s  evals/s  efficiency\n");
    for r in rows {
        let int = |k: &str| r[k].as_u64().unwrap_or(0);
        s.push_str(&format!(
            "{:>7}  {:>3}  {:>7}  {:>11}  {:>6.2}  {:>7.0}  {}\n",
            int("islands"),
            int("population_per_island"),
            int("workers"),
            int("evaluations"),
            r["wall_seconds"].as_f64().unwrap_or(f64::NAN),
            r["evaluations_per_second"].as_f64().unwrap_or(f64::NAN),
            r["parallel_efficiency"]
                .as_f64()
                .map(|e| format!("{e:.2}"))
                .unwrap_or_else(|| "-".into())
        ));
    }
    s
}

/// The table of both transports, with their ratio and the comparison at interval 10.
fn table_both(
    conditions: &str,
    rows: &[serde_json::Value],
    ratios: &[serde_json::Value],
    compare: Option<&Compare>,
) -> String {
    let mut s = format!(
    "{conditions}\nislands  pop  workers  transport  evaluations  wall s  start s  evals/s  efficiency  zenoh/iceoryx2\n"
);
    for r in rows {
        let int = |k: &str| r[k].as_u64().unwrap_or(0);
        let ratio = ratios
            .iter()
            .find(|x| {
                r["transport"] == "zenoh"
                    && x["islands"] == r["islands"]
                    && x["workers"] == r["workers"]
            })
            .and_then(|x| x["zenoh_over_iceoryx2"].as_f64())
            .map(|x| format!("{x:.2}"))
            .unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "{:>7}  {:>3}  {:>7}  {:>9}  {:>11}  {:>6.2}  {:>7.3}  {:>7.0}  {:>10}  {:>14}\n",
            int("islands"),
            int("population_per_island"),
            int("workers"),
            r["transport"].as_str().unwrap_or(""),
            int("evaluations"),
            r["wall_seconds"].as_f64().unwrap_or(f64::NAN),
            r["worker_start_seconds"].as_f64().unwrap_or(f64::NAN),
            r["evaluations_per_second"].as_f64().unwrap_or(f64::NAN),
            r["parallel_efficiency"]
                .as_f64()
                .map(|e| format!("{e:.2}"))
                .unwrap_or_else(|| "-".into()),
            ratio
        ));
    }
    if let Some(c) = compare {
        s.push_str(&c.table());
    }
    s
}

/// The runs of one transport in the comparison at interval 10, one entry per run.
struct Runs {
    kind: Kind,
    /// Evaluations per second over the whole run (worker start and shutdown included).
    whole: Vec<f64>,
    /// Evaluations per second of the search alone (from the last hello to the last result).
    search: Vec<f64>,
    /// Seconds until every worker had said hello.
    start: Vec<f64>,
    evaluations: Vec<u64>,
}

impl Runs {
    fn medians(&self) -> (f64, f64, f64) {
        (
            median(&self.whole),
            median(&self.search),
            median(&self.start),
        )
    }
}

/// The comparison of two transports on the islands config as given at interval 10.
struct Compare {
    conditions: String,
    per: Vec<Runs>,
}

impl Compare {
    /// zenoh / iceoryx2 of the medians: over the whole run, for the search alone.
    fn ratios(&self) -> (f64, f64) {
        let (iw, is, _) = self.per[0].medians();
        let (zw, zs, _) = self.per[1].medians();
        (zw / iw, zs / is)
    }

    fn same_search(&self) -> bool {
        self.per.iter().all(|r| {
            r.evaluations
                .iter()
                .all(|e| *e == self.per[0].evaluations[0])
        })
    }

    fn json(&self) -> serde_json::Value {
        let mut per = serde_json::Map::new();
        for r in &self.per {
            let (w, s, st) = r.medians();
            per.insert(
                r.kind.name().to_string(),
                serde_json::json!({"evaluations_per_second": w, "search_evaluations_per_second": s, "worker_start_seconds": st,
                    "runs": {"evaluations_per_second": r.whole, "search_evaluations_per_second": r.search, "worker_start_seconds": r.start, "evaluations": r.evaluations}}),
            );
        }
        let (whole, search) = self.ratios();
        serde_json::json!({"conditions": self.conditions, "transports": per, "same_search": self.same_search(),
            "zenoh_over_iceoryx2": {"evaluations_per_second": whole, "search_evaluations_per_second": search}})
    }

    fn table(&self) -> String {
        let mut s = format!(
            "at interval 10: {}\ntransport  evals/s (whole run)  evals/s (search)  worker start s  evals/s of each run (whole)\n",
            self.conditions
        );
        for r in &self.per {
            let (w, se, st) = r.medians();
            let each: Vec<String> = r.whole.iter().map(|v| format!("{v:.0}")).collect();
            s.push_str(&format!(
                "{:>9}  {:>19.0}  {:>16.0}  {:>14.3}  {}\n",
                r.kind.name(),
                w,
                se,
                st,
                each.join(" ")
            ));
        }
        let (whole, search) = self.ratios();
        s.push_str(&format!(
            "zenoh / iceoryx2 at interval 10: {whole:.3} over the whole run (worker start included), {search:.3} for the search alone{}\n",
            if self.same_search() { "" } else { " (NOT the same search: evaluations differ)" }
        ));
        s
    }
}

/// `--repeat` runs per transport of the islands config as given at islands.interval = 10 on
/// 2 workers (at most one per island), `--compare-budget` evaluations each, in ABBA order.
fn compare(a: &ScaleArgs, base: &ValidConfig, kinds: &[Kind]) -> Result<Compare> {
    let count = base.islands().map_or(1, |i| i.count);
    let workers = count.min(2);
    let sets = vec![
        "islands.interval=10".to_string(),
        format!("islands.workers={workers}"),
        format!("ga.max_evaluations={}", a.compare_budget),
        "ga.max_generations=100000".to_string(),
    ];
    let mut per: Vec<Runs> = kinds
        .iter()
        .map(|&kind| Runs {
            kind,
            whole: Vec::new(),
            search: Vec::new(),
            start: Vec::new(),
            evaluations: Vec::new(),
        })
        .collect();
    for (r, j) in alternated(kinds.len(), a.repeat).into_iter().enumerate() {
        let run = pool_run_on(kinds[j], base, &sets, 0x2000 + r as u64)?;
        let e = &mut per[j];
        e.whole.push(run.evaluations as f64 / run.wall);
        e.search.push(run.evaluations as f64 / run.searching);
        e.start.push(run.started);
        e.evaluations.push(run.evaluations);
    }
    let conditions = format!(
        "{} as given with islands.interval = 10, {count} islands of {} on {workers} workers, {} migrants, budget {} evaluations per run, {} run(s) per transport in ABBA order, medians; {} threads per process",
        a.islands_config.display(),
        base.ga().population,
        base.islands().map_or(0, |i| i.migrants),
        a.compare_budget,
        a.repeat,
        rayon::current_num_threads()
    );
    Ok(Compare { conditions, per })
}
