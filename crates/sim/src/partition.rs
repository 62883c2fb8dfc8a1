//! Partitioning the road vertices into parts (the paper's `W_1 … W_9`) with METIS.

use std::collections::VecDeque;

use crate::error::{Result, SimError};
use crate::road::RoadNetwork;

/// A partition of the road vertices and its quality.
#[derive(Debug, Clone)]
pub struct Partition {
    /// The part of each vertex, in `0..n_parts`.
    pub part: Vec<usize>,
    /// Number of parts.
    pub n_parts: usize,
    /// Vertices per part.
    pub sizes: Vec<usize>,
    /// Edges whose ends lie in different parts.
    pub edge_cut: usize,
    /// Largest part size divided by the mean part size (1 = perfectly balanced).
    pub imbalance: f64,
    /// Whether every part induces a connected subgraph.
    pub contiguous: bool,
}

/// METIS runs per partition (seeds `seed, seed + 1, …`).
const ATTEMPTS: u64 = 16;

/// METIS (through GKlib) keeps its random generator in one process-wide state, reseeded at the
/// start of each call: two calls at once draw from each other's stream, so a partition would
/// depend on what else runs in the process. Every call holds this lock.
static METIS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Partitions `road` into `n_parts` parts with METIS's multilevel k-way algorithm (contiguous parts
/// requested; the most balanced of several seeded runs), and measures edge cut, balance and
/// contiguity.
///
/// ## References
/// Karypis & Kumar (1998), "A fast and high quality multilevel scheme for partitioning irregular
/// graphs", SIAM J. Sci. Comput.
///
/// # Errors
/// [`SimError::Config`] naming `partition.n_parts` if it is 0 or exceeds the number of vertices;
/// [`SimError::Partition`] if METIS fails.
pub fn partition(road: &RoadNetwork, n_parts: usize, seed: u64) -> Result<Partition> {
    let n = road.n_vertices();
    if n_parts == 0 || n_parts > n {
        return Err(crate::error::config_err(
            "partition.n_parts",
            format!("{n_parts} parts for {n} road vertices: must be in 1..={n}"),
        ));
    }
    if n_parts == 1 {
        return Ok(measure(road, vec![0; n], 1));
    }
    let (xadj, adjncy) = csr(road);
    {
        // A panic elsewhere while holding the lock leaves METIS's state as good as any other.
        let _metis = METIS
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        // METIS is run from several seeds (each with a few internal cuts), and the most balanced
        // contiguous result kept (ties: smaller edge cut, then earlier seed): on small sparse
        // networks a single run can leave parts of 4 and 8 vertices where 5–7 are possible.
        let mut best: Option<Partition> = None;
        for attempt in 0..ATTEMPTS {
            let mut out = vec![0 as metis::Idx; n];
            let metis_seed = ((seed.wrapping_add(attempt)) % (i32::MAX as u64)) as metis::Idx;
            let graph = metis::Graph::new(1, n_parts as metis::Idx, &xadj, &adjncy)
                .map_err(|e| SimError::Partition {
                    reason: e.to_string(),
                })?
                .set_option(metis::option::Seed(metis_seed))
                .set_option(metis::option::NCuts(4))
                .set_option(metis::option::Contig(true));
            graph.part_kway(&mut out).map_err(|e| SimError::Partition {
                reason: e.to_string(),
            })?;
            let candidate = measure(road, out.iter().map(|&p| p as usize).collect(), n_parts);
            let key = |p: &Partition| {
                let max = p.sizes.iter().copied().max().unwrap_or(0);
                let min = p.sizes.iter().copied().min().unwrap_or(0);
                (!p.contiguous, max - min, max, p.edge_cut)
            };
            if best.as_ref().is_none_or(|b| key(&candidate) < key(b)) {
                best = Some(candidate);
            }
        }
        best.ok_or(SimError::Partition {
            reason: "no attempt ran".into(),
        })
    }
}

/// The adjacency in METIS's CSR form (neighbours sorted).
fn csr(road: &RoadNetwork) -> (Vec<metis::Idx>, Vec<metis::Idx>) {
    let mut xadj: Vec<metis::Idx> = Vec::with_capacity(road.n_vertices() + 1);
    let mut adjncy: Vec<metis::Idx> = Vec::new();
    xadj.push(0);
    for v in 0..road.n_vertices() {
        let mut nbrs: Vec<usize> = road.neighbours(v).iter().map(|&(w, _)| w).collect();
        nbrs.sort_unstable();
        adjncy.extend(nbrs.iter().map(|&w| w as metis::Idx));
        xadj.push(adjncy.len() as metis::Idx);
    }
    (xadj, adjncy)
}

/// Edge cut, balance and contiguity of a given assignment.
#[must_use]
pub fn measure(road: &RoadNetwork, part: Vec<usize>, n_parts: usize) -> Partition {
    let n = road.n_vertices();
    let mut sizes = vec![0; n_parts];
    for &p in &part {
        sizes[p] += 1;
    }
    let edge_cut = road
        .edges()
        .iter()
        .filter(|&&(a, b, _)| part[a] != part[b])
        .count();
    let mean = n as f64 / n_parts as f64;
    let imbalance = sizes.iter().copied().max().unwrap_or(0) as f64 / mean;
    // Contiguity: one BFS per part inside the part.
    let mut seen = vec![false; n];
    let mut components = vec![0usize; n_parts];
    for start in 0..n {
        if seen[start] {
            continue;
        }
        components[part[start]] += 1;
        seen[start] = true;
        let mut queue = VecDeque::from([start]);
        while let Some(v) = queue.pop_front() {
            for &(w, _) in road.neighbours(v) {
                if !seen[w] && part[w] == part[start] {
                    seen[w] = true;
                    queue.push_back(w);
                }
            }
        }
    }
    let contiguous = components.iter().all(|&c| c <= 1);
    Partition {
        part,
        n_parts,
        sizes,
        edge_cut,
        imbalance,
        contiguous,
    }
}
