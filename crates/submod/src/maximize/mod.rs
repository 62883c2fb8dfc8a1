//! Maximisers: greedy, lazy greedy, swap local search, stochastic greedy, exhaustive search and
//! smoothed greedy.

mod exhaustive;
mod greedy;
mod local_search;
mod selection;
mod smoothed;
mod stochastic;

pub use exhaustive::{EXHAUSTIVE_LIMIT, branch_and_bound, exhaustive, subsets_up_to};
pub use greedy::{greedy, lazy_greedy};
pub use local_search::{LOCAL_SEARCH_MAX_SWAPS, Maximizer, binomial, local_search, maximize};
pub use selection::Selection;
pub use smoothed::exact::{DISTRIBUTION_LIMIT, Expectation, Outcome};
pub use smoothed::{EPSILON, GradSample, Regularizer, Sample, Scratch, SmoothedGreedy};
pub use stochastic::stochastic_greedy;
