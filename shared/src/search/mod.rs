//! Layer 2, the search: the binary encoding, the GA's operators and loop, the island model's
//! epochs, topologies and migration, and the checkpoint of a run's state. It knows designs only
//! as chromosomes and numbers through the [`ga::Problem`] trait: no physics, no files, no IPC.

pub mod checkpoint;
pub mod ga;
pub mod islands;
pub mod topology;
