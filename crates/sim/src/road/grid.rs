//! The default synthetic network (from the authors' related code).

use std::collections::{BTreeMap, VecDeque};

use rand::Rng;
use rand::seq::SliceRandom;

use super::RoadNetwork;
use crate::error::Result;

impl RoadNetwork {
    /// The default synthetic network (from the authors' related code): a `size × size` grid with
    /// `spacing_m` between neighbours, with `removed` random non-depot nodes deleted one at a time
    /// as long as the rest stays connected. The depot is the node at (0, 0). Node ids are
    /// `row * size + column` of the full grid.
    ///
    /// # Errors
    /// [`SimError::Config`](crate::SimError::Config) if `size` or `spacing_m` lies outside its [`limits`](crate::config::limits), or `removed` nodes cannot
    /// be removed while keeping the grid connected.
    pub fn grid<R: Rng + ?Sized>(
        size: usize,
        spacing_m: f64,
        removed: usize,
        rng: &mut R,
    ) -> Result<Self> {
        let (lo, hi) = crate::config::limits::GRID_SIZE;
        if !(lo..=hi).contains(&size) {
            return Err(crate::error::config_err(
                "road.grid_size",
                format!("{size} must be a whole number in [{lo}, {hi}]"),
            ));
        }
        let (lo, hi) = crate::config::limits::SPACING_M;
        if !(lo..=hi).contains(&spacing_m) {
            return Err(crate::error::config_err(
                "road.spacing_m",
                format!("{spacing_m} must lie in [{lo}, {hi}]"),
            ));
        }
        let grid = Grid { size };
        let alive = grid.remove_nodes(removed, rng)?;
        let index: BTreeMap<usize, usize> = (0..size * size)
            .filter(|&v| alive[v])
            .enumerate()
            .map(|(i, v)| (v, i))
            .collect();
        let ids = index.keys().map(|&v| v as i64).collect();
        let xy = index
            .keys()
            .map(|&v| [(v % size) as f64 * spacing_m, (v / size) as f64 * spacing_m])
            .collect();
        let mut edges = Vec::new();
        for (&v, &i) in &index {
            for w in grid.neighbours(v) {
                if w > v
                    && let Some(&j) = index.get(&w)
                {
                    edges.push((i, j, spacing_m));
                }
            }
        }
        Self::new(ids, xy, edges, 0)
    }
}

/// A `size × size` grid, node `v` at row `v / size`, column `v % size`.
struct Grid {
    size: usize,
}

impl Grid {
    /// The nodes left and right of `v`, above and below it.
    fn neighbours(&self, v: usize) -> Vec<usize> {
        let size = self.size;
        let (r, c) = (v / size, v % size);
        let mut out = Vec::with_capacity(4);
        if r > 0 {
            out.push(v - size);
        }
        if r + 1 < size {
            out.push(v + size);
        }
        if c > 0 {
            out.push(v - 1);
        }
        if c + 1 < size {
            out.push(v + 1);
        }
        out
    }

    /// Whether the `alive` nodes form one connected grid (a search from node 0).
    fn connected(&self, alive: &[bool]) -> bool {
        let total = self.size * self.size;
        let start = 0;
        let mut seen = vec![false; total];
        let mut queue = VecDeque::from([start]);
        seen[start] = true;
        let mut count = 1;
        while let Some(v) = queue.pop_front() {
            for w in self.neighbours(v) {
                if alive[w] && !seen[w] {
                    seen[w] = true;
                    count += 1;
                    queue.push_back(w);
                }
            }
        }
        count == alive.iter().filter(|&&a| a).count()
    }

    /// Whether the remaining neighbours of the removed `v` still reach each other within a small
    /// window around it: a sufficient condition for the grid to stay connected, checked in
    /// O(1). Only when it fails is the whole grid searched; the decisions are the same as with
    /// the whole search alone, and the removal of n nodes costs O(n) instead of O(n · size²).
    fn locally_connected(&self, alive: &[bool], v: usize) -> bool {
        const WINDOW: usize = 2;
        let size = self.size;
        let near: Vec<usize> = self
            .neighbours(v)
            .into_iter()
            .filter(|&w| alive[w])
            .collect();
        let Some(&first) = near.first() else {
            return false;
        };
        let (r0, c0) = (v / size, v % size);
        let inside =
            |w: usize| (w / size).abs_diff(r0) <= WINDOW && (w % size).abs_diff(c0) <= WINDOW;
        let mut seen = vec![first];
        let mut stack = vec![first];
        while let Some(u) = stack.pop() {
            for w in self.neighbours(u) {
                if alive[w] && inside(w) && !seen.contains(&w) {
                    seen.push(w);
                    stack.push(w);
                }
            }
        }
        near.iter().all(|w| seen.contains(w))
    }

    /// Which nodes are left after removing `removed` of them in a random order (never node 0, the
    /// depot), each only if the grid stays connected.
    ///
    /// # Errors
    /// Fewer than 2 nodes would be left, or `removed` nodes cannot go while keeping it connected.
    fn remove_nodes<R: Rng + ?Sized>(&self, removed: usize, rng: &mut R) -> Result<Vec<bool>> {
        let total = self.size * self.size;
        if removed + 2 > total {
            return Err(crate::error::config_err(
                "road.removed_nodes",
                format!("{removed} of {total} grid nodes leaves fewer than 2"),
            ));
        }
        let mut alive = vec![true; total];
        let mut order: Vec<usize> = (1..total).collect();
        order.shuffle(rng);
        let mut done = 0;
        // A node whose removal would disconnect the grid now may become removable once the part it
        // holds on to is gone, so sweep the order again while progress is made.
        let mut progress = true;
        while done < removed && progress {
            progress = false;
            for &v in &order {
                if done == removed {
                    break;
                }
                if !alive[v] {
                    continue;
                }
                alive[v] = false;
                if self.locally_connected(&alive, v) || self.connected(&alive) {
                    done += 1;
                    progress = true;
                } else {
                    alive[v] = true;
                }
            }
        }
        if done < removed {
            return Err(crate::error::config_err(
                "road.removed_nodes",
                format!("only {done} nodes could be removed while keeping the grid connected"),
            ));
        }
        Ok(alive)
    }
}
