//! Shortest paths: Dijkstra with predecessors and trees from a set of sources.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Shortest-path trees from a set of source vertices (all vertices for [`RoadNetwork::all_pairs`](crate::RoadNetwork::all_pairs)).
/// Queries between two non-sources run a Dijkstra on the spot.
#[derive(Debug, Clone)]
pub struct ShortestPaths {
    n: usize,
    /// Row of each vertex among the sources, `u32::MAX` if it is not one.
    row_of: Vec<u32>,
    dist: Vec<f64>,
    pred: Vec<u32>,
    adjacency: Vec<Vec<(usize, f64)>>,
}

impl ShortestPaths {
    /// One Dijkstra per source over the network's `adjacency`, in parallel:
    /// `O(|sources| (E + V) log V)` time, `O(|sources| · V)` memory.
    pub(super) fn from_adjacency(adjacency: &[Vec<(usize, f64)>], sources: &[usize]) -> Self {
        use rayon::prelude::*;
        let n = adjacency.len();
        let mut unique: Vec<usize> = sources.to_vec();
        unique.sort_unstable();
        unique.dedup();
        let mut row_of = vec![u32::MAX; n];
        for (row, &s) in unique.iter().enumerate() {
            row_of[s] = row as u32;
        }
        let rows: Vec<(Vec<f64>, Vec<usize>)> = unique
            .par_iter()
            .map(|&s| dijkstra_on(adjacency, s))
            .collect();
        let mut dist = Vec::with_capacity(unique.len() * n);
        let mut pred = Vec::with_capacity(unique.len() * n);
        for (d, p) in rows {
            dist.extend(d);
            pred.extend(p.into_iter().map(|v| u32::try_from(v).unwrap_or(u32::MAX)));
        }
        Self {
            n,
            row_of,
            dist,
            pred,
            adjacency: adjacency.to_vec(),
        }
    }

    fn row(&self, v: usize) -> Option<usize> {
        let r = self.row_of[v];
        (r != u32::MAX).then_some(r as usize)
    }

    /// Shortest-path distance (metres).
    #[must_use]
    pub fn dist(&self, a: usize, b: usize) -> f64 {
        match (self.row(a), self.row(b)) {
            (Some(r), _) => self.dist[r * self.n + b],
            (None, Some(r)) => self.dist[r * self.n + a],
            (None, None) => dijkstra_on(&self.adjacency, a).0[b],
        }
    }

    /// The length of the road between neighbours `a` and `b` (the shortest of their edges, which
    /// is their shortest path), looked up in `a`'s adjacency list; for non-neighbours,
    /// [`ShortestPaths::dist`]. Walking a path edge by edge costs a few comparisons per edge, not
    /// a shortest-path search.
    #[must_use]
    pub fn step(&self, a: usize, b: usize) -> f64 {
        self.adjacency[a]
            .iter()
            .filter(|&&(w, _)| w == b)
            .map(|&(_, len)| len)
            .reduce(f64::min)
            .unwrap_or_else(|| self.dist(a, b))
    }

    /// The vertices of a shortest path from `a` to `b`, both included.
    #[must_use]
    pub fn path(&self, a: usize, b: usize) -> Vec<usize> {
        // Walk a predecessor tree from the far end back to its root.
        let walk = |pred: &dyn Fn(usize) -> usize, root: usize, from: usize| {
            let mut out = vec![from];
            let mut v = from;
            while v != root {
                v = pred(v);
                if v == usize::MAX {
                    break;
                }
                out.push(v);
            }
            out
        };
        match (self.row(a), self.row(b)) {
            (Some(r), _) => {
                let base = r * self.n;
                let mut p = walk(&|v| self.pred_at(base + v), a, b);
                p.reverse();
                p
            }
            (None, Some(r)) => {
                let base = r * self.n;
                walk(&|v| self.pred_at(base + v), b, a)
            }
            (None, None) => {
                let (_, pred) = dijkstra_on(&self.adjacency, a);
                let mut p = walk(&|v| pred[v], a, b);
                p.reverse();
                p
            }
        }
    }

    fn pred_at(&self, k: usize) -> usize {
        let p = self.pred[k];
        if p == u32::MAX {
            usize::MAX
        } else {
            p as usize
        }
    }
}

pub(super) fn dijkstra_on(
    adjacency: &[Vec<(usize, f64)>],
    source: usize,
) -> (Vec<f64>, Vec<usize>) {
    let n = adjacency.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut pred = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    dist[source] = 0.0;
    heap.push(Entry(0.0, source));
    while let Some(Entry(d, v)) = heap.pop() {
        if d > dist[v] {
            continue;
        }
        for &(w, len) in &adjacency[v] {
            let nd = d + len;
            if nd < dist[w] || (nd == dist[w] && v < pred[w]) {
                if nd < dist[w] {
                    heap.push(Entry(nd, w));
                }
                dist[w] = nd;
                pred[w] = v;
            }
        }
    }
    (dist, pred)
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry(f64, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on distance, then on vertex.
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}
