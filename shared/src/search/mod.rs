//! Layer 2, the search: the binary encoding, the GA's operators and loop, differential evolution
//! and CMA-ES on the same chromosome grid, the comparison of evaluated designs (penalty or Deb's
//! feasibility rules), the pattern-search polish, a single population's run as a resumable
//! state, the island model's epochs, topologies and migration, and the checkpoint of a run's
//! state. It knows designs only as chromosomes and numbers through the [`ga::Problem`] trait: no
//! physics, no files, no IPC.

pub mod checkpoint;
pub mod cmaes;
pub mod de;
pub mod ga;
pub mod islands;
pub mod polish;
pub mod score;
pub mod single;
pub mod topology;
