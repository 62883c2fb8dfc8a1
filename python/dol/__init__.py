"""dol: decision-oriented learning with differentiable submodular maximisation.

The Rust core of the `dol` project (Shi & Tokekar, "Decision-Oriented Learning with Differentiable
Submodular Maximization for Vehicle Routing Problem") from Python: numpy in, numpy out.

- Objectives and families linear in their weights: :class:`DecayFamily` (the paper's family over
  the parts of a road network), :class:`FeatureBased` (concave over modular),
  :class:`WeightedCoverage`, :class:`CoverageFamily` (the landing family,
  ``World.landing_family()``).
- Maximisers: :func:`greedy` (``lazy=True`` for lazy greedy), :func:`stochastic`,
  :func:`maximize` (``how="exact"``: the optimum by branch and bound; ``"local-search"``: greedy
  then swaps), under a cardinality constraint ``k`` or a partition matroid (``blocks``,
  ``capacities``).
- The smoothed greedy: :class:`SmoothedGreedy` with ``sample`` (selections with
  ``∇_w ln p``), ``distribution`` and ``expected_value`` (exact, small instances) and
  ``dol_step`` (one batched decision-oriented gradient step, on Rust threads).
- The simulator: :class:`World` (from an experiment config and a setting), its contexts as
  ``dol generate`` draws them, rollouts, expected recharges, the tours' vertices.
- :func:`decide`: a maximiser's decision for every row of a batch of weights (one family, or one
  per row), with its features: what SPO+, PFYL and PyEPO need.
- :func:`trainer_gradient`: the Rust trainers' gradient of one example for a method (the
  reference of the torch losses); :func:`standard_normal`: their perturbations.
- :func:`fit_weights`: the nonnegative ridge fit of ``dol fit``.
- :mod:`dol.torch`: the DOL loss over ``dol_step``, SPO+ and PFYL as torch functions (torch
  imported only there); :mod:`dol.pyepo`: an ``optModel`` for PyEPO's losses (pyepo imported
  only there).

Bad arguments raise ``ValueError`` naming the argument.
"""

from ._core import (
    Context,
    CoverageFamily,
    DecayFamily,
    FeatureBased,
    Rollouts,
    SmoothedGreedy,
    WeightedCoverage,
    World,
    __version__,
    decide,
    fit_weights,
    greedy,
    maximize,
    split_offset,
    standard_normal,
    stochastic,
    trainer_gradient,
)

from collections.abc import Sequence as _Sequence

Family = DecayFamily | FeatureBased | WeightedCoverage | CoverageFamily
"""A family linear in its weights, f(S, w) = w · φ(S)."""
Families = Family | _Sequence[Family]
"""One family for every row of a batch, or one per row (all of one class: checked when called)."""

__all__ = [
    "Context",
    "CoverageFamily",
    "DecayFamily",
    "Families",
    "Family",
    "FeatureBased",
    "Rollouts",
    "SmoothedGreedy",
    "WeightedCoverage",
    "World",
    "__version__",
    "decide",
    "fit_weights",
    "greedy",
    "maximize",
    "split_offset",
    "standard_normal",
    "stochastic",
    "trainer_gradient",
]
