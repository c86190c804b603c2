//! `ridega clean`: removes what dead ridega runs left in shared memory (`/dev/shm`) and in
//! iceoryx2's folder (`/tmp/iceoryx2/`), and says what it removed. A run is dead when no process
//! holds its claim and none of its iceoryx2 nodes is alive ([`ridega::fabric::claim::RunClaim`]); a live
//! run's files are never touched. Every island run with workers does the same before it starts.
//! It also removes the scratch folders (`<tmp>/ridega-worker-*`) that workers killed while they
//! loaded left behind; a live worker's is locked and never touched ([`ridega::fabric::scratch`]).

use crate::args::TableOrJson;
use crate::output::emit;
use anyhow::Result;
use clap::Args;
use serde_json::json;

/// `ridega clean`.
#[derive(Debug, Args)]
pub struct CleanArgs {
    /// Output format.
    #[arg(long, value_enum, default_value_t = TableOrJson::Table)]
    pub format: TableOrJson,
}

/// Runs `clean`.
pub fn clean(a: &CleanArgs) -> Result<()> {
    let cleaned = ridega::fabric::claim::clean_dead_runs();
    let folders = ridega::fabric::scratch::clean_dead();
    let files: usize = cleaned.iter().map(|c| c.files.len()).sum();
    match a.format {
        TableOrJson::Json => emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&json!({
                "runs": cleaned.iter().map(|c| json!({
                    "run_id": format!("{:016x}", c.id),
                    "files": c.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
                })).collect::<Vec<_>>(),
                "files_removed": files,
                "worker_folders": folders.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            }))?
        )),
        TableOrJson::Table => {
            let mut s = String::new();
            for c in &cleaned {
                s.push_str(&format!("run {:016x}: {} files\n", c.id, c.files.len()));
            }
            s.push_str(&format!(
                "removed {files} files of {} dead run(s)\n",
                cleaned.len()
            ));
            for f in &folders {
                s.push_str(&format!(
                    "removed {}: a dead worker's folder\n",
                    f.display()
                ));
            }
            emit(&s)
        }
    }
}
