//! # dol-learn: predictors, weight fitting and trainers
//!
//! The MLP predictor `g_θ(z) → ŵ`, nonnegative ridge least-squares fitting of `w` from simulated
//! values, and the decision-oriented (DOL) and two-stage trainers (SPEC §5). Generic over any
//! objective linear in `w`, through `dol-submod`.
//!
//! Not built yet: this crate is a placeholder in the workspace so that the rooms and their
//! boundaries exist from the start (issue 4 builds it).
