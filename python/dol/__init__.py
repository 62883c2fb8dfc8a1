"""dol: decision-oriented learning with differentiable submodular maximisation.

The Rust core of the `dol` project (Shi & Tokekar, "Decision-Oriented Learning with Differentiable
Submodular Maximization for Vehicle Routing Problem") from Python: numpy in, numpy out.

- Objectives: :class:`DecayFamily` (the paper's family over the parts of a road network),
  :class:`FeatureBased` (concave over modular), :class:`WeightedCoverage`.
- Maximisers: :func:`greedy` (``lazy=True`` for lazy greedy), :func:`stochastic`,
  :func:`maximize` (``how="exact"``: the optimum by branch and bound; ``"local-search"``: greedy
  then swaps), under a cardinality constraint ``k`` or a partition matroid (``blocks``,
  ``capacities``).
- The smoothed greedy: :class:`SmoothedGreedy` with ``sample`` (selections with
  ``∇_w ln p``), ``distribution`` and ``expected_value`` (exact, small instances) and
  ``dol_step`` (one batched decision-oriented gradient step, on Rust threads).
- The simulator: :class:`World` (from an experiment config and a setting), its contexts as
  ``dol generate`` draws them, rollouts, expected recharges, the tours' vertices.
- :func:`fit_weights`: the nonnegative ridge fit of ``dol fit``.
- :mod:`dol.torch`: a ``torch.autograd.Function`` over ``dol_step`` (torch imported only there).

Bad arguments raise ``ValueError`` naming the argument.
"""

from ._core import (
    Context,
    DecayFamily,
    FeatureBased,
    Rollouts,
    SmoothedGreedy,
    WeightedCoverage,
    World,
    __version__,
    fit_weights,
    greedy,
    maximize,
    split_offset,
    stochastic,
)

__all__ = [
    "Context",
    "DecayFamily",
    "FeatureBased",
    "Rollouts",
    "SmoothedGreedy",
    "WeightedCoverage",
    "World",
    "__version__",
    "fit_weights",
    "greedy",
    "maximize",
    "split_offset",
    "stochastic",
]
