//! The checkpoint of a run under way, for island runs (after every epoch) and single-population
//! runs (after a generation or a poll of the polish, at least once a second): written, read
//! back for `--resume`, and the message of an interrupted run.

use crate::error::bad;
use crate::output::run::CHECKPOINT;
use crate::output::{write_atomic, OutDir};
use crate::progress::Progress;
use anyhow::Result;
use ridega::search::checkpoint::MAX_FILE;
use std::io::Read;
use std::path::{Path, PathBuf};

/// The checkpoint of a run. A state is encoded at once (serially, at a boundary: after an
/// epoch's migration, after a generation), and the bytes are written (temp file, fsync,
/// rename) on a thread of their own while the run goes on, so the search does not wait for the
/// disk; a write is settled before the next one starts and before the run reports anything, so
/// the folder always holds the newest completed checkpoint the messages name. A failed write is
/// reported and tried again at the next boundary; the first written checkpoint (or the
/// results) keeps the result folder. Each checkpoint is named by a label of where the run
/// stands ("epoch 3", "generation 41").
pub struct Checkpoints<'a> {
    /// The checkpoint file.
    pub path: PathBuf,
    dir: &'a Path,
    /// What the next boundary is called in messages ("epoch", "generation").
    unit: &'static str,
    /// The label of the checkpoint in the folder (a resumed run starts with one).
    pub written: Option<String>,
    /// Whether the latest write failed.
    pub failed: bool,
    out: Option<&'a mut OutDir>,
    /// The write in flight: its label, whether the run had stopped, its thread.
    pending: Option<(String, bool, std::thread::JoinHandle<Result<()>>)>,
}

impl Drop for Checkpoints<'_> {
    /// A run that ends on an error still lets the write in flight finish (it is atomic either
    /// way: a temp file and a rename).
    fn drop(&mut self) {
        if let Some((_, _, writer)) = self.pending.take() {
            let _ = writer.join();
        }
    }
}

