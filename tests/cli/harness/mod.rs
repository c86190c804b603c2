//! The test harness of the `cli` tests: every test file builds its commands, folders, run ids
//! and child processes here, so that each runs hermetically and none leaves anything behind.
//!
//! - [`command`]: [`ridega`] (and [`ridega_faulty`], [`hermetic`] for other programs) makes a
//!   command with a cleared environment (only `PATH`: no `RIDEGA_*`, `HOME`, `TMPDIR`,
//!   `RAYON_NUM_THREADS` of the caller's) run from the repository root; [`with_faults`] turns a
//!   command that sets a `RIDEGA_FAULT_*` variable into one of `ridega-faulty`, where the fault
//!   hooks are armed; [`island_cmd`] is the paper-islands run the island tests start from;
//!   [`run`], [`run_ok`], [`run_json`] and [`paper_json`] run a command in one call.
//! - [`dir`]: [`temp_dir`] is a test's own folder (removed at the end, kept when the test
//!   fails); [`read`], [`read_json`], [`write_file`], [`dir_entries`].
//! - [`run_id`]: [`run_id()`] gives every run that starts workers its own `RIDEGA_RUN_ID`, hence
//!   its own iceoryx2 namespace ([`RunId::set`], [`RunId::prefix`], [`RunId::shm_files`]).
//! - [`process`]: [`Proc`] is the one guard of a child process: both pipes read while it runs
//!   (a chatty process cannot pass for a hang), a patience ([`PATIENCE`]) after which a wait
//!   kills it and fails, killed and reaped on drop; [`output_within`] runs a command under it.
//!   Where a test needs a pipe of its own (a closed stdout), it spawns the child itself.
//! - `zenoh` (feature `zenoh`): the Zenoh coordinator and worker launcher, external runs, the
//!   long case `LONG` that workers are killed, frozen or added in.
//! - [`fixtures`]: the shared settings ([`SMALL`], [`COARSE`], [`MIXED`]), the paper
//!   config's text, an island run's files ([`island_files`]).
//! - [`assert`](mod@assert): [`assert_bad_input`] (exit 2, one line naming what is wrong),
//!   [`assert_exit`] (an exit code and a message naming each of a few words),
//!   [`assert_success`], [`assert_same_files`], [`assert_no_shm`], [`f`] and [`count`].
//!
//! Every run that starts workers must take a run id ([`RunId::set`]); a command that sets a
//! `RIDEGA_FAULT_*` variable must go through [`with_faults`]; every child a test waits for is a
//! [`Proc`], never a bare `Child`.
//!
//! A test file imports what it uses: `use crate::harness::{ridega, stderr, temp_dir};`.
//!
//! ## Quick and slow tests
//!
//! Every test that takes more than about 5 s on a 2-core machine is named `slow_...`, so the
//! suite splits in two:
//!
//! ```text
//! cargo test --release --workspace -- --skip slow_   # the quick run (a few minutes)
//! cargo test --release --workspace -- slow_          # the rest
//! ```
//!
//! A new test that runs long (a study, a run of hundreds of generations, a race tried several
//! times, a process killed mid-run) takes the prefix too.

pub mod assert;
pub mod command;
pub mod dir;
pub mod fixtures;
pub mod process;
pub mod run_id;
#[cfg(feature = "zenoh")]
pub mod zenoh;

pub use assert::{
    assert_bad_input, assert_exit, assert_no_shm, assert_same_files, assert_success, count, f,
};
pub use command::{
    faulty_exe, generate_args, hermetic, island_cmd, paper_json, path, ridega, ridega_faulty, root,
    run, run_json, run_ok, simulate_json, simulate_json_with, simulate_trace, stderr, stdout, uid,
    with_faults, worker_exe, PAPER, PAPER_ISLANDS, ROUGH_ROAD, SMOKE,
};
pub use dir::{dir_entries, read, read_json, temp_dir, write_file, TestDir};
pub use fixtures::{
    island_files, paper_text, paper_with_line, COARSE, FRF_COLUMNS, ISLAND_FILES, MIXED, SMALL,
    TWO_ISLANDS,
};
pub use process::{output_within, Proc};
pub use run_id::{run_id, RunId};
