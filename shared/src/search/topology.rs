//! Topologies and migration policies of the island model (`islands.topology`,
//! `islands.emigrants`, `islands.replacement`).

use serde::{Deserialize, Serialize};

/// A named topology.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TopologyName {
    /// Island i sends to island i + 1 (mod N).
    Ring,
    /// Every island sends to every other.
    Full,
    /// Island 0 is the hub: it sends to every island and every island sends to it.
    Star,
}

/// `islands.topology`: a name, or an explicit list of directed edges `[[from, to], ...]`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Topology {
    /// `ring`, `full` or `star`.
    Named(TopologyName),
    /// Directed edges.
    Edges(Vec<[usize; 2]>),
}

impl Topology {
    /// The directed edges for `n` islands, sorted by (to, from).
    pub fn edges(&self, n: usize) -> Vec<(usize, usize)> {
        let mut e: Vec<(usize, usize)> = match self {
            Topology::Named(TopologyName::Ring) => {
                if n < 2 {
                    Vec::new()
                } else {
                    (0..n).map(|i| (i, (i + 1) % n)).collect()
                }
            }
            Topology::Named(TopologyName::Full) => (0..n)
                .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
                .collect(),
            Topology::Named(TopologyName::Star) => (1..n).flat_map(|i| [(0, i), (i, 0)]).collect(),
            Topology::Edges(v) => v.iter().map(|[a, b]| (*a, *b)).collect(),
        };
        e.sort_by_key(|&(from, to)| (to, from));
        e.dedup();
        e
    }
}

/// How emigrants are chosen (`islands.emigrants`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Emigrants {
    /// The best `migrants` of the island (ties by index). Default.
    #[default]
    Best,
    /// `migrants` distinct individuals drawn uniformly (seeded).
    Random,
}

/// What an immigrant replaces (`islands.replacement`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Replacement {
    /// The worst individual.
    Worst,
    /// The worst individual, only if the immigrant is better. Default.
    #[default]
    WorstIfBetter,
    /// A uniformly drawn individual (seeded).
    Random,
}
