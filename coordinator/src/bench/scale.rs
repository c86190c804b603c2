//! `ridega bench scale`: islands 1..32 on 1 and 2 workers at a fixed evaluation budget:
//! throughput and parallel efficiency.

use super::measure::{bounded, pool_run};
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
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

impl ScaleArgs {
    /// The sizes, before any work.
    pub fn check(&self) -> Result<()> {
        bounded("--budget", self.budget, 1, 1_000_000_000)
    }
}

/// `bench scale`: islands 1, 2, 4, 8, 16, 32 on 1 and 2 workers at one evaluation budget.
pub fn scale(a: &ScaleArgs) -> Result<()> {
    a.check()?;
    let base = ValidConfig::load(&a.islands_config, &[])?;
    let total_pop = base.ga.population.max(32);
    let mut rows = Vec::new();
    for islands in [1usize, 2, 4, 8, 16, 32] {
        let pop = (total_pop / islands).max(4);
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
            let r = pool_run(&base, &sets, (islands * 10 + workers) as u64)?;
            per_w.push((workers, r.evaluations as f64 / r.wall, r));
        }
        let one = per_w.iter().find(|(w, _, _)| *w == 1).map(|(_, e, _)| *e);
        for (workers, eps, r) in per_w {
            let eff = one.map(|o| eps / (o * workers as f64));
            rows.push(serde_json::json!({"islands": islands, "population_per_island": pop, "workers": workers,
                "evaluations": r.evaluations, "wall_seconds": r.wall, "evaluations_per_second": eps, "parallel_efficiency": eff}));
        }
    }
    let conditions = format!(
        "{}: budget {} evaluations per configuration, {} individuals in all, {} threads per process",
        a.islands_config.display(),
        a.budget,
        total_pop,
        rayon::current_num_threads()
    );
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(
                &serde_json::json!({"conditions": conditions, "rows": rows})
            )?
        )),
        TableOrJson::Table => {
            let mut s = format!(
                "{conditions}\nislands  pop  workers  evaluations  wall s  evals/s  efficiency\n"
            );
            for r in &rows {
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
            emit(&s)
        }
    }
}
