//! Layer 2, the search. It knows designs only as chromosomes and numbers through the
//! [`problem::Problem`] trait: no physics, no files, no IPC. Modules, bottom up (each imports
//! only modules above it in this list):
//!
//! - [`score`]: how evaluated designs compare (penalty or Deb's feasibility rules);
//! - [`params`]: the settings every algorithm shares and the error of a setting out of range;
//! - [`encoding`]: the binary chromosome on every variable's grid;
//! - [`population`]: the plain data every algorithm evolves (a checkpoint's and a message's
//!   byte format) and its statistics;
//! - [`problem`]: what is minimised, and the cached, batched, parallel evaluation of designs;
//! - [`stop`]: why a search stops and the stop rules over its statistics;
//! - [`strategy`]: the [`strategy::Strategy`] trait an algorithm implements (breed, accept,
//!   migrate, its state), and how a new one fits;
//! - [`ga`], [`de`], [`cmaes`]: the binary GA, differential evolution and CMA-ES, each its own
//!   parameter struct implementing the trait;
//! - [`operators`]: one population's settings and the one place that picks its strategy;
//! - [`run`]: a generation under the operators (breed serially, evaluate in parallel) and
//!   whether the run stops (with the algorithm's own convergence test);
//! - [`polish`]: the pattern-search polish of the best design;
//! - [`single`]: a single population's run as a resumable state;
//! - [`topology`], [`islands`]: the island model's epochs, topologies and migration;
//! - [`checkpoint`]: the checkpoint file of a run's state.

pub mod checkpoint;
pub mod cmaes;
pub mod de;
pub mod encoding;
pub mod ga;
pub mod islands;
pub mod operators;
pub mod params;
pub mod polish;
pub mod population;
pub mod problem;
pub mod run;
pub mod score;
pub mod single;
pub mod stop;
pub mod strategy;
pub mod topology;
