//! Fitting the objective's weights to simulated values: nonnegative ridge least squares.

use crate::error::Result;

use self::problem::check;

mod dual;
mod normal;
mod problem;
mod reference;
mod triangular;

pub use dual::fit_weights_dual;
pub use normal::fit_weights_normal;
pub use problem::Fit;
pub use reference::{fit_weights_augmented, fit_weights_projected_gradient};

/// From this many parameters on, [`fit_weights`] solves the normal equations.
pub const NORMAL_EQUATIONS_FROM: usize = 200;

/// `argmin_{w ≥ 0} Σ_i (φ_i · w − f_i)² + ξ ‖w‖²` (the paper's §Generate Training Data).
///
/// Below [`NORMAL_EQUATIONS_FROM`] parameters (the paper's 27, the clustered scenario's 153), and
/// whenever `ξ = 0`, by the Lawson–Hanson NNLS of the `nnls` crate on the augmented system
/// ([`fit_weights_augmented`]). From there on (the large world's 300 and beyond), by the same
/// active-set method on the normal equations (Bro & de Jong 1997): `G = ΦᵀΦ + ξI` and `b = Φᵀf`
/// are built once, and the Cholesky factor of the passive block is updated as weights enter and
/// leave it (a row added by one triangular solve, a row removed by Givens rotations), so a step
/// costs `O(|P|²)` instead of a least-squares solve on the `(m + d) × d` system. The two agree to
/// 1e-8 in objective (tested).
///
/// # Errors
/// [`LearnError::Data`](crate::LearnError::Data) for empty, ragged or non-finite input or a bad `xi`.
pub fn fit_weights(features: &[Vec<f64>], values: &[f64], xi: f64) -> Result<Fit> {
    let d = check(features, values, xi)?;
    if d < NORMAL_EQUATIONS_FROM || xi == 0.0 {
        fit_weights_augmented(features, values, xi)
    } else if d > features.len() {
        // Should the dual's Newton iteration not reach its tolerance (not seen on the
        // experiment's fits), the primal.
        fit_weights_dual(features, values, xi).or_else(|_| fit_weights_normal(features, values, xi))
    } else {
        fit_weights_normal(features, values, xi)
    }
}
