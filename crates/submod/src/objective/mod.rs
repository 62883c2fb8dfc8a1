//! Monotone submodular objectives with incremental evaluation.
//!
//! An [`Objective`] is a set function `f : 2^{0..n} → ℝ` with `f(∅) = 0`, evaluated through an
//! incremental state: the state stands for the current selection `S`, [`Objective::gain`] returns
//! the marginal gain `f(S ∪ {u}) − f(S)` and [`Objective::insert`] moves the state to `S ∪ {u}`.
//! Maximisers only ever call `gain` and `insert`, so a user's objective needs nothing else.
//!
//! A [`LinearObjective`] is also linear in a weight vector `w`: `f(S, w) = w · φ(S)`. It exposes the
//! gain features `Δ(u | S) = φ(S ∪ {u}) − φ(S)`, from which the smoothed greedy computes
//! `∇_w ln p(S)` in closed form.
//!
//! Implementations:
//! - [`DecayFamily`] / [`DecayObjective`]: the paper's concave-over-modular family (Eq. 7);
//! - [`FeatureBased`]: `Σ_d w_d h_d(Σ_{i∈S} x_id)` with concave `h_d` ([`Concave`]);
//! - [`WeightedCoverage`]: weight of the union of the elements the selected items cover.

mod coverage;
mod decay;
pub use decay::geometric_basis;
mod feature;
mod traits;

pub use coverage::{
    CoverageFamily, CoverageGains, CoverageObjective, CoverageState, WeightedCoverage,
};
pub use decay::objective::{DecayObjective, DecayState};
pub use decay::{DecayFamily, Layout};
pub use feature::{Concave, FeatureBased, FeatureState};
pub use traits::{FLUSH_LOG, LinearFamily, LinearObjective, Objective, Removals, SoftmaxStep};
pub(crate) use traits::{flush_support, kept_exponentials, max_of};