impl<'a> Checkpoints<'a> {
    /// The checkpoint of the run in `dir`; `written` names the checkpoint a resumed run starts
    /// from, `out` is the folder a new run keeps once its first checkpoint is written.
    pub fn new(
        dir: &'a Path,
        unit: &'static str,
        written: Option<String>,
        out: Option<&'a mut OutDir>,
    ) -> Checkpoints<'a> {
        Checkpoints {
            path: dir.join(CHECKPOINT),
            dir,
            unit,
            written,
            failed: false,
            out,
            pending: None,
        }
    }

    /// What `--resume` can do while the latest checkpoint is missing.
    fn resume_hint(&self) -> String {
        match &self.written {
            Some(k) => format!(
                "until then `ridega run --resume {}` continues from {k}",
                self.dir.display()
            ),
            None => format!(
                "until one is written, a stopped run cannot be continued with `ridega run --resume {}`",
                self.dir.display()
            ),
        }
    }

    /// Starts writing a checkpoint (after settling the previous write): `encoded` is the
    /// state's encoding, `label` where the run stands, `stopped` whether it has finished.
    pub fn write(
        &mut self,
        encoded: std::result::Result<Vec<u8>, String>,
        label: String,
        stopped: bool,
        progress: &Progress,
    ) {
        self.settle(progress);
        match encoded {
            Ok(bytes) => {
                let path = self.path.clone();
                let writer = std::thread::spawn(move || write_atomic(&path, &bytes));
                self.pending = Some((label, stopped, writer));
            }
            Err(e) => self.failure(label, stopped, anyhow::Error::msg(e), progress),
        }
    }

    /// Waits for the write in flight, if any, and takes its outcome.
    pub fn settle(&mut self, progress: &Progress) {
        let Some((label, stopped, writer)) = self.pending.take() else {
            return;
        };
        let written = writer
            .join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("the checkpoint writer panicked")));
        match written {
            Ok(()) => {
                if self.failed {
                    progress.eprintln(&format!(
                        "ridega: checkpoint {} written after {label}",
                        self.path.display(),
                    ));
                }
                tracing::debug!(%label, path = %self.path.display(), "checkpoint written");
                self.written = Some(label);
                self.failed = false;
                self.keep();
            }
            Err(e) => self.failure(label, stopped, e, progress),
        }
    }

    fn failure(&mut self, label: String, stopped: bool, e: anyhow::Error, progress: &Progress) {
        self.failed = true;
        let next = if stopped {
            "the run has finished, its results are written next".to_string()
        } else {
            format!("retrying after the next {}", self.unit)
        };
        progress.eprintln(&format!(
            "ridega: warning: cannot write the checkpoint after {label}: {e:#}; {next}; {}",
            self.resume_hint()
        ));
    }

    /// The run has started: keep its folder.
    pub fn keep(&mut self) {
        if let Some(o) = self.out.as_deref_mut() {
            o.keep();
        }
    }

    /// The error of a run whose results could not be written: a failed write keeps the
    /// checkpoint, which `--resume` finishes; a run with nothing to report (bad input: no
    /// design had a finite evaluation) could not be finished by a resume either, so its
    /// checkpoint is removed and the message says only why.
    pub fn results_failed(&mut self, e: anyhow::Error) -> anyhow::Error {
        if crate::error::exit_code(&e) == crate::error::Exit::BadInput {
            let _ = std::fs::remove_file(&self.path);
            return e;
        }
        match self.written {
            Some(_) => e.context(format!(
                "the results are not written; the checkpoint stays: `ridega run --resume {}` writes them",
                self.dir.display()
            )),
            None => e,
        }
    }

    /// The message of a run stopped by SIGINT/SIGTERM at `label`: which checkpoint the folder
    /// holds.
    pub fn interrupted_message(&self, label: &str) -> String {
        let d = self.dir.display();
        match &self.written {
            Some(k) if k == label => format!(
                "interrupted after {label}: checkpoint written; continue with `ridega run --resume {d}`"
            ),
            Some(k) => format!(
                "interrupted after {label}: its checkpoint could not be written; `ridega run --resume {d}` continues from {k}"
            ),
            None => format!(
                "interrupted after {label}: no checkpoint could be written, nothing to resume"
            ),
        }
    }
}

/// Reads the checkpoint of the run in `dir` for `--resume`. The file is opened without
/// blocking (a FIFO does not wait for a writer) and refused, naming it, unless it is a regular
/// file (after symlinks) of at most [`MAX_FILE`] bytes; only then is it read, and never more
/// than that.
pub fn read(dir: &Path) -> Result<Vec<u8>> {
    let ck = dir.join(CHECKPOINT);
    let refuse = |why: String| {
        bad(format!(
            "--resume {}: {}: {why}",
            dir.display(),
            ck.display()
        ))
    };
    let mut f = open_nonblocking(&ck).map_err(|e| refuse(format!("cannot open: {e}")))?;
    let meta = f
        .metadata()
        .map_err(|e| refuse(format!("cannot read: {e}")))?;
    let ft = meta.file_type();
    if !ft.is_file() {
        return Err(refuse(format!(
            "not a regular file ({}){}",
            kind(&ft),
            if ck.is_symlink() {
                ", through a symlink"
            } else {
                ""
            }
        )));
    }
    if meta.len() > MAX_FILE {
        return Err(refuse(format!(
            "{} bytes, a checkpoint has at most {MAX_FILE}",
            meta.len()
        )));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    (&mut f)
        .take(MAX_FILE + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| refuse(format!("cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_FILE {
        return Err(refuse(format!("more than {MAX_FILE} bytes")));
    }
    Ok(bytes)
}

#[cfg(target_os = "linux")]
fn open_nonblocking(p: &Path) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(nix::libc::O_NONBLOCK)
        .open(p)
}

#[cfg(not(target_os = "linux"))]
fn open_nonblocking(p: &Path) -> std::io::Result<std::fs::File> {
    std::fs::File::open(p)
}

/// What a file that is not a regular file is, in words.
fn kind(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}
