//! Closed tours through a few stops: exact Held–Karp for small instances, 2-opt + Or-opt beyond.
//!
//! Stops are `0..m` with `0` the depot; `dist` is an `m × m` row-major matrix of (shortest-path)
//! distances, not necessarily symmetric-checked but assumed metric for the heuristic's guarantees.

/// The largest number of stops (depot included) solved exactly by [`solve`].
pub const EXACT_MAX_STOPS: usize = 13;

/// A closed tour: `order` starts at stop 0 and lists each stop once; `length` includes the return.
#[derive(Debug, Clone, PartialEq)]
pub struct TourOrder {
    /// Visiting order, starting with the depot (stop 0).
    pub order: Vec<usize>,
    /// Total length including the return to the depot.
    pub length: f64,
}

/// Length of the closed tour `order` (returning to `order[0]`).
#[must_use]
pub fn tour_length(dist: &[f64], m: usize, order: &[usize]) -> f64 {
    (0..order.len())
        .map(|i| dist[order[i] * m + order[(i + 1) % order.len()]])
        .sum()
}

/// The optimal tour when `m ≤ EXACT_MAX_STOPS` (the depot plus up to 12 stops), else the
/// [`heuristic`] tour.
#[must_use]
pub fn solve(dist: &[f64], m: usize) -> TourOrder {
    if m <= EXACT_MAX_STOPS {
        held_karp(dist, m)
    } else {
        heuristic(dist, m)
    }
}

/// Held–Karp dynamic programming over subsets: exact, `O(2^(m−1) (m−1)²)` time and
/// `O(2^(m−1) (m−1))` memory. Ties resolve towards lower stop indices.
///
/// ## References
/// Held & Karp (1962), "A dynamic programming approach to sequencing problems".
#[must_use]
pub fn held_karp(dist: &[f64], m: usize) -> TourOrder {
    if m <= 2 {
        let order: Vec<usize> = (0..m).collect();
        let length = tour_length(dist, m, &order);
        return TourOrder { order, length };
    }
    let k = m - 1; // stops other than the depot, indexed 0..k for stop i + 1
    let full = 1usize << k;
    let mut cost = vec![f64::INFINITY; full * k];
    let mut parent = vec![usize::MAX; full * k];
    for j in 0..k {
        cost[(1 << j) * k + j] = dist[j + 1];
    }
    for set in 1..full {
        for j in 0..k {
            if set & (1 << j) == 0 {
                continue;
            }
            let c = cost[set * k + j];
            if !c.is_finite() {
                continue;
            }
            for next in 0..k {
                if set & (1 << next) != 0 {
                    continue;
                }
                let ns = set | (1 << next);
                let nc = c + dist[(j + 1) * m + next + 1];
                if nc < cost[ns * k + next] {
                    cost[ns * k + next] = nc;
                    parent[ns * k + next] = j;
                }
            }
        }
    }
    let last_set = full - 1;
    let (mut best_j, mut best) = (0, f64::INFINITY);
    for j in 0..k {
        let c = cost[last_set * k + j] + dist[(j + 1) * m];
        if c < best {
            best = c;
            best_j = j;
        }
    }
    let mut order = Vec::with_capacity(m);
    let (mut set, mut j) = (last_set, best_j);
    while j != usize::MAX {
        order.push(j + 1);
        let p = parent[set * k + j];
        set &= !(1 << j);
        j = p;
    }
    order.push(0);
    order.reverse();
    TourOrder {
        order,
        length: best,
    }
}

/// Nearest-neighbour construction improved by 2-opt (segment reversal) and Or-opt (moving runs of
/// 1–3 stops) until neither finds an improving move. Deterministic. Works for any `m`.
///
/// ## References
/// Croes (1958), "A method for solving traveling-salesman problems"; Or (1976), PhD thesis.
#[must_use]
pub fn heuristic(dist: &[f64], m: usize) -> TourOrder {
    if m <= 3 {
        return held_karp(dist, m);
    }
    // Nearest neighbour from the depot.
    let mut order = vec![0];
    let mut used = vec![false; m];
    used[0] = true;
    for _ in 1..m {
        let last = order[order.len() - 1];
        let next = (0..m)
            .filter(|&v| !used[v])
            .min_by(|&a, &b| dist[last * m + a].total_cmp(&dist[last * m + b]))
            .unwrap_or(0);
        used[next] = true;
        order.push(next);
    }
    let eps = 1e-9;
    loop {
        let mut improved = false;
        // 2-opt: reverse order[i..=j].
        for i in 1..m - 1 {
            for j in i + 1..m {
                let (a, b) = (order[i - 1], order[i]);
                let (c, d) = (order[j], order[(j + 1) % m]);
                let delta = dist[a * m + c] + dist[b * m + d] - dist[a * m + b] - dist[c * m + d];
                if delta < -eps {
                    order[i..=j].reverse();
                    improved = true;
                }
            }
        }
        // Or-opt: move a run of `len` stops elsewhere (either orientation).
        for len in 1..=3.min(m - 2) {
            let mut i = 1;
            while i + len <= m {
                let before = tour_length(dist, m, &order);
                let run: Vec<usize> = order[i..i + len].to_vec();
                let mut rest: Vec<usize> = order[..i].to_vec();
                rest.extend_from_slice(&order[i + len..]);
                let mut best: Option<(f64, Vec<usize>)> = None;
                for pos in 1..=rest.len() {
                    for reversed in [false, true] {
                        let mut cand = rest.clone();
                        let mut r = run.clone();
                        if reversed {
                            r.reverse();
                        }
                        cand.splice(pos..pos, r);
                        let l = tour_length(dist, m, &cand);
                        if l < before - eps && best.as_ref().is_none_or(|(bl, _)| l < *bl) {
                            best = Some((l, cand));
                        }
                    }
                }
                if let Some((_, cand)) = best {
                    order = cand;
                    improved = true;
                }
                i += 1;
            }
        }
        if !improved {
            break;
        }
    }
    let length = tour_length(dist, m, &order);
    TourOrder { order, length }
}
