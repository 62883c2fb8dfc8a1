//! What the landing model is fitted to: where each training context's UAVs landed.

use crate::error::{LearnError, Result};
use crate::spec::Example;

/// Where the UAVs of one training context landed: for each UAV, the share of rollouts ending at
/// each outcome (vertex index, or `n_vertices` for stranded), as sparse `(outcome, share)` pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct Landings {
    /// Per UAV, `(outcome, share)` with shares summing to 1.
    pub per_uav: Vec<Vec<(usize, f64)>>,
}

impl Landings {
    /// From the landing vertex of every (rollout, UAV), rollout-major (`None`: stranded).
    ///
    /// # Errors
    /// No rollouts, a length that is not a multiple of `n_uavs`, or a vertex out of range.
    pub fn from_rollouts(
        vertices: &[Option<usize>],
        n_uavs: usize,
        n_vertices: usize,
    ) -> Result<Self> {
        if n_uavs == 0 || vertices.is_empty() || !vertices.len().is_multiple_of(n_uavs) {
            return Err(LearnError::Data(format!(
                "{} landings are not whole rollouts of {n_uavs} UAVs",
                vertices.len()
            )));
        }
        let rollouts = vertices.len() / n_uavs;
        let mut per_uav: Vec<std::collections::BTreeMap<usize, f64>> =
            vec![std::collections::BTreeMap::new(); n_uavs];
        for (i, v) in vertices.iter().enumerate() {
            let outcome = match *v {
                Some(v) if v < n_vertices => v,
                Some(v) => {
                    return Err(LearnError::Data(format!(
                        "landing vertex {v} is not one of the {n_vertices} vertices"
                    )));
                }
                None => n_vertices,
            };
            *per_uav[i % n_uavs].entry(outcome).or_insert(0.0) += 1.0 / rollouts as f64;
        }
        Ok(Self {
            per_uav: per_uav
                .into_iter()
                .map(|m| m.into_iter().collect())
                .collect(),
        })
    }

    /// The expected landings per vertex (the landing family's true weights): the sum over UAVs
    /// of their shares, stranded left out.
    #[must_use]
    pub fn expected_per_vertex(&self, n_vertices: usize) -> Vec<f64> {
        let mut w = vec![0.0; n_vertices];
        for uav in &self.per_uav {
            for &(o, share) in uav {
                if o < n_vertices {
                    w[o] += share;
                }
            }
        }
        w
    }
}

/// One context for [`train_landing_model`](super::train_landing_model): its raw context vector and where its UAVs landed.
pub struct LandingExample<'a> {
    /// The decision-side example (raw `z`, the landing family's true weights, the oracle).
    pub example: Example<'a>,
    /// The observed landings of its fit rollouts.
    pub landings: Landings,
}
